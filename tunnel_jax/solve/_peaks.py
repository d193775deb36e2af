"""Peak responses by the one kernel: under a record (`peaks`) and in the harmonic
steady state (`steady_state`)."""

from __future__ import annotations

import dataclasses
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

from ..ground._motion import Harmonic, Record
from ..model._params import Design, ParameterError, Structure, in_range
from ..model._peak_table import PEAK_VARIABLES, peaks_from_maxima
from ..systems._model import Model, SystemLike
from ._accumulators import RunningMax
from ._forcing import HarmonicForcing, SampledForcing
from ._kernel import BLOCK, integrate
from ._step import check_substeps, model_substeps


__all__ = [
    "Peaks",
    "SolverError",
    "check_substeps",
    "make_peaks",
    "peaks",
    "steady_state",
]


class SolverError(RuntimeError):
    """An integration that did not finish or produced non-finite numbers."""


class Peaks(eqx.Module):
    """Peak responses of one run (or a batch of runs, leading dims `*b`).

    **Fields:** `a_c_max` (m/s^2), `a_c_max_g` (/g of the model), `u2_max` (m),
    `u2_norm` (u2_max / (2 l_x)), `stroke_max` (max |u2 - u1|, m), `u_h_max` (m),
    `failed` (True where the solve stopped or went non-finite). Fields that do not
    apply to the system (u2 for `"fixed"`, u_h unless `"hmdi"`) are None.
    """

    a_c_max: Float[Array, "*b"]
    a_c_max_g: Float[Array, "*b"]
    u2_max: Float[Array, "*b"] | None
    u2_norm: Float[Array, "*b"] | None
    stroke_max: Float[Array, "*b"] | None
    u_h_max: Float[Array, "*b"] | None
    failed: Bool[Array, "*b"]

    def __str__(self) -> str:
        """The peaks with their units, one per line."""
        from ..model._format import format_peaks

        return format_peaks(self)

    def as_dict(self) -> dict[str, float | None]:
        """The peaks as plain floats (JSON-ready); None where not applicable."""
        keys = [f.name for f in dataclasses.fields(self) if f.name != "failed"]
        return {
            k: (None if getattr(self, k) is None else float(getattr(self, k)))
            for k in keys
        }


def make_peaks(model: Model, running: dict, failed) -> Peaks:
    """`Peaks` from running maxima keyed by output (`a_c`, `u2`, `stroke`, `u_h`).

    A point whose parameters are out of range (`in_range`: the check that holds
    where they are traced) is `failed`, with NaN peaks."""
    ok = in_range(model.structure, model.design)
    failed = failed | ~ok
    # NaN values and NaN gradients, in each value's precision
    running = {
        k: v * jnp.where(ok, jnp.ones((), v.dtype), jnp.full((), jnp.nan, v.dtype))
        for k, v in running.items()
    }
    values = peaks_from_maxima(model.structure, running)
    fields: dict[str, Any] = {k: values.get(k) for k in PEAK_VARIABLES}
    return Peaks(**fields, failed=failed)


def peaks(
    structure: Structure,
    design: Design,
    record: Record,
    system: SystemLike = "hmdi",
    *,
    substeps: int | str = "auto",
    scale: Float[ArrayLike, ""] = 1.0,
) -> Peaks:
    """Peak responses under a record by fixed-step RK4 with running peaks.

    The step is h = dt / substeps, so no step straddles a kink of the linearly
    interpolated record; peaks are taken at the record's samples. The solver is
    `FsalRK4`: four evaluations of the vector field per step, the accelerations at
    each sample included. Nothing is stored per step, so this is the path to
    `jax.vmap` over large grids. It is pure and jit-able; a failed run has
    `failed = True` (never silent numbers). It is `integrate` with the
    `RunningMax` accumulator.

    **Arguments:**

    - `structure`, `design`: the parameters (any field may be batched by vmap).
    - `record`: a `Record`; a stack of records (`Record.stack`) gives `Peaks`
      with a leading record axis, each record run over its own samples.
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `substeps`: RK4 steps per record sample: `"auto"` (default), the smallest
      count that the model's spectrum allows for the record's dt (`solve._step`:
      a dt = 0.02 s record takes 2 under Table 1); or an integer >= 1, refused when
      it is unstable for the record.
    - `scale`: a factor on the record's amplitude (batchable; IDA scales by it).

    **Returns:** a `Peaks`.
    """
    if not isinstance(record, Record):
        raise ParameterError(
            "peaks() needs a sampled Record; for harmonic input use steady_state()."
        )
    if record.accel.ndim > 1:
        # a stack of records (`Record.stack`): one record per lane
        def one(r):
            return peaks(structure, design, r, system, substeps=substeps, scale=scale)

        return jax.vmap(one)(record)
    model = Model(structure, design, system)
    k, unstable = model_substeps(substeps, structure, design, model.system, record)
    forcing = SampledForcing.from_record(record, scale)
    acc = RunningMax(model.system.peak_outputs)
    if record.n_valid is None:
        run = integrate(model, forcing, acc, substeps=k)
    else:  # a padded record: exactly its own intervals (a traced trip count)
        n = jnp.asarray(record.n_valid) - 1
        run = integrate(model, forcing, acc, n_steps=n, substeps=k, block=BLOCK)
    result, failed = run.result, run.failed
    if unstable is not None:
        failed = failed | unstable
        result = {
            key: jnp.where(unstable, jnp.full((), jnp.nan, v.dtype), v)
            for key, v in result.items()
        }
    return make_peaks(model, result, failed)


# ------------------------------------------------------------------ harmonic
def harmonic_steps(omega: float, h_max: float, per_period: int) -> tuple[float, int]:
    """(period, steps per period) with h <= h_max and at least `per_period`."""
    period = 2 * np.pi / omega
    n = max(per_period, int(np.ceil(period / h_max)))
    return period, n


@eqx.filter_jit
def _segment(model, forcing, y0, first, n_steps, window: bool):
    acc = RunningMax(model.system.peak_outputs) if window else None
    run = integrate(model, forcing, acc, y0=y0, n_steps=n_steps, first=first)
    return run


def steady_state(
    structure: Structure,
    design: Design,
    harmonic: Harmonic,
    system: SystemLike = "hmdi",
    *,
    settle_periods: int | None = None,
    measure_periods: int = 4,
    steps_per_period: int = 512,
    h_max: float = 0.004,
    rtol: float = 2e-4,
    max_doublings: int = 4,
) -> Peaks:
    """Steady-state peaks under xdd_G = a sin(Omega t).

    Fixed-step RK4 (h <= h_max, an integer number of steps per period) runs for a
    settle time, then the peaks are the maxima over `measure_periods` periods.
    The settle time doubles until the peaks change by less than `rtol`. Both
    segments are `integrate` with a `HarmonicForcing`.

    **Arguments:**

    - `structure`, `design`: the parameters.
    - `harmonic`: a `Harmonic` (scalar Omega and a).
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `settle_periods`: first settle length; default covers 40 s and 20 periods.
    - `measure_periods`, `steps_per_period`, `h_max`: the measuring window and step.
    - `rtol`: convergence tolerance on the peaks between two settle lengths.
    - `max_doublings`: how often the settle time may double before giving up.

    **Returns:** a `Peaks`. Raises `SolverError` if it does not converge.
    """
    model = Model(structure, design, system)
    omega = float(harmonic.Omega)
    period, n = harmonic_steps(omega, h_max, steps_per_period)
    forcing = HarmonicForcing(harmonic.Omega, harmonic.a, n)
    if settle_periods is None:
        settle_periods = max(20, int(np.ceil(40.0 / period)))
    y = model.equilibrium()
    done = 0
    prev = None
    for _ in range(max_doublings + 1):
        steps = jnp.asarray((settle_periods - done) * n)
        y = _segment(model, forcing, y, jnp.asarray(done * n), steps, False).y
        done = settle_periods
        steps = jnp.asarray(measure_periods * n)
        run = _segment(model, forcing, y, jnp.asarray(done * n), steps, True)
        pk = make_peaks(model, run.result, run.failed)
        if bool(pk.failed):
            raise SolverError(
                f"steady_state: non-finite response at Omega = {omega:g} rad/s."
            )
        if prev is not None and _close(prev, pk, rtol):
            return pk
        prev = pk
        settle_periods *= 2
    raise SolverError(
        f"steady_state: peaks at Omega = {omega:g} rad/s did not settle within "
        f"rtol = {rtol:g} after {settle_periods // 2} periods."
    )


def _close(a: Peaks, b: Peaks, rtol) -> bool:
    for k in ("a_c_max", "u2_max", "u_h_max"):
        x, y = getattr(a, k), getattr(b, k)
        if x is not None and abs(float(x) - float(y)) > rtol * max(
            abs(float(y)), 1e-30
        ):
            return False
    return True
