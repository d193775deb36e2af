"""The one fixed-step integration kernel.

`integrate(model, forcing, accumulator)` steps the model's vector field over the
forcing's grid of intervals (each split into `substeps` steps of `FsalRK4`), calls
the accumulator at t = 0 and at the end of every interval, and returns what it
kept, the final state and a failed flag. Nothing is stored per step, so it is the
path that `jax.vmap` takes over large batches; it is pure, jit-able and
differentiable (forward mode, and reverse mode where the step count is static).

Every fixed-step study calls it: `peaks` (running maxima under a record), the
tuner's smooth peaks (`SmoothMax`), the harmonic steady state and the frequency
response (`HarmonicForcing` with `Windowed` maxima), IDA (a scaled
`SampledForcing`).
"""

from __future__ import annotations

from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Int

from ..systems._model import Model
from ._accumulators import AbstractAccumulator
from ._forcing import AbstractForcing
from ._solvers import FsalRK4


__all__ = ["BLOCK", "Integration", "all_finite", "integrate"]

#: Intervals per block of the kernel's loop (`integrate(block=...)`): a point that
#: has finished is frozen once per block, not once per interval.
BLOCK = 64


class Integration(eqx.Module):
    """The result of `integrate`.

    **Fields:** `result`, what the accumulator(s) kept (their `finish`); `y`, the
    final state tuple; `failed`, True where the run produced non-finite numbers.
    """

    result: Any
    y: tuple
    failed: Bool[Array, ""]


def _is_acc(x) -> bool:
    return isinstance(x, AbstractAccumulator)


def all_finite(tree) -> Bool[Array, ""]:
    """Whether every leaf of `tree` is finite everywhere (True for no leaves)."""
    leaves = [jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(tree)]
    return jnp.all(jnp.stack(leaves)) if leaves else jnp.asarray(True)


def compute_dtype(*trees):
    """The floating dtype a computation on `trees` runs in: JAX's promotion of
    their floating leaves (a float32 `Structure`, `Design` and `Record` give
    float32; one float64 leaf, float64; Python floats are weak and follow)."""
    leaves = [
        x
        for x in jax.tree.leaves(trees)
        if jnp.issubdtype(jnp.result_type(x), jnp.floating)
    ]
    return jnp.result_type(*leaves) if leaves else jnp.result_type(float)


def _blocked(body, carry, n_steps, block: int):
    """`fori_loop(0, n_steps, body, carry)` as n_steps // block blocks of `block`
    steps, then the remainder, each of its block - 1 steps masked by k < rest."""
    n_blocks, rest = n_steps // block, n_steps % block

    def one_block(b, c):
        return jax.lax.fori_loop(0, block, lambda j, cc: body(b * block + j, cc), c)

    carry = jax.lax.fori_loop(0, n_blocks, one_block, carry)
    start = n_blocks * block

    def tail(j, c):
        new = body(start + j, c)
        return jax.tree.map(lambda a, b: jnp.where(j < rest, a, b), new, c)

    return jax.lax.fori_loop(0, block - 1, tail, carry)


def integrate(
    model: Model,
    forcing: AbstractForcing,
    accumulator: AbstractAccumulator | tuple | None = None,
    *,
    y0: tuple | None = None,
    n_steps=None,
    first=0,
    substeps: int | Int[ArrayLike, ""] = 1,
    block: int = 1,
) -> Integration:
    """Integrate one configuration over the forcing's intervals.

    **Arguments:**

    - `model`: the `Model` (structure, design, system).
    - `forcing`: an `AbstractForcing` (a sampled record or a harmonic input).
    - `accumulator`: an `AbstractAccumulator`, a tuple of them, or None.
    - `y0`: the initial state; default the static equilibrium at rest.
    - `n_steps`: how many intervals; default `forcing.n_intervals`. A Python int
      gives a `lax.scan` (reverse-mode differentiable); a traced one a while loop.
    - `first`: the index of the first interval (to continue a run).
    - `substeps`: solver steps per interval, >= 1: a Python int (unrolled, the
      fast path of a single record) or an integer array (traced: an inner loop of
      that many steps, e.g. a different count per record of a stacked suite; under
      `vmap` the points of a chunk then step until their largest count is done,
      each frozen after its own).
    - `block`: with a traced `n_steps`, run the intervals in blocks of `block`
      (static) and the last `n_steps % block` one by one, masked. Under `vmap`
      with a different `n_steps` per point, a finished point is then frozen once
      per block instead of once per interval (the same steps, the same result).

    **Returns:** an `Integration`.
    """
    dyn = model.prepare()
    nd = model.n_dof
    solver = FsalRK4()
    h = forcing.dt / substeps
    y0 = model.equilibrium() if y0 is None else tuple(y0)
    # the state in the inputs' precision, so the loop's carry keeps its dtype
    dtype = compute_dtype(model.structure, model.design, forcing)
    y0 = jax.tree.map(lambda a: jnp.asarray(a, dtype), y0)
    n_steps = forcing.n_intervals if n_steps is None else n_steps
    accs = () if accumulator is None else accumulator

    def vf(t, y, args):
        return dyn.rates(y, forcing.at(args, t))[0]

    term = diffrax.ODETerm(vf)

    def outputs(y, dy, ag):
        # dy = (q', q'', z') at the sample, carried by FsalRK4: no extra evaluation.
        # The state rides along under "y" (what an accumulator does not read, XLA
        # drops).
        return {**dyn.outputs(y, dy[nd : 2 * nd], ag), "y": y}

    args0 = forcing.interval(first)
    dy0 = solver.init(term, 0.0, h, y0, args0)
    out0 = outputs(y0, dy0, forcing.at(args0, 0.0))
    t0 = first * forcing.dt
    state0 = jax.tree.map(lambda a: a.init(out0, t0), accs, is_leaf=_is_acc)

    def body(k, carry):
        y, dy, state = carry
        i = first + k
        args = forcing.interval(i)
        if isinstance(substeps, int):
            for j in range(substeps):
                y, dy = solver.advance(vf, j * h, (j + 1) * h, y, args, dy)
        else:

            def substep(j, c):
                yj, dyj = c
                return solver.advance(vf, j * h, (j + 1) * h, yj, args, dyj)

            y, dy = jax.lax.fori_loop(0, substeps, substep, (y, dy))
        out = outputs(y, dy, forcing.end(args))
        t = (i + 1) * forcing.dt
        state = jax.tree.map(
            lambda a, s: a.update(s, out, i + 1, t), accs, state, is_leaf=_is_acc
        )
        return y, dy, state

    carry = (y0, dy0, state0)
    if block > 1 and not isinstance(n_steps, int):
        carry = _blocked(body, carry, n_steps, block)
    else:
        carry = jax.lax.fori_loop(0, n_steps, body, carry)
    y, _, state = carry
    result = jax.tree.map(lambda a, s: a.finish(s), accs, state, is_leaf=_is_acc)
    failed = ~(all_finite(result) & all_finite(y))
    return Integration(None if accumulator is None else result, y, failed)
