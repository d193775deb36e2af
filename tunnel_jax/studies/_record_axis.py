"""Records as an axis of a study: suites of maps, scaled maps and IDA in one runner
call.

The points are records x factors x design points. The records (of any lengths and
sample intervals) are stacked, zero-padded to the longest; each point carries its
record's index, its amplitude factor, the record's dt, its number of intervals and
its number of RK4 substeps (`solve._step`: from the record's dt and the model's
spectrum over the batch). The kernel's loop runs exactly the record's intervals (a
traced trip count, `integrate(block=...)`), each with the record's own substeps, so
the padded tail never enters the peaks. The points are ordered by their work
(intervals x substeps, longest first), so the points of one chunk take equally
long; one function is compiled for the whole study.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from jaxtyping import ArrayLike, Int

from ..ground._motion import Record
from ..model._params import ParameterError
from ..runner._axes import Axis, with_fields
from ..runner._runner import grid, run_batch
from ..solve._accumulators import RunningMax
from ..solve._forcing import SampledForcing
from ..solve._kernel import BLOCK, integrate
from ..solve._peaks import make_peaks
from ..solve._step import record_substeps, spectral_bound
from ..systems._model import Model


__all__ = ["RecordStack", "check_records", "record_points", "run_records"]

#: Points per runner call when the points' work differs (smaller chunks, longest
#: first, waste fewer frozen lanes: 44 FEMA records x 20 levels, 1.06 s at 1024,
#: 0.95 s at 128 on a shared 2-core CPU).
VARIED_CHUNK = 128


def check_records(records) -> list[str]:
    """The names of a non-empty sequence of `Record`s with distinct names."""
    if isinstance(records, Record) or not isinstance(records, Sequence):
        raise ParameterError("records must be a list of Records.")
    if not records:
        raise ParameterError("records is empty: give at least one Record.")
    for i, r in enumerate(records):
        if not isinstance(r, Record):
            raise ParameterError(f"records[{i}] is a {type(r).__name__}, not a Record.")
        if np.asarray(r.accel).ndim != 1:
            raise ParameterError(f"records[{i}] must hold one accelerogram (1-D).")
    names = [r.name for r in records]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(
            f"records have duplicate names {dup}: give each a distinct name "
            "(Record(..., name=...))."
        )
    return names


class RecordStack(NamedTuple):
    """Records stacked for one compiled study.

    **Fields:** `accel` (r, n_max, 2): per interval the sample a_i and the slope
    (a_i+1 - a_i) / dt, zero-padded; `dt` (r,); `steps` (r,), the intervals of each
    record; `substeps` (r,), the RK4 steps per interval of each record.
    """

    accel: np.ndarray
    dt: np.ndarray
    steps: np.ndarray
    substeps: np.ndarray

    @classmethod
    def build(cls, records: Sequence[Record], substeps: np.ndarray) -> RecordStack:
        n_max = max(int(r.n) for r in records)
        accel = np.zeros((len(records), n_max, 2))
        for i, r in enumerate(records):
            a = np.asarray(r.accel, dtype=float)
            accel[i, : r.n, 0] = a
            accel[i, : r.n - 1, 1] = np.diff(a) / float(r.dt)
        dt = np.array([float(r.dt) for r in records])
        steps = np.array([int(r.n) - 1 for r in records], dtype=np.int32)
        return cls(accel, dt, steps, np.asarray(substeps, dtype=np.int32))


class StackedForcing(SampledForcing):
    """Row `row` of a `RecordStack`'s `accel`, scaled by `scale`: each interval
    reads one (sample, slope) pair, so a batch of points never copies a record."""

    row: Int[ArrayLike, ""] = 0

    def interval(self, i):
        pair = self.accel[self.row, i]
        return self.scale * pair[0], self.scale * pair[1]


def _point_fn(structure, design, accel, names, system, uniform_dt, uniform_sub):
    """The peaks of record `k` times `factor` over `n` intervals of `dt` with `sub`
    substeps each, the fields `names` set. Where every record shares a dt or a
    substep count, it is a constant of the compiled loop (a constant dt measured
    ~30 % faster per step than a traced one)."""
    import jax.numpy as jnp

    from ._maps import peak_dict

    def one(k, factor, dt, n, sub, *vals):
        s, d = with_fields(structure, design, dict(zip(names, vals, strict=True)))
        model = Model(s, d, system)
        dt = dt if uniform_dt is None else uniform_dt
        sub = sub if uniform_sub is None else uniform_sub
        forcing = StackedForcing(jnp.asarray(accel), dt, factor, k)
        run = integrate(
            model,
            forcing,
            RunningMax(model.system.peak_outputs),
            n_steps=n,
            substeps=sub,
            block=BLOCK,
        )
        return peak_dict(make_peaks(model, run.result, run.failed))

    return one


def resolve_substeps(structure, design, records, axes, system, substeps) -> np.ndarray:
    """Substeps per record for the design points of `axes` (`solve._step`)."""
    values = dict(zip((a.name for a in axes), grid(axes), strict=True))
    bound = spectral_bound(structure, design, system, values)
    return record_substeps(
        substeps,
        [float(r.dt) for r in records],
        [r.name for r in records],
        bound,
        system,
    )


def record_points(stack: RecordStack, factors: np.ndarray, axes: Sequence[Axis]):
    """Flat point values (record index, factor, dt, intervals, substeps, design
    values) over records x factors x `axes`, and the order of the points (most work
    first)."""
    r, m = factors.shape
    flat = grid([Axis("record", np.arange(r)), Axis("level", np.arange(m)), *axes])
    k, j = flat[0].astype(np.int32), flat[1]
    vals = (k, factors[k, j], stack.dt[k], stack.steps[k], stack.substeps[k], *flat[2:])
    work = stack.steps[k].astype(np.int64) * stack.substeps[k]
    return vals, np.argsort(-work, kind="stable")


def run_records(
    structure,
    design,
    records: Sequence[Record],
    factors: np.ndarray,
    axes: Sequence[Axis],
    system,
    substeps: np.ndarray,
    *,
    chunk_size=None,
    shard=None,
    progress=True,
    desc: str = "",
    store=None,
):
    """Every record x factor x design point of `axes` in one runner call.

    **Arguments:**

    - `structure`, `design`: the fixed parameters.
    - `records`: the records; `factors`: (r, m) amplitude factors.
    - `axes`: the design axes; `system`: the system.
    - `substeps`: (r,) RK4 steps per interval of each record (`resolve_substeps`).
    - `chunk_size`, `shard`, `progress`, `desc`, `store`: as for
      `run_batch`.

    **Returns:** the runner's flat buffers (points in grid order over (record,
    factor, *axes)), or None on a process other than 0 of a multi-process store.
    """
    stack = RecordStack.build(records, substeps)
    vals, order = record_points(stack, np.asarray(factors, dtype=float), axes)
    names = tuple(a.name for a in axes)
    dts, subs = np.unique(stack.dt), np.unique(stack.substeps)
    uniform_dt = float(dts[0]) if dts.size == 1 else None
    uniform_sub = int(subs[0]) if subs.size == 1 else None
    fn = _point_fn(
        structure, design, stack.accel, names, system, uniform_dt, uniform_sub
    )
    if chunk_size is None and np.unique(vals[3] * vals[4]).size > 1:
        chunk_size = VARIED_CHUNK
    return run_batch(
        fn,
        vals,
        statics=(structure, design, stack.accel),
        config=("records", names, system, uniform_dt, uniform_sub),
        chunk_size=chunk_size,
        shard=shard,
        store=store,
        progress=progress,
        desc=desc,
        order=order,
    )


def run_record_points(
    structure,
    design,
    records: Sequence[Record],
    substeps: np.ndarray,
    fields: Sequence[str],
    points: np.ndarray,
    system,
) -> dict[str, np.ndarray]:
    """Every record at every design point of `points` (p, k) (values of `fields`,
    not a grid: e.g. a tuner's starts) in one runner call.

    **Returns:** the peaks over (record, point): a dict of (r, p) arrays.
    """
    stack = RecordStack.build(records, substeps)
    pts = np.asarray(points, dtype=float).reshape(-1, len(fields))
    r, p = len(records), pts.shape[0]
    k = np.repeat(np.arange(r, dtype=np.int32), p)
    cols = tuple(np.tile(pts[:, i], r) for i in range(len(fields)))
    vals: tuple[np.ndarray, ...] = (
        k,
        np.ones(r * p),
        stack.dt[k],
        stack.steps[k],
        stack.substeps[k],
        *cols,
    )
    order = np.argsort(
        -(stack.steps[k].astype(np.int64) * stack.substeps[k]), kind="stable"
    )
    dts, subs = np.unique(stack.dt), np.unique(stack.substeps)
    uniform_dt = float(dts[0]) if dts.size == 1 else None
    uniform_sub = int(subs[0]) if subs.size == 1 else None
    names = tuple(fields)
    fn = _point_fn(
        structure, design, stack.accel, names, system, uniform_dt, uniform_sub
    )
    chunk = VARIED_CHUNK if np.unique(vals[3] * vals[4]).size > 1 else None
    res = run_batch(
        fn,
        vals,
        statics=(structure, design, stack.accel),
        config=("records", names, system, uniform_dt, uniform_sub),
        chunk_size=chunk,
        progress=False,
        order=order,
    )
    assert res is not None  # None only with a store, on a process other than 0
    return {key: v.reshape(r, p) for key, v in res.items()}
