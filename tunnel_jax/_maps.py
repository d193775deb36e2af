"""Performance maps over two parameters and steady-state frequency-response curves.

- `performance_map`: peak responses under one record on a grid over two fields of
  `Design` or `Structure` (Figs. 12-18), by `jax.vmap` of `peaks` inside one
  `jax.jit`, in chunks, optionally sharded over devices and resumable from disk;
- `performance_map_suite`: the same map under several records, with envelopes;
- `frequency_response`: steady-state peaks under a sin(Omega t) over a range of
  Omega (Figs. 8-9), independent runs (`sweep="none"`) or continued up/down sweeps.

Results are `xarray.Dataset`s; failed points are NaN and flagged, never filled.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.util
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr
from jaxtyping import Array, ArrayLike, Float

from ._solve import RK4, _abs_outputs, _finite, _make_peaks, _term, peaks
from ._systems import SYSTEMS, Model
from .ground._motion import Harmonic, Record
from .model._params import _UNITS, Design, ParameterError, Structure


__all__ = ["frequency_response", "performance_map", "performance_map_suite"]

#: Peak variables of a map, in the order they are stored.
MAP_VARIABLES: tuple[str, ...] = (
    "a_c_max_g",
    "u2_norm",
    "stroke_max",
    "u_h_max",
    "a_c_max",
    "u2_max",
)
_VAR_ATTRS = {
    "a_c_max": ("peak absolute content acceleration", "m/s^2"),
    "a_c_max_g": ("peak absolute content acceleration / g", "1"),
    "u2_max": ("peak frame displacement relative to the ground", "m"),
    "u2_norm": ("peak frame displacement / (2 l_x)", "1"),
    "stroke_max": ("peak isolator stroke |u2 - u1|", "m"),
    "u_h_max": ("peak HMD displacement", "m"),
}
_DESIGN_FIELDS = Design.field_names()
_STRUCTURE_FIELDS = Structure.field_names()
# Fields that a system does not read (an axis over them would give a constant map).
_IRRELEVANT = {
    "hmdi": frozenset(),
    "isolated": frozenset(_DESIGN_FIELDS) - {"T_is", "zeta_is"}
    | {"l_x_star", "l_y_star"},
    "fixed": frozenset(_DESIGN_FIELDS) | {"J2", "l_x_star", "l_y_star"},
}
# Names users may try that are not batchable fields, with the reason.
_NOT_BATCHABLE = {
    "system": "the system is static: pass system='fixed'|'isolated'|'hmdi'",
    "substeps": "substeps is a static integer: pass substeps=...",
    "record": "the record is an argument; use performance_map_suite for several",
    "dt": "the record's sample interval is not a parameter of the model",
    "name": "a record's name is a static label",
    "content": "the content case is a constructor: use Structure.content('c1'|'c2') "
    "or the fields m_c, x_c, y_c",
    "k_s": "k_s = K l_z is derived: use the axis 'K' or 'l_z'",
    "c_s": "c_s (Eq. 10) is derived: use the axis 'zeta_s'",
    "k_is": "k_is is calibrated from T_is (Eq. 17): use the axis 'T_is'",
    "c_is": "c_is is calibrated from zeta_is (Eq. 17): use the axis 'zeta_is'",
    "M_h": "M_h = eta_h (m2 + m_c) is derived: use the axis 'eta_h'",
    "M_I": "M_I = eta_I (m2 + m_c) is derived: use the axis 'eta_I'",
    "k_h": "k_h is calibrated from T_h (Eq. 19): use the axis 'T_h'",
    "c_h": "c_h is calibrated from zeta_h (Eq. 19): use the axis 'zeta_h'",
}
_REF_SUBSTEPS = 2  # the "fixed" system needs 2 for 0.1 % (see `peaks`)
_MAX_POINTS = 4_000_000
_TARGET_CHUNK = 1024  # larger chunks fall out of the CPU caches (measured)


# ------------------------------------------------------------------ utilities
def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _version() -> str:
    from . import __version__

    return __version__


def _anonymous(record: Record) -> Record:
    """The record without its (static) name, so that records of equal length share
    one compiled function."""
    return Record(record.accel, record.dt, name="record")


def _field_attrs(name: str) -> dict[str, str]:
    cls = Design if name in _DESIGN_FIELDS else Structure
    doc = {f.name: f.metadata.get("doc", name) for f in dataclasses.fields(cls)}[name]
    unit = _UNITS.get(name, "").strip() or "1"
    return {"long_name": doc.split(",")[0], "units": unit}


def _scalar_fields(module: eqx.Module, prefix: str) -> dict[str, float]:
    out = {}
    for f in dataclasses.fields(module):
        v = np.asarray(getattr(module, f.name))
        if v.ndim != 0:
            raise ParameterError(
                f"{type(module).__name__}.{f.name} has shape {v.shape}: the "
                "structure and design of a map or frequency response must hold "
                "scalars (the grid or the Omega axis is the batch)."
            )
        out[f"{prefix}.{f.name}"] = float(v)
    return out


def _with_fields(structure: Structure, design: Design, values: dict[str, Any]):
    s_changes = {k: v for k, v in values.items() if k in _STRUCTURE_FIELDS}
    d_changes = {k: v for k, v in values.items() if k in _DESIGN_FIELDS}
    if s_changes:
        structure = structure.replace(**s_changes)
    if d_changes:
        design = design.replace(**d_changes)
    return structure, design


def _peak_dict(pk) -> dict[str, Array]:
    out = {k: getattr(pk, k) for k in MAP_VARIABLES if getattr(pk, k) is not None}
    out["failed"] = pk.failed
    return out


def _netcdf_engine() -> str:
    if importlib.util.find_spec("h5netcdf") and importlib.util.find_spec("h5py"):
        return "h5netcdf"
    return "scipy"  # pragma: no cover - fallback when h5py is absent


def _write_netcdf(ds: xr.Dataset, path: Path) -> None:
    """Write atomically: a temporary file next to `path`, then rename."""
    tmp = path.with_name(path.name + ".tmp")
    ds.to_netcdf(tmp, engine=_netcdf_engine())
    os.replace(tmp, path)


def _read_netcdf(path: Path) -> xr.Dataset:
    with xr.open_dataset(path, engine=_netcdf_engine()) as ds:
        return ds.load()


def _progress_bar(progress, total: int, desc: str):
    """A callable `update(n_points)` and a `close()`; tqdm when progress is True."""
    if callable(progress):
        state = {"done": 0}

        def update(n):
            state["done"] += n
            progress(state["done"], total)

        return update, lambda: None
    if not progress:
        return (lambda n: None), (lambda: None)
    try:
        from tqdm.auto import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        warnings.warn("tqdm is not installed: no progress bar.", stacklevel=3)
        return (lambda n: None), (lambda: None)
    bar = tqdm(total=total, desc=desc, unit="pt", leave=False)
    return bar.update, bar.close


# ---------------------------------------------------------------- validation
class _Axis(NamedTuple):
    name: str
    values: np.ndarray


def _known_fields() -> str:
    return (
        f"Design: {', '.join(_DESIGN_FIELDS)}; "
        f"Structure: {', '.join(_STRUCTURE_FIELDS)}"
    )


def _parse_axis(which: str, axis, structure, design, system) -> _Axis:
    if (
        not isinstance(axis, tuple | list)
        or len(axis) != 2
        or not isinstance(axis[0], str)
    ):
        raise ParameterError(
            f"{which} must be a pair (field_name, values), e.g. "
            f"('T_h', np.linspace(0.5, 3.0, 41)); got {axis!r:.80}."
        )
    name, values = axis
    name = name.removeprefix("design.").removeprefix("structure.")
    if name in _NOT_BATCHABLE:
        raise ParameterError(
            f"{which} = {name!r} is not a batchable field: {_NOT_BATCHABLE[name]}."
        )
    if name not in _DESIGN_FIELDS and name not in _STRUCTURE_FIELDS:
        raise ParameterError(
            f"{which} = {name!r} is not a field of Design or Structure. Known "
            f"fields: {_known_fields()}."
        )
    if name in _IRRELEVANT[system]:
        raise ParameterError(
            f"{which} = {name!r} does not enter system {system!r}, so the map "
            "would be constant along it; choose another field or system='hmdi'."
        )
    try:
        v = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"{which} ({name}): values are not numbers ({e}).") from e
    if v.ndim != 1:
        raise ParameterError(
            f"{which} ({name}): values must be 1-D, got shape {v.shape}."
        )
    if v.size == 0:
        raise ParameterError(f"{which} ({name}): the axis is empty (no values).")
    bad = np.flatnonzero(~np.isfinite(v))
    if bad.size:
        raise ParameterError(
            f"{which} ({name}): value {int(bad[0])} is {float(v[bad[0]])!r}; all values "
            "must be finite."
        )
    step = np.flatnonzero(np.diff(v) <= 0)
    if step.size:
        i = int(step[0])
        raise ParameterError(
            f"{which} ({name}): values must be strictly increasing, but value {i + 1} "
            f"({float(v[i + 1])!r}) follows {float(v[i])!r}."
        )
    try:  # the field's own range check, at both ends of the axis
        _with_fields(structure, design, {name: np.array([v[0], v[-1]])})
    except ParameterError as e:
        raise ParameterError(f"{which} ({name}) runs out of range: {e}") from e
    return _Axis(name, v)


def _check_common(structure, design, record, system, substeps):
    if not isinstance(structure, Structure):
        raise ParameterError(f"structure must be a Structure, got {type(structure)}.")
    if not isinstance(design, Design):
        raise ParameterError(f"design must be a Design, got {type(design)}.")
    if not isinstance(record, Record):
        raise ParameterError(
            f"record must be a tunnel_jax.Record, got {type(record).__name__}."
        )
    if system not in SYSTEMS:
        raise ParameterError(
            f"system = {system!r} is unknown: use one of {', '.join(SYSTEMS)}."
        )
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1.")
    if np.asarray(record.accel).ndim != 1:
        raise ParameterError("record must hold one accelerogram (1-D accel).")


# -------------------------------------------------------------- jitted cores
# The fixed parameters and the record are compile-time constants of each map's jitted
# function (one compile per map, shared by its chunks): XLA then folds what they fix
# (zeta_h = 0, psi = 0, n = 1, ...), about 3x faster per step than traced parameters.
_COMPILED: dict = {}
_COMPILED_MAX = 16


def _grid_peaks(structure, design, record, values, names, system, substeps):
    """Peaks at the points `values` (a tuple of equal-length 1-D arrays, one per
    name in `names`), by vmap in one jitted call; with no names, one run."""
    key = (id(structure), id(design), id(record), names, system, substeps)
    hit = _COMPILED.get(key)
    if (
        hit is None
        or hit[0] is not structure
        or hit[1] is not design
        or hit[2] is not record
    ):

        def one(*vals):
            s, d = _with_fields(structure, design, dict(zip(names, vals, strict=True)))
            return _peak_dict(peaks(s, d, record, system, substeps=substeps))

        fn = jax.jit(jax.vmap(one) if names else one)
        while len(_COMPILED) >= _COMPILED_MAX:
            _COMPILED.pop(next(iter(_COMPILED)))
        hit = _COMPILED[key] = (structure, design, record, fn)
    return hit[3](*values) if names else hit[3]()


def _mesh_sharding():
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()), ("grid",))
    return NamedSharding(mesh, PartitionSpec("grid")), NamedSharding(
        mesh, PartitionSpec()
    )


# ------------------------------------------------------------------ the plan
@dataclasses.dataclass
class _MapPlan:
    structure: Structure
    design: Design
    record: Record
    x: _Axis
    y: _Axis
    system: str
    substeps: int
    chunk_size: int
    out: Path | None
    shard: bool
    progress: Any
    fixed_attrs: dict[str, float]
    fingerprint: dict[str, Any]

    @property
    def n_points(self) -> int:
        return self.x.values.size * self.y.values.size

    @property
    def partial(self) -> Path | None:
        return (
            None
            if self.out is None
            else self.out.with_name(self.out.name + ".partial.npz")
        )


def _plan_map(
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
) -> _MapPlan:
    """Validate everything and fix the work; nothing is computed or written."""
    _check_common(structure, design, record, system, substeps)
    substeps = int(substeps)
    s_attrs = _scalar_fields(structure, "structure")
    d_attrs = _scalar_fields(design, "design")
    ax = _parse_axis("x", x, structure, design, system)
    ay = _parse_axis("y", y, structure, design, system)
    if ax.name == ay.name:
        raise ParameterError(
            f"x and y are the same field {ax.name!r}: choose two different fields."
        )
    n = ax.values.size * ay.values.size
    if not (isinstance(max_points, int | float) and max_points >= 1):
        raise ParameterError(f"max_points = {max_points!r} must be a number >= 1.")
    if n > max_points:
        raise ParameterError(
            f"the grid has {ax.values.size} x {ay.values.size} = {n} points, more "
            f"than max_points = {int(max_points)}; use fewer values or raise "
            "max_points."
        )
    if chunk_size is None:
        n_chunks = math.ceil(n / _TARGET_CHUNK)
        chunk_size = math.ceil(n / n_chunks)
    elif (
        isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1
    ):
        raise ParameterError(f"chunk_size = {chunk_size!r} must be an integer >= 1.")
    chunk_size = min(int(chunk_size), n)
    if shard:
        n_dev = len(jax.devices())
        chunk_size = math.ceil(chunk_size / n_dev) * n_dev
    if out is not None:
        out = Path(out)
        if not out.parent.is_dir():
            raise ParameterError(f"out = {str(out)!r}: folder {out.parent} not found.")
        if out.is_dir():
            raise ParameterError(f"out = {str(out)!r} is a folder, not a file name.")
    fixed = {k: v for k, v in {**d_attrs, **s_attrs}.items()
             if k.split(".", 1)[1] not in (ax.name, ay.name)}  # fmt: skip
    fingerprint = {
        "tunnel_jax_version": _version(),
        "system": system,
        "substeps": substeps,
        "x": [ax.name, ax.values.tolist()],
        "y": [ay.name, ay.values.tolist()],
        **{k: float.hex(v) for k, v in fixed.items()},
        "record_name": record.name,
        "record_sha256": record.sha256(),
        "record_n": int(record.n),
        "record_dt": float(record.dt),
        "ref_substeps": _REF_SUBSTEPS,
    }
    return _MapPlan(
        structure, design, record, ax, ay, system, substeps, chunk_size, out, shard,
        progress, fixed, fingerprint,
    )  # fmt: skip


def _fingerprint_diff(stored: dict, wanted: dict) -> list[str]:
    keys = sorted(set(stored) | set(wanted))
    return [k for k in keys if stored.get(k) != wanted.get(k)]


# --------------------------------------------------------------- resumption
def _load_partial(plan: _MapPlan):
    """Completed points from a sidecar of an interrupted run (or None)."""
    path = plan.partial
    if path is None or not path.exists():
        return None
    with np.load(path, allow_pickle=False) as z:
        stored = json.loads(str(z["fingerprint"]))
        diff = _fingerprint_diff(stored, plan.fingerprint)
        if diff:
            raise ParameterError(
                f"{path} holds an interrupted map with different arguments "
                f"(they differ in: {', '.join(diff)}); rerun with the same "
                "arguments to resume it, or delete the file to start afresh."
            )
        return {k: z[k].copy() for k in z.files if k != "fingerprint"}


def _save_partial(plan: _MapPlan, buffers: dict[str, np.ndarray]) -> None:
    path = plan.partial
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, fingerprint=np.array(json.dumps(plan.fingerprint)), **buffers)
    os.replace(tmp, path)


# ---------------------------------------------------------------- execution
def _run_grid(plan: _MapPlan) -> tuple[dict[str, np.ndarray], int]:
    """Peaks at every grid point, flat (ij order); resumes from the sidecar."""
    X, Y = np.meshgrid(plan.x.values, plan.y.values, indexing="ij")
    fx, fy = X.ravel(), Y.ravel()
    n = fx.size
    buffers = _load_partial(plan)
    if buffers is None:
        buffers = {"done": np.zeros(n, dtype=bool), "failed": np.zeros(n, bool)}
        buffers.update({k: np.full(n, np.nan) for k in MAP_VARIABLES})
    todo = np.flatnonzero(~buffers["done"])
    names = (plan.x.name, plan.y.name)
    statics = (plan.structure, plan.design, _anonymous(plan.record))
    if plan.shard:
        grid_sharding, replicated = _mesh_sharding()
        statics = jax.device_put(statics, replicated)
    update, close = _progress_bar(plan.progress, n, f"map {plan.record.name}")
    update(n - todo.size)
    n_calls = 0
    try:
        for start in range(0, todo.size, plan.chunk_size):
            idx = todo[start : start + plan.chunk_size]
            padded = np.concatenate([idx, np.full(plan.chunk_size - idx.size, idx[-1])])
            vals = (jnp.asarray(fx[padded]), jnp.asarray(fy[padded]))
            if plan.shard:
                vals = jax.device_put(vals, grid_sharding)
            res = _grid_peaks(*statics, vals, names, plan.system, plan.substeps)
            res = jax.device_get(res)
            n_calls += 1
            for k, v in res.items():
                buffers[k][idx] = np.asarray(v)[: idx.size]
            buffers["done"][idx] = True
            if plan.partial is not None:
                _save_partial(plan, buffers)
            update(idx.size)
    finally:
        close()
    return buffers, n_calls


def _references(plan: _MapPlan) -> dict[str, xr.DataArray]:
    """The non-isolated and isolated-only reference levels (Sect. 5.3).

    They vary along an axis only where that axis enters the reference system.
    """
    out = {}
    for system, keys in (
        ("fixed", ("a_c_max_g",)),
        ("isolated", ("a_c_max_g", "u2_norm")),
    ):
        axes = [a for a in (plan.x, plan.y) if a.name not in _IRRELEVANT[system]]
        if len(axes) == 2:
            grids = np.meshgrid(axes[0].values, axes[1].values, indexing="ij")
        else:
            grids = [a.values for a in axes]
        shape = grids[0].shape if grids else ()
        vals = tuple(jnp.asarray(g.ravel()) for g in grids)
        res = _grid_peaks(
            plan.structure, plan.design, _anonymous(plan.record), vals,
            tuple(a.name for a in axes), system, max(_REF_SUBSTEPS, plan.substeps),
        )  # fmt: skip
        failed = np.asarray(res["failed"]).reshape(shape)
        if failed.any():
            warnings.warn(
                f"{int(failed.sum())} run(s) of the {system!r} reference system "
                f"failed under {plan.record.name!r}; their levels are NaN.",
                RuntimeWarning,
                stacklevel=4,
            )
        dims = tuple(a.name for a in axes)
        for k in keys:
            v = np.where(failed, np.nan, np.asarray(res[k]).reshape(shape))
            long_name, units = _VAR_ATTRS[k]
            out[f"ref_{system}_{k}"] = xr.DataArray(
                v, dims=dims, attrs={"long_name": f"{long_name}, {system} system",
                                     "units": units}
            )  # fmt: skip
    return out


def _minima(ds: xr.Dataset, x: str, y: str) -> dict[str, xr.DataArray]:
    out = {}
    for k in ("a_c_max_g", "u2_norm"):
        v = ds[k].values
        ok = np.isfinite(v)
        if ok.any():
            i, j = np.unravel_index(np.nanargmin(np.where(ok, v, np.nan)), v.shape)
            m, ax, ay = float(v[i, j]), float(ds[x].values[i]), float(ds[y].values[j])
        else:
            m = ax = ay = np.nan
        out[f"min_{k}"] = xr.DataArray(m, attrs={**ds[k].attrs, "note": "grid minimum"
                                                 " over points that did not fail"})  # fmt: skip
        out[f"argmin_{k}_{x}"] = xr.DataArray(ax, attrs=ds[x].attrs)
        out[f"argmin_{k}_{y}"] = xr.DataArray(ay, attrs=ds[y].attrs)
    return out


def _assemble(plan: _MapPlan, buffers, wall_s: float) -> xr.Dataset:
    nx, ny = plan.x.values.size, plan.y.values.size
    n = nx * ny
    failed = buffers["failed"][:n].reshape(nx, ny)
    dims = (plan.x.name, plan.y.name)
    coords = {
        plan.x.name: (plan.x.name, plan.x.values, _field_attrs(plan.x.name)),
        plan.y.name: (plan.y.name, plan.y.values, _field_attrs(plan.y.name)),
    }
    data = {}
    for k in MAP_VARIABLES:
        v = np.where(failed, np.nan, buffers[k][:n].reshape(nx, ny))
        long_name, units = _VAR_ATTRS[k]
        attrs = {"long_name": long_name, "units": units}
        if np.all(np.isnan(buffers[k])) and not failed.all():
            attrs["note"] = f"not applicable to system {plan.system!r}"
        data[k] = (dims, v, attrs)
    data["failed"] = (dims, failed, {"long_name": "the run failed (values are NaN)"})
    ds = xr.Dataset(data, coords=coords)
    ds = ds.assign(_references(plan))
    ds = ds.assign(_minima(ds, *dims))
    rec = plan.record
    ds.attrs = {
        **plan.fixed_attrs,
        "system": plan.system,
        "substeps": np.int32(plan.substeps),
        "ref_substeps": np.int32(max(_REF_SUBSTEPS, plan.substeps)),
        "record_name": rec.name,
        "record_sha256": rec.sha256(),
        "record_dt": float(rec.dt),
        "record_n": np.int32(rec.n),
        "tunnel_jax_version": _version(),
        "created": _now(),
        "wall_time_s": float(wall_s),
        "n_failed": np.int32(failed.sum()),
        "fingerprint": json.dumps(plan.fingerprint),
    }
    if failed.any():
        warnings.warn(
            f"{int(failed.sum())} of {n} map points failed under {rec.name!r} "
            f"(system {plan.system!r}); they are NaN and flagged in 'failed'.",
            RuntimeWarning,
            stacklevel=3,
        )
    return ds


def _cached(plan_out: Path | None, fingerprint: dict) -> xr.Dataset | None:
    """A finished map at `out` with the same arguments, or None; refuses to
    overwrite a different one."""
    if plan_out is None or not plan_out.exists():
        return None
    try:
        ds = _read_netcdf(plan_out)
        stored = json.loads(ds.attrs["fingerprint"])
    except Exception as e:
        raise ParameterError(
            f"out = {str(plan_out)!r} exists and is not a tunnel_jax map ({e}); "
            "remove it or choose another path."
        ) from e
    diff = _fingerprint_diff(stored, fingerprint)
    if diff:
        raise ParameterError(
            f"out = {str(plan_out)!r} holds a map with different arguments (they "
            f"differ in: {', '.join(diff)}); remove it or choose another path."
        )
    return ds


def _execute(plan: _MapPlan) -> xr.Dataset:
    cached = _cached(plan.out, plan.fingerprint)
    if cached is not None:
        return cached
    t0 = time.perf_counter()
    buffers, _ = _run_grid(plan)
    ds = _assemble(plan, buffers, time.perf_counter() - t0)
    if plan.out is not None:
        _write_netcdf(ds, plan.out)
        plan.partial.unlink(missing_ok=True)
    return ds


# ------------------------------------------------------------------ public
def performance_map(
    structure: Structure,
    design: Design,
    record: Record,
    x: tuple[str, Float[ArrayLike, " nx"]],
    y: tuple[str, Float[ArrayLike, " ny"]],
    *,
    system: str = "hmdi",
    substeps: int = 1,
    chunk_size: int | None = None,
    out: str | os.PathLike | None = None,
    progress: bool | Callable[[int, int], None] = True,
    shard: bool = False,
    max_points: int = _MAX_POINTS,
) -> xr.Dataset:
    """Peak responses under one record on a grid over two parameters (Figs. 12-18).

    Every point runs `tunnel_jax.peaks` (fixed-step RK4, running peaks); the grid
    is flattened and computed by `jax.vmap` inside one `jax.jit`, `chunk_size`
    points per call (the last chunk is padded with a repeated point, so every call
    has the same shape and compiles once). All arguments are checked before
    anything is computed or written.

    Multi-GPU use: with `shard=True` each chunk's flat grid axis is split over all
    `jax.devices()` through a `NamedSharding` on a 1-D mesh ("grid"), and the
    chunk is padded to a multiple of the device count. The points are
    independent, so no communication happens until the peaks are gathered. Pick
    `chunk_size` as a multiple of the device count large enough to fill them.

    **Arguments:**

    - `structure`, `design`: the fixed parameters (scalar fields).
    - `record`: the ground motion, a `Record`.
    - `x`, `y`: `(field_name, values)`: a field of `Design` or `Structure` (e.g.
      `("T_h", np.linspace(0.5, 3.0, 41))`, `"eta_I"`, `"beta"`, `"u_y"`, `"T_is"`,
      `"m_c"`) and its strictly increasing, finite, in-range values.
    - `system`: `"hmdi"`, `"isolated"` or `"fixed"`.
    - `substeps`: RK4 steps per record sample (see `peaks`).
    - `chunk_size`: points per jitted call; default the grid in near-equal
      chunks of at most 1024 (on a CPU larger chunks run slower per point; on a
      GPU pass a large one, e.g. the whole grid).
    - `out`: a netCDF path. Completed points go to `<out>.partial.npz` after every
      chunk; a rerun with the same arguments resumes from it (it refuses one made
      with other arguments) and renames the result to `out` at the end. An `out`
      that already holds this map is read back instead of recomputed.
    - `progress`: a tqdm bar if True, or a callable `progress(done, total)` called
      at the start and after every chunk with the number of finished points.
    - `shard`: split each chunk over all devices (see above).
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
    plan = _plan_map(
        structure, design, record, x, y, system=system, substeps=substeps,
        chunk_size=chunk_size, out=out, progress=progress, shard=shard,
        max_points=max_points,
    )  # fmt: skip
    return _execute(plan)


def performance_map_suite(
    structure: Structure,
    design: Design,
    records: Sequence[Record],
    x: tuple[str, Float[ArrayLike, " nx"]],
    y: tuple[str, Float[ArrayLike, " ny"]],
    *,
    out: str | os.PathLike | None = None,
    **kwargs,
) -> xr.Dataset:
    """`performance_map` under several records, stacked along a `record` dim.

    **Arguments:**

    - `structure`, `design`, `x`, `y`: as for `performance_map`.
    - `records`: a non-empty sequence of `Record`s with distinct names.
    - `out`: a netCDF path for the stacked result; each record's map is kept
      resumable in `<out>.<i>.nc` (and its sidecar) until the suite is complete.
    - `**kwargs`: `system`, `substeps`, `chunk_size`, `progress`, `shard`,
      `max_points`, as for `performance_map`.

    **Returns:** an `xarray.Dataset` with dims `(record, x name, y name)` (record
    names as the coordinate, with `record_sha256`, `record_dt`, `record_n` over
    it), every variable of `performance_map` per record, and the envelopes
    `<var>_max_over_records` and `<var>_mean_over_records` of each peak variable
    (NaN where a record failed at that point) and `failed_any_record`.
    """
    if isinstance(records, Record) or not isinstance(records, Sequence):
        raise ParameterError("records must be a list of Records.")
    if not records:
        raise ParameterError("records is empty: give at least one Record.")
    for i, r in enumerate(records):
        if not isinstance(r, Record):
            raise ParameterError(f"records[{i}] is a {type(r).__name__}, not a Record.")
    names = [r.name for r in records]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(
            f"records have duplicate names {dup}: give each a distinct name "
            "(Record(..., name=...))."
        )
    unknown = sorted(set(kwargs) - {"system", "substeps", "chunk_size", "progress",
                                    "shard", "max_points"})  # fmt: skip
    if unknown:
        raise ParameterError(f"performance_map_suite got unknown arguments {unknown}.")
    defaults = dict(system="hmdi", substeps=1, chunk_size=None, progress=True,
                    shard=False, max_points=_MAX_POINTS)  # fmt: skip
    opts = {**defaults, **kwargs}
    out = None if out is None else Path(out)
    plans = [
        _plan_map(
            structure,
            design,
            r,
            x,
            y,
            out=None if out is None else out.with_name(f"{out.name}.{i}.nc"),
            **opts,
        )  # fmt: skip
        for i, r in enumerate(records)
    ]
    suite_fp = {"suite": [p.fingerprint for p in plans]}
    cached = _cached(out, suite_fp)
    if cached is not None:
        return cached
    maps = [_execute(p) for p in plans]
    per_record = ("record_sha256", "record_dt", "record_n", "created", "wall_time_s",
                  "n_failed", "fingerprint", "record_name")  # fmt: skip
    extra = {k: ("record", [m.attrs[k] for m in maps]) for k in per_record
             if k not in ("record_name", "fingerprint")}  # fmt: skip
    stripped = [m.drop_attrs(deep=False) for m in maps]
    ds = xr.concat(stripped, dim="record", data_vars="all", coords="minimal",
                   compat="equals", join="exact")  # fmt: skip
    ds = ds.assign_coords(record=("record", names), **extra)
    for k in MAP_VARIABLES:
        long_name, units = _VAR_ATTRS[k]
        ds[f"{k}_max_over_records"] = (
            ds[k]
            .max("record", skipna=False)
            .assign_attrs(long_name=f"{long_name}, maximum over records", units=units)
        )
        ds[f"{k}_mean_over_records"] = (
            ds[k]
            .mean("record", skipna=False)
            .assign_attrs(long_name=f"{long_name}, mean over records", units=units)
        )
    ds["failed_any_record"] = ds["failed"].any("record")
    attrs = {k: v for k, v in maps[0].attrs.items() if k not in per_record}
    ds.attrs = {**attrs, "records": json.dumps(names), "created": _now(),
                "fingerprint": json.dumps(suite_fp)}  # fmt: skip
    if out is not None:
        _write_netcdf(ds, out)
        for p in plans:
            p.out.unlink(missing_ok=True)
    return ds


# ------------------------------------------------------- frequency response
def _linear_matrices(model: Model) -> dict[str, np.ndarray]:
    """M, C, K, r of the linear(ised) system as numpy; for the HMDI the hysteretic
    part is replaced by its initial tangent k_h (1 - psi) A (z ~ A Delta_h / u_y)."""
    m = {k: np.asarray(v, dtype=float) for k, v in model.matrices().items()}
    if model.system == "hmdi":
        c, d = model.coefficients(), model.design
        k_nl = float(c.k_h * (1 - d.psi) * d.A)
        m["K"] = m["K"] + k_nl * np.outer(m["b"], m["b"])
    return m


def _linear_a_c(model: Model, omegas: np.ndarray, a: float) -> np.ndarray:
    """Complex amplitude of a_c under a e^{i Omega t} from the linear system."""
    m = _linear_matrices(model)
    y_c = float(model.structure.y_c)
    iu = 0 if model.system == "fixed" else 3
    out = np.empty(omegas.shape, dtype=complex)
    for i, w in enumerate(omegas):
        Q = np.linalg.solve(m["K"] - w**2 * m["M"] + 1j * w * m["C"], -m["r"] * a)
        out[i] = -(w**2) * (Q[iu] - y_c * Q[2]) + a
    return out


def _slowest_decay(model: Model) -> float:
    """The smallest decay rate -Re(lambda) of the linear(ised) system (1/s)."""
    m = _linear_matrices(model)
    n = m["M"].shape[0]
    Minv = np.linalg.inv(m["M"])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ m["K"], -Minv @ m["C"]]])
    return float(np.min(-np.linalg.eigvals(A).real))


def _isolated_resonance(structure: Structure, design: Design) -> tuple[float, float]:
    """(Omega of the peak of |a_c / a| of the isolated-only frame, the undamped
    natural frequency of its isolation mode), rad/s."""
    model = Model(structure, design, "isolated")
    m = _linear_matrices(model)
    w_n = float(
        np.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(m["M"], m["K"])).real))
    )
    f = lambda w: float(np.abs(_linear_a_c(model, np.array([w]), 1.0))[0])
    grid = np.linspace(0.3 * w_n, 1.7 * w_n, 281)
    vals = np.abs(_linear_a_c(model, grid, 1.0))
    i = int(np.clip(np.argmax(vals), 1, grid.size - 2))
    lo, hi = grid[i - 1], grid[i + 1]
    g = (math.sqrt(5) - 1) / 2
    for _ in range(80):  # golden-section search for the maximum
        c1, c2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if f(c1) > f(c2):
            hi = c2
        else:
            lo = c1
    return 0.5 * (lo + hi), w_n


def _harmonic_point(dyn, y0, Omega, a, n, p, m):
    """RK4 for 2p periods of n steps from y0, measuring peaks over periods
    [p - m, p] (first) and [2p - m, 2p] (second), in one loop (one compile).

    The forcing's phase is taken modulo the period, so the time never grows.
    Returns (first peaks, second peaks, final y).
    """
    ground = Harmonic(Omega, a)
    term = _term(dyn, ground)
    solver = RK4()
    h = 2 * jnp.pi / Omega / n
    lo1, hi1, lo2, hi2 = (p - m) * n, p * n, (2 * p - m) * n, 2 * p * n
    zero = _abs_outputs(dyn, y0, 0.0)
    zero = {k: jnp.zeros_like(v) for k, v in zero.items()}

    def body(k, carry):
        y, r1, r2 = carry
        t0 = (k % n) * h
        y, _, _, _, _ = solver.step(term, t0, t0 + h, y, None, None, False)
        new = _abs_outputs(dyn, y, ground.acceleration(t0 + h))
        in1 = (k + 1 >= lo1) & (k + 1 <= hi1)
        in2 = k + 1 >= lo2
        # jnp.maximum propagates a NaN, so a blow-up cannot hide.
        r1 = {q: jnp.where(in1, jnp.maximum(r1[q], new[q]), r1[q]) for q in r1}
        r2 = {q: jnp.where(in2, jnp.maximum(r2[q], new[q]), r2[q]) for q in r2}
        return y, r1, r2

    y, r1, r2 = jax.lax.fori_loop(0, hi2, body, (y0, zero, zero))
    return r1, r2, y


@eqx.filter_jit
def _frequency_core(model, omegas, a, n_per, periods, order, measure, continued):
    """Harmonic peaks at every Omega: independent runs from rest (vmap), or, if
    `continued`, a scan over the Omegas in `order` (a traced permutation, so up and
    down sweeps share one compile), each from the previous final state."""
    dyn = model.prepare()
    y0 = model.equilibrium()
    if not continued:
        one = lambda w, n, p: _harmonic_point(dyn, y0, w, a, n, p, measure)
        r1, r2, y = jax.vmap(one)(omegas, n_per, periods)
        ok = jax.vmap(_finite)(y)
    else:

        def body(y, xs):
            w, n, p = xs
            r1, r2, y = _harmonic_point(dyn, y, w, a, n, p, measure)
            return y, (r1, r2, _finite(y))

        xs = (omegas[order], n_per[order], periods[order])
        _, out = jax.lax.scan(body, y0, xs)
        # Back to the order of `omegas`.
        r1, r2, ok = jax.tree.map(lambda v: jnp.zeros_like(v).at[order].set(v), out)
    failed = ~(ok & jax.vmap(_finite)(r2))
    return r1, r2, failed


def frequency_response(
    structure: Structure,
    design: Design,
    omegas: Float[ArrayLike, " n"],
    *,
    systems: Sequence[str] = ("isolated", "hmdi"),
    a: float = 0.981,
    sweep: str = "none",
    settle_time: float | None = None,
    measure_periods: int = 4,
    h_max: float = 0.004,
    steps_per_period: int = 256,
    rtol: float = 1e-3,
    max_settle_time: float = 600.0,
) -> xr.Dataset:
    """Steady-state peak responses under xdd_G = a sin(Omega t) (Figs. 8-9).

    Fixed-step RK4 with an integer number of steps per period (h <= `h_max`, at
    least `steps_per_period` steps) runs for a settle time, then the peaks are the
    maxima over the last `measure_periods` periods. The default settle time covers
    the decay of the slowest mode of the linear(ised) system to `rtol` twice over
    (at least 40 s and 20 periods). Every run is repeated twice as long; where the
    peaks a_c_max or u2_max of the two differ by more than `rtol` the point is
    flagged `unsettled` (the longer run's peaks are reported). u_h_max is checked
    apart, in `u_h_unsettled`: with psi = 0 nothing restores the HMD's mean
    position, so it may ratchet slowly while a_c and u2 are steady. The peaks are sampled at the steps, which
    underestimates a smooth peak by at most (pi / steps per period)^2 / 2.

    `sweep="none"` runs every Omega from rest in static equilibrium (one jitted
    `jax.vmap` over Omega per system). `"up"` and `"down"` continue each Omega from
    the previous one's final state (a `lax.scan` over increasing or decreasing
    Omega), which reveals the jumps of the nonlinear response.

    **Arguments:**

    - `structure`, `design`: the parameters (scalar fields).
    - `omegas`: strictly increasing circular frequencies (rad/s), > 0.
    - `systems`: any of `"fixed"`, `"isolated"`, `"hmdi"`.
    - `a`: the amplitude of the ground acceleration (m/s^2), > 0; default 0.1 g.
    - `sweep`: `"none"`, `"up"` or `"down"`.
    - `settle_time`: override the settle time (s).
    - `measure_periods`, `h_max`, `steps_per_period`: measuring window and step.
    - `rtol`: the settling tolerance.
    - `max_settle_time`: the longest default settle time (s).

    **Returns:** an `xarray.Dataset` with dims `(system, Omega)`: `a_c_max`,
    `a_c_max_g`, `u2_max`, `u2_norm`, `stroke_max`, `u_h_max` (NaN where a system
    has no such output or a run failed), `failed` (non-finite), `unsettled`,
    `u_h_unsettled`,
    `settle_time` (s, to the end of the first measurement), and `isolated_resonance`, the Omega (rad/s) of the
    peak of the exact linear |a_c / a| of the isolated-only frame (also an
    attribute, with `isolated_natural_frequency`). Warns if any point failed or
    did not settle.
    """
    if not isinstance(structure, Structure):
        raise ParameterError(f"structure must be a Structure, got {type(structure)}.")
    if not isinstance(design, Design):
        raise ParameterError(f"design must be a Design, got {type(design)}.")
    attrs = {
        **_scalar_fields(design, "design"),
        **_scalar_fields(structure, "structure"),
    }
    try:
        w = np.asarray(omegas, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ParameterError(f"omegas are not numbers ({e}).") from e
    if w.ndim != 1 or w.size == 0:
        raise ParameterError(f"omegas must be a non-empty 1-D array, got {w.shape}.")
    bad = np.flatnonzero(~(np.isfinite(w) & (w > 0)))
    if bad.size:
        raise ParameterError(
            f"omegas[{int(bad[0])}] = {float(w[bad[0]])!r} rad/s is out of range: it must "
            "be > 0 and finite."
        )
    if np.any(np.diff(w) <= 0):
        raise ParameterError("omegas must be strictly increasing.")
    if isinstance(systems, str):
        systems = (systems,)
    systems = tuple(systems)
    if (
        not systems
        or any(s not in SYSTEMS for s in systems)
        or len(set(systems)) < len(systems)
    ):
        raise ParameterError(
            f"systems = {systems!r}: give distinct names among {', '.join(SYSTEMS)}."
        )
    if sweep not in ("none", "up", "down"):
        raise ParameterError(
            f"sweep = {sweep!r} is unknown: use 'none', 'up' or 'down'."
        )
    a = float(a)
    if not (math.isfinite(a) and a > 0):
        raise ParameterError(f"a = {a!r} m/s^2 is out of range: it must be > 0.")
    for name, v in (("h_max", h_max), ("rtol", rtol), ("max_settle_time",
                                                        max_settle_time)):  # fmt: skip
        if not (math.isfinite(float(v)) and float(v) > 0):
            raise ParameterError(f"{name} = {v!r} is out of range: it must be > 0.")
    for name, v in (("measure_periods", measure_periods),
                    ("steps_per_period", steps_per_period)):  # fmt: skip
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise ParameterError(f"{name} = {v!r} must be an integer >= 1.")
    if settle_time is not None and not (
        math.isfinite(float(settle_time)) and float(settle_time) > 0
    ):
        raise ParameterError(f"settle_time = {settle_time!r} s must be > 0.")
    measure_periods = int(measure_periods)

    period = 2 * np.pi / w
    n_per = np.maximum(int(steps_per_period), np.ceil(period / h_max)).astype(np.int64)
    keys = ("a_c_max", "a_c_max_g", "u2_max", "u2_norm", "stroke_max", "u_h_max")
    data = {k: np.full((len(systems), w.size), np.nan) for k in keys}
    failed = np.zeros((len(systems), w.size), dtype=bool)
    unsettled = np.zeros((len(systems), w.size), dtype=bool)
    u_h_unsettled = np.zeros((len(systems), w.size), dtype=bool)
    settle = np.zeros((len(systems), w.size))
    for i, system in enumerate(systems):
        model = Model(structure, design, system)
        if settle_time is None:
            sigma = _slowest_decay(model)
            t_s = 2 * math.log(1 / rtol) / sigma if sigma > 0 else math.inf
            t_s = min(max(40.0, t_s), float(max_settle_time))
        else:
            t_s = float(settle_time)
        least = measure_periods + 1 if settle_time is not None else 20
        periods = np.maximum(np.ceil(t_s / period), least).astype(np.int64)
        settle[i] = periods * period
        order = np.arange(w.size)[:: -1 if sweep == "down" else 1]
        r1, r2, fl = _frequency_core(
            model, jnp.asarray(w), jnp.asarray(a), jnp.asarray(n_per),
            jnp.asarray(periods), jnp.asarray(order), measure_periods,
            sweep != "none",
        )  # fmt: skip
        fl = np.asarray(fl)
        p1 = _make_peaks(model, jax.device_get(r1), fl)
        p2 = _make_peaks(model, jax.device_get(r2), fl)
        for k in keys:
            v2, v1 = getattr(p2, k), getattr(p1, k)
            if v2 is None:
                continue
            v2, v1 = np.asarray(v2), np.asarray(v1)
            data[k][i] = np.where(fl, np.nan, v2)
            if k in ("a_c_max", "u2_max", "u_h_max"):
                with np.errstate(invalid="ignore"):
                    moved = ~fl & ~(np.abs(v2 - v1) <= rtol * np.abs(v2))
                mask = u_h_unsettled if k == "u_h_max" else unsettled
                mask[i] |= moved
        failed[i] = fl

    w_res, w_n = _isolated_resonance(structure, design)
    dims = ("system", "Omega")
    ds = xr.Dataset(
        {k: (dims, data[k], dict(zip(("long_name", "units"), _VAR_ATTRS[k],
                                     strict=True)))
         for k in keys},
        coords={"system": ("system", list(systems)),
                "Omega": ("Omega", w, {"long_name": "excitation circular frequency",
                                       "units": "rad/s"})},
    )  # fmt: skip
    ds["failed"] = (dims, failed, {"long_name": "the run went non-finite (NaN)"})
    ds["unsettled"] = (
        dims,
        unsettled,
        {"long_name": f"a_c_max or u2_max changed by more than rtol = {rtol:g} "
         "when the run was doubled"},
    )  # fmt: skip
    ds["u_h_unsettled"] = (
        dims,
        u_h_unsettled,
        {"long_name": f"u_h_max changed by more than rtol = {rtol:g} when the run "
         "was doubled (the HMD may drift when psi = 0)"},
    )  # fmt: skip
    ds["settle_time"] = (dims, settle, {
        "long_name": "time to the end of the first measurement (the check runs "
        "twice as long)", "units": "s"})  # fmt: skip
    ds["isolated_resonance"] = ((), w_res, {
        "long_name": "Omega of the peak of |a_c/a| of the isolated-only frame (linear)",
        "units": "rad/s"})  # fmt: skip
    ds.attrs = {
        **attrs,
        "a": a,
        "sweep": sweep,
        "h_max": float(h_max),
        "measure_periods": np.int32(measure_periods),
        "rtol": float(rtol),
        "isolated_resonance": w_res,
        "isolated_natural_frequency": w_n,
        "tunnel_jax_version": _version(),
        "created": _now(),
    }
    for mask, what in ((failed, "failed (non-finite)"), (unsettled, "did not settle")):
        if mask.any():
            warnings.warn(
                f"frequency_response: {int(mask.sum())} of {mask.size} points "
                f"{what}; see the '{'failed' if mask is failed else 'unsettled'}' "
                "mask.",
                RuntimeWarning,
                stacklevel=2,
            )
    return ds
