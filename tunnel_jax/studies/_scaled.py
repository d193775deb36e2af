"""A performance map on a scaled record set (a `ScaledSuite`'s records and
factors): the map over records (`performance_map_suite`) with each record
multiplied by its factor, in one runner call."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import xarray as xr
from jaxtyping import ArrayLike, Float

from ..ground._motion import Record
from ..model._params import Design, Structure
from ..systems._model import SystemLike
from ._maps import MAX_POINTS
from ._suite import _SuitePlan


__all__ = ["scaled_map"]


def scaled_map(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
    factors: Float[ArrayLike, " r"] | Sequence[float],
    x: tuple[str, Float[ArrayLike, " nx"] | Sequence[float]],
    y: tuple[str, Float[ArrayLike, " ny"] | Sequence[float]],
    *,
    system: SystemLike = "hmdi",
    substeps: int | str = "auto",
    chunk_size: int | None = None,
    shard: bool | None = None,
    progress: bool | Callable[[int, int], None] = True,
    out=None,
    max_points: int = MAX_POINTS,
) -> xr.Dataset:
    """A performance map on a scaled record set (e.g. a `ScaledSuite`'s records
    as recorded and its `factors`) in one runner call, with the mean and the
    maximum over the records.

    **Arguments:**

    - `structure`, `design`, `x`, `y`, `system`, `substeps`, `chunk_size`,
      `shard`, `progress`, `out`, `max_points`: as for `performance_map_suite`.
    - `records`: the records as recorded; `factors`: their amplitude factors (> 0).

    **Returns:** the Dataset of `performance_map_suite` (dims `(record, x name,
    y name)`, references, minima and envelopes over the records that did not
    fail) with `factor` over `record`.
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
        factors=factors,
        study="scaled_map",
    )
    ds = plan.execute()
    ds["factor"] = (
        "record",
        plan.factors,
        {"long_name": "amplitude factor", "units": "1"},
    )
    return ds
