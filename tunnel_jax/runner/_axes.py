"""The axes of a study: batchable fields of `Design` and `Structure`, checked once
for every study."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..model._params import Design, ParameterError, Structure
from ..systems._base import AbstractSystem


__all__ = ["Axis", "known_fields", "parse_axis", "with_fields"]

DESIGN_FIELDS = Design.field_names()
STRUCTURE_FIELDS = Structure.field_names()

# Names users may try that are not batchable fields, with the reason.
NOT_BATCHABLE = {
    "system": "the system is static: pass system='fixed'|'isolated'|'hmdi'",
    "substeps": "substeps is an argument of the study: pass substeps='auto' or an integer",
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


class Axis(NamedTuple):
    """One axis of a study: a field name and its strictly increasing values."""

    name: str
    values: np.ndarray


def known_fields() -> str:
    return (
        f"Design: {', '.join(DESIGN_FIELDS)}; Structure: {', '.join(STRUCTURE_FIELDS)}"
    )


def with_fields(structure: Structure, design: Design, values: dict[str, Any]):
    """`structure` and `design` with the named fields replaced."""
    s_changes = {k: v for k, v in values.items() if k in STRUCTURE_FIELDS}
    d_changes = {k: v for k, v in values.items() if k in DESIGN_FIELDS}
    if s_changes:
        structure = structure.replace(**s_changes)
    if d_changes:
        design = design.replace(**d_changes)
    return structure, design


def check_field(which: str, name: str, system: AbstractSystem | None) -> str:
    """The field name without a `design.`/`structure.` prefix, if it is batchable
    (and read by `system`, when given)."""
    name = name.removeprefix("design.").removeprefix("structure.")
    if name in NOT_BATCHABLE:
        raise ParameterError(
            f"{which} = {name!r} is not a batchable field: {NOT_BATCHABLE[name]}."
        )
    if name not in DESIGN_FIELDS and name not in STRUCTURE_FIELDS:
        raise ParameterError(
            f"{which} = {name!r} is not a field of Design or Structure. Known "
            f"fields: {known_fields()}."
        )
    if system is not None and name in system.unread_fields:
        raise ParameterError(
            f"{which} = {name!r} does not enter system {system.name!r}, so the map "
            "would be constant along it; choose another field or system='hmdi'."
        )
    return name


def check_values(which: str, name: str, values) -> np.ndarray:
    """Finite, strictly increasing, non-empty 1-D values."""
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
    return v


def parse_axis(which: str, axis, structure, design, system) -> Axis:
    """Check a `(field_name, values)` pair against the fields, the system and the
    field's own range (at both ends).

    **Arguments:**

    - `which`: the argument's name, for messages (`"x"`, `"y"`, ...).
    - `axis`: the pair.
    - `structure`, `design`: the fixed parameters.
    - `system`: the `AbstractSystem` (or None to accept any field).

    **Returns:** an `Axis`.
    """
    if (
        not isinstance(axis, tuple | list)
        or len(axis) != 2
        or not isinstance(axis[0], str)
    ):
        raise ParameterError(
            f"{which} must be a pair (field_name, values), e.g. "
            f"('T_h', np.linspace(0.5, 3.0, 41)); got {axis!r:.80}."
        )
    name = check_field(which, axis[0], system)
    v = check_values(which, name, axis[1])
    try:  # the field's own range check, at both ends of the axis
        with_fields(structure, design, {name: np.array([v[0], v[-1]])})
    except ParameterError as e:
        raise ParameterError(f"{which} ({name}) runs out of range: {e}") from e
    return Axis(name, v)
