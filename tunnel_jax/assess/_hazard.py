"""Limit-state risk from a fragility and a hazard curve (numpy only).

`HazardCurve`, `read_hazard_curve`, `mean_annual_frequency`,
`probability_of_exceedance`: lambda_LS = int P(LS | im) |d lambda_IM / d im| d im
and P(at least one exceedance in t years) = 1 - exp(-t lambda_LS) (Poisson). The
fragility itself is fitted in `_fragility`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from jaxtyping import ArrayLike, Float

from ..ground._record_text import two_column_rows
from ..model._params import ParameterError
from ._fragility import Fragility, normal_cdf


__all__ = [
    "HazardCurve",
    "mean_annual_frequency",
    "power_law_hazard",
    "probability_of_exceedance",
    "read_hazard_curve",
]


@dataclasses.dataclass(frozen=True, init=False)
class HazardCurve:
    """A hazard curve: annual rate of exceedance lambda(im), log-log interpolated.

    **Fields:** `im` (strictly increasing, > 0), `rate` (annual rates, > 0,
    strictly decreasing), `source` (a label).
    """

    im: np.ndarray
    rate: np.ndarray
    source: str = "hazard"

    def __init__(
        self,
        im: Float[ArrayLike, " n"] | Sequence[float],
        rate: Float[ArrayLike, " n"] | Sequence[float],
        source: str = "hazard",
    ):
        im = np.asarray(im, float)
        rate = np.asarray(rate, float)
        object.__setattr__(self, "im", im)
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "source", source)
        if im.ndim != 1 or im.shape != rate.shape or im.size < 2:
            raise ParameterError(
                f"HazardCurve ({self.source}): im and rate must be 1-D of the same "
                f"length >= 2, got shapes {im.shape} and {rate.shape}."
            )
        for name, arr in (("im", im), ("rate", rate)):
            bad = ~(np.isfinite(arr) & (arr > 0))
            if bad.any():
                k = int(np.flatnonzero(bad)[0])
                raise ParameterError(
                    f"HazardCurve ({self.source}): {name}[{k}] = {float(arr[k])!r} is out of "
                    "range: it must be > 0 and finite."
                )
        i = np.flatnonzero(np.diff(im) <= 0)
        if i.size:
            raise ParameterError(
                f"HazardCurve ({self.source}): im[{i[0] + 1}] = {float(im[i[0] + 1])!r} does "
                "not exceed the previous level; im must be strictly increasing."
            )
        i = np.flatnonzero(np.diff(rate) >= 0)
        if i.size:
            raise ParameterError(
                f"HazardCurve ({self.source}): rate[{i[0] + 1}] = {float(rate[i[0] + 1])!r} "
                f"is not below the previous rate {float(rate[i[0]])!r}; annual rates of "
                "exceedance must decrease strictly with im."
            )

    def save(self, path: str | Path) -> Path:
        """Write the curve as two columns `im, annual_rate` (`read_hazard_curve`
        reads it back).

        **Arguments:** `path`: the text file (e.g. `curve.csv`).

        **Returns:** the path.
        """
        path = Path(path)
        lines = [f"# {self.source}", "# im, annual rate of exceedance (1/year)"]
        lines += [
            f"{x:.17g}, {r:.17g}" for x, r in zip(self.im, self.rate, strict=True)
        ]
        path.write_text("\n".join(lines) + "\n")
        return path

    def __call__(self, im, *, extrapolate: bool = False):
        """lambda(im), log-log interpolation (end slopes beyond the table if
        `extrapolate`, else refused outside it)."""
        x = np.log(np.asarray(im, float))
        xs, ls = np.log(self.im), np.log(self.rate)
        if not extrapolate and (x.min() < xs[0] - 1e-12 or x.max() > xs[-1] + 1e-12):
            raise ParameterError(
                f"im outside the hazard curve's range [{self.im[0]:g}, "
                f"{self.im[-1]:g}] ({self.source}); pass extrapolate=True."
            )
        return np.exp(_loglog(x, xs, ls))


def _loglog(x, xs, ls):
    """Piecewise-linear ln lambda in ln im, continued by the end segments."""
    y = np.interp(x, xs, ls)
    lo_slope = (ls[1] - ls[0]) / (xs[1] - xs[0])
    hi_slope = (ls[-1] - ls[-2]) / (xs[-1] - xs[-2])
    y = np.where(x < xs[0], ls[0] + lo_slope * (x - xs[0]), y)
    return np.where(x > xs[-1], ls[-1] + hi_slope * (x - xs[-1]), y)


def power_law_hazard(
    k0: float, k: float, im=None, *, source: str | None = None
) -> HazardCurve:
    """A power-law hazard curve lambda(im) = k0 im^(-k) (Cornell et al. 2002).

    E.g. an IM of 0.3 g with a 475-year return period and slope k = 3: k0 =
    0.3^3 / 475 = 5.68e-5. With a lognormal fragility (theta, beta) the limit-state
    rate is then k0 theta^(-k) exp(k^2 beta^2 / 2) in closed form.

    **Arguments:**

    - `k0`: the rate at im = 1 (1/year), > 0.
    - `k`: the log-log slope, > 0.
    - `im`: the tabulated levels (> 0, increasing); default 60 log-spaced levels
      from 0.005 to 5.
    - `source`: a label (default the formula).

    **Returns:** a `HazardCurve`.
    """
    for name, v in (("k0", k0), ("k", k)):
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise ParameterError(f"{name} = {v!r} is out of range: it must be > 0.")
    x = np.geomspace(0.005, 5.0, 60) if im is None else np.asarray(im, float)
    label = source or f"power law lambda = {float(k0):g} im^-{float(k):g}"
    return HazardCurve(x, float(k0) * x ** (-float(k)), source=label)


def read_hazard_curve(path: str | Path) -> HazardCurve:
    """Read a hazard curve: two columns im, annual rate of exceedance.

    Blank lines and `#` comments are skipped; whitespace or commas separate the
    columns.

    **Arguments:** `path`: the text file.

    **Returns:** a `HazardCurve` whose `source` is the file name.

    **Raises:** `ParameterError` naming the file and line of a malformed row,
    of a non-increasing im or of a rate that does not decrease.
    """
    path = Path(path)
    if not path.is_file():
        raise ParameterError(f"hazard curve file {str(path)!r} not found.")
    rows: list[tuple[float, float]] = []
    lines: list[int] = []
    for lineno, im, rate in two_column_rows(path, "im  annual_rate", ("im", "rate")):
        if rows and im <= rows[-1][0]:
            raise ParameterError(
                f"{path}:{lineno}: im = {im!r} does not exceed the previous level "
                f"{rows[-1][0]!r} (line {lines[-1]}); im must be strictly increasing."
            )
        if rows and rate >= rows[-1][1]:
            raise ParameterError(
                f"{path}:{lineno}: rate = {rate!r} is not below the previous rate "
                f"{rows[-1][1]!r} (line {lines[-1]}); the hazard curve must decrease "
                "strictly with im (non-monotone rates)."
            )
        rows.append((im, rate))
        lines.append(lineno)
    if len(rows) < 2:
        raise ParameterError(
            f"{path}: at least two rows 'im  annual_rate' are needed, found {len(rows)}."
        )
    a = np.array(rows)
    return HazardCurve(a[:, 0], a[:, 1], source=path.name)


def mean_annual_frequency(
    fragility: Fragility,
    hazard: HazardCurve,
    *,
    extrapolate: bool = True,
    n_grid: int = 20001,
) -> float:
    """Mean annual frequency of exceedance of the limit state.

        lambda_LS = int P(LS | im) |d lambda_IM / d im| d im

    In x = ln im, with ln lambda piecewise linear in x (log-log interpolation,
    slope -k_s on segment s), |d lambda| = k_s lambda dx; the integral is summed
    by the trapezoid rule on `n_grid` points plus the table points, and the part
    above the upper end x_b is P(x_b) lambda(x_b) (P ~ 1 there when
    extrapolating).

    **Arguments:**

    - `fragility`: a `Fragility` (IM in the hazard curve's units).
    - `hazard`: a `HazardCurve`.
    - `extrapolate`: continue the hazard beyond the table with its end segments'
      power laws, over theta exp(+-10 beta) at least (default). If False only the
      tabulated range counts, plus P(im_max) lambda(im_max) above it (a lower
      bound).
    - `n_grid`: integration points, >= 1000.

    **Returns:** lambda_LS (1/year).
    """
    if not isinstance(fragility, Fragility):
        raise ParameterError(
            f"fragility must be a Fragility, got {type(fragility).__name__}."
        )
    if not isinstance(hazard, HazardCurve):
        raise ParameterError(
            f"hazard must be a HazardCurve, got {type(hazard).__name__}."
        )
    if isinstance(n_grid, bool) or not isinstance(n_grid, int) or n_grid < 1000:
        raise ParameterError(
            f"n_grid = {n_grid!r} is out of range: it must be >= 1000."
        )
    xs, ls = np.log(hazard.im), np.log(hazard.rate)
    lt, b = math.log(fragility.theta), fragility.beta
    if extrapolate:
        x_a, x_b = min(xs[0], lt - 10 * b), max(xs[-1], lt + 10 * b)
    else:
        x_a, x_b = xs[0], xs[-1]
    x = np.union1d(np.linspace(x_a, x_b, n_grid), xs[(xs >= x_a) & (xs <= x_b)])
    lam = np.exp(_loglog(x, xs, ls))
    # -d ln lambda / dx on each grid interval (piecewise constant)
    mid = 0.5 * (x[1:] + x[:-1])
    seg = np.clip(np.searchsorted(xs, mid) - 1, 0, xs.size - 2)
    k = -(ls[seg + 1] - ls[seg]) / (xs[seg + 1] - xs[seg])
    P = normal_cdf((x - lt) / b)
    f = P * lam
    # trapezoid of P k lambda over each interval (k constant inside it)
    total = np.sum(k * 0.5 * (f[1:] + f[:-1]) * np.diff(x))
    return float(total + P[-1] * lam[-1])


def probability_of_exceedance(rate, years: float = 50.0):
    """P(at least one exceedance in `years`) = 1 - exp(-years rate) (Poisson).

    **Arguments:** `rate`: annual frequency (>= 0); `years`: > 0 (default 50).

    **Returns:** the probability (float or array).
    """
    r = np.asarray(rate, float)
    if not np.all(np.isfinite(r) & (r >= 0)):
        raise ParameterError(f"rate = {rate!r} is out of range: it must be >= 0.")
    if not (math.isfinite(float(years)) and float(years) > 0):
        raise ParameterError(f"years = {years!r} is out of range: it must be > 0.")
    p = -np.expm1(-float(years) * r)
    return float(p) if p.ndim == 0 else p
