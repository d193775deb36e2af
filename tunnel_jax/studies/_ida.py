"""Incremental dynamic analysis (multiple-stripe analysis): every record of a suite
scaled to a ladder of intensity levels, peaks for one design or a grid of designs,
in one batched call on the runner.

The points are records x levels x designs. The record axis holds records of
different lengths (and sample intervals): they are stacked, zero-padded to the
longest, and each point carries its record index, its sample interval and its own
number of intervals `n_steps`. The kernel's loop then runs exactly the record's
intervals (a traced trip count: under `vmap` the loop runs until the longest point
of the chunk is done, and a finished point's state and running peaks are frozen),
so the padded tail never enters the peaks. The points are ordered by record
length, so the points of one chunk take equally long and little work is wasted.

The intensity measure (IM) of a record is Sa(T, zeta) (5 %-damped
pseudo-acceleration in g at the period T, by default the isolation period T_is)
or its PGA (g); the factor of a level is level / IM(record).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence

import numpy as np
import xarray as xr
from jaxtyping import ArrayLike, Float, Int

from ..ground._motion import G_RECORD, Record
from ..ground._spectrum import response_spectra
from ..model._params import Design, ParameterError, Structure, check_parameters
from ..runner._axes import parse_axis, with_fields
from ..runner._provenance import field_attrs, now, scalar_fields, version
from ..runner._result import stored_result
from ..runner._runner import chunking, grid, run_batch, warn_failed
from ..runner._store import check_out
from ..solve._accumulators import RunningMax
from ..solve._forcing import SampledForcing
from ..solve._kernel import integrate
from ..solve._peaks import check_substeps, make_peaks
from ..systems._model import Model, as_system
from ._maps import MAP_VARIABLES, VAR_ATTRS, _check_records, peak_dict


__all__ = ["IM_KINDS", "ida", "intensity_measures"]

#: The intensity measures: Sa(T, zeta) in g, or the peak ground acceleration in g.
IM_KINDS = ("sa", "pga")
MAX_POINTS = 4_000_000
#: Intervals per block of the kernel's loop (`integrate(block=...)`): a point that
#: has finished is frozen once per block, not once per interval.
BLOCK = 64
#: Points per runner call when the records' lengths differ (see `_execute`).
VARIED_CHUNK = 128


def _check_im(im: str, period, zeta) -> tuple[str, float | None, float]:
    key = str(im).lower()
    if key not in IM_KINDS:
        raise ParameterError(
            f"im = {im!r} is unknown: use 'sa' (Sa(T, zeta) in g) or 'pga' (g)."
        )
    z = float(zeta)
    if not (math.isfinite(z) and 0 <= z < 1):
        raise ParameterError(f"zeta = {zeta!r} is out of range: it must be in [0, 1).")
    if key == "pga":
        return key, None, z
    T = float(period)
    if not (math.isfinite(T) and T > 0):
        raise ParameterError(f"period = {period!r} s is out of range: it must be > 0.")
    return key, T, z


def im_description(im: str, period: float | None, zeta: float) -> str:
    """The IM definition in words, e.g. 'Sa(T = 2 s, zeta = 0.05) (g)'."""
    if im == "pga":
        return "PGA (g)"
    return f"Sa(T = {period:g} s, zeta = {zeta:g}) (g)"


def intensity_measures(
    records: Sequence[Record], im: str = "sa", period: float | None = 2.0,
    zeta: float = 0.05,
) -> np.ndarray:  # fmt: skip
    """The intensity measure of each record as recorded (g).

    **Arguments:**

    - `records`: a sequence of `Record`.
    - `im`: `"sa"`, the 5 %-damped (`zeta`) pseudo-spectral acceleration at the
      period `period` (s), from `response_spectra` with 100 points per period; or
      `"pga"`, max |xdd_G|.
    - `period`, `zeta`: the period T (s, > 0) and damping ratio of `"sa"`.

    **Returns:** an array (r,) of IM values in g (g = 9.80665 m/s^2).
    """
    im, period, zeta = _check_im(im, period, zeta)
    key = (tuple(id(r) for r in records), im, period, zeta)
    hit = _IMS.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], records, strict=True)):
        return hit[1].copy()
    while len(_IMS) >= 8:
        _IMS.pop(next(iter(_IMS)))
    out = _intensity_measures(records, im, period, zeta)
    _IMS[key] = (tuple(records), out)
    return out.copy()


_IMS: dict = {}


def _intensity_measures(records, im, period, zeta) -> np.ndarray:
    if im == "pga":
        return np.array([float(np.max(np.abs(r.accel))) / G_RECORD for r in records])
    spec = response_spectra(list(records), np.array([period]), zeta)
    return np.asarray(spec.PSa_g)[:, 0]


def _check_levels(levels) -> np.ndarray:
    v = np.asarray(levels, dtype=float)
    if v.ndim != 1 or v.size < 1:
        raise ParameterError(
            f"levels must be a 1-D array of intensity levels (g), got shape {v.shape}."
        )
    bad = ~(np.isfinite(v) & (v > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"levels[{i}] = {v[i]!r} is out of range: levels must be > 0 and finite (g)."
        )
    i = np.flatnonzero(np.diff(v) <= 0)
    if i.size:
        raise ParameterError(
            f"levels[{i[0] + 1}] = {v[i[0] + 1]!r} does not exceed levels[{i[0]}] = "
            f"{v[i[0]]!r}: the levels must be strictly increasing."
        )
    return v


def refine(record: Record, max_dt: float) -> Record:
    """The record with k - 1 linearly interpolated samples inserted in every
    interval, k = ceil(dt / max_dt): the same piecewise-linear ground motion (the
    kernel interpolates linearly), on steps <= max_dt."""
    dt = float(record.dt)
    k = math.ceil(dt / max_dt - 1e-9)
    if k <= 1:
        return record
    a = np.asarray(record.accel, dtype=float)
    t = np.arange(a.size)
    fine = np.interp(np.arange((a.size - 1) * k + 1) / k, t, a)
    return Record(fine, dt / k, name=record.name)


_STACKS: dict = {}


def stack_records(records: Sequence[Record], max_dt: float):
    """(accel (r, n_max, 2): samples and slopes, zero-padded; dt (r,); intervals
    (r,)) of the records,
    each refined to a sample interval <= max_dt (`refine`). The same records give
    the same arrays (the runner then reuses its compiled function)."""
    key = (tuple(id(r) for r in records), float(max_dt))
    hit = _STACKS.get(key)
    if hit is not None and all(a is b for a, b in zip(hit[0], records, strict=True)):
        return hit[1]
    while len(_STACKS) >= 4:
        _STACKS.pop(next(iter(_STACKS)))
    out = _stack(records, max_dt)
    _STACKS[key] = (tuple(records), out)
    return out


def _stack(records, max_dt):
    records = [refine(r, max_dt) for r in records]
    n_max = max(int(r.n) for r in records)
    accel = np.zeros((len(records), n_max, 2))
    for i, r in enumerate(records):
        a = np.asarray(r.accel, dtype=float)
        accel[i, : r.n, 0] = a
        accel[i, : r.n - 1, 1] = np.diff(a) / float(r.dt)
    dt = np.array([float(r.dt) for r in records])
    steps = np.array([int(r.n) - 1 for r in records], dtype=np.int64)
    return accel, dt, steps


class RowForcing(SampledForcing):
    """Row `row` of a stack of zero-padded records, scaled by `scale`. `accel`
    has shape (r, n_max, 2): per interval the sample a_i and the slope
    (a_i+1 - a_i) / dt, so each interval reads one pair and a batch of points
    never copies a whole record."""

    row: Int[ArrayLike, ""] = 0

    def interval(self, i):
        pair = self.accel[self.row, i]  # (a_i, (a_i+1 - a_i) / dt): one gather
        return self.scale * pair[0], self.scale * pair[1]


def _point_fn(structure, design, accel, names, system, substeps, uniform_dt=None):
    """The point function: the peaks of record `k` times `factor` for `n` intervals
    of length `dt` (or `uniform_dt`, if all records share it), with the design
    fields `names` set."""
    import jax.numpy as jnp

    def one(k, factor, dt, n, *vals):
        s, d = with_fields(structure, design, dict(zip(names, vals, strict=True)))
        model = Model(s, d, system)
        # one sample interval for all records: a constant of the compiled loop
        # (measured ~30 % faster per step than a traced one)
        dt = dt if uniform_dt is None else uniform_dt
        forcing = RowForcing(jnp.asarray(accel), dt, factor, k)
        run = integrate(model, forcing, RunningMax(model.system.peak_outputs),
                        n_steps=n, substeps=substeps, block=BLOCK)  # fmt: skip
        return peak_dict(make_peaks(model, run.result, run.failed))

    return one


class _IdaPlan:
    """The checked inputs of `ida` and its flat points."""

    def __init__(self, structure, design, records, levels, im, period, zeta,
                 designs, system, substeps, max_dt, chunk_size, shard, out):  # fmt: skip
        check_parameters(structure, design)
        self.names = _check_records(records)
        self.records = list(records)
        self.levels = _check_levels(levels)
        period = float(design.T_is) if period is None else period
        self.im, self.period, self.zeta = _check_im(im, period, zeta)
        self.system = as_system(system)
        self.substeps = check_substeps(substeps)
        if not (
            isinstance(max_dt, int | float) and math.isfinite(max_dt) and max_dt > 0
        ):
            raise ParameterError(
                f"max_dt = {max_dt!r} s is out of range: it must be > 0."
            )
        self.max_dt = float(max_dt)
        if (
            isinstance(designs, tuple)
            and len(designs) == 2
            and isinstance(designs[0], str)
        ):
            designs = [designs]
        self.axes = [parse_axis(f"designs[{i}]", a, structure, design, self.system)
                     for i, a in enumerate(designs or [])]  # fmt: skip
        ax_names = [a.name for a in self.axes]
        if len(set(ax_names)) != len(ax_names):
            raise ParameterError(f"designs repeat a field: {ax_names}.")
        self.structure, self.design = structure, design
        r, m = len(self.records), self.levels.size
        n = r * m * int(np.prod([a.values.size for a in self.axes]))
        if n > MAX_POINTS:
            raise ParameterError(f"the IDA has {n} points, more than {MAX_POINTS}.")
        self.n_points = n
        chunking(n, chunk_size, shard)
        self.chunk_size, self.shard = chunk_size, shard
        self.out = check_out(out)
        axes = {a.name for a in self.axes}
        self.fixed_attrs = {k: v for k, v in {**scalar_fields(design, "design"),
                            **scalar_fields(structure, "structure")}.items()
                            if k.split(".", 1)[1] not in axes}  # fmt: skip
        self.fingerprint = self._fingerprint()

    def _fingerprint(self) -> dict:
        """Every argument that shapes the result (JSON, compared key by key when
        a store or file at `out` is reused)."""
        return {
            "tunnel_jax_version": version(),
            "study": "ida",
            "system": self.system.name,
            "substeps": self.substeps,
            "max_dt": float.hex(self.max_dt),
            "im": self.im,
            "im_period": None if self.period is None else float.hex(self.period),
            "im_zeta": float.hex(self.zeta),
            "levels": [float.hex(float(v)) for v in self.levels],
            "designs": [
                [a.name, [float.hex(float(v)) for v in a.values]] for a in self.axes
            ],  # fmt: skip
            **{k: float.hex(v) for k, v in self.fixed_attrs.items()},
            "records": self.names,
            "record_sha256": [r.sha256() for r in self.records],
            "record_n": [int(r.n) for r in self.records],
            "record_dt": [float.hex(float(r.dt)) for r in self.records],
        }

    def values(self, im_values):
        """Flat point values: record index, factor, dt, intervals, design values."""
        accel, dt, steps = stack_records(self.records, self.max_dt)
        r, m = len(self.records), self.levels.size
        rec = np.arange(r)
        lev = np.arange(m)
        flat = grid([_Ax(rec), _Ax(lev), *self.axes])
        k, j = flat[0].astype(np.int32), flat[1]
        factor = self.levels[j] / im_values[k]
        vals = (k, factor, dt[k], steps[k].astype(np.int32), *flat[2:])
        order = np.argsort(-steps[k], kind="stable")  # longest first, grouped
        return accel, vals, order, steps


class _Ax:
    def __init__(self, values):
        self.values = values


def ida(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
    levels: Float[ArrayLike, " m"],
    *,
    im: str = "sa",
    period: float | None = None,
    zeta: float = 0.05,
    designs: Sequence[tuple[str, Float[ArrayLike, " k"]]] | None = None,
    system="hmdi",
    substeps: int = 1,
    max_dt: float = 0.01,
    chunk_size: int | None = None,
    shard: bool | None = None,
    progress: bool | Callable[[int, int], None] = True,
    out=None,
) -> xr.Dataset:
    """Incremental dynamic analysis: peaks of every record scaled to every level.

    Record i at level x_j is multiplied by f_ij = x_j / IM_i, so that its IM equals
    x_j. All records x levels x designs run in one batched call of the runner (see
    the module docstring for records of different lengths).

    **Arguments:**

    - `structure`, `design`: the parameters (scalar fields).
    - `records`: a non-empty sequence of `Record`s with distinct names, as
      recorded (e.g. `load_suite("fema-p695-far-field")`, or the records of a
      `ScaledSuite`: their factors do not matter, IDA rescales).
    - `levels`: the intensity levels (g), > 0, strictly increasing.
    - `im`: `"sa"` (Sa(T, zeta), g) or `"pga"` (g).
    - `period`: T (s) of `"sa"`; default `design.T_is`.
    - `zeta`: damping ratio of `"sa"` (default 0.05).
    - `designs`: optional design axes `[(field, values), ...]` (fields of `Design`
      or `Structure`, e.g. `[("T_h", [1.5, 2.0]), ("eta_I", [0.1, 0.3])]`); the
      peaks are computed on their grid.
    - `system`: `"hmdi"`, `"isolated"`, `"fixed"` or an `AbstractSystem`.
    - `substeps`: RK4 steps per record sample (see `peaks`).
    - `max_dt`: the largest sample interval (s, default 0.01): a record sampled
      more coarsely is refined by linear interpolation (`refine`, the same ground
      motion), since fixed-step RK4 on this model fails at steps above ~0.013 s.
    - `chunk_size`, `shard`, `progress`: as for `performance_map`.
    - `out`: a `.zarr` store or a netCDF path, as for `performance_map`: every
      chunk is written as its own region of a Zarr store (`out` itself, or
      `<out>.partial.zarr` for netCDF, converted at the end) with a
      completed-chunk mask, so an interrupted run resumes with nothing
      recomputed that finished; a rerun with other arguments (levels, records,
      designs, im, ...) is refused, naming what differs; an `out` that already
      holds this IDA is read back instead of recomputed. Under
      `jax.distributed` (see `tunnel_jax.runner.initialize`) every process runs
      the same call and its share of the chunks; process 0 assembles and writes
      the result, the others wait for it and return it read back from `out`.
      Without `out` every process computes the whole IDA.

    **Returns:** an `xarray.Dataset` over `(record, level, *design axes)` with the
    peak variables `a_c_max_g`, `u2_norm`, `stroke_max`, `u_h_max`, `a_c_max`,
    `u2_max` (NaN where failed or not applicable), `failed`, `factor` (record,
    level), `im_record` (the IM of each record as recorded, g), coordinates
    `record` (names), `level` (g), `record_sha256`, `record_dt`, `record_n`, and
    attributes `im`, `im_definition`, `im_period`, `im_zeta`, `system`,
    `substeps`, every fixed field, `tunnel_jax_version`, `created`,
    `wall_time_s`, `n_failed`, `fingerprint` (the arguments, JSON).
    """
    plan = _IdaPlan(structure, design, records, levels, im, period, zeta, designs,
                    system, substeps, max_dt, chunk_size, shard, out)  # fmt: skip

    def compute(sidecar, store):
        im_values = intensity_measures(plan.records, plan.im, plan.period, plan.zeta)
        bad = ~(np.isfinite(im_values) & (im_values > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(
                f"record {plan.names[i]!r} has IM = {im_values[i]!r}: it cannot be "
                "scaled."
            )
        # the warning's caller: ida's, past stored_result and compute
        return _execute(plan, im_values, progress, sidecar=sidecar, store=store,
                        stacklevel=7)  # fmt: skip

    return stored_result(plan.out, plan.fingerprint, compute)


def _execute(plan, im_values, progress, *, sidecar=None, store=None, stacklevel=5):
    """Run every point of the plan in one runner call (streamed to `sidecar` or
    `store`); the labelled Dataset, or None on a process other than 0 of a
    multi-process run with a store. `stacklevel`: of a failure warning, from
    `warn_failed` (5: the caller of the function that calls `_execute`)."""
    accel, vals, order, _ = plan.values(im_values)
    names = tuple(a.name for a in plan.axes)
    s, d = plan.structure, plan.design
    dts = np.unique(vals[2])
    uniform = float(dts[0]) if dts.size == 1 else None
    fn = _point_fn(s, d, accel, names, plan.system, plan.substeps, uniform)
    chunk = plan.chunk_size
    if chunk is None and np.unique(vals[3]).size > 1:
        # records of different lengths: smaller chunks (longest first) waste
        # fewer frozen lanes (44 FEMA records x 20 levels: 1.06 s at 1024, 0.95 s
        # at 128 on a shared 2-core CPU)
        chunk = VARIED_CHUNK
    t0 = time.perf_counter()
    buffers = run_batch(fn, vals, statics=(s, d, accel),
                        config=("ida", names, plan.system, plan.substeps, uniform),
                        chunk_size=chunk, shard=plan.shard, sidecar=sidecar,
                        store=store, progress=progress, desc="ida",
                        order=order)  # fmt: skip
    if buffers is None:  # not process 0: it assembles and writes the result
        return None
    wall_s = time.perf_counter() - t0
    return _assemble(plan, buffers, im_values, vals[1], wall_s, stacklevel)


def _assemble(plan, buffers, im_values, factor, wall_s, stacklevel) -> xr.Dataset:
    r, m = len(plan.records), plan.levels.size
    shape = (r, m) + tuple(a.values.size for a in plan.axes)
    dims = ("record", "level") + tuple(a.name for a in plan.axes)
    failed = buffers["failed"].reshape(shape)
    data = {}
    for k in MAP_VARIABLES:
        if k in buffers:
            v = np.where(failed, np.nan, buffers[k].reshape(shape))
            data[k] = (dims, v, dict(VAR_ATTRS[k]))
        else:
            data[k] = (dims, np.full(shape, np.nan), {**VAR_ATTRS[k], "note":
                       f"not applicable to system {plan.system.name!r}"})  # fmt: skip
    data["failed"] = (dims, failed, {"long_name": "the run failed (values are NaN)"})
    f = factor.reshape(shape)[(slice(None), slice(None)) + (0,) * len(plan.axes)]
    data["factor"] = (("record", "level"), f,
                      {"long_name": "amplitude factor level / IM(record)", "units": "1"})  # fmt: skip
    desc = im_description(plan.im, plan.period, plan.zeta)
    data["im_record"] = ("record", im_values,
                         {"long_name": f"{desc} of the record as recorded", "units": "g"})  # fmt: skip
    coords = {
        "record": ("record", plan.names),
        "level": ("level", plan.levels, {"long_name": desc, "units": "g"}),
        "record_sha256": ("record", [r.sha256() for r in plan.records]),
        "record_dt": ("record", [float(r.dt) for r in plan.records], {"units": "s"}),
        "record_n": ("record", [int(r.n) for r in plan.records]),
        **{a.name: (a.name, a.values, field_attrs(a.name)) for a in plan.axes},
    }
    ds = xr.Dataset(data, coords=coords)
    n_failed = int(failed.sum())
    ds.attrs = {
        **plan.fixed_attrs,
        "study": "ida",
        "im": plan.im,
        "im_definition": desc,
        "im_period": np.nan if plan.period is None else float(plan.period),
        "im_zeta": float(plan.zeta),
        "system": plan.system.name,
        "substeps": np.int32(plan.substeps),
        "max_dt": plan.max_dt,
        "records": json.dumps(plan.names),
        "tunnel_jax_version": version(),
        "created": now(),
        "wall_time_s": float(wall_s),
        "n_failed": np.int32(n_failed),
        "fingerprint": json.dumps(plan.fingerprint),
    }
    warn_failed(n_failed, failed.size, "IDA runs", f" (system {plan.system.name!r})",
                stacklevel=stacklevel)  # fmt: skip
    return ds
