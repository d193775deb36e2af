"""A study's result at `out`, shared by every study that streams chunks to a
store (maps, map suites, IDA): where the chunks go while it runs, the finished
result read back instead of recomputed, and the multi-process protocol
(process 0 writes the result, the others wait for it).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Literal, overload

import xarray as xr

from ._store import Sidecar, cached, write_netcdf
from ._zarr import ZarrStore, is_zarr_path, wait_complete, write_zarr, zarr_available


__all__ = ["remove_result", "result_stores", "stored_result", "write_result"]


def result_stores(
    out: Path | None, fingerprint: dict
) -> tuple[Sidecar | None, ZarrStore | None]:
    """Where the completed chunks go while a study runs: the `.zarr` store `out`
    itself, else `<out>.partial.zarr` (or a legacy `<out>.partial.npz` sidecar,
    resumed as before, or where zarr is not installed); (None, None) without
    `out`."""
    if out is None:
        return None, None
    if is_zarr_path(out):
        return None, ZarrStore(out, fingerprint)
    sidecar = Sidecar(out, fingerprint)
    if sidecar.path.exists() or not zarr_available():
        return sidecar, None
    partial = out.with_name(out.name + ".partial.zarr")
    return None, ZarrStore(partial, fingerprint)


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


_Compute = Callable[[Sidecar | None, ZarrStore | None], xr.Dataset | None]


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
    if `out` holds one made with other arguments), else
    `compute(sidecar, store)`, given the stores of `result_stores`.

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
    sidecar, store = result_stores(out, fingerprint)
    ds = compute(sidecar, store)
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
        for s in (sidecar, store):
            if s is not None and s.path != out:
                s.remove()
    return ds
