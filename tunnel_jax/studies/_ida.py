"""Incremental dynamic analysis (multiple-stripe analysis): every record of a suite
scaled to a ladder of intensity levels, peaks for one design or a grid of designs,
in one batched call on the runner, with the records as an axis
(`studies._record_axis`: records of any lengths and sample intervals, each with the
RK4 substeps that the model's spectrum asks for its dt).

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
from jaxtyping import ArrayLike, Float

from ..ground._motion import G_RECORD, Record
from ..ground._spectrum import response_spectra
from ..model._params import Design, ParameterError, Structure
from ..runner._axes import Axis, parse_axis
from ..runner._result import stored_result
from ..runner._runner import label, warn_failed
from ..systems._model import SystemLike
from ._maps import MAP_VARIABLES, VAR_ATTRS
from ._plan import StudyPlan, record_coords
from ._record_axis import check_records, resolve_substeps, run_records


__all__ = ["IM_KINDS", "ida", "intensity_measures"]

#: The intensity measures: Sa(T, zeta) in g, or the peak ground acceleration in g.
IM_KINDS = ("sa", "pga")
MAX_POINTS = 4_000_000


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
    records: Sequence[Record],
    im: str = "sa",
    period: float | None = 2.0,
    zeta: float = 0.05,
) -> np.ndarray:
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
    down = np.flatnonzero(np.diff(v) <= 0)
    if down.size:
        j = int(down[0])
        raise ParameterError(
            f"levels[{j + 1}] = {v[j + 1]!r} does not exceed levels[{j}] = "
            f"{v[j]!r}: the levels must be strictly increasing."
        )
    return v


class _IdaPlan(StudyPlan):
    """The checked inputs of `ida` and its flat points."""

    study = "ida"

    def __init__(
        self,
        structure,
        design,
        records,
        levels,
        im,
        period,
        zeta,
        designs,
        system,
        substeps,
        chunk_size,
        shard,
        out,
    ):
        super().__init__(structure, design, system=system, substeps=substeps, out=out)
        self.names = check_records(records)
        self.records = list(records)
        self.levels = _check_levels(levels)
        period = float(design.T_is) if period is None else period
        self.im, self.period, self.zeta = _check_im(im, period, zeta)
        if (
            isinstance(designs, tuple)
            and len(designs) == 2
            and isinstance(designs[0], str)
        ):
            designs = [designs]
        self.axes = [
            parse_axis(f"designs[{i}]", a, structure, design, self.system)
            for i, a in enumerate(designs or [])
        ]
        ax_names = [a.name for a in self.axes]
        if len(set(ax_names)) != len(ax_names):
            raise ParameterError(f"designs repeat a field: {ax_names}.")
        r, m = len(self.records), self.levels.size
        n = r * m * int(np.prod([a.values.size for a in self.axes]))
        if n > MAX_POINTS:
            raise ParameterError(f"the IDA has {n} points, more than {MAX_POINTS}.")
        self.n_points = n
        self.chunking(n, chunk_size, shard)
        self.fix(ax_names)
        self.substeps = resolve_substeps(
            structure, design, self.records, self.axes, self.system, self.substeps_arg
        )
        self.fingerprint = self._fingerprint()

    def _fingerprint(self) -> dict:
        """Every argument that shapes the result (JSON, compared key by key when
        a store or file at `out` is reused)."""
        return {
            **self.base_fingerprint(),
            "substeps": [int(k) for k in self.substeps],
            "im": self.im,
            "im_period": None if self.period is None else float.hex(self.period),
            "im_zeta": float.hex(self.zeta),
            "levels": [float.hex(float(v)) for v in self.levels],
            "designs": [
                [a.name, [float.hex(float(v)) for v in a.values]] for a in self.axes
            ],
            "records": self.names,
            "record_sha256": [r.sha256() for r in self.records],
            "record_n": [int(r.n) for r in self.records],
            "record_dt": [float.hex(float(r.dt)) for r in self.records],
        }


def ida(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
    levels: Float[ArrayLike, " m"] | Sequence[float],
    *,
    im: str = "sa",
    period: float | None = None,
    zeta: float = 0.05,
    designs: Sequence[tuple[str, Float[ArrayLike, " k"] | Sequence[float]]]
    | None = None,
    system: SystemLike = "hmdi",
    substeps: int | str = "auto",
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
    - `substeps`: RK4 steps per record sample: `"auto"` (default) per record,
      from its dt and the model's spectrum over the design points; or an integer,
      refused where it is unstable (see `peaks`).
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
    plan = _IdaPlan(
        structure,
        design,
        records,
        levels,
        im,
        period,
        zeta,
        designs,
        system,
        substeps,
        chunk_size,
        shard,
        out,
    )

    def compute(store):
        im_values = intensity_measures(plan.records, plan.im, plan.period, plan.zeta)
        bad = ~(np.isfinite(im_values) & (im_values > 0))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ParameterError(
                f"record {plan.names[i]!r} has IM = {im_values[i]!r}: it cannot be "
                "scaled."
            )
        return _execute(plan, im_values, progress, store=store)

    return stored_result(plan.out, plan.fingerprint, compute)


def _execute(plan, im_values, progress, *, store=None):
    """Run every point of the plan in one runner call (written to `store`, in
    memory by default); the labelled Dataset, or None on a process other than 0 of a
    multi-process run with a store."""
    factors = plan.levels[None, :] / np.asarray(im_values, dtype=float)[:, None]
    t0 = time.perf_counter()
    buffers = run_records(
        plan.structure,
        plan.design,
        plan.records,
        factors,
        plan.axes,
        plan.system,
        plan.substeps,
        chunk_size=plan.chunk_size,
        shard=plan.shard,
        progress=progress,
        desc="ida",
        store=store,
    )
    if buffers is None:  # not process 0: it assembles and writes the result
        return None
    wall_s = time.perf_counter() - t0
    return _assemble(plan, buffers, im_values, factors, wall_s)


def _assemble(plan, buffers, im_values, factor, wall_s) -> xr.Dataset:
    desc = im_description(plan.im, plan.period, plan.zeta)
    record = Axis("record", np.arange(len(plan.records)))
    level = Axis("level", plan.levels)
    ds = label(buffers, (record, level, *plan.axes), VAR_ATTRS)
    for k in MAP_VARIABLES:
        if "note" in ds[k].attrs:
            ds[k].attrs["note"] = f"not applicable to system {plan.system.name!r}"
    ds["factor"] = (
        ("record", "level"),
        factor,
        {"long_name": "amplitude factor level / IM(record)", "units": "1"},
    )
    ds["im_record"] = (
        "record",
        im_values,
        {"long_name": f"{desc} of the record as recorded", "units": "g"},
    )
    ds = ds.assign_coords(
        **record_coords(plan.records, plan.names, plan.substeps),
        level=("level", plan.levels, {"long_name": desc, "units": "g"}),
    )
    n_failed = int(ds["failed"].values.sum())
    ds.attrs = {
        **plan.base_attrs(plan.fingerprint, wall_s, n_failed),
        "im": plan.im,
        "im_definition": desc,
        "im_period": np.nan if plan.period is None else float(plan.period),
        "im_zeta": float(plan.zeta),
        "records": json.dumps(plan.names),
    }
    warn_failed(
        n_failed, ds["failed"].size, "IDA runs", f" (system {plan.system.name!r})"
    )
    return ds
