"""Limit states on the peaks of an IDA Dataset: lognormal fragilities from the
per-record IDA capacities (the default; Vamvatsikos & Cornell 2002, FEMA P-695)
and by the multiple-stripe MLE (Baker 2015) beside them, each with a bootstrap
over records, and the risk under a hazard curve.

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
from ..model._peak_table import PEAK_TABLE, PEAK_VARIABLES
from ._fragility import (
    Fragility,
    bootstrap_capacities,
    bootstrap_fragility,
    fit_capacities,
    fit_fragility,
    ida_capacities,
)
from ._hazard import HazardCurve, mean_annual_frequency, probability_of_exceedance


__all__ = [
    "QUANTITIES",
    "LimitState",
    "LimitStateFragility",
    "exceedances",
    "fragilities",
    "parse_limit",
]

#: A fitted beta below this is warned about (overconfident: finer levels or
#: more records are needed to resolve it).
BETA_SMALL = 0.05
#: Units of the quantities, for messages.
_UNITS = {p.name: p.unit_suffix for p in PEAK_TABLE}
METHODS = ("capacities", "stripes")
#: Peak variables a limit state may name.
QUANTITIES = PEAK_VARIABLES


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

    **Fields:** `limit` (`LimitState`), `fragility` (the fit of `method`:
    median theta in the IM's units, dispersion beta), `median_ci` and `beta_ci`
    (its bootstrap intervals over records, or None), `level` (their confidence
    level), `exceed` (bool records x levels), `im` (the levels), `annual_rate`
    and `p50` (mean annual frequency and probability in 50 years, or None
    without a hazard curve), `note` (why a fit is missing, if one is),
    `method` ("capacities" or "stripes"), `capacities` (`Fragility` from the
    per-record capacities, or None), `capacities_ci` ((median_ci, beta_ci) or
    None), `stripes` (`Fragility` of the multiple-stripe MLE, or None),
    `stripes_ci` ((median_ci, beta_ci) or None), `capacity` (each record's
    capacity, IM units), `censored` (records that never exceed), `warnings`
    (tuple of str).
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
    method: str = "capacities"
    capacities: Fragility | None = None
    capacities_ci: tuple | None = None
    stripes: Fragility | None = None
    stripes_ci: tuple | None = None
    capacity: np.ndarray | None = None
    censored: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        f = self.fragility

        def fit(fr, ci):
            if fr is None:
                return None
            return {
                "median": fr.theta,
                "beta": fr.beta,
                "median_ci": None if ci is None else list(ci[0]),
                "beta_ci": None if ci is None else list(ci[1]),
            }

        return {
            "quantity": self.limit.quantity,
            "threshold": self.limit.threshold,
            "method": self.method,
            "median": None if f is None else f.theta,
            "beta": None if f is None else f.beta,
            "median_ci": None if self.median_ci is None else list(self.median_ci),
            "beta_ci": None if self.beta_ci is None else list(self.beta_ci),
            "capacities": fit(self.capacities, self.capacities_ci),
            "stripes": fit(self.stripes, self.stripes_ci),
            "capacity": None if self.capacity is None else self.capacity.tolist(),
            "censored": None if self.censored is None else self.censored.tolist(),
            "n_censored": None if self.censored is None else int(self.censored.sum()),
            "annual_rate": self.annual_rate,
            "p_50_years": self.p50,
            "fraction_exceeding": self.exceed.mean(axis=0).tolist(),
            "warnings": list(self.warnings),
            "note": self.note,
        }


def _values(ds, limit: LimitState):
    """(values records x levels, failed) of the limit's quantity, checked."""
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
    return v, failed


def exceedances(ds, limit: LimitState) -> np.ndarray:
    """Bool records x levels: the peak above the threshold, or the run failed."""
    v, failed = _values(ds, limit)
    return failed | (np.nan_to_num(v, nan=-np.inf) > limit.threshold)


def _check_reached(v, e, im, limit: LimitState) -> None:
    """Refuse a limit that no point reaches or that every point exceeds."""
    if e.any() and not e.all():
        return
    fin = v[np.isfinite(v)]
    u = _UNITS.get(limit.quantity, "")
    span = (
        f"{limit.quantity} spans {fin.min():.4g}{u} .. {fin.max():.4g}{u}"
        if fin.size
        else "every run failed"
    )
    what = (
        "no point of the IDA reaches it"
        if not e.any()
        else ("every point of the IDA exceeds it")
    )
    raise ParameterError(
        f"limit {limit.quantity} > {limit.threshold:g}{u}: {what}: {span} over "
        f"{v.shape[0]} records x {im.size} levels (IM {im[0]:g} .. {im[-1]:g}); "
        "give a threshold inside that range (or other levels)."
    )


def _warnings(fit: Fragility | None, e: np.ndarray, name: str) -> list[str]:
    out = []
    if fit is not None and fit.beta < BETA_SMALL:
        out.append(
            f"{name}: beta = {fit.beta:.3g} < {BETA_SMALL:g}: the dispersion is not "
            "resolved by these levels and records (overconfident); use finer "
            "levels or more records"
        )
    frac = e.mean(axis=0)
    if not np.any((frac > 0) & (frac < 1)):
        out.append(
            f"{name}: the whole transition lies within one level step (no level "
            "has some but not all records exceeding); use finer levels"
        )
    return out


def fragilities(
    ds,
    limits,
    *,
    hazard: HazardCurve | None = None,
    n_boot: int = 500,
    level: float = 0.90,
    seed: int = 0,
    method: str = "capacities",
) -> list[LimitStateFragility]:
    """Lognormal fragilities of limit states from an IDA Dataset (one design).

    For each limit state, two fits, each with CIs from a bootstrap over records:

    - "capacities" (the default, the IDA way: Vamvatsikos & Cornell 2002; FEMA
      P-695's median collapse capacity): each record's capacity is the IM of its
      first exceedance, interpolated between levels (`ida_capacities`); records
      that never exceed are right-censored at the highest level; the lognormal
      is fitted by maximum likelihood (`fit_capacities`).
    - "stripes": the multiple-stripe MLE on the exceedance counts per level
      (`fit_fragility`, Baker 2015 Eq. 11), for stripe data; reported beside.

    `method` picks the one that is `fragility` (and enters the risk with
    `hazard`: lambda_LS by `mean_annual_frequency`, P(>= 1 in 50 years)). A
    warning is attached when a fit's beta < 0.05 or when the whole transition
    lies within one level step.

    **Arguments:**

    - `ds`: the result of `tj.ida` for one design (dims record x level).
    - `limits`: `LimitState`s, or strings "quantity=threshold".
    - `hazard`: an optional `HazardCurve` in the IDA's IM (g).
    - `n_boot`, `level`, `seed`: the bootstrap (see `bootstrap_fragility`).
    - `method`: "capacities" (default) or "stripes".

    **Returns:** a list of `LimitStateFragility`.

    **Raises:** `ParameterError` for a limit that no point of the IDA reaches,
    or that every point exceeds (naming the range the data cover), or bad input.
    """
    if method not in METHODS:
        raise ParameterError(
            f"method = {method!r} is unknown: use one of {', '.join(METHODS)}."
        )
    limits = [parse_limit(x) if isinstance(x, str) else x for x in limits]
    if not limits:
        raise ParameterError("give at least one limit state.")
    for x in limits:
        if not isinstance(x, LimitState):
            raise ParameterError(f"limits must be LimitStates or strings, got {x!r}.")
    if hazard is not None and not isinstance(hazard, HazardCurve):
        raise ParameterError(f"hazard must be a HazardCurve, got {type(hazard)}.")
    im = np.asarray(ds["level"].values, float)
    if im.size < 2:
        raise ParameterError("a fragility needs at least 2 intensity levels.")
    return [_one(ds, lim, im, hazard, n_boot, level, seed, method) for lim in limits]


def _one(ds, lim, im, hazard, n_boot, level, seed, method) -> LimitStateFragility:
    """Both fits of one limit state (see `fragilities`)."""
    v, failed = _values(ds, lim)
    e = failed | (np.nan_to_num(v, nan=-np.inf) > lim.threshold)
    _check_reached(v, e, im, lim)
    notes, warns = [], []
    cap, cen = ida_capacities(im, v, lim.threshold, failed)
    cap_fit = cap_ci = st_fit = st_ci = None
    with np.errstate(invalid="ignore", divide="ignore"):  # 0 * log 0 terms
        try:
            cap_fit = fit_capacities(cap, cen)
            boot = bootstrap_capacities(cap, cen, n_boot=n_boot, level=level, seed=seed)
            cap_ci = (boot.theta_ci, boot.beta_ci)
        except ParameterError as err:
            notes.append(f"capacities: {err}")
        try:
            st_fit = fit_fragility(im, e)
            boot = bootstrap_fragility(im, e, n_boot=n_boot, level=level, seed=seed)
            st_ci = (boot.theta_ci, boot.beta_ci)
        except ParameterError as err:
            notes.append(f"stripes: {err}")
    warns += _warnings(cap_fit, e, "capacities")
    warns += [w for w in _warnings(st_fit, e, "stripes") if "transition" not in w]
    fit, ci = (cap_fit, cap_ci) if method == "capacities" else (st_fit, st_ci)
    rate = p50 = None
    if hazard is not None and fit is not None:
        rate = mean_annual_frequency(fit, hazard)
        p50 = probability_of_exceedance(rate, 50.0)
    return LimitStateFragility(
        lim,
        fit,
        None if ci is None else ci[0],
        None if ci is None else ci[1],
        level,
        e,
        im,
        rate,
        p50,
        "; ".join(notes),
        method,
        cap_fit,
        cap_ci,
        st_fit,
        st_ci,
        cap,
        cen,
        tuple(warns),
    )
