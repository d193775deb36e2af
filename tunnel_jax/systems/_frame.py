"""The internally isolated frame, without and with the HMDI (Eq. 16).

- `IsolatedFrame`: DOFs (u1, v1, phi1, u2), Eq. 16 without the u_h row (F_h = 0);
- `HMDIFrame`: DOFs (u1, v1, phi1, u2, u_h) and the Bouc-Wen variable z. It covers
  the HMD (eta_I = 0) and the TMD (psi = 1).
"""

from __future__ import annotations

import jax.numpy as jnp

from ..model._devices import bouc_wen_force, bouc_wen_rate, kelvin_voigt
from ..model._params import Design
from ._base import AbstractSystem
from ._linear_algebra import inv3, mv3
from ._rates import hmdi_rates
from ._soil import soil_forces, soil_matrices


__all__ = ["HMDIFrame", "IsolatedFrame"]


# ------------------------------------------------ shared by both frame systems
# The matrices below keep `# fmt: skip`: laid out row by row as Eq. 16 writes them.
def _frame_matrices(s, c):
    mc, xc, yc = s.m_c, s.x_c, s.y_c
    z0 = jnp.zeros_like(s.m1)
    mt = s.m1 + s.m2 + mc
    Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)
    m2c = s.m2 + mc
    k4, c4 = 4 * c.k_is, 4 * c.c_is
    (ku, kv, kp), (cu, cv, cp) = soil_matrices(s, c)
    return {
        "M": [[s.m1, z0, z0, z0], [z0, mt, mc * xc, z0], [z0, mc * xc, Jt, -mc * yc],
              [z0, z0, -mc * yc, m2c]],
        "K": [[ku + k4, z0, z0, -k4], [z0, kv, z0, z0], [z0, z0, kp, z0],
              [-k4, z0, z0, k4]],
        "C": [[cu + c4, z0, z0, -c4], [z0, cv, z0, z0], [z0, z0, cp, z0],
              [-c4, z0, z0, c4]],
        "r": [s.m1, z0, -mc * yc, m2c],
        "G": [z0, -mt * s.g, -mc * xc * s.g, z0],
        "b": [z0, z0, z0, z0],
    }  # fmt: skip


def _frame_mass_inverse(s):
    """m1 apart (u1 couples by stiffness only), and the inverse of the coupled
    (v1, phi1, u2) block."""
    mc, xc, yc = s.m_c, s.x_c, s.y_c
    mt = s.m1 + s.m2 + mc
    Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)
    B = ((mt, mc * xc, 0.0 * mt), (None, Jt, -mc * yc), (None, None, s.m2 + mc))
    return 1.0 / s.m1, inv3(B)


def _frame_forces(s, c, q, qd, ag):
    F_su, F_sv, C_s = soil_forces(s, c, q, qd)
    mc, xc, yc, g = s.m_c, s.x_c, s.y_c, s.g
    u1, u2, du1, du2 = q[0], q[3], qd[0], qd[3]
    # 4 F_is^+ with Delta^+ = u1 - u2 (two devices on each side, Eq. 14).
    F_is = 4 * kelvin_voigt(c.k_is, c.c_is, u1 - u2, du1 - du2)
    f_u1 = -F_is + F_su - s.m1 * ag
    f_v = F_sv - (s.m1 + s.m2 + mc) * g
    f_p = C_s + mc * yc * ag - mc * xc * g
    f_u2 = F_is - (s.m2 + mc) * ag
    return f_u1, f_v, f_p, f_u2


def _frame_accelerations(Minv, f):
    m1_inv, B_inv = Minv[0], Minv[1]
    return (f[0] * m1_inv,) + mv3(B_inv, f[1:4])


def _frame_equilibrium(s, c):
    v1 = -(s.m1 + s.m2 + s.m_c) * s.g / (2 * c.k_s * s.l_x)
    phi1 = -s.m_c * s.x_c * s.g / (2 / 3 * (s.l_x**3 + s.l_y**3) * c.k_s)
    return {"u1": 0.0 * v1, "v1": v1, "phi1": phi1, "u2": 0.0 * v1}


def _frame_outputs(s, y, qdd, ag):
    yc = s.y_c
    return {
        "a_c": qdd[3] - qdd[2] * yc + ag,
        "u_c": y[3] - y[2] * yc,
        "u2": y[3],
        "stroke": y[3] - y[0],
    }


def _frame_kinetic(s, v):
    xc, yc = s.x_c, s.y_c
    du1, dv1, dp, du2 = v["u1"], v["v1"], v["phi1"], v["u2"]
    ek = s.m1 * (du1**2 + dv1**2) + s.J1 * dp**2
    ek += s.m2 * (du2**2 + dv1**2) + s.J2 * dp**2
    ek += s.m_c * ((du2 - dp * yc) ** 2 + (dv1 + dp * xc) ** 2)
    return ek


def _isolator_energies(c, q, v):
    # four Kelvin-Voigt devices, each with |Delta| = |u1 - u2|
    e_is = 4 * 0.5 * c.k_is * (q["u1"] - q["u2"]) ** 2
    d_is = 4 * c.c_is * (v["u1"] - v["u2"]) ** 2
    return e_is, d_is


_ISOLATED_UNREAD = (frozenset(Design.field_names()) - {"T_is", "zeta_is"}) | {
    "l_x_star",
    "l_y_star",
}


# ---------------------------------------------------------------- the systems
class IsolatedFrame(AbstractSystem):
    """The frame on its visco-elastic isolators, without HMDI."""

    name = "isolated"
    outputs_filter_stiff_mode = True
    label = "isolated frame"
    dofs = ("u1", "v1", "phi1", "u2")
    n_hysteretic = 0
    peak_outputs = ("a_c", "u2", "stroke")
    unread_fields = _ISOLATED_UNREAD

    def matrices(self, s, c, d):
        return _frame_matrices(s, c)

    def mass_inverse(self, s, c):
        return _frame_mass_inverse(s)

    def forces(self, s, c, d, q, qd, z, ag):
        return _frame_forces(s, c, q, qd, ag), ()

    def accelerations(self, Minv, f):
        return _frame_accelerations(Minv, f)

    def equilibrium(self, s, c):
        return _frame_equilibrium(s, c)

    def outputs(self, s, c, d, y, qdd, ag):
        return _frame_outputs(s, y, qdd, ag)

    def displacement_outputs(self, s):
        return {
            "u_c": [0.0, 0.0, -s.y_c, 1.0],
            "u2": [0.0, 0.0, 0.0, 1.0],
            "stroke": [-1.0, 0.0, 0.0, 1.0],
        }

    def kinetic_energy(self, s, c, v):
        return 0.5 * _frame_kinetic(s, v)

    def ground_momentum(self, s, c, v):
        return s.m1 * v["u1"] + s.m2 * v["u2"] + s.m_c * (v["u2"] - v["phi1"] * s.y_c)

    def device_energies(self, s, c, d, q, v, z):
        e_is, d_is = _isolator_energies(c, q, v)
        zero = jnp.zeros_like(e_is)
        return e_is, d_is, zero, zero, zero


class HMDIFrame(AbstractSystem):
    """The isolated frame with the HMDI: a mass M_h on a Bouc-Wen link to the
    frame corner (Delta_h = u2 + phi1 l_y* - u_h) and a grounded inerter M_I."""

    name = "hmdi"
    outputs_filter_stiff_mode = True
    label = "isolated frame with HMDI"
    dofs = ("u1", "v1", "phi1", "u2", "u_h")
    n_hysteretic = 1
    peak_outputs = ("a_c", "u2", "stroke", "u_h")
    unread_fields = frozenset()

    def matrices(self, s, c, d):
        m = _frame_matrices(s, c)
        z0 = jnp.zeros_like(s.m1)
        M = [row + [z0] for row in m["M"]] + [[z0, z0, z0, z0, c.M_h + c.M_I]]
        K = [row + [z0] for row in m["K"]] + [[z0] * 5]
        C = [row + [z0] for row in m["C"]] + [[z0] * 5]
        # Delta_h = u2 + phi1 l_y* - u_h; F_h enters rows phi1, u2, u_h.
        b = [z0, z0, s.l_y_star, 1.0 + z0, -1.0 + z0]
        for i in range(5):
            for j in range(5):
                K[i][j] = K[i][j] + d.psi * c.k_h * b[i] * b[j]
                C[i][j] = C[i][j] + c.c_h * b[i] * b[j]
        return {"M": M, "C": C, "K": K, "r": m["r"] + [c.M_h], "G": m["G"] + [z0],
                "b": b}  # fmt: skip

    def mass_inverse(self, s, c):
        return _frame_mass_inverse(s) + (1.0 / (c.M_h + c.M_I),)

    def forces(self, s, c, d, q, qd, z, ag):
        f_u1, f_v, f_p, f_u2 = _frame_forces(s, c, q, qd, ag)
        delta = q[3] + q[2] * s.l_y_star - q[4]
        ddelta = qd[3] + qd[2] * s.l_y_star - qd[4]
        F_h = bouc_wen_force(delta, ddelta, z[0], c.k_h, c.c_h, d.psi, d.u_y)
        # The inerter is grounded: the earthquake load on u_h is -M_h xdd_G only.
        f = (f_u1, f_v, f_p - F_h * s.l_y_star, f_u2 - F_h, F_h - c.M_h * ag)
        dz = bouc_wen_rate(ddelta, z[0], d.u_y, d.A, d.beta, d.gamma, d.n)
        return f, (dz,)

    def accelerations(self, Minv, f):
        return _frame_accelerations(Minv, f) + (f[4] * Minv[2],)

    def prepared_rates(self, s, c, d):
        return hmdi_rates(s, c, d)

    def equilibrium(self, s, c):
        q = _frame_equilibrium(s, c)
        return {**q, "u_h": q["phi1"] * s.l_y_star}  # Delta_h = 0

    def outputs(self, s, c, d, y, qdd, ag):
        out = _frame_outputs(s, y, qdd, ag)
        delta = y[3] + y[2] * s.l_y_star - y[4]
        ddelta = y[8] + y[7] * s.l_y_star - y[9]
        out.update(
            u_h=y[4],
            a_h=qdd[4] + ag,
            Delta_h=delta,
            F_h=bouc_wen_force(delta, ddelta, y[10], c.k_h, c.c_h, d.psi, d.u_y),
            z=y[10],
        )
        return out

    def displacement_outputs(self, s):
        return {
            "u_c": [0.0, 0.0, -s.y_c, 1.0, 0.0],
            "u2": [0.0, 0.0, 0.0, 1.0, 0.0],
            "stroke": [-1.0, 0.0, 0.0, 1.0, 0.0],
            "u_h": [0.0, 0.0, 0.0, 0.0, 1.0],
        }

    def kinetic_energy(self, s, c, v):
        return 0.5 * (_frame_kinetic(s, v) + (c.M_h + c.M_I) * v["u_h"] ** 2)

    def ground_momentum(self, s, c, v):
        mom = s.m1 * v["u1"] + s.m2 * v["u2"] + s.m_c * (v["u2"] - v["phi1"] * s.y_c)
        return mom + c.M_h * v["u_h"]  # the inerter is grounded: no load on M_I

    def device_energies(self, s, c, d, q, v, z):
        e_is, d_is = _isolator_energies(c, q, v)
        delta = q["u2"] + q["phi1"] * s.l_y_star - q["u_h"]
        ddelta = v["u2"] + v["phi1"] * s.l_y_star - v["u_h"]
        e_h = 0.5 * d.psi * c.k_h * delta**2
        d_h = c.c_h * ddelta**2
        w_hys = (1 - d.psi) * c.k_h * d.u_y * z[0] * ddelta
        return e_is, d_is, e_h, d_h, w_hys
