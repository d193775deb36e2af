"""Time histories: the `TimeHistory` result, and the fixed-step time history of a
record from the one kernel (the `Samples` accumulator), which `simulate` takes by
default; the adaptive diffrax solve (`_adaptive`) stays the reference."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..ground._motion import Record
from ..systems._base import AbstractSystem
from ..systems._model import Model
from ._accumulators import Samples
from ._forcing import SampledForcing
from ._kernel import integrate
from ._peaks import Peaks, make_peaks


__all__ = ["TimeHistory", "fixed_history"]


class TimeHistory(eqx.Module):
    """Time histories of one run at the output instants.

    **Fields:** `t` (s); `state`, a dict of every generalised coordinate, velocity
    (`du1`, ...) and `z`; `outputs`, a dict of `a_c` (absolute content acceleration,
    m/s^2), `u_c`, and where they apply `u2`, `stroke`, `u_h`, `a_h` (absolute),
    `Delta_h`, `F_h`, `z`; `xdd_G`, the ground acceleration; `system`, the
    `AbstractSystem` (its name: `system.name`).
    """

    t: Float[Array, " n"]
    state: dict[str, Float[Array, " n"]]
    outputs: dict[str, Float[Array, " n"]]
    xdd_G: Float[Array, " n"]
    system: AbstractSystem = eqx.field(static=True)
    peaks: Peaks

    def __getitem__(self, key: str) -> Float[Array, " n"]:
        if key in self.outputs:
            return self.outputs[key]
        return self.state[key]


@eqx.filter_jit
def fixed_history(model: Model, record: Record, n: int, substeps) -> TimeHistory:
    """The time history at the first `n` samples of `record` by the fixed-step
    kernel (`integrate` with the `Samples` accumulator): RK4 steps of dt /
    `substeps`, the outputs at every sample from the carried derivative.

    A pure JAX program without host callbacks, so the persistent compilation
    cache keeps it across processes.

    **Arguments:**

    - `model`: the `Model`.
    - `record`: a single `Record`.
    - `n`: the samples kept (static), 2 <= n <= the record's samples.
    - `substeps`: RK4 steps per sample interval (static int).

    **Returns:** a `TimeHistory` whose `peaks.failed` flags non-finite values.
    """
    forcing = SampledForcing.from_record(record)
    run = integrate(model, forcing, Samples(n), n_steps=n - 1, substeps=substeps)
    kept = dict(run.result)
    ys = kept.pop("y")
    running = {k: jnp.max(jnp.abs(kept[k])) for k in model.system.peak_outputs}
    # run.failed already covers every kept sample and the state
    pk = make_peaks(model, running, run.failed)
    state = dict(zip(model.state_names, ys, strict=True))
    t = jnp.arange(n, dtype=record.accel.dtype) * record.dt
    return TimeHistory(t, state, kept, record.accel[:n], model.system, pk)
