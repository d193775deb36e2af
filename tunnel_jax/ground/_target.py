"""Target (code) acceleration spectra for record selection and scaling.

Three kinds, all callable as `spectrum(T) -> Sa [g]` with periods T in s:

- `EC8Spectrum`: EN 1998-1:2004 Sect. 3.2.2.2, horizontal elastic response
  spectrum, Eqs. (3.2)-(3.5), Types 1 and 2, ground types A-E (Tables 3.2, 3.3).
- `ASCE7Spectrum`: the two-period design response spectrum of ASCE/SEI 7-22
  Sect. 11.4.6 (Eqs. 11.4-5 to 11.4-8 in the ASCE 7-16 numbering).
- `TabulatedSpectrum`: a user spectrum (T [s], Sa [g]) read from a two-column
  text file and interpolated log-log.

`target_spectrum(code, ...)` builds any of them from plain arguments.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..model._params import ParameterError
from ._record_text import two_column_rows


__all__ = [
    "ASCE7Spectrum",
    "AbstractTargetSpectrum",
    "EC8Spectrum",
    "EC8_GROUND_TYPES",
    "TabulatedSpectrum",
    "target_spectrum",
]


# EN 1998-1 Table 3.2 (Type 1) and Table 3.3 (Type 2): S, T_B, T_C, T_D (s).
EC8_GROUND_TYPES: dict[int, dict[str, tuple[float, float, float, float]]] = {
    1: {
        "A": (1.00, 0.15, 0.40, 2.0),
        "B": (1.20, 0.15, 0.50, 2.0),
        "C": (1.15, 0.20, 0.60, 2.0),
        "D": (1.35, 0.20, 0.80, 2.0),
        "E": (1.40, 0.15, 0.50, 2.0),
    },
    2: {
        "A": (1.00, 0.05, 0.25, 1.2),
        "B": (1.35, 0.05, 0.25, 1.2),
        "C": (1.50, 0.10, 0.25, 1.2),
        "D": (1.80, 0.10, 0.30, 1.2),
        "E": (1.60, 0.05, 0.25, 1.2),
    },
}


def _num(name: str, value, allowed: str, ok) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {value!r} is not a number; it must be {allowed}."
        ) from None
    if not (math.isfinite(v) and ok(v)):
        raise ParameterError(f"{name} = {v!r} is out of range: it must be {allowed}.")
    return v


def _periods(T) -> Array:
    T = jnp.asarray(T)
    if not jnp.issubdtype(T.dtype, jnp.floating):
        T = T.astype(float)
    try:
        t = np.asarray(T)
    except Exception:  # traced
        return T
    if not np.all(np.isfinite(t) & (t >= 0)):
        bad = float(t[~(np.isfinite(t) & (t >= 0))].ravel()[0]) if t.ndim else float(t)
        raise ParameterError(
            f"period T = {bad!r} s is out of range: periods must be >= 0 and finite."
        )
    return T


class AbstractTargetSpectrum(eqx.Module):
    """A 5 %-damped (or other damping) target acceleration spectrum.

    Subclasses implement `__call__(T)`: periods T (s, any shape, >= 0) to spectral
    acceleration Sa (g), same shape.
    """

    @abc.abstractmethod
    def __call__(self, T: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
        raise NotImplementedError

    @property
    @abc.abstractmethod
    def code(self) -> str:
        raise NotImplementedError

    def describe(self) -> str:
        """A one-line description (for file attributes and plots)."""
        return repr(self)

    def as_dict(self) -> dict:
        """The spectrum's inputs and derived values, for JSON."""
        return {"code": self.code}


class EC8Spectrum(AbstractTargetSpectrum):
    """EN 1998-1:2004 Sect. 3.2.2.2 horizontal elastic response spectrum.

    With a_g = gamma_I a_gR (3.2.1(3)) and eta = sqrt(10 / (5 + xi)) >= 0.55
    (Eq. 3.6, xi = 100 `damping`, the viscous damping in percent):

        0    <= T <= T_B:  Se = a_g S [1 + T / T_B (2.5 eta - 1)]     (3.2)
        T_B  <= T <= T_C:  Se = 2.5 a_g S eta                          (3.3)
        T_C  <= T <= T_D:  Se = 2.5 a_g S eta T_C / T                  (3.4)
        T_D  <= T:         Se = 2.5 a_g S eta T_C T_D / T^2            (3.5)

    EN 1998-1 writes (3.5) for T_D <= T <= 4 s; beyond 4 s it is continued here
    (the code refers to Annex A, informative, for longer periods).

    **Fields:**

    - `a_gR`: reference peak ground acceleration on type A ground (g), >= 0.
    - `importance`: importance factor gamma_I (Table 4.3), > 0.
    - `ground`: ground type "A" .. "E" (Table 3.1).
    - `spectrum_type`: 1 or 2 (3.2.2.2(2)).
    - `damping`: viscous damping ratio (default 0.05, i.e. xi = 5 %), in [0, 0.5]
      (a ratio, as in the CLI's `--damping`; 5 % is 0.05).
    """

    a_gR: float = eqx.field(static=True)
    importance: float = eqx.field(static=True, default=1.0)
    ground: str = eqx.field(static=True, default="C")
    spectrum_type: int = eqx.field(static=True, default=1)
    damping: float = eqx.field(static=True, default=0.05)

    def __check_init__(self):
        _num("EC8Spectrum.a_gR", self.a_gR, ">= 0 (g) and finite", lambda v: v >= 0)
        _num("EC8Spectrum.importance", self.importance, "> 0", lambda v: v > 0)
        if self.spectrum_type not in EC8_GROUND_TYPES:
            raise ParameterError(
                f"EC8Spectrum.spectrum_type = {self.spectrum_type!r} is unknown: "
                "it must be 1 or 2 (EN 1998-1 3.2.2.2(2))."
            )
        if self.ground not in EC8_GROUND_TYPES[1]:
            raise ParameterError(
                f"EC8Spectrum.ground = {self.ground!r} is unknown: it must be one of "
                "'A', 'B', 'C', 'D', 'E' (EN 1998-1 Table 3.1; S1 and S2 need "
                "special studies)."
            )
        check_damping("EC8Spectrum.damping", self.damping)

    @property
    def code(self) -> str:
        return "EC8"

    @property
    def a_g(self) -> float:
        """Design ground acceleration on type A ground, a_g = gamma_I a_gR (g)."""
        return float(self.importance) * float(self.a_gR)

    @property
    def parameters(self) -> tuple[float, float, float, float]:
        """(S, T_B, T_C, T_D) of the ground and spectrum type (Tables 3.2, 3.3)."""
        return EC8_GROUND_TYPES[self.spectrum_type][self.ground]

    @property
    def xi(self) -> float:
        """The viscous damping in percent, xi = 100 `damping` (Eq. 3.6)."""
        return 100.0 * float(self.damping)

    @property
    def eta(self) -> float:
        """Damping correction factor eta = sqrt(10 / (5 + xi)) >= 0.55 (Eq. 3.6)."""
        return max(math.sqrt(10.0 / (5.0 + self.xi)), 0.55)

    @property
    def pga(self) -> float:
        """The zero-period value Se(0) = a_g S (g), the bound of 3.2.3.1.2(4)(b)."""
        return self.a_g * self.parameters[0]

    def __call__(self, T):
        """Se(T) (g) of Eqs. (3.2)-(3.5).

        **Arguments:** `T`: periods (s), >= 0, any shape.

        **Returns:** Se (g), shape of `T`.
        """
        T = _periods(T)
        S, TB, TC, TD = self.parameters
        ag, eta = self.a_g, self.eta
        plateau = 2.5 * ag * S * eta
        Tsafe = jnp.maximum(T, TB)
        return jnp.where(
            T <= TB,
            ag * S * (1.0 + T / TB * (2.5 * eta - 1.0)),
            jnp.where(
                T <= TC,
                plateau,
                jnp.where(T <= TD, plateau * TC / Tsafe, plateau * TC * TD / Tsafe**2),
            ),
        )

    def as_dict(self) -> dict:
        """Every input and derived value of the spectrum, for JSON.

        **Returns:** a dict with `code`, `spectrum_type`, `ground`, `a_gR_g`,
        `importance` (gamma_I), `a_g_g`, `S`, `damping`, `eta`, `T_B_s`, `T_C_s`,
        `T_D_s`.
        """
        S, TB, TC, TD = self.parameters
        return {
            "code": "EN 1998-1 3.2.2.2",
            "spectrum_type": int(self.spectrum_type),
            "ground": self.ground,
            "a_gR_g": float(self.a_gR),
            "importance": float(self.importance),
            "a_g_g": self.a_g,
            "S": S,
            "damping": float(self.damping),
            "eta": self.eta,
            "T_B_s": TB,
            "T_C_s": TC,
            "T_D_s": TD,
        }

    def describe(self) -> str:
        S, TB, TC, TD = self.parameters
        return (
            f"EN 1998-1 3.2.2.2 Type {self.spectrum_type}, ground {self.ground}: "
            f"a_gR = {self.a_gR:g} g, gamma_I = {self.importance:g}, a_g = "
            f"{self.a_g:.4g} g, S = {S:g}, damping {self.damping:g} (eta = "
            f"{self.eta:.4g}), T_B = {TB:g} s, T_C = {TC:g} s, T_D = {TD:g} s"
        )


def check_damping(name: str, value) -> float:
    """A viscous damping ratio in [0, 0.5]; a percentage is refused with a hint.

    **Arguments:** `name`: the parameter's name for the message; `value`: the ratio.

    **Returns:** the ratio as a float.
    """
    v = _num(name, value, "a ratio in [0, 0.5] (5 % is 0.05)", lambda v: v >= 0)
    if v > 0.5:
        raise ParameterError(
            f"{name} = {v!r} is out of range: the damping is a ratio in [0, 0.5], "
            f"not a percentage (5 % is 0.05; {v:g} would be {100 * v:g} %)."
        )
    return v


class ASCE7Spectrum(AbstractTargetSpectrum):
    """ASCE/SEI 7-22 Sect. 11.4.6 two-period design response spectrum.

    With T_0 = 0.2 S_D1 / S_DS and T_S = S_D1 / S_DS:

        T <  T_0:          Sa = S_DS (0.4 + 0.6 T / T_0)
        T_0 <= T <= T_S:   Sa = S_DS
        T_S <  T <= T_L:   Sa = S_D1 / T
        T_L <  T:          Sa = S_D1 T_L / T^2

    **Fields:**

    - `S_DS`: design spectral acceleration at short periods (g), > 0.
    - `S_D1`: design spectral acceleration at 1 s (g), > 0.
    - `T_L`: long-period transition period (s), > T_S (Chapter 22 maps).
    """

    S_DS: float = eqx.field(static=True)
    S_D1: float = eqx.field(static=True)
    T_L: float = eqx.field(static=True, default=8.0)

    def __check_init__(self):
        _num("ASCE7Spectrum.S_DS", self.S_DS, "> 0 (g) and finite", lambda v: v > 0)
        _num("ASCE7Spectrum.S_D1", self.S_D1, "> 0 (g) and finite", lambda v: v > 0)
        TS = float(self.S_D1) / float(self.S_DS)
        _num(
            "ASCE7Spectrum.T_L",
            self.T_L,
            f"> T_S = S_D1 / S_DS = {TS:g} s and finite",
            lambda v: v > TS,
        )

    @property
    def code(self) -> str:
        return "ASCE7"

    @property
    def T_0(self) -> float:
        """T_0 = 0.2 S_D1 / S_DS (s)."""
        return 0.2 * float(self.S_D1) / float(self.S_DS)

    @property
    def T_S(self) -> float:
        """T_S = S_D1 / S_DS (s)."""
        return float(self.S_D1) / float(self.S_DS)

    def __call__(self, T):
        """Sa(T) (g) of Sect. 11.4.6.

        **Arguments:** `T`: periods (s), >= 0, any shape.

        **Returns:** Sa (g), shape of `T`.
        """
        T = _periods(T)
        SDS, SD1, TL, T0, TS = self.S_DS, self.S_D1, self.T_L, self.T_0, self.T_S
        Tsafe = jnp.maximum(T, TS)
        return jnp.where(
            T < T0,
            SDS * (0.4 + 0.6 * T / T0),
            jnp.where(
                T <= TS,
                SDS,
                jnp.where(T <= TL, SD1 / Tsafe, SD1 * TL / Tsafe**2),
            ),
        )

    def as_dict(self) -> dict:
        """The inputs and corner periods, for JSON.

        **Returns:** a dict with `code`, `S_DS_g`, `S_D1_g`, `T_L_s`, `T_0_s`, `T_S_s`.
        """
        return {
            "code": "ASCE 7-22 11.4.6",
            "S_DS_g": float(self.S_DS),
            "S_D1_g": float(self.S_D1),
            "T_L_s": float(self.T_L),
            "T_0_s": self.T_0,
            "T_S_s": self.T_S,
        }

    def describe(self) -> str:
        return (
            f"ASCE 7-22 11.4.6, S_DS = {self.S_DS:g} g, S_D1 = {self.S_D1:g} g, "
            f"T_L = {self.T_L:g} s"
        )


def _float_tuple(x) -> tuple[float, ...]:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ParameterError(f"TabulatedSpectrum: expected a 1-D table, got {a.shape}.")
    return tuple(float(v) for v in a)


class TabulatedSpectrum(AbstractTargetSpectrum):
    """A user spectrum given at periods T_k (s), interpolated log-log.

    Between the tabulated periods ln Sa is linear in ln T; outside
    [T_1, T_n] the call is refused (no extrapolation).

    **Fields:**

    - `periods`: strictly increasing periods (s), > 0, at least 2.
    - `values`: Sa (g), > 0, same length.
    - `source`: a label (the file name).
    """

    periods: tuple[float, ...] = eqx.field(static=True, converter=_float_tuple)
    values: tuple[float, ...] = eqx.field(static=True, converter=_float_tuple)
    source: str = eqx.field(static=True, default="table")

    if TYPE_CHECKING:  # the converters take any 1-D table; mypy reads the fields

        def __init__(
            self,
            periods: Float[ArrayLike, " k"] | Sequence[float],
            values: Float[ArrayLike, " k"] | Sequence[float],
            source: str = "table",
        ) -> None: ...

    def __check_init__(self):
        p, v = np.asarray(self.periods, float), np.asarray(self.values, float)
        where = f" ({self.source})"
        if p.shape != v.shape or p.size < 2:
            raise ParameterError(
                f"TabulatedSpectrum{where}: periods and values must be 1-D of the same "
                f"length >= 2, got shapes {p.shape} and {v.shape}."
            )
        for name, arr in (("period", p), ("Sa", v)):
            bad = ~(np.isfinite(arr) & (arr > 0))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ParameterError(
                    f"TabulatedSpectrum{where}: {name} {arr[i]!r} at row {i} is out "
                    "of range: it must be > 0 and finite."
                )
        d = np.flatnonzero(np.diff(p) <= 0)
        if d.size:
            i = int(d[0]) + 1
            raise ParameterError(
                f"TabulatedSpectrum{where}: period {p[i]!r} s at row {i} does not "
                f"exceed the previous one ({p[i - 1]!r} s); periods must be "
                "strictly increasing."
            )

    @property
    def code(self) -> str:
        return "table"

    @classmethod
    def from_file(cls, path: str | Path) -> TabulatedSpectrum:
        """Read two columns T (s), Sa (g) from a text file.

        Blank lines and lines starting with `#` are skipped; columns are separated
        by whitespace or commas.

        **Arguments:** `path`: the file.

        **Returns:** a `TabulatedSpectrum` whose `source` is the file name.

        **Raises:** `ParameterError` naming the file and line of a malformed row.
        """
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"target spectrum file {str(path)!r} not found.")
        rows: list[tuple[float, float]] = []
        for lineno, T, Sa in two_column_rows(
            path, "T [s]  Sa [g]", ("T", "Sa"), (" s", " g")
        ):
            if rows and T <= rows[-1][0]:
                raise ParameterError(
                    f"{path}:{lineno}: period T = {T!r} s does not exceed the "
                    f"previous one ({rows[-1][0]!r} s); periods must be strictly "
                    "increasing."
                )
            rows.append((T, Sa))
        if len(rows) < 2:
            raise ParameterError(
                f"{path}: at least two rows 'T [s]  Sa [g]' are needed, found "
                f"{len(rows)}."
            )
        arr = np.array(rows)
        return cls(arr[:, 0], arr[:, 1], source=path.name)

    def __call__(self, T):
        """Sa(T) (g), log-log interpolation of the table.

        **Arguments:** `T`: periods (s) within [periods[0], periods[-1]].

        **Returns:** Sa (g), shape of `T`.
        """
        T = _periods(T)
        lo, hi = float(self.periods[0]), float(self.periods[-1])
        try:
            t = np.asarray(T)
        except Exception:  # traced: no range check
            t = None
        if (
            t is not None
            and t.size
            and (t.min() < lo * (1 - 1e-12) or t.max() > hi * (1 + 1e-12))
        ):
            bad = t.min() if t.min() < lo else t.max()
            raise ParameterError(
                f"period T = {float(bad)!r} s is outside the tabulated range "
                f"[{lo:g}, {hi:g}] s of {self.source}; the table is not extrapolated."
            )
        lp, lv = np.log(np.array(self.periods)), np.log(np.array(self.values))
        Tc = jnp.clip(T, lo, hi)
        return jnp.exp(jnp.interp(jnp.log(Tc), lp, lv))

    def as_dict(self) -> dict:
        """The table's source and size, for JSON."""
        return {"code": "table", "source": self.source, "rows": len(self.periods)}

    def describe(self) -> str:
        return f"tabulated spectrum {self.source} ({len(self.periods)} rows)"


_CODES = ("EC8", "ASCE7", "file")


def target_spectrum(code: str, **kwargs) -> AbstractTargetSpectrum:
    """Build a target spectrum from plain arguments.

    **Arguments:**

    - `code`: `"EC8"` (EN 1998-1 3.2.2.2), `"ASCE7"` (ASCE 7-22 11.4.6) or `"file"`.
    - EC8: `a_gR` (g) and `importance` (gamma_I, default 1), so that a_g =
      gamma_I a_gR; or `a_g` (g) itself (then gamma_I = 1 and a_gR = a_g; `a_g`
      with `importance` or `a_gR` is refused). `ground` ("A".."E", default "C"),
      `spectrum_type` (1 or 2, default 1), `damping` (ratio, default 0.05).
    - ASCE7: `S_DS` (g), `S_D1` (g), `T_L` (s, default 8).
    - file: `path`, a two-column text file T (s), Sa (g).

    **Returns:** an `EC8Spectrum`, `ASCE7Spectrum` or `TabulatedSpectrum`.
    """
    key = str(code).upper().replace(" ", "").replace("-", "")
    aliases = {
        "EC8": "EC8",
        "EN19981": "EC8",
        "EUROCODE8": "EC8",
        "ASCE7": "ASCE7",
        "ASCE722": "ASCE7",
        "FILE": "file",
        "TABLE": "file",
    }
    if key not in aliases:
        raise ParameterError(
            f"code = {code!r} is unknown: use one of {', '.join(map(repr, _CODES))}."
        )
    kind = aliases[key]
    try:
        if kind == "EC8":
            if "xi" in kwargs:
                raise ParameterError(
                    f"xi = {kwargs['xi']!r}: give damping as a ratio instead "
                    "(damping=0.05 for xi = 5 %)."
                )
            if "a_g" in kwargs:
                given = [k for k in ("a_gR", "importance") if k in kwargs]
                if given:
                    raise ParameterError(
                        f"give a_g (the design ground acceleration) or a_gR with "
                        f"importance (a_g = gamma_I a_gR), not a_g with {given[0]}."
                    )
                kwargs["a_gR"] = _num(
                    "a_g", kwargs.pop("a_g"), ">= 0 (g)", lambda v: v >= 0
                )
            return EC8Spectrum(**kwargs)
        if kind == "ASCE7":
            return ASCE7Spectrum(**kwargs)
        if set(kwargs) != {"path"}:
            raise ParameterError("code 'file' takes exactly one argument: path.")
        return TabulatedSpectrum.from_file(kwargs["path"])
    except TypeError as e:
        raise ParameterError(f"target_spectrum({code!r}, ...): {e}") from None
