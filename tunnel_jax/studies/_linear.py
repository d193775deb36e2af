"""Exact steady-state transfer functions of the linear(ised) systems.

From the dense matrices of `Model.matrices()`: the complex amplitudes
Q = (K - Omega^2 M + i Omega C)^-1 (-r a) of every DOF under xdd_G = a e^{i Omega t},
and of the outputs through the system's `displacement_outputs`. For the HMDI the
hysteretic part of the link is replaced by its initial tangent k_h (1 - psi) A
(z ~ A Delta_h / u_y); with psi = 1 (the TMD) the system is exactly linear.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Complex, Float

from ..systems._model import Model


__all__ = [
    "isolated_resonance",
    "linear_amplitudes",
    "linear_matrices",
    "slowest_decay",
    "transfer",
]


def linear_matrices(model: Model) -> dict[str, Array]:
    """M, C, K, r of the linear(ised) system (the hysteretic part of the HMDI by its
    initial tangent): `Model.linear_matrices`."""
    return model.linear_matrices()


def transfer(
    model: Model, omegas: Float[ArrayLike, " n"], a: Float[ArrayLike, ""] = 1.0
) -> dict[str, Complex[Array, " n"]]:
    """Complex steady-state amplitudes of the outputs under a e^{i Omega t}.

    **Arguments:**

    - `model`: the `Model` (jit- and grad-able in its parameters).
    - `omegas`: circular frequencies (rad/s).
    - `a`: the amplitude of the ground acceleration (m/s^2).

    **Returns:** a dict over `omegas` of `a_c` (absolute) and the displacement
    outputs of the system (`u_c`, and where they apply `u2`, `stroke`, `u_h`).
    """
    m = linear_matrices(model)
    M, C, K, r = m["M"], m["C"], m["K"], m["r"]
    rows = {
        k: jnp.asarray(v, dtype=M.dtype)
        for k, v in model.system.displacement_outputs(model.structure).items()
    }

    def one(W):
        A = K - W**2 * M + 1j * W * C
        Q = jnp.linalg.solve(A, -(r * a).astype(A.dtype))
        out = {k: row @ Q for k, row in rows.items()}
        out["a_c"] = -(W**2) * out["u_c"] + a
        return out

    return jax.vmap(one)(jnp.asarray(omegas, dtype=M.dtype))


@eqx.filter_jit
def _abs_a_c(model, omegas):
    return jnp.abs(transfer(model, omegas)["a_c"])


def slowest_decay(model: Model) -> float:
    """The smallest decay rate -Re(lambda) of the linear(ised) system (1/s)."""
    m = {k: np.asarray(v, dtype=float) for k, v in linear_matrices(model).items()}
    n = m["M"].shape[0]
    Minv = np.linalg.inv(m["M"])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ m["K"], -Minv @ m["C"]]])
    return float(np.min(-np.linalg.eigvals(A).real))


def isolated_resonance(structure, design) -> tuple[float, float]:
    """(Omega of the peak of |a_c / a| of the isolated-only frame, the undamped
    natural frequency of its isolation mode), rad/s."""
    model = Model(structure, design, "isolated")
    m = {k: np.asarray(v, dtype=float) for k, v in linear_matrices(model).items()}
    w_n = float(
        np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(m["M"], m["K"])).real))
    )
    f = lambda w: float(_abs_a_c(model, np.array([w]))[0])
    grid = np.linspace(0.3 * w_n, 1.7 * w_n, 281)
    vals = np.asarray(_abs_a_c(model, grid))
    i = int(np.clip(np.argmax(vals), 1, grid.size - 2))
    lo, hi = grid[i - 1], grid[i + 1]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(80):  # golden-section search for the maximum
        c1, c2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if f(c1) > f(c2):
            hi = c2
        else:
            lo = c1
    return 0.5 * (lo + hi), w_n


def linear_amplitudes(model, omegas, a: float = 0.981):
    """Exact steady-state amplitudes of a_c and u2 of a linear system under
    a sin(Omega t) (`tunnel_jax.transfer`).

    **Returns:** `(a_c, u2)` arrays over `omegas` (u2 is None where the system has
    no frame).
    """
    amps = transfer(model, np.asarray(omegas, dtype=float), a)
    u2 = amps.get("u2")
    return np.abs(np.asarray(amps["a_c"])), (
        None if u2 is None else np.abs(np.asarray(u2))
    )
