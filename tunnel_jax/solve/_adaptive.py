"""The adaptive solve for time histories: Tsit5 with a PID controller, steps
clipped at the record's kinks, output at the record's samples."""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..ground._motion import AbstractGroundMotion, Harmonic, Record
from ..model._params import Design, ParameterError, Structure
from ..systems._model import Model
from ._kernel import _finite
from ._peaks import Peaks, SolverError, make_peaks


__all__ = ["TimeHistory", "simulate"]


class TimeHistory(eqx.Module):
    """Time histories of one run at the output instants.

    **Fields:** `t` (s); `state`, a dict of every generalised coordinate, velocity
    (`du1`, ...) and `z`; `outputs`, a dict of `a_c` (absolute content acceleration,
    m/s^2), `u_c`, and where they apply `u2`, `stroke`, `u_h`, `a_h` (absolute),
    `Delta_h`, `F_h`, `z`; `xdd_G`, the ground acceleration; `system`.
    """

    t: Float[Array, " n"]
    state: dict[str, Float[Array, " n"]]
    outputs: dict[str, Float[Array, " n"]]
    xdd_G: Float[Array, " n"]
    system: str = eqx.field(static=True)
    peaks: Peaks

    def __getitem__(self, key: str) -> Float[Array, " n"]:
        if key in self.outputs:
            return self.outputs[key]
        return self.state[key]


def _term(dyn, ground: AbstractGroundMotion):
    def vf(t, y, args):
        return dyn.rates(y, ground.acceleration(t))[0]

    return diffrax.ODETerm(vf)


# ---------------------------------------------------------- adaptive (accurate)
def _solve_adaptive(model, ground, ts, *, rtol, atol, max_steps, jump_ts, y0=None):
    dyn = model.prepare()
    term = _term(dyn, ground)
    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    if jump_ts is not None:
        controller = diffrax.ClipStepSizeController(controller, jump_ts=jump_ts)
    y0 = model.equilibrium() if y0 is None else y0
    sol = diffrax.diffeqsolve(
        term,
        diffrax.Tsit5(),
        t0=ts[0],
        t1=ts[-1],
        dt0=None,
        y0=y0,
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        max_steps=max_steps,
        throw=False,
    )
    return dyn, sol


def simulate(
    structure: Structure,
    design: Design,
    ground: AbstractGroundMotion,
    system="hmdi",
    *,
    t_end: float | None = None,
    ts: Float[Array, " n"] | None = None,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int | None = None,
) -> TimeHistory:
    """Time histories of one configuration by an error-controlled diffrax solve.

    Tsit5 with a PID step-size controller; for a record, steps are clipped at every
    sample (the kinks of the linear interpolation). The run starts at rest in the
    static equilibrium under gravity and lasts as long as the record.

    **Arguments:**

    - `structure`, `design`: the parameters.
    - `ground`: a `Record` or a `Harmonic`.
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `t_end`: end time (s); default the record's duration (required for harmonic).
    - `ts`: output instants; default the record's samples (or 100 per period).
    - `rtol`, `atol`: tolerances of the controller.
    - `max_steps`: step budget; default 64 per output instant (at least 16384).

    The adaptive solve is the accuracy reference: it runs in float64 whatever the
    precision of the inputs (float32 inputs are promoted).

    **Returns:** a `TimeHistory`. Raises `SolverError` if the solve fails, and
    `ParameterError` if float64 is off in this process (`jax_enable_x64`).
    """
    import jax

    if not jax.config.jax_enable_x64:  # type: ignore[attr-defined]
        raise ParameterError(
            "simulate() is the float64 accuracy reference, but float64 is off in "
            "this process (jax_enable_x64 = False): call tunnel_jax.configure() or "
            "jax.config.update('jax_enable_x64', True) first."
        )
    model = Model(structure, design, system)
    ts, jump_ts = _output_times(ground, t_end, ts)
    if max_steps is None:
        max_steps = max(16_384, 64 * int(ts.shape[0]))
    th = _simulate_jit(model, ground, ts, jump_ts, rtol, atol, max_steps)
    if bool(th.peaks.failed):
        raise SolverError(
            f"the adaptive solve of system {str(model.system)!r} failed: it stopped "
            f"before t = {float(ts[-1]):g} s (max_steps = {max_steps}) or produced "
            "non-finite values. Check the parameters, or raise max_steps."
        )
    return th


def _output_times(ground, t_end, ts):
    if isinstance(ground, Record):
        if ground.accel.ndim != 1:
            raise ParameterError(
                "simulate() takes one record; for a stack of records "
                f"({ground.name}) use peaks(), or jax.vmap over the stack."
            )
        times = ground.times[: int(ground.n_samples)]
        jump_ts = times[1:-1]
        if ts is None:
            ts = times
            if t_end is not None:
                ts = ts[ts <= t_end + 1e-12]
    elif isinstance(ground, Harmonic):
        jump_ts = None
        if ts is None:
            if t_end is None:
                raise ParameterError(
                    "simulate() with a Harmonic input needs t_end (s)."
                )
            n = int(np.ceil(float(t_end) / float(ground.period) * 100)) + 1
            ts = jnp.linspace(0.0, float(t_end), n)
    else:
        jump_ts = None
        if ts is None:
            raise ParameterError("simulate() with a custom ground motion needs ts.")
    ts = jnp.asarray(ts, dtype=float)  # float64: the solve is the reference
    if ts.ndim != 1 or ts.shape[0] < 2 or not bool(jnp.all(jnp.diff(ts) > 0)):
        raise ParameterError("ts must be 1-D, increasing, with at least 2 instants.")
    return ts, jump_ts


@eqx.filter_jit
def _simulate_jit(model, ground, ts, jump_ts, rtol, atol, max_steps):
    dyn, sol = _solve_adaptive(
        model, ground, ts, rtol=rtol, atol=atol, max_steps=max_steps, jump_ts=jump_ts
    )
    return _history(model, dyn, ground, sol.ts, sol.ys, sol.result)


def _history(model, dyn, ground, ts, ys, result=None):
    ag = jax.vmap(ground.acceleration)(ts)

    def one(y, a):
        _, qdd = dyn.rates(y, a)
        return dyn.outputs(y, qdd, a)

    outs = jax.vmap(one)(ys, ag)
    state = dict(zip(model.state_names, ys, strict=True))
    running = {k: jnp.max(jnp.abs(outs[k])) for k in model.system.peak_outputs}
    ok = _finite(ys) & _finite(outs)
    if result is not None:
        ok = ok & (result == diffrax.RESULTS.successful)
    pk = make_peaks(model, running, ~ok)
    return TimeHistory(ts, state, outs, ag, model.system.name, pk)
