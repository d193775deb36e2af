"""matplotlib drawing in the paper's grayscale style."""

from __future__ import annotations

import os
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .model._peak_table import PEAK_TABLE


__all__ = [
    "colour_limits",
    "fragility_curves",
    "keep_inside",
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


def time_histories(
    histories: dict, path: str | os.PathLike | None = None, *, g: float = 9.81
):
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


def hysteresis(th, path: str | os.PathLike | None = None, *, ax=None):
    """HMDI hysteresis loop: F_h against Delta_h (Fig. 14, right column).

    **Arguments:** a `TimeHistory` of the `"hmdi"` system, an optional PNG path and
    axes.

    **Returns:** the matplotlib Figure.
    """
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(4, 3.5))
    ax.plot(
        np.asarray(th.outputs["Delta_h"]),
        np.asarray(th.outputs["F_h"]) / 1e3,
        color="k",
        lw=0.8,
    )
    ax.set_xlabel(r"$\Delta_h$ (m)")
    ax.set_ylabel(r"$F_h$ (kN)")
    fig = fig or ax.figure
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
    return fig


_LABELS = {
    **{p.name: p.tex for p in PEAK_TABLE},
    "T_h": r"$T_h$ (s)",
    "T_is": r"$T_{is}$ (s)",
    "eta_I": r"$\eta_I$",
    "eta_h": r"$\eta_h$",
    "beta": r"$\beta$",
    "gamma": r"$\gamma$",
    "u_y": r"$u_y$ (m)",
    "zeta_h": r"$\zeta_h$",
    "zeta_is": r"$\zeta_{is}$",
    "psi": r"$\psi$",
    "m_c": r"$m_c$ (kg)",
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


#: the robust upper limit of a colour scale: Q3 + WHISKER * (Q3 - Q1) of the values
#: (Tukey's upper fence), or their maximum where that is lower
WHISKER = 1.5


def colour_limits(datasets, var: str, *, whisker: float = WHISKER):
    """One colour range for `var` shared by the maps that compare (the rows of
    Figs. 12-16): from the lowest value of all of them to a robust upper limit, so
    that a narrow strip of high values does not wash out the region of interest.

    The upper limit is Tukey's upper fence of all their values, Q3 + `whisker`
    (Q3 - Q1) with Q1, Q3 the quartiles, or the maximum where that is lower: values
    above it are outliers of the map and take the darkest shade.

    **Arguments:**

    - `datasets`: one Dataset or several (their `var` values are pooled).
    - `var`: the data variable.
    - `whisker`: the fence in interquartile ranges above Q3; `inf` gives the plain
      maximum.

    **Returns:** `(lo, hi, vmax)`: the range and the largest value (above `hi` the
    maps are drawn in the darkest shade, and the colour bar says so).
    """
    datasets = datasets if isinstance(datasets, list | tuple) else [datasets]
    z = np.concatenate([np.asarray(ds[var], dtype=float).ravel() for ds in datasets])
    z = z[np.isfinite(z)]
    if z.size == 0:
        return 0.0, 1.0, 1.0
    lo, vmax = float(z.min()), float(z.max())
    q1, q3 = np.quantile(z, [0.25, 0.75])
    hi = min(vmax, float(q3 + whisker * (q3 - q1)))
    if not hi > lo:
        hi = vmax if vmax > lo else lo + max(abs(lo), 1.0) * 1e-6
    return lo, hi, vmax


def _clip_note(hi: float, vmax: float) -> str:
    """What the colour bar says when the scale stops below the maximum."""
    return f"\n(darkest: ≥ {hi:.3g}, Q3 + {WHISKER:g} IQR; max {vmax:.3g})"


def _nice_levels(lo: float, hi: float, n: int) -> np.ndarray:
    """About `n` contour levels at round values, the first <= lo, the last >= hi."""
    from matplotlib.ticker import MaxNLocator

    ticks = np.asarray(MaxNLocator(n, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi))
    ticks = ticks[
        (ticks >= ticks[ticks <= lo].max()) & (ticks <= ticks[ticks >= hi].min())
    ]
    return ticks if ticks.size >= 2 else np.array([lo, hi])


def _value(name: str, v: float) -> str:
    """`$T_h$ = 1.75 s` from the axis label `$T_h$ (s)`."""
    label = _label(name)
    if label.endswith(")") and " (" in label:
        sym, unit = label[:-1].split(" (", 1)
        return f"{sym} = {v:.3g} {unit}".replace("-", "−")
    return f"{label} = {v:.3g}".replace("-", "−")


def _annotate_min(ax, x, y, text):
    """Mark (x, y) and label it on the side that keeps the label inside the axes
    (`keep_inside` moves it back in after the layout is final)."""
    ax.plot(x, y, "o", mfc="w", mec="k", ms=6, zorder=5, clip_on=False)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx = (x - x0) / (x1 - x0) if x1 != x0 else 0.5
    fy = (y - y0) / (y1 - y0) if y1 != y0 else 0.5
    right, top = fx > 0.5, fy > 0.5
    ann = ax.annotate(
        text,
        (x, y),
        textcoords="offset points",
        xytext=(-7 if right else 7, -7 if top else 7),
        ha="right" if right else "left",
        va="top" if top else "bottom",
        fontsize=7,
        zorder=6,
        bbox=dict(boxstyle="round,pad=0.25", fc="w", ec="0.5", alpha=0.9),
    )
    ann._tj_keep_inside = True
    return ann


def keep_inside(fig, pad: float = 2.0) -> None:
    """Move the labels of the map minima back inside their axes (call after the
    layout is final: `tight_layout` changes the axes' size)."""
    # No renderer passed: matplotlib measures with the figure's own, whatever the
    # backend (only Agg canvases have `get_renderer`).
    for ax in fig.axes:
        box = ax.get_window_extent()
        for t in ax.texts:
            if not getattr(t, "_tj_keep_inside", False):
                continue
            bb = t.get_window_extent()
            dx = max(0.0, box.x0 + pad - bb.x0) - max(0.0, bb.x1 - box.x1 + pad)
            dy = max(0.0, box.y0 + pad - bb.y0) - max(0.0, bb.y1 - box.y1 + pad)
            if dx or dy:
                k = 72.0 / fig.dpi  # pixels to points
                ox, oy = t.xyann
                t.xyann = (ox + dx * k, oy + dy * k)


def performance_map(
    ds,
    path: str | os.PathLike | None = None,
    *,
    variables=("a_c_max_g", "u2_norm"),
    levels: int = 14,
    axes=None,
    title: str | None = None,
    limits: dict | None = None,
    whisker: float = WHISKER,
    legend: bool = True,
):
    """Performance maps as grayscale filled contours, lighter for lower values.

    Reference levels (thick dashed: non-isolated tunnel; thick dotted: isolated
    only) are drawn where they fall inside the map's range, and the grid minimum of
    each variable is marked and labelled inside the axes, as in Figs. 12-18. The
    legend of the reference contours sits below the axes, off the map.

    The colour scale runs from the lowest value to a robust upper limit
    (`colour_limits`: Tukey's upper fence of the values); higher values take the
    darkest shade, and the colour bar states the limit and the maximum.

    **Arguments:**

    - `ds`: a Dataset from `performance_map` (two dims named after the fields).
    - `path`: PNG to write (optional).
    - `variables`: the data variables to draw, one panel each.
    - `levels`: number of contour levels.
    - `axes`: existing axes, one per variable (optional).
    - `title`: a figure title.
    - `limits`: `{variable: (lo, hi, vmax)}` to share a colour range between maps
      (from `colour_limits` over all of them); default: this map's own.
    - `whisker`: the robust upper limit where `limits` does not give one
      (`colour_limits`).
    - `legend`: draw the legend of the reference contours.

    **Returns:** the matplotlib Figure.
    """
    xname, yname = ds[variables[0]].dims
    x, y = np.asarray(ds[xname]), np.asarray(ds[yname])
    if axes is None:
        fig, axes = plt.subplots(1, len(variables), figsize=(3.6 * len(variables), 3.4))
        axes = np.atleast_1d(axes)
    else:
        fig = np.atleast_1d(axes)[0].figure
    limits = dict(limits or {})
    for ax, var in zip(axes, variables, strict=True):
        Z = np.asarray(ds[var]).T  # rows: y, columns: x
        lo, hi, vmax = limits.get(var) or colour_limits(ds, var, whisker=whisker)
        bounds = _nice_levels(lo, hi, levels)
        hi = bounds[-1]
        clipped = vmax > hi * (1 + 1e-9)
        cs = ax.contourf(
            x,
            y,
            np.minimum(Z, hi),
            levels=bounds,
            cmap="Greys",
            vmin=lo,
            vmax=hi,
            extend="max" if clipped else "neither",
        )
        ax.contour(x, y, Z, levels=bounds, colors="0.35", linewidths=0.3)
        cb = fig.colorbar(cs, ax=ax, pad=0.02)
        text = _label(var)
        if clipped:  # say where the scale stops and what lies above it
            text += _clip_note(hi, vmax)
        cb.set_label(text, fontsize=7)
        cb.ax.tick_params(labelsize=7)
        zmin, zmax = np.nanmin(Z), np.nanmax(Z)
        handles = []
        for ref, ls, lab in _REFS.get(var, []):
            if ref not in ds:
                continue
            level = np.asarray(ds[ref])
            if level.ndim == 0:
                if zmin < level < zmax:
                    ax.contour(
                        x,
                        y,
                        Z,
                        levels=[float(level)],
                        colors="k",
                        linewidths=2.2,
                        linestyles=ls,
                    )
                    handles.append(
                        plt.Line2D(
                            [],
                            [],
                            color="k",
                            lw=2.2,
                            ls=ls,
                            label=f"{lab} ({float(level):.3g})",
                        )
                    )
            else:  # a reference varying along one axis: draw Z - ref = 0
                R = np.broadcast_to(_along(ds[ref], xname, yname), Z.shape)
                D = Z - R
                if np.nanmin(D) < 0 < np.nanmax(D):
                    ax.contour(
                        x, y, D, levels=[0.0], colors="k", linewidths=2.2, linestyles=ls
                    )
                    handles.append(
                        plt.Line2D([], [], color="k", lw=2.2, ls=ls, label=lab)
                    )
        if "failed" in ds and bool(np.asarray(ds["failed"]).any()):
            F = np.asarray(ds["failed"]).T
            yy, xx = np.nonzero(F)
            ax.plot(x[xx], y[yy], "x", color="k", ms=4)
            handles.append(
                plt.Line2D([], [], color="k", marker="x", ls="", label="failed run")
            )
        ax.set_xlim(x[0], x[-1])
        ax.set_ylim(y[0], y[-1])
        j, i = np.unravel_index(np.nanargmin(Z), Z.shape)
        _annotate_min(
            ax,
            x[i],
            y[j],
            f"min {Z[j, i]:.3g}\n{_value(xname, x[i])}\n{_value(yname, y[j])}",
        )
        ax.set_xlabel(_label(xname), fontsize=9)
        ax.set_ylabel(_label(yname), fontsize=9)
        ax.tick_params(labelsize=8)
        if handles and legend:
            ax.legend(
                handles=handles,
                loc="upper center",
                bbox_to_anchor=(0.5, -0.2),
                ncol=2,
                fontsize=7,
                frameon=False,
                handlelength=3,
            )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    keep_inside(fig)
    if path:
        fig.savefig(path, dpi=130)
    return fig


def _along(da, xname, yname):
    """A reference array over one of the map axes, shaped to broadcast with Z.T."""
    a = np.asarray(da)
    return a[np.newaxis, :] if da.dims == (xname,) else a[:, np.newaxis]


def frequency_response(
    curves: dict,
    path: str | os.PathLike | None = None,
    *,
    resonance: float | None = None,
    g: float = 9.81,
    axes=None,
    title: str | None = None,
    points: dict | None = None,
    legend: bool = True,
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
    - `points`: `{name: Omega}` points to mark on the `"hmdi"` curves (or the last
      curve), as A of Fig. 8 and B of Fig. 9: a thin vertical line, a dot on the
      curve and the name.
    - `legend`: draw the legend (in the upper axes).

    **Returns:** the matplotlib Figure.
    """
    if axes is None:
        fig, axes = plt.subplots(2, 1, figsize=(3.5, 4.6), sharex=True)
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
    for name, w in (points or {}).items():
        key = "hmdi" if "hmdi" in curves else list(curves)[-1]
        omega, a_c, u2 = curves[key]
        for ax, v, scale in ((axes[0], a_c, g), (axes[1], u2, 1.0)):
            if v is None:
                continue
            yv = float(np.interp(w, np.asarray(omega), np.asarray(v) / scale))
            ax.axvline(w, color="0.5", lw=0.6, ls=":", zorder=0)
            ax.plot(w, yv, "o", color="k", ms=4, zorder=5)
            ax.annotate(
                name,
                (w, yv),
                textcoords="offset points",
                xytext=(5, 5),
                fontsize=9,
                fontweight="bold",
                zorder=6,
                bbox=dict(boxstyle="square,pad=0.1", fc="w", ec="none"),
            )
    axes[0].set_ylabel(r"max $a_c/g$", fontsize=9)
    axes[1].set_ylabel(r"max $u_2$ (m)", fontsize=9)
    axes[1].set_xlabel(r"$\Omega$ (rad/s)", fontsize=9)
    for ax in axes:
        ax.tick_params(labelsize=8)
        ax.set_ylim(bottom=0)
    if legend:
        axes[0].legend(frameon=False, fontsize=7, loc="upper right")
    if title:
        axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def record_and_spectrum(
    records, path: str | os.PathLike | None = None, *, zeta: float = 0.05, periods=None
):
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
    fig, axes = plt.subplots(
        n,
        2,
        figsize=(10, 2.6 * n),
        squeeze=False,
        gridspec_kw=dict(width_ratios=[1.6, 1]),
    )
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


def target_spectrum(spectrum, path: str | os.PathLike | None = None, *, periods=None):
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


def scaled_suite(suite, path: str | os.PathLike | None = None):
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
    ax.plot(
        T,
        suite.fraction * suite.target,
        "k:",
        lw=1.2,
        label=f"{suite.fraction:.0%} of target",
    )
    ax.set_xscale("log")
    ax.set_xlabel("T (s)")
    ax.set_ylabel("Sa/g (5 %)")
    import textwrap

    ax.set_title(
        "\n".join(textwrap.wrap(suite.description, 90)), fontsize=7, loc="left"
    )
    ax.legend(fontsize=8, frameon=False)
    ax.grid(color="0.85", lw=0.5)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


def ida_curves(
    ds, path: str | os.PathLike | None = None, *, quantity: str = "a_c_max_g"
):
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
    ax.set_title(
        f"IDA, {v.shape[0]} records, system {ds.attrs.get('system')}",
        fontsize=9,
        loc="left",
    )
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=130)
    return fig


_DESIGN_STYLES: list[dict[str, Any]] = [
    dict(color="k", lw=1.8, ls="-"),
    dict(color="k", lw=1.4, ls="--"),
    dict(color="k", lw=1.2, ls=":"),
    dict(color="0.55", lw=1.2, ls="-"),
    dict(color="0.55", lw=1.2, ls="--"),
]


def fragility_curves(
    curves: dict,
    path: str | os.PathLike | None = None,
    *,
    im_label="IM (g)",
    im_max=None,
):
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
    from .assess._fragility import normal_cdf

    fig, ax = plt.subplots(figsize=(6.4, 4))
    top = im_max or max(float(np.max(c.im)) for c in curves.values())
    x = np.linspace(top / 400, top, 400)
    markers = "osv^D" * 4
    for (name, c), st, mk in zip(
        curves.items(), _DESIGN_STYLES * 4, markers, strict=False
    ):
        frac = c.exceed.mean(axis=0)
        lab = f"{name}: {c.limit.quantity} > {c.limit.threshold:g}"
        if c.fragility is not None:
            f = c.fragility
            ax.plot(
                x,
                normal_cdf(np.log(x / f.theta) / f.beta),
                **st,
                label=f"{lab} (median {f.theta:.3g}, beta {f.beta:.2f})",
            )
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
