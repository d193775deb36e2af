"""diffrax drivers for the systems' vector field.

- `simulate`: an error-controlled adaptive solve (Tsit5 + PID, steps clipped at the
  record's kinks) that returns time histories at the record's samples;
- `peaks`: a fixed-step RK4 solve (`FsalRK4`) on the record's own grid (or an
  integer subdivision of it) that keeps running peaks instead of trajectories; this
  is the path that maps vmap;
- `steady_state`: steady-state peaks under harmonic excitation.

All share `Dynamics.rates`, the one vector field.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float

from ._systems import Model
from .ground._motion import AbstractGroundMotion, Harmonic, Record
from .model._params import Design, ParameterError, Structure


__all__ = [
    "RK4",
    "FsalRK4",
    "Peaks",
    "SolverError",
    "TimeHistory",
    "peaks",
    "simulate",
    "steady_state",
]


class SolverError(RuntimeError):
    """An integration that did not finish or produced non-finite numbers."""


_rk4_tableau = diffrax.ButcherTableau(
    a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    b_error=np.zeros(4),
    c=np.array([0.5, 0.5, 1.0]),
)


class RK4(diffrax.AbstractERK):
    """The classical 4th-order Runge-Kutta method, for constant steps only.

    (diffrax has no classical RK4; it is written here as a Butcher tableau. Its
    error estimate is zero, so do not pair it with an adaptive controller.)
    """

    tableau = _rk4_tableau
    interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms):
        return 4


class FsalRK4(diffrax.AbstractSolver):
    """The classical 4th-order Runge-Kutta method with its stages unrolled, carrying
    f(t1, y1) from one step to the next (first same as last), for constant steps.

    Each step evaluates the vector field four times: at the midpoint twice, at t1
    (stage 4), and at the new point (t1, y1). The last one is the next step's first
    stage, so a step costs four evaluations like `RK4`, and the derivative at the new
    point (the accelerations there) comes for free. The numbers are those of `RK4`
    up to rounding; dense output is the cubic Hermite interpolant. For `ODETerm`s
    only, and without an error estimate (do not pair it with an adaptive controller).
    """

    term_structure: ClassVar = diffrax.ODETerm
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = (
        diffrax.ThirdOrderHermitePolynomialInterpolation
    )

    def order(self, terms):
        return 4

    def init(self, terms, t0, t1, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        f0 = solver_state
        if made_jump is not False:  # after a jump the carried f(t0, y0) is stale
            f0 = jax.lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: f0)
        h = t1 - t0
        t_half = t0 + 0.5 * h

        def ahead(c, k):
            return jax.tree.map(lambda y, k: y + c * k, y0, k)

        # Stages written out, no stage loop over stacked buffers: XLA fuses the step.
        k2 = terms.vf(t_half, ahead(0.5 * h, f0), args)
        k3 = terms.vf(t_half, ahead(0.5 * h, k2), args)
        k4 = terms.vf(t1, ahead(h, k3), args)
        combine = lambda y, a, b, c, d: y + h / 6 * ((a + d) + 2 * (b + c))
        y1 = jax.tree.map(combine, y0, f0, k2, k3, k4)
        f1 = terms.vf(t1, y1, args)  # FSAL: the next step's first stage
        dense_info = dict(
            y0=y0,
            y1=y1,
            k0=jax.tree.map(lambda f: h * f, f0),
            k1=jax.tree.map(lambda f: h * f, f1),
        )
        return y1, None, dense_info, f1, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)


# ----------------------------------------------------------------- containers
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

    def as_dict(self) -> dict[str, float | None]:
        """The peaks as plain floats (JSON-ready); None where not applicable."""
        keys = ("a_c_max", "a_c_max_g", "u2_max", "u2_norm", "stroke_max", "u_h_max")
        return {k: (None if getattr(self, k) is None else float(getattr(self, k)))
                for k in keys}  # fmt: skip


_PEAK_KEYS = {
    "a_c": "a_c_max",
    "u2": "u2_max",
    "stroke": "stroke_max",
    "u_h": "u_h_max",
}


def _make_peaks(model: Model, running: dict, failed) -> Peaks:
    s = model.structure
    get = running.get
    u2 = get("u2")
    return Peaks(
        a_c_max=running["a_c"],
        a_c_max_g=running["a_c"] / s.g,
        u2_max=u2,
        u2_norm=None if u2 is None else u2 / (2 * s.l_x),
        stroke_max=get("stroke"),
        u_h_max=get("u_h"),
        failed=failed,
    )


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


# -------------------------------------------------------------------- helpers
def _model(structure, design, system) -> Model:
    if not isinstance(structure, Structure):
        raise ParameterError(f"structure must be a Structure, got {type(structure)}.")
    if not isinstance(design, Design):
        raise ParameterError(f"design must be a Design, got {type(design)}.")
    return Model(structure, design, system)


def _term(dyn, ground: AbstractGroundMotion):
    def vf(t, y, args):
        return dyn.rates(y, ground.acceleration(t))[0]

    return diffrax.ODETerm(vf)


def _finite(tree) -> Bool[Array, ""]:
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves))


def _abs_outputs(dyn, y, ag):
    _, qdd = dyn.rates(y, ag)
    out = dyn.outputs(y, qdd, ag)
    return {k: jnp.abs(out[k]) for k in _PEAK_KEYS if k in out}


# --------------------------------------------------------- fixed-step (batch)
def peaks(
    structure: Structure,
    design: Design,
    record: Record,
    system: str = "hmdi",
    *,
    substeps: int = 1,
) -> Peaks:
    """Peak responses under a record by fixed-step RK4 with running peaks.

    The step is h = dt / substeps, so no step straddles a kink of the linearly
    interpolated record; peaks are taken at the record's samples. The solver is
    `FsalRK4`: four evaluations of the vector field per step, the accelerations at
    each sample included. Nothing is stored per step, so this is the path to
    `jax.vmap` over large grids. It is pure and jit-able; a failed run has
    `failed = True` (never silent numbers).

    For speed on CPU, XLA's multi-output fusion (opt-in through XLA_FLAGS, see the
    README's "Performance") makes this path about 3x faster, and parameters that
    are constants of the jitted function (not traced) are folded by XLA, another
    ~3x (`performance_map` does this).

    **Arguments:**

    - `structure`, `design`: the parameters (any field may be batched by vmap).
    - `record`: a `Record`.
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"`.
    - `substeps`: integer subdivision of the record's dt (static), >= 1.

    **Returns:** a `Peaks`.
    """
    if not isinstance(record, Record):
        raise ParameterError("peaks() needs a sampled Record; for harmonic input use "
                             "steady_state().")  # fmt: skip
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1.")
    substeps = int(substeps)
    model = _model(structure, design, system)
    dyn = model.prepare()
    nd = model.n_dof
    solver = FsalRK4()
    h = record.dt / substeps
    a = record.accel
    slope = jnp.diff(a) / record.dt

    def vf(t, y, args):
        # Index-based forcing: args = the interval's (start, slope); no floor(t / dt).
        a_i, slope_i = args
        return dyn.rates(y, a_i + slope_i * t)[0]

    term = diffrax.ODETerm(vf)

    def abs_outputs(y, dy, ag):
        # dy = (q', q'', z') at the sample, carried by FsalRK4: no extra evaluation.
        out = dyn.outputs(y, dy[nd : 2 * nd], ag)
        return {k: jnp.abs(out[k]) for k in _PEAK_KEYS if k in out}

    y0 = model.equilibrium()
    dy0 = solver.init(term, 0.0, h, y0, (a[0], slope[0]))
    running0 = abs_outputs(y0, dy0, a[0])

    def body(carry, xs):
        y, dy, running = carry
        a_i, slope_i, a_next = xs
        for j in range(substeps):
            step = solver.step(term, j * h, (j + 1) * h, y, (a_i, slope_i), dy, False)
            y, _, _, dy, _ = step
        new = abs_outputs(y, dy, a_next)
        running = {k: jnp.maximum(running[k], new[k]) for k in running}
        return (y, dy, running), None

    xs = (a[:-1], slope, a[1:])
    (y, _, running), _ = jax.lax.scan(body, (y0, dy0, running0), xs)
    failed = ~(_finite(running) & _finite(y))
    return _make_peaks(model, running, failed)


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
    system: str = "hmdi",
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
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"`.
    - `t_end`: end time (s); default the record's duration (required for harmonic).
    - `ts`: output instants; default the record's samples (or 100 per period).
    - `rtol`, `atol`: tolerances of the controller.
    - `max_steps`: step budget; default 64 per output instant (at least 16384).

    **Returns:** a `TimeHistory`. Raises `SolverError` if the solve fails.
    """
    model = _model(structure, design, system)
    ts, jump_ts = _output_times(ground, t_end, ts)
    if max_steps is None:
        max_steps = max(16_384, 64 * int(ts.shape[0]))
    th = _simulate_jit(model, ground, ts, jump_ts, rtol, atol, max_steps)
    if bool(th.peaks.failed):
        raise SolverError(
            f"the adaptive solve of system {system!r} failed: it stopped "
            f"before t = {float(ts[-1]):g} s (max_steps = {max_steps}) or produced "
            "non-finite values. Check the parameters, or raise max_steps."
        )
    return th


def _output_times(ground, t_end, ts):
    if isinstance(ground, Record):
        jump_ts = ground.times[1:-1]
        if ts is None:
            ts = ground.times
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
    ts = jnp.asarray(ts, dtype=float)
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
    running = {k: jnp.max(jnp.abs(outs[k])) for k in _PEAK_KEYS if k in outs}
    ok = _finite(ys) & _finite(outs)
    if result is not None:
        ok = ok & (result == diffrax.RESULTS.successful)
    pk = _make_peaks(model, running, ~ok)
    return TimeHistory(ts, state, outs, ag, model.system, pk)


# ------------------------------------------------------------------ harmonic
def _harmonic_step(omega, h_max, per_period):
    period = 2 * np.pi / omega
    n = max(per_period, int(np.ceil(period / h_max)))
    return period, n


def steady_state(
    structure: Structure,
    design: Design,
    harmonic: Harmonic,
    system: str = "hmdi",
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
    The settle time doubles until the peaks change by less than `rtol`.

    **Arguments:**

    - `structure`, `design`: the parameters.
    - `harmonic`: a `Harmonic` (scalar Omega and a).
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"`.
    - `settle_periods`: first settle length; default covers 40 s and 20 periods.
    - `measure_periods`, `steps_per_period`, `h_max`: the measuring window and step.
    - `rtol`: convergence tolerance on the peaks between two settle lengths.
    - `max_doublings`: how often the settle time may double before giving up.

    **Returns:** a `Peaks`. Raises `SolverError` if it does not converge.
    """
    model = _model(structure, design, system)
    omega = float(harmonic.Omega)
    period, n = _harmonic_step(omega, h_max, steps_per_period)
    if settle_periods is None:
        settle_periods = max(20, int(np.ceil(40.0 / period)))
    y = model.equilibrium()
    done = 0
    prev = None
    for _ in range(max_doublings + 1):
        t0 = jnp.asarray(done * period)
        n_steps = jnp.asarray((settle_periods - done) * n)
        y = _advance(model, harmonic, y, t0, n_steps, jnp.asarray(n, dtype=float))
        done = settle_periods
        t0 = jnp.asarray(done * period)
        n_steps = jnp.asarray(measure_periods * n)
        pk, _ = _measure(model, harmonic, y, t0, n_steps, jnp.asarray(n, dtype=float))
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


def _rk4_loop(dyn, ground, y0, t0, h, n_steps, observe: Callable | None = None):
    """`n_steps` RK4 steps of size h from t0 (a traced trip count: one compile)."""
    term = _term(dyn, ground)
    solver = RK4()

    def body(k, carry):
        y, running = carry
        t = t0 + k * h
        y, _, _, _, _ = solver.step(term, t, t + h, y, None, None, False)
        if observe is not None:
            running = observe(running, y, t + h)
        return y, running

    running0 = None if observe is None else observe(None, y0, t0)
    return jax.lax.fori_loop(0, n_steps, body, (y0, running0))


@eqx.filter_jit
def _advance(model, harmonic, y0, t0, n_steps, n):
    dyn = model.prepare()
    y, _ = _rk4_loop(dyn, harmonic, y0, t0, harmonic.period / n, n_steps)
    return y


@eqx.filter_jit
def _measure(model, harmonic, y0, t0, n_steps, n):
    dyn = model.prepare()

    def observe(running, y, t):
        new = _abs_outputs(dyn, y, harmonic.acceleration(t))
        if running is None:
            return new
        return {k: jnp.maximum(running[k], new[k]) for k in running}

    y, running = _rk4_loop(dyn, harmonic, y0, t0, harmonic.period / n, n_steps, observe)
    failed = ~(_finite(running) & _finite(y))
    return _make_peaks(model, running, failed), y
