"""The one batch runner: a flat batch of independent points through one jitted,
vmapped chunk function, sharded over the devices, streamed to a resumable sidecar,
with progress.

Every grid-shaped study is a recipe on `run_batch`: it supplies the function of
one point (a dict of outputs from the point's values) and the points; `grid`
flattens axes into points and `label` turns the flat results back into a
labelled `xarray.Dataset`.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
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
from ._store import Sidecar
from ._zarr import ZarrStore


__all__ = ["cache_info", "clear_cache", "grid", "label", "run_batch"]

_TARGET_CHUNK = 1024  # points per device and call: larger chunks fall out of the
# CPU caches (measured)
_COMPILED: dict = {}
_COMPILED_MAX = 16
_STATS = {"hits": 0, "misses": 0}


def cache_info() -> dict[str, int]:
    """The runner's cache of compiled chunk functions, as `functools.lru_cache`
    reports it: `hits`, `misses` (a new chunk function was built; it compiles at
    its first call) and `size`. A study over a whole suite of records adds one
    miss per system it runs (the map and its two references: 3).

    **Returns:** a dict of ints.
    """
    return {**_STATS, "size": len(_COMPILED)}


def clear_cache() -> None:
    """Empty the runner's cache of compiled chunk functions and its counters."""
    _COMPILED.clear()
    _STATS.update(hits=0, misses=0)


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


def _compiled(point_fn, statics: tuple, config: tuple, n_shared: int = 0,
              shard: bool = False):  # fmt: skip
    """`jit(vmap(point_fn))`, reused while `statics` hold the same values and
    `config` is equal: the statics are compile-time constants of the function, so
    XLA folds what they fix (about 3x faster per step than traced parameters).
    The last `n_shared` arguments are not batched (traced, the same for every
    point). With `shard`, a `shard_map` over all devices: each device runs its
    share of the batch through its own time loop, with no communication until
    the results are gathered (a jit of sharded inputs alone lets XLA's
    partitioner synchronise the devices at every step, measured no faster than
    one device)."""
    key = (content_key(statics), config, n_shared, shard, traced_error_if())
    hit = _COMPILED.get(key)
    _STATS["hits" if hit is not None else "misses"] += 1
    if hit is None:
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        fn = point_fn
        if n_shared:
            fn = _vmap_shared(point_fn, n_shared)
        else:
            fn = jax.vmap(point_fn)
        if shard:
            fn = _shard_mapped(fn, n_shared)
        options = compiler_options()
        hit = _COMPILED[key] = (statics, jax.jit(fn, compiler_options=options))
    return hit[1]


def _vmap_shared(point_fn, n_shared: int):
    """vmap over the leading arguments, the last `n_shared` broadcast."""

    def batched(*args):
        k = len(args) - n_shared
        return jax.vmap(point_fn, in_axes=(0,) * k + (None,) * n_shared)(*args)

    return batched


def _mesh():
    from jax.sharding import Mesh

    return Mesh(np.array(jax.local_devices()), ("batch",))


def _shard_mapped(fn, n_shared: int):
    """`fn` over the batch split along the devices (`shard_map`); the last
    `n_shared` arguments replicated."""
    from jax.sharding import PartitionSpec as P

    def sharded(*args):
        k = len(args) - n_shared
        specs = (P("batch"),) * k + (P(),) * n_shared
        return jax.shard_map(fn, mesh=_mesh(), in_specs=specs, out_specs=P("batch"),
                             check_vma=False)(*args)  # fmt: skip

    return sharded


def _shardings():
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()), ("batch",))
    return NamedSharding(mesh, PartitionSpec("batch"))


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
    sidecar: Sidecar | None = None,
    progress: bool | Callable[[int, int], None] = True,
    desc: str = "",
    order: np.ndarray | None = None,
    store: ZarrStore | None = None,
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
    - `shard`: split each chunk over all `jax.devices()` (a 1-D mesh); default:
      when there are several devices.
    - `sidecar`: a `Sidecar` to resume from and save to after every chunk.
    - `progress`: a tqdm bar if True, or a callable `progress(done, total)`.
    - `desc`: the progress bar's label.
    - `order`: a permutation of the points to run them in (e.g. grouped by run
      length, so that the points of a chunk take equally long).
    - `store`: a `ZarrStore` instead of a sidecar: every chunk is written as its
      own region, a resume reads the completed-chunk mask, and under
      `jax.distributed` (`jax.process_count() > 1`) each process runs its share of
      the chunks (chunk `c` on process `c % process_count`) on its local devices,
      with no cross-process computation.

    **Returns:** a dict of flat arrays, one per output of `point_fn`, and `done`;
    with a store on a process other than 0 of several, None (process 0 waits for
    every chunk and returns the whole batch).
    """
    if store is not None:
        return _run_store(point_fn, values, statics, config, chunk_size, shard,
                          store, progress, desc, order, shared)  # fmt: skip
    n = int(np.asarray(values[0]).shape[0])
    chunk_size, shard = chunking(n, chunk_size, shard)
    fn = _compiled(point_fn, statics, config + (chunk_size,), len(shared), shard)
    sharding = _shardings() if shard else None
    buffers = None if sidecar is None else sidecar.load()
    done = np.zeros(n, dtype=bool) if buffers is None else buffers["done"]
    todo = np.arange(n) if order is None else np.asarray(order)
    todo = todo[~done[todo]]
    update, close = progress_bar(progress, n, desc)
    update(n - todo.size)
    try:
        for start in range(0, todo.size, chunk_size):
            idx = todo[start : start + chunk_size]
            padded = np.concatenate([idx, np.full(chunk_size - idx.size, idx[-1])])
            vals = tuple(jnp.asarray(np.asarray(v)[padded]) for v in values)
            if sharding is not None:
                vals = jax.device_put(vals, sharding)
            res = jax.device_get(fn(*vals, *shared))
            if buffers is None:
                buffers = {"done": done}
                for k, v in res.items():
                    v = np.asarray(v)
                    fill = False if v.dtype == bool else np.nan
                    buffers[k] = np.full((n,) + v.shape[1:], fill, dtype=v.dtype)
            for k, v in res.items():
                buffers[k][idx] = np.asarray(v)[: idx.size]
            buffers["done"][idx] = True
            if sidecar is not None:
                sidecar.save(buffers)
            update(idx.size)
    finally:
        close()
    return buffers


def _layout(point_fn, values, call_size: int, shared: tuple = ()) -> dict:
    """{output: (shape of one point, dtype)} of the chunk function, traced only
    (nothing compiled or run)."""
    structs = tuple(jax.ShapeDtypeStruct((call_size,), np.asarray(v).dtype)
                    for v in values)  # fmt: skip
    batched = _vmap_shared(point_fn, len(shared)) if shared else jax.vmap(point_fn)
    out = jax.eval_shape(batched, *structs, *shared)
    return {k: (tuple(v.shape[1:]), np.dtype(v.dtype)) for k, v in out.items()}


def _run_store(point_fn, values, statics, config, chunk_size, shard, store,
               progress, desc, order, shared=()):  # fmt: skip
    n = int(np.asarray(values[0]).shape[0])
    order = np.arange(n) if order is None else np.asarray(order)
    chunk_size, shard = chunking(n, chunk_size, shard)
    n_proc, proc = jax.process_count(), jax.process_index()
    n_dev = len(jax.local_devices()) if shard else 1
    fn = _compiled(point_fn, statics, config + (chunk_size,), len(shared), shard)
    layout = _layout(point_fn, values, chunk_size, shared)
    stored = store.prepare(n, chunk_size, layout, order, process=proc)
    if stored != chunk_size:  # an existing store keeps its chunks
        chunk_size = math.ceil(stored / n_dev) * n_dev
        fn = _compiled(point_fn, statics, config + (chunk_size,), len(shared), shard)
    sharding = _shardings() if shard else None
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
            data[k] = (dims, np.full(shape, np.nan), {**attrs, "note": "not "
                       "applicable to this system"})  # fmt: skip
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
