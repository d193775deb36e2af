"""Energy balance in coordinates relative to the ground.

The energies are written from their physical definitions (Eq. 11 for the kinetic
energy, the device laws for the elastic and dissipated parts), not from the mass
and stiffness matrices, so the balance checks the assembled equations of motion:

    E_in = E_k + E_el + D_soil + D_is + D_h + W_hys,

with E_in = -int xdd_G (m1 u1' + m2 u2' + m_c (u2' - phi1' y_c) + M_h u_h') dt.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ._systems import DOFS, Dynamics
from .ground._motion import AbstractGroundMotion


__all__ = ["EnergyBalance", "energy_balance"]


class EnergyBalance(eqx.Module):
    """Energy terms against time (J). `residual` = E_in - (all other terms)."""

    t: Float[Array, " n"]
    E_in: Float[Array, " n"]
    E_k: Float[Array, " n"]
    E_el: Float[Array, " n"]
    D_soil: Float[Array, " n"]
    D_is: Float[Array, " n"]
    D_h: Float[Array, " n"]
    W_hys: Float[Array, " n"]

    @property
    def residual(self) -> Float[Array, " n"]:
        stored = self.E_k + self.E_el
        return self.E_in - (stored + self.D_soil + self.D_is + self.D_h + self.W_hys)


def _split(dyn: Dynamics, y):
    nd = len(DOFS[dyn.system])
    names = DOFS[dyn.system]
    q = dict(zip(names, y[:nd], strict=True))
    v = dict(zip(names, y[nd : 2 * nd], strict=True))
    return q, v


def _kinetic(dyn: Dynamics, v):
    s, c = dyn.s, dyn.c
    xc, yc = s.x_c, s.y_c
    du1, dv1, dp = v["u1"], v["v1"], v["phi1"]
    if dyn.system == "fixed":
        # Content carried by the tunnel (App. B); no frame.
        ek = s.m1 * (du1**2 + dv1**2) + s.J1 * dp**2
        ek += s.m_c * ((du1 - dp * yc) ** 2 + (dv1 + dp * xc) ** 2)
        return 0.5 * ek
    du2 = v["u2"]
    ek = s.m1 * (du1**2 + dv1**2) + s.J1 * dp**2
    ek += s.m2 * (du2**2 + dv1**2) + s.J2 * dp**2
    ek += s.m_c * ((du2 - dp * yc) ** 2 + (dv1 + dp * xc) ** 2)
    if dyn.system == "hmdi":
        ek += (c.M_h + c.M_I) * v["u_h"] ** 2
    return 0.5 * ek


def _input_power(dyn: Dynamics, v, ag):
    s, c = dyn.s, dyn.c
    yc = s.y_c
    if dyn.system == "fixed":
        mom = s.m1 * v["u1"] + s.m_c * (v["u1"] - v["phi1"] * yc)
    else:
        mom = s.m1 * v["u1"] + s.m2 * v["u2"] + s.m_c * (v["u2"] - v["phi1"] * yc)
        if dyn.system == "hmdi":
            mom += c.M_h * v["u_h"]  # the inerter is grounded: no ground load on M_I
    return -ag * mom


def _soil(dyn, q0, q, v):
    """Elastic energy about equilibrium and dissipation rate of the two Winkler sides."""
    s, c = dyn.s, dyn.c
    w = {"u1": 2 * s.l_y, "v1": 2 * s.l_x, "phi1": 2 / 3 * (s.l_x**3 + s.l_y**3)}
    e = sum(0.5 * c.k_s * w[k] * (q[k] - q0[k]) ** 2 for k in w)
    d = sum(c.c_s * w[k] * v[k] ** 2 for k in w)
    return e, d


def _devices(dyn, q, v):
    """Isolator and HMDI elastic energies and dissipation rates."""
    s, c, d = dyn.s, dyn.c, dyn.d
    zero = jnp.zeros_like(q["u1"])
    if dyn.system == "fixed":
        return zero, zero, zero, zero, zero
    # four Kelvin-Voigt devices, each with |Delta| = |u1 - u2|
    e_is = 4 * 0.5 * c.k_is * (q["u1"] - q["u2"]) ** 2
    d_is = 4 * c.c_is * (v["u1"] - v["u2"]) ** 2
    if dyn.system == "isolated":
        return e_is, d_is, zero, zero, zero
    delta = q["u2"] + q["phi1"] * s.l_y_star - q["u_h"]
    ddelta = v["u2"] + v["phi1"] * s.l_y_star - v["u_h"]
    e_h = 0.5 * d.psi * c.k_h * delta**2
    d_h = c.c_h * ddelta**2
    return e_is, d_is, e_h, d_h, ddelta


def energy_balance(
    model,
    ground: AbstractGroundMotion,
    ts: Float[Array, " n"],
    *,
    jump_ts=None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = 1_000_000,
) -> EnergyBalance:
    """Integrate the equations of motion with the energy integrals alongside.

    **Arguments:**

    - `model`: a `Model`.
    - `ground`: the ground motion.
    - `ts`: output times (s).
    - `jump_ts`: kinks of the ground motion (a record's sample times) for the
      step-size controller.
    - `rtol`, `atol`, `max_steps`: of the adaptive Tsit5 solve.

    **Returns:** an `EnergyBalance`.
    """
    dyn = model.prepare()
    y0 = model.equilibrium()
    q0, _ = _split(dyn, y0)
    zero = jnp.zeros_like(y0[0])

    def vf(t, state, args):
        y, _ = state
        ag = ground.acceleration(t)
        dy, _ = dyn.rates(y, ag)
        q, v = _split(dyn, y)
        _, d_soil = _soil(dyn, q0, q, v)
        _, d_is, _, d_h, ddelta = _devices(dyn, q, v)
        if dyn.system == "hmdi":
            c, d = dyn.c, dyn.d
            w_hys = (1 - d.psi) * c.k_h * d.u_y * y[-1] * ddelta
        else:
            w_hys = zero
        rates = (_input_power(dyn, v, ag), d_soil, d_is, d_h, w_hys)
        return dy, rates

    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    if jump_ts is not None:
        controller = diffrax.ClipStepSizeController(controller, jump_ts=jump_ts)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vf),
        diffrax.Tsit5(),
        t0=ts[0],
        t1=ts[-1],
        dt0=None,
        y0=(y0, (zero,) * 5),
        saveat=diffrax.SaveAt(ts=ts),
        stepsize_controller=controller,
        max_steps=max_steps,
    )
    ys, (E_in, D_soil, D_is, D_h, W_hys) = sol.ys

    def stored(y):
        q, v = _split(dyn, y)
        e_soil, _ = _soil(dyn, q0, q, v)
        e_is, _, e_h, _, _ = _devices(dyn, q, v)
        return _kinetic(dyn, v), e_soil + e_is + e_h

    E_k, E_el = jax.vmap(stored)(ys)
    return EnergyBalance(ts, E_in, E_k, E_el, D_soil, D_is, D_h, W_hys)
