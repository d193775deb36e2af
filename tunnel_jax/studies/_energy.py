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

from ..ground._motion import AbstractGroundMotion
from ..systems._model import Dynamics
from ..systems._soil import soil_energy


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
    names = dyn.system.dofs
    q_, qd_, z = dyn.split(y)
    return dict(zip(names, q_, strict=True)), dict(zip(names, qd_, strict=True)), z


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
    q0, _, _ = _split(dyn, y0)
    system, s, c, d = dyn.system, dyn.s, dyn.c, dyn.d
    zero = jnp.zeros_like(y0[0])

    def vf(t, state, args):
        y, _ = state
        ag = ground.acceleration(t)
        dy, _ = dyn.rates(y, ag)
        q, v, z = _split(dyn, y)
        _, d_soil = soil_energy(s, c, q0, q, v)
        _, d_is, _, d_h, w_hys = system.device_energies(s, c, d, q, v, z)
        p_in = -ag * system.ground_momentum(s, c, v)
        rates = (p_in, d_soil, d_is, d_h, w_hys + zero)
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
        q, v, z = _split(dyn, y)
        e_soil, _ = soil_energy(s, c, q0, q, v)
        e_is, _, e_h, _, _ = system.device_energies(s, c, d, q, v, z)
        return system.kinetic_energy(s, c, v), e_soil + e_is + e_h

    E_k, E_el = jax.vmap(stored)(ys)
    return EnergyBalance(ts, E_in, E_k, E_el, D_soil, D_is, D_h, W_hys)
