"""The text of a record file, for the readers of `records`: its lines, its numbers
(Fortran exponents and fixed fields included), units and sample interval given by
the caller, and the `Record` built from them. Every failure is a
`RecordFormatError` naming the file and, where it applies, the line. Also the
two-column tables (target spectra, hazard curves) of `two_column_rows`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..model._params import ParameterError
from ._motion import Record
from ._record_checks import UNITS, PathLike, RecordFormatError, _binary_kind


def _fail(path: Path, problem: str, line: int | None = None) -> RecordFormatError:
    where = f"{path}" if line is None else f"{path}, line {line}"
    return RecordFormatError(f"{where}: {problem}")


def _read_lines(path: PathLike) -> tuple[Path, list[str]]:
    """The lines of a text file, without line endings.

    **Arguments:**

    - `path`: the file.

    **Returns:**

    `(path, lines)`; raises `RecordFormatError` if the file has no non-blank line.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise _fail(path, f"cannot be read ({e.strerror or e})") from e
    what = _binary_kind(raw)
    if what is not None:
        raise _fail(path, f"is not a record: it looks like {what}, not text")
    text = raw.decode("utf-8-sig", errors="replace")
    lines = text.splitlines()
    if not any(line.strip() for line in lines):
        raise _fail(path, "the file is empty (no data)")
    return path, lines


def _to_float(token: str, path: Path, line: int) -> float:
    """One numeric token; Fortran `D` exponents are accepted; NaN/inf rejected."""
    try:
        value = float(token.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise _fail(path, f"{token!r} is not a number", line) from None
    if not math.isfinite(value):
        raise _fail(path, f"value {token!r} is not finite (NaN or inf)", line)
    return value


def _fixed_fields(text: str, width: int) -> list[str]:
    return [
        field
        for field in (text[i : i + width].strip() for i in range(0, len(text), width))
        if field
    ]


def _line_floats(
    text: str, path: Path, line: int, width: int | None = None
) -> list[float]:
    """The numbers on one line, whitespace separated.

    With `width`, a line whose whitespace tokens do not parse is re-read as fixed
    Fortran fields of that width (where neighbouring fields may touch, e.g.
    `-1234.5-1234.5`).
    """
    tokens = text.split()
    if width is not None:
        try:
            return [_to_float(t, path, line) for t in tokens]
        except RecordFormatError:
            tokens = _fixed_fields(text, width)
    return [_to_float(t, path, line) for t in tokens]


def _unit_factor(units: str | None, path: Path) -> float:
    """Factor from `units` to m/s^2 (case and spaces ignored)."""
    key = "" if units is None else str(units).strip().lower().replace(" ", "")
    if key not in UNITS:
        raise _fail(
            path,
            f"unknown units {units!r}; use one of {', '.join(sorted(UNITS))}",
        )
    return UNITS[key]


def _check_dt(dt: float | None, path: Path) -> float:
    try:
        value = float(dt)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(
            f"{path}: dt = {dt!r} is out of range: it must be > 0 (s) and finite."
        )
    return value


def _make_record(accel: np.ndarray, dt: float, name: str, path: Path) -> Record:
    if accel.shape[0] < 2:
        raise _fail(path, f"found {accel.shape[0]} sample(s); at least 2 are needed")
    return Record(np.asarray(accel, dtype=np.float64), dt, name=name)


def _data_lines(lines: Iterable[str], start: int = 0) -> Iterable[tuple[int, str]]:
    """(1-based line number, text) of the non-blank lines with `#` comments cut."""
    for i, raw in enumerate(lines):
        if i < start:
            continue
        text = raw.split("#", 1)[0].strip()
        if text:
            yield i + 1, text


def two_column_rows(
    path: Path, expect: str, names: tuple[str, str], units: tuple[str, str] = ("", "")
):
    """The rows `(line number, a, b)` of a two-column text table (`#` comments,
    blank lines, commas or spaces); both numbers must be > 0 and finite.

    **Arguments:**

    - `path`: the file.
    - `expect`: the columns as the error message names them, e.g. `T [s]  Sa [g]`.
    - `names`, `units`: the two quantities' names and units (with a leading space)
      for the messages.

    **Returns:** a generator of `(lineno, a, b)`. Raises `ParameterError` naming
    the file and line of a malformed row.
    """
    from ._record_checks import file_kind

    try:
        raw = path.read_bytes()
    except OSError as e:
        raise ParameterError(f"{path}: cannot be read ({e.strerror or e}).") from None
    if _binary_kind(raw) is not None:
        raise ParameterError(
            f"{path}: is {file_kind(path)}, not a two-column text table '{expect}'."
        )
    text_all = raw.decode("utf-8-sig", errors="replace")
    for lineno, line in enumerate(text_all.splitlines(), start=1):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        parts = text.replace(",", " ").split()
        try:
            if len(parts) != 2:
                raise ValueError
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise ParameterError(
                f"{path}:{lineno}: expected two numbers '{expect}', got "
                f"{line.strip()!r}."
            ) from None
        if not (math.isfinite(a) and a > 0 and math.isfinite(b) and b > 0):
            raise ParameterError(
                f"{path}:{lineno}: {names[0]} = {a!r}{units[0]}, {names[1]} = "
                f"{b!r}{units[1]}: both must be > 0 and finite."
            )
        yield lineno, a, b
