"""How the paper's open points are read: `Reading`, the default one (NOTES.md)
and the alternatives the reproduction report tries."""

from __future__ import annotations

import equinox as eqx

from ..model._params import ParameterError


__all__ = ["PAPER", "READINGS", "Reading", "with_k_h_of_M_h"]

#: The T_h (s) of the columns of the frequency-response figures (NOTES.md).
COLUMNS = {
    "8a": (1.5, 2.0, 2.5),
    "8b": (2.5, 3.0, 3.5),
    "9a": (1.0, 1.5, 2.0),
    "9b": (2.0, 2.5, 3.0),
}


def with_k_h_of_M_h(design):
    """The design whose Eq. 19 stiffness is k_h = 4 pi^2 M_h / T_h^2 for the T_h
    given, i.e. computed with the HMD mass alone instead of M = M_h + M_I (the
    reading `k_h_mass="M_h"` of the reproduction report). The HMDI's own period is
    then T_h sqrt(M / M_h).

    **Arguments:** `design`, a `Design`.

    **Returns:** the `Design` with T_h replaced by T_h sqrt(M / M_h), so that the
    package's calibration (Eq. 19 as written) gives that k_h.
    """
    return design.replace(
        T_h=design.T_h * ((design.eta_h + design.eta_I) / design.eta_h) ** 0.5
    )


class Reading(eqx.Module):
    """One reading of the points the paper leaves open. Every field is
    configuration (static): a reading selects what is computed.

    **Arguments:**

    - `name`: a short label.
    - `measure`: the response measure of the frequency-response curves:
      `"steady"` (steady-state peaks, NOTES.md) or `"transient"` (the maximum of
      a run of `duration` s from rest).
    - `duration`: the run length (s) of `measure="transient"`.
    - `sweep`: `"none"` (every Omega from rest), `"up"` or `"down"` (a slow,
      continued sweep: each Omega from the previous one's steady state).
    - `a`: the harmonic amplitude (m/s^2); 0.981 is 0.1 g.
    - `displacement`: the displacement of the curves and maps: `"u2"` (relative
      to the ground, NOTES.md) or `"stroke"` (u2 - u1, relative to the tunnel).
    - `beta_sign`: +1 reads beta > 0 as softening (Sect. 2.3.1, Fig. 2); -1 swaps
      the signs of every beta (hardening figures with beta = +0.5).
    - `hmd_k_h`: `"own"`: the HMD's k_h from its own mass M_h (Eq. 19 with
      eta_I = 0, as the paper writes below Eq. 21); `"hmdi"`: the HMD is the HMDI
      with the inerter taken off, its k_h that of the HMDI.
    - `k_h_mass`: the mass of the HMDI's period in Eq. 19: `"M"` (M_h + M_I, as
      written) or `"M_h"` (the HMD mass only, so that k_h = 4 pi^2 M_h / T_h^2:
      the HMDI's own period is then T_h sqrt(M / M_h)).
    - `columns`: T_h of the frequency-response columns, `((fig, (T_h, ...)), ...)`.
    - `map_beta`: |beta| of the hardening and softening maps (NOTES.md: 0.5).
    - `map_ranges`: `"notes"` (NOTES.md's axis ranges) or `"wide"` (T_h from
      half the lower end to 4/3 of the upper one, eta_I up to 1).
    - `map_T_h_min`: where the maps' T_h axis starts, if later than the range's
      own start (s; None: the range's, 0.5 s at T_is = 2 s): the frequency-response
      columns start at 1.0-1.5 s, and the maps' range is not stated.
    - `point_B_T_h`: the T_h (s) of point B of Fig. 10: 1.5 s, the middle column
      of Fig. 9a ("middle graph in the first row of Fig. 9", Sect. 5.2), or 1.0 s
      (NOTES.md: the best column).
    """

    name: str = eqx.field(static=True, default="paper")
    measure: str = eqx.field(static=True, default="steady")
    duration: float | None = eqx.field(static=True, default=None)
    sweep: str = eqx.field(static=True, default="none")
    a: float = eqx.field(static=True, default=0.981)
    displacement: str = eqx.field(static=True, default="u2")
    beta_sign: float = eqx.field(static=True, default=1.0)
    hmd_k_h: str = eqx.field(static=True, default="own")
    k_h_mass: str = eqx.field(static=True, default="M")
    columns: tuple = eqx.field(static=True, default=tuple(COLUMNS.items()))
    map_beta: float = eqx.field(static=True, default=0.5)
    map_ranges: str = eqx.field(static=True, default="notes")
    map_T_h_min: float | None = eqx.field(static=True, default=None)
    point_B_T_h: float = eqx.field(static=True, default=1.5)

    def __check_init__(self):
        checks = (
            ("measure", self.measure, ("steady", "transient")),
            ("sweep", self.sweep, ("none", "up", "down")),
            ("displacement", self.displacement, ("u2", "stroke")),
            ("beta_sign", self.beta_sign, (1.0, -1.0)),
            ("hmd_k_h", self.hmd_k_h, ("own", "hmdi")),
            ("k_h_mass", self.k_h_mass, ("M", "M_h")),
            ("map_ranges", self.map_ranges, ("notes", "wide")),
        )
        for name, value, allowed in checks:
            if value not in allowed:
                raise ParameterError(
                    f"Reading.{name} = {value!r} is unknown: use one of {allowed}."
                )
        if self.measure == "transient" and not (self.duration or 0) > 0:
            raise ParameterError("Reading: measure='transient' needs duration > 0 s.")
        if self.map_T_h_min is not None and not self.map_T_h_min > 0:
            raise ParameterError(
                f"Reading: map_T_h_min = {self.map_T_h_min!r} s must be > 0 or None."
            )
        if not (self.a > 0 and 0 < self.map_beta <= 1):
            raise ParameterError(
                f"Reading: a = {self.a!r} m/s^2 must be > 0 and map_beta = "
                f"{self.map_beta!r} in (0, 1]."
            )

    def frc_key(self) -> tuple:
        """What the frequency-response facts depend on."""
        return (
            self.measure,
            self.duration,
            self.sweep,
            self.a,
            self.displacement,
            self.beta_sign,
            self.hmd_k_h,
            self.k_h_mass,
            self.columns,
        )

    def points_key(self) -> tuple:
        """What the steady-state phases at points A and B (Fig. 10) depend on."""
        return (self.a, self.beta_sign, self.k_h_mass, self.point_B_T_h)

    def map_key(self) -> tuple:
        """What the seismic facts depend on."""
        key = (
            self.displacement,
            self.beta_sign,
            self.map_beta,
            self.map_ranges,
            self.k_h_mass,
        )
        # NOTES.md's T_h axis keeps the key of the first edition (its cached maps)
        return key if self.map_T_h_min is None else (*key, self.map_T_h_min)

    def describe(self) -> str:
        """One line: how this reading differs from the paper's (NOTES.md)."""
        diff = []
        base = PAPER
        for f in (
            "measure",
            "duration",
            "sweep",
            "a",
            "displacement",
            "beta_sign",
            "hmd_k_h",
            "k_h_mass",
            "map_beta",
            "map_ranges",
            "map_T_h_min",
            "point_B_T_h",
        ):
            if getattr(self, f) != getattr(base, f):
                diff.append(f"{f} = {getattr(self, f)!r}")
        if self.columns != base.columns:
            diff.append(f"columns = {dict(self.columns)}")
        return ", ".join(diff) or (
            "as NOTES.md reads the paper, point B in the middle column of Fig. 9a"
        )


PAPER = Reading()

#: The readings the report tries, each recomputed on the whole claim table.
READINGS = {
    "paper": PAPER,
    "transient-10s": Reading(name="transient-10s", measure="transient", duration=10.0),
    "transient-30s": Reading(name="transient-30s", measure="transient", duration=30.0),
    "transient-60s": Reading(name="transient-60s", measure="transient", duration=60.0),
    "sweep-up": Reading(name="sweep-up", sweep="up"),
    "sweep-down": Reading(name="sweep-down", sweep="down"),
    "a=0.1m/s2": Reading(name="a=0.1m/s2", a=0.1),
    "a=0.2g": Reading(name="a=0.2g", a=1.962),
    "stroke": Reading(name="stroke", displacement="stroke"),
    "beta-swapped": Reading(name="beta-swapped", beta_sign=-1.0),
    "hmd-k_h-of-hmdi": Reading(name="hmd-k_h-of-hmdi", hmd_k_h="hmdi"),
    "T_h-of-M_h": Reading(name="T_h-of-M_h", k_h_mass="M_h"),
    "B-at-1.0s": Reading(name="B-at-1.0s", point_B_T_h=1.0),
    "T_h-of-M_h+B-at-1.0s": Reading(
        name="T_h-of-M_h+B-at-1.0s", k_h_mass="M_h", point_B_T_h=1.0
    ),
    "transient+a=0.1m/s2": Reading(
        name="transient+a=0.1m/s2", measure="transient", duration=30.0, a=0.1
    ),
    "map-beta=0.25": Reading(name="map-beta=0.25", map_beta=0.25),
    "map-beta=0.75": Reading(name="map-beta=0.75", map_beta=0.75),
    "map-ranges-wide": Reading(name="map-ranges-wide", map_ranges="wide"),
    "map-T_h-from-0.75s": Reading(name="map-T_h-from-0.75s", map_T_h_min=0.75),
    "map-T_h-from-1s": Reading(name="map-T_h-from-1s", map_T_h_min=1.0),
}
