"""Limit states on the peaks of an IDA Dataset: lognormal fragilities by MLE
(multiple-stripe analysis, Baker 2015) with a bootstrap over records, and the
risk under a hazard curve.

A limit state is a peak variable of the IDA (`a_c_max_g`, `u2_norm`,
`stroke_max`, ...) above a threshold (a_c/g above an acceleration limit; u2/(2
l_x) or the stroke above a clearance). A failed run (non-finite response) counts
as an exceedance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model._params import ParameterError
from ._fragility import Fragility, bootstrap_fragility, fit_fragility
from ._hazard import HazardCurve, mean_annual_frequency, probability_of_exceedance


__all__ = [
    "QUANTITIES",
    "LimitState",
    "LimitStateFragility",
    "exceedances",
    "fragilities",
    "parse_limit",
]

#: A fitted beta below this fraction of the log-spacing of the levels is flagged
#: as not resolved by them.
BETA_RESOLVED = 0.1
#: Peak variables a limit state may name.
QUANTITIES = ("a_c_max_g", "a_c_max", "u2_norm", "u2_max", "stroke_max", "u_h_max")


@dataclasses.dataclass(frozen=True)
class LimitState:
    """A peak variable above a threshold, e.g. `LimitState("a_c_max_g", 0.3)`.

    **Fields:** `quantity` (one of `QUANTITIES`), `threshold` (> 0, in the
    variable's units: g for a_c_max_g, 1 for u2_norm, m for stroke_max).
    """

    quantity: str
    threshold: float

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise ParameterError(
                f"limit state quantity {self.quantity!r} is unknown: use one of "
                f"{', '.join(QUANTITIES)}."
            )
        t = float(self.threshold)
        if not (math.isfinite(t) and t > 0):
            raise ParameterError(
                f"limit state {self.quantity}: threshold = {self.threshold!r} is out "
                "of range: it must be > 0 and finite."
            )


def parse_limit(text: str) -> LimitState:
    """`"a_c_max_g=0.3"` -> `LimitState("a_c_max_g", 0.3)`."""
    if "=" not in text:
        raise ParameterError(
            f"limit {text!r}: expected QUANTITY=THRESHOLD, e.g. a_c_max_g=0.3."
        )
    name, value = (p.strip() for p in text.split("=", 1))
    try:
        t = float(value)
    except ValueError:
        raise ParameterError(f"limit {text!r}: {value!r} is not a number.") from None
    return LimitState(name, t)


@dataclasses.dataclass(frozen=True)
class LimitStateFragility:
    """The fragility of one limit state (of one design).

    **Fields:** `limit` (`LimitState`), `fragility` (`Fragility`: median theta
    in the IM's units, dispersion beta), `median_ci` and `beta_ci` (bootstrap
    intervals over records, or None), `level` (their confidence level),
    `exceed` (bool records x levels), `im` (the levels), `annual_rate` and
    `p50` (mean annual frequency and probability in 50 years, or None without a
    hazard curve), `note` (why there is no fit, if none).
    """

    limit: LimitState
    fragility: Fragility | None
    median_ci: tuple[float, float] | None
    beta_ci: tuple[float, float] | None
    level: float
    exceed: np.ndarray
    im: np.ndarray
    annual_rate: float | None = None
    p50: float | None = None
    note: str = ""

    def as_dict(self) -> dict:
        f = self.fragility
        return {
            "quantity": self.limit.quantity,
            "threshold": self.limit.threshold,
            "median": None if f is None else f.theta,
            "beta": None if f is None else f.beta,
            "median_ci": None if self.median_ci is None else list(self.median_ci),
            "beta_ci": None if self.beta_ci is None else list(self.beta_ci),
            "annual_rate": self.annual_rate,
            "p_50_years": self.p50,
            "fraction_exceeding": self.exceed.mean(axis=0).tolist(),
            "note": self.note,
        }


def exceedances(ds, limit: LimitState) -> np.ndarray:
    """Bool records x levels: the peak above the threshold, or the run failed."""
    if limit.quantity not in ds:
        raise ParameterError(
            f"limit on {limit.quantity!r}: the IDA has no such variable."
        )
    da = ds[limit.quantity]
    if da.dims[:2] != ("record", "level") or da.ndim != 2:
        raise ParameterError(
            f"{limit.quantity} has dims {da.dims}: select one design first "
            "(ds.sel(T_h=..., eta_I=...)), so that it is record x level."
        )
    v = np.asarray(da.values, float)
    failed = np.asarray(ds["failed"].values, bool)
    if np.all(np.isnan(v) & ~failed):
        raise ParameterError(
            f"{limit.quantity} does not apply to the system "
            f"{ds.attrs.get('system')!r} of this IDA (all NaN)."
        )
    return failed | (np.nan_to_num(v, nan=-np.inf) > limit.threshold)


def fragilities(
    ds,
    limits,
    *,
    hazard: HazardCurve | None = None,
    n_boot: int = 500,
    level: float = 0.90,
    seed: int = 0,
) -> list[LimitStateFragility]:
    """Lognormal fragilities of limit states from an IDA Dataset (one design).

    For each limit state: exceedance of record i at level x_j, z_j = number of
    records exceeding; theta, beta by MLE (`fit_fragility`, Baker 2015 Eq. 11);
    CIs by `bootstrap_fragility` over records; with `hazard`, lambda_LS
    (`mean_annual_frequency`) and P(>= 1 in 50 years).

    **Arguments:**

    - `ds`: the result of `tj.ida` for one design (dims record x level).
    - `limits`: `LimitState`s, or strings "quantity=threshold".
    - `hazard`: an optional `HazardCurve` in the IDA's IM (g).
    - `n_boot`, `level`, `seed`: the bootstrap (see `bootstrap_fragility`).

    **Returns:** a list of `LimitStateFragility`; where no finite MLE exists (no
    or every record exceeding at every level), `fragility` is None and `note`
    says why.
    """
    limits = [parse_limit(x) if isinstance(x, str) else x for x in limits]
    if not limits:
        raise ParameterError("give at least one limit state.")
    for x in limits:
        if not isinstance(x, LimitState):
            raise ParameterError(f"limits must be LimitStates or strings, got {x!r}.")
    if hazard is not None and not isinstance(hazard, HazardCurve):
        raise ParameterError(f"hazard must be a HazardCurve, got {type(hazard)}.")
    im = np.asarray(ds["level"].values, float)
    out = []
    for lim in limits:
        e = exceedances(ds, lim)
        if im.size < 2:
            raise ParameterError("a fragility needs at least 2 intensity levels.")
        with np.errstate(invalid="ignore", divide="ignore"):  # 0 * log 0 terms
            try:
                fit = fit_fragility(im, e)
            except ParameterError as err:
                out.append(LimitStateFragility(lim, None, None, None, level, e, im,
                                               note=str(err)))  # fmt: skip
                continue
            try:
                ci = bootstrap_fragility(im, e, n_boot=n_boot, level=level, seed=seed)
                m_ci, b_ci = ci.theta_ci, ci.beta_ci
            except ParameterError:
                m_ci = b_ci = None
        note = ""
        if fit.beta < BETA_RESOLVED * float(np.min(np.diff(np.log(im)), initial=1.0)):
            note = (
                f"beta = {fit.beta:.2g} is below what the levels resolve (all records "
                "cross the threshold between neighbouring levels, a quasi-separation): "
                "the dispersion is smaller than the level spacing; use finer levels"
            )
        rate = p50 = None
        if hazard is not None:
            rate = mean_annual_frequency(fit, hazard)
            p50 = probability_of_exceedance(rate, 50.0)
        out.append(
            LimitStateFragility(lim, fit, m_ci, b_ci, level, e, im, rate, p50, note)
        )
    return out
