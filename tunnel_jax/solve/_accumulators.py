"""Running accumulators of the one kernel: what a run keeps of its outputs.

An accumulator sees the outputs (the dict of `Dynamics.outputs`, with the state
tuple under `"y"`) at t = 0 and at the end of every interval, and keeps a small
state in the kernel's carry; nothing is stored per step. `Samples` keeps every
sample (a time history from the fixed-step kernel). Several accumulators can be
given as a tuple.
"""

from __future__ import annotations

import abc
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from ..model._params import as_float


__all__ = [
    "AbstractAccumulator",
    "PeakTime",
    "RunningMax",
    "Samples",
    "SmoothMax",
    "Windowed",
]

_TINY = 1e-30


class AbstractAccumulator(eqx.Module):
    """What a run keeps of its outputs."""

    @abc.abstractmethod
    def init(self, out: dict[str, Array], t) -> Any:
        """The state from the outputs at the first instant (time t, s)."""

    @abc.abstractmethod
    def update(self, state, out: dict[str, Array], i, t) -> Any:
        """The state after sample i (time t), given its outputs."""

    @abc.abstractmethod
    def finish(self, state) -> Any:
        """The result from the final state."""


class RunningMax(AbstractAccumulator):
    """The peak |output| of each of `keys`: the true running maximum (a NaN
    propagates, so a blow-up cannot hide)."""

    keys: tuple[str, ...] = eqx.field(static=True)

    def init(self, out, t):
        return {k: jnp.abs(out[k]) for k in self.keys}

    def update(self, state, out, i, t):
        return {k: jnp.maximum(state[k], jnp.abs(out[k])) for k in self.keys}

    def finish(self, state):
        return state


class SmoothMax(AbstractAccumulator):
    """A smooth peak of |output|: the p-norm over the samples, (sum |x_i|^p)^(1/p).

    It is never below the true peak and at most n^(1/p) above it (n samples); it is
    differentiable where the running max has kinks. The state is kept scaled by its
    gradient-free running max, so large p cannot overflow.

    **Arguments:**

    - `keys`: the outputs.
    - `p`: the exponent (>= 1; may be traced).
    """

    keys: tuple[str, ...] = eqx.field(static=True)
    p: Float[Array, ""] = eqx.field(converter=as_float)

    def init(self, out, t):
        def one(x):
            x = jnp.abs(x)
            m = jax.lax.stop_gradient(jnp.maximum(x, _TINY))
            return m, (x / m) ** self.p

        return {k: one(out[k]) for k in self.keys}

    def update(self, state, out, i, t):
        def one(acc, x):
            m, s = acc
            x = jnp.abs(x)
            m_new = jax.lax.stop_gradient(jnp.maximum(m, x))
            return m_new, s * (m / m_new) ** self.p + (x / m_new) ** self.p

        return {k: one(state[k], out[k]) for k in self.keys}

    def finish(self, state):
        # d/dm of m s^(1/p) is exactly zero, so stopping its gradient is exact.
        return {k: m * s ** (1.0 / self.p) for k, (m, s) in state.items()}


class PeakTime(AbstractAccumulator):
    """The peak |output| of each of `keys` and the time at which it occurs (the
    first time, s). `finish` gives `{key: (peak, time)}`."""

    keys: tuple[str, ...] = eqx.field(static=True)

    def init(self, out, t):
        t = jnp.asarray(t, dtype=float)
        return {k: (jnp.abs(out[k]), t + 0.0 * out[k]) for k in self.keys}

    def update(self, state, out, i, t):
        def one(acc, x):
            m, tm = acc
            x = jnp.abs(x)
            later = ~(x <= m)  # True also for a NaN, so it propagates
            return jnp.where(later, x, m), jnp.where(later, t, tm)

        return {k: one(state[k], out[k]) for k in self.keys}

    def finish(self, state):
        return state


class Windowed(AbstractAccumulator):
    """`inner` restricted to the samples i with start <= i <= stop (the samples are
    numbered 0 at the start of the run, i after the i-th interval). Outside the
    window the state is left as it is; before it starts it holds the inner
    accumulator's state of zero outputs.

    **Arguments:**

    - `inner`: the accumulator.
    - `start`, `stop`: the first and last sample of the window (may be traced).
    """

    inner: AbstractAccumulator
    start: Int[ArrayLike, ""]
    stop: Int[ArrayLike, ""]

    def init(self, out, t):
        zero = jax.tree.map(jnp.zeros_like, out)
        first = self.inner.init(out, t)
        return jax.tree.map(
            lambda a, b: jnp.where(self.start <= 0, a, b),
            first,
            self.inner.init(zero, t),
        )

    def update(self, state, out, i, t):
        new = self.inner.update(state, out, i, t)
        inside = (i >= self.start) & (i <= self.stop)
        return jax.tree.map(lambda a, b: jnp.where(inside, a, b), new, state)

    def finish(self, state):
        return self.inner.finish(state)


class Samples(AbstractAccumulator):
    """Every output, and the state, at every sample: a time history.

    The buffers (`n` values of each output and of each state component) live in
    the kernel's carry and are written in place, one sample per interval
    (`lax.dynamic_update_index_in_dim`: no scatter). `finish` gives the dict of
    outputs, each of shape (n,), with the state tuple under `"y"`.

    **Arguments:**

    - `n`: the number of samples kept: the run's intervals + 1.
    """

    n: int = eqx.field(static=True)

    def init(self, out, t):
        def buffer(x):
            b = jnp.zeros((self.n,) + jnp.shape(x), jnp.result_type(x))
            return jax.lax.dynamic_update_index_in_dim(b, x, 0, 0)

        return jax.tree.map(buffer, out)

    def update(self, state, out, i, t):
        return jax.tree.map(
            lambda b, x: jax.lax.dynamic_update_index_in_dim(b, x, i, 0), state, out
        )

    def finish(self, state):
        return state
