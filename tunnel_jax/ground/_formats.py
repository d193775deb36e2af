"""The record file formats: one table from a file's suffix to its format, and
what each format reads from the file (units, dt, components), used by
`read_record`, the record checks and the command line."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple


__all__ = ["FORMATS", "SUFFIXES", "FormatRule", "record_format"]


class FormatRule(NamedTuple):
    """What a record format needs and gives.

    **Fields:** `label` (for messages, "an AT2"), `native_units` (the units its
    numbers are in, None where the user gives them), `takes_dt` (the sample
    interval is given, not read), `takes_units` (units may be given),
    `needs_component` (a component must be named).
    """

    label: str
    native_units: str | None
    takes_dt: bool
    takes_units: bool
    needs_component: bool


#: The formats, by name.
FORMATS: dict[str, FormatRule] = {
    "at2": FormatRule("an AT2", "g", False, False, False),
    "v2a": FormatRule("a V2A", "mm/s2", False, False, True),
    "csv": FormatRule("a CSV", "m/s2", False, True, False),
    "one-column": FormatRule("a one-column", None, True, True, False),
}
#: File suffix -> format (any other suffix: "one-column").
SUFFIXES: dict[str, str] = {".at2": "at2", ".v2a": "v2a", ".csv": "csv"}
_ALIASES = {"onecolumn": "one-column", "column": "one-column", "txt": "one-column"}


def record_format(path, fmt: str | None = None) -> str:
    """The format of a record file: `fmt` if given (`"at2"`, `"v2a"`, `"csv"`,
    `"one-column"`; `"column"` and `"txt"` mean one-column), else from the
    file's suffix.

    **Arguments:** `path`, the file; `fmt`, a format name or None.

    **Returns:** the format's name (a key of `FORMATS`). Raises `ValueError` for
    an unknown `fmt`.
    """
    if fmt is None:
        return SUFFIXES.get(Path(path).suffix.lower(), "one-column")
    kind = str(fmt).strip().lower().replace("_", "-").lstrip(".")
    kind = _ALIASES.get(kind.replace("-", ""), kind)
    if kind not in FORMATS:
        raise ValueError(
            f"fmt={fmt!r} is not a known format; use 'at2', 'v2a', 'csv' or "
            "'one-column'."
        )
    return kind
