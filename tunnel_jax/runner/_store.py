"""Where a study's results go: a resumable sidecar of completed points while it
runs, and a netCDF file when it is done."""

from __future__ import annotations

import importlib.util
import json
import os
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np
import xarray as xr

from ..model._params import ParameterError
from ._provenance import fingerprint_diff


__all__ = ["Sidecar", "cached", "check_out", "read_netcdf", "write_netcdf"]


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


class Sidecar:
    """The completed points of a running study, `<out>.partial.npz`, rewritten
    atomically after every chunk; a rerun with the same fingerprint resumes."""

    def __init__(self, out: Path, fingerprint: dict):
        self.path = out.with_name(out.name + ".partial.npz")
        self.fingerprint = fingerprint

    def load(self) -> dict[str, np.ndarray] | None:
        """The stored buffers (with `done`), or None if there is no sidecar."""
        if not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                stored = json.loads(str(z["fingerprint"]))
                buffers = {k: z[k].copy() for k in z.files if k != "fingerprint"}
        except (zipfile.BadZipFile, OSError, ValueError, KeyError, EOFError) as e:
            raise ParameterError(
                f"{self.path} is not a readable resume file ({type(e).__name__}: "
                f"{e}); it was probably cut off by an interruption. Delete it to "
                "start the study afresh."
            ) from e
        diff = fingerprint_diff(stored, self.fingerprint)
        if diff:
            raise ParameterError(
                f"{self.path} holds an interrupted study with different arguments "
                f"(they differ in: {', '.join(diff)}); rerun with the same "
                "arguments to resume it, or delete the file to start afresh."
            )
        if "done" not in buffers:
            raise ParameterError(
                f"{self.path} has no 'done' mask: it is not a tunnel_jax resume "
                "file. Delete it to start afresh."
            )
        return buffers

    def save(self, buffers: dict[str, np.ndarray]) -> None:
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as f:
            fingerprint = np.array(json.dumps(self.fingerprint))
            # numpy's stub matches **buffers against savez's allow_pickle: bool too
            np.savez(f, fingerprint=fingerprint, **buffers)  # type: ignore[arg-type]
        os.replace(tmp, self.path)

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)
