"""One recipe per figure of the paper, with the parameters of the captions and of
`../shared/paper/NOTES.md` where the captions are silent.

Records are found by file name in a records folder (`--records-dir` or the
`TUNNEL_JAX_RECORDS` environment variable); see `RECORDS` for the accepted names.
"""

from __future__ import annotations

import fnmatch
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import plot
from .ground._motion import Harmonic, Record
from .ground.records import read_record
from .model._devices import hysteresis_loop
from .model._params import Design, ParameterError, Structure
from .solve._adaptive import simulate
from .systems._model import SystemName


__all__ = [
    "EXTRA_FILES",
    "FIGURES",
    "RECORDS",
    "RecordNotFound",
    "figure_files",
    "find_record",
    "make_figure",
    "refine_omegas",
]


class RecordNotFound(FileNotFoundError):
    """A record needed by a figure is not in the records folder."""


# name -> (accepted file patterns with their reader arguments, where to get it)
RECORDS: dict[str, tuple[list[tuple[str, dict]], str]] = {
    "kobe": (
        [
            ("kobe_takarazuka_000*.txt", dict(dt=0.01, units="cm/s2")),
            ("*KOBE*TAZ000*.AT2", {}),
            ("*TAZ000*.AT2", {}),
        ],
        "Kobe 1995, Takarazuka, component 000: PEER NGA-West2 RSN 1119 "
        "(RSN1119_KOBE_TAZ000.AT2, https://ngawest2.berkeley.edu, free account), or "
        "SLAMMER's records/Kobe, Japan 1995/TAZ-000 saved as "
        "kobe_takarazuka_000.txt (cm/s^2, dt = 0.01 s)",
    ),
    "parkfield": (
        [
            ("parkfield_cholame2_065*.txt", dict(dt=0.01, units="g")),
            ("*PARKF*C02065*.AT2", {}),
            ("*C02065*.AT2", {}),
        ],
        "Parkfield 1966, Cholame-Shandon array no. 2, component 065: PEER record "
        "PARKF/C02065 (*_PARKF_C02065.AT2 from https://ngawest2.berkeley.edu), or "
        "SLAMMER's records/Parkfield 1966/C02-065 saved as "
        "parkfield_cholame2_065.txt (g, dt = 0.01 s)",
    ),
    "christchurch": (
        [
            ("*CCHURCH*REHS*.AT2", {}),
            ("*REHS*.AT2", {}),
            ("20110221_235142_REHS*.V2A", dict(component="N02E")),
        ],
        "Christchurch 22 Feb 2011, Resthaven (REHS): PEER NGA-West2 RSN 8123 "
        "(RSN8123_CCHURCH_REHSN02E.AT2, https://ngawest2.berkeley.edu, free account) "
        "or GeoNet's Volume 2 file 20110221_235142_REHS*.V2A of event 3468575 "
        "(https://www.geonet.org.nz/data/types/strong_motion); the 2016 REHS record is "
        "a different earthquake and is not accepted",
    ),
}


def records_dir(path: str | os.PathLike | None = None) -> Path:
    """The records folder: `path`, else $TUNNEL_JAX_RECORDS, else the first
    `shared/records` found in the working directory or one of its parents."""
    if path is None:
        path = os.environ.get("TUNNEL_JAX_RECORDS")
    if path is None:
        for folder in (Path.cwd(), *Path.cwd().parents):
            if (folder / "shared" / "records").is_dir():
                return folder / "shared" / "records"
        return Path.cwd() / "shared" / "records"
    return Path(path)


def find_record(name: str, folder: str | os.PathLike | None = None) -> Record:
    """Load the paper's record `name` ("kobe", "parkfield", "christchurch").

    **Returns:** the `Record`. Raises `RecordNotFound` saying which record to get and
    where when no accepted file name is in the folder.
    """
    if name not in RECORDS:
        raise ParameterError(
            f"record {name!r} is unknown: use one of {', '.join(RECORDS)}."
        )
    folder = records_dir(folder)
    patterns, where = RECORDS[name]
    files = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    for pattern, kwargs in patterns:
        hits = [f for f in files if fnmatch.fnmatch(f, pattern)]
        if hits:
            return read_record(folder / hits[0], **kwargs)
    accepted = ", ".join(p for p, _ in patterns)
    raise RecordNotFound(
        f"the {name} record is not in {folder} (accepted names: {accepted}). "
        f"Get it: {where}. Point --records-dir (or TUNNEL_JAX_RECORDS) at its folder."
    )


# ----------------------------------------------------------------- progress
# Set by `make_figure` for the time of one figure: called with a stage line.
_progress: Callable[[str], None] | None = None


def _stage(text: str) -> None:
    if _progress is not None:
        _progress(text)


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
    fig, axes = plt.subplots(len(datasets), 2, figsize=(7.2, 3.15 * len(datasets)),
                             squeeze=False)  # fmt: skip
    for k, (ax_row, ds, label) in enumerate(zip(axes, datasets, labels, strict=True)):
        # a range shared by rows that differ (Fig. 15: T_is = 2 s and 3 s) leaves
        # one row a few shades: more levels keep its contours readable
        plot.performance_map(ds, axes=ax_row, variables=variables, limits=limits,
                             levels=20)  # fmt: skip
        ax_row[0].set_title(f"({'abcdefgh'[k]}) {label}", fontsize=9, loc="left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    plot.keep_inside(fig)
    fig.savefig(path, dpi=200)
    plt.close(fig)


def _map_pair(record, structure, design, x, y, title, path, **kw):
    """Hardening and softening rows (or whatever `rows` gives) of map pairs."""
    from .studies._maps import performance_map

    rows = kw.pop("rows")
    datasets = []
    for k, (label, d) in enumerate(rows):
        _stage(f"map {k + 1}/{len(rows)} ({label}, {len(x[1])} x {len(y[1])} points)")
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
def fig2(out: Path, n: int, records: Path | None):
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
            ax.plot(np.asarray(delta)[keep] / u_y, np.asarray(F)[keep] / u_y,
                    color=str(0.6 * k / max(len(cases) - 1, 1)), lw=1.2, label=lab)  # fmt: skip
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(r"$\Delta_h/u_y$")
        ax.set_ylabel(r"$F_h/F_y$")
        ax.legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


#: (width, height) in pixels of one curve panel of Figs. 8-9 as printed: 7.2 in wide,
#: three columns, 200 dpi (`_frf_panels`).
PANEL_PX = (400.0, 320.0)


def refine_omegas(
    omegas,
    curves,
    n_new: int,
    *,
    max_peaks: int = 4,
    min_height: float = 0.2,
    tops=None,
    size: tuple[float, float] = PANEL_PX,
    min_width: float = 0.5,
) -> np.ndarray:
    """New frequencies where sampled response curves bend, so that a second pass
    draws them without corners at print size and does not cut their peaks flat.

    Each curve is placed in a panel of `size` pixels (Omega over the range of
    `omegas` across, 0 to its `top` up). A polyline through samples deviates from
    the smooth curve between two samples by about `L theta / 8` pixels (the sagitta
    of an arc of chord `L` turning by `theta`), with `L` the segment's length on
    screen and `theta` the larger turning angle at its two ends; splitting a segment
    into `m` parts divides that by `m^2`. The `n_new` frequencies go, one by one,
    to the segment (over all curves) of the largest remaining deviation, split into
    equal parts; a part is never narrower than `min_width` pixels across (a jump of
    a nonlinear curve stays a steep segment). A segment that holds the vertex of
    the parabola through a local maximum and its neighbours (the `max_peaks`
    highest maxima of each curve, down to `min_height` of its top; a maximum at an
    end of the range counts) is cut at that vertex first, so that the top of a
    resonance is sampled where it is.

    **Arguments:**

    - `omegas`: the increasing frequencies the curves were sampled at (rad/s).
    - `curves`: response arrays over `omegas` (NaN is ignored).
    - `n_new`: how many frequencies to add (all are used while a segment can be
      split).
    - `max_peaks`: local maxima per curve whose parabola vertex is sampled.
    - `min_height`: only maxima at least this fraction of the curve's top.
    - `tops`: the value at the top of each curve's panel (without it: the curve's
      maximum), e.g. one value for curves drawn on the same axes.
    - `size`: (width, height) of a panel in pixels; default `PANEL_PX`.
    - `min_width`: the narrowest part of a segment (pixels across).

    **Returns:** the new frequencies, sorted, none equal to one of `omegas` (call
    `frequency_response` with them and merge).
    """
    w = np.asarray(omegas, dtype=float)
    if w.size < 2 or n_new < 1:
        return np.array([])
    width, height = (float(v) for v in size)
    x = (w - w[0]) / (w[-1] - w[0]) * width
    dx = np.diff(x)
    err = np.zeros(w.size - 1)  # the deviation of each segment, worst curve
    cuts: dict[int, float] = {}  # segment -> the vertex of a peak inside it
    tops = [None] * len(curves) if tops is None else list(tops)
    for c, top in zip(curves, tops, strict=True):
        c = np.asarray(c, dtype=float)
        ok = np.isfinite(c)
        if c.shape != w.shape or ok.sum() < 2:
            continue
        top = float(np.max(c[ok])) if top is None else float(top)
        y = np.where(ok, c, np.nan) / (top if top > 0 else 1.0) * height
        err = np.fmax(err, _segment_deviation(x, y))
        for j, v in _peak_vertices(w, c, max_peaks, min_height):
            cuts.setdefault(j, v)
    err = np.where(np.isfinite(err), err, 0.0)
    parts = np.ones(w.size - 1, dtype=int)
    inner: dict[int, list[float]] = {}
    for j, v in sorted(cuts.items(), key=lambda jv: -err[jv[0]])[:n_new]:
        inner[j] = [v]  # the peak's vertex: one of the segment's new points
        parts[j] = 2
    for _ in range(n_new - len(inner)):
        room = dx / (parts + 1) >= min_width
        if not room.any():
            break
        score = np.where(room, err / parts**2, -np.inf)  # the deviation left
        if score.max() <= 0:  # nothing bends: the widest parts
            score = np.where(room, dx / parts, -np.inf)
        j = int(np.argmax(score))
        parts[j] += 1
        inner.setdefault(j, [])
    points: list[float] = []
    for j in inner:
        points.extend(_split(float(w[j]), float(w[j + 1]), inner[j], int(parts[j]) - 1))
    new = np.unique(np.asarray(points, dtype=float))
    return new[~np.isclose(new[:, None], w[None, :], rtol=0, atol=1e-9).any(axis=1)]


def _segment_deviation(x, y) -> np.ndarray:
    """For a polyline through (x, y) in pixels: how far (pixels) the smooth curve
    may be from each segment, `L max(theta_left, theta_right) / 8` (NaN where a
    sample is missing; an end vertex does not turn)."""
    d = np.stack([np.diff(x), np.diff(y)], axis=1)
    length = np.hypot(d[:, 0], d[:, 1])
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.sum(d[:-1] * d[1:], axis=1)
    theta = np.concatenate([[0.0], np.abs(np.arctan2(cross, dot)), [0.0]])
    theta = np.where(np.isfinite(theta), theta, 0.0)
    return length * np.maximum(theta[:-1], theta[1:]) / 8


def _peak_vertices(w, c, max_peaks, min_height) -> list[tuple[int, float]]:
    """(segment, Omega) of the vertex of the parabola through each local maximum
    and its neighbours, the highest `max_peaks` down to `min_height` of the top;
    a maximum at an end of the range gives the middle of its end segment."""
    v = np.where(np.isfinite(c), c, -np.inf)
    if w.size < 3 or not np.isfinite(v).any():
        return []
    i = np.arange(1, w.size - 1)
    peaks = i[(v[i] >= v[i - 1]) & (v[i] >= v[i + 1]) & np.isfinite(v[i])]
    if v[0] > v[1]:  # rising towards the lower end of the range
        peaks = np.append(peaks, 0)
    if v[-1] > v[-2]:
        peaks = np.append(peaks, w.size - 1)
    peaks = peaks[v[peaks] >= min_height * np.max(v[np.isfinite(v)])]
    out = []
    for k in peaks[np.argsort(v[peaks])[::-1][:max_peaks]]:
        if k == 0 or k == w.size - 1:
            j = 0 if k == 0 else w.size - 2
            out.append((j, float(0.5 * (w[j] + w[j + 1]))))
            continue
        x, y = w[k - 1 : k + 2], v[k - 1 : k + 2]
        den = (x[0] - x[1]) * (x[0] - x[2]) * (x[1] - x[2])
        c2 = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2])
              + x[0] * (y[2] - y[1])) / den  # fmt: skip
        c1 = (x[2] ** 2 * (y[0] - y[1]) + x[1] ** 2 * (y[2] - y[0])
              + x[0] ** 2 * (y[1] - y[2])) / den  # fmt: skip
        top = -c1 / (2 * c2) if c2 < 0 else w[k]
        # inside the segment on the vertex's side of the sample, off its ends
        j = k - 1 if top < w[k] else k
        lo, hi = w[j], w[j + 1]
        top = min(max(top, lo + 0.05 * (hi - lo)), hi - 0.05 * (hi - lo))
        out.append((int(j), float(top)))
    return out


def _split(lo: float, hi: float, fixed: list[float], n: int) -> list[float]:
    """`n` points inside (lo, hi): `fixed`, and the others shared among the gaps
    that `fixed` leaves in proportion to their widths, evenly inside each."""
    edges = np.array([lo, *sorted(fixed), hi])
    gaps = np.diff(edges)
    count = np.zeros(gaps.size, dtype=int)
    for _ in range(n - len(fixed)):
        count[np.argmax(gaps / (count + 1))] += 1
    out = list(fixed)
    for a, b, k in zip(edges[:-1], edges[1:], count, strict=True):
        out.extend(np.linspace(a, b, k + 2)[1:-1])
    return out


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

    size = _pass_size(n)
    extra = np.asarray(extra, float)
    omegas = np.union1d(_axis(0.5, 8.0, size - extra.size), extra)
    omegas = np.union1d(omegas, _fill(omegas, [], size - omegas.size))
    dense = np.union1d(_axis(0.5, 8.0, 400), omegas)
    a_c, u2 = linear_amplitudes(Model(structure, d, "isolated"), dense)
    runs = [run(omegas)]
    for _ in range(FRF_PASSES - 1):
        hmdi, hmd = (xr.concat(list(ds), dim="Omega", data_vars="minimal",
                               coords="minimal", compat="override").sortby("Omega")
                     for ds in zip(*runs, strict=True))  # fmt: skip
        w = np.asarray(hmdi["Omega"])
        curves = [np.asarray(ds.sel(system="hmdi")[k]) for k in ("a_c_max", "u2_max")
                  for ds in (hmdi, hmd)]  # fmt: skip
        tops = [np.nanmax([a_c.max(), *curves[0], *curves[1]])] * 2
        tops += [np.nanmax([u2.max(), *curves[2], *curves[3]])] * 2
        new = refine_omegas(w, curves, size, max_peaks=2, tops=tops)
        runs.append(run(_fill(w, new, size)))
    hmdi, hmd = (xr.concat(list(ds), dim="Omega", data_vars="minimal",
                           coords="minimal", compat="override").sortby("Omega")
                 for ds in zip(*runs, strict=True))  # fmt: skip
    res = float(np.asarray(hmdi["isolated_resonance"]))
    return (dense, a_c, u2), _curve(hmdi, "hmdi"), _curve(hmd, "hmdi"), res


def _pass_size(n: int) -> int:
    """Frequencies per pass of `_adaptive_frf` for `n` per curve: about 3n/4, even
    (a whole number per device on 2 devices); 32 for n = 41."""
    return max(2 * ((3 * n + 7) // 8), 4)


def _fill(done, new, size: int) -> np.ndarray:
    """`new` (sorted, none in `done`) completed to `size` frequencies with the
    middles of the widest gaps left among `done` and `new` (and cut to `size`)."""
    new = list(np.sort(np.asarray(new, float))[:size])
    while len(new) < size:
        w = np.union1d(done, new)
        k = int(np.argmax(np.diff(w)))
        new.append(0.5 * (w[k] + w[k + 1]))
    return np.sort(np.asarray(new))


def _frf_panels(out, title, T_is, T_hs, beta, n, structure=None, point=None):
    """One column per T_h; `point = (name, Omega, T_h)` marks a point of the paper
    (A of Fig. 8, B of Fig. 9) on the curves of that column."""
    import matplotlib.pyplot as plt

    structure = structure or Structure.content("c1")
    base = Design(T_is=T_is, eta_h=0.2, eta_I=0.3, beta=beta, u_y=0.3, **_fixed())
    fig, axes = plt.subplots(2, len(T_hs), figsize=(7.2, 4.6), squeeze=False,
                             sharex=True, sharey="row")  # fmt: skip
    for col, T_h in enumerate(T_hs):
        _stage(f"{title}: frequency response {col + 1}/{len(T_hs)} (T_h = {T_h:g} s)")
        d = base.replace(T_h=T_h)
        here = point is not None and np.isclose(point[2], T_h)
        iso, hmdi, hmd, res = _adaptive_frf(structure, d, n,
                                            extra=[point[1]] if here else [])  # fmt: skip
        curves = {"isolated": iso, "hmd": hmd, "hmdi": hmdi}
        plot.frequency_response(curves, axes=axes[:, col], resonance=res,
                                title=rf"$T_h$ = {T_h:g} s",
                                points={point[0]: point[1]} if here else None,
                                legend=col == 0)  # fmt: skip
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


def linear_amplitudes(model, omegas, a: float = 0.981):
    """Exact steady-state amplitudes of a_c and u2 of a linear system under
    a sin(Omega t) (`tunnel_jax.transfer`).

    **Returns:** `(a_c, u2)` arrays over `omegas` (u2 is None where the system has
    no frame).
    """
    from .studies._linear import transfer

    amps = transfer(model, np.asarray(omegas, dtype=float), a)
    u2 = amps.get("u2")
    return np.abs(np.asarray(amps["a_c"])), (
        None if u2 is None else np.abs(np.asarray(u2))
    )


def fig7(out: Path, n: int, records: Path | None):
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


def fig8(out, n, records):
    """FRCs, hardening (beta = -0.5): (a) T_is = 2 s, (b) T_is = 3 s in one PNG each."""
    _frf_panels(out.with_name(out.stem + "a.png"),
                r"Fig. 8 (a): hardening ($\beta = -0.5$), $T_{is}$ = 2 s", 2.0,
                (1.5, 2.0, 2.5), -0.5, n, point=POINTS["A"])  # fmt: skip
    _frf_panels(out, r"Fig. 8 (b): hardening ($\beta = -0.5$), $T_{is}$ = 3 s", 3.0,
                (2.5, 3.0, 3.5), -0.5, n)  # fmt: skip


def fig9(out, n, records):
    """FRCs, softening (beta = +0.5, NOTES.md): (a) T_is = 2 s, (b) T_is = 3 s."""
    _frf_panels(out.with_name(out.stem + "a.png"),
                r"Fig. 9 (a): softening ($\beta = +0.5$), $T_{is}$ = 2 s", 2.0,
                (1.0, 1.5, 2.0), 0.5, n, point=POINTS["B"])  # fmt: skip
    _frf_panels(out, r"Fig. 9 (b): softening ($\beta = +0.5$), $T_{is}$ = 3 s", 3.0,
                (2.0, 2.5, 3.0), 0.5, n)  # fmt: skip


def fig10(out, n, records):
    """Time histories at point A (Omega = 3.1, hardening, T_h = 1.5 s) and B
    (Omega = 3.0, softening, T_h = 1.5 s), T_is = 2 s, content c1 (`POINTS`)."""
    import matplotlib.pyplot as plt

    s = Structure.content("c1")
    points = [("A", POINTS["A"][1], -0.5, POINTS["A"][2]),
              ("B", POINTS["B"][1], 0.5, POINTS["B"][2])]  # fmt: skip
    fig, axes = plt.subplots(2, 3, figsize=(13, 6))
    t_end = 60.0
    for row, (name, omega, beta, T_h) in zip(axes, points, strict=True):
        _stage(f"time histories at point {name}")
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
            ax.legend(fontsize=7, frameon=False, ncol=3, loc="lower left",
                      bbox_to_anchor=(0.0, 1.0), borderaxespad=0.2)  # fmt: skip
            ax.set_title(ax.get_title(), pad=16, fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def fig11(out, n, records):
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


def fig12(out, n, records, T_is=2.0, title="Fig. 12"):
    """T_h-eta_I maps under Kobe, T_is = 2 s, content c2, hardening and softening."""
    lo, hi = (0.5, 3.0) if T_is == 2.0 else (1.0, 4.0)
    d = Design(T_is=T_is, **MAP_DESIGN)
    return _map_pair(find_record("kobe", records), Structure.content("c2"), d,
                     ("T_h", _axis(lo, hi, n)), ("eta_I", _axis(0.0, 0.5, n)),
                     rf"{title}: $T_h$–$\eta_I$, Kobe, $T_{{is}}$ = {T_is:g} s", out,
                     rows=_hard_soft(d))  # fmt: skip


def fig13(out, n, records):
    """As Fig. 12 with T_is = 3 s (T_h from 1 to 4 s)."""
    return fig12(out, n, records, T_is=3.0, title="Fig. 13")


def fig14(out, n, records):
    """Time histories at the minima A, B (hardening) and C, D (softening) of Fig. 12."""
    import matplotlib.pyplot as plt

    rec = find_record("kobe", records)
    s = Structure.content("c2")
    tmp = out.with_name(out.stem + "_maps.png")
    datasets = fig12(tmp, n, records)
    points = []
    for ds, (label, d), names in zip(datasets, _hard_soft(Design(**MAP_DESIGN)),
                                     (("A", "B"), ("C", "D")), strict=True):  # fmt: skip
        for var, nm in zip(("a_c_max_g", "u2_norm"), names, strict=True):
            T_h = float(ds[f"argmin_{var}_T_h"])
            eta_I = float(ds[f"argmin_{var}_eta_I"])
            points.append((nm, label, d.replace(T_h=T_h, eta_I=eta_I)))
    fig, axes = plt.subplots(4, 3, figsize=(13, 11))
    for row, (nm, label, d) in zip(axes, points, strict=True):
        _stage(f"time history at point {nm}")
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
        row[0].set_title(f"{nm}: {label}, $T_h$ = {float(d.T_h):.2f} s, "
                         rf"$\eta_I$ = {float(d.eta_I):.2f}", fontsize=8,
                         loc="left")  # fmt: skip
        row[0].set_ylabel("a/g")
        row[1].set_ylabel("m")
        row[0].legend(fontsize=7, frameon=False)
        row[1].legend(fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)


def fig15(out, n, records):
    """T_h-beta maps under Kobe, eta_I = 0.2: T_is = 2 s (top) and 3 s (bottom)."""
    from .studies._maps import performance_map

    rec = find_record("kobe", records)
    s = Structure.content("c2")
    datasets = []
    for T_is, lo, hi in ((2.0, 0.5, 3.0), (3.0, 1.0, 4.0)):
        d = Design(T_is=T_is, eta_I=0.2, **MAP_DESIGN)
        _stage(f"map T_is = {T_is:g} s ({n} x {n} points)")
        datasets.append(performance_map(s, d, rec, ("T_h", _axis(lo, hi, n)),
                        ("beta", _axis(-0.75, 0.75, n)), progress=False))  # fmt: skip
    _draw_maps(datasets, [r"$T_{is}$ = 2 s", r"$T_{is}$ = 3 s"],
               r"Fig. 15: $T_h$–$\beta$, Kobe, $\eta_I$ = 0.2", out)  # fmt: skip


def fig16(out, n, records):
    """T_h-u_y maps under Kobe, eta_I = 0.2, T_is = 2 s, hardening and softening."""
    d = Design(T_is=2.0, eta_I=0.2, **MAP_DESIGN)
    return _map_pair(find_record("kobe", records), Structure.content("c2"), d,
                     ("T_h", _axis(0.5, 3.0, n)), ("u_y", _axis(0.05, 0.5, n)),
                     r"Fig. 16: $T_h$–$u_y$, Kobe, $\eta_I$ = 0.2", out, rows=_hard_soft(d))  # fmt: skip


def _record_maps(name, title):
    def recipe(out, n, records):
        d = Design(T_is=2.0, **MAP_DESIGN)
        return _map_pair(find_record(name, records), Structure.content("c2"), d,
                         ("T_h", _axis(0.5, 3.0, n)), ("eta_I", _axis(0.0, 0.5, n)),
                         title, out, rows=_hard_soft(d))  # fmt: skip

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


def make_figure(name: str, out_dir: str | os.PathLike = ".", *, resolution: int = 41,
                records_dir_: str | os.PathLike | None = None,
                progress: Callable[[str], None] | None = None) -> Path:  # fmt: skip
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
    global _progress
    if name not in FIGURES:
        raise ParameterError(
            f"figure {name!r} is unknown: use one of {', '.join(FIGURES)}."
        )
    if int(resolution) < 2:
        raise ParameterError(f"resolution = {resolution!r} must be an integer >= 2.")
    out = Path(out_dir) / f"{name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    _progress = progress
    try:
        FIGURES[name](out, int(resolution), records_dir_)
    finally:
        _progress = None
    return out
