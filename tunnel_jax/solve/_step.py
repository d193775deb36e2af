"""The step the model can take: RK4 substeps per record from its dt and the model's
spectrum, in one place for every study.

Classical RK4 on y' = lambda y is stable while h lambda lies in its stability
region; the smallest |h lambda| on that region's boundary in the closed left
half-plane is `RK4_RADIUS` = 2.6155 (2.61559 at arg(h lambda) = 122.5 deg; 2.8284 on the
imaginary axis, 2.7853 on the negative real axis). The largest |lambda| of the
linearised first-order system (the hysteretic link by its initial tangent, as
`studies.linear_matrices`) is bounded from the symmetric pencils (K, M) and
(C, M): for an eigenpair of M q'' + C q' + K q = 0 with eigenvector x,
lambda^2 m + lambda c + k = 0 with m = x*Mx, c = x*Cx, k = x*Kx, so with M > 0,
C >= 0, K >= 0 a complex lambda has |lambda|^2 = k/m <= max eig(K, M) and a real
one lies in [-c/m, 0], |lambda| <= max eig(C, M):

    |lambda| <= B = max(sqrt(max eig(K, M)), max eig(C, M)),

(otherwise B = p/2 + sqrt(p^2/4 + q) with p, q the largest |eig(C, M)|,
|eig(K, M)|). For Table 1 the bound equals the soil mode's |lambda| to 1e-12
(200.67 rad/s for the isolated systems, 201.82 for the non-isolated tunnel).

`substeps="auto"` takes, per record, the smallest k >= 1 with (dt / k) B <=
`system.step_ratio`: `STABLE_RATIO` = 0.9 RK4_RADIUS = 2.354 for the isolated
systems, whose outputs the isolators filter from the soil mode (the peaks of the
HMDI and isolated frame within 1.3e-5 of the adaptive solve at h B = 2.5,
tests/test_step.py), and `ACCURATE_RATIO` = 0.8 for the non-isolated tunnel, whose
a_c is the soil mode itself (within 1e-4 at h B = 0.67, 3.3e-4 at 1.0, 9e-4
at 2.0). An explicit
integer is refused when (dt / k) B > RK4_RADIUS (unstable). The Bouc-Wen rate's own
eigenvalue, -(|dDelta_h/dt| / u_y)(beta +- gamma) n |z|^(n-1), depends on the response
and is not in the bound; at the paper's parameters it stays far below the soil mode.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..model._params import Design, ParameterError, Structure


__all__ = [
    "ACCURATE_RATIO",
    "RK4_RADIUS",
    "STABLE_RATIO",
    "check_substeps",
    "record_substeps",
    "spectral_bound",
    "spectral_bound_traced",
    "stable_substeps",
    "step_ratio",
]

#: The smallest |h lambda| on the boundary of classical RK4's stability region in
#: the closed left half-plane (computed in tests/test_step.py).
RK4_RADIUS = 2.6155
#: h B of `substeps="auto"` where the soil mode is filtered from the outputs.
STABLE_RATIO = 0.9 * RK4_RADIUS
#: h B of `substeps="auto"` where an output is the soil mode itself ("fixed").
ACCURATE_RATIO = 0.8
#: Designs per eigen-solve call (bounds the memory of a large grid's bound).
_BOUND_CHUNK = 65536


@jax.custom_batching.custom_vmap
def _pencil_bound(M, C, K) -> Float[Array, ""]:
    """B of one (M, C, K) in JAX (traceable): see the module docstring.

    Under `vmap` it runs one configuration at a time (a `lax.map`), never a batched
    LAPACK call: jaxlib's batched kernels (Cholesky, triangular solve, eigh) split
    the batch over XLA:CPU's intra-op thread pool and block until it is done, and
    inside a computation that already holds every pool thread (the user's
    `shard_map` over two host devices, 5101 points each) each waits for subtasks
    no thread is free to run: the process hung (tests/test_step.py). Not
    differentiable: callers pass values under `stop_gradient` (B picks an integer
    step count)."""
    return _pencil_bound_one(M, C, K)


@_pencil_bound.def_vmap
def _pencil_bound_vmap(axis_size, in_batched, M, C, K):
    args = tuple(
        x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x))
        for x, b in zip((M, C, K), in_batched, strict=True)
    )
    spec = _batch_spec(args)
    if spec is not None:  # a sharded batch: lax.map needs it replicated
        args = tuple(_reshard(x, None) for x in args)
    out = jax.lax.map(lambda a: _pencil_bound(*a), args)
    return (out if spec is None else _reshard(out, spec)), True


def _batch_spec(args):
    """The mesh axis that shards the batch (leading) axis of `args` under explicit
    sharding (inputs placed with a `NamedSharding` under `jit(vmap)`), or None."""
    for x in args:
        sharding = getattr(jax.typeof(x), "sharding", None)
        spec = getattr(sharding, "spec", None)
        if spec is not None and len(spec) and spec[0] is not None:
            return spec[0]
    return None


def _reshard(x, axis):
    """`x` with its leading axis sharded over mesh axis `axis` (None: replicated),
    the other axes replicated (issue #22: lax.map refuses a sharded leading axis)."""
    mesh = jax.typeof(x).sharding.mesh
    spec = jax.sharding.PartitionSpec(axis, *([None] * (jnp.ndim(x) - 1)))
    return jax.sharding.reshard(x, jax.sharding.NamedSharding(mesh, spec))


def _pencil_bound_one(M, C, K) -> Float[Array, ""]:
    L = jnp.linalg.cholesky(M)

    def reduced(A):
        X = jax.scipy.linalg.solve_triangular(L, A, lower=True)
        X = jax.scipy.linalg.solve_triangular(L, X.T, lower=True)
        return 0.5 * (X + X.T)

    ek = jnp.linalg.eigvalsh(reduced(K))
    ec = jnp.linalg.eigvalsh(reduced(C))
    q, p = jnp.max(jnp.abs(ek)), jnp.max(jnp.abs(ec))
    definite = (jnp.min(ek) >= 0) & (jnp.min(ec) >= 0)
    general = 0.5 * p + jnp.sqrt(0.25 * p**2 + q)
    return jnp.where(definite, jnp.maximum(jnp.sqrt(q), p), general)


def _pencil_bound_np(M, C, K) -> np.ndarray:
    """B of a stack of (M, C, K) (..., n, n) in numpy (LAPACK on the stack: about
    4 us a design for the HMDI's 5 x 5 matrices, several times JAX's batched eigh
    on a CPU)."""
    L = np.linalg.cholesky(M)

    def reduced(A):
        X = np.linalg.solve(L, np.swapaxes(np.linalg.solve(L, A), -1, -2))
        return 0.5 * (X + np.swapaxes(X, -1, -2))

    ek, ec = np.linalg.eigvalsh(reduced(K)), np.linalg.eigvalsh(reduced(C))
    q, p = np.max(np.abs(ek), axis=-1), np.max(np.abs(ec), axis=-1)
    definite = (ek.min(axis=-1) >= 0) & (ec.min(axis=-1) >= 0)
    general = 0.5 * p + np.sqrt(0.25 * p**2 + q)
    return np.where(definite, np.maximum(np.sqrt(q), p), general)


def spectral_bound_traced(structure: Structure, design: Design, system) -> Array:
    """B (rad/s) of one configuration, as a JAX function (jit/vmap-able).

    **Arguments:** `structure`, `design` (scalar leaves, may be traced), `system`.

    **Returns:** a scalar: an upper bound on the largest |eigenvalue| of the
    linearised first-order system.
    """
    from ..systems._model import Model

    m = Model(structure, design, system).linear_matrices()
    M, C, K = (jax.lax.stop_gradient(m[k]) for k in ("M", "C", "K"))
    return _pencil_bound(M, C, K)


def spectral_bound(
    structure: Structure,
    design: Design,
    system,
    values: dict[str, np.ndarray] | None = None,
) -> float:
    """The largest B over a batch of configurations, computed on the host.

    **Arguments:**

    - `structure`, `design`: the parameters (scalar leaves).
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `values`: optional flat arrays of field values (the points of a study's
      grid, `{field: (n,)}`); B is the maximum over those points.

    **Returns:** B (rad/s), a Python float.
    """
    from ..systems._model import as_system

    system = as_system(system)
    with jax.ensure_compile_time_eval():  # concrete even inside the user's jit
        return _host_bound(structure, design, system, values)


def _host_bound(structure, design, system, values) -> float:
    # the bound is a host computation in float64, whatever the study's precision
    structure, design = jax.tree.map(
        lambda x: np.asarray(x, dtype=np.float64), (structure, design)
    )
    if not values:  # one configuration: one compiled program (cacheable), not
        # the ~100 small programs of op-by-op dispatch (0.8-1.0 s in a new process)
        M, C, K = (
            np.asarray(x, dtype=float) for x in _matrices_one(structure, design, system)
        )
        return float(_pencil_bound_np(M, C, K))
    names = tuple(values)
    flat = [np.asarray(values[k]).ravel() for k in names]
    n = flat[0].size
    best = -np.inf
    for start in range(0, n, _BOUND_CHUNK):
        chunk = [v[start : start + _BOUND_CHUNK] for v in flat]
        size = chunk[0].size
        pad = 1 << max(4, (size - 1).bit_length())  # few shapes, few compiles
        chunk = [np.concatenate([v, np.full(pad - size, v[-1])]) for v in chunk]
        M, C, K = (
            np.asarray(x)[:size]
            for x in _matrices_batch(structure, design, system, names, *chunk)
        )
        best = max(best, float(np.max(_pencil_bound_np(M, C, K))))
    return best


@functools.partial(jax.jit, static_argnums=2)
def _matrices_one(structure, design, system):
    """M, C, K (n, n) of the linearised system of one configuration."""
    from ..systems._model import Model

    m = Model(structure, design, system).linear_matrices()
    return m["M"], m["C"], m["K"]


@functools.partial(jax.jit, static_argnums=(2, 3))
def _matrices_batch(structure, design, system, names, *vals):
    """M, C, K (k, n, n) of the linearised system at k points."""
    from ..runner._axes import with_fields
    from ..systems._model import Model

    def one(*v):
        s, d = with_fields(structure, design, dict(zip(names, v, strict=True)))
        m = Model(s, d, system).linear_matrices()
        return m["M"], m["C"], m["K"]

    return jax.vmap(one)(*vals)


def step_ratio(system) -> float:
    """The h B that `substeps="auto"` allows for `system`: `STABLE_RATIO` where
    its outputs are filtered from the stiffest mode, else `ACCURATE_RATIO`."""
    from ..systems._model import as_system

    return (
        STABLE_RATIO if as_system(system).outputs_filter_stiff_mode else ACCURATE_RATIO
    )


def stable_substeps(dt: float, bound: float, ratio: float) -> int:
    """The smallest k >= 1 with (dt / k) bound <= ratio."""
    return max(1, math.ceil(float(dt) * float(bound) / float(ratio) - 1e-12))


def check_substeps(substeps) -> int | str:
    """`"auto"` or an integer >= 1."""
    if isinstance(substeps, str):
        if substeps == "auto":
            return "auto"
        raise ParameterError(
            f"substeps = {substeps!r} must be 'auto' or an integer >= 1."
        )
    if (
        isinstance(substeps, bool)
        or not isinstance(substeps, int | np.integer)
        or substeps < 1
    ):
        raise ParameterError(
            f"substeps = {substeps!r} must be 'auto' or an integer >= 1."
        )
    return int(substeps)


def record_substeps(
    substeps,
    dts: Sequence[float],
    names: Sequence[str],
    bound: float,
    system,
) -> np.ndarray:
    """Substeps per record: `"auto"` from each record's dt and the bound, or the
    explicit integer, refused (before anything is computed) where it is unstable.

    **Arguments:**

    - `substeps`: `"auto"` or an integer >= 1.
    - `dts`, `names`: the records' sample intervals (s) and names.
    - `bound`: B (rad/s) over the batch (`spectral_bound`).
    - `system`: the system (`step_ratio(system)` sets the auto count).

    **Returns:** an int array, one count per record.
    """
    substeps = check_substeps(substeps)
    ratio = step_ratio(system)
    dts = [float(d) for d in dts]
    if substeps == "auto":
        return np.array([stable_substeps(d, bound, ratio) for d in dts], dtype=np.int32)
    for d, name in zip(dts, names, strict=True):
        if d / substeps * bound > RK4_RADIUS:
            need = stable_substeps(d, bound, RK4_RADIUS)
            raise ParameterError(
                f"substeps = {substeps} is unstable for record {name!r} (dt = {d:g} "
                f"s): the model's largest |eigenvalue| is {bound:.4g} rad/s, so h "
                f"|lambda| = {d / substeps * bound:.3g} exceeds RK4's stability limit "
                f"{RK4_RADIUS}; the smallest stable value is substeps = {need} "
                "(or substeps='auto')."
            )
    return np.full(len(dts), substeps, dtype=np.int32)


def _is_traced(tree) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(tree))


def _concrete_stand_in(module, default):
    """`module` with every traced leaf replaced by the default's value."""
    names = [
        k
        for k in module.field_names()
        if isinstance(getattr(module, k), jax.core.Tracer)
    ]
    return (
        module.replace(**{k: getattr(default, k) for k in names}) if names else module
    )


def model_substeps(substeps, structure, design, system, record):
    """The substeps of one run: a static count and, where the parameters are
    traced (the user's jit/vmap/grad), a traced flag that the step is unstable.

    `"auto"` with concrete parameters: the count from B of this configuration. With
    a traced record dt, a traced count (an inner loop in the kernel). With
    traced parameters the count is computed from B of a concrete stand-in (each
    traced field at its default value: the soil mode, which sets B for the paper's
    systems, comes from the `Structure`), and the traced B flags the run as failed
    where that count is unstable for the traced values. An explicit integer is
    checked on the host where the parameters are concrete.

    **Returns:** `(k, unstable)`: an int (or a traced integer) and a traced boolean
    (or None).
    """
    substeps = check_substeps(substeps)
    dt = record.dt
    traced = _is_traced((structure, design))
    if _is_traced(dt):
        if substeps != "auto":
            return substeps, None
        # a traced dt (the record is an argument of the user's jit): the count is
        # computed in the graph, and the kernel runs a traced inner loop
        # (jit/vmap and forward-mode differentiation; reverse mode needs a static
        # count: pass an integer)
        if traced:
            bound = spectral_bound_traced(structure, design, system)
        else:
            bound = spectral_bound(structure, design, system)
        k = jnp.maximum(1, jnp.ceil(dt * bound / step_ratio(system) - 1e-12))
        return k.astype(jnp.int32), None
    if not traced:
        bound = spectral_bound(structure, design, system)
        k = record_substeps(substeps, [float(dt)], [record.name], bound, system)
        return int(k[0]), None
    if substeps != "auto":
        return substeps, None
    with jax.ensure_compile_time_eval():
        stand_in = (
            _concrete_stand_in(structure, Structure()),
            _concrete_stand_in(design, Design()),
        )
        bound = spectral_bound(*stand_in, system)
    k = stable_substeps(float(dt), bound, step_ratio(system))
    unstable = (dt / k) * spectral_bound_traced(structure, design, system) > RK4_RADIUS
    return k, unstable
