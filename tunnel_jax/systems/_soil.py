"""The soil under the tunnel (Sect. 2.4, Fig. 3): Kelvin-Voigt Winkler springs on
two sides, x = l_x and y = -l_y, shared by every system."""

from __future__ import annotations

from ..model._devices import kelvin_voigt


def soil_weights(s) -> dict[str, object]:
    """The soil's stiffness (and damping) multipliers of u1, v1, phi1."""
    return {"u1": 2 * s.l_y, "v1": 2 * s.l_x, "phi1": 2 / 3 * (s.l_x**3 + s.l_y**3)}


def soil_forces(s, c, q, qd):
    """The soil's restoring forces on (u1, v1, phi1)."""
    w = soil_weights(s)
    return tuple(
        -w[k] * kelvin_voigt(c.k_s, c.c_s, q[i], qd[i])
        for i, k in enumerate(("u1", "v1", "phi1"))
    )


def soil_matrices(s, c):
    """Diagonal soil stiffness and damping entries of (u1, v1, phi1)."""
    w = soil_weights(s)
    k = [w[n] * c.k_s for n in ("u1", "v1", "phi1")]
    cc = [w[n] * c.c_s for n in ("u1", "v1", "phi1")]
    return k, cc


def soil_energy(s, c, q0, q, v):
    """Elastic energy about the equilibrium q0 and dissipation rate of the soil."""
    w = soil_weights(s)
    e = sum(0.5 * c.k_s * w[k] * (q[k] - q0[k]) ** 2 for k in w)
    d = sum(c.c_s * w[k] * v[k] ** 2 for k in w)
    return e, d
