"""Readers for strong-motion records: PEER .AT2, GeoNet .V2A, CSV and one-column text.

Every reader returns a `tunnel_jax.Record` with the acceleration in m/s^2, time
starting at 0 with the first sample, and `name` set to the file name (plus the
component for V2A files). A file that cannot be read completely raises
`RecordFormatError`, whose message names the file, the 1-based line number where
that applies, and the problem; partial data are never returned.

Parsing uses numpy only (no JAX). The accepted units, `RecordFormatError` and the
checks that a file is a text record and a record plausible (`not_a_record`,
`check_plausible`) are in `_record_checks`, re-exported here; the parsing of a
file's lines and numbers shared by the readers in `_record_text`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..model._params import ParameterError
from ._formats import record_format
from ._motion import G_RECORD, Record
from ._record_checks import (
    DT_RANGE,
    PGA_RANGE_G,
    UNITS,
    ImplausibleRecordError,
    PathLike,
    RecordFormatError,
    check_plausible,
    not_a_record,
    record_units,
)
from ._record_text import (
    _check_dt,
    _data_lines,
    _fail,
    _line_floats,
    _make_record,
    _read_lines,
    _to_float,
    _unit_factor,
)


__all__ = [
    "DT_RANGE",
    "PGA_RANGE_G",
    "UNITS",
    "ImplausibleRecordError",
    "RecordFormatError",
    "check_plausible",
    "not_a_record",
    "read_at2",
    "read_csv",
    "read_one_column",
    "read_record",
    "read_v2a",
    "record_units",
    "v2a_components",
]


# Width of the fixed Fortran fields of GeoNet V1/V2 files (10 per line).
_V2A_FIELD = 8
_V2A_TEXT_LINES = 16
_V2A_INT_LINES = 4
_V2A_REAL_LINES = 6


# --------------------------------------------------------------------------------------
# PEER NGA .AT2

_NPTS_RE = re.compile(r"\bNPTS\s*[=:]?\s*(\d+)", re.IGNORECASE)
_DT_RE = re.compile(
    r"\bDT\s*[=:]?\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[EeDd][-+]?\d+)?)", re.IGNORECASE
)
# The older PEER layout: "  4402   .0100   NPTS, DT".
_OLD_AT2_RE = re.compile(
    r"^\s*(\d+)[\s,]+([-+]?(?:\d+\.?\d*|\.\d+)(?:[Ee][-+]?\d+)?)\s*,?\s*NPTS\s*,\s*DT",
    re.IGNORECASE,
)


def _at2_header(line: str, path: Path) -> tuple[int, float]:
    """NPTS and DT from line 4 of an AT2 file."""
    old = _OLD_AT2_RE.match(line)
    if old:
        npts_text, dt_text = old.group(1), old.group(2)
    else:
        m_npts, m_dt = _NPTS_RE.search(line), _DT_RE.search(line)
        if m_npts is None:
            raise _fail(path, f"missing NPTS in header {line.strip()!r}", 4)
        if m_dt is None:
            raise _fail(path, f"missing DT in header {line.strip()!r}", 4)
        npts_text, dt_text = m_npts.group(1), m_dt.group(1)
    npts = int(npts_text)
    dt = float(dt_text.replace("D", "E").replace("d", "e"))
    if npts < 2:
        raise _fail(path, f"NPTS={npts} in the header; at least 2 are needed", 4)
    if not (math.isfinite(dt) and dt > 0):
        raise _fail(path, f"DT={dt_text} in the header; it must be > 0", 4)
    return npts, dt


def read_at2(path: PathLike) -> Record:
    """Read a PEER NGA `.AT2` accelerogram (values in g).

    Lines 1-3 are free text, line 4 holds `NPTS= 4402, DT= .0100 SEC` (spacing and
    punctuation may vary; the older `4402  .0100  NPTS, DT` layout is accepted too),
    then the accelerations follow, whitespace separated, several per line.

    **Arguments:**

    - `path`: the `.AT2` file.

    **Returns:**

    A `Record` in m/s^2 (g = 9.80665 m/s^2) named after the file. Raises
    `RecordFormatError` for a missing NPTS/DT, a bad value, or a value count that
    differs from NPTS.
    """
    path, lines = _read_lines(path)
    if len(lines) < 4:
        raise _fail(
            path,
            f"the header has {len(lines)} line(s); an AT2 file has 4 header lines "
            "with NPTS and DT on line 4",
            len(lines),
        )
    npts, dt = _at2_header(lines[3], path)
    values: list[float] = []
    last = 4
    for lineno, text in _data_lines(lines, start=4):
        values.extend(_line_floats(text, path, lineno))
        last = lineno
    if len(values) != npts:
        problem = "truncated file" if len(values) < npts else "extra values"
        raise _fail(
            path,
            f"expected NPTS={npts} values, found {len(values)} ({problem})",
            last,
        )
    return _make_record(np.array(values) * G_RECORD, dt, path.name, path)


# --------------------------------------------------------------------------------------
# One column, CSV


def read_one_column(path: PathLike, dt: float, units: str) -> Record:
    """Read a headerless file with one acceleration value per line.

    Blank lines and `#` comments are skipped.

    **Arguments:**

    - `path`: the text file.
    - `dt`: the sample interval (s), > 0.
    - `units`: units of the values: `"g"`, `"m/s2"`, `"cm/s2"` (`"gal"`) or
      `"mm/s2"`; `^2` spellings are accepted.

    **Returns:**

    A `Record` in m/s^2 named after the file.
    """
    path = Path(path)
    factor = _unit_factor(units, path)
    dt = _check_dt(dt, path)
    path, lines = _read_lines(path)
    values: list[float] = []
    for lineno, text in _data_lines(lines):
        row = _line_floats(text, path, lineno)
        if len(row) != 1:
            raise _fail(path, f"expected one value per line, found {len(row)}", lineno)
        values.append(row[0])
    return _make_record(np.array(values) * factor, dt, path.name, path)


def _is_header(text: str) -> bool:
    """True if no token of the line is a number (e.g. `time (s), accel (g)`)."""
    for token in re.split(r"[,\s]+", text):
        try:
            float(token)
            return False
        except ValueError:
            pass
    return True


def _uniform_dt(t: np.ndarray, linenos: list[int], path: Path) -> float:
    """The time step of a uniformly sampled time column (relative tolerance 1e-6)."""
    steps = np.diff(t)
    ref = float(np.median(steps))
    if not ref > 0:
        raise _fail(path, "time does not increase", linenos[1])
    bad = np.flatnonzero(np.abs(steps - ref) > 1e-6 * ref)
    if bad.size:
        k = int(bad[0])
        raise _fail(
            path,
            f"non-uniform time step: t goes from {t[k]:.10g} to {t[k + 1]:.10g} "
            f"(step {steps[k]:.10g} s, expected {ref:.10g} s)",
            linenos[k + 1],
        )
    return float((t[-1] - t[0]) / (t.shape[0] - 1))


def read_csv(path: PathLike, units: str = "m/s2") -> Record:
    """Read a two-column file `t, a` with a uniform time step.

    Columns are separated by commas and/or whitespace. One header line (a line
    with no number, e.g. `time_s,accel_m_s2`) may precede the data; `#` starts a
    comment. The time step must be uniform to a relative 1e-6; the record starts
    at t = 0 whatever the first time in the file.

    **Arguments:**

    - `path`: the text file.
    - `units`: units of the acceleration column (see `read_one_column`).

    **Returns:**

    A `Record` in m/s^2 named after the file.
    """
    path = Path(path)
    factor = _unit_factor(units, path)
    path, lines = _read_lines(path)
    rows: list[tuple[float, float]] = []
    linenos: list[int] = []
    header_allowed = True
    for lineno, text in _data_lines(lines):
        if header_allowed and _is_header(text):
            header_allowed = False
            continue
        header_allowed = False
        tokens = [tok for tok in re.split(r"[,\s]+", text) if tok]
        if len(tokens) != 2:
            raise _fail(path, f"expected 2 columns (t, a), found {len(tokens)}", lineno)
        t, a = (_to_float(tok, path, lineno) for tok in tokens)
        rows.append((t, a))
        linenos.append(lineno)
    if len(rows) < 2:
        raise _fail(path, f"found {len(rows)} data row(s); at least 2 are needed")
    data = np.array(rows)
    dt = _uniform_dt(data[:, 0], linenos, path)
    return _make_record(data[:, 1] * factor, dt, path.name, path)


# --------------------------------------------------------------------------------------
# GeoNet Volume 2 .V2A


class _V2ABlock(NamedTuple):
    """One component block of a V2A file: name, dt (s), acceleration (mm/s^2)."""

    component: str
    dt: float
    accel: np.ndarray | None


_V2A_HEADER = _V2A_TEXT_LINES + _V2A_INT_LINES + _V2A_REAL_LINES


def _v2a_header_row(lines: list[str], index: int, what: str, path: Path) -> list[float]:
    """The numbers of header line `index` (0-based), at least 6 of them."""
    row = _line_floats(lines[index], path, index + 1, width=_V2A_FIELD)
    if len(row) < 6:
        raise _fail(path, f"missing {what}: found {len(row)} header fields", index + 1)
    return row


def _v2a_block_header(
    lines: list[str], start: int, path: Path
) -> tuple[str, list[int], float]:
    """(component, [n_acc, n_vel, n_disp], dt) of the block starting at `start`."""
    if start + _V2A_HEADER > len(lines):
        raise _fail(
            path,
            f"truncated block header ({len(lines) - start} of {_V2A_HEADER} lines)",
            len(lines),
        )
    match = None
    for text in lines[start : start + _V2A_TEXT_LINES]:
        match = match or re.match(r"\s*Component\s+(\S+)", text)
    if match is None:
        raise _fail(path, "no 'Component ...' line in the block header", start + 13)
    int4 = start + _V2A_TEXT_LINES + 3
    real3 = start + _V2A_TEXT_LINES + _V2A_INT_LINES + 2
    counts_f = _v2a_header_row(lines, int4, "point counts (fields 4-6)", path)[3:6]
    dt = _v2a_header_row(lines, real3, "DT (field 6)", path)[5]
    if any(c != int(c) or c < 2 for c in counts_f):
        raise _fail(path, f"point counts {counts_f}; need integers >= 2", int4 + 1)
    if not dt > 0:
        raise _fail(path, f"DT={dt!r} in the header; it must be > 0", real3 + 1)
    return match.group(1), [int(c) for c in counts_f], dt


def _v2a_values(
    lines: list[str], start: int, n: int, what: str, path: Path
) -> tuple[list[float], int]:
    """Read `n` values from line index `start` on; returns (values, next index)."""
    values: list[float] = []
    i = start
    while len(values) < n:
        if i >= len(lines):
            raise _fail(
                path,
                f"expected {n} {what} values, found {len(values)} (truncated file)",
                len(lines),
            )
        values.extend(_line_floats(lines[i], path, i + 1, width=_V2A_FIELD))
        i += 1
        if len(values) > n:
            raise _fail(path, f"expected {n} {what} values, found more", i)
    return values, i


def _v2a_blocks(path: Path, lines: list[str], wanted: str | None) -> list[_V2ABlock]:
    """Parse all blocks; only the acceleration of component `wanted` is kept."""
    blocks: list[_V2ABlock] = []
    i = 0
    while True:
        while i < len(lines) and not lines[i].strip():
            i += 1
        if i >= len(lines):
            return blocks
        component, counts, dt = _v2a_block_header(lines, i, path)
        i += _V2A_HEADER
        accel = None
        for n, what in zip(
            counts, ("acceleration", "velocity", "displacement"), strict=True
        ):
            values, i = _v2a_values(lines, i, n, f"{component} {what}", path)
            if accel is None:
                accel = np.array(values)
        keep = wanted is not None and component.lower() == str(wanted).lower()
        blocks.append(_V2ABlock(component, dt, accel if keep else None))


def v2a_components(path: PathLike) -> list[str]:
    """The component names in a GeoNet `.V2A` file, in file order.

    **Arguments:**

    - `path`: the `.V2A` file.

    **Returns:**

    A list such as `["N00E", "N90W", "Up"]`.
    """
    path, lines = _read_lines(path)
    return [b.component for b in _v2a_blocks(path, lines, None)]


def read_v2a(path: PathLike, component: str | None) -> Record:
    """Read one component of a GeoNet Volume 2 (corrected) `.V2A` accelerogram.

    Each component block has 16 text header lines (line 13: `Component N00E ...`),
    4 integer header lines (line 4, fields 4-6: the number of acceleration,
    velocity and displacement points), 6 real header lines (line 3, field 6: the
    time step in s), then acceleration, velocity and displacement at 10 values per
    line. Accelerations are in mm/s^2.

    **Arguments:**

    - `path`: the `.V2A` file.
    - `component`: the component name as written in the file, e.g. `"N00E"`,
      `"N90W"`, `"Up"` (case-insensitive); None is refused with the list of the
      file's components.

    **Returns:**

    A `Record` in m/s^2 named `"<file name> [<component>]"`. Raises
    `RecordFormatError` listing the available components if `component` is not in
    the file.
    """
    path, lines = _read_lines(path)
    blocks = _v2a_blocks(path, lines, component)
    available = ", ".join(b.component for b in blocks)
    if component is None:
        raise _fail(path, f"a V2A file needs a component; available: {available}")
    for block in blocks:
        if block.accel is not None:
            name = f"{path.name} [{block.component}]"
            return _make_record(block.accel * 1e-3, block.dt, name, path)
    raise _fail(path, f"component {component!r} not found; available: {available}")


# --------------------------------------------------------------------------------------
# Dispatch


def _reject(path: Path, fmt: str, **given) -> None:
    for name, value in given.items():
        if value is not None:
            raise ParameterError(
                f"{path}: {name}={value!r} does not apply to the {fmt} format "
                "(it is read from the file)."
            )


def read_record(
    path: PathLike,
    *,
    fmt: str | None = None,
    dt: float | None = None,
    units: str | None = None,
    component: str | None = None,
) -> Record:
    """Read a record, choosing the reader from the file extension.

    `.AT2` -> `read_at2`, `.V2A` -> `read_v2a` (needs `component`), `.csv` ->
    `read_csv` (`units` default `"m/s2"`), anything else -> `read_one_column`
    (needs `dt` and `units`).

    **Arguments:**

    - `path`: the record file.
    - `fmt`: force a format: `"at2"`, `"v2a"`, `"csv"` or `"one-column"`.
    - `dt`: sample interval (s), one-column files only.
    - `units`: acceleration units, CSV and one-column files only.
    - `component`: component name, V2A files only.

    **Returns:**

    A `Record` in m/s^2.
    """
    path = Path(path)
    try:
        kind = record_format(path, fmt)
    except ValueError as e:
        raise ParameterError(str(e)) from None
    if kind == "at2":
        _reject(path, "AT2", dt=dt, units=units, component=component)
        return read_at2(path)
    if kind == "v2a":
        _reject(path, "V2A", dt=dt, units=units)
        return read_v2a(path, component)
    _reject(path, kind, component=component)
    if kind == "csv":
        _reject(path, "CSV", dt=dt)
        return read_csv(path, units="m/s2" if units is None else units)
    if dt is None or units is None:
        missing = " and ".join(
            name for name, v in (("dt", dt), ("units", units)) if v is None
        )
        raise ParameterError(
            f"{path}: a one-column file needs {missing} (e.g. dt=0.01, units='g')."
        )
    return read_one_column(path, dt, units)
