"""Provenance attributes written into every result, in one place."""

from __future__ import annotations

import dataclasses
import datetime

import equinox as eqx
import numpy as np

from ..ground._motion import Record
from ..model._params import FIELD_UNITS, Design, ParameterError, Structure


__all__ = [
    "field_attrs",
    "fingerprint_diff",
    "now",
    "record_attrs",
    "scalar_fields",
    "version",
]


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def version() -> str:
    """The tunnel-jax version."""
    from .. import __version__

    return __version__


def field_attrs(name: str) -> dict[str, str]:
    """`long_name` and `units` of a Design or Structure field (for coordinates);
    empty for another name (e.g. `record`)."""
    if name not in Design.field_names() and name not in Structure.field_names():
        return {}
    cls = Design if name in Design.field_names() else Structure
    doc = {f.name: f.metadata.get("doc", name) for f in dataclasses.fields(cls)}[name]
    unit = FIELD_UNITS.get(name, "").strip() or "1"
    return {"long_name": doc.split(",")[0], "units": unit}


def scalar_fields(module: eqx.Module, prefix: str) -> dict[str, float]:
    """Every field of a Structure or Design as `{prefix.name: float}`; refuses
    batched fields (the study's axes are the batch)."""
    out = {}
    for f in dataclasses.fields(module):
        v = np.asarray(getattr(module, f.name))
        if v.ndim != 0:
            raise ParameterError(
                f"{type(module).__name__}.{f.name} has shape {v.shape}: the "
                "structure and design of a study must hold scalars (its axes are "
                "the batch)."
            )
        out[f"{prefix}.{f.name}"] = float(v)
    return out


def record_attrs(record: Record) -> dict[str, object]:
    """The record's name, SHA-256, dt and length."""
    return {
        "record_name": record.name,
        "record_sha256": record.sha256(),
        "record_dt": float(record.dt),
        "record_n": np.int32(record.n),
    }


def fingerprint_diff(stored: dict, wanted: dict) -> list[str]:
    """The keys where two result fingerprints (the arguments a study was made with)
    differ, sorted: what a rerun with other arguments is refused for."""
    keys = sorted(set(stored) | set(wanted))
    return [k for k in keys if stored.get(k) != wanted.get(k)]
