"""The non-isolated tunnel (App. B, Eq. 27): the content fixed to the tunnel.

DOFs (u1, v1, phi1); the reference case of Sect. 5.3.
"""

from __future__ import annotations

import jax.numpy as jnp

from ..model._params import Design
from ._base import AbstractSystem
from ._linear_algebra import inv3, mv3
from ._soil import soil_forces, soil_matrices


__all__ = ["NonIsolatedTunnel"]


class NonIsolatedTunnel(AbstractSystem):
    """The tunnel carrying its content directly (no frame, no isolators)."""

    name = "fixed"
    outputs_filter_stiff_mode = False
    label = "non-isolated tunnel"
    dofs = ("u1", "v1", "phi1")
    n_hysteretic = 0
    peak_outputs = ("a_c",)
    # m2 still enters through c_s (Eq. 10 uses the total mass).
    unread_fields = frozenset(Design.field_names()) | {"J2", "l_x_star", "l_y_star"}

    def matrices(self, s, c, d):
        mc, xc, yc = s.m_c, s.x_c, s.y_c
        z0 = jnp.zeros_like(s.m1)
        m = s.m1 + mc
        Jt = s.J1 + mc * (xc**2 + yc**2)
        (ku, kv, kp), (cu, cv, cp) = soil_matrices(s, c)
        return {
            "M": [[m, z0, -mc * yc], [z0, m, mc * xc], [-mc * yc, mc * xc, Jt]],
            "K": [[ku, z0, z0], [z0, kv, z0], [z0, z0, kp]],
            "C": [[cu, z0, z0], [z0, cv, z0], [z0, z0, cp]],
            "r": [m, z0, -mc * yc],
            "G": [z0, -m * s.g, -mc * xc * s.g],
            "b": [z0, z0, z0],
        }

    def mass_inverse(self, s, c):
        mc, xc, yc = s.m_c, s.x_c, s.y_c
        m = s.m1 + mc
        Jt = s.J1 + mc * (xc**2 + yc**2)
        return inv3(((m, 0.0 * m, -mc * yc), (None, m, mc * xc), (None, None, Jt)))

    def forces(self, s, c, d, q, qd, z, ag):
        F_su, F_sv, C_s = soil_forces(s, c, q, qd)
        mc, xc, yc, g = s.m_c, s.x_c, s.y_c, s.g
        m = s.m1 + mc
        f = (F_su - m * ag, F_sv - m * g, C_s + mc * yc * ag - mc * xc * g)
        return f, ()

    def accelerations(self, Minv, f):
        return mv3(Minv, f)

    def equilibrium(self, s, c):
        v1 = -(s.m1 + s.m_c) * s.g / (2 * c.k_s * s.l_x)
        phi1 = -s.m_c * s.x_c * s.g / (2 / 3 * (s.l_x**3 + s.l_y**3) * c.k_s)
        return {"u1": 0.0 * v1, "v1": v1, "phi1": phi1}

    def outputs(self, s, c, d, y, qdd, ag):
        yc = s.y_c
        return {"a_c": qdd[0] - qdd[2] * yc + ag, "u_c": y[0] - y[2] * yc}

    def displacement_outputs(self, s):
        return {"u_c": [1.0, 0.0, -s.y_c]}

    def kinetic_energy(self, s, c, v):
        xc, yc = s.x_c, s.y_c
        du1, dv1, dp = v["u1"], v["v1"], v["phi1"]
        ek = s.m1 * (du1**2 + dv1**2) + s.J1 * dp**2
        ek += s.m_c * ((du1 - dp * yc) ** 2 + (dv1 + dp * xc) ** 2)
        return 0.5 * ek

    def ground_momentum(self, s, c, v):
        return s.m1 * v["u1"] + s.m_c * (v["u1"] - v["phi1"] * s.y_c)

    def device_energies(self, s, c, d, q, v, z):
        zero = jnp.zeros_like(q["u1"])
        return zero, zero, zero, zero, zero
