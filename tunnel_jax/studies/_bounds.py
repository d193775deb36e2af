"""The box of a tuning problem: default bounds, command-line bounds, the starts
(the design's values and Halton points) and the sin^2 box transform."""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from ..model._params import ParameterError
from ..runner._axes import DESIGN_FIELDS
from ._theta import apply, current


__all__ = ["DEFAULT_BOUNDS", "parse_bounds"]

#: Box bounds used by `tune` where the caller gives none (the map ranges of
#: NOTES.md and the physical ranges of the other common design fields).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "T_h": (0.5, 3.0),
    "eta_I": (0.0, 0.5),
    "eta_h": (0.01, 0.3),
    "zeta_h": (0.0, 0.3),
    "beta": (-0.75, 0.75),
    "gamma": (0.05, 1.0),
    "u_y": (0.05, 0.5),
    "T_is": (1.0, 4.0),
    "zeta_is": (0.01, 0.3),
    "psi": (0.0, 1.0),
}


def parse_bounds(specs: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Parse command-line bounds `NAME=LO:HI` (e.g. `T_h=0.5:3.0`).

    **Arguments:** a sequence of strings.

    **Returns:** `{name: (lo, hi)}`. Raises `ParameterError` on a malformed one.
    """
    out: dict[str, tuple[float, float]] = {}
    for spec in specs:
        name, eq, rng = str(spec).partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            if not (eq and colon):
                raise ValueError
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError(
                f"bounds {spec!r} is not of the form NAME=LO:HI, e.g. T_h=0.5:3.0."
            ) from None
    return out


def _check_bounds(bounds, vary, structure, design) -> tuple[np.ndarray, np.ndarray]:
    bounds = {} if bounds is None else dict(bounds)
    extra = sorted(set(bounds) - set(vary))
    if extra:
        raise ParameterError(
            f"bounds names {extra[0]!r}, which is not varied (vary = {', '.join(vary)})."
        )
    lo, hi = np.empty(len(vary)), np.empty(len(vary))
    for i, f in enumerate(vary):
        if f in bounds:
            b = bounds[f]
        elif f in DEFAULT_BOUNDS:
            b = DEFAULT_BOUNDS[f]
        else:
            raise ParameterError(
                f"bounds: {f!r} has no default range; give bounds={{{f!r}: (lo, hi)}}."
            )
        try:
            a, c = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ParameterError(
                f"bounds[{f!r}] = {b!r} must be a pair (lo, hi) of numbers."
            ) from None
        if not (math.isfinite(a) and math.isfinite(c)) or a >= c:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}): the lower bound must be finite and "
                "below the upper bound."
            )
        try:
            apply(structure, design, (f,), [np.array([a, c])])
        except ParameterError as e:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}) is out of range: {e}"
            ) from e
        lo[i], hi[i] = a, c
    return lo, hi


def _halton(n: int, k: int) -> np.ndarray:
    """The first n points (after the origin) of the Halton sequence in [0, 1)^k."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61]
    if k > len(primes):
        raise ParameterError(f"at most {len(primes)} varied fields, got {k}.")
    out = np.empty((n, k))
    for j in range(k):
        b = primes[j]
        for i in range(n):
            f, r, m = 1.0, 0.0, i + 1
            while m > 0:
                f /= b
                r += f * (m % b)
                m //= b
            out[i, j] = r
    return out


def _check_starts(starts, structure, design, vary, lo, hi) -> np.ndarray:
    start = current(structure, design, vary)
    for f, v, a, c in zip(vary, start, lo, hi, strict=True):
        if not a <= v <= c:
            raise ParameterError(
                f"the start {f} = {float(v):g} (the value in the given "
                f"{'Design' if f in DESIGN_FIELDS else 'Structure'}) lies outside "
                f"its bounds [{float(a):g}, {float(c):g}]."
            )
    if isinstance(starts, bool):
        raise ParameterError(f"starts = {starts!r} must be an int or an array.")
    if isinstance(starts, int | np.integer):
        if starts < 1:
            raise ParameterError(f"starts = {starts!r} must be >= 1.")
        u = _halton(int(starts) - 1, len(vary))
        return np.vstack([start, lo + (hi - lo) * u])
    pts = np.asarray(starts, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != len(vary) or pts.shape[0] < 1:
        raise ParameterError(
            f"starts has shape {pts.shape}; it must be an int or an array of shape "
            f"(n, {len(vary)}) (one row per start, columns {', '.join(vary)})."
        )
    bad = ~np.all((pts >= lo) & (pts <= hi) & np.isfinite(pts), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"start {i} = {pts[i].tolist()} lies outside the bounds "
            f"{list(zip(lo.tolist(), hi.tolist(), strict=True))}."
        )
    return pts


# The box is mapped by theta = lo + (hi - lo) sin^2(phi): every phi is feasible,
# the model is never evaluated outside the box, and an optimum on a bound is a
# regular (quadratic) minimum in phi, reached at finite phi.
_EDGE = 1e-3  # starts on a bound are moved this fraction of the range inside


def _to_phi(theta, lo, hi):
    u = np.clip((theta - lo) / (hi - lo), _EDGE, 1 - _EDGE)
    return np.arcsin(np.sqrt(u))


def _to_theta(phi, lo, hi):
    return lo + (hi - lo) * jnp.sin(phi) ** 2
