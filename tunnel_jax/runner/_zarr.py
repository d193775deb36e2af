"""A chunked result store: a batch's results written chunk by chunk into a Zarr
store (an xarray-readable dataset; each chunk a region of its own), with a
completed-chunk mask, so that a chunk
costs a write of its own size and a resume reads only the mask.

Layout of a store at `path` (a folder, e.g. `map.zarr`):

- root attributes `fingerprint` (the study's arguments, JSON) and
  `tunnel_jax_store` (`"running"` until the result is complete, then
  `"complete"`);
- group `points` while it runs: the outputs packed by dtype, one 2-D array per
  dtype (`float64`, `bool`, ...) over dims `(point, column)` (the points in run
  order, zarr chunks of the runner's chunk size, so that every runner chunk is
  exactly one zarr chunk and processes never write the same chunk; the
  attribute `packing` says which columns hold which output), the coordinate
  `point` (each position's index in the grid) and `chunk_done` over dim `chunk`
  (one zarr chunk per flag, set after the chunk's data are written: a chunk cut
  off half-way is never taken as done);
- the finished Dataset (a map, a suite) in the root group, written once by
  process 0 when every chunk is done; the `points` group is then removed.

Zarr's local store writes every chunk file atomically (a temporary file, then a
rename), so an interrupted write leaves the old file or the new one.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ..model._params import ParameterError
from ._provenance import fingerprint_diff
from ._store import AbstractStore


__all__ = ["ZarrStore", "is_zarr_path", "read_zarr", "write_zarr", "zarr_available"]

_STATE = "tunnel_jax_store"
_GROUP = "points"
_POLL_S = 0.2


def zarr_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("zarr") is not None


def is_zarr_path(path) -> bool:
    return path is not None and Path(path).suffix == ".zarr"


def _need_zarr():
    try:
        import zarr
    except ImportError:  # pragma: no cover - zarr is a dependency
        raise ParameterError(
            "a .zarr result store needs the package zarr: pip install zarr"
        ) from None
    return zarr


def _root_attrs(path: Path) -> dict | None:
    """The root attributes of the store at `path`, None if it has none (absent
    or cut off before its metadata were written)."""
    zarr = _need_zarr()
    try:
        return dict(zarr.open_group(str(path), mode="r").attrs)
    except Exception:
        return None


def _being_made(path: Path) -> bool:
    """A folder holding no more than a store's first files (no marker yet)."""
    return path.is_dir() and set(os.listdir(path)) <= {"zarr.json", _GROUP}


def store_state(path: Path, fingerprint: dict) -> str | None:
    """`None` (no store), `"running"` or `"complete"`; refuses a store made with
    other arguments or one that is not a tunnel_jax store."""
    if not path.exists():
        return None
    attrs = _root_attrs(path)
    if (attrs is None or _STATE not in attrs) and _being_made(path):
        return None  # being created, or cut off while it was: made afresh
    if attrs is None or _STATE not in attrs or "fingerprint" not in attrs:
        raise ParameterError(
            f"{path} exists and is not a tunnel_jax result store (no "
            f"{_STATE!r} attribute); remove it or choose another path."
        )
    diff = fingerprint_diff(json.loads(attrs["fingerprint"]), fingerprint)
    if diff:
        raise ParameterError(
            f"{path} holds a study with different arguments (they differ in: "
            f"{', '.join(diff)}); rerun with the same arguments to resume it, or "
            "remove it to start afresh."
        )
    return str(attrs[_STATE])


def read_zarr(path: Path) -> xr.Dataset:
    with xr.open_zarr(str(path), consolidated=False) as ds:
        out = ds.load()
    out.attrs.pop(_STATE, None)
    for v in out.variables.values():
        v.encoding = {}
    return out


def write_zarr(ds: xr.Dataset, path: Path) -> None:
    """Write a finished Dataset into the root of the store at `path` (created if
    absent), mark it complete, remove the `points` group and consolidate the
    metadata. Only the state attribute, set after the data, says it is
    complete."""
    zarr = _need_zarr()
    ds = ds.copy()
    for name, v in list(ds.variables.items()):
        v.encoding = {}
        if v.dtype.kind == "U":  # variable-length strings: a stable zarr v3 type
            ds[name] = v.astype(object)
    fp = ds.attrs.get("fingerprint")
    if path.exists() and _root_attrs(path) is None:
        shutil.rmtree(path)
    g = zarr.open_group(str(path), mode="a")
    g.attrs.update({_STATE: "running", "fingerprint": fp})
    ds.attrs = {**ds.attrs, _STATE: "running"}
    # Uncompressed, as the chunks: float64 peaks compress by about 5 %.
    enc = {k: {"compressors": None} for k in ds.variables if ds[k].dtype != object}
    ds.to_zarr(str(path), mode="a", consolidated=False, encoding=enc)
    g = zarr.open_group(str(path), mode="a")
    g.attrs[_STATE] = "complete"
    if (path / _GROUP).exists():
        shutil.rmtree(path / _GROUP)
    # The finished store's metadata in one document, so that `xr.open_zarr(path)`
    # opens it in one read (and without xarray's warning for a store without).
    # zarr 3 warns that consolidated metadata is not yet in the v3 specification;
    # zarr and xarray read it, and a reader that does not reads the arrays.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Consolidated metadata is currently not")
        zarr.consolidate_metadata(str(path))


def _write_all(writes) -> None:
    """`array[region] = value` for every write, concurrently in zarr's event loop
    (one round trip instead of one per array); returns when all are written."""
    import asyncio

    from zarr.core.sync import sync

    async def both():
        await asyncio.gather(
            *(arr._async_array.setitem(region, value) for arr, region, value in writes)
        )

    try:
        sync(both())
    except AttributeError:  # pragma: no cover - another zarr: one at a time
        for arr, region, value in writes:
            arr[region] = value


def _packing(layout: dict) -> dict[str, list]:
    """{output: [dtype name, first column, shape of one point]}: the outputs
    packed by dtype into one 2-D array each, in the layout's order."""
    out: dict[str, list] = {}
    used: dict[str, int] = {}
    for k, (shape, dtype) in layout.items():
        dt = np.dtype(dtype).name
        start = used.get(dt, 0)
        out[k] = [dt, start, [int(d) for d in shape]]
        used[dt] = start + math.prod(shape)
    return out


def wait_complete(path: Path, fingerprint: dict, poll_s: float = _POLL_S) -> None:
    """Block until the store (or netCDF file) at `path` holds the complete result
    (processes other than 0 wait for process 0's final write)."""
    while True:
        if is_zarr_path(path):
            if path.exists():
                attrs = _root_attrs(path) or {}
                if attrs.get(_STATE) == "complete":
                    store_state(path, fingerprint)  # refuses other arguments
                    return
        elif path.exists():
            return
        time.sleep(poll_s)


class ZarrStore(AbstractStore):
    """The flat results of one batch, chunk by chunk, in the `points` group of the
    Zarr store at `path`; resumable, shared by the processes of one run."""

    shared = True

    def __init__(self, path, fingerprint: dict):
        self.path = Path(path)
        self.fingerprint = fingerprint
        self.chunk_size: int | None = None
        self.n_chunks = 0
        self._open: dict | None = None

    # -- layout -------------------------------------------------------------
    def _create(self, n: int, chunk_size: int, layout: dict, order: np.ndarray):
        zarr = _need_zarr()
        if self.path.exists():
            shutil.rmtree(self.path)  # a store cut off before its metadata
        g = zarr.open_group(str(self.path), mode="w")
        p = g.create_group(_GROUP)
        # Uncompressed: peaks in float64 compress by about 5 % (measured), not
        # worth the CPU time of every chunk.
        n_chunks = math.ceil(n / chunk_size)
        packing = _packing(layout)
        widths: dict[str, int] = {}
        for dt, start, shape in packing.values():
            widths[dt] = max(widths.get(dt, 0), start + math.prod(shape))
        for dt, width in widths.items():
            dtype = np.dtype(dt)
            fill = False if dtype.kind == "b" else np.nan
            p.create_array(
                dt,
                shape=(n, width),
                chunks=(chunk_size, width),
                dtype=dtype,
                fill_value=fill,
                compressors=None,
                dimension_names=("point", f"{dt}_column"),
            )
        pt = p.create_array(
            "point",
            shape=(n,),
            chunks=(chunk_size,),
            dtype=np.int64,
            fill_value=-1,
            compressors=None,
            dimension_names=("point",),
        )
        pt[:] = np.asarray(order, dtype=np.int64)
        p.create_array(
            "chunk_done",
            shape=(n_chunks,),
            chunks=(1,),
            dtype=bool,
            fill_value=False,
            compressors=None,
            dimension_names=("chunk",),
        )
        p.attrs.update({"chunk_size": int(chunk_size), "n": int(n), "packing": packing})
        # Last: the marker that the store is whole and whose it is.
        g.attrs.update({"fingerprint": json.dumps(self.fingerprint), _STATE: "running"})

    def prepare(
        self,
        n: int,
        chunk_size: int,
        layout: dict,
        order: np.ndarray,
        *,
        process: int = 0,
    ) -> int:
        """Open (process 0: create if absent) the store for `n` points in chunks of
        `chunk_size`; returns the chunk size of the store (an existing store
        keeps its own). Other processes wait for process 0 to create it."""
        zarr = _need_zarr()
        while True:
            state = store_state(self.path, self.fingerprint)
            if state == "complete":
                raise ParameterError(f"{self.path} is already complete.")
            if state == "running" and (self.path / _GROUP).exists():
                break
            if process == 0:
                self._create(n, chunk_size, layout, order)
                break
            time.sleep(_POLL_S)
        try:
            p = zarr.open_group(str(self.path / _GROUP), mode="r")
            stored_n = int(p.attrs["n"])
            stored_order = np.asarray(p["point"][:])
            stored = {
                k: [v[0], v[1], list(v[2])] for k, v in p.attrs["packing"].items()
            }
            wanted = {k: [v[0], v[1], list(v[2])] for k, v in _packing(layout).items()}
            missing = sorted(k for k in wanted if stored.get(k) != wanted[k])
            np.asarray(p["chunk_done"][:])
        except Exception as e:  # a store cut off or damaged outside tunnel-jax
            raise ParameterError(
                f"{self.path} is not a readable resume store ({type(e).__name__}: "
                f"{e}); it was probably cut off by an interruption. Delete it to "
                "start the study afresh."
            ) from e
        if stored_n != n or not np.array_equal(stored_order, order) or missing:
            raise ParameterError(
                f"{self.path} holds a different batch layout ({stored_n} points, "
                f"missing outputs {missing}); remove it to start afresh."
            )
        self.chunk_size = int(p.attrs["chunk_size"])
        self.n_chunks = math.ceil(n / self.chunk_size)
        self.n = n
        self.packing = {
            k: (v[0], int(v[1]), tuple(v[2])) for k, v in p.attrs["packing"].items()
        }
        return self.chunk_size

    # -- chunks -------------------------------------------------------------
    @property
    def _chunk(self) -> int:
        """The store's chunk size, known once `prepare` has run."""
        if self.chunk_size is None:
            raise RuntimeError(f"{self.path}: the store is not prepared.")
        return self.chunk_size

    def done_chunks(self) -> np.ndarray:
        """The completed-chunk mask (reads only the mask)."""
        zarr = _need_zarr()
        return np.asarray(
            zarr.open_group(str(self.path / _GROUP), mode="r")["chunk_done"][:],
            dtype=bool,
        )

    def _arrays(self) -> dict:
        if self._open is None:
            zarr = _need_zarr()
            g = zarr.open_group(str(self.path / _GROUP), mode="r+")
            self._open = {k: g[k] for k in g.array_keys()}
        return self._open

    def write_chunk(self, c: int, results: dict[str, np.ndarray]) -> None:
        """Write chunk `c`: its region `[c * chunk_size, ...)` of every output,
        then its flag.

        The regions are written straight to the zarr arrays (opened once), not
        through `Dataset.to_zarr(region=...)`, which reopens the group and every
        array on each call: 20-46 ms a chunk against about 5 ms (measured,
        benchmarks/store_scaling.py), 6-9 % of a map's time on 2 cores. The
        layout is the one xarray reads (`dimension_names`)."""
        a = c * self._chunk
        b = min(a + self._chunk, self.n)
        arrays = self._arrays()
        packed = {
            dt: np.empty((b - a, arrays[dt].shape[1]), arrays[dt].dtype)
            for dt in {v[0] for v in self.packing.values()}
        }
        for k, (dt, start, shape) in self.packing.items():
            width = math.prod(shape)
            packed[dt][:, start : start + width] = np.asarray(results[k])[
                : b - a
            ].reshape(b - a, width)
        # One array a dtype: 2 writes a chunk instead of one per output (each
        # zarr write costs about 0.3-0.6 ms of Python, measured).
        _write_all([(arrays[dt], slice(a, b), v) for dt, v in packed.items()])
        arrays["chunk_done"][c] = True  # last: the chunk is whole

    def wait_all(self, on_new=None, poll_s: float = _POLL_S) -> None:
        """Block until every chunk is done (process 0 waits for the others);
        `on_new(n_points)` is told of chunks finished meanwhile."""
        t = time.perf_counter()
        seen = self.done_chunks()
        read_s = time.perf_counter() - t
        while not seen.all():
            time.sleep(max(poll_s, 4 * read_s))  # polling costs under 20 %
            t = time.perf_counter()
            now = self.done_chunks()
            read_s = time.perf_counter() - t
            if on_new is not None:
                new = np.flatnonzero(now & ~seen)
                on_new(sum(self.chunk_points(int(c)) for c in new))
            seen = now

    def chunk_points(self, c: int) -> int:
        return min(self._chunk, self.n - c * self._chunk)

    def gather(self) -> dict[str, np.ndarray]:
        """The flat results in grid order, with `done`."""
        arrays = self._arrays()
        order = np.asarray(arrays["point"][:])
        data = {
            dt: np.asarray(arrays[dt][:])
            for dt in {v[0] for v in self.packing.values()}
        }
        out = {}
        for k, (dt, start, shape) in self.packing.items():
            v = data[dt][:, start : start + math.prod(shape)].reshape(-1, *shape)
            buf = np.empty_like(v)
            buf[order] = v
            out[k] = buf
        done = np.repeat(np.asarray(arrays["chunk_done"][:]), self._chunk)
        out["done"] = np.empty(self.n, dtype=bool)
        out["done"][order] = done[: self.n]
        return out

    def remove(self) -> None:
        if self.path.exists():
            shutil.rmtree(self.path)
