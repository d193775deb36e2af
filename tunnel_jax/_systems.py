"""The three systems: equations of motion, static equilibrium and outputs.

- `"fixed"`: the non-isolated tunnel (App. B, Eq. 27), DOFs (u1, v1, phi1);
- `"isolated"`: the internally isolated frame without HMDI (Eq. 16 without the u_h
  row, F_h = 0), DOFs (u1, v1, phi1, u2);
- `"hmdi"`: the isolated frame with the HMDI (Eq. 16), DOFs (u1, v1, phi1, u2, u_h)
  plus the Bouc-Wen variable z. It covers the HMD (eta_I = 0) and the TMD (psi = 1).

The state is a flat tuple of scalars (q..., qdot..., [z]) so that `jax.vmap` over
parameters turns it into a struct of arrays, one array per coordinate.
"""

from __future__ import annotations

from typing import Literal

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .model._devices import bouc_wen_force, bouc_wen_rate, kelvin_voigt
from .model._params import Coefficients, Design, ParameterError, Structure, calibrate


__all__ = ["DOFS", "SYSTEMS", "Model", "SystemName"]

SystemName = Literal["fixed", "isolated", "hmdi"]
SYSTEMS: tuple[str, ...] = ("fixed", "isolated", "hmdi")
DOFS: dict[str, tuple[str, ...]] = {
    "fixed": ("u1", "v1", "phi1"),
    "isolated": ("u1", "v1", "phi1", "u2"),
    "hmdi": ("u1", "v1", "phi1", "u2", "u_h"),
}


def _inv3(B):
    """Inverse of a symmetric 3x3 matrix given as nested tuples of scalars."""
    (a, b, c), (_, d, e), (_, _, f) = B
    A11 = d * f - e * e
    A12 = c * e - b * f
    A13 = b * e - c * d
    A22 = a * f - c * c
    A23 = b * c - a * e
    A33 = a * d - b * b
    det = a * A11 + b * A12 + c * A13
    return ((A11 / det, A12 / det, A13 / det), (A12 / det, A22 / det, A23 / det),
            (A13 / det, A23 / det, A33 / det))  # fmt: skip


def _mv3(Minv, f):
    return tuple(
        Minv[i][0] * f[0] + Minv[i][1] * f[1] + Minv[i][2] * f[2] for i in range(3)
    )


class Model(eqx.Module):
    """One configuration: the structure, the design and which system to simulate.

    **Arguments:**

    - `structure`: a `Structure`.
    - `design`: a `Design` (ignored by `"fixed"`; only T_is and zeta_is are used by
      `"isolated"`).
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"` (static).
    """

    structure: Structure
    design: Design
    system: str = eqx.field(static=True, default="hmdi")

    def __check_init__(self):
        if self.system not in SYSTEMS:
            raise ParameterError(
                f"system = {self.system!r} is unknown: use one of {', '.join(SYSTEMS)}."
            )

    # ---------------------------------------------------------------- structure
    @property
    def dofs(self) -> tuple[str, ...]:
        return DOFS[self.system]

    @property
    def n_dof(self) -> int:
        return len(self.dofs)

    @property
    def n_state(self) -> int:
        return 2 * self.n_dof + (self.system == "hmdi")

    @property
    def state_names(self) -> tuple[str, ...]:
        names = self.dofs + tuple("d" + d for d in self.dofs)
        return names + (("z",) if self.system == "hmdi" else ())

    def coefficients(self) -> Coefficients:
        return calibrate(self.structure, self.design)

    # ------------------------------------------------------- dense Eq. 16 / 27
    def matrices(self) -> dict[str, Float[Array, "..."]]:
        """Dense M, C, K, the ground influence vector r, the gravity load G and the
        HMDI direction b, transcribed from Eq. 16 (or Eq. 27) so that

            M q'' + C q' + K q + F_nl b = -r xdd_G + G,

        with F_nl = k_h u_y (1 - psi) z the hysteretic part of F_h (zero for the
        linear systems; psi k_h and c_h are inside K and C).

        **Returns:** a dict with keys `M`, `C`, `K`, `r`, `G`, `b`.
        """
        s, c = self.structure, self.coefficients()
        mc, xc, yc = s.m_c, s.x_c, s.y_c
        z0 = jnp.zeros_like(s.m1)
        ksu, csu = 2 * c.k_s * s.l_y, 2 * c.c_s * s.l_y
        ksv, csv = 2 * c.k_s * s.l_x, 2 * c.c_s * s.l_x
        lx3ly3 = 2 / 3 * (s.l_x**3 + s.l_y**3)
        ksp, csp = lx3ly3 * c.k_s, lx3ly3 * c.c_s
        if self.system == "fixed":
            m = s.m1 + mc
            Jt = s.J1 + mc * (xc**2 + yc**2)
            M = [[m, z0, -mc * yc], [z0, m, mc * xc], [-mc * yc, mc * xc, Jt]]
            K = [[ksu, z0, z0], [z0, ksv, z0], [z0, z0, ksp]]
            C = [[csu, z0, z0], [z0, csv, z0], [z0, z0, csp]]
            r = [m, z0, -mc * yc]
            G = [z0, -m * s.g, -mc * xc * s.g]
            b = [z0, z0, z0]
        else:
            mt = s.m1 + s.m2 + mc
            Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)
            m2c = s.m2 + mc
            k4, c4 = 4 * c.k_is, 4 * c.c_is
            M = [
                [s.m1, z0, z0, z0],
                [z0, mt, mc * xc, z0],
                [z0, mc * xc, Jt, -mc * yc],
                [z0, z0, -mc * yc, m2c],
            ]
            K = [[ksu + k4, z0, z0, -k4], [z0, ksv, z0, z0], [z0, z0, ksp, z0],
                 [-k4, z0, z0, k4]]  # fmt: skip
            C = [[csu + c4, z0, z0, -c4], [z0, csv, z0, z0], [z0, z0, csp, z0],
                 [-c4, z0, z0, c4]]  # fmt: skip
            r = [s.m1, z0, -mc * yc, m2c]
            G = [z0, -mt * s.g, -mc * xc * s.g, z0]
            b = [z0, z0, z0, z0]
            if self.system == "hmdi":
                d = self.design
                M = [row + [z0] for row in M] + [[z0, z0, z0, z0, c.M_h + c.M_I]]
                K = [row + [z0] for row in K] + [[z0] * 5]
                C = [row + [z0] for row in C] + [[z0] * 5]
                r = r + [c.M_h]
                G = G + [z0]
                # Delta_h = u2 + phi1 l_y* - u_h; F_h enters rows phi1, u2, u_h.
                b = [z0, z0, s.l_y_star, 1.0 + z0, -1.0 + z0]
                for i in range(5):
                    for j in range(5):
                        K[i][j] = K[i][j] + d.psi * c.k_h * b[i] * b[j]
                        C[i][j] = C[i][j] + c.c_h * b[i] * b[j]
        return {
            "M": jnp.asarray(M),
            "C": jnp.asarray(C),
            "K": jnp.asarray(K),
            "r": jnp.asarray(r),
            "G": jnp.asarray(G),
            "b": jnp.asarray(b),
        }

    # ------------------------------------------------------------ equilibrium
    def equilibrium(self) -> tuple[Array, ...]:
        """The static equilibrium under gravity, as a state tuple (at rest, z = 0).

        Gravity deflects only v1 and phi1; u1 = u2 = 0 and u_h = phi1 l_y*, so that
        Delta_h = 0.
        """
        s, c = self.structure, self.coefficients()
        z0 = jnp.zeros_like(s.m1 + self.design.T_h)
        if self.system == "fixed":
            w = (s.m1 + s.m_c) * s.g
        else:
            w = (s.m1 + s.m2 + s.m_c) * s.g
        v1 = -w / (2 * c.k_s * s.l_x) + z0
        phi1 = -s.m_c * s.x_c * s.g / (2 / 3 * (s.l_x**3 + s.l_y**3) * c.k_s) + z0
        q = {"u1": z0, "v1": v1, "phi1": phi1, "u2": z0, "u_h": phi1 * s.l_y_star}
        qs = tuple(q[d] for d in self.dofs)
        return qs + (z0,) * self.n_dof + ((z0,) if self.system == "hmdi" else ())

    # ----------------------------------------------------------- vector field
    def prepare(self) -> Dynamics:
        """Precompute everything that is constant in time (calibration, the inverse
        of the coupled mass block) for the vector field."""
        return Dynamics.from_model(self)


class Dynamics(eqx.Module):
    """The vector field of one system with its time-invariant coefficients.

    Built by `Model.prepare()`. Call it as `dyn.rates(y, xdd_G)`; it returns the
    time derivative of the state and the generalised accelerations.
    """

    system: str = eqx.field(static=True)
    m1: Array
    c: Coefficients
    s: Structure
    d: Design
    Minv: tuple  # inverse of the coupled 3x3 mass block
    mh_inv: Array

    @classmethod
    def from_model(cls, model: Model) -> Dynamics:
        s, c = model.structure, model.coefficients()
        mc, xc, yc = s.m_c, s.x_c, s.y_c
        if model.system == "fixed":
            m = s.m1 + mc
            Jt = s.J1 + mc * (xc**2 + yc**2)
            B = ((m, 0.0 * m, -mc * yc), (None, m, mc * xc), (None, None, Jt))
        else:
            mt = s.m1 + s.m2 + mc
            Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)
            B = ((mt, mc * xc, 0.0 * mt), (None, Jt, -mc * yc), (None, None, s.m2 + mc))
        mh_inv = 1.0 / (c.M_h + c.M_I)
        return cls(model.system, s.m1, c, s, model.design, _inv3(B), mh_inv)

    def forces(self, y, ag):
        """Generalised forces Q + P of Eqs. 24-26 with the ground and gravity loads.

        Returns the right-hand side f such that M q'' = f, and (F_h, dDelta_h).
        """
        s, c, d = self.s, self.c, self.d
        nd = DOFS[self.system].__len__()
        q, qd = y[:nd], y[nd : 2 * nd]
        u1, v1, p = q[:3]
        du1, dv1, dp = qd[:3]
        lx3ly3 = 2 / 3 * (s.l_x**3 + s.l_y**3)
        F_su = -2 * s.l_y * kelvin_voigt(c.k_s, c.c_s, u1, du1)
        F_sv = -2 * s.l_x * kelvin_voigt(c.k_s, c.c_s, v1, dv1)
        C_s = -lx3ly3 * kelvin_voigt(c.k_s, c.c_s, p, dp)
        mc, xc, yc, g = s.m_c, s.x_c, s.y_c, s.g
        if self.system == "fixed":
            m = s.m1 + mc
            f = (F_su - m * ag, F_sv - m * g, C_s + mc * yc * ag - mc * xc * g)
            return f, None, None
        u2, du2 = q[3], qd[3]
        # 4 F_is^+ with Delta^+ = u1 - u2 (two devices on each side, Eq. 14).
        F_is = 4 * kelvin_voigt(c.k_is, c.c_is, u1 - u2, du1 - du2)
        f_u1 = -F_is + F_su - s.m1 * ag
        f_v = F_sv - (s.m1 + s.m2 + mc) * g
        f_p = C_s + mc * yc * ag - mc * xc * g
        f_u2 = F_is - (s.m2 + mc) * ag
        if self.system == "isolated":
            return (f_u1, f_v, f_p, f_u2), None, None
        uh, duh, z = q[4], qd[4], y[-1]
        delta = u2 + p * s.l_y_star - uh
        ddelta = du2 + dp * s.l_y_star - duh
        F_h = bouc_wen_force(delta, ddelta, z, c.k_h, c.c_h, d.psi, d.u_y)
        f = (f_u1, f_v, f_p - F_h * s.l_y_star, f_u2 - F_h, F_h - c.M_h * ag)
        return f, F_h, ddelta

    def rates(self, y, ag):
        """State derivative and generalised accelerations at state `y`, xdd_G = `ag`.

        **Returns:** `(dy, qdd)`, tuples of scalars.
        """
        nd = len(DOFS[self.system])
        f, F_h, ddelta = self.forces(y, ag)
        if self.system == "fixed":
            qdd = _mv3(self.Minv, f)
        else:
            vpu = _mv3(self.Minv, f[1:4])
            qdd = (f[0] / self.m1,) + vpu
            if self.system == "hmdi":
                qdd = qdd + (f[4] * self.mh_inv,)
        dy = tuple(y[nd : 2 * nd]) + qdd
        if self.system == "hmdi":
            d = self.d
            dz = bouc_wen_rate(ddelta, y[-1], d.u_y, d.A, d.beta, d.gamma, d.n)
            dy = dy + (dz,)
        return dy, qdd

    def outputs(self, y, qdd, ag) -> dict[str, Array]:
        """Physical outputs at one instant: a_c (absolute, m/s^2), u_c, and for the
        isolated systems u2, the stroke u2 - u1, and for the HMDI u_h, a_h
        (absolute), Delta_h, F_h and z."""
        yc = self.s.y_c
        nd = len(DOFS[self.system])
        q = y[:nd]
        if self.system == "fixed":
            a_c = qdd[0] - qdd[2] * yc + ag
            return {"a_c": a_c, "u_c": q[0] - q[2] * yc}
        out = {
            "a_c": qdd[3] - qdd[2] * yc + ag,
            "u_c": q[3] - q[2] * yc,
            "u2": q[3],
            "stroke": q[3] - q[0],
        }
        if self.system == "hmdi":
            s, c, d = self.s, self.c, self.d
            delta = q[3] + q[2] * s.l_y_star - q[4]
            ddelta = y[nd + 3] + y[nd + 2] * s.l_y_star - y[nd + 4]
            out.update(
                u_h=q[4],
                a_h=qdd[4] + ag,
                Delta_h=delta,
                F_h=bouc_wen_force(delta, ddelta, y[-1], c.k_h, c.c_h, d.psi, d.u_y),
                z=y[-1],
            )
        return out
