"""A study's result at `out`, shared by every study that streams chunks to a
store (maps, map suites, IDA): where the chunks go while it runs, the finished
result read back instead of recomputed, and the multi-process protocol
(process 0 writes the result, the others wait for it).

A finished result is one netCDF file (`out` ending in anything but `.zarr`) or a
Zarr store (`out` ending in `.zarr`); while it runs, its chunks go to the store
`out` itself, or to `<out>.partial.zarr` beside a netCDF `out`.
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Literal, overload

import xarray as xr

from ..model._params import ParameterError
from ._provenance import fingerprint_diff
from ._zarr import ZarrStore, is_zarr_path, wait_complete, write_zarr


__all__ = [
    "cached",
    "check_out",
    "read_netcdf",
    "remove_result",
    "result_store",
    "stored_result",
    "write_netcdf",
    "write_result",
]


def _netcdf_engine() -> Literal["h5netcdf", "scipy"]:
    if importlib.util.find_spec("h5netcdf") and importlib.util.find_spec("h5py"):
        return "h5netcdf"
    return "scipy"  # pragma: no cover - fallback when h5py is absent


def write_netcdf(ds: xr.Dataset, path: Path) -> None:
    """Write atomically: a temporary file next to `path`, then rename."""
    tmp = path.with_name(path.name + ".tmp")
    ds.to_netcdf(tmp, engine=_netcdf_engine())
    os.replace(tmp, path)


def read_netcdf(path: Path) -> xr.Dataset:
    with xr.open_dataset(path, engine=_netcdf_engine()) as ds:
        return ds.load()


def check_out(out) -> Path | None:
    """`out` as a Path whose folder exists, or None."""
    if out is None:
        return None
    out = Path(out)
    if not out.parent.is_dir():
        raise ParameterError(f"out = {str(out)!r}: folder {out.parent} not found.")
    if out.is_dir() and out.suffix != ".zarr":
        raise ParameterError(f"out = {str(out)!r} is a folder, not a file name.")
    return out


def cached(out: Path | None, fingerprint: dict) -> xr.Dataset | None:
    """A finished result at `out` (netCDF, or a `.zarr` store) with the same
    arguments, or None; refuses to overwrite a different one."""
    if out is None or not out.exists():
        return None
    if out.suffix == ".zarr":
        from ._zarr import read_zarr, store_state

        return read_zarr(out) if store_state(out, fingerprint) == "complete" else None
    try:
        ds = read_netcdf(out)
        stored = json.loads(ds.attrs["fingerprint"])
    except Exception as e:
        raise ParameterError(
            f"out = {str(out)!r} exists and is not a tunnel_jax result ({e}); "
            "remove it or choose another path."
        ) from e
    diff = fingerprint_diff(stored, fingerprint)
    if diff:
        raise ParameterError(
            f"out = {str(out)!r} holds a result with different arguments (they "
            f"differ in: {', '.join(diff)}); remove it or choose another path."
        )
    return ds


def _refuse_legacy_sidecar(out: Path) -> None:
    """tunnel-jax before 0.2 kept an interrupted study in `<out>.partial.npz`;
    it is no longer read (the chunks go to `<out>.partial.zarr`)."""
    legacy = out.with_name(out.name + ".partial.npz")
    if legacy.exists():
        raise ParameterError(
            f"{legacy} is an interrupted study in the old resume format (a "
            "`.partial.npz` file), which this version no longer reads: resumable "
            "chunks now go to a `.partial.zarr` store. Delete it and rerun to "
            "start afresh."
        )


def result_store(out: Path | None, fingerprint: dict) -> ZarrStore | None:
    """Where the completed chunks go while a study runs: the `.zarr` store `out`
    itself, else `<out>.partial.zarr`; None without `out` (the runner keeps the
    chunks in memory)."""
    if out is None:
        return None
    if is_zarr_path(out):
        return ZarrStore(out, fingerprint)
    _refuse_legacy_sidecar(out)
    return ZarrStore(out.with_name(out.name + ".partial.zarr"), fingerprint)


def write_result(ds: xr.Dataset, out: Path) -> None:
    """A finished result to `out`: a `.zarr` store, else one netCDF file."""
    if is_zarr_path(out):
        write_zarr(ds, out)
    else:
        write_netcdf(ds, out)


def remove_result(out: Path) -> None:
    if out.is_dir():
        shutil.rmtree(out)
    else:
        out.unlink(missing_ok=True)


_Compute = Callable[[ZarrStore | None], xr.Dataset | None]


@overload
def stored_result(
    out: Path | None,
    fingerprint: dict,
    compute: _Compute,
    *,
    wait: Literal[True] = True,
) -> xr.Dataset: ...
@overload
def stored_result(
    out: Path | None, fingerprint: dict, compute: _Compute, *, wait: bool
) -> xr.Dataset | None: ...
def stored_result(
    out: Path | None,
    fingerprint: dict,
    compute: _Compute,
    *,
    wait: bool = True,
) -> xr.Dataset | None:
    """The study's result: read back from `out` if it already holds it (refused
    if `out` holds one made with other arguments), else `compute(store)`, given
    the store of `result_store` (None without `out`).

    `compute` returns the finished Dataset (its attributes holding
    `fingerprint` as JSON), or None on a process other than 0 of a
    `jax.distributed` run (the runner's `run_batch(..., store=...)` returns
    None there). Process 0 writes the Dataset to `out` and removes the partial
    store; another process waits until `out` is complete and returns it read
    back (or, with `wait=False`, None). Without `out` such a process has nothing
    to wait for: RuntimeError (None with `wait=False`)."""
    hit = cached(out, fingerprint)
    if hit is not None:
        return hit
    store = result_store(out, fingerprint)
    ds = compute(store)
    if ds is None:  # not process 0: it writes the result
        if not wait:
            return None
        if out is None:
            raise RuntimeError(
                "this process computed no result and there is no `out` to read "
                "process 0's back from."
            )
        wait_complete(out, fingerprint)
        done = cached(out, fingerprint)
        if done is None:  # wait_complete returns once `out` holds it
            raise RuntimeError(f"out = {str(out)!r} holds no complete result.")
        return done
    if out is not None:
        write_result(ds, out)
        if store is not None and store.path != out:
            store.remove()
    return ds
