"""The one batch runner: a flat batch of independent points through one jitted,
vmapped chunk function, sharded over the devices, written chunk by chunk to a
store (in memory, or a resumable Zarr store), with progress.

Every grid-shaped study is a recipe on `run_batch`: it supplies the function of
one point (a dict of outputs from the point's values) and the points; `grid`
flattens axes into points and `label` turns the flat results back into a
labelled `xarray.Dataset`. Every study's compiled functions (the runner's chunk
functions, the tuner's solver) live in one cache (`cached_jit`), and every
sharded call uses one mesh (`batch_mesh`).
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from .._config import compiler_options, traced_error_if
from .._warnings import warn_user
from ..model._params import ParameterError
from ._axes import Axis
from ._provenance import field_attrs
from ._store import AbstractStore, MemoryStore


__all__ = [
    "batch_mesh",
    "batch_sharding",
    "cache_info",
    "cached_jit",
    "chunk_calls",
    "clear_cache",
    "content_key",
    "grid",
    "label",
    "run_batch",
]

_TARGET_CHUNK = 1024  # points per device and call: larger chunks fall out of the
# CPU caches (measured)
_COMPILED: dict = {}
_COMPILED_MAX = 16
_STATS: dict[str, dict[str, int]] = {}  # by kind, the first element of a key
_WATCHERS: list[tuple[Callable[[tuple], bool], list[int]]] = []


def cache_info(kind: str | None = None) -> dict[str, int]:
    """The one cache of compiled study functions (`cached_jit`), as
    `functools.lru_cache` reports it: `hits`, `misses` (a new function was built;
    it compiles at its first call) and `size`. A study over a whole suite of
    records adds one miss per system it runs (the map and its two references: 3).

    **Arguments:** `kind`, to count only one kind of function: `"chunk"` (the
    runner's chunk functions) or `"tune"` (the tuner's solves); default all.

    **Returns:** a dict of ints.
    """
    if kind is None:
        hits = sum(v["hits"] for v in _STATS.values())
        misses = sum(v["misses"] for v in _STATS.values())
        size = len(_COMPILED)
    else:
        stats = _STATS.get(kind, {"hits": 0, "misses": 0})
        hits, misses = stats["hits"], stats["misses"]
        size = sum(1 for k in _COMPILED if k[0] == kind)
    return {"hits": hits, "misses": misses, "size": size}


def clear_cache() -> None:
    """Empty the cache of compiled study functions and its counters."""
    _COMPILED.clear()
    _STATS.clear()


def content_key(tree) -> str:
    """A digest of a pytree's structure (static fields included) and values: two
    studies on equal parameters and records share one compiled function."""
    leaves, treedef = jax.tree.flatten(tree)
    h = hashlib.sha256(str(treedef).encode())
    for x in leaves:
        a = np.asarray(x)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def cached_jit(key: tuple, make: Callable[[], Callable]) -> Callable:
    """`make()` (a jitted function), built once per `key` and kept in the one
    cache of compiled study functions (`cache_info`, `clear_cache`): the
    runner's chunk functions and the tuner's solver. The 16 most recent are kept.

    **Arguments:**

    - `key`: a hashable tuple of what the function depends on, its first element
      the kind of function (`cache_info(kind)`); include `content_key` of the
      constants it closes over.
    - `make`: builds the function.

    **Returns:** the cached function.
    """
    hit = _COMPILED.get(key)
    stats = _STATS.setdefault(key[0], {"hits": 0, "misses": 0})
    stats["hits" if hit is not None else "misses"] += 1
    if hit is None:
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        hit = _COMPILED[key] = make()
    return hit


def _compiled(
    point_fn,
    statics: tuple,
    config: tuple,
    n_shared: int = 0,
    shard: bool = False,
):
    """`jit(vmap(point_fn))`, reused while `statics` hold the same values and
    `config` is equal: the statics are compile-time constants of the function, so
    XLA folds what they fix (about 3x faster per step than traced parameters).
    The last `n_shared` arguments are not batched (traced, the same for every
    point). With `shard`, a `shard_map` over all devices: each device runs its
    share of the batch through its own time loop, with no communication until
    the results are gathered (a jit of sharded inputs alone lets XLA's
    partitioner synchronise the devices at every step, measured no faster than
    one device)."""
    key = ("chunk", content_key(statics), config, n_shared, shard, traced_error_if())

    def make():
        fn = _vmap_shared(point_fn, n_shared) if n_shared else jax.vmap(point_fn)
        if shard:
            fn = _shard_mapped(fn, n_shared)
        # the statics ride along so that the key's content stays alive with it
        return _Chunk(jax.jit(fn, compiler_options=compiler_options()), statics)

    return cached_jit(key, make)


class _Chunk:
    """A compiled chunk function and the statics it was built from."""

    def __init__(self, fn, statics):
        self.fn, self.statics = fn, statics

    def __call__(self, *args):
        return self.fn(*args)


@contextlib.contextmanager
def chunk_calls(
    keep: Callable[[tuple], bool] = lambda config: True,
) -> Iterator[list[int]]:
    """Watch the runner: within the block, the size (points) of every chunk call
    it dispatches whose `config` passes `keep(config)` is appended, in call
    order, to the list this yields. A chunk is counted when it is dispatched,
    whether or not it is written afterwards (a study interrupted between the
    two). For tests and profiling.

    **Arguments:** `keep`, a predicate on the study's `config` tuple (e.g. the
    chunks of a map's own system, not of its references).

    **Yields:** the list of chunk sizes.
    """
    calls: list[int] = []
    entry = (keep, calls)
    _WATCHERS.append(entry)
    try:
        yield calls
    finally:
        _WATCHERS.remove(entry)


def _dispatched(config: tuple, size: int) -> None:
    for keep, calls in _WATCHERS:
        if keep(config):
            calls.append(size)


def _vmap_shared(point_fn, n_shared: int):
    """vmap over the leading arguments, the last `n_shared` broadcast."""

    def batched(*args):
        k = len(args) - n_shared
        return jax.vmap(point_fn, in_axes=(0,) * k + (None,) * n_shared)(*args)

    return batched


def batch_mesh():
    """The one device mesh of every sharded study call: this process's devices
    along one axis, `"batch"` (under `jax.distributed` each process runs its own
    chunks on its local devices)."""
    from jax.sharding import Mesh

    return Mesh(np.array(jax.local_devices()), ("batch",))


def batch_sharding():
    """Arrays split along their first axis over `batch_mesh()`."""
    from jax.sharding import NamedSharding, PartitionSpec

    return NamedSharding(batch_mesh(), PartitionSpec("batch"))


def _shard_mapped(fn, n_shared: int):
    """`fn` over the batch split along the devices (`shard_map`); the last
    `n_shared` arguments replicated."""
    from jax.sharding import PartitionSpec as P

    def sharded(*args):
        k = len(args) - n_shared
        specs = (P("batch"),) * k + (P(),) * n_shared
        return jax.shard_map(
            fn, mesh=batch_mesh(), in_specs=specs, out_specs=P("batch"), check_vma=False
        )(*args)

    return sharded


def progress_bar(progress, total: int, desc: str):
    """A callable `update(n_points)` and a `close()`; tqdm when progress is True,
    or a user callable `progress(done, total)`."""
    if callable(progress):
        state = {"done": 0}

        def update(n):
            state["done"] += n
            progress(state["done"], total)

        return update, lambda: None
    if not progress:
        return (lambda n: None), (lambda: None)
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit="pt", leave=False)
    return bar.update, bar.close


def chunking(n: int, chunk_size: int | None, shard: bool | None) -> tuple[int, bool]:
    """(points per call, shard) for n points: by default near-equal chunks of at
    most 1024 points per device, sharded when there are several devices (this
    process's devices: under `jax.distributed` each process runs its own chunks)."""
    n_dev = len(jax.local_devices())
    if shard is None:
        shard = n_dev > 1
    n_dev = n_dev if shard else 1
    if chunk_size is None:
        target = _TARGET_CHUNK * n_dev
        chunk_size = math.ceil(n / math.ceil(n / target))
    elif (
        isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1
    ):
        raise ParameterError(f"chunk_size = {chunk_size!r} must be an integer >= 1.")
    chunk_size = min(int(chunk_size), n)
    return math.ceil(chunk_size / n_dev) * n_dev, bool(shard)


def run_batch(
    point_fn: Callable[..., dict[str, Any]],
    values: Sequence[np.ndarray],
    *,
    statics: tuple = (),
    config: tuple = (),
    shared: tuple = (),
    chunk_size: int | None = None,
    shard: bool | None = None,
    progress: bool | Callable[[int, int], None] = True,
    desc: str = "",
    order: np.ndarray | None = None,
    store: AbstractStore | None = None,
) -> dict[str, np.ndarray] | None:
    """Evaluate `point_fn` at every point, chunk by chunk.

    **Arguments:**

    - `point_fn`: the function of one point, `point_fn(*point_values) -> dict` of
      arrays (scalars, or arrays of a fixed shape); pure and jit-able.
    - `values`: flat arrays of equal length, one per argument of `point_fn`.
    - `statics`, `config`: the objects `point_fn` closes over and a hashable
      configuration; the compiled chunk function is reused while both match.
    - `shared`: pytrees passed, after the point's values, to every point as traced
      arguments: one compiled function serves every value of them (where closed-
      over constants would compile anew), at the cost of XLA's constant folding.
    - `chunk_size`: points per call; default near-equal chunks of at most 1024 per
      device. The last chunk is padded with a repeated point, so every call has the
      same shape and compiles once.
    - `shard`: split each chunk over this process's devices (`batch_mesh`);
      default: when there are several.
    - `progress`: a tqdm bar if True, or a callable `progress(done, total)`.
    - `desc`: the progress bar's label.
    - `order`: a permutation of the points to run them in (e.g. grouped by run
      length, so that the points of a chunk take equally long).
    - `store`: where the chunks go (an `AbstractStore`); default a `MemoryStore`.
      A `ZarrStore` writes every chunk as its own region, a resume reads its
      completed-chunk mask, and under `jax.distributed`
      (`jax.process_count() > 1`) each process runs its share of the chunks
      (chunk `c` on process `c % process_count`) on its local devices, with no
      cross-process computation.

    **Returns:** a dict of flat arrays, one per output of `point_fn`, and `done`;
    with a shared store on a process other than 0 of several, None (process 0
    waits for every chunk and returns the whole batch).
    """
    store = MemoryStore() if store is None else store
    n = int(np.asarray(values[0]).shape[0])
    order = np.arange(n) if order is None else np.asarray(order)
    chunk_size, shard = chunking(n, chunk_size, shard)
    n_proc, proc = (
        (jax.process_count(), jax.process_index()) if store.shared else (1, 0)
    )
    n_dev = len(jax.local_devices()) if shard else 1
    fn = _compiled(point_fn, statics, config + (chunk_size,), len(shared), shard)
    sharding = batch_sharding() if shard else None
    layout = _layout(fn, values, chunk_size, shared, sharding)
    stored = store.prepare(n, chunk_size, layout, order, process=proc)
    if stored != chunk_size:  # an existing store keeps its chunks
        chunk_size = math.ceil(stored / n_dev) * n_dev
        fn = _compiled(point_fn, statics, config + (chunk_size,), len(shared), shard)
    done = store.done_chunks()
    mine = [c for c in range(store.n_chunks) if c % n_proc == proc and not done[c]]
    update, close = progress_bar(progress, n, desc)
    update(int(sum(store.chunk_points(int(c)) for c in np.flatnonzero(done))))

    def write(c, size, out):
        store.write_chunk(c, jax.device_get(out))
        update(size)

    try:
        # Pipelined: chunk c + 1 is dispatched (JAX runs it asynchronously)
        # before chunk c is fetched and written, so the writes overlap the
        # compute instead of adding to it.
        pending = None
        for c in mine:
            idx = order[c * stored : min((c + 1) * stored, n)]
            padded = np.concatenate([idx, np.full(chunk_size - idx.size, idx[-1])])
            vals = tuple(jnp.asarray(np.asarray(v)[padded]) for v in values)
            if sharding is not None:
                vals = jax.device_put(vals, sharding)
            out = fn(*vals, *shared)
            _dispatched(config, chunk_size)
            if pending is not None:
                write(*pending)
            pending = (c, idx.size, out)
        if pending is not None:
            write(*pending)
        if proc != 0:
            return None
        if n_proc > 1:
            store.wait_all(on_new=update)
    finally:
        close()
    return store.gather()


def _layout(fn, values, call_size: int, shared: tuple = (), sharding=None) -> dict:
    """{output: (shape of one point, dtype)} of the compiled chunk function,
    traced only (nothing compiled or run). The arguments are described as the
    calls will pass them (dtype and sharding), so the calls reuse this trace."""
    structs = tuple(
        jax.ShapeDtypeStruct(
            (call_size,),
            jax.dtypes.canonicalize_dtype(np.asarray(v).dtype),
            sharding=sharding,
        )
        for v in values
    )
    out = jax.eval_shape(fn.fn, *structs, *shared)
    return {k: (tuple(v.shape[1:]), np.dtype(v.dtype)) for k, v in out.items()}


def grid(axes: Sequence[Axis]) -> tuple[np.ndarray, ...]:
    """The flat values (ij order) of every point of the grid over `axes`."""
    mesh = np.meshgrid(*(a.values for a in axes), indexing="ij")
    return tuple(m.ravel() for m in mesh)


def label(
    buffers: dict[str, np.ndarray],
    axes: Sequence[Axis],
    variables: dict[str, dict[str, str]],
    *,
    failed: str = "failed",
) -> xr.Dataset:
    """A Dataset over `axes` from flat results: each of `variables` (name ->
    attrs) reshaped to the grid, NaN where `failed`, plus the `failed` mask.
    Variables absent from the buffers are all NaN with a note."""
    shape = tuple(a.values.size for a in axes)
    dims = tuple(a.name for a in axes)
    fl = buffers[failed].reshape(shape)
    data = {}
    for k, attrs in variables.items():
        if k in buffers:
            v = buffers[k]
            v = v.reshape(shape + v.shape[1:])
            extra = tuple(f"{k}_dim{i}" for i in range(v.ndim - len(shape)))
            mask = fl.reshape(shape + (1,) * len(extra))
            data[k] = (dims + extra, np.where(mask, np.nan, v), dict(attrs))
        else:
            data[k] = (
                dims,
                np.full(shape, np.nan),
                {**attrs, "note": "not applicable to this system"},
            )
    data["failed"] = (dims, fl, {"long_name": "the run failed (values are NaN)"})
    coords = {a.name: (a.name, a.values, field_attrs(a.name)) for a in axes}
    return xr.Dataset(data, coords=coords)


def warn_failed(n_failed: int, n: int, what: str, where: str = "") -> None:
    """Warn that `n_failed` of `n` points failed (their values are NaN), from the
    user's call of the public function (`warn_user`)."""
    if n_failed:
        warn_user(
            f"{n_failed} of {n} {what} failed{where}; they are NaN and flagged in "
            "'failed'."
        )
