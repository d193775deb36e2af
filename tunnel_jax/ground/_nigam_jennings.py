"""The exact one-step matrices of the Nigam & Jennings (1969) recurrence for a
linear SDOF oscillator under piecewise-linear ground acceleration: the closed
form, its cancellation-free Taylor series for small omega dt, and the sub-step
matrices used for peaks between samples. The recurrence itself and the spectra
are in `_spectrum`.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..model._params import as_float


# Below this omega*dt the closed-form B entries lose digits to cancellation (their
# relative rounding error grows like eps / (omega dt)^3: ~1e-13 at 0.2, ~1e-7 at
# 1e-3); the same coefficients are then summed from their Taylor series instead
# (see `_series_coefficients`), exact to a few ulp there.
_SERIES_BELOW = 1.0
# Terms of the phi_2 series. In the scaled variables (u, v / omega) the norm of
# X = M dt is at most omega dt (1 + 2 zeta) < 3, so the truncation error is below
# 3^30 / 32! ~ 1e-21.
_SERIES_TERMS = 30
# 1 / (j + 2)! for j = 0 .. _SERIES_TERMS - 1.
_INV_FACT = np.array([1.0 / math.factorial(j + 2) for j in range(_SERIES_TERMS)])


def _closed_form_coefficients(omega, zeta, dt):
    """Nigam & Jennings (1969) A and B in closed form (0 <= zeta < 1)."""
    sq = jnp.sqrt(1.0 - zeta**2)
    wd = omega * sq
    e = jnp.exp(-zeta * omega * dt)
    s = jnp.sin(wd * dt)
    c = jnp.cos(wd * dt)
    r = zeta / sq

    a11 = e * (c + r * s)
    a12 = e * s / wd
    a21 = -e * omega * s / sq
    a22 = e * (c - r * s)

    w2dt = omega**2 * dt
    k1 = (2.0 * zeta**2 - 1.0) / w2dt  # (2 zeta^2 - 1) / (omega^2 dt)
    k2 = 2.0 * zeta / (omega * w2dt)  # 2 zeta / (omega^3 dt)
    k3 = zeta / omega
    k4 = 1.0 / omega**2
    # d/dt of the (c, s) combinations that appear in the b1j entries.
    dsin = c - r * s  # (d/dt)[e s / wd] / e
    dcos = wd * s + zeta * omega * c  # -(d/dt)[e c] / e

    b11 = e * ((k1 + k3) * s / wd + (k2 + k4) * c) - k2
    b12 = -e * (k1 * s / wd + k2 * c) - k4 + k2
    b21 = e * ((k1 + k3) * dsin - (k2 + k4) * dcos) + 1.0 / w2dt
    b22 = -e * (k1 * dsin - k2 * dcos) - 1.0 / w2dt

    A = jnp.array([[a11, a12], [a21, a22]])
    B = jnp.array([[b11, b12], [b21, b22]])
    return A, B


def _series_coefficients(omega, zeta, dt):
    """The same A and B from the phi-function series, free of cancellation.

    With X = M dt, M = [[0, 1], [-omega^2, -2 zeta omega]] and
    phi_k(X) = sum_j X^j / (j + k)!:

        A = phi_0(X),  B[:, 0] = -dt (phi_1 - phi_2)(X)[:, 1],
        B[:, 1] = -dt phi_2(X)[:, 1].
    """
    eye = jnp.eye(2)
    X = dt * jnp.array([[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]])

    # Horner's scheme for sum_{j < _SERIES_TERMS} X^j / (j + 2)! (a scan, which
    # compiles much faster than the unrolled loop).
    def horner(p, c):
        return c * eye + X @ p, None

    phi2, _ = jax.lax.scan(horner, _INV_FACT[-1] * eye, _INV_FACT[-2::-1])
    phi1 = eye + X @ phi2
    A = eye + X @ phi1
    B = -dt * jnp.stack([(phi1 - phi2)[:, 1], phi2[:, 1]], axis=1)
    return A, B


def nigam_jennings_coefficients(
    omega: Float[ArrayLike, ""], zeta: Float[ArrayLike, ""], dt: Float[ArrayLike, ""]
) -> tuple[Float[Array, "2 2"], Float[Array, "2 2"]]:
    """The exact one-step matrices of the piecewise-linear SDOF recurrence.

    The closed form of Nigam & Jennings (1969) is used for omega dt >= 1 and the
    (identical, but cancellation-free) Taylor series of the same operator below.

    **Arguments:**

    - `omega`: natural circular frequency 2 pi / T (rad/s), > 0.
    - `zeta`: damping ratio, 0 <= zeta < 1.
    - `dt`: sample interval (s), > 0.

    **Returns:**

    `(A, B)`, each of shape (2, 2), such that
    `[u_{i+1}, v_{i+1}] = A @ [u_i, v_i] + B @ [a_i, a_{i+1}]`.
    """
    return _coefficients(as_float(omega), as_float(zeta), as_float(dt))


@jax.jit
def _coefficients(omega, zeta, dt):
    small = omega * dt < _SERIES_BELOW
    # Feed each branch only values where it is used (keeps both finite and their
    # gradients clean under `jnp.where`).
    A_c, B_c = _closed_form_coefficients(
        jnp.where(small, _SERIES_BELOW / dt, omega), zeta, dt
    )
    A_s, B_s = _series_coefficients(jnp.where(small, omega, 0.0), zeta, dt)
    return jnp.where(small, A_s, A_c), jnp.where(small, B_s, B_c)


def _substep_coefficients(omega, zeta, dt, K: int):
    """A(j h), B(j h) M_j for j = 1 .. K, h = dt / K (shapes (K, 2, 2)).

    For input linear from a_i to a_{i+1} over the step, the state at t_i + j h is
    A(j h) x_i + B(j h) [a_i, a(t_i + j h)] with a(t_i + j h) = (1 - f) a_i + f a_{i+1},
    f = j / K, i.e. B(j h) M_j [a_i, a_{i+1}] with M_j = [[1, 0], [1 - f, f]].
    """
    f = jnp.arange(1, K + 1, dtype=jnp.result_type(dt, float)) / K
    A, B = jax.vmap(_coefficients, in_axes=(None, None, 0))(omega, zeta, f * dt)
    one, zero = jnp.ones_like(f), jnp.zeros_like(f)
    M = jnp.stack(
        [jnp.stack([one, zero], axis=-1), jnp.stack([1.0 - f, f], axis=-1)], axis=1
    )
    return A, B @ M
