"""Where to add frequencies to sampled response curves so that they print without
corners: the sagitta of the polyline on the printed panel, peaks cut at their
parabola's vertex (`refine_omegas`), and passes of equal size (`pass_size`,
`fill`) so that one compiled solve serves every pass."""

from __future__ import annotations

import numpy as np


__all__ = ["PANEL_PX", "fill", "pass_size", "refine_omegas"]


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
        c2 = (x[2] * (y[1] - y[0]) + x[1] * (y[0] - y[2]) + x[0] * (y[2] - y[1])) / den
        c1 = (
            x[2] ** 2 * (y[0] - y[1])
            + x[1] ** 2 * (y[2] - y[0])
            + x[0] ** 2 * (y[1] - y[2])
        ) / den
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


def pass_size(n: int) -> int:
    """Frequencies per pass of `figures._adaptive_frf` for `n` per curve: about 3n/4, even
    (a whole number per device on 2 devices); 32 for n = 41."""
    return max(2 * ((3 * n + 7) // 8), 4)


def fill(done, new, size: int) -> np.ndarray:
    """`new` (sorted, none in `done`) completed to `size` frequencies with the
    middles of the widest gaps left among `done` and `new` (and cut to `size`)."""
    new = list(np.sort(np.asarray(new, float))[:size])
    while len(new) < size:
        w = np.union1d(done, new)
        k = int(np.argmax(np.diff(w)))
        new.append(0.5 * (w[k] + w[k + 1]))
    return np.sort(np.asarray(new))
