"""Sensitivity maps: peak responses and their gradients over a grid of two fields,
a recipe on the runner (the point function is a forward-mode Jacobian)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr
from jaxtyping import Array, ArrayLike, Float

from ..ground._motion import Record
from ..model._params import FIELD_UNITS, Design, ParameterError, Structure
from ..model._peak_table import peak_variable
from ..runner._axes import Axis, parse_axis
from ..runner._provenance import field_attrs, now, scalar_fields, version
from ..runner._runner import grid, run_batch
from ..solve._peaks import SolverError
from ..solve._step import check_substeps, record_substeps, spectral_bound
from ..systems._model import SystemLike
from ._band import FrequencyBand
from ._checks import (
    _check_fields,
    _check_inputs,
    _check_linear,
    _check_modules,
    _check_output,
    _check_record,
    _check_smooth,
    _check_system,
)
from ._objective import values
from ._theta import _anonymous, current


__all__ = ["sensitivities", "sensitivity_map"]


def _record_attrs(record) -> dict[str, Any]:
    if isinstance(record, FrequencyBand):
        return record.attrs()
    return {
        "record_name": record.name,
        "record_sha256": record.sha256(),
        "record_dt": float(record.dt),
        "record_n": np.int32(record.n),
    }


def _axis(which, axis, structure, design, system) -> tuple[str, np.ndarray]:
    """The map's axis checks, then the fields tuning accepts."""
    ax = parse_axis(which, axis, structure, design, system)
    (name,) = _check_fields((ax.name,), what=which)
    return name, ax.values


def _point_fn(
    structure, design, record, fields, base, wrt_idx, system, substeps, smooth, outputs
):
    base = jnp.asarray(base)
    wrt_idx = jnp.asarray(wrt_idx)

    def at(xv, yv):
        p = base.at[0].set(xv).at[1].set(yv)

        def both(w):
            v, failed = values(
                p.at[wrt_idx].set(w),
                structure,
                design,
                record,
                fields,
                system,
                substeps,
                smooth,
                outputs,
            )
            return v, (v, failed)

        jac, (value, failed) = jax.jacfwd(both, has_aux=True)(p[wrt_idx])
        failed = failed | ~jnp.all(jnp.isfinite(jac))
        return {"value": value, "jac": jac, "failed": failed}

    return at


def _unit(o: str) -> str:
    return peak_variable(o).units


def sensitivity_map(
    structure: Structure,
    design: Design,
    record: Record | FrequencyBand,
    x: tuple[str, Float[ArrayLike, " nx"] | Sequence[float]],
    y: tuple[str, Float[ArrayLike, " ny"] | Sequence[float]],
    wrt: Sequence[str] | str = ("T_h", "eta_I"),
    output: str | Sequence[str] = "a_c_max_g",
    *,
    system: SystemLike = "hmdi",
    smooth: float | None = None,
    substeps: int | str = "auto",
    progress: bool = False,
):
    """Peak responses and their gradients over a grid of two fields.

    The batch runner over the flattened grid, the point function a forward-mode
    Jacobian (`jax.jacfwd`, the `wrt` fields as tangents). The gradients are those
    of the true peaks unless `smooth` is given (see `peak_function`).

    **Arguments:**

    - `structure`, `design`, `record`: as for `peak_function`.
    - `x`, `y`: `(field_name, values)`, the two axes (strictly increasing values),
      e.g. `("T_h", np.linspace(0.5, 3.0, 21))`, as for `performance_map`.
    - `wrt`: the fields to differentiate with respect to (default the axes of the
      paper's maps, `("T_h", "eta_I")`); they need not be the axes.
    - `output`: one output name or several (see `peak_function`).
    - `system`, `smooth`, `substeps`: as for `peak_function`.
    - `progress`: a progress bar over the points.

    **Returns:** an `xarray.Dataset` with dims `(x name, y name)` and coordinates
    named after the fields; for each output `o` a variable `o` (the peak) and
    `d_<o>_d_<field>` for each `wrt` field (SI units of the output per unit of the
    field); `failed` (True where the run went non-finite; its values are NaN);
    attributes with every fixed field, `system`, `substeps`, `smooth` (0 for the
    true peak), the record's name, sha256, dt and n, `wall_time_s`.
    """
    system = _check_system(system)
    outputs = (output,) if isinstance(output, str) else tuple(output)
    if not outputs:
        raise ParameterError("output is empty: name at least one output.")
    outputs = tuple(_check_output(o, system) for o in outputs)
    smooth = _check_smooth(smooth)
    substeps = check_substeps(substeps)
    record = _check_record(record)
    _check_modules(structure, design)
    xname, xv = _axis("x", x, structure, design, system)
    yname, yv = _axis("y", y, structure, design, system)
    if xname == yname:
        raise ParameterError(f"x and y are both {xname!r}: use two different fields.")
    wrt = _check_fields(wrt, what="wrt")
    fields = tuple(dict.fromkeys((xname, yname, *wrt)))
    _check_linear(record, structure, design, system, fields)
    base = tuple(current(structure, design, fields).tolist())
    wrt_idx = tuple(fields.index(f) for f in wrt)
    anon = _anonymous(record)
    if isinstance(record, Record):
        values = dict(
            zip((xname, yname), grid((Axis(xname, xv), Axis(yname, yv))), strict=True)
        )
        bound = spectral_bound(structure, design, system, values)
        substeps = int(
            record_substeps(substeps, [float(record.dt)], [record.name], bound, system)[
                0
            ]
        )
    else:
        substeps = 1
    t0 = time.perf_counter()
    fn = _point_fn(
        structure,
        design,
        anon,
        fields,
        base,
        wrt_idx,
        system,
        substeps,
        smooth,
        outputs,
    )
    axes = (Axis(xname, xv), Axis(yname, yv))
    res = run_batch(
        fn,
        grid(axes),
        statics=(structure, design, anon),
        config=(
            "sensitivity",
            fields,
            base,
            wrt_idx,
            system,
            substeps,
            smooth,
            outputs,
        ),
        progress=progress,
        desc="sensitivity map",
    )
    assert res is not None  # None only with a store, on a process other than 0
    wall = time.perf_counter() - t0
    shape = (xv.size, yv.size)
    failed = res["failed"]
    dims = (xname, yname)
    coords = {
        xname: (xname, xv, field_attrs(xname)),
        yname: (yname, yv, field_attrs(yname)),
    }
    data: dict[str, Any] = {}
    for i, o in enumerate(outputs):
        unit = _unit(o)
        v = np.where(failed, np.nan, res["value"][:, i]).reshape(shape)
        data[o] = (
            dims,
            v,
            {
                "long_name": f"peak {o}"
                if smooth is None
                else f"smooth (p = {smooth:g}) peak {o}",
                "units": unit,
            },
        )
        for j, f in enumerate(wrt):
            funit = FIELD_UNITS.get(f, "").strip() or "1"
            g = np.where(failed, np.nan, res["jac"][:, i, j]).reshape(shape)
            data[f"d_{o}_d_{f}"] = (
                dims,
                g,
                {"long_name": f"d {o} / d {f}", "units": f"{unit} / {funit}"},
            )
    data["failed"] = (
        dims,
        failed.reshape(shape),
        {"long_name": "the run failed (values are NaN)"},
    )
    ds = xr.Dataset(data, coords=coords)
    ds.attrs = {
        **scalar_fields(structure, "structure"),
        **scalar_fields(design, "design"),
        "system": system.name,
        "substeps": np.int32(substeps),
        "smooth": float(smooth or 0.0),
        "wrt": ",".join(wrt),
        **_record_attrs(record),
        "tunnel_jax_version": version(),
        "created": now(),
        "wall_time_s": float(wall),
        "n_failed": np.int32(failed.sum()),
    }
    return ds


# ------------------------------------------------------------- sensitivities
_AUTO_FWD_MAX = 16  # forward mode up to this many fields (see `sensitivities`)


def _pick_mode(mode: str, k: int) -> Literal["fwd", "rev"]:
    if mode == "auto":
        return "fwd" if k <= _AUTO_FWD_MAX else "rev"
    if mode == "fwd":
        return "fwd"
    if mode == "rev":
        return "rev"
    raise ParameterError(f"mode = {mode!r} is unknown: use 'auto', 'fwd' or 'rev'.")


@eqx.filter_jit
def _value_grad_jit(
    theta, structure, design, record, fields, system, substeps, smooth, outputs, mode
):
    def fn(t):
        return values(
            t, structure, design, record, fields, system, substeps, smooth, outputs
        )

    def both(t):
        v, failed = fn(t)
        return v, (v, failed)

    jacobian = jax.jacfwd if mode == "fwd" else jax.jacrev
    jac, (value, failed) = jacobian(both, has_aux=True)(theta)
    return value, jac, failed


def sensitivities(
    structure: Structure,
    design: Design,
    record: Record,
    fields: Sequence[str] | str,
    *,
    system: SystemLike = "hmdi",
    output: str = "a_c_max_g",
    smooth: float | None = None,
    substeps: int | str = "auto",
    mode: Literal["auto", "fwd", "rev"] = "auto",
) -> tuple[Float[Array, ""], dict[str, Float[Array, ""]]]:
    """A peak response and its gradient with respect to some fields, at the current
    values of `structure` and `design`.

    **Arguments:**

    - `structure`, `design`, `record`, `fields`, `system`, `output`, `smooth`,
      `substeps`: as for `peak_function`.
    - `mode`: `"fwd"` (jacfwd: k tangents in one scan, nothing stored per step),
      `"rev"` (reverse mode through the scan), or `"auto"`: forward mode up to 16
      fields, reverse above. Measured on the CPU for the 4096-sample Kobe record,
      forward mode took 0.08-0.14 s for 1-11 fields and reverse mode 0.10-0.38 s
      (with 1-3 MB of stored residuals).

    **Returns:** `(value, grads)`: the peak (a scalar array) and a dict
    `{field: d value / d field}` in SI units of the output per unit of the field.
    Raises `SolverError` if the run went non-finite.
    """
    system, output, smooth, substeps, fields, record = _check_inputs(
        structure, design, record, fields, system, output, smooth, substeps
    )
    mode = _pick_mode(mode, len(fields))
    theta = jnp.asarray(current(structure, design, fields))
    value, jac, failed = _value_grad_jit(
        theta,
        structure,
        design,
        _anonymous(record),
        fields,
        system,
        substeps,
        smooth,
        (output,),
        mode,
    )
    if bool(failed) or not bool(jnp.all(jnp.isfinite(jac))):
        raise SolverError(
            f"sensitivities: the run under {record.name!r} went non-finite at "
            + ", ".join(
                f"{f} = {float(v):g}" for f, v in zip(fields, theta, strict=True)
            )
            + "."
        )
    return value[0], {f: jac[0, i] for i, f in enumerate(fields)}
