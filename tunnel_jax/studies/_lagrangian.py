"""The solver of `tune`: the augmented-Lagrangian objective of one problem, BFGS
from every start at once (optimistix, vmapped, sharded over the devices, the
problem's data compiled as constants), the p schedule with the limit correction,
and the true peaks at the optima."""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..model._params import Design, Structure
from ..runner._runner import batch_sharding, cached_jit, content_key
from ..solve._peaks import peaks
from ..systems._base import AbstractSystem
from ._band import FrequencyBand
from ._bounds import _to_phi, _to_theta
from ._forward import forward_mode
from ._objective import peak_values, values
from ._record_axis import run_record_points
from ._reduction import AbstractReduction
from ._theta import _anonymous, apply


_RHO0, _RHO_MAX = 10.0, 1e4  # augmented-Lagrangian penalty: first and largest


def _stationary(record) -> bool:
    """Whether `record` is a `tunnel_jax.stochastic.StationaryLoad` (imported here:
    the stochastic package imports this one)."""
    from ..stochastic._load import StationaryLoad

    return isinstance(record, StationaryLoad)


class _Problem(eqx.Module):
    """The smooth augmented-Lagrangian objective of one tuning problem."""

    structure: Structure
    design: Design
    records: tuple
    lo: Array
    hi: Array
    vary: tuple = eqx.field(static=True)
    system: AbstractSystem = eqx.field(static=True)
    substeps: tuple[int, ...] = eqx.field(static=True)  # one count per record
    objective: AbstractReduction = eqx.field(static=True)

    def responses(self, theta, p):
        """Smooth peaks [a_c/g of each record, u2/(2 l_x) of each record]."""
        outs = []
        for rec, k in zip(self.records, self.substeps, strict=True):
            if _stationary(rec):  # the stationary random response (smooth)
                s, d = apply(self.structure, self.design, self.vary, theta)
                v = jnp.stack(rec.evaluate(s, d, self.system)[:2])
            else:
                v, _ = values(
                    theta,
                    self.structure,
                    self.design,
                    rec,
                    self.vary,
                    self.system,
                    k,
                    p,
                    ("a_c_max_g", "u2_norm"),
                )
            outs.append(v)
        v = jnp.stack(outs)
        return jnp.concatenate([v[:, 0], v[:, 1]])

    def __call__(self, phi, args):
        lam, rho, limit, p = args
        theta = _to_theta(phi, self.lo, self.hi)
        r = forward_mode(lambda t: self.responses(t, p))(theta)
        n = len(self.records)
        a, u = r[:n], r[n:]
        obj = self.objective.smooth(a, p)
        c = u / limit - 1.0  # limit = inf without a limit: c = -1, no penalty
        pen = jnp.sum(jnp.maximum(0.0, lam + rho * c) ** 2 - lam**2) / (2 * rho)
        L = obj + pen
        return L, {"lagrangian": L, "objective": obj, "violation": jnp.max(c), "c": c}


#: The per-step history `_minimise` records, in its buffer's column order.
_HISTORY = ("lagrangian", "objective", "violation")


def _minimise(
    problem, phi0: Array, args, solver, max_steps: int
) -> tuple[Array, Array, Array, dict[str, Array]]:
    """BFGS from phi0 with the per-step history (optimistix's iteration, written
    out with the solver's public init/step/terminate so that it can record)."""
    import optimistix as optx

    tags: frozenset[object] = frozenset()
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
    carry0 = (
        phi0,
        jnp.array(0),
        dyn_state,
        aux0,
        jnp.array(False),
        optx.RESULTS.successful,
        hist0,
    )

    def cond(carry):
        _, k, _, _, done, result, _ = carry
        return ~done & (result == optx.RESULTS.successful) & (k < max_steps)

    def body(carry):
        phi, k, dyn, _, _, _, hist = carry
        st = eqx.combine(static_state, dyn)
        phi_new, st_new, aux = solver.step(problem, phi, args, options, st, tags)
        done, result = solver.terminate(problem, phi_new, args, options, st_new, tags)
        result = optx.RESULTS.where(
            jnp.all(jnp.isfinite(phi_new)), result, optx.RESULTS.nonfinite
        )
        hist = hist.at[k].set(jnp.stack([aux[h] for h in _HISTORY]))
        dyn_new, _ = eqx.partition(st_new, eqx.is_array)
        return phi_new, k + 1, dyn_new, aux, done, result, hist

    phi, k, _, _, done, result, hist = jax.lax.while_loop(cond, body, carry0)
    ok = done & (result == optx.RESULTS.successful)
    return phi, k, ok, {h: hist[:, i] for i, h in enumerate(_HISTORY)}


def _constant_jit(key: tuple, make):
    """`jax.jit(make())`, in the runner's one cache of compiled study functions
    (`cached_jit`): the problem's parameters and records are compile-time
    constants of the function (XLA folds what they fix), and a problem with the
    same content (a Pareto sweep's every limit) reuses it."""
    return cached_jit(("tune",) + key, lambda: jax.jit(make()))


def _batch_sharded(*arrays):
    """The arrays split over this process's devices along their first axis, where
    it divides evenly (the starts of a tuning run are independent)."""
    n_dev = len(jax.local_devices())
    if n_dev < 2 or arrays[0].shape[0] % n_dev:
        return arrays
    return jax.device_put(arrays, batch_sharding())


def _solve_starts(problem, phis, lams, rhos, limit, p, rtol, atol, max_steps):
    """BFGS from every start at once (vmap; sharded over the devices)."""

    def make():
        import optimistix as optx

        solver = optx.BFGS(rtol=rtol, atol=atol)

        def one(phi0, lam, rho, limit, p):
            phi, k, ok, hist = _minimise(
                problem, phi0, (lam, rho, limit, p), solver, max_steps
            )
            _, aux = problem(phi, (lam, rho, limit, p))
            return phi, k, ok, hist, aux

        return jax.vmap(one, in_axes=(0, 0, 0, 0, None))

    key = ("solve", content_key(problem), rtol, atol, max_steps)
    return _constant_jit(key, make)(*_batch_sharded(phis, lams, rhos, limit), p)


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
    key = ("true", content_key(statics), vary, system, substeps)
    return _constant_jit(key, make)(*_batch_sharded(thetas))


def _stationary_values(thetas, structure, design, load, vary, system):
    """A `StationaryLoad`'s (a_c/g, u2/(2 l_x), failed) at each row of `thetas`."""

    def make():
        def one(theta):
            s, d = apply(structure, design, vary, theta)
            return load.evaluate(s, d, system)

        return jax.vmap(one)

    key = ("stationary", content_key((structure, design, load)), vary, system)
    return _constant_jit(key, make)(*_batch_sharded(thetas))


class _Schedule:
    """The augmented-Lagrangian BFGS solves of every start through the p schedule,
    then the limit correction (see `run`)."""

    # Per start, set by `_stage`: whether BFGS converged, and the objective's
    # auxiliaries at the optimum (`"c"`: the constraints).
    ok: Array
    aux: dict[str, Array]

    def __init__(
        self,
        problem,
        lo,
        hi,
        limit,
        constrained,
        max_steps,
        max_outer,
        rtol,
        atol,
        feas_tol,
    ) -> None:
        self.problem, self.lo, self.hi = problem, lo, hi
        self.limit, self.constrained = limit, constrained
        self.max_steps, self.max_outer = max_steps, max_outer
        self.rtol, self.atol, self.feas_tol = rtol, atol, feas_tol
        # Per BFGS solve: the history arrays and k, and the scalars smooth, outer.
        self.parts: list[dict[str, Any]] = []

    def run(self, theta0, schedule, true):
        """The starts' optima, whether BFGS converged, whether the multipliers
        settled. With a limit, the last stage is repeated (at most twice) with the
        smooth limit raised by the ratio of the smooth to the true u2 at each
        start's optimum: the smooth peak is conservative (never below the true
        one), and the correction makes the true limit, not the smooth one, active."""
        n_starts, n_rec = theta0.shape[0], len(self.problem.records)
        self.phi = jnp.asarray(_to_phi(theta0, self.lo, self.hi))
        self.lam = jnp.zeros((n_starts, n_rec))
        self.rho = jnp.full((n_starts,), _RHO0)
        self.viol = np.zeros(n_starts)
        self.settled = np.ones(n_starts, bool)
        limits = np.full((n_starts, n_rec), self.limit)
        for p in schedule:
            self._stage(p, limits)
        if self.constrained:
            for _ in range(2):
                if not self._correct(schedule[-1], limits, true):
                    break
        return self.thetas(), np.asarray(self.ok), self.settled

    def _correct(self, p, limits, true) -> bool:
        """One limit correction at the last p (see `run`). A start keeps its
        corrected optimum only where the true u2 then meets the limit. Returns
        whether any limit moved."""
        _, u_true, _, _ = true(self.thetas())
        u_smooth = (np.asarray(self.aux["c"]) + 1.0) * limits
        ok = np.isfinite(u_true) & (u_true > 0)
        ratio = np.where(ok, u_smooth / np.where(ok, u_true, 1.0), 1.0)
        new = self.limit * np.maximum(ratio, 1.0) * (1 - 0.5 * self.feas_tol)
        if np.all(np.abs(new / limits - 1) < 0.5 * self.feas_tol):
            return False
        before = (self.phi, self.ok, self.settled, self.lam, self.rho, self.aux)
        old = limits.copy()
        limits[...] = new
        self._stage(p, limits)
        _, u_new, _, _ = true(self.thetas())
        keep = np.all(u_new <= self.limit * (1 + 0.5 * self.feas_tol), axis=1)
        pick = lambda a, b: jnp.where(  # noqa: E731
            jnp.asarray(keep).reshape((-1,) + (1,) * (jnp.ndim(a) - 1)), a, b
        )
        now = (self.phi, self.ok, self.settled, self.lam, self.rho, self.aux)
        (self.phi, self.ok, self.settled, self.lam, self.rho, self.aux) = jax.tree.map(
            pick, now, before
        )
        self.settled = np.asarray(self.settled)
        limits[~keep] = old[~keep]
        return True

    def thetas(self) -> np.ndarray:
        lo, hi = jnp.asarray(self.lo), jnp.asarray(self.hi)
        return np.asarray(_to_theta(self.phi, lo, hi))

    def _stage(self, p, limits):
        # A start whose limit could not be met with the last (more conservative)
        # smoothing starts this stage with fresh multipliers and penalty.
        fresh = jnp.asarray(self.viol > self.feas_tol)
        self.lam = jnp.where(fresh[:, None], 0.0, self.lam)
        self.rho = jnp.where(fresh, _RHO0, self.rho)
        prev_viol = np.full(self.viol.shape, np.inf)
        for outer in range(self.max_outer if self.constrained else 1):
            self.phi, k, self.ok, hist, self.aux = _solve_starts(
                self.problem,
                self.phi,
                self.lam,
                self.rho,
                jnp.asarray(limits),
                jnp.asarray(p),
                self.rtol,
                self.atol,
                self.max_steps,
            )
            self.parts.append(
                {
                    **{h: np.asarray(v) for h, v in hist.items()},
                    "k": np.asarray(k),
                    "smooth": p,
                    "outer": outer,
                }
            )
            if not self.constrained:
                break
            c = self.aux["c"]
            lam_new = jnp.maximum(0.0, self.lam + self.rho[:, None] * c)
            self.viol = np.asarray(jnp.max(jnp.maximum(c, 0.0), axis=1))
            moved = jnp.abs(lam_new - self.lam) <= 1e-3 * (1.0 + self.lam)
            self.settled = np.asarray(jnp.all(moved, axis=1)) & (
                self.viol <= self.feas_tol
            )
            grow = (self.viol > 0.25 * prev_viol) & (self.viol > self.feas_tol)
            raised = jnp.minimum(10.0 * self.rho, _RHO_MAX)
            self.rho = jnp.where(jnp.asarray(grow), raised, self.rho)
            prev_viol = self.viol
            self.lam = lam_new
            if self.settled.all():
                break

    def history(self, best: int) -> dict[str, np.ndarray]:
        """Per BFGS step of start `best`: p, outer, lagrangian, objective,
        violation."""
        parts = self.parts
        k = [h["k"][best] for h in parts]
        history = {
            key: np.concatenate(
                [np.full(n, h[key]) for n, h in zip(k, parts, strict=True)]
            )
            for key in ("smooth", "outer")
        }
        for key in _HISTORY:
            history[key] = np.concatenate(
                [h[key][best, :n] for n, h in zip(k, parts, strict=True)]
            )
        return history


def _true_objective(
    thetas, structure, design, records, vary, system, substeps, objective
):
    """The true peaks (`tunnel_jax.peaks`) at every start's result: a_c/g and
    u2/(2 l_x) per start and record (inf where the run failed), the objective and
    the worst u2 per start. The records run as one runner call with the record as
    an axis (one compile for a whole suite); frequency bands by their transfer
    function."""
    n_starts, n_rec = thetas.shape[0], len(records)
    a_true = np.empty((n_starts, n_rec))
    u_true = np.empty((n_starts, n_rec))
    sampled = [
        j
        for j, r in enumerate(records)
        if not (isinstance(r, FrequencyBand) or _stationary(r))
    ]
    if sampled:  # every record at every start: one runner call (the record axis)
        res = run_record_points(
            structure,
            design,
            [records[j] for j in sampled],
            np.asarray([substeps[j] for j in sampled]),
            vary,
            np.asarray(thetas),
            system,
        )
        for i, j in enumerate(sampled):
            a, u = res["a_c_max_g"][i], res["u2_norm"][i]
            bad = res["failed"][i] | ~np.isfinite(a) | ~np.isfinite(u)
            a_true[:, j] = np.where(bad, np.inf, a)
            u_true[:, j] = np.where(bad, np.inf, u)
    for j, rec in enumerate(records):
        if _stationary(rec):
            a, u, failed = _stationary_values(
                jnp.asarray(thetas), structure, design, rec, vary, system
            )
            a, u = np.asarray(a), np.asarray(u)
            bad = np.asarray(failed) | ~np.isfinite(a) | ~np.isfinite(u)
            a_true[:, j] = np.where(bad, np.inf, a)
            u_true[:, j] = np.where(bad, np.inf, u)
            continue
        if not isinstance(rec, FrequencyBand):
            continue
        a, u, failed = _true_peaks(
            jnp.asarray(thetas),
            structure,
            design,
            _anonymous(rec),
            vary,
            system,
            substeps[j],
        )
        a, u = np.asarray(a), np.asarray(u)
        bad = np.asarray(failed) | ~np.isfinite(a) | ~np.isfinite(u)
        a_true[:, j] = np.where(bad, np.inf, a)
        u_true[:, j] = np.where(bad, np.inf, u)
    obj = objective.true(a_true)
    return a_true, u_true, obj, u_true.max(axis=1)
