"""The one peak table: every peak variable a study reports, from the time signal
it is the maximum of to its name, normalisation, units and labels.

The kernel's outputs are time signals (`a_c`, `u2`, `stroke`, `u_h`, see each
system's `outputs`); a peak variable is the running maximum of |signal|, divided
by g (`a_c_max_g`), by the frame width 2 l_x (`u2_norm`) or by nothing. `Peaks`,
the maps, suites and IDA, the tuner's objective, the frequency response, the
stochastic maps, the CLI, the plots and the limit states all read their names,
units and words from here.
"""

from __future__ import annotations

from typing import NamedTuple


__all__ = [
    "PEAK_TABLE",
    "PEAK_VARIABLES",
    "PeakVariable",
    "peak_attrs",
    "peaks_from_maxima",
    "peak_variable",
]


class PeakVariable(NamedTuple):
    """One row of the peak table.

    **Fields:**

    - `name`: the variable's name (`"a_c_max_g"`).
    - `signal`: the kernel output it is the peak of (`"a_c"`).
    - `per`: what the peak is divided by: `"1"`, `"g"` (the model's g) or
      `"2 l_x"` (the frame width).
    - `long_name`, `units`: the Dataset attributes (CF style, SI units).
    - `label`: a plain-text label for tables (`"a_c/g"`).
    - `tex`: a matplotlib label (`"$a_c/g$"`).
    - `unit_suffix`: the unit as printed after a number (`" g"`, `" m"`, `""`).
    """

    name: str
    signal: str
    per: str
    long_name: str
    units: str
    label: str
    tex: str
    unit_suffix: str


#: The peak variables, in the order a map stores them.
PEAK_TABLE: tuple[PeakVariable, ...] = (
    PeakVariable(
        "a_c_max_g",
        "a_c",
        "g",
        "peak absolute content acceleration / g",
        "1",
        "a_c/g",
        r"$a_c/g$",
        " g",
    ),
    PeakVariable(
        "u2_norm",
        "u2",
        "2 l_x",
        "peak frame displacement / (2 l_x)",
        "1",
        "u2/(2 l_x)",
        r"$u_2/(2 l_x)$",
        "",
    ),
    PeakVariable(
        "stroke_max",
        "stroke",
        "1",
        "peak isolator stroke |u2 - u1|",
        "m",
        "stroke (m)",
        r"stroke (m)",
        " m",
    ),
    PeakVariable(
        "u_h_max",
        "u_h",
        "1",
        "peak HMD displacement",
        "m",
        "u_h (m)",
        r"$u_h$ (m)",
        " m",
    ),
    PeakVariable(
        "a_c_max",
        "a_c",
        "1",
        "peak absolute content acceleration",
        "m/s^2",
        "a_c (m/s2)",
        r"$a_c$ (m/s$^2$)",
        " m/s^2",
    ),
    PeakVariable(
        "u2_max",
        "u2",
        "1",
        "peak frame displacement relative to the ground",
        "m",
        "u2 (m)",
        r"$u_2$ (m)",
        " m",
    ),
)
#: The names of the peak variables, in the table's order.
PEAK_VARIABLES: tuple[str, ...] = tuple(p.name for p in PEAK_TABLE)
_BY_NAME = {p.name: p for p in PEAK_TABLE}


def peak_attrs(prefix: str = "") -> dict[str, dict[str, str]]:
    """{name: {"long_name", "units"}} of every peak variable, the long name
    prefixed (e.g. `"expected "` for the stochastic maps' expected peaks).

    **Arguments:** `prefix`, put before each long name.

    **Returns:** the attributes by variable name, in the table's order.
    """
    return {
        p.name: {"long_name": prefix + p.long_name, "units": p.units}
        for p in PEAK_TABLE
    }


def peaks_from_maxima(structure, running: dict) -> dict:
    """The peak variables of running maxima keyed by signal (`a_c`, `u2`, ...):
    each variable whose signal is present, divided as the table says.

    **Arguments:**

    - `structure`: the `Structure` (for g and l_x).
    - `running`: {signal: max |signal|} (arrays or floats).

    **Returns:** {variable name: value}, in the table's order.
    """
    per = {"1": None, "g": structure.g, "2 l_x": 2 * structure.l_x}
    out = {}
    for p in PEAK_TABLE:
        if p.signal in running:
            v = running[p.signal]
            d = per[p.per]
            out[p.name] = v if d is None else v / d
    return out


def peak_variable(name: str) -> PeakVariable:
    """The row of `name` (KeyError if it is not a peak variable)."""
    return _BY_NAME[name]
