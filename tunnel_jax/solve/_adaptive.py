"""`simulate`: time histories by the fixed-step kernel (`_history`, the default
for a record) or by the adaptive reference solve: Tsit5 with a PID controller,
steps clipped at the record's kinks, output at the record's samples."""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import ArrayLike, Float

from ..ground._motion import AbstractGroundMotion, Harmonic, Record
from ..model._params import Design, ParameterError, Structure
from ..systems._model import Model, SystemLike
from ._history import TimeHistory, fixed_history
from ._kernel import all_finite
from ._peaks import SolverError, make_peaks
from ._step import model_substeps


__all__ = ["TimeHistory", "simulate"]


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
    system: SystemLike = "hmdi",
    *,
    t_end: float | None = None,
    ts: Float[ArrayLike, " n"] | None = None,
    method: str = "auto",
    substeps: int | str = "auto",
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int | None = None,
) -> TimeHistory:
    """Time histories of one configuration.

    Two methods. `"fixed"`: the one fixed-step kernel (`integrate` with the
    `Samples` accumulator), FSAL RK4 steps of dt / `substeps` with the outputs at
    the record's samples: a pure program that the persistent compilation cache
    keeps, in the precision of the inputs. Against the adaptive reference on Kobe
    000 (dt = 0.01 s, Table 1, substeps `"auto"`) its peaks agree within 1e-4
    (tests/test_history.py). `"adaptive"`: the accuracy reference, Tsit5 with a PID
    step-size controller; for a record, steps are clipped at every sample (the
    kinks of the linear interpolation); it runs in float64 whatever the precision
    of the inputs. Either run starts at rest in the static equilibrium under
    gravity and lasts as long as the record.

    **Arguments:**

    - `structure`, `design`: the parameters.
    - `ground`: a `Record` or a `Harmonic`.
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `t_end`: end time (s); default the record's duration (required for harmonic).
    - `ts`: output instants; default the record's samples (or 100 per period).
    - `method`: `"auto"` (default: `"fixed"` for a record with its own samples as
      the output instants, `"adaptive"` for other inputs, other instants `ts`, or
      when `rtol`, `atol` or `max_steps` is given), `"fixed"` or `"adaptive"`.
    - `substeps`: RK4 steps per sample of the fixed method (`"auto"`: the count
      the model's spectrum needs for the record's dt, as `peaks`).
    - `rtol`, `atol`: tolerances of the adaptive controller (default 1e-8, 1e-10).
    - `max_steps`: adaptive step budget; default 64 per output instant (at least
      16384).

    **Returns:** a `TimeHistory`. Raises `SolverError` if the solve fails, and
    `ParameterError` for the adaptive method if float64 is off in this process
    (`jax_enable_x64`).
    """
    import jax

    if method not in ("auto", "fixed", "adaptive"):
        raise ParameterError(
            f"method = {method!r} is unknown: use 'auto', 'fixed' or 'adaptive'."
        )
    adaptive_asked = not (rtol is None and atol is None and max_steps is None)
    if method == "auto":
        fixed = isinstance(ground, Record) and ts is None and not adaptive_asked
        method = "fixed" if fixed else "adaptive"
    if method == "fixed" and adaptive_asked:
        raise ParameterError(
            "rtol, atol and max_steps are the adaptive solve's: give them with "
            "method='adaptive' (or 'auto'), not with method='fixed'."
        )
    rtol = 1e-8 if rtol is None else rtol
    atol = 1e-10 if atol is None else atol
    if method == "fixed":
        return _simulate_fixed(structure, design, ground, system, t_end, ts, substeps)
    if not jax.config.jax_enable_x64:  # type: ignore[attr-defined]
        raise ParameterError(
            "simulate(method='adaptive') is the float64 accuracy reference, but "
            "float64 is off in this process (jax_enable_x64 = False): call "
            "tunnel_jax.configure() or jax.config.update('jax_enable_x64', True) "
            "first."
        )
    model = Model(structure, design, system)
    times, jump_ts = _output_times(ground, t_end, ts)
    if max_steps is None:
        max_steps = max(16_384, 64 * int(times.shape[0]))
    th = _simulate_jit(model, ground, times, jump_ts, rtol, atol, max_steps)
    if bool(th.peaks.failed):
        raise SolverError(
            f"the adaptive solve of system {str(model.system)!r} failed: it stopped "
            f"before t = {float(times[-1]):g} s (max_steps = {max_steps}) or produced "
            "non-finite values. Check the parameters, or raise max_steps."
        )
    return th


def _simulate_fixed(structure, design, record, system, t_end, ts, substeps):
    """`simulate(method="fixed")`: the time history at the record's samples."""
    if not isinstance(record, Record):
        raise ParameterError(
            "simulate(method='fixed') needs a sampled Record; a "
            f"{type(record).__name__} input takes method='adaptive'."
        )
    if ts is not None:
        raise ParameterError(
            "simulate(method='fixed') gives the outputs at the record's samples; "
            "for other output instants ts use method='adaptive'."
        )
    times, _ = _output_times(record, t_end, None)
    n = int(times.shape[0])
    model = Model(structure, design, system)
    k, _ = model_substeps(substeps, structure, design, model.system, record)
    th = fixed_history(model, record, n, int(k))
    if bool(th.peaks.failed):
        raise SolverError(
            f"the fixed-step time history of system {str(model.system)!r} produced "
            "non-finite values: check the parameters, or try method='adaptive'."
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
    ok = all_finite(ys) & all_finite(outs)
    if result is not None:
        ok = ok & (result == diffrax.RESULTS.successful)
    pk = make_peaks(model, running, ~ok)
    return TimeHistory(ts, state, outs, ag, model.system, pk)
