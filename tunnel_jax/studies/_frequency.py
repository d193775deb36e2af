"""Steady-state frequency-response curves under a sin(Omega t) (Figs. 8-9).

A recipe on the kernel and the runner: each Omega is `integrate` with a
`HarmonicForcing` and two `Windowed` maxima (the end of the settle time and of a
run twice as long, to check that it settled); independent runs from rest are a
batch over Omega, continued sweeps a scan.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr
from jaxtyping import ArrayLike, Float

from ..model._params import Design, ParameterError, Structure, check_parameters
from ..model._peak_table import PEAK_VARIABLES
from ..runner._provenance import now, scalar_fields, version
from ..runner._runner import run_batch
from ..solve._accumulators import RunningMax, Windowed
from ..solve._forcing import HarmonicForcing
from ..solve._kernel import integrate
from ..solve._peaks import make_peaks
from ..systems._base import AbstractSystem
from ..systems._model import SYSTEMS, Model, SystemLike, as_system
from ._linear import isolated_resonance, slowest_decay
from ._maps import VAR_ATTRS


__all__ = ["frequency_response"]

_KEYS = PEAK_VARIABLES


def _harmonic_run(model, y0, Omega, a, n, p, m):
    """`2p` periods of `n` steps from y0 with maxima over the periods [p - m, p]
    (first) and [2p - m, 2p] (second)."""
    keys = model.system.peak_outputs
    acc = (
        Windowed(RunningMax(keys), (p - m) * n, p * n),
        Windowed(RunningMax(keys), (2 * p - m) * n, 2 * p * n),
    )
    forcing = HarmonicForcing(Omega, a, n)
    return integrate(model, forcing, acc, y0=y0, n_steps=2 * p * n)


def _flat(run) -> dict:
    """The two windows' maxima as one flat dict (`1:a_c`, `2:a_c`, ...)."""
    r1, r2 = run.result
    out = {f"1:{k}": v for k, v in r1.items()} | {f"2:{k}": v for k, v in r2.items()}
    return {**out, "failed": run.failed}


def _window(res: dict, i: int) -> dict:
    return {k[2:]: v for k, v in res.items() if k.startswith(f"{i}:")}


def _point(Omega, n, p, model, a, m):
    return _flat(_harmonic_run(model, model.equilibrium(), Omega, a, n, p, m))


def _transient_point(Omega, n, p, model, a, m):
    """The maxima over a whole run of `p` periods from rest (`measure="transient"`),
    as the second window (there is no first: nothing to settle)."""
    keys = model.system.peak_outputs
    run = integrate(
        model,
        HarmonicForcing(Omega, a, n),
        RunningMax(keys),
        y0=model.equilibrium(),
        n_steps=p * n,
    )
    return {**{f"2:{k}": v for k, v in run.result.items()}, "failed": run.failed}


@eqx.filter_jit
def _sweep(model, omegas, a, n_per, periods, m):
    """A continued sweep: each Omega from the previous one's final state."""

    def body(y, xs):
        w, n, p = xs
        run = _harmonic_run(model, y, w, a, n, p, m)
        return run.y, _flat(run)

    _, out = jax.lax.scan(body, model.equilibrium(), (omegas, n_per, periods))
    return out


MEASURES = ("steady", "transient")


def _check_measure(measure, sweep, duration, settle_time):
    if measure not in MEASURES:
        raise ParameterError(
            f"measure = {measure!r} is unknown: use 'steady' (the paper's reading, "
            "NOTES.md) or 'transient'."
        )
    if measure == "steady":
        if duration is not None:
            raise ParameterError(
                "duration is the length of a transient run: give it with "
                "measure='transient' (steady state uses settle_time)."
            )
        return
    if sweep != "none":
        raise ParameterError(
            f"measure = 'transient' runs every Omega from rest: sweep must be "
            f"'none', got {sweep!r}."
        )
    if settle_time is not None:
        raise ParameterError(
            "measure = 'transient' does not settle: leave out "
            "settle_time and give duration."
        )
    if duration is None or not (math.isfinite(float(duration)) and duration > 0):
        raise ParameterError(
            f"duration = {duration!r} s is out of range: measure = 'transient' "
            "needs the length of the run from rest, > 0 s."
        )


def _check(
    structure, design, omegas, systems, sweep, a, floats, ints, settle_time
) -> tuple[np.ndarray, list[AbstractSystem], float]:
    check_parameters(structure, design)
    try:
        w = np.asarray(omegas, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"omegas are not numbers ({e}).") from e
    if w.ndim != 1 or w.size == 0:
        raise ParameterError(f"omegas must be a non-empty 1-D array, got {w.shape}.")
    bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
    if bad.size:
        raise ParameterError(
            f"omegas[{int(bad[0])}] = {float(w[bad[0]])!r} rad/s is out of range: it must "
            "be > 0 and finite."
        )
    if np.any(np.diff(w) <= 0):
        raise ParameterError("omegas must be strictly increasing.")
    systems = (systems,) if isinstance(systems, str) else tuple(systems)
    names = [getattr(s, "name", s) for s in systems]
    if (
        not systems
        or any(n not in SYSTEMS for n in names)
        or len(set(names)) < len(names)
    ):
        raise ParameterError(
            f"systems = {systems!r}: give distinct names among {', '.join(SYSTEMS)}."
        )
    if sweep not in ("none", "up", "down"):
        raise ParameterError(
            f"sweep = {sweep!r} is unknown: use 'none', 'up' or 'down'."
        )
    a = float(a)
    if not (math.isfinite(a) and a > 0):
        raise ParameterError(f"a = {a!r} m/s^2 is out of range: it must be > 0.")
    for name, v in floats.items():
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise ParameterError(f"{name} = {v!r} is out of range: it must be > 0.")
    for name, v in ints.items():
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise ParameterError(f"{name} = {v!r} must be an integer >= 1.")
    if settle_time is not None and not (
        math.isfinite(float(settle_time)) and float(settle_time) > 0
    ):
        raise ParameterError(f"settle_time = {settle_time!r} s must be > 0.")
    return w, [as_system(s) for s in systems], a


def frequency_response(
    structure: Structure,
    design: Design,
    omegas: Float[ArrayLike, " n"] | Sequence[float],
    *,
    systems: SystemLike | Sequence[SystemLike] = ("isolated", "hmdi"),
    a: float = 0.981,
    sweep: str = "none",
    measure: str = "steady",
    duration: float | None = None,
    settle_time: float | None = None,
    measure_periods: int = 4,
    h_max: float = 0.004,
    steps_per_period: int = 256,
    rtol: float = 1e-3,
    max_settle_time: float = 600.0,
    progress: bool = False,
) -> xr.Dataset:
    """Peak responses under xdd_G = a sin(Omega t) (Figs. 8-9): steady-state peaks
    by default, or the maxima of a finite run from rest.

    Fixed-step RK4 with an integer number of steps per period (h <= `h_max`, at
    least `steps_per_period` steps) runs for a settle time, then the peaks are the
    maxima over the next `measure_periods` periods. The default settle time covers
    the decay of the slowest mode of the linear(ised) system to `rtol` twice over
    (at least 40 s), per Omega in whole periods: the transient decays with the
    system's own modes, whatever the forcing period, so a slow Omega needs no more
    time than a fast one. Every run is repeated twice as long; where the
    peaks a_c_max or u2_max of the two differ by more than `rtol` the point is
    flagged `unsettled` (the longer run's peaks are reported). u_h_max is checked
    apart, in `u_h_unsettled`: with psi = 0 nothing restores the HMD's mean
    position, so it may ratchet slowly while a_c and u2 are steady. The peaks are
    sampled at the steps, which underestimates a smooth peak by at most
    (pi / steps per period)^2 / 2.

    `sweep="none"` runs every Omega from rest in static equilibrium (a batch over
    Omega on the runner, in order of run length). `"up"` and `"down"` continue each
    Omega from the previous one's final state (a `lax.scan` over increasing or
    decreasing Omega), which reveals the jumps of the nonlinear response.

    `measure="transient"` is another reading of the paper's curves (see the
    reproduction report, docs/reproduction.md): the maxima over a run of
    `duration` seconds (rounded up to whole periods) from rest in static
    equilibrium, the start-up transient included, as a time-integration study with
    a fixed run length computes them. There is nothing to settle: `unsettled` is
    all False and `settle_time` holds the run length.

    **Arguments:**

    - `structure`, `design`: the parameters (scalar fields).
    - `omegas`: strictly increasing circular frequencies (rad/s), > 0.
    - `systems`: any of `"fixed"`, `"isolated"`, `"hmdi"`.
    - `a`: the amplitude of the ground acceleration (m/s^2), > 0; default 0.1 g.
    - `sweep`: `"none"`, `"up"` or `"down"`.
    - `measure`: `"steady"` (the default, NOTES.md) or `"transient"`.
    - `duration`: the run length (s) of `measure="transient"` (required there).
    - `settle_time`: override the settle time (s).
    - `measure_periods`, `h_max`, `steps_per_period`: measuring window and step.
    - `rtol`: the settling tolerance.
    - `max_settle_time`: the longest default settle time (s).
    - `progress`: a progress bar over the Omegas (for `sweep="none"`).

    **Returns:** an `xarray.Dataset` with dims `(system, Omega)`: `a_c_max`,
    `a_c_max_g`, `u2_max`, `u2_norm`, `stroke_max`, `u_h_max` (NaN where a system
    has no such output or a run failed), `failed` (non-finite), `unsettled`,
    `u_h_unsettled`, `settle_time` (s, to the end of the first measurement), and
    `isolated_resonance`, the Omega (rad/s) of the peak of the exact linear
    |a_c / a| of the isolated-only frame (also an attribute, with
    `isolated_natural_frequency`). Warns if any point failed or did not settle.
    """
    floats = {"h_max": h_max, "rtol": rtol, "max_settle_time": max_settle_time}
    ints = {"measure_periods": measure_periods, "steps_per_period": steps_per_period}
    w, systems, a = _check(
        structure, design, omegas, systems, sweep, a, floats, ints, settle_time
    )
    _check_measure(measure, sweep, duration, settle_time)
    transient = measure == "transient"
    attrs = {**scalar_fields(design, "design"), **scalar_fields(structure, "structure")}
    m = int(measure_periods)
    period = 2 * np.pi / w
    n_per = np.maximum(int(steps_per_period), np.ceil(period / h_max)).astype(np.int64)
    shape = (len(systems), w.size)
    data = {k: np.full(shape, np.nan) for k in _KEYS}
    failed, unsettled, u_h_unsettled = (np.zeros(shape, bool) for _ in range(3))
    settle = np.zeros(shape)
    for i, system in enumerate(systems):
        model = Model(structure, design, system)
        if transient:
            assert duration is not None  # _check_measure: a transient needs it
            periods = np.maximum(np.ceil(float(duration) / period - 1e-9), 1)
            periods = periods.astype(np.int64)
        else:
            t_s = _settle_time(model, settle_time, rtol, max_settle_time)
            # The measuring window starts after the settle time.
            periods = (np.ceil(t_s / period) + m).astype(np.int64)
        settle[i] = periods * period
        res = _runs(model, w, n_per, periods, a, m, sweep, progress, transient)
        fl = np.asarray(res["failed"])
        p2 = make_peaks(model, _window(res, 2), fl)
        p1 = p2 if transient else make_peaks(model, _window(res, 1), fl)
        for k in _KEYS:
            v2, v1 = getattr(p2, k), getattr(p1, k)
            if v2 is None:
                continue
            v2, v1 = np.asarray(v2), np.asarray(v1)
            data[k][i] = np.where(fl, np.nan, v2)
            if k in ("a_c_max", "u2_max", "u_h_max"):
                with np.errstate(invalid="ignore"):
                    moved = ~fl & ~(np.abs(v2 - v1) <= rtol * np.abs(v2))
                mask = u_h_unsettled if k == "u_h_max" else unsettled
                mask[i] |= moved
        failed[i] = fl
    w_res, w_n = isolated_resonance(structure, design)
    ds = _dataset(
        w, systems, data, failed, unsettled, u_h_unsettled, settle, rtol, w_res
    )
    ds.attrs = {
        **attrs,
        "a": a,
        "sweep": sweep,
        "measure": measure,
        "duration": np.nan if duration is None else float(duration),
        "h_max": float(h_max),
        "measure_periods": np.int32(m),
        "rtol": float(rtol),
        "isolated_resonance": w_res,
        "isolated_natural_frequency": w_n,
        "tunnel_jax_version": version(),
        "created": now(),
    }
    for mask, what, var in (
        (failed, "failed (non-finite)", "failed"),
        (unsettled, "did not settle", "unsettled"),
    ):
        if mask.any():
            warnings.warn(
                f"frequency_response: {int(mask.sum())} of {mask.size} points "
                f"{what}; see the '{var}' mask.",
                RuntimeWarning,
                stacklevel=2,
            )
    return ds


def _settle_time(model, settle_time, rtol, max_settle_time) -> float:
    """The settle time (s): the decay of the slowest mode of the linear(ised)
    system to `rtol` twice over, at least 40 s and at most `max_settle_time`, unless
    given."""
    if settle_time is not None:
        return float(settle_time)
    sigma = slowest_decay(model)
    t_s = 2 * math.log(1 / rtol) / sigma if sigma > 0 else math.inf
    return min(max(40.0, t_s), float(max_settle_time))


def _runs(model, w, n_per, periods, a, m, sweep, progress, transient=False) -> dict:
    """Both windows' maxima and `failed` at every Omega: a batch from rest on the
    runner, or a continued sweep."""
    if sweep == "none":
        # The model is traced, not a constant: the figures' many designs then
        # share one compiled function.
        fn = _transient_point if transient else _point
        res = run_batch(
            fn,
            (w, n_per, periods),
            shared=(model, jnp.asarray(a), jnp.asarray(m)),
            config=("frf", transient),
            order=np.argsort(periods * n_per),
            progress=progress,
            desc=f"frf {model.system.name}",
        )
        assert res is not None  # None only with a store, on a process other than 0
        return res
    order = np.arange(w.size)[:: -1 if sweep == "down" else 1]
    out = _sweep(
        model,
        jnp.asarray(w[order]),
        a,
        jnp.asarray(n_per[order]),
        jnp.asarray(periods[order]),
        m,
    )
    back = np.argsort(order)
    return {k: np.asarray(v)[back] for k, v in out.items()}


def _dataset(w, systems, data, failed, unsettled, u_h_unsettled, settle, rtol, w_res):
    dims = ("system", "Omega")
    ds = xr.Dataset(
        {k: (dims, data[k], dict(VAR_ATTRS[k])) for k in _KEYS},
        coords={
            "system": ("system", [s.name for s in systems]),
            "Omega": (
                "Omega",
                w,
                {"long_name": "excitation circular frequency", "units": "rad/s"},
            ),
        },
    )
    ds["failed"] = (dims, failed, {"long_name": "the run went non-finite (NaN)"})
    ds["unsettled"] = (
        dims,
        unsettled,
        {
            "long_name": f"a_c_max or u2_max changed by more than rtol = {rtol:g} "
            "when the run was doubled"
        },
    )
    ds["u_h_unsettled"] = (
        dims,
        u_h_unsettled,
        {
            "long_name": f"u_h_max changed by more than rtol = {rtol:g} when the run "
            "was doubled (the HMD may drift when psi = 0)"
        },
    )
    ds["settle_time"] = (
        dims,
        settle,
        {
            "long_name": "time to the end of the first measurement (the check runs "
            "twice as long)",
            "units": "s",
        },
    )
    ds["isolated_resonance"] = (
        (),
        w_res,
        {
            "long_name": "Omega of the peak of |a_c/a| of the isolated-only frame (linear)",
            "units": "rad/s",
        },
    )
    return ds
