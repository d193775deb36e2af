"""Gradient-based tuning on the stationary random response: minimise the RMS (or
the expected peak) of a_c over some design fields, inside box bounds, with an
optional limit on the expected peak u2/(2 l_x), through the tuner `tune` (a
`StationaryLoad` as its load case)."""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import numpy as np

from ..model._params import ParameterError
from ..runner._axes import check_field, with_fields
from ..studies._bounds import DEFAULT_BOUNDS
from ..systems._model import SystemLike
from ._load import StationaryLoad
from ._peak import AbstractPeakFactor
from ._response import _DAVENPORT, _check


__all__ = ["StochasticTuneResult", "stochastic_tune"]


@dataclasses.dataclass(frozen=True)
class StochasticTuneResult:
    """The outcome of `stochastic_tune`.

    **Fields:** `values` `{field: optimum}`, `design`, `structure`; `objective`
    (`"rms"` or `"peak"`) and its value `a_c_g` (RMS or expected peak of a_c / g);
    `u2_norm` (the expected peak u2 / (2 l_x)), `limit_u2`, `feasible`,
    `converged` (as `tune`'s: BFGS terminated on its tolerances, the multipliers
    settled, the point is feasible), `start` (the grid point it started from),
    `bounds`, `result` (`tune`'s `TuneResult`).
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
    result: Any = None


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
    peak_factor: AbstractPeakFactor = _DAVENPORT,
    grid_points: int = 7,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 200,
) -> StochasticTuneResult:
    """Minimise the RMS (or the expected peak) of a_c / g over `vary`, through
    the tuner `tunnel_jax.tune` with a `StationaryLoad`.

    A coarse grid (`grid_points` per field, one vmapped batch) gives the start:
    the best feasible grid point. From it `tune` runs its BFGS on the
    box-transformed parameters with exact gradients (forward mode through the
    implicit differentiation of the equivalent-linear fixed point) and the u2
    limit (on the expected peak u2 / (2 l_x)) as its augmented-Lagrangian term;
    this is `tune(structure, design, StationaryLoad(psd, duration, peak_factor,
    objective), "single", vary, bounds, limit_u2, starts=[start], smooth=2.0)`
    (the p of the smooth peak does not enter a stationary response).

    **Arguments:**

    - `structure`, `design`, `psd`, `system`, `duration`, `peak_factor`: as for
      `stochastic_response`.
    - `vary`: fields of `Design` or `Structure`; `bounds`: `{field: (lo, hi)}`
      (`tunnel_jax.studies.DEFAULT_BOUNDS` where not given).
    - `limit_u2`: the largest expected peak u2 / (2 l_x), or None.
    - `objective`: `"rms"` or `"peak"`.
    - `grid_points`: the start grid; `rtol`, `atol`, `max_steps`: `tune`'s BFGS.

    **Returns:** a `StochasticTuneResult` (`result`: `tune`'s `TuneResult`).
    """
    from ..studies._tune import tune

    system = _check(structure, design, psd, system, duration, peak_factor)
    if objective not in ("rms", "peak"):
        raise ParameterError(
            f"objective = {objective!r} is unknown: use 'rms' or 'peak'."
        )
    if not (isinstance(grid_points, int) and grid_points >= 2):
        raise ParameterError(f"grid_points = {grid_points!r} must be an integer >= 2.")
    vary = (vary,) if isinstance(vary, str) else tuple(vary)
    if not vary:
        raise ParameterError("vary is empty: give at least one field.")
    vary = tuple(check_field("vary", v, system) for v in vary)
    bounds = {
        **{k: DEFAULT_BOUNDS[k] for k in vary if k in DEFAULT_BOUNDS},
        **(bounds or {}),
    }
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
    load = StationaryLoad(psd, duration, peak_factor, objective)

    def evaluate(theta):
        s, d = with_fields(structure, design, dict(zip(vary, theta, strict=True)))
        return load.evaluate(s, d, system)

    axes = np.meshgrid(
        *(np.linspace(bounds[k][0], bounds[k][1], grid_points) for k in vary),
        indexing="ij",
    )
    pts = np.stack([a.ravel() for a in axes], axis=1)
    a, u2, failed = (np.asarray(v) for v in jax.jit(jax.vmap(evaluate))(pts))
    score = np.where(failed, np.inf, a)
    if limit_u2 is not None:
        score = np.where(u2 <= limit_u2, score, np.inf)
        if not np.isfinite(score).any():  # none feasible: the least violation
            score = np.where(failed, np.inf, u2)
    start = pts[int(np.argmin(score))]
    res = tune(
        structure,
        design,
        load,
        "single",
        vary,
        {k: bounds[k] for k in vary},
        limit_u2,
        starts=start[None, :],
        system=system,
        smooth=2.0,
        max_steps=max_steps,
        rtol=rtol,
        atol=atol,
    )
    return StochasticTuneResult(
        values=res.values,
        design=res.design,
        structure=res.structure,
        objective=objective,
        a_c_g=res.a_c_max_g,
        u2_norm=res.u2_norm,
        limit_u2=limit_u2,
        feasible=res.feasible,
        converged=res.converged,
        start={k: float(v) for k, v in zip(vary, start, strict=True)},
        bounds=res.bounds,
        result=res,
    )
