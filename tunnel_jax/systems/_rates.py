"""The HMDI frame's vector field with its per-design constants folded (issue #22).

`HMDIRates.build(s, c, d)` computes, once per design and outside the time loop,
every product of parameters that the vector field of Eq. 16 uses; `rates(y, ag)`
is then what is left per state: the soil and isolator forces, the HMDI link's
F_h (Eq. 3), the rows of M^-1 that are not zero and the Bouc-Wen rate (Eq. 4).
Besides folding, it uses the structure of Eq. 16:

- M^-1 is block diagonal: u1 alone (1 / m1), the coupled (v1, phi1, u2) block
  B^-1, and u_h alone (1 / (M_h + M_I));
- the ground load -r xdd_G is the rigid-body mode: M^-1 r = (1, 0, 0, 1, M_h /
  (M_h + M_I)), so xdd_G enters the accelerations of u1, u2 and u_h only, and not
  through B^-1;
- the Bouc-Wen rate's 1 / u_y is folded into A, beta and gamma, and |z|^n is |z|
  where n = 1 is known when the program is traced (a traced n keeps the power);
- the link's linear spring psi k_h Delta_h and dashpot c_h dDelta_h/dt are left
  out where psi = 0 or zeta_h = 0 is known when the program is traced (the paper's
  maps, Sect. 4.2): they add an exact zero. A traced psi or zeta_h keeps them.

The numbers are those of `forces` + `accelerations` up to rounding
(tests/test_systems.py).
"""

from __future__ import annotations

from typing import Any, cast

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..model._devices import abs_power
from ._linear_algebra import inv3, mv3
from ._soil import soil_weights


__all__ = ["HMDIRates"]

_F = Float[ArrayLike, ""]


def known_zero(x) -> bool:
    """True where `x` is concrete (no tracer) and zero everywhere."""
    return not isinstance(x, jax.core.Tracer) and bool(np.all(np.asarray(x) == 0))


class HMDIRates(eqx.Module):
    """The per-design constants of the HMDI frame's vector field.

    **Fields** (soil and isolator terms with their signs in f = M q''):
    `k_u`, `c_u`, `k_v`, `c_v`, `k_p`, `c_p` (the soil, -w k_s and -w c_s),
    `k_4`, `c_4` (four isolators, 4 k_is and 4 c_is), `g_v`, `g_p` (gravity on v1,
    phi1), `l` (l_y*), `k_psi` (psi k_h), `k_z` (k_h u_y (1 - psi)), `c_h`,
    `m1_inv`, `B_inv` (the (v1, phi1, u2) block of M^-1), `mh_inv` (1 / (M_h +
    M_I)), `rho` (M_h / (M_h + M_I)), `A_u`, `beta_u`, `gamma_u` (A, beta, gamma
    over u_y) and `n`. `k_psi` and `c_h` are None where psi = 0 or zeta_h = 0 is
    concrete.
    """

    k_u: _F
    c_u: _F
    k_v: _F
    c_v: _F
    k_p: _F
    c_p: _F
    k_4: _F
    c_4: _F
    g_v: _F
    g_p: _F
    l: _F
    k_psi: _F | None
    k_z: _F
    c_h: _F | None
    m1_inv: _F
    B_inv: tuple
    mh_inv: _F
    rho: _F
    A_u: _F
    beta_u: _F
    gamma_u: _F
    n: _F

    @classmethod
    def build(cls, s, c, d, B_inv) -> HMDIRates:
        """The constants of one design.

        **Arguments:** the `Structure` `s`, the calibrated `Coefficients` `c`, the
        `Design` `d` and `B_inv`, the inverse of the (v1, phi1, u2) mass block
        (`_frame_mass_inverse`).

        **Returns:** an `HMDIRates`.
        """
        w = cast(dict[str, Any], soil_weights(s))
        mc = s.m_c
        m_h = c.M_h + c.M_I
        return cls(
            k_u=-w["u1"] * c.k_s,
            c_u=-w["u1"] * c.c_s,
            k_v=-w["v1"] * c.k_s,
            c_v=-w["v1"] * c.c_s,
            k_p=-w["phi1"] * c.k_s,
            c_p=-w["phi1"] * c.c_s,
            k_4=4 * c.k_is,
            c_4=4 * c.c_is,
            g_v=-(s.m1 + s.m2 + mc) * s.g,
            g_p=-mc * s.x_c * s.g,
            l=s.l_y_star,
            k_psi=None if known_zero(d.psi) else d.psi * c.k_h,
            k_z=c.k_h * d.u_y * (1 - d.psi),
            c_h=None if known_zero(d.zeta_h) else c.c_h,
            m1_inv=1.0 / s.m1,
            B_inv=B_inv,
            mh_inv=1.0 / m_h,
            rho=c.M_h / m_h,
            A_u=d.A / d.u_y,
            beta_u=d.beta / d.u_y,
            gamma_u=d.gamma / d.u_y,
            n=d.n,
        )

    def __call__(self, y, ag) -> tuple[tuple[Array, ...], tuple[Array, ...]]:
        """State derivative and generalised accelerations at state `y` (the tuple
        (u1, v1, phi1, u2, u_h, their rates, z)) under xdd_G = `ag`.

        **Returns:** `(dy, qdd)`, tuples of scalars.
        """
        u1, v1, p, u2, uh, du1, dv1, dp, du2, duh, z = y
        F_is = self.k_4 * (u1 - u2) + self.c_4 * (du1 - du2)  # 4 F_is^+
        delta = (u2 - uh) + self.l * p  # Delta_h = u2 + phi1 l_y* - u_h (if psi)
        ddelta = (du2 - duh) + self.l * dp
        F_h = self.k_z * z  # Eq. 3, its zero terms left out
        if self.k_psi is not None:
            F_h = self.k_psi * delta + F_h
        if self.c_h is not None:
            F_h = F_h + self.c_h * ddelta
        f_u1 = (self.k_u * u1 + self.c_u * du1) - F_is
        f_v = (self.k_v * v1 + self.c_v * dv1) + self.g_v
        f_p = (self.k_p * p + self.c_p * dp) + self.g_p - self.l * F_h
        f_u2 = F_is - F_h
        a_v, a_p, a_u2 = mv3(self.B_inv, (f_v, f_p, f_u2))
        qdd = (
            f_u1 * self.m1_inv - ag,
            a_v,
            a_p,
            a_u2 - ag,  # B^-1 of the ground load is (0, 0, 1) xdd_G
            F_h * self.mh_inv - self.rho * ag,  # the inerter is grounded
        )
        azn = abs_power(z, self.n)
        dz = ddelta * (
            self.A_u - azn * (self.beta_u + self.gamma_u * jnp.sign(ddelta * z))
        )
        return (du1, dv1, dp, du2, duh) + qdd + (dz,), qdd


def hmdi_rates(s, c, d) -> HMDIRates:
    """`HMDIRates.build` with the frame's mass block inverted here."""
    mc, xc, yc = s.m_c, s.x_c, s.y_c
    mt = s.m1 + s.m2 + mc
    Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)
    B = ((mt, mc * xc, 0.0 * mt), (None, Jt, -mc * yc), (None, None, s.m2 + mc))
    return HMDIRates.build(s, c, d, inv3(B))
