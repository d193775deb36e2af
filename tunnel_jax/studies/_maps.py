"""Performance maps: peak responses under one record on a grid over two fields of
`Design` or `Structure` (Figs. 12-18); a whole record set is `studies._suite`.

A recipe on the runner: the point function is `peaks` with the grid's two fields
set; the reference levels are the same runner on the reference systems.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Literal, overload

import jax
import numpy as np
import xarray as xr
from jaxtyping import ArrayLike, Float

from .._warnings import warn_user
from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ..model._peak_table import PEAK_VARIABLES, peak_attrs
from ..runner._axes import Axis, with_fields
from ..runner._provenance import record_attrs
from ..runner._result import result_store, stored_result
from ..runner._runner import grid, label, run_batch, warn_failed
from ..runner._zarr import ZarrStore
from ..solve._peaks import peaks
from ..systems._model import SystemLike, SystemName, as_system
from ._plan import StudyPlan, check_size
from ._record_axis import resolve_substeps


__all__ = ["MAP_VARIABLES", "minima", "performance_map", "reference_levels"]

#: Peak variables of a map, in the order they are stored, with their attributes
#: (the one peak table, `model._peak_table`).
VAR_ATTRS = peak_attrs()
MAP_VARIABLES: tuple[str, ...] = PEAK_VARIABLES
MAX_POINTS = 4_000_000
_REFERENCES: tuple[tuple[SystemName, tuple[str, ...]], ...] = (
    ("fixed", ("a_c_max_g",)),
    ("isolated", ("a_c_max_g", "u2_norm")),
)


def peak_dict(pk) -> dict:
    """The map variables of a `Peaks` that apply, and `failed`."""
    out = {k: getattr(pk, k) for k in MAP_VARIABLES if getattr(pk, k) is not None}
    out["failed"] = pk.failed
    return out


def anonymous(record: Record) -> Record:
    """The record without its (static) name, so that records of equal length share
    one compiled function."""
    return Record(record.accel, record.dt, name="record")


def _peaks_at(structure, design, record, names, system, substeps):
    """The point function: the peaks with the fields `names` set."""

    def one(*vals):
        s, d = with_fields(structure, design, dict(zip(names, vals, strict=True)))
        return peak_dict(peaks(s, d, record, system, substeps=substeps))

    return one


def _field_dtype(structure, design, name):
    module = design if name in Design.field_names() else structure
    return np.asarray(getattr(module, name)).dtype


def grid_peaks(structure, design, record, axes, system, substeps, **run_kw):
    """Flat peaks at every point of the grid over `axes` (one run if no axes)."""
    names = tuple(a.name for a in axes)
    record = anonymous(record)
    # The grid in the precision of the fields it replaces (float32 stays float32).
    values = tuple(
        v.astype(_field_dtype(structure, design, n))
        for v, n in zip(grid(axes), names, strict=True)
    )
    values = values or (np.zeros(1),)
    fn = _peaks_at(structure, design, record, names, system, substeps)
    point = fn if axes else (lambda _: fn())
    return run_batch(
        point,
        values,
        statics=(structure, design, record),
        config=(names, system, substeps),
        **run_kw,
    )


def _check_record(record) -> Record:
    if not isinstance(record, Record):
        raise ParameterError(
            f"record must be a tunnel_jax.Record, got {type(record).__name__}."
        )
    if np.asarray(record.accel).ndim != 1:
        raise ParameterError("record must hold one accelerogram (1-D accel).")
    return record


class _MapPlan(StudyPlan):
    """Everything a map needs, checked before anything is computed or written."""

    study = "map"

    def __init__(
        self,
        structure,
        design,
        record,
        x,
        y,
        *,
        system,
        substeps,
        chunk_size,
        out,
        progress,
        shard,
        max_points,
    ):
        super().__init__(structure, design, system=system, substeps=substeps, out=out)
        self.record = _check_record(record)
        self.grid_axes(x, y)
        nx, ny = self.x.values.size, self.y.values.size
        check_size(nx * ny, max_points, f"the grid has {nx} x {ny} = {nx * ny} points")
        self.chunking(nx * ny, chunk_size, shard, progress)
        self.substeps = int(
            resolve_substeps(
                structure, design, [record], self.axes, self.system, self.substeps_arg
            )[0]
        )
        self.ref_substeps = {}
        for name, _ in _REFERENCES:
            axes = [a for a in self.axes if a.name not in as_system(name).unread_fields]
            auto = resolve_substeps(structure, design, [record], axes, name, "auto")
            self.ref_substeps[name] = max(self.substeps, int(auto[0]))
        self.fix((self.x.name, self.y.name))
        self.fingerprint = {
            **self.base_fingerprint(),
            "substeps": self.substeps,
            "x": [self.x.name, self.x.values.tolist()],
            "y": [self.y.name, self.y.values.tolist()],
            "record_name": record.name,
            "record_sha256": record.sha256(),
            "record_n": int(record.n),
            "record_dt": float(record.dt),
            "ref_substeps": self.ref_substeps,
        }

    @property
    def axes(self) -> tuple[Axis, Axis]:
        return self.x, self.y

    def store(self) -> ZarrStore | None:
        """Where the completed chunks go while the map runs (`result_store`)."""
        return result_store(self.out, self.fingerprint)

    def run(self, store=None) -> dict[str, np.ndarray] | None:
        """The flat peaks of the grid, written to `store` (default in memory)."""
        return grid_peaks(
            self.structure,
            self.design,
            self.record,
            self.axes,
            self.system,
            self.substeps,
            chunk_size=self.chunk_size,
            shard=self.shard,
            store=store,
            progress=self.progress,
            desc=f"map {self.record.name}",
        )

    def references(self) -> tuple[dict[str, xr.DataArray], list[str]]:
        """The non-isolated and isolated-only reference levels (Sect. 5.3). They
        vary along an axis only where that axis enters the reference system.

        **Returns:** the levels and the failure messages (warned by `assemble`: this
        runs in a thread of its own while the map computes)."""
        out, failures = {}, []
        for name, keys in _REFERENCES:
            system = as_system(name)
            axes = [a for a in self.axes if a.name not in system.unread_fields]
            shape = tuple(a.values.size for a in axes)
            res = grid_peaks(
                self.structure,
                self.design,
                self.record,
                axes,
                system,
                self.ref_substeps[name],
                progress=False,
            )
            failed = res["failed"].reshape(shape)
            if failed.any():
                failures.append(
                    f"{int(failed.sum())} run(s) of the {name!r} reference system "
                    f"failed under {self.record.name!r}; their levels are NaN."
                )
            dims = tuple(a.name for a in axes)
            out.update(reference_levels(name, keys, res, failed, shape, dims))
        return out, failures

    def assemble(self, buffers, references, wall_s: float) -> xr.Dataset:
        ds = label(buffers, self.axes, VAR_ATTRS)
        for k in MAP_VARIABLES:
            if "note" in ds[k].attrs:
                ds[k].attrs["note"] = f"not applicable to system {self.system.name!r}"
        levels, failures = references
        for message in failures:
            warn_user(message)
        ds = ds.assign(levels)
        ds = ds.assign(minima(ds, self.x.name, self.y.name))
        n_failed = int(ds["failed"].values.sum())
        ds.attrs = {
            **self.base_attrs(self.fingerprint, wall_s, n_failed),
            "substeps": np.int32(self.substeps),
            "ref_fixed_substeps": np.int32(self.ref_substeps["fixed"]),
            "ref_isolated_substeps": np.int32(self.ref_substeps["isolated"]),
            **record_attrs(self.record),
        }
        warn_failed(
            n_failed,
            ds["failed"].size,
            "map points",
            f" under {self.record.name!r} (system {self.system.name!r})",
        )
        return ds

    @overload
    def execute(self, wait: Literal[True] = True) -> xr.Dataset: ...
    @overload
    def execute(self, wait: bool) -> xr.Dataset | None: ...
    def execute(self, wait: bool = True) -> xr.Dataset | None:
        """The map: computed (this process's share of it under jax.distributed),
        assembled and written by process 0; other processes wait for it and
        read it back (or, with `wait=False`, return None). See
        `stored_result`."""

        def compute(store):
            t0 = time.perf_counter()
            if jax.process_index() != 0:  # process 0 assembles and writes the result
                self.run(store)
                return None
            # The references (one run per reference system) are traced, compiled and
            # run in a thread while the map computes: their tracing is Python work
            # that the map's XLA computation, which releases the GIL, leaves room for.
            with ThreadPoolExecutor(1, thread_name_prefix="tunnel-jax-refs") as pool:
                references = pool.submit(self.references)
                buffers = self.run(store)
                levels = references.result()
            assert buffers is not None
            return self.assemble(buffers, levels, time.perf_counter() - t0)

        return stored_result(self.out, self.fingerprint, compute, wait=wait)


def reference_levels(name, keys, res, failed, shape, dims) -> dict[str, xr.DataArray]:
    """The reference levels `ref_<name>_<key>` of one reference system's runs
    (NaN where a run failed), with their attributes."""
    out = {}
    for k in keys:
        v = np.where(failed, np.nan, res[k].reshape(shape))
        attrs = VAR_ATTRS[k]
        out[f"ref_{name}_{k}"] = xr.DataArray(
            v,
            dims=dims,
            attrs={
                "long_name": f"{attrs['long_name']}, {name} system",
                "units": attrs["units"],
            },
        )
    return out


def minima(ds: xr.Dataset, x: str, y: str) -> dict[str, xr.DataArray]:
    """The grid minima of a_c/g and u2/(2 l_x) over the points that did not fail,
    with their coordinates."""
    out = {}
    for k in ("a_c_max_g", "u2_norm"):
        v = ds[k].values
        ok = np.isfinite(v)
        if ok.any():
            i, j = np.unravel_index(np.nanargmin(np.where(ok, v, np.nan)), v.shape)
            m, ax, ay = float(v[i, j]), float(ds[x].values[i]), float(ds[y].values[j])
        else:
            m = ax = ay = np.nan
        out[f"min_{k}"] = xr.DataArray(
            m,
            attrs={**ds[k].attrs, "note": "grid minimum over points that did not fail"},
        )
        out[f"argmin_{k}_{x}"] = xr.DataArray(ax, attrs=ds[x].attrs)
        out[f"argmin_{k}_{y}"] = xr.DataArray(ay, attrs=ds[y].attrs)
    return out


def performance_map(
    structure: Structure,
    design: Design,
    record: Record,
    x: tuple[str, Float[ArrayLike, " nx"] | Sequence[float]],
    y: tuple[str, Float[ArrayLike, " ny"] | Sequence[float]],
    *,
    system: SystemLike = "hmdi",
    substeps: int | str = "auto",
    chunk_size: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] = True,
    shard: bool | None = None,
    max_points: int = MAX_POINTS,
) -> xr.Dataset:
    """Peak responses under one record on a grid over two parameters (Figs. 12-18).

    Every point runs `tunnel_jax.peaks` (fixed-step RK4, running peaks); the grid
    is flattened and computed by the batch runner: `jax.vmap` inside one
    `jax.jit`, `chunk_size` points per call, sharded over the devices when there
    are several (the CLI gives one host device per core). All arguments are checked
    before anything is computed or written.

    **Arguments:**

    - `structure`, `design`: the fixed parameters (scalar fields).
    - `record`: the ground motion, a `Record`.
    - `x`, `y`: `(field_name, values)`: a field of `Design` or `Structure` (e.g.
      `("T_h", np.linspace(0.5, 3.0, 41))`, `"eta_I"`, `"beta"`, `"u_y"`, `"T_is"`,
      `"m_c"`) and its strictly increasing, finite, in-range values.
    - `system`: `"hmdi"`, `"isolated"`, `"fixed"` or an `AbstractSystem`.
    - `substeps`: RK4 steps per record sample: `"auto"` (default), from the
      record's dt and the model's spectrum over the whole grid (`solve._step`); or
      an integer, refused before anything runs where it is unstable. The
      references take their own system's count (at least the map's).
    - `chunk_size`: points per jitted call; default near-equal chunks of at most
      1024 per device (on a CPU larger chunks run slower per point; on a GPU pass a
      large one, e.g. the whole grid).
    - `out`: a `.zarr` store or a netCDF path. Every chunk is written as its
      own region of a Zarr store (`out` itself, or `<out>.partial.zarr` for
      netCDF, converted at the end) with a completed-chunk mask; a rerun with the
      same arguments resumes from it (it refuses one made with other arguments).
      An `out` that already holds this map is read back instead of recomputed.
      Under `jax.distributed` (see `tunnel_jax.runner.initialize`) every process
      runs its share of the chunks and process 0 writes the result; without
      `out` every process computes the whole map.
    - `progress`: a tqdm bar if True, or a callable `progress(done, total)` called
      at the start and after every chunk with the number of finished points.
    - `shard`: split each chunk over all devices; default when there are several.
    - `max_points`: the largest grid accepted (default 4e6).

    **Returns:** an `xarray.Dataset` with dims `(x name, y name)` and variables
    `a_c_max_g`, `u2_norm`, `stroke_max`, `u_h_max`, `a_c_max`, `u2_max` (NaN
    where a run failed, or all NaN where the system has no such output) and
    `failed`; the reference levels `ref_fixed_a_c_max_g` (non-isolated tunnel),
    `ref_isolated_a_c_max_g` and `ref_isolated_u2_norm` (isolated frame without
    HMDI), scalars unless an axis enters that system (then over that axis); the
    grid minima `min_a_c_max_g`, `argmin_a_c_max_g_<x>`, `argmin_a_c_max_g_<y>`
    and the same for `u2_norm`; attributes with every fixed field
    (`design.<name>`, `structure.<name>`), `system`, `substeps`, `record_name`,
    `record_sha256`, `record_dt`, `record_n`, `tunnel_jax_version`, `created`.
    Warns (`RuntimeWarning`) if any point failed.
    """
    plan = _MapPlan(
        structure,
        design,
        record,
        x,
        y,
        system=system,
        substeps=substeps,
        chunk_size=chunk_size,
        out=out,
        progress=progress,
        shard=shard,
        max_points=max_points,
    )
    return plan.execute()
