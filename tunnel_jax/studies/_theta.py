"""The vector theta of the fields a differentiable study varies: read from and
written into `Structure` and `Design`, and records without their static names."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..ground._motion import Record
from ..runner._axes import DESIGN_FIELDS, STRUCTURE_FIELDS
from ._band import FrequencyBand


__all__ = ["apply", "current"]


def _anonymous(record):
    """The record without its static name, so that records of one length share one
    compiled function."""
    if isinstance(record, FrequencyBand):
        return record.anonymous()
    return Record(record.accel, record.dt, name="record")


def current(structure, design, fields) -> np.ndarray:
    """The values of `fields` in `structure` and `design`."""
    return np.array(
        [float(getattr(design if f in DESIGN_FIELDS else structure, f)) for f in fields]
    )


def apply(structure, design, fields, theta):
    """`structure` and `design` with `fields` set from the vector `theta`."""
    s_changes = {f: theta[i] for i, f in enumerate(fields) if f in STRUCTURE_FIELDS}
    d_changes = {f: theta[i] for i, f in enumerate(fields) if f in DESIGN_FIELDS}
    if s_changes:
        structure = dataclasses.replace(structure, **s_changes)
    if d_changes:
        design = dataclasses.replace(design, **d_changes)
    return structure, design
