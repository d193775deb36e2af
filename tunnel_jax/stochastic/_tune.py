"""Gradient-based tuning on the stationary random response: minimise the RMS (or
the expected peak) of a_c over some design fields, inside box bounds, with an
optional limit on the expected peak u2/(2 l_x)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array

from ..model._params import ParameterError
from ..runner._axes import check_field, with_fields
from ..studies._bounds import DEFAULT_BOUNDS
from ..systems._model import SystemLike
from ._peak import Davenport
from ._response import _check, stochastic_response


__all__ = ["StochasticTuneResult", "stochastic_tune"]


@dataclasses.dataclass(frozen=True)
class StochasticTuneResult:
    """The outcome of `stochastic_tune`.

    **Fields:** `values` `{field: optimum}`, `design`, `structure`; `objective`
    (`"rms"` or `"peak"`) and its value `a_c_g` (RMS or expected peak of a_c / g);
    `u2_norm` (the expected peak u2 / (2 l_x)), `limit_u2`, `feasible`,
    `converged` (BFGS terminated on its tolerances and the fixed point
    converged), `start` (the grid point it started from), `bounds`.
    """

    values: dict[str, float]
    design: object
    structure: object
    objective: str
    a_c_g: float
    u2_norm: float
    limit_u2: float | None
    feasible: bool
    converged: bool
    start: dict[str, float]
    bounds: dict[str, tuple[float, float]]


def stochastic_tune(
    structure,
    design,
    psd,
    vary=("T_h", "eta_I"),
    bounds=None,
    limit_u2: float | None = None,
    *,
    objective: str = "rms",
    system: SystemLike = "hmdi",
    duration: float = 20.0,
    grid_points: int = 7,
    penalty: float = 1e3,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200,
) -> StochasticTuneResult:
    """Minimise the RMS (or Davenport expected peak) of a_c / g over `vary`.

    A coarse grid (`grid_points` per field, one vmapped batch) gives the start: the
    best feasible grid point. From it `optimistix.BFGS` minimises the objective
    with exact gradients (implicit differentiation of the equivalent-linear fixed
    point) on box-transformed parameters theta = lo + (hi - lo) sin^2(phi), the u2
    limit (on the expected peak u2 / (2 l_x)) a quadratic penalty
    `penalty` (u2/limit - 1)_+^2.

    **Arguments:**

    - `structure`, `design`, `psd`, `system`, `duration`: as for
      `stochastic_response`.
    - `vary`: fields of `Design` or `Structure`; `bounds`: `{field: (lo, hi)}`
      (`tunnel_jax.studies.DEFAULT_BOUNDS` where not given).
    - `limit_u2`: the largest expected peak u2 / (2 l_x), or None.
    - `objective`: `"rms"` or `"peak"`.
    - `grid_points`, `penalty`, `rtol`, `atol`, `max_steps`: the search.

    **Returns:** a `StochasticTuneResult`.
    """
    system = _check(structure, design, psd, system, duration, Davenport())
    if objective not in ("rms", "peak"):
        raise ParameterError(
            f"objective = {objective!r} is unknown: use 'rms' or 'peak'."
        )
    vary = (vary,) if isinstance(vary, str) else tuple(vary)
    if not vary:
        raise ParameterError("vary is empty: give at least one field.")
    vary = tuple(check_field("vary", v, system) for v in vary)
    bounds = {**{k: DEFAULT_BOUNDS[k] for k in vary if k in DEFAULT_BOUNDS},
              **(bounds or {})}  # fmt: skip
    for k in vary:
        if k not in bounds:
            raise ParameterError(f"bounds: give (lo, hi) for {k!r}.")
        lo, hi = bounds[k]
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise ParameterError(
                f"bounds[{k!r}] = {bounds[k]!r}: need lo < hi, finite."
            )
    if limit_u2 is not None and not (np.isfinite(limit_u2) and limit_u2 > 0):
        raise ParameterError(f"limit_u2 = {limit_u2!r} must be > 0 and finite.")
    lo = jnp.array([bounds[k][0] for k in vary])
    hi = jnp.array([bounds[k][1] for k in vary])

    def evaluate(theta):
        s, d = with_fields(structure, design, dict(zip(vary, theta, strict=True)))
        r = stochastic_response(s, d, psd, system, duration=duration)
        a = (r.rms if objective == "rms" else r.peak)["a_c"] / s.g
        u2 = r.peak["u2"] / (2 * s.l_x)
        return a, u2, r.converged

    def loss(phi, _):
        theta = lo + (hi - lo) * jnp.sin(phi) ** 2
        a, u2, _ = evaluate(theta)
        if limit_u2 is None:
            return a
        return a + penalty * jnp.maximum(u2 / limit_u2 - 1, 0.0) ** 2

    axes = np.meshgrid(*(np.linspace(bounds[k][0], bounds[k][1], grid_points)
                         for k in vary), indexing="ij")  # fmt: skip
    pts = np.stack([a.ravel() for a in axes], axis=1)
    a, u2, ok = jax.jit(jax.vmap(evaluate))(jnp.asarray(pts))
    a, u2, ok = np.asarray(a), np.asarray(u2), np.asarray(ok)
    score = np.where(ok, a, np.inf)
    if limit_u2 is not None:
        score = np.where(u2 <= limit_u2, score, np.inf)
        if not np.isfinite(score).any():  # none feasible: the least violation
            score = np.where(ok, u2, np.inf)
    i = int(np.argmin(score))
    start = pts[i]
    frac = np.clip((start - np.asarray(lo)) / np.asarray(hi - lo), 1e-6, 1 - 1e-6)
    phi0 = jnp.asarray(np.arcsin(np.sqrt(frac)))
    sol: optx.Solution[Array, None] = optx.minimise(
        loss, optx.BFGS(rtol=rtol, atol=atol), phi0, max_steps=max_steps, throw=False
    )
    theta = np.asarray(lo + (hi - lo) * jnp.sin(sol.value) ** 2)
    a_t, u2_t, ok_t = (np.asarray(v) for v in evaluate(jnp.asarray(theta)))

    def penalised(a_, u2_):
        if limit_u2 is None:
            return a_
        return a_ + penalty * max(u2_ / limit_u2 - 1, 0.0) ** 2

    if not (np.isfinite(a_t) and penalised(a_t, u2_t) <= penalised(a[i], u2[i])):
        theta, a_t, u2_t = start, a[i], u2[i]  # BFGS did not improve on the grid
    values = {k: float(v) for k, v in zip(vary, theta, strict=True)}
    s, d = with_fields(structure, design, values)
    feasible = limit_u2 is None or bool(u2_t <= limit_u2 * (1 + 1e-3))
    return StochasticTuneResult(
        values=values, design=d, structure=s, objective=objective,
        a_c_g=float(a_t), u2_norm=float(u2_t), limit_u2=limit_u2, feasible=feasible,
        converged=bool(sol.result == optx.RESULTS.successful) and bool(ok_t),
        start={k: float(v) for k, v in zip(vary, start, strict=True)}, bounds=bounds,
    )  # fmt: skip
