"""Record selection and amplitude scaling to a code target spectrum.

The rule (EN 1998-1:2004 3.2.3.1.2(4)(c); ASCE/SEI 7-22 16.2.3 and, for
isolated structures, Chapter 17): over a period range, the mean 5 %-damped
spectrum of the scaled records shall nowhere fall below 90 % of the target.
`scale_records` checks it on a dense log-spaced grid, picks N records (at most
one per station) with the smallest spectral-shape misfit, and sets the factors
so that the smallest mean/target ratio on the grid equals the 90 % bound (no
more overshoot than the rule requires), within factor limits.

Algorithm (all on the grid T_1 .. T_m, L_ij = ln(Sa_i(T_j) / target(T_j))):

1. Each record's own best log factor c_i = -mean_j L_ij, clipped to the factor
   limits, and its shape misfit e_i = mean_j (L_ij + c_i)^2 (the mean squared log
   ratio of the individually scaled spectrum to the target).
2. One component per station (the one of smallest e_i), then the N stations of
   smallest e_i. (If that set cannot reach the bound within the factor limits,
   stations are instead added greedily by the largest attainable mean.)
3. A common multiplier alpha: f_i = clip(alpha exp(c_i), f_min, f_max), found by
   bisection such that min_j mean_i f_i Sa_i(T_j) / target(T_j) = fraction.
4. EC8 only, EN 1998-1 3.2.3.1.2(4)(b): if the mean scaled PGA is below a_g S, the
   least common multiplier s >= 1 of the factors (clipped to the limits) that
   lifts it to a_g S (raising factors keeps the 90 % rule); if f_max cannot, the N
   stations of largest PGA instead (steps 3 and 4 on them); else the clause is
   reported as not met, with the reason.

A target that no N stations can meet within the factor limits (checked by an
upper bound: at every period, the mean of the N largest f_max Sa over stations)
is refused.
"""

from __future__ import annotations

import math
import re
from typing import NamedTuple

import numpy as np

from ..model._params import ParameterError
from ._motion import G_RECORD, Record
from ._scaled_suite import ScaledRecord, ScaledSuite, load_scaled_suite
from ._spectrum import response_spectra
from ._target import AbstractTargetSpectrum, EC8Spectrum


__all__ = [
    "ScaledRecord",
    "ScaledSuite",
    "code_period_range",
    "load_scaled_suite",
    "scale_records",
]

_RSN = re.compile(r"\(RSN (\d+)")
_FEMA_COMPONENT = re.compile(r"^FEMA-P695-FF \d+[ab] (\S+) \(RSN")


def code_period_range(code: str, T1: float, *, isolated: bool = True) -> tuple:
    """Default period range of the scaling rule for a fundamental period T1.

    - EC8: 0.2 T1 .. 2 T1 (EN 1998-1:2004 3.2.3.1.2(4)(c)), for either value of
      `isolated`; for the isolated frame T1 is its isolation period T_is. (Whether
      EN 1998-1 Sect. 10 sets another range for isolated structures was not
      checked here.)
    - ASCE7, `isolated=True`: 0.75 T_M .. 1.25 T_M with T_M = T1, the isolation
      rule of ASCE 7-16/7-22 Sect. 17.3.3 as I recall it (0.75 T_M from
      upper-bound and 1.25 T_M from lower-bound isolator properties; not
      checked against the printed 7-22 clause here, so give `period_range`
      explicitly where that matters).
    - ASCE7, `isolated=False`: 0.2 T1 .. 2 T1 (ASCE 7-22 16.2.3.1: lower bound
      at most 0.2 T of the shortest first mode, upper bound at least 2 T of the
      longest; the 90 % mass-participation limit is not modelled).

    **Arguments:** `code`: "EC8" or "ASCE7"; `T1`: the period (s), > 0;
    `isolated`: whether T1 is an isolation period.

    **Returns:** `(T_lo, T_hi)` in s.
    """
    T1 = float(T1)
    if not (math.isfinite(T1) and T1 > 0):
        raise ParameterError(f"T1 = {T1!r} s is out of range: it must be > 0.")
    key = str(code).upper().replace("-", "").replace(" ", "")
    if key in ("EC8", "EN19981"):
        return (0.2 * T1, 2.0 * T1)
    if key in ("ASCE7", "ASCE722"):
        return (0.75 * T1, 1.25 * T1) if isolated else (0.2 * T1, 2.0 * T1)
    raise ParameterError(
        f"code = {code!r} has no default period range: use 'EC8' or 'ASCE7', or "
        "give period_range."
    )


def _identify(record: Record) -> tuple[int | None, str | None]:
    m = _RSN.search(record.name)
    c = _FEMA_COMPONENT.match(record.name)
    return (int(m.group(1)) if m else None, c.group(1) if c else None)


def _min_ratio(factors, R):
    """min over periods of the mean of factors_i R_ij; R = Sa / target."""
    return float(np.min(factors @ R / R.shape[0]))


def _solve_alpha(base, R, lo, hi, fraction):
    """Common multiplier alpha with min mean(clip(alpha base) R) = fraction."""

    def ratio(log_alpha):
        return _min_ratio(np.clip(np.exp(log_alpha) * base, lo, hi), R)

    a_lo = math.log(lo / base.max()) - 1e-9
    a_hi = math.log(hi / base.min()) + 1e-9
    if ratio(a_hi) < fraction:
        return None
    if ratio(a_lo) >= fraction:  # even the smallest factors overshoot
        return np.clip(np.exp(a_lo) * base, lo, hi)
    for _ in range(200):
        mid = 0.5 * (a_lo + a_hi)
        if ratio(mid) >= fraction:
            a_hi = mid
        else:
            a_lo = mid
        if a_hi - a_lo < 1e-13:
            break
    return np.clip(np.exp(a_hi) * base, lo, hi)


def scale_records(
    records: list[Record],
    target: AbstractTargetSpectrum,
    n: int = 7,
    *,
    period_range: tuple[float, float] | None = None,
    T1: float | None = None,
    code: str | None = None,
    isolated: bool = True,
    n_periods: int = 200,
    factor_limits: tuple[float, float] = (0.25, 4.0),
    fraction: float = 0.9,
    zeta: float = 0.05,
    stations: list | None = None,
    points_per_period: int | None = 100,
) -> ScaledSuite:
    """Select `n` records and their factors to meet the 90 % rule of a code.

    The mean 5 %-damped spectrum of the scaled records is at least `fraction`
    times the target at every period of a log-spaced grid of `n_periods` points
    over the period range (EN 1998-1 3.2.3.1.2(4)(c); ASCE 7-22 16.2.3, using
    single-component spectra, not the maximum-direction spectra of record
    pairs), and its smallest mean/target ratio equals `fraction` unless the
    factor limits or EN 1998-1 3.2.3.1.2(4)(b) force more. See the module
    docstring for the algorithm.

    Every clause is checked and reported in `ScaledSuite.clauses`: for EC8
    (EN 1998-1 3.2.3.1.2(4)) (a) at least 3 records, (b) the mean of the scaled
    records' zero-period spectral values (their PGA) >= a_g S, (c) the 90 % rule
    over the period range; for ASCE 7 (ASCE 7-22 16.2.3) the 90 % rule over the
    period range, with single-component spectra in place of the
    maximum-direction spectra of pairs (each component's spectrum is at most
    its pair's maximum-direction spectrum, so the check is on the safe side for
    the components used; pairs are not formed). Where (b) is not met by the
    factors of the 90 % rule, all factors are raised by a common multiplier
    (within the factor limits); if that is not enough, the stations of largest
    attainable mean PGA are chosen instead; if that too fails, the clause is
    reported with `ok = False` and the reason in `note`.

    **Arguments:**

    - `records`: candidate `Record`s (a suite, e.g. `load_suite(...)`, or your own).
    - `target`: an `AbstractTargetSpectrum` (Sa in g).
    - `n`: number of records to select, >= 1 (EC8 asks for at least 3; ASCE 7-22
      for at least 11 pairs in Ch. 16 and 7 in Ch. 17).
    - `period_range`: (T_lo, T_hi) in s; default `code_period_range(code, T1)`.
    - `T1`: the structure's period (s) for the default range (for the isolated
      frame, T_is).
    - `code`: "EC8" or "ASCE7" for the default range; default `target.code`.
    - `isolated`: passed to `code_period_range`.
    - `n_periods`: grid size, >= 100.
    - `factor_limits`: (f_min, f_max), 0 < f_min <= f_max.
    - `fraction`: the bound, in (0, 1] (0.9 in both codes).
    - `zeta`: damping ratio of the spectra (0.05).
    - `stations`: one key per record for the one-per-station rule; default the
      PEER RSN in the record name ("(RSN 953, ...)", as in the FEMA P-695 suite),
      else the record name (every record its own station).
    - `points_per_period`: see `response_spectrum` (default 100).

    **Returns:** a `ScaledSuite`.

    **Raises:** `ParameterError` for bad input, or when no `n` records can meet
    the rule within the factor limits.
    """
    lo_f, hi_f, fraction = _check_inputs(
        records, target, n, n_periods, factor_limits, fraction
    )
    T_lo, T_hi = _period_range(period_range, T1, code, target, isolated)
    keys, unique = _station_keys(records, stations, n)

    periods = np.geomspace(T_lo, T_hi, n_periods)
    sp = _candidate_spectra(
        records, target, periods, zeta, points_per_period, lo_f, hi_f
    )
    _check_attainable(sp.R, keys, unique, n, hi_f, fraction, periods, target)
    sel, factors = _select(sp, keys, n, lo_f, hi_f, fraction)
    pga = np.array([float(np.max(np.abs(np.asarray(r.accel)))) for r in records])
    pga = pga / G_RECORD
    code = _code_key(code or target.code)
    required_pga = _required_mean_pga(target) if code == "EC8" else None
    sel, factors, pga_note = _meet_pga(
        sp, keys, sel, factors, pga, required_pga, n, lo_f, hi_f, fraction
    )
    return _result(
        records,
        target,
        keys,
        sp,
        sel,
        factors,
        periods,
        (T_lo, T_hi),
        (lo_f, hi_f),
        fraction,
        zeta,
        code,
        pga,
        required_pga,
        pga_note,
        T1,
    )


def _code_key(code) -> str:
    key = str(code).upper().replace("-", "").replace(" ", "")
    if key in ("EC8", "EN19981"):
        return "EC8"
    if key in ("ASCE7", "ASCE722"):
        return "ASCE7"
    return key


def _required_mean_pga(target) -> float | None:
    """a_g S (g) of an `EC8Spectrum` (EN 1998-1 3.2.3.1.2(4)(b)); None otherwise."""
    return float(target.pga) if isinstance(target, EC8Spectrum) else None


def _mean_pga(factors, pga) -> float:
    return float(np.mean(np.asarray(factors) * np.asarray(pga)))


def _raise_for_pga(factors, pga, required, lo_f, hi_f):
    """The least common multiplier s >= 1 with mean(clip(s f) pga) >= required.

    **Returns:** the new factors, or None if even f_max for all is not enough.
    """
    if _mean_pga(factors, pga) >= required:
        return factors
    if _mean_pga(np.full(len(factors), hi_f), pga) < required * (1 - 1e-12):
        return None
    s_lo, s_hi = 0.0, math.log(hi_f / float(np.min(factors))) + 1e-9
    for _ in range(200):
        mid = 0.5 * (s_lo + s_hi)
        if _mean_pga(np.clip(np.exp(mid) * factors, lo_f, hi_f), pga) >= required:
            s_hi = mid
        else:
            s_lo = mid
        if s_hi - s_lo < 1e-14:
            break
    return np.clip(np.exp(s_hi) * factors, lo_f, hi_f)


def _meet_pga(sp, keys, sel, factors, pga, required, n, lo_f, hi_f, fraction):
    """Meet EN 1998-1 3.2.3.1.2(4)(b) by the factors, else by the records.

    **Returns:** `(sel, factors, note)`; `note` is "" when the clause is met (or
    does not apply) and says why not otherwise.
    """
    if required is None:
        return sel, factors, ""
    raised = _raise_for_pga(factors, pga[sel], required, lo_f, hi_f)
    if raised is not None:
        return sel, raised, ""
    # the stations of largest PGA (one component each), with the 90 % rule
    best = {}
    for i, k in enumerate(keys):
        if k not in best or pga[i] > pga[best[k]]:
            best[k] = i
    alt = np.array(sorted(best.values(), key=lambda i: -pga[i])[:n])
    f_alt = _solve_alpha(np.exp(sp.c[alt]), sp.R[alt], lo_f, hi_f, fraction)
    if f_alt is not None:
        raised = _raise_for_pga(f_alt, pga[alt], required, lo_f, hi_f)
        if raised is not None:
            return alt, raised, ""
    reach = _mean_pga(np.full(len(alt), hi_f), pga[alt])
    return (
        sel,
        factors,
        (
            f"EN 1998-1 3.2.3.1.2(4)(b) cannot be met: even the {len(alt)} stations of "
            f"largest PGA scaled by f_max = {hi_f:g} reach a mean PGA of {reach:.4g} g, "
            f"below a_g S = {required:.4g} g; raise the factor limit or use stronger "
            "records"
        ),
    )


def _clauses(
    code, n, mean_pga, required_pga, pga_note, ratio_min, fraction, period_range, T1
) -> list[dict]:
    """The code clauses the scaling claims: `{clause, required, achieved, ok}`."""
    lo, hi = period_range
    rng = f"{lo:g}-{hi:g} s"
    rule = {
        "required": fraction,
        "achieved": ratio_min,
        "ok": bool(ratio_min >= fraction * (1 - 1e-9)),
    }
    if code == "EC8":
        c_note = f"min over {rng} of mean / target"
        c_rule = dict(rule)
        if T1 is None:
            c_note += " (the range given; EN 1998-1 asks 0.2 T1 - 2 T1)"
        else:
            need = (0.2 * float(T1), 2.0 * float(T1))
            c_note += (
                f" (0.2 T1 - 2 T1 = {need[0]:g}-{need[1]:g} s, T1 = {float(T1):g} s)"
            )
            if lo > need[0] * (1 + 1e-9) or hi < need[1] * (1 - 1e-9):
                c_rule["ok"] = False
                c_note += ": the range checked does not cover it"
        out = [
            {
                "clause": "EN 1998-1 3.2.3.1.2(4)(a)",
                "text": "at least 3 records",
                "required": 3,
                "achieved": n,
                "ok": n >= 3,
                "note": "",
            },
            {
                "clause": "EN 1998-1 3.2.3.1.2(4)(b)",
                "text": "mean of the zero-period spectral values (PGA) >= a_g S (g)",
                "required": required_pga,
                "achieved": mean_pga,
                "ok": None
                if required_pga is None
                else bool(mean_pga >= required_pga * (1 - 1e-9)),
                "note": pga_note
                if required_pga is not None
                else "the target is not an EC8Spectrum: a_g S unknown, not checked",
            },
            {
                "clause": "EN 1998-1 3.2.3.1.2(4)(c)",
                "text": "mean 5 % spectrum >= 90 % of the target",
                **c_rule,
                "note": c_note,
            },
        ]
        return out
    if code == "ASCE7":
        return [
            {
                "clause": "ASCE 7-22 16.2.3",
                "text": "mean spectrum >= 90 % of the target over the period range",
                **rule,
                "note": f"min over {rng} of mean / target; single-component spectra "
                "in place of the maximum-direction spectra of pairs (each "
                "component's spectrum is at most its pair's maximum-direction "
                "spectrum: on the safe side for the components used; pairs "
                "are not formed)",
            },
        ]
    return [
        {
            "clause": "90 % rule",
            "text": "mean spectrum >= 90 % of the target",
            **rule,
            "note": f"min over {rng} of mean / target",
        },
    ]


def _check_inputs(records, target, n, n_periods, factor_limits, fraction):
    """Check the arguments of `scale_records` that need no spectra.

    **Returns:** `(f_min, f_max, fraction)` as floats.
    """
    if not records or not all(isinstance(r, Record) for r in records):
        raise ParameterError("records must be a non-empty list of Record.")
    if not isinstance(target, AbstractTargetSpectrum):
        raise ParameterError(
            f"target must be an AbstractTargetSpectrum (EC8Spectrum, ASCE7Spectrum, "
            f"TabulatedSpectrum), got {type(target).__name__}."
        )
    names = [r.name for r in records]
    if len(set(names)) != len(names):
        dup = next(x for x in names if names.count(x) > 1)
        raise ParameterError(f"record names must be unique; {dup!r} repeats.")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"n = {n!r} is out of range: it must be an integer >= 1.")
    if isinstance(n_periods, bool) or not isinstance(n_periods, int) or n_periods < 100:
        raise ParameterError(
            f"n_periods = {n_periods!r} is out of range: it must be an integer >= 100."
        )
    lo_f, hi_f = (float(v) for v in factor_limits)
    if not (math.isfinite(lo_f) and math.isfinite(hi_f) and 0 < lo_f <= hi_f):
        raise ParameterError(
            f"factor_limits = {tuple(factor_limits)!r} is out of range: it must be "
            "(f_min, f_max) with 0 < f_min <= f_max, finite."
        )
    fraction = float(fraction)
    if not (0 < fraction <= 1):
        raise ParameterError(
            f"fraction = {fraction!r} is out of range: it must be in (0, 1]."
        )
    return lo_f, hi_f, fraction


def _period_range(period_range, T1, code, target, isolated) -> tuple[float, float]:
    """`period_range` checked, or the code's default range for `T1`."""
    if period_range is None:
        if T1 is None:
            raise ParameterError(
                "give period_range=(T_lo, T_hi) or T1 (the structure's period, s) "
                "for the code's default range."
            )
        period_range = code_period_range(code or target.code, T1, isolated=isolated)
    T_lo, T_hi = (float(v) for v in period_range)
    if not (math.isfinite(T_lo) and math.isfinite(T_hi) and 0 < T_lo < T_hi):
        raise ParameterError(
            f"period_range = {(T_lo, T_hi)!r} s is out of range: it must be "
            "(T_lo, T_hi) with 0 < T_lo < T_hi."
        )
    return T_lo, T_hi


def _station_keys(records, stations, n) -> tuple[list[str], list[str]]:
    """The station key of each record (default: its PEER RSN, else its name).

    **Returns:** `(keys, unique)`: one key per record, and the distinct keys in
    order of first appearance. Raises `ParameterError` if fewer than `n`.
    """
    if stations is None:
        keys = []
        for r in records:
            rsn, _ = _identify(r)
            keys.append(f"RSN {rsn}" if rsn is not None else r.name)
    else:
        if len(stations) != len(records):
            raise ParameterError(
                f"stations has {len(stations)} keys for {len(records)} records."
            )
        keys = [str(s) for s in stations]
    unique = list(dict.fromkeys(keys))
    if n > len(unique):
        raise ParameterError(
            f"n = {n} records requested but the list has only {len(unique)} "
            "stations (one record per station)."
        )
    return keys, unique


class _Spectra(NamedTuple):
    """The candidates on the grid: `tgt` (target Sa, g, (m,)), `Sa` (g, (r, m)),
    `R` = Sa / tgt, `L` = ln R, `c` (each record's own clipped best log factor)
    and `err` (its shape misfit)."""

    tgt: np.ndarray
    Sa: np.ndarray
    R: np.ndarray
    L: np.ndarray
    c: np.ndarray
    err: np.ndarray


def _candidate_spectra(
    records, target, periods, zeta, points_per_period, lo_f, hi_f
) -> _Spectra:
    """Step 1 of the algorithm (module docstring): spectra, c_i and e_i."""
    tgt = np.asarray(target(periods), dtype=float)
    if not np.all(np.isfinite(tgt) & (tgt > 0)):
        T_lo, T_hi = periods[0], periods[-1]  # the ends of np.geomspace, exact
        raise ParameterError(
            f"the target spectrum is not > 0 on {T_lo:g}..{T_hi:g} s (a_g = 0?)."
        )
    Sa = np.asarray(
        response_spectra(
            records, periods, zeta, points_per_period=points_per_period
        ).PSa_g
    )
    R = Sa / tgt  # (r, m)
    L = np.log(R)
    c = np.clip(-L.mean(axis=1), math.log(lo_f), math.log(hi_f))
    err = ((L + c[:, None]) ** 2).mean(axis=1)
    return _Spectra(tgt, Sa, R, L, c, err)


def _check_attainable(R, keys, unique, n, hi_f, fraction, periods, target) -> None:
    """Refuse a target that no `n` stations can meet within f_max.

    The upper bound at each period: the mean of the `n` largest f_max Sa / target
    over stations (any component of each).
    """
    top = np.zeros((len(unique), periods.size))
    for j, k in enumerate(unique):
        top[j] = hi_f * R[[i for i in range(len(keys)) if keys[i] == k]].max(axis=0)
    bound = np.sort(top, axis=0)[-n:].mean(axis=0)
    if bound.min() < fraction:
        j = int(bound.argmin())
        raise ParameterError(
            f"no {n} records (one per station) can meet the rule: at T = "
            f"{periods[j]:.3g} s even the {n} strongest stations scaled by "
            f"f_max = {hi_f:g} reach only {bound[j]:.3f} of the target "
            f"({target.describe()}), below {fraction:g}. Raise the factor limit, "
            "lower n or use other records."
        )


def _select(sp: _Spectra, keys, n, lo_f, hi_f, fraction):
    """Steps 2 and 3 of the algorithm: the stations and their factors.

    **Returns:** `(sel, factors)`: indices into the records and the factors.
    """
    R, c, err = sp.R, sp.c, sp.err
    # one component per station: the smallest misfit
    best: dict[object, int] = {}
    for i, k in enumerate(keys):
        if k not in best or err[i] < err[best[k]]:
            best[k] = i
    cand = np.array(sorted(best.values(), key=lambda i: err[i]))

    def finish(sel):
        return _solve_alpha(np.exp(c[sel]), R[sel], lo_f, hi_f, fraction)

    sel = cand[:n]
    factors = finish(sel)
    if factors is None:  # greedy: the station raising the attainable minimum most
        chosen: list[int] = []
        pool = list(cand)
        for _ in range(n):
            scores = [
                (
                    _min_ratio(np.full(len(chosen) + 1, hi_f), R[chosen + [i]]),
                    -err[i],
                )
                for i in pool
            ]
            k = max(range(len(pool)), key=lambda q: scores[q])
            chosen.append(pool.pop(k))
        sel = np.array(chosen)
        factors = finish(sel)
        if factors is None:  # pragma: no cover - the bound allows it, the search failed
            raise ParameterError(
                f"no set of {n} records meeting the rule was found within the factor "
                f"limits {lo_f:g}..{hi_f:g} (the upper bound does not exclude one); "
                "raise the factor limit or use other records."
            )
    return sel, factors


def _result(
    records,
    target,
    keys,
    sp: _Spectra,
    sel,
    factors,
    periods,
    period_range,
    factor_limits,
    fraction,
    zeta,
    code,
    pga,
    required_pga,
    pga_note,
    T1,
) -> ScaledSuite:
    """The `ScaledSuite` of the selection."""
    Sa, tgt, L = sp.Sa, sp.tgt, sp.L
    lo_f, hi_f = factor_limits
    T_lo, T_hi = period_range
    mean = factors @ Sa[sel] / len(sel)
    ratio = mean / tgt
    out = []
    for i, f in zip(sel, factors, strict=True):
        rsn, comp = _identify(records[i])
        out.append(ScaledRecord(records[i].name, rsn, comp, keys[i], float(f)))
    mean_pga = _mean_pga(factors, pga[sel])
    clauses = _clauses(
        code,
        len(sel),
        mean_pga,
        required_pga,
        pga_note,
        float(ratio.min()),
        fraction,
        (T_lo, T_hi),
        T1,
    )
    return ScaledSuite(
        records=tuple(out),
        period_range=(T_lo, T_hi),
        periods=periods,
        target=tgt,
        spectra=Sa[sel],
        mean=mean,
        mean_to_target_min=float(ratio.min()),
        fraction=fraction,
        factor_limits=(lo_f, hi_f),
        misfit=float(np.mean(np.log(ratio) ** 2)),
        record_misfit=float(np.mean((np.log(factors)[:, None] + L[sel]) ** 2)),
        zeta=float(zeta),
        description=(
            f"{target.describe()}; mean of {len(sel)} scaled records >= "
            f"{fraction:g} x target on {T_lo:g}..{T_hi:g} s ({periods.size} periods)"
        ),
        pga=pga[sel],
        mean_pga_g=mean_pga,
        required_mean_pga_g=required_pga,
        clauses=tuple(clauses),
        target_parameters=target.as_dict(),
        code=code,
    )
