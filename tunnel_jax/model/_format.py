"""Human-readable text of parameter modules and peaks: numbers with their units.

`format_value` prints a scalar as a number, a batch as its shape and range, and a
value under a JAX transformation (a tracer) as its dtype and shape.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from ._peak_table import PEAK_TABLE


__all__ = ["format_fields", "format_module", "format_peaks", "format_value"]

#: units and words of the `Peaks` fields (the one peak table)
PEAK_UNITS = {p.name: p.unit_suffix for p in PEAK_TABLE} | {"failed": ""}
PEAK_DOCS = {p.name: p.long_name for p in PEAK_TABLE} | {
    "failed": "the solve stopped or went non-finite"
}


def _number(v) -> str:
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    return f"{float(v):.7g}"


def format_value(x, unit: str = "") -> str:
    """`2 s` for a scalar, `[0.5 .. 3] s (shape 41)` for a batch, `f64[41]` for a
    tracer; None prints as `-`."""
    if x is None:
        return "-"
    if isinstance(x, jax.core.Tracer):
        return f"{x.dtype}{list(x.shape)} (traced)"
    try:
        a = np.asarray(x)
    except Exception:  # pragma: no cover - abstract values
        return repr(x)
    if a.ndim == 0:
        return str(bool(a)) if a.dtype == bool else f"{_number(a)}{unit}"
    if a.size == 0:
        return f"[] (shape {'x'.join(map(str, a.shape))})"
    shape = "x".join(map(str, a.shape))
    if a.dtype == bool:
        return f"{int(a.sum())} of {a.size} True (shape {shape})"
    lo, hi = np.nanmin(a), np.nanmax(a)
    if lo == hi:
        return f"{_number(lo)}{unit} (all, shape {shape})"
    return f"[{_number(lo)} .. {_number(hi)}]{unit} (shape {shape})"


def _items(obj):
    return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]


def format_fields(obj, units: dict[str, str]) -> str:
    """One line: `Name(a=1 s, b=0.2)`."""
    body = ", ".join(f"{k}={format_value(v, units.get(k, ''))}" for k, v in _items(obj))
    return f"{type(obj).__name__}({body})"


def format_module(
    obj, units: dict[str, str], docs: dict[str, str] | None = None
) -> str:
    """Several lines: the class name, then `  name = value unit   doc` per field."""
    items = _items(obj)
    width = max((len(k) for k, _ in items), default=0)
    values = [format_value(v, units.get(k, "")) for k, v in items]
    vwidth = max((len(v) for v in values), default=0)
    lines = [type(obj).__name__]
    for (k, _), v in zip(items, values, strict=True):
        doc = (docs or {}).get(k, "")
        line = f"  {k.ljust(width)} = {v.ljust(vwidth)}"
        lines.append((line + f"   {doc}" if doc else line).rstrip())
    return "\n".join(lines)


def _field_docs(obj) -> dict[str, str]:
    docs = {}
    for f in dataclasses.fields(obj):
        doc = f.metadata.get("doc") if f.metadata else None
        if doc:
            # the unit is printed with the value: drop a trailing ", kg"
            docs[f.name] = doc.rsplit(", ", 1)[0] if ", " in doc else doc
    return docs


def format_peaks(peaks) -> str:
    """The fields of a `tunnel_jax.Peaks` with units, one per line (None: `-`).

    **Arguments:** `peaks`, a `Peaks` (scalar or batched).

    **Returns:** a string such as::

        Peaks
          a_c_max    = 0.8263 m/s^2   peak absolute content acceleration
          a_c_max_g  = 0.08423 g      peak absolute content acceleration / g
          ...
    """
    return format_module(peaks, PEAK_UNITS, PEAK_DOCS)
