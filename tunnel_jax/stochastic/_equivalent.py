"""Statistical equivalent linearisation of the Bouc-Wen law (Wen 1980; Atalik &
Utku 1976), closed form for n = 1 under Gaussian closure.

In the paper's convention (Eq. 4, beta < 0 hardening), for n = 1,

    z' = (1/u_y) [A Delta' - beta Delta' |z| - gamma |Delta'| z],

is replaced by z' = c_eq Delta' + k_eq z with the Gaussian expectations of the
partial derivatives (Atalik & Utku):

    c_eq = (1/u_y) [A - sqrt(2/pi) (gamma E[Delta' z] / sigma_Delta' + beta sigma_z)],
    k_eq = -(1/u_y) sqrt(2/pi) (gamma sigma_Delta' + beta E[Delta' z] / sigma_z).

(Wen's own symbols swap the names: his beta is the paper's gamma.)
"""

from __future__ import annotations

import jax.numpy as jnp


__all__ = ["bouc_wen_equivalent"]

_SQRT_2_PI = (2 / jnp.pi) ** 0.5
_TINY = 1e-300


def bouc_wen_equivalent(s_dd, s_z, e_dz, u_y, A, beta, gamma):
    """The equivalent-linear coefficients of the n = 1 Bouc-Wen law.

    **Arguments:**

    - `s_dd`: the RMS of Delta_h' (m/s); `s_z`: the RMS of z; `e_dz`: E[Delta_h' z]
      (m/s).
    - `u_y`, `A`, `beta`, `gamma`: the Bouc-Wen parameters (paper's convention).

    **Returns:** `(c_eq, k_eq)` of z' = c_eq Delta_h' + k_eq z, in 1/m and 1/s.
    """
    s_dd = jnp.maximum(s_dd, _TINY)
    s_z = jnp.maximum(s_z, _TINY)
    c_eq = (A - _SQRT_2_PI * (gamma * e_dz / s_dd + beta * s_z)) / u_y
    k_eq = -_SQRT_2_PI * (gamma * s_dd + beta * e_dz / s_z) / u_y
    return c_eq, k_eq
