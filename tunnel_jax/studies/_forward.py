"""Forward-mode gradients behind a `jax.custom_jvp`: the whole Jacobian by k
tangents in one scan, so that reverse-mode callers (grad, optimisers) store
nothing per time step (see `_objective`'s notes on the differentiation mode)."""

from __future__ import annotations

import jax


__all__ = ["forward_mode"]


def _value_and_jacfwd(fn):
    """theta -> (fn(theta), d fn / d theta) by forward mode: one scan carrying the
    k tangents next to the primal (the primal is not batched)."""

    def wrapped(theta):
        def both(t):
            v = fn(t)
            return v, v

        jac, value = jax.jacfwd(both, has_aux=True)(theta)
        return value, jac

    return wrapped


def forward_mode(fn):
    """`fn` with a custom JVP rule that computes the full gradient by forward mode.

    Any transformation (grad, jacfwd, jvp, linearize, vmap) then sees a JVP of the
    form `jac @ dtheta` whose residual is just `jac`: nothing is stored per time
    step, and reverse mode costs k forward tangents.
    """

    @jax.custom_jvp
    def f(theta):
        return fn(theta)

    @f.defjvp
    def f_jvp(primals, tangents):
        (theta,), (dtheta,) = primals, tangents
        value, jac = _value_and_jacfwd(fn)(theta)
        return value, jac @ dtheta

    return f
