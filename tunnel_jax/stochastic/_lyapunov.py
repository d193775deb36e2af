"""The continuous Lyapunov equation A P + P A^T + Q = 0, dense, in float64.

The solve diagonalises A once (A = V diag(lambda) V^-1, V^-1 from the left
eigenvectors, see `eig_inverse`; a Bartels-Stewart solve whose Schur form is
diagonal): P = V X V^H with X_ij = -(V^-1 Q V^-H)_ij /
(lambda_i + conj(lambda_j)). Its derivative is another Lyapunov equation with the
same A (`jax.custom_jvp`): dP solves A dP + dP A^T + (dA P + P dA^T + dQ) = 0, so
gradients never differentiate through the eigenvectors. `lyapunov_kron` is the
vectorised (Kronecker) solve, for small systems and as a check.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float


__all__ = ["eig_inverse", "lyapunov", "lyapunov_kron"]

_NEUTRAL = 1e-11


@jax.custom_batching.custom_vmap
def _eig(A):
    return tuple(
        jax.lax.linalg.eig(
            A, compute_left_eigenvectors=True, compute_right_eigenvectors=True
        )
    )


@_eig.def_vmap
def _eig_vmap(axis_size, in_batched, A):
    # One LAPACK call per matrix (a loop), never a batched one: see `eig_inverse`.
    (batched,) = in_batched
    if not batched:
        return _eig(A), (False, False, False)
    return jax.lax.map(_eig, A), (True, True, True)


def eig_inverse(A):
    """(lambda, V, V^-1) of A = V diag(lambda) V^-1, V^-1 from the left
    eigenvectors (u_i^H A = lambda_i u_i^H, so V^-1 = diag(1 / u_i^H v_i) U^H).

    No matrix inverse, and no batched LAPACK call: under `vmap` jaxlib's LAPACK
    kernels (the triangular solve `lapack_ztrsm_ffi` behind `jnp.linalg.inv`, the
    eigensolver `geev`) split the batch over XLA:CPU's intra-op thread pool and
    block until it is done (`ParallelBatchMap`). Called where every pool thread
    is already busy (the fixed point's `while_loop` under `shard_map` on two host
    devices, or a vmapped Newton solve on two cores) each waits for subtasks
    that no thread is free to run: a deadlock (gdb: both pool threads in
    `BlockingCounter::Wait` under `TriMatrixEquationSolver` or
    `EigenvalueDecomposition`, all others idle). So the eigensolver runs one
    matrix per call (`custom_vmap` into a `lax.map`) and V^-1 comes from the left
    eigenvectors.

    **Arguments:** `A` (n, n), real, diagonalisable.

    **Returns:** `(lambda, V, Vinv)`, complex.
    """
    lam, U, V = _eig(A)
    Uh = U.conj().T
    d = jnp.sum(Uh * V.T, axis=1)  # u_i^H v_i
    return lam, V, Uh / d[:, None]


def _decompose(A):
    # LAPACK's eigensolver may not return on non-finite input: decompose a
    # harmless matrix instead and return NaN.
    bad = ~jnp.all(jnp.isfinite(A))
    A = jnp.where(bad, -jnp.eye(A.shape[0], dtype=A.dtype), A)
    lam, V, Vinv = eig_inverse(A)
    den = lam[:, None] + lam.conj()[None, :]
    # A neutral mode (lambda = 0: the drift of an HMDI link without elastic
    # stiffness, psi = 0) has no stationary variance: its part is left out, so the
    # other states' covariance stays finite (see `stochastic_response`).
    neutral = jnp.abs(den) <= _NEUTRAL * jnp.max(jnp.abs(lam))
    return V, Vinv, jnp.where(neutral, 0.0, -1.0 / jnp.where(neutral, 1.0, den)), bad


def _apply(dec, Q):
    """P of A P + P A^T + Q = 0 from A's decomposition (linear in Q)."""
    V, Vinv, g, _ = dec
    X = g * (Vinv @ Q.astype(V.dtype) @ Vinv.conj().T)
    P = (V @ X @ V.conj().T).real
    return 0.5 * (P + P.T)


def _solve(A, Q):
    dec = _decompose(A)
    return _apply(dec, Q), dec[3]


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
    dec = _decompose(A)  # one eigen-decomposition for the primal and tangents
    P = jnp.where(dec[3], jnp.nan, _apply(dec, Q))
    dA = jnp.zeros_like(A) if type(dA) is jax.custom_derivatives.SymbolicZero else dA
    rhs = dA @ P + P @ dA.T + dQ
    return P, _apply(dec, rhs)  # linear in rhs (transposable)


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
