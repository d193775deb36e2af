"""Stochastic performance maps: the stationary random response on a grid over two
fields of `Design` or `Structure`, on the batch runner.

The same labelled Dataset as `performance_map`, with expected peaks (Davenport or
Vanmarcke, over `duration`) in the map variables' places, the RMS values beside them, the
references (non-isolated tunnel, isolated frame) and the grid minima.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable

import jax.numpy as jnp
import numpy as np
import xarray as xr

from ..model._params import Design, ParameterError, Structure, check_parameters
from ..model._peak_table import peak_attrs
from ..runner._axes import parse_axis, with_fields
from ..runner._provenance import now, scalar_fields, version
from ..runner._runner import grid, label, run_batch, warn_failed
from ..studies._maps import MAX_POINTS, minima
from ..systems._model import SystemLike, SystemName, as_system
from ._peak import AbstractPeakFactor
from ._response import _DAVENPORT, _check, stochastic_response
from ._spectra import AbstractGroundSpectrum


__all__ = ["STOCHASTIC_VARIABLES", "stochastic_map"]

#: The variables of a stochastic map, with their attributes.
VAR_ATTRS = {
    **peak_attrs("expected "),  # the expected peaks: the one peak table's words
    "a_c_rms_g": {"long_name": "RMS absolute content acceleration / g", "units": "1"},
    "a_c_rms": {"long_name": "RMS absolute content acceleration", "units": "m/s^2"},
    "u2_rms": {"long_name": "RMS frame displacement", "units": "m"},
    "stroke_rms": {"long_name": "RMS isolator stroke", "units": "m"},
    "u_h_rms": {"long_name": "RMS HMD displacement", "units": "m"},
    "Delta_h_rms": {"long_name": "RMS HMDI link deformation", "units": "m"},
    "z_rms": {"long_name": "RMS Bouc-Wen variable z", "units": "1"},
    "c_eq": {"long_name": "equivalent-linear Bouc-Wen c_eq", "units": "1/m"},
    "k_eq": {"long_name": "equivalent-linear Bouc-Wen k_eq", "units": "1/s"},
}
STOCHASTIC_VARIABLES: tuple[str, ...] = tuple(VAR_ATTRS)
_REFERENCES: tuple[tuple[SystemName, tuple[str, ...]], ...] = (
    ("fixed", ("a_c_max_g", "a_c_rms_g")),
    ("isolated", ("a_c_max_g", "u2_norm", "a_c_rms_g")),
)


def _point_dict(structure, res, system) -> dict:
    g, two_lx = structure.g, 2 * structure.l_x
    r, p = res.rms, res.peak
    out = {
        "a_c_max_g": p["a_c"] / g,
        "a_c_max": p["a_c"],
        "a_c_rms_g": r["a_c"] / g,
        "a_c_rms": r["a_c"],
    }
    if "u2" in r:
        out.update(
            u2_norm=p["u2"] / two_lx,
            u2_max=p["u2"],
            u2_rms=r["u2"],
            stroke_max=p["stroke"],
            stroke_rms=r["stroke"],
        )
    if system.n_hysteretic:
        out.update(
            u_h_max=p["u_h"],
            u_h_rms=r["u_h"],
            Delta_h_rms=r["Delta_h"],
            z_rms=r["z"],
            c_eq=res.c_eq,
            k_eq=res.k_eq,
        )
    bad = ~(res.converged & res.stable & jnp.isfinite(r["a_c"]))
    out["failed"] = bad
    return out


def _grid_response(
    structure,
    design,
    psd,
    axes,
    system,
    duration,
    method="newton",
    peak_factor=_DAVENPORT,
    **run_kw,
):
    names = tuple(a.name for a in axes)
    values = grid(axes) or (np.zeros(1),)

    def one(*vals):
        s, d = with_fields(structure, design, dict(zip(names, vals, strict=True)))
        res = stochastic_response(
            s, d, psd, system, duration=duration, method=method, peak_factor=peak_factor
        )
        return _point_dict(s, res, system)

    point = one if axes else (lambda _: one())
    return run_batch(
        point,
        values,
        statics=(structure, design, psd),
        config=("stochastic", names, system, float(duration), method, peak_factor),
        **run_kw,
    )


def _psd_attrs(psd) -> dict[str, str | float]:
    out: dict[str, str | float] = {"psd": type(psd).__name__}
    for f in dataclasses.fields(psd):
        out[f"psd.{f.name}"] = float(np.asarray(getattr(psd, f.name)))
    return out


def stochastic_map(
    structure: Structure,
    design: Design,
    psd: AbstractGroundSpectrum,
    x: tuple,
    y: tuple,
    *,
    system: SystemLike = "hmdi",
    duration: float = 20.0,
    chunk_size: int | None = None,
    progress: bool | Callable[[int, int], None] = True,
    shard: bool | None = None,
    max_points: int = MAX_POINTS,
    method: str = "newton",
    peak_factor: AbstractPeakFactor = _DAVENPORT,
) -> xr.Dataset:
    """The stationary random response on a grid over two parameters.

    Every point runs `stochastic_response` (a Lyapunov solve; for the HMDI the
    equivalent-linear fixed point); the grid is flattened and computed by the
    batch runner (`jax.vmap` in one `jax.jit`, chunked, sharded over the host
    devices). All arguments are checked before anything is computed.

    **Arguments:**

    - `structure`, `design`: the fixed parameters (scalar fields).
    - `psd`: a `KanaiTajimi`, `CloughPenzien` or `WhiteNoise`.
    - `x`, `y`: `(field_name, values)` as for `performance_map`.
    - `system`: `"hmdi"`, `"isolated"`, `"fixed"` or an `AbstractSystem`.
    - `duration`: the duration of the expected peaks (s).
    - `method`: the fixed point's method, as for `stochastic_response`.
    - `peak_factor`: `Davenport()` (default) or `Vanmarcke()`, of the expected
      peaks (the references' too).
    - `chunk_size`, `progress`, `shard`, `max_points`: as for `performance_map`
      (the HMDI shards too: its hang on two host devices was jaxlib's batched
      LAPACK kernels waiting on XLA:CPU's busy intra-op pool, see
      `stochastic._lyapunov.eig_inverse`).

    **Returns:** an `xarray.Dataset` with dims `(x name, y name)` and the
    expected peaks (of `peak_factor`) under `performance_map`'s names, `a_c_max_g`,
    `u2_norm`, `stroke_max`, `u_h_max`, `a_c_max`, `u2_max`; the RMS values
    `a_c_rms_g`, `a_c_rms`, `u2_rms`, `stroke_rms`, `u_h_rms`, `Delta_h_rms`,
    `z_rms` (u_h and Delta_h are inf for psi = 0: the link drifts); `c_eq`,
    `k_eq`; `failed` (the fixed point did not converge or the equivalent system
    is unstable; NaN there); the references `ref_fixed_a_c_max_g`,
    `ref_fixed_a_c_rms_g`, `ref_isolated_a_c_max_g`, `ref_isolated_u2_norm`,
    `ref_isolated_a_c_rms_g`; the grid minima of `a_c_max_g` and `u2_norm`
    (`min_...`, `argmin_..._<x>`, `argmin_..._<y>`) and of `a_c_rms_g`; the
    attributes of every fixed field, the spectrum (`psd`, `psd.<field>`),
    `duration`, `peak_factor`, `system`, `tunnel_jax_version`, `created`,
    `wall_time_s`, `n_failed`.
    """
    check_parameters(structure, design)
    system = _check(structure, design, psd, system, duration, peak_factor)
    xa = parse_axis("x", x, structure, design, system)
    ya = parse_axis("y", y, structure, design, system)
    if xa.name == ya.name:
        raise ParameterError(
            f"x and y are the same field {xa.name!r}: choose two different fields."
        )
    if xa.name == "n" or ya.name == "n":
        raise ParameterError("the axis 'n' is not supported: only n = 1 is linearised.")
    n = xa.values.size * ya.values.size
    if n > max_points:
        raise ParameterError(
            f"the grid has {xa.values.size} x {ya.values.size} = {n} points, more "
            f"than max_points = {int(max_points)}; use fewer values or raise "
            "max_points."
        )
    axes = (xa, ya)
    t0 = time.perf_counter()
    buf = _grid_response(
        structure,
        design,
        psd,
        axes,
        system,
        duration,
        method,
        peak_factor,
        chunk_size=chunk_size,
        shard=shard,
        progress=progress,
        desc="stochastic map",
    )
    ds = label(buf, axes, VAR_ATTRS)
    for k in STOCHASTIC_VARIABLES:
        if "note" in ds[k].attrs:
            ds[k].attrs["note"] = f"not applicable to system {system.name!r}"
    refs = {}
    for name, keys in _REFERENCES:
        ref_sys = as_system(name)
        ref_axes = [a for a in axes if a.name not in ref_sys.unread_fields]
        shape = tuple(a.values.size for a in ref_axes)
        res = _grid_response(
            structure,
            design,
            psd,
            ref_axes,
            ref_sys,
            duration,
            peak_factor=peak_factor,
            progress=False,
        )
        dims = tuple(a.name for a in ref_axes)
        for k in keys:
            attrs = VAR_ATTRS[k]
            refs[f"ref_{name}_{k}"] = xr.DataArray(
                res[k].reshape(shape),
                dims=dims,
                attrs={
                    "long_name": f"{attrs['long_name']}, {name} system",
                    "units": attrs["units"],
                },
            )
    ds = ds.assign(refs)
    ds = ds.assign(minima(ds, xa.name, ya.name))
    v = ds["a_c_rms_g"].values
    if np.isfinite(v).any():
        i, j = np.unravel_index(np.nanargmin(v), v.shape)
        ds["min_a_c_rms_g"] = xr.DataArray(float(v[i, j]), attrs=VAR_ATTRS["a_c_rms_g"])
        ds[f"argmin_a_c_rms_g_{xa.name}"] = float(xa.values[i])
        ds[f"argmin_a_c_rms_g_{ya.name}"] = float(ya.values[j])
    n_failed = int(ds["failed"].values.sum())
    fixed = {**scalar_fields(design, "design"), **scalar_fields(structure, "structure")}
    fixed = {
        k: v for k, v in fixed.items() if k.split(".", 1)[1] not in (xa.name, ya.name)
    }
    ds.attrs = {
        **fixed,
        **_psd_attrs(psd),
        "duration": float(duration),
        "peak_factor": peak_factor.name,
        "system": system.name,
        "tunnel_jax_version": version(),
        "created": now(),
        "wall_time_s": float(time.perf_counter() - t0),
        "n_failed": np.int32(n_failed),
        "fingerprint": json.dumps(
            {
                "x": [xa.name, xa.values.tolist()[:3]],
                "y": [ya.name, ya.values.tolist()[:3]],
            }
        ),
    }
    warn_failed(
        n_failed,
        ds["failed"].size,
        "stochastic map points",
        f" (system {system.name!r})",
    )
    return ds
