"""The continuous Lyapunov equation A P + P A^T + Q = 0, dense, in float64.

The solve diagonalises A once (A = V diag(lambda) V^-1, a Bartels-Stewart solve
whose Schur form is diagonal): P = V X V^H with X_ij = -(V^-1 Q V^-H)_ij /
(lambda_i + conj(lambda_j)). Its derivative is another Lyapunov equation with the
same A (`jax.custom_jvp`): dP solves A dP + dP A^T + (dA P + P dA^T + dQ) = 0, so
gradients never differentiate through the eigenvectors. `lyapunov_kron` is the
vectorised (Kronecker) solve, for small systems and as a check.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


__all__ = ["lyapunov", "lyapunov_kron"]

_NEUTRAL = 1e-11


def _solve(A, Q):
    # LAPACK's eigensolver may not return on non-finite input: solve a harmless
    # matrix instead and return NaN.
    bad = ~jnp.all(jnp.isfinite(A))
    A = jnp.where(bad, -jnp.eye(A.shape[0], dtype=A.dtype), A)
    lam, V = jnp.linalg.eig(A)
    Vinv = jnp.linalg.inv(V)
    Qt = Vinv @ Q.astype(V.dtype) @ Vinv.conj().T
    den = lam[:, None] + lam.conj()[None, :]
    # A neutral mode (lambda = 0: the drift of an HMDI link without elastic
    # stiffness, psi = 0) has no stationary variance: its part is left out, so the
    # other states' covariance stays finite (see `stochastic_response`).
    neutral = jnp.abs(den) <= _NEUTRAL * jnp.max(jnp.abs(lam))
    X = jnp.where(neutral, 0.0, -Qt / jnp.where(neutral, 1.0, den))
    P = (V @ X @ V.conj().T).real
    return 0.5 * (P + P.T), bad


def _primal(A, Q):
    P, bad = _solve(A, Q)
    return jnp.where(bad, jnp.nan, P)


@jax.custom_jvp
def lyapunov(A: Float[Array, "n n"], Q: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """The solution P of A P + P A^T + Q = 0 (A stable, Q symmetric).

    **Arguments:**

    - `A`: a real (n, n) matrix whose eigenvalues have negative real parts.
    - `Q`: a real symmetric (n, n) matrix.

    **Returns:** the symmetric P (n, n); the part of a neutral mode (an eigenvalue
    |lambda| <= 1e-11 max |lambda|) is left out. Differentiable (forward and reverse), jit-
    and vmap-able; the derivative is a second Lyapunov solve with the same A.
    """
    return _primal(A, Q)


@lyapunov.defjvp
def _lyapunov_jvp(primals, tangents):
    A, Q = primals
    dA, dQ = tangents
    P = _primal(A, Q)
    dA = jnp.zeros_like(A) if type(dA) is jax.custom_derivatives.SymbolicZero else dA
    rhs = dA @ P + P @ dA.T + dQ
    return P, _solve(A, rhs)[0]  # linear in rhs (transposable)


def lyapunov_kron(A: Float[Array, "n n"], Q: Float[Array, "n n"]) -> Array:
    """The same solution by the vectorised equation (I (x) A + A (x) I) vec P =
    -vec Q (n^2 unknowns; for small n and for checks).

    **Arguments:** `A`, `Q` as for `lyapunov`.

    **Returns:** P (n, n).
    """
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    L = jnp.kron(eye, A) + jnp.kron(A, eye)
    P = jnp.linalg.solve(L, -Q.reshape(-1)).reshape(n, n)
    return 0.5 * (P + P.T)
