"""The input checks of the differentiable studies (peak functions, sensitivities,
sensitivity maps, tuning): outputs, smoothing, fields, records, the linearity a
`FrequencyBand` needs, scalar parameters, and all of them at once."""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from ..ground._motion import Record
from ..model._params import (
    ParameterError,
)
from ..model._peak_table import PEAK_TABLE
from ..runner._axes import DESIGN_FIELDS, STRUCTURE_FIELDS, known_fields
from ..solve._step import check_substeps, record_substeps, spectral_bound
from ..systems._base import AbstractSystem
from ..systems._model import Model, SystemLike, as_system
from ._band import FrequencyBand


__all__ = ["OUTPUTS"]


#: Peak outputs: name -> (time signal, normalisation), from the one peak table.
OUTPUTS: dict[str, tuple[str, str]] = {p.name: (p.signal, p.per) for p in PEAK_TABLE}


# Fields whose derivative the vector field does not carry.
_NOT_DIFFERENTIABLE = {
    "n": "at n = 1 (the paper's value) the Bouc-Wen rate uses |z| in place of |z|^n "
    "(bouc_wen_rate), whose derivative in n is zero, so the gradient would be "
    "silently wrong"
}


# ------------------------------------------------------------------ validation
def _check_output(output: str, system) -> str:
    if not isinstance(output, str) or output not in OUTPUTS:
        raise ParameterError(
            f"output = {output!r} is unknown: use one of {', '.join(OUTPUTS)}."
        )
    signals = system.peak_outputs
    if OUTPUTS[output][0] not in signals:
        raise ParameterError(
            f"output = {output!r} does not exist for system {system.name!r}; it has "
            f"{', '.join(k for k, v in OUTPUTS.items() if v[0] in signals)}."
        )
    return output


def _check_smooth(smooth) -> float | None:
    if smooth is None:
        return None
    try:
        p = float(smooth)
    except (TypeError, ValueError):
        p = float("nan")
    if isinstance(smooth, bool) or not (math.isfinite(p) and p >= 2):
        raise ParameterError(
            f"smooth = {smooth!r} is out of range: it is the exponent p of the "
            "p-norm over time and must be a finite number >= 2 (or None for the "
            "true running max)."
        )
    return p


def _check_fields(fields, *, what: str = "fields") -> tuple[str, ...]:
    if isinstance(fields, str):
        fields = tuple(f.strip() for f in fields.split(",") if f.strip())
    try:
        fields = tuple(fields)
    except TypeError:
        raise ParameterError(
            f"{what} must be a sequence of field names, got {fields!r}."
        ) from None
    if not fields:
        raise ParameterError(f"{what} is empty: name at least one field.")
    for f in fields:
        if not isinstance(f, str) or (
            f not in DESIGN_FIELDS and f not in STRUCTURE_FIELDS
        ):
            raise ParameterError(
                f"{what}: {f!r} is not a field of Design or Structure. Known "
                f"fields: {known_fields()}."
            )
        if f in _NOT_DIFFERENTIABLE:
            raise ParameterError(
                f"{what}: {f!r} cannot be used: {_NOT_DIFFERENTIABLE[f]}."
            )
    dup = sorted({f for f in fields if fields.count(f) > 1})
    if dup:
        raise ParameterError(f"{what}: {dup[0]!r} is named more than once.")
    return fields


def _check_record(record) -> Record | FrequencyBand:
    if not isinstance(record, Record | FrequencyBand):
        raise ParameterError(
            "record must be a tunnel_jax.Record (or a FrequencyBand for linear "
            f"systems), got {type(record).__name__}."
        )
    return record


def _check_linear(record, structure, design, system, fields) -> None:
    """A FrequencyBand needs a linear system: psi = 1 for the HMDI."""
    if not isinstance(record, FrequencyBand) or not as_system(system).n_hysteretic:
        return
    if "psi" in fields or float(design.psi) != 1.0:
        raise ParameterError(
            f"a FrequencyBand uses the exact transfer function of Model.matrices(), "
            f"valid for linear systems only, but psi = {float(design.psi)!r}"
            f"{' is varied' if 'psi' in fields else ''}: set psi = 1 (the TMD) and do "
            "not vary it, or use a Record."
        )


def _check_modules(structure, design) -> None:
    Model(structure, design, "hmdi")  # type checks with clear errors
    for m in (structure, design):
        for f in dataclasses.fields(m):
            v = getattr(m, f.name)
            if not isinstance(v, jax.core.Tracer) and np.ndim(v) != 0:
                raise ParameterError(
                    f"{type(m).__name__}.{f.name} has shape {np.shape(v)}: pass "
                    "scalar fields (the batch is theta, or an outer jax.vmap)."
                )


def _check_system(system: SystemLike) -> AbstractSystem:
    return as_system(system)


# ------------------------------------------------------------- peak function
def _check_inputs(structure, design, record, fields, system, output, smooth, substeps):
    """The checked (system, output, smooth, substeps, fields, record) of a peak
    function or its sensitivities."""
    system = _check_system(system)
    output = _check_output(output, system)
    smooth = _check_smooth(smooth)
    substeps = check_substeps(substeps)
    fields = _check_fields(fields)
    record = _check_record(record)
    _check_modules(structure, design)
    _check_linear(record, structure, design, system, fields)
    if isinstance(record, Record):
        bound = spectral_bound(structure, design, system)
        substeps = int(
            record_substeps(substeps, [float(record.dt)], [record.name], bound, system)[
                0
            ]
        )
    return system, output, smooth, substeps, fields, record
