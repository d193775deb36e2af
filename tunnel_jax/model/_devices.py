"""Device laws: Kelvin-Voigt isolators (Eq. 2), Bouc-Wen HMDI link (Eqs. 3-4) and
the rack-and-pinion inerter (Eqs. 5-8)."""

from __future__ import annotations

import math

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Real

from ._params import ParameterError


__all__ = [
    "abs_power",
    "bouc_wen_force",
    "bouc_wen_rate",
    "hysteresis_loop",
    "inertance_two_flywheels",
    "kelvin_voigt",
]


#: A device parameter or state: a number or an array, broadcast with the others
#: (under `jax.vmap`, a scalar).
_In = Real[ArrayLike, "*#batch"]
#: A law's value, of the inputs' broadcast shape; a JAX array where an input is one.
_Out = Real[ArrayLike, "*batch"]


def kelvin_voigt(k: _In, c: _In, delta: _In, delta_dot: _In) -> _Out:
    """Force of a Kelvin-Voigt element, F = k Delta + c dDelta/dt (Eq. 2).

    **Arguments:** the stiffness `k` (N/m), the damping `c` (N s/m), the
    deformation `delta` (m) and its rate `delta_dot` (m/s), broadcast together.
    """
    return k * delta + c * delta_dot


def abs_power(z: _In, n: _In) -> Float[Array, "*batch"]:
    """|z|^n, without a power where n = 1 is known when the program is traced.

    A concrete n (a number, or an array that is no tracer: a closed-over design
    under `jit`) that is 1 everywhere gives |z| itself; otherwise (n traced, e.g.
    batched under `vmap`, or another value) `where(n == 1, |z|, |z|^n)`, so a
    traced n = 1 gives the same |z|.

    **Arguments:** `z` and the exponent `n`, broadcast together.

    **Returns:** |z|^n, a JAX array.
    """
    az = jnp.abs(z)
    if not isinstance(n, jax.core.Tracer) and np.all(np.asarray(n) == 1):
        return az
    return jnp.where(n == 1, az, az**n)


def bouc_wen_rate(
    delta_dot: _In, z: _In, u_y: _In, A: _In, beta: _In, gamma: _In, n: _In
) -> Float[Array, "*batch"]:
    """dz/dt of the Bouc-Wen law in the paper's convention (Eq. 4).

    dz/dt = (dDelta/dt / u_y) [A - |z|^n (beta + gamma sign(dDelta/dt z))].
    beta < 0 is hardening and beta > 0 softening (Sect. 2.3.1).

    **Arguments:** the relative velocity `delta_dot` (m/s), the hysteretic variable
    `z` (dimensionless) and the parameters `u_y` (m), `A`, `beta`, `gamma`, `n`,
    broadcast together.

    **Returns:** dz/dt (1/s), a JAX array.
    """
    azn = abs_power(z, n)  # n = 1 (the paper's value) without a power
    rate = delta_dot / u_y * (A - azn * (beta + gamma * jnp.sign(delta_dot * z)))
    return jnp.asarray(rate)  # already one (the jnp terms); typed as one


def bouc_wen_force(
    delta: _In, delta_dot: _In, z: _In, k_h: _In, c_h: _In, psi: _In, u_y: _In
) -> _Out:
    """Restoring force of the hysteretic link (Eq. 3).

    F_h = psi k_h Delta_h + k_h u_y (1 - psi) z + c_h dDelta_h/dt.

    **Arguments:** the link deformation `delta` (m), its rate `delta_dot` (m/s),
    the hysteretic variable `z`, and `k_h` (N/m), `c_h` (N s/m), `psi`, `u_y` (m),
    broadcast together.
    """
    return psi * k_h * delta + k_h * u_y * (1 - psi) * z + c_h * delta_dot


def hysteresis_loop(
    ts: Float[ArrayLike, " n"],
    amplitude: Real[ArrayLike, ""],
    *,
    omega: Real[ArrayLike, ""] = 1.0,
    k_h: Real[ArrayLike, ""] = 1.0,
    c_h: Real[ArrayLike, ""] = 0.0,
    psi: Real[ArrayLike, ""] = 0.0,
    A: Real[ArrayLike, ""] = 1.0,
    beta: Real[ArrayLike, ""] = -0.5,
    gamma: Real[ArrayLike, ""] = 0.25,
    n: Real[ArrayLike, ""] = 1.0,
    u_y: Real[ArrayLike, ""] = 0.1,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> tuple[Float[Array, " n"], Float[Array, " n"], Float[Array, " n"]]:
    """Bouc-Wen response to a prescribed displacement Delta_h = amplitude sin(omega t).

    This is the set-up of Fig. 2 (amplitude = 2 u_y, omega = 1). The law is
    integrated with an error-controlled diffrax solve from z(0) = 0.

    **Arguments:** sample times `ts` (s, increasing from 0), the displacement
    `amplitude` (m), `omega` (rad/s) and the link parameters (scalars, traced under
    the function's `jax.jit`; only `rtol` and `atol` are static).

    **Returns:** `(delta, z, F_h)` at `ts`.
    """
    ts = jnp.asarray(ts, dtype=float)

    def rate(t, z, args):
        dd = amplitude * omega * jnp.cos(omega * t)
        return bouc_wen_rate(dd, z, u_y, A, beta, gamma, n)

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rate),
        diffrax.Tsit5(),
        t0=0.0,
        t1=ts[-1],
        dt0=1e-3,
        y0=jnp.asarray(0.0),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=1_000_000,
    )
    z = sol.ys
    delta = jnp.asarray(amplitude * jnp.sin(omega * ts))
    delta_dot = amplitude * omega * jnp.cos(omega * ts)
    force = jnp.asarray(bouc_wen_force(delta, delta_dot, z, k_h, c_h, psi, u_y))
    return delta, z, force


hysteresis_loop = jax.jit(hysteresis_loop, static_argnames=("rtol", "atol"))


def inertance_two_flywheels(
    m_w1: float, R1: float, rho1: float, m_w2: float, R2: float, rho2: float
) -> float:
    """Inertance of a two-flywheel rack-and-pinion inerter, Eq. 8.

    M_I = (1/2) m_w1 R1^2/rho1^2 + (1/2) m_w2 R1^2 R2^2/(rho1^2 rho2^2).

    **Arguments:**

    - `m_w1`, `m_w2`: flywheel masses (kg).
    - `R1`, `R2`: external radii (m).
    - `rho1`, `rho2`: internal (pinion) radii (m).

    **Returns:** the inertance M_I (kg).
    """
    args = dict(m_w1=m_w1, R1=R1, rho1=rho1, m_w2=m_w2, R2=R2, rho2=rho2)
    for name, v in args.items():
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(
                f"inertance_two_flywheels: {name} = {v!r} is out of range: it must "
                "be > 0 and finite."
            )
    r1 = (R1 / rho1) ** 2
    return 0.5 * m_w1 * r1 + 0.5 * m_w2 * r1 * (R2 / rho2) ** 2
