"""Gradient-based (robust) HMDI design: minimise the (smooth) peak a_c/g for one
record, or the mean / worst over a suite, inside box bounds and an optional
u2/(2 l_x) limit, from several starts in parallel; the optimum is re-evaluated with
the true peaks of `tunnel_jax.peaks`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ..runner._axes import DESIGN_FIELDS
from ..solve._peaks import SolverError, check_substeps, peaks
from ..systems._base import AbstractSystem
from ._objective import (
    FrequencyBand,
    _anonymous,
    _check_fields,
    _check_linear,
    _check_modules,
    _check_record,
    _check_smooth,
    _check_system,
    _pnorm,
    apply,
    current,
    forward_mode,
    peak_values,
    values,
)


__all__ = ["DEFAULT_BOUNDS", "TuneResult", "parse_bounds", "tune"]

#: Box bounds used by `tune` where the caller gives none (the map ranges of
#: NOTES.md and the physical ranges of the other common design fields).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "T_h": (0.5, 3.0),
    "eta_I": (0.0, 0.5),
    "eta_h": (0.01, 0.3),
    "zeta_h": (0.0, 0.3),
    "beta": (-0.75, 0.75),
    "gamma": (0.05, 1.0),
    "u_y": (0.05, 0.5),
    "T_is": (1.0, 4.0),
    "zeta_is": (0.01, 0.3),
    "psi": (0.0, 1.0),
}


# --------------------------------------------------------------------- tuning
def parse_bounds(specs: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Parse command-line bounds `NAME=LO:HI` (e.g. `T_h=0.5:3.0`).

    **Arguments:** a sequence of strings.

    **Returns:** `{name: (lo, hi)}`. Raises `ParameterError` on a malformed one.
    """
    out: dict[str, tuple[float, float]] = {}
    for spec in specs:
        name, eq, rng = str(spec).partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            if not (eq and colon):
                raise ValueError
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError(
                f"bounds {spec!r} is not of the form NAME=LO:HI, e.g. T_h=0.5:3.0."
            ) from None
    return out


def _check_bounds(bounds, vary, structure, design) -> tuple[np.ndarray, np.ndarray]:
    bounds = {} if bounds is None else dict(bounds)
    extra = sorted(set(bounds) - set(vary))
    if extra:
        raise ParameterError(
            f"bounds names {extra[0]!r}, which is not varied (vary = {', '.join(vary)})."
        )
    lo, hi = np.empty(len(vary)), np.empty(len(vary))
    for i, f in enumerate(vary):
        if f in bounds:
            b = bounds[f]
        elif f in DEFAULT_BOUNDS:
            b = DEFAULT_BOUNDS[f]
        else:
            raise ParameterError(
                f"bounds: {f!r} has no default range; give bounds={{{f!r}: (lo, hi)}}."
            )
        try:
            a, c = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ParameterError(
                f"bounds[{f!r}] = {b!r} must be a pair (lo, hi) of numbers."
            ) from None
        if not (math.isfinite(a) and math.isfinite(c)) or a >= c:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}): the lower bound must be finite and "
                "below the upper bound."
            )
        try:
            apply(structure, design, (f,), [np.array([a, c])])
        except ParameterError as e:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}) is out of range: {e}"
            ) from e
        lo[i], hi[i] = a, c
    return lo, hi


def _halton(n: int, k: int) -> np.ndarray:
    """The first n points (after the origin) of the Halton sequence in [0, 1)^k."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61]
    if k > len(primes):
        raise ParameterError(f"at most {len(primes)} varied fields, got {k}.")
    out = np.empty((n, k))
    for j in range(k):
        b = primes[j]
        for i in range(n):
            f, r, m = 1.0, 0.0, i + 1
            while m > 0:
                f /= b
                r += f * (m % b)
                m //= b
            out[i, j] = r
    return out


def _check_starts(starts, structure, design, vary, lo, hi) -> np.ndarray:
    start = current(structure, design, vary)
    for f, v, a, c in zip(vary, start, lo, hi, strict=True):
        if not a <= v <= c:
            raise ParameterError(
                f"the start {f} = {float(v):g} (the value in the given "
                f"{'Design' if f in DESIGN_FIELDS else 'Structure'}) lies outside "
                f"its bounds [{float(a):g}, {float(c):g}]."
            )
    if isinstance(starts, bool):
        raise ParameterError(f"starts = {starts!r} must be an int or an array.")
    if isinstance(starts, int | np.integer):
        if starts < 1:
            raise ParameterError(f"starts = {starts!r} must be >= 1.")
        u = _halton(int(starts) - 1, len(vary))
        return np.vstack([start, lo + (hi - lo) * u])
    pts = np.asarray(starts, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != len(vary) or pts.shape[0] < 1:
        raise ParameterError(
            f"starts has shape {pts.shape}; it must be an int or an array of shape "
            f"(n, {len(vary)}) (one row per start, columns {', '.join(vary)})."
        )
    bad = ~np.all((pts >= lo) & (pts <= hi) & np.isfinite(pts), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"start {i} = {pts[i].tolist()} lies outside the bounds "
            f"{list(zip(lo.tolist(), hi.tolist(), strict=True))}."
        )
    return pts


# The box is mapped by theta = lo + (hi - lo) sin^2(phi): every phi is feasible,
# the model is never evaluated outside the box, and an optimum on a bound is a
# regular (quadratic) minimum in phi, reached at finite phi.
_EDGE = 1e-3  # starts on a bound are moved this fraction of the range inside
_RHO0, _RHO_MAX = 10.0, 1e4  # augmented-Lagrangian penalty: first and largest


def _to_phi(theta, lo, hi):
    u = np.clip((theta - lo) / (hi - lo), _EDGE, 1 - _EDGE)
    return np.arcsin(np.sqrt(u))


def _to_theta(phi, lo, hi):
    return lo + (hi - lo) * jnp.sin(phi) ** 2


def _aggregate(a, objective, p):
    if objective == "worst":
        return _pnorm(a, p)
    return jnp.mean(a)


class _Problem(eqx.Module):
    """The smooth augmented-Lagrangian objective of one tuning problem."""

    structure: Structure
    design: Design
    records: tuple
    lo: Array
    hi: Array
    vary: tuple = eqx.field(static=True)
    system: AbstractSystem = eqx.field(static=True)
    substeps: int = eqx.field(static=True)
    objective: str = eqx.field(static=True)

    def responses(self, theta, p):
        """Smooth peaks [a_c/g of each record, u2/(2 l_x) of each record]."""
        outs = []
        for rec in self.records:
            v, _ = values(theta, self.structure, self.design, rec, self.vary,
                           self.system, self.substeps, p, ("a_c_max_g", "u2_norm"))  # fmt: skip
            outs.append(v)
        v = jnp.stack(outs)
        return jnp.concatenate([v[:, 0], v[:, 1]])

    def __call__(self, phi, args):
        lam, rho, limit, p = args
        theta = _to_theta(phi, self.lo, self.hi)
        r = forward_mode(lambda t: self.responses(t, p))(theta)
        n = len(self.records)
        a, u = r[:n], r[n:]
        obj = _aggregate(a, self.objective, p)
        c = u / limit - 1.0  # limit = inf without a limit: c = -1, no penalty
        pen = jnp.sum(jnp.maximum(0.0, lam + rho * c) ** 2 - lam**2) / (2 * rho)
        L = obj + pen
        return L, {"lagrangian": L, "objective": obj, "violation": jnp.max(c),
                   "c": c}  # fmt: skip


#: The per-step history `_minimise` records, in its buffer's column order.
_HISTORY = ("lagrangian", "objective", "violation")


def _minimise(problem, phi0, args, solver, max_steps):
    """BFGS from phi0 with the per-step history (optimistix's iteration, written
    out with the solver's public init/step/terminate so that it can record)."""
    import optimistix as optx

    tags = frozenset()
    options: dict = {}
    f_struct = jax.ShapeDtypeStruct((), phi0.dtype)
    aux_struct = jax.eval_shape(lambda: problem(phi0, args)[1])
    state = solver.init(problem, phi0, args, options, f_struct, aux_struct, tags)
    dyn_state, static_state = eqx.partition(state, eqx.is_array)
    # One (max_steps, 3) buffer and one write per step, not three arrays written
    # at the same index: XLA:CPU's multi-output fusion (a default, see _config.py)
    # fuses sibling scatters that share their indices, and its loop emitter then
    # aborts the process (benchmarks/xla_flag_crash_repro.py).
    hist0 = jnp.full((max_steps, len(_HISTORY)), jnp.nan)
    aux0 = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), aux_struct)
    carry0 = (phi0, jnp.array(0), dyn_state, aux0, jnp.array(False),
              optx.RESULTS.successful, hist0)  # fmt: skip

    def cond(carry):
        _, k, _, _, done, result, _ = carry
        return ~done & (result == optx.RESULTS.successful) & (k < max_steps)

    def body(carry):
        phi, k, dyn, _, _, _, hist = carry
        st = eqx.combine(static_state, dyn)
        phi_new, st_new, aux = solver.step(problem, phi, args, options, st, tags)
        done, result = solver.terminate(problem, phi_new, args, options, st_new, tags)
        result = optx.RESULTS.where(jnp.all(jnp.isfinite(phi_new)), result,
                                    optx.RESULTS.nonfinite)  # fmt: skip
        hist = hist.at[k].set(jnp.stack([aux[h] for h in _HISTORY]))
        dyn_new, _ = eqx.partition(st_new, eqx.is_array)
        return phi_new, k + 1, dyn_new, aux, done, result, hist

    phi, k, _, _, done, result, hist = jax.lax.while_loop(cond, body, carry0)
    ok = done & (result == optx.RESULTS.successful)
    return phi, k, ok, {h: hist[:, i] for i, h in enumerate(_HISTORY)}


_COMPILED: dict = {}
_COMPILED_MAX = 8


def _content_key(tree) -> str:
    """A digest of a pytree's structure (static fields included) and values."""
    leaves, treedef = jax.tree.flatten(tree)
    h = hashlib.sha256(str(treedef).encode())
    for x in leaves:
        a = np.asarray(x)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _constant_jit(key: tuple, make):
    """`jax.jit(make())`, cached by `key`: the problem's parameters and records are
    compile-time constants of the function (XLA folds what they fix), and a
    problem with the same content (a Pareto sweep's every limit) reuses it."""
    fn = _COMPILED.get(key)
    if fn is None:
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        fn = _COMPILED[key] = jax.jit(make())
    return fn


def _batch_sharded(*arrays):
    """The arrays split over the devices along their first axis, where it divides
    evenly (the starts of a tuning run are independent)."""
    n_dev = len(jax.devices())
    if n_dev < 2 or arrays[0].shape[0] % n_dev:
        return arrays
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()), ("batch",))
    return jax.device_put(arrays, NamedSharding(mesh, PartitionSpec("batch")))


def _solve_starts(problem, phis, lams, rhos, limit, p, rtol, atol, max_steps):
    """BFGS from every start at once (vmap; sharded over the devices)."""

    def make():
        import optimistix as optx

        solver = optx.BFGS(rtol=rtol, atol=atol)

        def one(phi0, lam, rho, limit, p):
            phi, k, ok, hist = _minimise(problem, phi0, (lam, rho, limit, p), solver,
                                         max_steps)  # fmt: skip
            _, aux = problem(phi, (lam, rho, limit, p))
            return phi, k, ok, hist, aux

        return jax.vmap(one, in_axes=(0, 0, 0, None, None))

    key = ("solve", _content_key(problem), rtol, atol, max_steps)
    return _constant_jit(key, make)(*_batch_sharded(phis, lams, rhos), limit, p)


def _true_peaks(thetas, structure, design, record, vary, system, substeps):
    """The true peaks (`tunnel_jax.peaks`, or the exact band maximum) at each row
    of `thetas`."""

    def make():
        def one(theta):
            s, d = apply(structure, design, vary, theta)
            if isinstance(record, FrequencyBand):  # exact transfer function
                pk = peak_values(s, d, record, system, 1, None)
                return pk["a_c_max_g"], pk["u2_norm"], pk["failed"]
            pk = peaks(s, d, record, system, substeps=substeps)
            return pk.a_c_max_g, pk.u2_norm, pk.failed

        return jax.vmap(one)

    statics = (structure, design, record)
    key = ("true", _content_key(statics), vary, system, substeps)
    return _constant_jit(key, make)(*_batch_sharded(thetas))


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
    records: Record | Sequence[Record],
    objective: Literal["mean", "worst", "single"] = "mean",
    vary: Sequence[str] | str = ("T_h", "eta_I"),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    limit_u2: float | None = None,
    starts: int | Float[ArrayLike, "n k"] = 8,
    *,
    system="hmdi",
    smooth: float | Sequence[float] = (64.0, 256.0, 1024.0),
    substeps: int = 1,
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
    limit meets the true one. The solve runs through the p schedule `smooth`
    (each stage warm-started from the last); every start's result is then
    evaluated with the true peaks of `tunnel_jax.peaks`, feasibility is checked
    on them, and the best feasible start is returned.

    **Arguments:**

    - `structure`, `design`: the parameters; the values of the `vary` fields in
      them are the first start and must lie inside the bounds.
    - `records`: a `Record` or a sequence of them (any lengths); `FrequencyBand`s
      for linear systems (their true peak is the maximum of the exact
      steady-state amplitude over the band's Omega values).
    - `objective`: `"mean"`, `"worst"` or `"single"` (one record only).
    - `vary`: fields of `Design` or `Structure` to tune (not `n`).
    - `bounds`: `{field: (lo, hi)}`, lo < hi, inside the field's own range;
      `DEFAULT_BOUNDS` for the fields not given.
    - `limit_u2`: the largest allowed u2/(2 l_x), or None for no limit.
    - `starts`: a number of starts (the design's values, then Halton points of
      the box) or an array `(n, len(vary))` of starts inside the bounds.
    - `system`: `"hmdi"` (or `"isolated"` when only T_is, zeta_is or Structure
      fields vary).
    - `smooth`: the exponent p of the smooth peak, or an increasing schedule.
    - `substeps`: RK4 steps per record sample.
    - `max_steps`: BFGS steps per solve; `max_outer`: multiplier updates per p.
    - `rtol`, `atol`: BFGS tolerances (on phi and the objective).
    - `feas_tol`: relative tolerance of the u2 limit.

    **Returns:** a `TuneResult`. Raises `ParameterError` on bad input and
    `SolverError` if the true peaks at the optimum are non-finite.
    """
    import time

    t_start = time.perf_counter()
    system = _check_system(system)
    if set(Design.field_names()) <= system.unread_fields:
        raise ParameterError(
            f"system = {system.name!r} has no design to tune: use 'hmdi'."
        )
    if isinstance(records, Record | FrequencyBand):
        records = (records,)
    records = tuple(records)
    if not records:
        raise ParameterError("records is empty: give at least one Record.")
    for r in records:
        _check_record(r)
    if objective not in ("mean", "worst", "single"):
        raise ParameterError(
            f"objective = {objective!r} is unknown: use 'mean', 'worst' or 'single'."
        )
    if objective == "single" and len(records) != 1:
        raise ParameterError(
            f"objective = 'single' needs exactly one record, got {len(records)}."
        )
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
    if limit_u2 is not None:
        try:
            limit = float(limit_u2)
        except (TypeError, ValueError):
            limit = float("nan")
        if not (math.isfinite(limit) and limit > 0):
            raise ParameterError(
                f"limit_u2 = {limit_u2!r} is out of range: it must be > 0 and finite."
            )
    else:
        limit = math.inf
    for name, v, ok in (("max_steps", max_steps, isinstance(max_steps, int) and max_steps >= 1),
                        ("max_outer", max_outer, isinstance(max_outer, int) and max_outer >= 1),
                        ("rtol", rtol, rtol > 0), ("atol", atol, atol > 0),
                        ("feas_tol", feas_tol, feas_tol >= 0)):  # fmt: skip
        if not ok:
            raise ParameterError(f"{name} = {v!r} is out of range.")
    lo, hi = _check_bounds(bounds, vary, structure, design)
    theta0 = _check_starts(starts, structure, design, vary, lo, hi)

    problem = _Problem(
        structure, design, tuple(_anonymous(r) for r in records), jnp.asarray(lo),
        jnp.asarray(hi), vary, system, substeps, objective,
    )  # fmt: skip
    n_starts, n_rec = theta0.shape[0], len(records)
    phi = jnp.asarray(_to_phi(theta0, lo, hi))
    lam = jnp.zeros((n_starts, n_rec))
    rho = jnp.full((n_starts,), _RHO0)
    ok = np.zeros(n_starts, bool)
    settled = np.ones(n_starts, bool)
    viol = np.zeros(n_starts)
    hist_parts: list[dict[str, np.ndarray]] = []
    for p in schedule:
        # A start whose limit could not be met with the last (more conservative)
        # smoothing starts this stage with fresh multipliers and penalty.
        fresh = jnp.asarray(viol > feas_tol)
        lam = jnp.where(fresh[:, None], 0.0, lam)
        rho = jnp.where(fresh, _RHO0, rho)
        prev_viol = np.full(n_starts, np.inf)
        for outer in range(max_outer if limit_u2 is not None else 1):
            phi, k, ok, hist, aux = _solve_starts(
                problem, phi, lam, rho, jnp.asarray(limit), jnp.asarray(p), rtol,
                atol, max_steps,
            )  # fmt: skip
            hist_parts.append({**{h: np.asarray(v) for h, v in hist.items()},
                               "k": np.asarray(k), "smooth": p, "outer": outer})  # fmt: skip
            if limit_u2 is None:
                break
            c = aux["c"]
            lam_new = jnp.maximum(0.0, lam + rho[:, None] * c)
            viol = np.asarray(jnp.max(jnp.maximum(c, 0.0), axis=1))
            settled = np.asarray(
                jnp.all(jnp.abs(lam_new - lam) <= 1e-3 * (1.0 + lam), axis=1)
            ) & (viol <= feas_tol)
            grow = (viol > 0.25 * prev_viol) & (viol > feas_tol)
            rho = jnp.where(jnp.asarray(grow), jnp.minimum(10.0 * rho, _RHO_MAX), rho)
            prev_viol = viol
            lam = lam_new
            if settled.all():
                break
    ok = np.asarray(ok)
    thetas = np.asarray(_to_theta(phi, jnp.asarray(lo), jnp.asarray(hi)))

    # The true peaks (tunnel_jax.peaks) at every start's result.
    a_true = np.empty((n_starts, n_rec))
    u_true = np.empty((n_starts, n_rec))
    for j, rec in enumerate(records):
        a, u, failed = _true_peaks(jnp.asarray(thetas), structure, design,
                                   _anonymous(rec), vary, system, substeps)  # fmt: skip
        a, u = np.asarray(a), np.asarray(u)
        bad = np.asarray(failed) | ~np.isfinite(a) | ~np.isfinite(u)
        a_true[:, j] = np.where(bad, np.inf, a)
        u_true[:, j] = np.where(bad, np.inf, u)
    if objective == "worst":
        obj_true = a_true.max(axis=1)
    else:
        obj_true = a_true.mean(axis=1)
    u_worst = u_true.max(axis=1)
    feasible = np.isfinite(obj_true) & (
        (u_worst <= limit * (1 + feas_tol)) if limit_u2 is not None else True
    )
    converged = ok & settled & feasible
    if feasible.any():
        best = int(np.argmin(np.where(feasible, obj_true, np.inf)))
    elif np.isfinite(obj_true).any():
        best = int(np.argmin(np.where(np.isfinite(u_worst), u_worst, np.inf)))
    else:
        raise SolverError(
            "tune: the true peaks are non-finite at every start's result; check the "
            "bounds (very short periods may need substeps > 1)."
        )
    theta_b = thetas[best]
    s_opt, d_opt = apply(structure, design, vary, theta_b)
    active = []
    for f, v, a, c in zip(vary, theta_b, lo, hi, strict=True):
        if (v - a) <= 1e-4 * (c - a):
            active.append(f"{f} >= {a:g}")
        elif (c - v) <= 1e-4 * (c - a):
            active.append(f"{f} <= {c:g}")
    if limit_u2 is not None:
        for j, rec in enumerate(records):
            if (
                u_true[best, j] >= limit * (1 - 10 * feas_tol)
                or float(lam[best, j]) > 0
            ):
                active.append(f"u2_norm <= {limit:g} ({rec.name})")
    history = {
        "smooth": np.concatenate(
            [np.full(h["k"][best], h["smooth"]) for h in hist_parts]
        ),
        "outer": np.concatenate(
            [np.full(h["k"][best], h["outer"]) for h in hist_parts]
        ),
    }
    for key in ("lagrangian", "objective", "violation"):
        history[key] = np.concatenate(
            [h[key][best, : h["k"][best]] for h in hist_parts]
        )
    return TuneResult(
        vary=vary,
        values={f: float(v) for f, v in zip(vary, theta_b, strict=True)},
        structure=s_opt,
        design=d_opt,
        a_c_max_g=float(obj_true[best]),
        a_c_max_g_records=tuple(float(v) for v in a_true[best]),
        u2_norm=float(u_worst[best]),
        u2_norm_records=tuple(float(v) for v in u_true[best]),
        objective=objective,
        records=tuple(r.name for r in records),
        limit_u2=None if limit_u2 is None else limit,
        bounds={f: (float(a), float(c)) for f, a, c in zip(vary, lo, hi, strict=True)},
        smooth=schedule,
        feasible=bool(feasible[best]),
        converged=bool(converged[best]),
        active=tuple(active),
        history=history,
        starts={
            "theta0": theta0,
            "theta": thetas,
            "a_c_max_g": obj_true,
            "u2_norm": u_worst,
            "feasible": np.asarray(feasible),
            "converged": np.asarray(converged),
        },  # fmt: skip
        best=best,
        wall_time_s=time.perf_counter() - t_start,
    )
