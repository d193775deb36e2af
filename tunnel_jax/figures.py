"""One recipe per figure of the paper, with the parameters of the captions and of
`../shared/paper/NOTES.md` where the captions are silent.

Records are found by file name in a records folder (`--records-dir` or the
`TUNNEL_JAX_RECORDS` environment variable); see `RECORDS` for the accepted names.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import plot
from .ground._motion import Harmonic
from .ground._paper_records import RecordNotFound, find_record
from .model._devices import hysteresis_loop
from .model._params import Design, ParameterError, Structure
from .solve._adaptive import simulate
from .studies._linear import linear_amplitudes
from .studies._refine import fill, pass_size, refine_omegas
from .systems._model import SystemName


__all__ = [
    "EXTRA_FILES",
    "FIGURES",
    "figure_files",
    "make_figure",
]


# ----------------------------------------------------------------- progress
def _quiet(text: str) -> None:
    """The default `stage` of a recipe: no progress lines."""


# ----------------------------------------------------------------- helpers
def _axis(lo: float, hi: float, n: int) -> np.ndarray:
    return np.linspace(lo, hi, max(int(n), 2))


def _draw_maps(datasets, labels, title, path):
    """Rows of map pairs (a_c/g left, u2/(2 l_x) right) with one colour range per
    column shared by all rows (`plot.colour_limits`), panel letters (a), (b), ...
    on the rows."""
    import matplotlib.pyplot as plt

    variables = ("a_c_max_g", "u2_norm")
    limits = {v: plot.colour_limits(datasets, v) for v in variables}
    fig, axes = plt.subplots(
        len(datasets), 2, figsize=(7.2, 3.15 * len(datasets)), squeeze=False
    )
    for k, (ax_row, ds, label) in enumerate(zip(axes, datasets, labels, strict=True)):
        # a range shared by rows that differ (Fig. 15: T_is = 2 s and 3 s) leaves
        # one row a few shades: more levels keep its contours readable
        plot.performance_map(
            ds, axes=ax_row, variables=variables, limits=limits, levels=20
        )
        ax_row[0].set_title(f"({'abcdefgh'[k]}) {label}", fontsize=9, loc="left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    plot.keep_inside(fig)
    fig.savefig(path, dpi=200)
    plt.close(fig)


def _map_pair(record, structure, design, x, y, title, path, *, stage=_quiet, **kw):
    """Hardening and softening rows (or whatever `rows` gives) of map pairs."""
    from .studies._maps import performance_map

    rows = kw.pop("rows")
    datasets = []
    for k, (label, d) in enumerate(rows):
        stage(f"map {k + 1}/{len(rows)} ({label}, {len(x[1])} x {len(y[1])} points)")
        datasets.append(
            performance_map(structure, d, record, x, y, progress=False, **kw)
        )
    _draw_maps(datasets, [label for label, _ in rows], title, path)
    return datasets


def _hard_soft(design: Design) -> list[tuple[str, Design]]:
    return [
        (r"hardening, $\beta = -0.5$", design.replace(beta=-0.5)),
        (r"softening, $\beta = +0.5$", design.replace(beta=0.5)),
    ]


MAP_DESIGN = dict(eta_h=0.1, u_y=0.2, zeta_is=0.1, zeta_h=0.0, psi=0.0, gamma=0.25)


# ------------------------------------------------------------------ recipes
def fig2(out: Path, n: int, records: Path | None, stage=_quiet):
    """Bouc-Wen loops, Delta_h = 2 u_y sin t, u_y = 0.1 m: roles of gamma and beta."""
    import matplotlib.pyplot as plt

    u_y = 0.1
    ts = np.linspace(0.0, 6 * np.pi, max(300, 75 * n))
    keep = ts >= 4 * np.pi  # the third cycle, once the loop has stabilised
    panels = [
        (
            "(a) hardening, beta = -0.75",
            [(-0.75, g) for g in (0.1, 0.25, 0.5)],
            "gamma",
        ),
        ("(b) softening, beta = +0.75", [(0.75, g) for g in (0.1, 0.25, 0.5)], "gamma"),
        ("(c) gamma = 0.25", [(b, 0.25) for b in (-0.75, -0.25, 0.25, 0.75)], "beta"),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8))
    for ax, (title, cases, which) in zip(axes, panels, strict=True):
        for k, (beta, gamma) in enumerate(cases):
            delta, _, F = hysteresis_loop(ts, 2 * u_y, beta=beta, gamma=gamma, u_y=u_y)
            lab = f"{which} = {gamma if which == 'gamma' else beta:g}"
            ax.plot(
                np.asarray(delta)[keep] / u_y,
                np.asarray(F)[keep] / u_y,
                color=str(0.6 * k / max(len(cases) - 1, 1)),
                lw=1.2,
                label=lab,
            )
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(r"$\Delta_h/u_y$")
        ax.set_ylabel(r"$F_h/F_y$")
        ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


#: passes of `frequency_response` per HMD/HMDI curve of Figs. 8-9: a uniform one,
#: then refinements where the curves bend (`refine_omegas`). Each pass is one call
#: per curve, and a call costs about as much for 32 frequencies as for 20: the
#: time of the figure follows the passes more than the frequencies.
FRF_PASSES = 2


def _adaptive_frf(structure, d, n, extra=()):
    """Frequency-response curves over 0.5-8 rad/s: `(isolated, hmdi, hmd)` curves
    as `(Omega, a_c_max, u2_max)` and the isolated-only resonance.

    The isolated system is linear: its steady-state peaks are the exact transfer
    amplitudes (`linear_amplitudes`, equal to `frequency_response`'s to 1e-4), on a
    dense grid at no cost. The HMD and HMDI: `FRF_PASSES` passes of about 3n/4
    frequencies each, the first uniform (with `extra`), each next one where their
    four curves bend on the printed panels (`refine_omegas`, the a_c curves and the
    u2 curves each on their common scale). Every pass has the same number of
    frequencies, so that one compiled solve serves them all.
    """
    import xarray as xr

    from .studies._frequency import frequency_response
    from .systems._model import Model

    def run(omegas):
        hmdi = frequency_response(structure, d, omegas, systems=("hmdi",))
        hmd = frequency_response(
            structure, d.replace(eta_I=0.0), omegas, systems=("hmdi",)
        )
        return hmdi, hmd

    size = pass_size(n)
    extra = np.asarray(extra, float)
    omegas = np.union1d(_axis(0.5, 8.0, size - extra.size), extra)
    omegas = np.union1d(omegas, fill(omegas, [], size - omegas.size))
    dense = np.union1d(_axis(0.5, 8.0, 400), omegas)
    a_c, u2 = linear_amplitudes(Model(structure, d, "isolated"), dense)
    runs = [run(omegas)]
    for _ in range(FRF_PASSES - 1):
        hmdi, hmd = (
            xr.concat(
                list(ds),
                dim="Omega",
                data_vars="minimal",
                coords="minimal",
                compat="override",
            ).sortby("Omega")
            for ds in zip(*runs, strict=True)
        )
        w = np.asarray(hmdi["Omega"])
        curves = [
            np.asarray(ds.sel(system="hmdi")[k])
            for k in ("a_c_max", "u2_max")
            for ds in (hmdi, hmd)
        ]
        tops = [np.nanmax([a_c.max(), *curves[0], *curves[1]])] * 2
        tops += [np.nanmax([u2.max(), *curves[2], *curves[3]])] * 2
        new = refine_omegas(w, curves, size, max_peaks=2, tops=tops)
        runs.append(run(fill(w, new, size)))
    hmdi, hmd = (
        xr.concat(
            list(ds),
            dim="Omega",
            data_vars="minimal",
            coords="minimal",
            compat="override",
        ).sortby("Omega")
        for ds in zip(*runs, strict=True)
    )
    res = float(np.asarray(hmdi["isolated_resonance"]))
    return (dense, a_c, u2), _curve(hmdi, "hmdi"), _curve(hmd, "hmdi"), res


def _frf_panels(
    out, title, T_is, T_hs, beta, n, structure=None, point=None, *, stage=_quiet
):
    """One column per T_h; `point = (name, Omega, T_h)` marks a point of the paper
    (A of Fig. 8, B of Fig. 9) on the curves of that column."""
    import matplotlib.pyplot as plt

    structure = structure or Structure.content("c1")
    base = Design(T_is=T_is, eta_h=0.2, eta_I=0.3, beta=beta, u_y=0.3, **_fixed())
    fig, axes = plt.subplots(
        2, len(T_hs), figsize=(7.2, 4.6), squeeze=False, sharex=True, sharey="row"
    )
    for col, T_h in enumerate(T_hs):
        stage(f"{title}: frequency response {col + 1}/{len(T_hs)} (T_h = {T_h:g} s)")
        d = base.replace(T_h=T_h)
        here = point is not None and np.isclose(point[2], T_h)
        iso, hmdi, hmd, res = _adaptive_frf(
            structure, d, n, extra=[point[1]] if here else []
        )
        curves = {"isolated": iso, "hmd": hmd, "hmdi": hmdi}
        plot.frequency_response(
            curves,
            axes=axes[:, col],
            resonance=res,
            title=rf"$T_h$ = {T_h:g} s",
            points={point[0]: point[1]} if here else None,
            legend=col == 0,
        )
        if col:
            for ax in axes[:, col]:
                ax.set_ylabel("")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=200)
    plt.close(fig)


def _fixed():
    return dict(zeta_is=0.1, zeta_h=0.0, psi=0.0, A=1.0, gamma=0.25, n=1.0)


def _curve(ds, system):
    sub = ds.sel(system=system)
    u2 = np.asarray(sub["u2_max"]) if "u2_max" in sub else None
    return np.asarray(ds["Omega"]), np.asarray(sub["a_c_max"]), u2


def fig7(out: Path, n: int, records: Path | None, stage=_quiet):
    """FRCs of a_c: isolated (thick) vs non-isolated (thin) for three soils (both
    systems are linear: exact transfer functions)."""
    import matplotlib.pyplot as plt

    from .systems._model import Model

    omegas = np.geomspace(0.5, 300.0, max(int(n), 3) * 5)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    grays = ("0.0", "0.35", "0.65")
    for K, gray in zip((16_667e3, 166_667e3, 1_666_667e3), grays, strict=True):
        s = Structure.content("c1", K=K)
        lab = f"K = {K / 1e3:,.0f} kN/m$^3$"
        pairs: tuple[tuple[SystemName, float], ...] = (
            ("fixed", 0.8),
            ("isolated", 2.2),
        )
        for system, lw in pairs:
            a_c, _ = linear_amplitudes(Model(s, Design(T_is=2.0), system), omegas)
            name = Model(s, Design(), system).system.label.split()[0]
            ax.loglog(omegas, a_c / 9.81, color=gray, lw=lw, label=f"{name}, {lab}")
    ax.set_xlabel(r"$\Omega$ (rad/s)")
    ax.set_ylabel(r"max $a_c/g$ (a = 0.1 g)")
    ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


#: the points of Fig. 10 on the curves of Figs. 8a and 9a: (name, Omega, T_h), T_is =
#: 2 s. A: hardening, T_h = 1.5 s (NOTES.md: the best column). B: softening, T_h =
#: 1.5 s, the middle column of Fig. 9a, where Sect. 5.2 puts it ("middle graph in the
#: first row of Fig. 9"), as the reproduction report's reading `PAPER` does
#: (NOTES.md's 1.0 s, the best column, is its reading "B-at-1.0s").
POINTS = {"A": ("A", 3.1, 1.5), "B": ("B", 3.0, 1.5)}


def fig8(out, n, records, stage=_quiet):
    """FRCs, hardening (beta = -0.5): (a) T_is = 2 s, (b) T_is = 3 s in one PNG each."""
    _frf_panels(
        out.with_name(out.stem + "a.png"),
        r"Fig. 8 (a): hardening ($\beta = -0.5$), $T_{is}$ = 2 s",
        2.0,
        (1.5, 2.0, 2.5),
        -0.5,
        n,
        point=POINTS["A"],
        stage=stage,
    )
    _frf_panels(
        out,
        r"Fig. 8 (b): hardening ($\beta = -0.5$), $T_{is}$ = 3 s",
        3.0,
        (2.5, 3.0, 3.5),
        -0.5,
        n,
        stage=stage,
    )


def fig9(out, n, records, stage=_quiet):
    """FRCs, softening (beta = +0.5, NOTES.md): (a) T_is = 2 s, (b) T_is = 3 s."""
    _frf_panels(
        out.with_name(out.stem + "a.png"),
        r"Fig. 9 (a): softening ($\beta = +0.5$), $T_{is}$ = 2 s",
        2.0,
        (1.0, 1.5, 2.0),
        0.5,
        n,
        point=POINTS["B"],
        stage=stage,
    )
    _frf_panels(
        out,
        r"Fig. 9 (b): softening ($\beta = +0.5$), $T_{is}$ = 3 s",
        3.0,
        (2.0, 2.5, 3.0),
        0.5,
        n,
        stage=stage,
    )


def fig10(out, n, records, stage=_quiet):
    """Time histories at point A (Omega = 3.1, hardening, T_h = 1.5 s) and B
    (Omega = 3.0, softening, T_h = 1.5 s), T_is = 2 s, content c1 (`POINTS`)."""
    import matplotlib.pyplot as plt

    s = Structure.content("c1")
    points = [
        ("A", POINTS["A"][1], -0.5, POINTS["A"][2]),
        ("B", POINTS["B"][1], 0.5, POINTS["B"][2]),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(13, 6))
    t_end = 60.0
    for row, (name, omega, beta, T_h) in zip(axes, points, strict=True):
        stage(f"time histories at point {name}")
        d = Design(T_is=2.0, T_h=T_h, eta_h=0.2, eta_I=0.3, beta=beta, u_y=0.3)
        ground = Harmonic(omega)
        runs = {
            "isolated": simulate(s, d, ground, "isolated", t_end=t_end),
            "hmd": simulate(s, d.replace(eta_I=0.0), ground, "hmdi", t_end=t_end),
            "hmdi": simulate(s, d, ground, "hmdi", t_end=t_end),
        }
        for label, th in runs.items():
            st = plot.STYLES[label]
            row[0].plot(th.t, np.asarray(th.outputs["a_c"]) / 9.81, **st)
            row[1].plot(th.t, th.outputs["u2"], **st)
        row[2].plot(runs["hmdi"].t, runs["hmdi"].outputs["u2"], "k", lw=1.8, label="u2")
        row[2].plot(
            runs["hmdi"].t, runs["hmdi"].outputs["u_h"], "0.5", lw=0.8, label="u_h"
        )
        row[0].set_title(
            rf"point {name}: $\Omega$ = {omega} rad/s, $T_h$ = {T_h} s", fontsize=9
        )
        row[0].set_ylabel(r"$a_c/g$")
        row[1].set_ylabel(r"$u_2$ (m)")
        row[2].set_ylabel("m")
        for ax in row:
            ax.set_xlim(t_end - 6 * 2 * np.pi / omega, t_end)
        # legends above the curves they explain, not on them
        for ax in (row[0], row[2]):
            ax.legend(
                fontsize=7,
                frameon=False,
                ncol=3,
                loc="lower left",
                bbox_to_anchor=(0.0, 1.0),
                borderaxespad=0.2,
            )
            ax.set_title(ax.get_title(), pad=16, fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def fig11(out, n, records, stage=_quiet):
    """The records and their 5 % pseudo-acceleration spectra (those available)."""
    recs, missing = [], []
    for name in ("christchurch", "kobe", "parkfield"):
        try:
            recs.append(find_record(name, records))
        except RecordNotFound as e:
            missing.append(str(e))
    if not recs:
        raise RecordNotFound(" ".join(missing))
    plot.record_and_spectrum(recs, out)
    return missing


def fig12(out, n, records, T_is=2.0, title="Fig. 12", stage=_quiet):
    """T_h-eta_I maps under Kobe, T_is = 2 s, content c2, hardening and softening."""
    lo, hi = (0.5, 3.0) if T_is == 2.0 else (1.0, 4.0)
    d = Design(T_is=T_is, **MAP_DESIGN)
    return _map_pair(
        find_record("kobe", records),
        Structure.content("c2"),
        d,
        ("T_h", _axis(lo, hi, n)),
        ("eta_I", _axis(0.0, 0.5, n)),
        rf"{title}: $T_h$–$\eta_I$, Kobe, $T_{{is}}$ = {T_is:g} s",
        out,
        rows=_hard_soft(d),
        stage=stage,
    )


def fig13(out, n, records, stage=_quiet):
    """As Fig. 12 with T_is = 3 s (T_h from 1 to 4 s)."""
    return fig12(out, n, records, T_is=3.0, title="Fig. 13", stage=stage)


def fig14(out, n, records, stage=_quiet):
    """Time histories at the minima A, B (hardening) and C, D (softening) of Fig. 12."""
    import matplotlib.pyplot as plt

    rec = find_record("kobe", records)
    s = Structure.content("c2")
    tmp = out.with_name(out.stem + "_maps.png")
    datasets = fig12(tmp, n, records, stage=stage)
    points = []
    for ds, (label, d), names in zip(
        datasets,
        _hard_soft(Design(**MAP_DESIGN)),
        (("A", "B"), ("C", "D")),
        strict=True,
    ):
        for var, nm in zip(("a_c_max_g", "u2_norm"), names, strict=True):
            T_h = float(ds[f"argmin_{var}_T_h"])
            eta_I = float(ds[f"argmin_{var}_eta_I"])
            points.append((nm, label, d.replace(T_h=T_h, eta_I=eta_I)))
    fig, axes = plt.subplots(4, 3, figsize=(13, 11))
    for row, (nm, label, d) in zip(axes, points, strict=True):
        stage(f"time history at point {nm}")
        th = simulate(s, d, rec)
        row[0].plot(
            th.t, np.asarray(th.outputs["a_c"]) / 9.81, "k", lw=1.4, label="a_c"
        )
        row[0].plot(
            th.t, np.asarray(th.outputs["a_h"]) / 9.81, "0.5", lw=0.6, label="a_h"
        )
        row[1].plot(th.t, th.outputs["u2"], "k", lw=1.4, label="u2")
        row[1].plot(th.t, th.outputs["u_h"], "0.5", lw=0.6, label="u_h")
        plot.hysteresis(th, ax=row[2])
        row[0].set_title(
            f"{nm}: {label}, $T_h$ = {float(d.T_h):.2f} s, "
            rf"$\eta_I$ = {float(d.eta_I):.2f}",
            fontsize=8,
            loc="left",
        )
        row[0].set_ylabel("a/g")
        row[1].set_ylabel("m")
        row[0].legend(fontsize=7, frameon=False)
        row[1].legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def fig15(out, n, records, stage=_quiet):
    """T_h-beta maps under Kobe, eta_I = 0.2: T_is = 2 s (top) and 3 s (bottom)."""
    from .studies._maps import performance_map

    rec = find_record("kobe", records)
    s = Structure.content("c2")
    datasets = []
    for T_is, lo, hi in ((2.0, 0.5, 3.0), (3.0, 1.0, 4.0)):
        d = Design(T_is=T_is, eta_I=0.2, **MAP_DESIGN)
        stage(f"map T_is = {T_is:g} s ({n} x {n} points)")
        datasets.append(
            performance_map(
                s,
                d,
                rec,
                ("T_h", _axis(lo, hi, n)),
                ("beta", _axis(-0.75, 0.75, n)),
                progress=False,
            )
        )
    _draw_maps(
        datasets,
        [r"$T_{is}$ = 2 s", r"$T_{is}$ = 3 s"],
        r"Fig. 15: $T_h$–$\beta$, Kobe, $\eta_I$ = 0.2",
        out,
    )


def fig16(out, n, records, stage=_quiet):
    """T_h-u_y maps under Kobe, eta_I = 0.2, T_is = 2 s, hardening and softening."""
    d = Design(T_is=2.0, eta_I=0.2, **MAP_DESIGN)
    return _map_pair(
        find_record("kobe", records),
        Structure.content("c2"),
        d,
        ("T_h", _axis(0.5, 3.0, n)),
        ("u_y", _axis(0.05, 0.5, n)),
        r"Fig. 16: $T_h$–$u_y$, Kobe, $\eta_I$ = 0.2",
        out,
        rows=_hard_soft(d),
        stage=stage,
    )


def _record_maps(name, title):
    def recipe(out, n, records, stage=_quiet):
        d = Design(T_is=2.0, **MAP_DESIGN)
        return _map_pair(
            find_record(name, records),
            Structure.content("c2"),
            d,
            ("T_h", _axis(0.5, 3.0, n)),
            ("eta_I", _axis(0.0, 0.5, n)),
            title,
            out,
            rows=_hard_soft(d),
            stage=stage,
        )

    recipe.__doc__ = f"{title}: T_h-eta_I maps, T_is = 2 s, hardening and softening."
    return recipe


fig17 = _record_maps("christchurch", r"Fig. 17: $T_h$–$\eta_I$, Christchurch")
fig18 = _record_maps("parkfield", r"Fig. 18: $T_h$–$\eta_I$, Parkfield")

FIGURES: dict[str, Callable] = {
    f"fig{k}": globals()[f"fig{k}"]
    for k in (2, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18)
}


#: files a recipe writes besides `<name>.png`, in the same folder
EXTRA_FILES: dict[str, tuple[str, ...]] = {
    "fig8": ("fig8a.png",),
    "fig9": ("fig9a.png",),
    "fig14": ("fig14_maps.png",),
}


def figure_files(name: str, out_dir: str | os.PathLike = ".") -> list[Path]:
    """Every file `make_figure(name, out_dir)` writes: `<name>.png` and the
    extra panels (`EXTRA_FILES`, e.g. fig8a.png for fig8)."""
    folder = Path(out_dir)
    return [folder / f for f in (*EXTRA_FILES.get(name, ()), f"{name}.png")]


def make_figure(
    name: str,
    out_dir: str | os.PathLike = ".",
    *,
    resolution: int = 41,
    records_dir_: str | os.PathLike | None = None,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Draw one figure of the paper to `<out_dir>/<name>.png`.

    **Arguments:**

    - `name`: `"fig2"`, `"fig7"`, ..., `"fig18"`.
    - `out_dir`: output folder.
    - `resolution`: grid points per map axis, or frequencies per curve.
    - `records_dir_`: the records folder (default `$TUNNEL_JAX_RECORDS` or
      `../shared/records`).
    - `progress`: called with a line of text at each stage (each map, each set of
      curves), e.g. `print`.

    **Returns:** the PNG path (`figure_files` lists every file written).
    """
    if name not in FIGURES:
        raise ParameterError(
            f"figure {name!r} is unknown: use one of {', '.join(FIGURES)}."
        )
    if int(resolution) < 2:
        raise ParameterError(f"resolution = {resolution!r} must be an integer >= 2.")
    out = Path(out_dir) / f"{name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    FIGURES[name](out, int(resolution), records_dir_, stage=progress or _quiet)
    return out
