"""Performance maps under a whole record set, with the record as an axis: every
record x grid point in one runner call (`studies._record_axis`), the references per
record, the minima per record and the envelopes over the records.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr
from jaxtyping import ArrayLike, Float

from .._warnings import warn_user
from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ..runner._axes import Axis
from ..runner._result import stored_result
from ..runner._runner import label
from ..systems._model import SystemLike, as_system
from ._maps import (
    _REFERENCES,
    MAP_VARIABLES,
    MAX_POINTS,
    VAR_ATTRS,
    minima,
    reference_levels,
)
from ._plan import StudyPlan, check_size, record_coords
from ._record_axis import check_records, resolve_substeps, run_records


__all__ = ["envelopes", "performance_map_suite"]


def performance_map_suite(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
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
    """`performance_map` under several records, with the record as an axis.

    Every record x grid point runs in one runner call with one compiled function
    (`studies._record_axis`): records of any lengths and sample intervals, each
    with the substeps that its dt needs, the points ordered by their work; one
    progress bar over the whole study. The references run the same way.

    **Arguments:**

    - `structure`, `design`, `x`, `y`, `system`, `chunk_size`, `progress`,
      `shard`: as for `performance_map`.
    - `records`: a non-empty sequence of `Record`s with distinct names.
    - `substeps`: `"auto"` (default): per record, from its dt and the model's
      spectrum over the grid; or an integer, refused where it is unstable.
    - `out`: a netCDF path or `.zarr` store, as for `performance_map` (one
      resumable store for the whole suite).
    - `max_points`: the largest number of records x grid points accepted.

    **Returns:** an `xarray.Dataset` with dims `(record, x name, y name)` (record
    names as the coordinate, with `record_sha256`, `record_dt`, `record_n`,
    `substeps` and `n_failed` over it), every variable of `performance_map` per
    record (references and minima over `record`), and the envelopes
    `<var>_max_over_records` and `<var>_mean_over_records` of each peak variable
    over the records that did not fail at that point (NaN only where all failed),
    `n_records_ok` (how many records did not fail at each point) and
    `failed_any_record`. Warns once (`RuntimeWarning`), naming the records, if
    any point failed.
    """
    plan = _SuitePlan(
        structure,
        design,
        records,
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


class _SuitePlan(StudyPlan):
    """Everything a map over records needs, checked before anything runs."""

    def __init__(
        self,
        structure,
        design,
        records,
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
        factors=None,
        study="map_suite",
    ):
        super().__init__(structure, design, system=system, substeps=substeps, out=out)
        self.study = study
        self.names = check_records(records)
        self.records = list(records)
        self.grid_axes(x, y)
        r = len(self.records)
        f = np.ones(r) if factors is None else np.asarray(factors, dtype=float)
        if f.shape != (r,) or not np.all(np.isfinite(f) & (f > 0)):
            raise ParameterError(
                f"factors must be {r} numbers > 0 (one per record), got "
                f"{np.asarray(factors).tolist()!r}."
            )
        self.factors = f
        nx, ny = self.x.values.size, self.y.values.size
        n = r * nx * ny
        check_size(
            n, max_points, f"the suite has {r} records x {nx} x {ny} = {n} points"
        )
        self.chunking(n, chunk_size, shard, progress)
        self.substeps = resolve_substeps(
            structure, design, self.records, self.axes, self.system, self.substeps_arg
        )
        self.fix((self.x.name, self.y.name))
        self.fingerprint = {
            **self.base_fingerprint(),
            "substeps": [int(k) for k in self.substeps],
            "x": [self.x.name, self.x.values.tolist()],
            "y": [self.y.name, self.y.values.tolist()],
            "records": self.names,
            "record_sha256": [r.sha256() for r in self.records],
            "factors": [float.hex(float(v)) for v in self.factors],
        }

    @property
    def axes(self) -> tuple[Axis, Axis]:
        return self.x, self.y

    def _run(self, axes, system, substeps, **kw):
        return run_records(
            self.structure,
            self.design,
            self.records,
            self.factors[:, None],
            axes,
            system,
            substeps,
            **kw,
        )

    def references(self) -> dict[str, xr.DataArray]:
        """The non-isolated and isolated-only reference levels of every record,
        over the axes that enter each reference system."""
        out = {}
        for name, keys in _REFERENCES:
            system = as_system(name)
            axes = [a for a in self.axes if a.name not in system.unread_fields]
            subs = resolve_substeps(
                self.structure, self.design, self.records, axes, system, "auto"
            )
            subs = np.maximum(subs, self.substeps)
            res = self._run(axes, system, subs, progress=False)
            shape = (len(self.records),) + tuple(a.values.size for a in axes)
            failed = res["failed"].reshape(shape)
            if failed.any():
                bad = [
                    self.names[i]
                    for i in np.flatnonzero(
                        failed.any(axis=tuple(range(1, failed.ndim)))
                    )
                ]
                warn_user(
                    f"{int(failed.sum())} run(s) of the {name!r} reference system "
                    f"failed under {bad}; their levels are NaN."
                )
            dims = ("record",) + tuple(a.name for a in axes)
            out.update(reference_levels(name, keys, res, failed, shape, dims))
        return out

    def assemble(self, buffers, wall_s: float) -> xr.Dataset:
        r = len(self.records)
        rec = Axis("record", np.arange(r))
        ds = label(buffers, (rec, *self.axes), VAR_ATTRS)
        for k in MAP_VARIABLES:
            if "note" in ds[k].attrs:
                ds[k].attrs["note"] = f"not applicable to system {self.system.name!r}"
        failed = ds["failed"].values
        n_failed = failed.reshape(r, -1).sum(axis=1).astype(np.int32)
        ds = ds.assign_coords(
            **record_coords(self.records, self.names, self.substeps),
            n_failed=("record", n_failed, {"long_name": "failed grid points"}),
        )
        ds = ds.assign(self.references())
        per = [minima(ds.isel(record=i), self.x.name, self.y.name) for i in range(r)]
        for k in per[0]:
            ds[k] = xr.concat([p[k] for p in per], dim="record").assign_attrs(
                per[0][k].attrs
            )
        ds = envelopes(ds)
        ds.attrs = {
            **self.base_attrs(self.fingerprint, wall_s, int(n_failed.sum())),
            "records": json.dumps(self.names),
        }
        if n_failed.any():
            which = ", ".join(
                f"{self.names[i]!r} ({int(n_failed[i])})"
                for i in np.flatnonzero(n_failed)
            )
            warn_user(
                f"{int(n_failed.sum())} of {failed.size} map points failed, under "
                f"{int(np.count_nonzero(n_failed))} of {r} records: {which}; they "
                "are NaN and flagged in 'failed'."
            )
        return ds

    def execute(self) -> xr.Dataset:
        def compute(store):
            t0 = time.perf_counter()
            buffers = self._run(
                self.axes,
                self.system,
                self.substeps,
                chunk_size=self.chunk_size,
                shard=self.shard,
                progress=self.progress,
                desc="map suite",
                store=store,
            )
            if buffers is None:  # not process 0: it writes the result
                return None
            return self.assemble(buffers, time.perf_counter() - t0)

        return stored_result(self.out, self.fingerprint, compute)


def envelopes(ds: xr.Dataset) -> xr.Dataset:
    """The envelopes over `record` of a map over records.

    `<var>_max_over_records` and `<var>_mean_over_records` skip the records that
    failed at a point (their peaks are NaN there): they are NaN only where every
    record failed. `n_records_ok` counts, per point, the records whose run did
    not fail, so an envelope over fewer records can be told apart;
    `failed_any_record` flags the points where at least one failed."""
    words = {"max": "maximum", "mean": "mean"}
    for k in MAP_VARIABLES:
        long_name, units = VAR_ATTRS[k]["long_name"], VAR_ATTRS[k]["units"]
        for how, word in words.items():
            v = getattr(ds[k], how)("record", skipna=True)
            ds[f"{k}_{how}_over_records"] = v.assign_attrs(
                long_name=f"{long_name}, {word} over records", units=units
            )
    ds["failed_any_record"] = ds["failed"].any("record")
    ds["n_records_ok"] = (~ds["failed"]).sum("record").astype(np.int32)
    ds["n_records_ok"].attrs.update(
        long_name="number of records whose run did not fail", units="1"
    )
    return ds
