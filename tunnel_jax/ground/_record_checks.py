"""What a record must be: its units, the errors for a file that is not one, and the
checks that a file is a text record and that a record read is plausible.

The readers are in `tunnel_jax.ground.records`, which re-exports everything public
here.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..model._params import ParameterError
from ._formats import FORMATS
from ._motion import G_RECORD, Record


PathLike = str | os.PathLike


class RecordFormatError(ValueError):
    """A record file that is malformed, truncated, or holds an invalid value."""


#: Factor from each accepted unit name (lower case) to m/s^2.
UNITS: dict[str, float] = {
    "g": G_RECORD,
    "m/s2": 1.0,
    "m/s^2": 1.0,
    "cm/s2": 1e-2,
    "cm/s^2": 1e-2,
    "gal": 1e-2,
    "mm/s2": 1e-3,
    "mm/s^2": 1e-3,
}


# --------------------------------------------------------------------------------------
# Not a record


_MAGIC = (
    (b"\x89PNG", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF8", "a GIF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive (or an .xlsx/.docx file)"),
    (b"\x1f\x8b", "a gzip archive"),
    (b"\x89HDF", "an HDF5/netCDF-4 file"),
    (b"CDF\x01", "a netCDF file"),
    (b"CDF\x02", "a netCDF file"),
    (b"\x93NUMPY", "a NumPy .npy file"),
    (b"\x7fELF", "an executable"),
)


def _binary_kind(raw: bytes) -> str | None:
    """What a binary file looks like, or None for text."""
    for magic, what in _MAGIC:
        if raw.startswith(magic):
            return what
    head = raw[:8192]
    if b"\x00" in head:
        return "binary data"
    if head:
        try:
            head.decode("utf-8")
        except UnicodeDecodeError as e:
            if e.start < len(head) - 4:  # not just a character cut at the end
                try:
                    head.decode("latin-1")
                except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes all
                    return "binary data"
                controls = sum(b < 9 or 13 < b < 32 for b in head)
                if controls > len(head) // 100:
                    return "binary data"
    return None


def file_kind(path: PathLike) -> str:
    """What a file is, in words, for messages about a wrong file: "a PNG image",
    "a text file", "a tunnel-jax ida file", "a scaled suite (tunnel-jax scale
    --out)", "a Zarr store", "a folder", "a netCDF file of other content", ...

    **Arguments:** `path`: the file (or folder).

    **Returns:** the description (never raises).
    """
    p = Path(path)
    if p.is_dir():
        return (
            "a Zarr store"
            if (p / "zarr.json").exists() or (p / ".zgroup").exists()
            else "a folder"
        )
    try:
        with open(p, "rb") as f:
            head = f.read(8192)
    except OSError as e:
        return f"a file that cannot be read ({e.strerror or e})"
    if not head:
        return "an empty file"
    what = _binary_kind(head)
    if what is None:
        return "a text file"
    if "netCDF" not in what:
        return what
    try:
        import xarray as xr

        with xr.open_dataset(p) as ds:
            study = ds.attrs.get("study")
            if study:
                return f"a tunnel-jax {study} file"
            if "station" in ds and "factor" in ds:
                return "a scaled suite (tunnel-jax scale --out)"
            return "a netCDF file of other content"
    except Exception:  # an HDF5 file that is not netCDF, or a damaged one
        return what


def not_a_record(path: PathLike) -> str | None:
    """What a file is if it is clearly not a text record (`"a PNG image"`,
    `"binary data"`, ...), else None (also for a file that cannot be read)."""
    try:
        with open(path, "rb") as f:
            head = f.read(8192)
    except OSError:
        return None
    return _binary_kind(head)


# --------------------------------------------------------------------------------------
# Plausibility

#: Plausible peak ground accelerations (in g) and sample intervals (s).
PGA_RANGE_G: tuple[float, float] = (1e-3, 4.0)
DT_RANGE: tuple[float, float] = (1e-5, 1.0)

#: The units in which each format is read.
_NATIVE_UNITS = {k: r.native_units for k, r in FORMATS.items() if r.native_units}
_UNIT_NAMES = ("g", "m/s2", "cm/s2", "mm/s2")


class ImplausibleRecordError(RecordFormatError):
    """A record that was read but whose PGA or dt is implausible.

    **Attributes:** `quantity` (`"pga"` or `"dt"`), `value` (the PGA in g or the
    dt in s), `suggestion` (for a PGA: the units that give a plausible PGA, or
    None).
    """

    def __init__(self, message: str, quantity: str, value: float, suggestion=None):
        super().__init__(message)
        self.quantity = quantity
        self.value = value
        self.suggestion = suggestion


def record_units(fmt: str, units: str | None = None) -> str:
    """The units a record of format `fmt` was read in: `units` if given, else the
    format's own (AT2: g, V2A: mm/s2, CSV: m/s2)."""
    kind = str(fmt).lower().replace("_", "-")
    if units is not None:
        return str(units)
    if kind in _NATIVE_UNITS:
        return _NATIVE_UNITS[kind]
    raise ParameterError(f"a {fmt} record has no units of its own; give units.")


def _units_suggestion(pga_ms2: float, units: str) -> tuple[str, float] | None:
    """The unit name under which the same numbers give the most typical PGA (the
    one nearest 0.3 g on a log scale) inside `PGA_RANGE_G`, with that PGA in g."""
    factor = UNITS.get(str(units).strip().lower().replace(" ", ""))
    if factor is None or not pga_ms2 > 0:
        return None
    raw = pga_ms2 / factor  # the largest |value| as written in the file
    best = None
    for name in _UNIT_NAMES:
        if name == str(units).strip().lower().replace("^", ""):
            continue
        g = raw * UNITS[name] / G_RECORD
        if PGA_RANGE_G[0] <= g <= PGA_RANGE_G[1]:
            score = abs(math.log(g / 0.3))
            if best is None or score < best[0]:
                best = (score, name, g)
    return None if best is None else (best[1], best[2])


def check_plausible(
    record: Record,
    *,
    units: str | None = None,
    accept_pga: bool = False,
    accept_dt: bool = False,
) -> Record:
    """Refuse a record whose PGA or time step is implausible for an earthquake.

    A PGA below 0.001 g or above 4 g (`PGA_RANGE_G`) usually means the wrong
    units; a dt below 1e-5 s or above 1 s (`DT_RANGE`) a wrong time step.

    **Arguments:**

    - `record`: the record, already converted to m/s^2.
    - `units`: the units its numbers were read in (e.g. `"m/s2"`); used to say
      which units would have given a plausible PGA.
    - `accept_pga`, `accept_dt`: skip that check.

    **Returns:** `record`. Raises `ImplausibleRecordError` with the PGA the units
    imply and the units that would give a plausible one.
    """
    name = record.name or "the record"
    dt = float(record.dt)
    if not accept_dt and not (DT_RANGE[0] <= dt <= DT_RANGE[1]):
        raise ImplausibleRecordError(
            f"{name}: dt = {dt:g} s is implausible for a strong-motion record "
            f"(expected {DT_RANGE[0]:g} s to {DT_RANGE[1]:g} s)",
            "dt",
            dt,
        )
    pga = float(np.max(np.abs(np.asarray(record.accel))))
    pga_g = pga / G_RECORD
    if not accept_pga and not (PGA_RANGE_G[0] <= pga_g <= PGA_RANGE_G[1]):
        read = f" read in {units}" if units else ""
        msg = (
            f"{name}: PGA = {pga_g:.3g} g{read} is implausible for an earthquake "
            f"(expected {PGA_RANGE_G[0]:g} g to {PGA_RANGE_G[1]:g} g)"
        )
        sugg = _units_suggestion(pga, units) if units else None
        if sugg is not None:
            msg += f"; in {sugg[0]} the same numbers give PGA = {sugg[1]:.3g} g"
        raise ImplausibleRecordError(
            msg, "pga", pga_g, None if sugg is None else sugg[0]
        )
    return record
