"""Gradient-based (robust) HMDI design: minimise the (smooth) peak a_c/g for one
record, or the mean / worst over a suite, inside box bounds and an optional
u2/(2 l_x) limit, from several starts in parallel; the optimum is re-evaluated with
the true peaks of `tunnel_jax.peaks`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Literal

import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ..solve._peaks import SolverError
from ..solve._step import check_substeps, record_substeps, spectral_bound
from ..systems._base import AbstractSystem
from ..systems._model import SystemLike
from ._band import FrequencyBand
from ._bounds import DEFAULT_BOUNDS, _check_bounds, _check_starts, parse_bounds
from ._checks import (
    _check_fields,
    _check_linear,
    _check_modules,
    _check_record,
    _check_smooth,
    _check_system,
)
from ._lagrangian import _Problem, _Schedule, _stationary, _true_objective
from ._reduction import AbstractReduction, as_reduction
from ._theta import _anonymous, apply


if TYPE_CHECKING:
    from ..stochastic._load import StationaryLoad

__all__ = ["DEFAULT_BOUNDS", "TuneResult", "parse_bounds", "tune"]


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """The outcome of `tune`.

    **Fields:**

    - `vary`: the varied fields; `values`: `{field: optimum value}`;
      `structure`, `design`: the full modules at the optimum.
    - `a_c_max_g`: the objective at the optimum with the true peaks of
      `tunnel_jax.peaks`: the record's peak (single), the mean or the maximum
      over the records (mean / worst); `a_c_max_g_records`, per record.
    - `u2_norm`: the largest true u2/(2 l_x) over the records;
      `u2_norm_records`, per record.
    - `objective`, `records` (names), `limit_u2`, `bounds` `{field: (lo, hi)}`,
      `smooth` (the p schedule).
    - `feasible`: the true u2_norm of every record is within the limit (to
      `feas_tol`); `converged`: the last BFGS solve of the chosen start terminated
      on its tolerances, the multipliers settled and the point is feasible.
    - `active`: the active constraints, e.g. `"eta_I <= 0.5"`,
      `"u2_norm <= 0.05 (kobe)"`.
    - `history`: per BFGS step of the chosen start, arrays `smooth` (p),
      `outer` (multiplier update), `lagrangian`, `objective` (smooth) and
      `violation` (max of u2/limit - 1), at the last accepted iterate (a value
      repeats where the line search rejected a trial step).
    - `starts`: per start, arrays `theta0`, `theta`, `a_c_max_g`, `u2_norm`,
      `feasible`, `converged`; `best`: the chosen start's index.
    - `wall_time_s`: the time of the whole run (compilation included).
    """

    vary: tuple[str, ...]
    values: dict[str, float]
    structure: Structure
    design: Design
    a_c_max_g: float
    a_c_max_g_records: tuple[float, ...]
    u2_norm: float
    u2_norm_records: tuple[float, ...]
    objective: str
    records: tuple[str, ...]
    limit_u2: float | None
    bounds: dict[str, tuple[float, float]]
    smooth: tuple[float, ...]
    feasible: bool
    converged: bool
    active: tuple[str, ...]
    history: dict[str, np.ndarray]
    starts: dict[str, np.ndarray]
    best: int
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: `design`, `a_c_max_g`, `u2_norm`, `converged`, and
        `feasible`, `active`, `objective`, `records`, per-record peaks, `limit_u2`,
        `bounds`, `wall_time_s`."""
        return {
            "design": {k: float(v) for k, v in self.values.items()},
            "a_c_max_g": float(self.a_c_max_g),
            "u2_norm": float(self.u2_norm),
            "converged": bool(self.converged),
            "feasible": bool(self.feasible),
            "active": list(self.active),
            "objective": self.objective,
            "records": list(self.records),
            "a_c_max_g_records": [float(v) for v in self.a_c_max_g_records],
            "u2_norm_records": [float(v) for v in self.u2_norm_records],
            "limit_u2": None if self.limit_u2 is None else float(self.limit_u2),
            "bounds": {k: [float(a), float(b)] for k, (a, b) in self.bounds.items()},
            "wall_time_s": float(self.wall_time_s),
        }


def tune(
    structure: Structure,
    design: Design,
    records: Record
    | FrequencyBand
    | StationaryLoad
    | Sequence[Record | FrequencyBand | StationaryLoad],
    objective: Literal["mean", "worst", "single"] | AbstractReduction = "mean",
    vary: Sequence[str] | str = ("T_h", "eta_I"),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    limit_u2: float | None = None,
    starts: int | Float[ArrayLike, "n k"] = 8,
    *,
    system: SystemLike = "hmdi",
    smooth: float | Sequence[float] = (64.0, 256.0, 1024.0),
    substeps: int | str = "auto",
    max_steps: int = 200,
    max_outer: int = 8,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    feas_tol: float = 1e-3,
) -> TuneResult:
    """Minimise the peak content acceleration a_c/g over some design fields.

    The objective is the smooth peak (p-norm over time, see `peak_function`) of
    a_c/g for one record (`"single"`), its mean over the records (`"mean"`) or
    its p-norm over the records, a smooth maximum (`"worst"`). It is minimised by
    `optimistix.BFGS`, gradients by forward mode, from all `starts` at once
    (`jax.vmap`), on the box-transformed parameters theta = lo + (hi - lo)
    sin^2(phi). Every iterate is inside the bounds (the model is never run
    outside them, and its parameter checks are off under tracing), and an
    optimum on a bound is a regular quadratic minimum in phi, reached at finite
    phi (a sigmoid would only approach it). With 1-3 parameters and the narrow
    valleys of the peak maps a quasi-Newton method converges in 20-50 steps per
    p stage, where projected gradient descent (optax, or the notebook's) is
    still creeping along the valley after 60.

    The limit u2/(2 l_x) <= `limit_u2` of every record is an augmented-Lagrangian
    term (Powell-Hestenes-Rockafellar; multipliers updated and the penalty raised
    x10, up to 1e4, while the violation does not fall below a quarter; a start
    that ends a p stage infeasible begins the next with fresh multipliers). The
    smooth peak is never below the true one, so a point that meets the smooth
    limit meets the true one; the last stage is then repeated with the smooth limit
    raised by the ratio of the smooth to the true u2, so that the true limit, not a
    conservative smooth one, is active. The solve runs through the p schedule `smooth`
    (each stage warm-started from the last); every start's result is then
    evaluated with the true peaks of `tunnel_jax.peaks`, feasibility is checked
    on them, and the best feasible start is kept; a local search on the true peaks
    around it (three ever finer stencils) gives the returned optimum.

    **Arguments:**

    - `structure`, `design`: the parameters; the values of the `vary` fields in
      them are the first start and must lie inside the bounds.
    - `records`: a `Record` or a sequence of them (any lengths); `FrequencyBand`s
      for linear systems (their true peak is the maximum of the exact
      steady-state amplitude over the band's Omega values);
      `tunnel_jax.stochastic.StationaryLoad`s, a ground spectrum whose a_c is the
      RMS or expected peak of the stationary random response and whose u2 is the
      expected peak (smooth already: the p schedule does not change it).
    - `objective`: how the records' peaks make one objective: `"mean"`,
      `"worst"` or `"single"` (one record only), or the types `Mean()`,
      `Worst()`, `Single()` (`tunnel_jax.studies`).
    - `vary`: fields of `Design` or `Structure` to tune (not `n`).
    - `bounds`: `{field: (lo, hi)}`, lo < hi, inside the field's own range;
      `DEFAULT_BOUNDS` for the fields not given.
    - `limit_u2`: the largest allowed u2/(2 l_x), or None for no limit.
    - `starts`: a number of starts (the design's values, then Halton points of
      the box) or an array `(n, len(vary))` of starts inside the bounds.
    - `system`: `"hmdi"` (or `"isolated"` when only T_is, zeta_is or Structure
      fields vary).
    - `smooth`: the exponent p of the smooth peak, or an increasing schedule.
    - `substeps`: RK4 steps per record sample: `"auto"` (default), per record
      from its dt and the model's spectrum over the bounds (`box_substeps`), or an
      integer, refused where it is unstable.
    - `max_steps`: BFGS steps per solve; `max_outer`: multiplier updates per p.
    - `rtol`, `atol`: BFGS tolerances (on phi and the objective).
    - `feas_tol`: relative tolerance of the u2 limit.

    **Returns:** a `TuneResult`. Raises `ParameterError` on bad input and
    `SolverError` if the true peaks at the optimum are non-finite.
    """
    t_start = time.perf_counter()
    reduction = as_reduction(objective)
    system, records, vary, schedule, substeps, limit = _check_tune(
        structure,
        design,
        records,
        reduction,
        vary,
        system,
        smooth,
        substeps,
        limit_u2,
        dict(
            max_steps=max_steps,
            max_outer=max_outer,
            rtol=rtol,
            atol=atol,
            feas_tol=feas_tol,
        ),
    )
    lo, hi = _check_bounds(bounds, vary, structure, design)
    per_record = box_substeps(
        substeps, structure, design, records, vary, lo, hi, system
    )
    theta0 = _check_starts(starts, structure, design, vary, lo, hi)
    problem = _Problem(
        structure,
        design,
        tuple(r if _stationary(r) else _anonymous(r) for r in records),
        jnp.asarray(lo),
        jnp.asarray(hi),
        vary,
        system,
        per_record,
        reduction,
    )
    true = lambda th: _true_objective(
        th, structure, design, records, vary, system, per_record, reduction
    )
    solve = _Schedule(
        problem,
        lo,
        hi,
        limit,
        limit_u2 is not None,
        max_steps,
        max_outer,
        rtol,
        atol,
        feas_tol,
    )
    thetas, ok, settled = solve.run(theta0, schedule, true)
    a_true, u_true, obj_true, u_worst = true(thetas)
    feasible = np.isfinite(obj_true) & (
        (u_worst <= limit * (1 + feas_tol)) if limit_u2 is not None else True
    )
    converged = ok & settled & feasible
    best = _pick(feasible, obj_true, u_worst)
    theta_b, a_b, u_b, obj_b = _polish(
        thetas[best],
        a_true[best],
        u_true[best],
        obj_true[best],
        lo,
        hi,
        true,
        limit if limit_u2 is not None else math.inf,  # the strict limit
    )
    a_true[best], u_true[best], obj_true[best], u_worst[best] = (
        a_b,
        u_b,
        obj_b,
        u_b.max(),
    )
    s_opt, d_opt = apply(structure, design, vary, theta_b)
    active = _active(vary, theta_b, lo, hi)
    if limit_u2 is not None:
        for j, rec in enumerate(records):
            if (
                u_true[best, j] >= limit * (1 - 10 * feas_tol)
                or float(solve.lam[best, j]) > 0
            ):
                active.append(f"u2_norm <= {limit:g} ({rec.name})")
    return TuneResult(
        vary=vary,
        values={f: float(v) for f, v in zip(vary, theta_b, strict=True)},
        structure=s_opt,
        design=d_opt,
        a_c_max_g=float(obj_true[best]),
        a_c_max_g_records=tuple(float(v) for v in a_true[best]),
        u2_norm=float(u_worst[best]),
        u2_norm_records=tuple(float(v) for v in u_true[best]),
        objective=reduction.name,
        records=tuple(r.name for r in records),
        limit_u2=None if limit_u2 is None else limit,
        bounds={f: (float(a), float(c)) for f, a, c in zip(vary, lo, hi, strict=True)},
        smooth=schedule,
        feasible=bool(feasible[best]),
        converged=bool(converged[best]),
        active=tuple(active),
        history=solve.history(best),
        starts={
            "theta0": theta0,
            "theta": thetas,
            "a_c_max_g": obj_true,
            "u2_norm": u_worst,
            "feasible": np.asarray(feasible),
            "converged": np.asarray(converged),
        },
        best=best,
        wall_time_s=time.perf_counter() - t_start,
    )


def _check_tune(
    structure,
    design,
    records,
    objective,
    vary,
    system: SystemLike,
    smooth,
    substeps,
    limit_u2,
    numbers,
) -> tuple[
    AbstractSystem,
    tuple[Record | FrequencyBand | StationaryLoad, ...],
    tuple[str, ...],
    tuple[float, ...],
    int | str,
    float,
]:
    """The checked (system, records, vary, p schedule, substeps, limit)."""
    system = _check_system(system)
    if set(Design.field_names()) <= system.unread_fields:
        raise ParameterError(
            f"system = {system.name!r} has no design to tune: use 'hmdi'."
        )
    if isinstance(records, Record | FrequencyBand) or _stationary(records):
        records = (records,)
    records = tuple(records)
    if not records:
        raise ParameterError("records is empty: give at least one Record.")
    for r in records:
        if not _stationary(r):
            _check_record(r)
    objective.check(len(records))
    vary = _check_fields(vary, what="vary")
    irrelevant = [f for f in vary if f in system.unread_fields]
    if irrelevant:
        raise ParameterError(
            f"vary: {irrelevant[0]!r} does not enter system {system.name!r}; nothing "
            "to tune."
        )
    _check_modules(structure, design)
    for r in records:
        _check_linear(r, structure, design, system, vary)
    schedule = (smooth,) if isinstance(smooth, int | float) else tuple(smooth)
    if not schedule:
        raise ParameterError("smooth is empty: give p or a schedule of p values.")
    schedule = tuple(_check_smooth(p) for p in schedule)
    if any(b <= a for a, b in zip(schedule, schedule[1:], strict=False)):
        raise ParameterError(f"smooth = {schedule!r} must increase.")
    substeps = check_substeps(substeps)
    limit = math.inf
    if limit_u2 is not None:
        try:
            limit = float(limit_u2)
        except (TypeError, ValueError):
            limit = float("nan")
        if not (math.isfinite(limit) and limit > 0):
            raise ParameterError(
                f"limit_u2 = {limit_u2!r} is out of range: it must be > 0 and finite."
            )
    n = numbers
    for name, ok in (
        ("max_steps", isinstance(n["max_steps"], int) and n["max_steps"] >= 1),
        ("max_outer", isinstance(n["max_outer"], int) and n["max_outer"] >= 1),
        ("rtol", n["rtol"] > 0),
        ("atol", n["atol"] > 0),
        ("feas_tol", n["feas_tol"] >= 0),
    ):
        if not ok:
            raise ParameterError(f"{name} = {n[name]!r} is out of range.")
    return system, records, vary, schedule, substeps, limit


def box_substeps(
    substeps: int | str,
    structure: Structure,
    design: Design,
    records: Sequence[Record | FrequencyBand | StationaryLoad],
    vary: Sequence[str],
    lo: np.ndarray,
    hi: np.ndarray,
    system: AbstractSystem,
) -> tuple[int, ...]:
    """Substeps per record for a search inside the box [lo, hi] of the `vary`
    fields: the spectral bound (`solve._step`) over 5 points per field (3 for 4
    fields, the corners and the centre for more), which brackets the extremes of
    the modes that the tuned fields move."""
    k = len(vary)
    per = 5 if k <= 3 else 3 if k == 4 else 2
    axes = [np.linspace(a, b, per) for a, b in zip(lo, hi, strict=True)]
    pts = np.stack([m.ravel() for m in np.meshgrid(*axes, indexing="ij")], axis=1)
    if per == 2:
        pts = np.vstack([pts, 0.5 * (np.asarray(lo) + np.asarray(hi))])
    values = {f: pts[:, i] for i, f in enumerate(vary)}
    bound = spectral_bound(structure, design, system, values)
    out = []
    for r in records:
        if not isinstance(r, Record):  # a FrequencyBand or a StationaryLoad
            out.append(1)
        else:
            out.append(
                int(
                    record_substeps(substeps, [float(r.dt)], [r.name], bound, system)[0]
                )
            )
    return tuple(out)


def _polish(theta, a, u, obj, lo, hi, true, u_max, rounds=3):
    """A local search on the true peaks around the chosen optimum: `rounds`
    stencils of 7^k points (3^k for 3-4 fields; none for more), spaced 0.5 % of
    each range and then five times finer each round, inside the bounds; the best point whose
    true u2 stays within `u_max` is kept if it beats the start. The smooth optimum
    sits a little away from the true one where the true peak has kinks (a jump of
    the arg-max sample), which a fine grid of true peaks would find.

    **Returns:** (theta, a_c/g per record, u2/(2 l_x) per record, objective).
    """
    k = theta.size
    if k > 4:
        return theta, a, u, obj
    side = np.arange(-3, 4) if k <= 2 else np.arange(-1, 2)
    offsets = np.stack(np.meshgrid(*([side] * k), indexing="ij"), -1).reshape(-1, k)
    step = 0.005 * (hi - lo)
    for _ in range(rounds):
        pts = np.clip(theta + offsets * step, lo, hi)
        a_p, u_p, obj_p, u_w = true(pts)
        ok = np.isfinite(obj_p) & (u_w <= u_max)
        if ok.any():
            i = int(np.argmin(np.where(ok, obj_p, np.inf)))
            if obj_p[i] < obj:
                theta, a, u, obj = pts[i], a_p[i], u_p[i], obj_p[i]
        step = step / 5
    return theta, a, u, obj


def _pick(feasible, obj_true, u_worst) -> int:
    """The best feasible start, else the least infeasible one."""
    if feasible.any():
        return int(np.argmin(np.where(feasible, obj_true, np.inf)))
    if np.isfinite(obj_true).any():
        return int(np.argmin(np.where(np.isfinite(u_worst), u_worst, np.inf)))
    raise SolverError(
        "tune: the true peaks are non-finite at every start's result; check the "
        "bounds (very short periods may need substeps > 1)."
    )


def _active(vary, theta, lo, hi) -> list[str]:
    """The bounds that the optimum sits on."""
    active = []
    for f, v, a, c in zip(vary, theta, lo, hi, strict=True):
        if (v - a) <= 1e-4 * (c - a):
            active.append(f"{f} >= {a:g}")
        elif (c - v) <= 1e-4 * (c - a):
            active.append(f"{f} <= {c:g}")
    return active
