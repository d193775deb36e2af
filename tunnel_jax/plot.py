"""matplotlib drawing in the paper's grayscale style."""

from __future__ import annotations

import matplotlib


matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


__all__ = [
    "fragility_curves",
    "frequency_response",
    "ida_curves",
    "scaled_suite",
    "target_spectrum",
    "hysteresis",
    "performance_map",
    "record_and_spectrum",
    "time_histories",
]

#: line styles per system, as in the paper's figures
STYLES = {
    "fixed": dict(color="0.55", lw=0.8, ls="-", label="non-isolated"),
    "isolated": dict(color="k", lw=0.8, ls="-", label="isolated only"),
    "hmd": dict(color="k", lw=1.6, ls="--", label="HMD"),
    "hmdi": dict(color="k", lw=1.8, ls="-", label="HMDI"),
}


def time_histories(histories: dict, path: str | None = None, *, g: float = 9.81):
    """Draw a_c/g, u2 and u_h against time for several runs.

    **Arguments:**

    - `histories`: `{label: TimeHistory}`; labels `"fixed"`, `"isolated"`, `"hmd"`,
      `"hmdi"` get the paper's styles.
    - `path`: PNG to write (optional).
    - `g`: to normalise accelerations.

    **Returns:** the matplotlib Figure.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for label, th in histories.items():
        style = dict(STYLES.get(label, dict(lw=1.0, label=label)))
        t = np.asarray(th.t)
        axes[0].plot(t, np.asarray(th.outputs["a_c"]) / g, **style)
        if "u2" in th.outputs:
            axes[1].plot(t, np.asarray(th.outputs["u2"]), **style)
        if "u_h" in th.outputs:
            axes[2].plot(t, np.asarray(th.outputs["u_h"]), **style)
    axes[0].set_ylabel(r"$a_c/g$")
    axes[1].set_ylabel(r"$u_2$ (m)")
    axes[2].set_ylabel(r"$u_h$ (m)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", frameon=False, fontsize=8)
    for ax in axes:
        ax.axhline(0.0, color="0.8", lw=0.5, zorder=0)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
    return fig


def hysteresis(th, path: str | None = None, *, ax=None):
    """HMDI hysteresis loop: F_h against Delta_h (Fig. 14, right column).

    **Arguments:** a `TimeHistory` of the `"hmdi"` system, an optional PNG path and
    axes.

    **Returns:** the matplotlib Figure.
    """
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(4, 3.5))
    ax.plot(np.asarray(th.outputs["Delta_h"]), np.asarray(th.outputs["F_h"]) / 1e3,
            color="k", lw=0.8)  # fmt: skip
    ax.set_xlabel(r"$\Delta_h$ (m)")
    ax.set_ylabel(r"$F_h$ (kN)")
    fig = fig or ax.figure
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
    return fig


_LABELS = {
    "a_c_max_g": r"$a_c/g$",
    "u2_norm": r"$u_2/(2 l_x)$",
    "stroke_max": r"stroke (m)",
    "u_h_max": r"$u_h$ (m)",
    "T_h": r"$T_h$ (s)",
    "T_is": r"$T_{is}$ (s)",
    "eta_I": r"$\eta_I$",
    "eta_h": r"$\eta_h$",
    "beta": r"$\beta$",
    "gamma": r"$\gamma$",
    "u_y": r"$u_y$ (m)",
}

# reference levels drawn on each map variable: (dataset variable, line style, label)
_REFS = {
    "a_c_max_g": [
        ("ref_fixed_a_c_max_g", "--", "non-isolated"),
        ("ref_isolated_a_c_max_g", ":", "isolated only"),
    ],
    "u2_norm": [("ref_isolated_u2_norm", ":", "isolated only")],
}


def _label(name: str) -> str:
    return _LABELS.get(name, name)


def performance_map(
    ds,
    path: str | None = None,
    *,
    variables=("a_c_max_g", "u2_norm"),
    levels: int = 14,
    axes=None,
    title: str | None = None,
):
    """Performance maps as grayscale filled contours, lighter for lower values.

    Reference levels (thick dashed: non-isolated tunnel; thick dotted: isolated
    only) are drawn where they fall inside the map's range, and the grid minimum of
    each variable is marked and labelled, as in Figs. 12-18.

    **Arguments:**

    - `ds`: a Dataset from `performance_map` (two dims named after the fields).
    - `path`: PNG to write (optional).
    - `variables`: the data variables to draw, one panel each.
    - `levels`: number of contour levels.
    - `axes`: existing axes, one per variable (optional).
    - `title`: a figure title.

    **Returns:** the matplotlib Figure.
    """
    xname, yname = ds[variables[0]].dims
    x, y = np.asarray(ds[xname]), np.asarray(ds[yname])
    if axes is None:
        fig, axes = plt.subplots(1, len(variables), figsize=(5.2 * len(variables), 4.2))
        axes = np.atleast_1d(axes)
    else:
        fig = np.atleast_1d(axes)[0].figure
    for ax, var in zip(axes, variables, strict=True):
        Z = np.asarray(ds[var]).T  # rows: y, columns: x
        cs = ax.contourf(x, y, Z, levels=levels, cmap="Greys")
        ax.contour(x, y, Z, levels=cs.levels, colors="0.35", linewidths=0.3)
        fig.colorbar(cs, ax=ax, label=_label(var))
        zmin, zmax = np.nanmin(Z), np.nanmax(Z)
        handles = []
        for ref, ls, lab in _REFS.get(var, []):
            if ref not in ds:
                continue
            level = np.asarray(ds[ref])
            if level.ndim == 0:
                if zmin < level < zmax:
                    ax.contour(x, y, Z, levels=[float(level)], colors="k",
                               linewidths=2.2, linestyles=ls)  # fmt: skip
                    handles.append(plt.Line2D([], [], color="k", lw=2.2, ls=ls,
                                              label=f"{lab} ({float(level):.3g})"))  # fmt: skip
            else:  # a reference varying along one axis: draw Z - ref = 0
                R = np.broadcast_to(_along(ds[ref], xname, yname), Z.shape)
                D = Z - R
                if np.nanmin(D) < 0 < np.nanmax(D):
                    ax.contour(x, y, D, levels=[0.0], colors="k", linewidths=2.2,
                               linestyles=ls)  # fmt: skip
                    handles.append(
                        plt.Line2D([], [], color="k", lw=2.2, ls=ls, label=lab)
                    )
        if "failed" in ds and bool(np.asarray(ds["failed"]).any()):
            F = np.asarray(ds["failed"]).T
            yy, xx = np.nonzero(F)
            ax.plot(x[xx], y[yy], "rx", ms=4, label="failed")
        j, i = np.unravel_index(np.nanargmin(Z), Z.shape)
        ax.plot(x[i], y[j], "o", mfc="w", mec="k", ms=7)
        ax.annotate(f"min {Z[j, i]:.3g}\n({x[i]:.3g}, {y[j]:.3g})", (x[i], y[j]),
                    textcoords="offset points", xytext=(6, 6), fontsize=8,
                    bbox=dict(boxstyle="round", fc="w", ec="0.5", alpha=0.85))  # fmt: skip
        ax.set_xlabel(_label(xname))
        ax.set_ylabel(_label(yname))
        if handles:
            ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def _along(da, xname, yname):
    """A reference array over one of the map axes, shaped to broadcast with Z.T."""
    a = np.asarray(da)
    return a[np.newaxis, :] if da.dims == (xname,) else a[:, np.newaxis]


def frequency_response(
    curves: dict,
    path: str | None = None,
    *,
    resonance: float | None = None,
    g: float = 9.81,
    axes=None,
    title: str | None = None,
):
    """Frequency-response curves of a_c and u2 (Figs. 7-9).

    **Arguments:**

    - `curves`: `{label: (Omega, a_c_max, u2_max)}` with arrays in rad/s, m/s^2 and
      m (u2 may be None). Labels `"fixed"`, `"isolated"`, `"hmd"`, `"hmdi"` get the
      paper's styles: thin solid isolated only, dashed HMD, thick solid HMDI.
    - `path`: PNG to write (optional).
    - `resonance`: the isolated-only primary resonance (rad/s), drawn dashed.
    - `g`: to normalise a_c.
    - `axes`: two existing axes (optional); `title`: a title.

    **Returns:** the matplotlib Figure.
    """
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(5.5, 6), sharex=True)
    else:
        fig = axes[0].figure
    for label, (omega, a_c, u2) in curves.items():
        style = dict(STYLES.get(label, dict(lw=1.0)))
        style.setdefault("label", label)
        axes[0].plot(np.asarray(omega), np.asarray(a_c) / g, **style)
        if u2 is not None:
            axes[1].plot(np.asarray(omega), np.asarray(u2), **style)
    if resonance is not None:
        for ax in axes:
            ax.axvline(resonance, color="k", ls="--", lw=0.7)
    axes[0].set_ylabel(r"max $a_c/g$")
    axes[1].set_ylabel(r"max $u_2$ (m)")
    axes[1].set_xlabel(r"$\Omega$ (rad/s)")
    axes[0].legend(frameon=False, fontsize=8)
    if title:
        axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def record_and_spectrum(records, path: str | None = None, *, zeta: float = 0.05,
                        periods=None):  # fmt: skip
    """A record's time history beside its pseudo-acceleration spectrum (Fig. 11).

    **Arguments:**

    - `records`: a `Record` or a list of them.
    - `path`: PNG to write (optional).
    - `zeta`: damping ratio of the spectrum (default 5 %).
    - `periods`: spectral periods (s); default 0.02-5 s.

    **Returns:** the matplotlib Figure.
    """
    from .ground._motion import G_RECORD
    from .ground._spectrum import response_spectrum

    records = records if isinstance(records, list | tuple) else [records]
    periods = np.geomspace(0.02, 5.0, 200) if periods is None else np.asarray(periods)
    n = len(records)
    fig, axes = plt.subplots(n, 2, figsize=(10, 2.6 * n), squeeze=False,
                             gridspec_kw=dict(width_ratios=[1.6, 1]))  # fmt: skip
    for row, rec in zip(axes, records, strict=True):
        row[0].plot(
            np.asarray(rec.times), np.asarray(rec.accel) / G_RECORD, "k", lw=0.6
        )
        row[0].set_ylabel(r"$\ddot x_G/g$")
        row[0].set_title(rec.name, fontsize=9, loc="left")
        sp = response_spectrum(rec, periods, zeta=zeta)
        row[1].plot(periods, np.asarray(sp.PSa_g), "k", lw=1.0)
        row[1].set_ylabel(f"PSa/g ({zeta:.0%})")
    axes[-1][0].set_xlabel("t (s)")
    axes[-1][1].set_xlabel("T (s)")
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def target_spectrum(spectrum, path: str | None = None, *, periods=None):
    """A code target spectrum Sa(T) (g).

    **Arguments:** `spectrum`: an `AbstractTargetSpectrum`; `path`: PNG to write
    (optional); `periods`: T (s), default 0.02-6 s.

    **Returns:** the matplotlib Figure.
    """
    T = np.geomspace(0.02, 6.0, 300) if periods is None else np.asarray(periods)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(T, np.asarray(spectrum(T)), "k", lw=1.4)
    ax.set_xlabel("T (s)")
    ax.set_ylabel("Sa/g")
    ax.set_title(spectrum.describe(), fontsize=8, loc="left")
    ax.grid(color="0.85", lw=0.5)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def scaled_suite(suite, path: str | None = None):
    """The scaled spectra of a `ScaledSuite`, their mean, the target and the 90 %
    line over the period range.

    **Arguments:** `suite`: a `ScaledSuite`; `path`: PNG to write (optional).

    **Returns:** the matplotlib Figure.
    """
    T = suite.periods
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for f, sa in zip(suite.factors, suite.spectra, strict=True):
        ax.plot(T, f * sa, color="0.7", lw=0.6)
    ax.plot([], [], color="0.7", lw=0.6, label="scaled records")
    ax.plot(T, suite.mean, "k", lw=1.8, label="mean of scaled records")
    ax.plot(T, suite.target, "k--", lw=1.2, label="target")
    ax.plot(T, suite.fraction * suite.target, "k:", lw=1.2,
            label=f"{suite.fraction:.0%} of target")  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("T (s)")
    ax.set_ylabel("Sa/g (5 %)")
    import textwrap

    ax.set_title("\n".join(textwrap.wrap(suite.description, 90)), fontsize=7,
                 loc="left")  # fmt: skip
    ax.legend(fontsize=8, frameon=False)
    ax.grid(color="0.85", lw=0.5)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def ida_curves(ds, path: str | None = None, *, quantity: str = "a_c_max_g"):
    """IDA curves: the intensity level against a peak, one line per record, and
    the median over the records.

    **Arguments:** `ds`: the result of `ida` for one design (record x level);
    `path`: PNG to write (optional); `quantity`: the peak variable.

    **Returns:** the matplotlib Figure.
    """
    lev = np.asarray(ds["level"].values)
    v = np.asarray(ds[quantity].values)
    fig, ax = plt.subplots(figsize=(5.6, 4))
    for row in v:
        ax.plot(row, lev, color="0.65", lw=0.6)
    ax.plot(np.nanmedian(v, axis=0), lev, "k", lw=1.8, label="median of records")
    ax.set_xlabel(_label(quantity))
    ax.set_ylabel(ds.attrs.get("im_definition", "IM"))
    ax.set_title(f"IDA, {v.shape[0]} records, system {ds.attrs.get('system')}",
                 fontsize=9, loc="left")  # fmt: skip
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


_DESIGN_STYLES = [
    dict(color="k", lw=1.8, ls="-"),
    dict(color="k", lw=1.4, ls="--"),
    dict(color="k", lw=1.2, ls=":"),
    dict(color="0.55", lw=1.2, ls="-"),
    dict(color="0.55", lw=1.2, ls="--"),
]


def fragility_curves(curves: dict, path: str | None = None, *, im_label="IM (g)",
                     im_max=None):  # fmt: skip
    """Fragility curves of several designs (and limit states) on one plot, with
    the observed exceedance fractions as markers.

    **Arguments:**

    - `curves`: `{label: LimitStateFragility}` (e.g. "isolated only", "map
      optimum", "tuned optimum", "non-isolated").
    - `path`: PNG to write (optional).
    - `im_label`: the x-axis label; `im_max`: its upper end (default: the
      largest level).

    **Returns:** the matplotlib Figure.
    """
    from .assess._fragility import _Phi

    fig, ax = plt.subplots(figsize=(6.4, 4))
    top = im_max or max(float(np.max(c.im)) for c in curves.values())
    x = np.linspace(top / 400, top, 400)
    markers = "osv^D" * 4
    for (name, c), st, mk in zip(curves.items(), _DESIGN_STYLES * 4, markers,
                                 strict=False):  # fmt: skip
        frac = c.exceed.mean(axis=0)
        lab = f"{name}: {c.limit.quantity} > {c.limit.threshold:g}"
        if c.fragility is not None:
            f = c.fragility
            ax.plot(x, _Phi(np.log(x / f.theta) / f.beta), **st,
                    label=f"{lab} (median {f.theta:.3g}, beta {f.beta:.2f})")  # fmt: skip
        else:
            ax.plot([], [], **st, label=f"{lab} (no fit)")
        ax.plot(c.im, frac, mk, ms=3.5, mfc="none", color=st["color"], lw=0)
    ax.set_xlabel(im_label)
    ax.set_ylabel("P(limit state exceeded | IM)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlim(0, top)
    ax.legend(fontsize=7, loc="lower right", framealpha=0.95, edgecolor="0.8")
    ax.grid(color="0.85", lw=0.5)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig
