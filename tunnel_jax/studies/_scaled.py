"""A performance map on a scaled record set (a `ScaledSuite`'s records and
factors) in one runner call, on the IDA's path: records of any lengths stacked and
padded, each point with its own number of intervals (see `studies._ida`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr
from jaxtyping import ArrayLike, Float

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ._ida import _execute, _IdaPlan
from ._maps import MAP_VARIABLES, VAR_ATTRS


__all__ = ["scaled_map"]


def scaled_map(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
    factors: Float[ArrayLike, " r"],
    x: tuple[str, Float[ArrayLike, " nx"]],
    y: tuple[str, Float[ArrayLike, " ny"]],
    *,
    system="hmdi",
    substeps: int = 1,
    max_dt: float = 0.01,
    chunk_size: int | None = None,
    shard: bool | None = None,
    progress: bool | Callable[[int, int], None] = True,
) -> xr.Dataset:
    """A performance map on a scaled record set (e.g. a `ScaledSuite`'s records
    as recorded and its `factors`) in one runner call, as IDA runs it (records of
    any lengths; see the module docstring), with the mean and the maximum over the
    records.

    **Arguments:**

    - `structure`, `design`, `x`, `y`, `system`, `substeps`, `chunk_size`,
      `shard`, `progress`: as for `performance_map`.
    - `records`: the records as recorded; `factors`: their amplitude factors (> 0).
    - `max_dt`: as for `ida`.

    **Returns:** an `xarray.Dataset` over `(record, x name, y name)` with the peak
    variables, `failed`, `factor` (record), `<var>_mean_over_records` and
    `<var>_max_over_records` (NaN where a record failed).
    """
    f = np.asarray(factors, dtype=float)
    if f.shape != (len(records),) or not np.all(np.isfinite(f) & (f > 0)):
        raise ParameterError(
            f"factors must be {len(records)} numbers > 0 (one per record), got "
            f"{np.asarray(factors).tolist()!r}."
        )
    plan = _IdaPlan(structure, design, records, [1.0], "pga", None, 0.05, [x, y],
                    system, substeps, max_dt, chunk_size, shard, None)  # fmt: skip
    ds = _execute(plan, 1.0 / f, progress).isel(level=0, drop=True)
    ds = ds.drop_vars(["im_record"])
    ds["factor"] = ds["factor"].assign_attrs(long_name="amplitude factor")
    for k in MAP_VARIABLES:
        attrs = VAR_ATTRS[k]
        for how in ("mean", "max"):
            v = getattr(ds[k], how)("record", skipna=False)
            ds[f"{k}_{how}_over_records"] = v.assign_attrs(
                long_name=f"{attrs['long_name']}, {how} over records",
                units=attrs["units"],
            )
    for k in ("im", "im_definition", "im_period", "im_zeta"):
        ds.attrs.pop(k, None)
    ds.attrs["study"] = "scaled_map"
    return ds
