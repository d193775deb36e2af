"""Peak factors of a stationary Gaussian process: the expected largest |x| over a
duration T, E[max |x|] = p sigma_x, from the spectral moments of x,

    lambda_k = int_-inf^inf |omega|^k S_x(omega) d omega    (k = 0, 1, 2),

sigma_x^2 = lambda_0, the mean zero-upcrossing rate nu0 = sqrt(lambda_2 /
lambda_0) / (2 pi) (Hz) and Vanmarcke's bandwidth
delta = sqrt(1 - lambda_1^2 / (lambda_0 lambda_2)) in [0, 1].

`Davenport()` (1964) takes Poisson crossings of the levels +-r sigma (nu0 and T
only); `Vanmarcke()` (1975) counts the clumps of crossings of a narrow-band
process (delta as well), and is lower for narrow bands and short durations.
"""

from __future__ import annotations

import abc
import math
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..model._params import ParameterError


__all__ = [
    "AbstractPeakFactor",
    "Davenport",
    "Vanmarcke",
    "davenport_peak_factor",
    "vanmarcke_cdf",
]

_EULER = 0.5772156649015329


def davenport_peak_factor(nu0, duration):
    """Davenport's (1964) expected peak factor of |x| of a stationary Gaussian
    process over `duration`: with N = 2 nu0 T crossings of zero (both signs),

        p = sqrt(2 ln N) + 0.5772 / sqrt(2 ln N)    (p >= 1, N >= e^(1/2)).

    **Arguments:**

    - `nu0`: the mean zero-upcrossing rate (Hz), sqrt(lambda_2/lambda_0) / (2 pi).
    - `duration`: T (s).

    **Returns:** the peak factor p, E[max |x|] ~ p sigma_x.
    """
    N = jnp.maximum(2 * nu0 * duration, math.exp(0.5))
    r = jnp.sqrt(2 * jnp.log(N))
    return r + _EULER / r


def vanmarcke_cdf(r, nu0, duration, delta, exponent=1.2):
    """Vanmarcke's (1975) probability that |x| stays below r sigma_x over T,

        F(r) = (1 - e^(-r^2/2)) exp(-2 nu0 T (1 - exp(-sqrt(pi/2) delta_e r))
                                    / (e^(r^2/2) - 1)),

    delta_e = delta^exponent (his empirical 1.2 for the two-sided barrier): the
    factor (1 - e^(-r^2/2)) is the probability of starting below the barrier
    (the Rayleigh envelope), the rate is that of the clumps of crossings of
    +-r sigma_x.

    **Arguments:** `r` (levels / sigma_x), `nu0` (Hz), `duration` T (s), `delta`
    the bandwidth, `exponent` of delta_e.

    **Returns:** F(r), broadcast.
    """
    r = jnp.asarray(r)
    de = jnp.asarray(delta) ** exponent
    rate = -jnp.expm1(-math.sqrt(math.pi / 2) * de * r) / jnp.expm1(r**2 / 2)
    return -jnp.expm1(-(r**2) / 2) * jnp.exp(-2 * nu0 * duration * rate)


class AbstractPeakFactor(eqx.Module):
    """A peak factor p(lambda_0, lambda_1, lambda_2, T): E[max |x|] = p sigma_x.

    Subclasses are final. `needs_lambda1` says whether lambda_1 (a frequency-
    domain integral, see `stochastic_response`) is used.
    """

    name: ClassVar[str]
    needs_lambda1: ClassVar[bool]

    @abc.abstractmethod
    def __call__(self, lam0, lam1, lam2, duration) -> Array:
        """The peak factor.

        **Arguments:**

        - `lam0`, `lam1`, `lam2`: the spectral moments of x (two-sided, over the
          whole axis): lambda_0 = sigma_x^2, lambda_2 = sigma_x'^2 (inf where x'
          carries white noise); `lam1` is ignored where `needs_lambda1` is False.
        - `duration`: T (s).

        **Returns:** p (>= 1 for Davenport; Rayleigh's sqrt(pi/2) in Vanmarcke's
        narrow-band limit).
        """


def _nu0(lam0, lam2):
    return jnp.sqrt(lam2 / jnp.maximum(lam0, 1e-300)) / (2 * jnp.pi)


class Davenport(AbstractPeakFactor):
    """Davenport's (1964) expected peak factor, Poisson crossings at the rate nu0:

        p = sqrt(2 ln N) + 0.5772 / sqrt(2 ln N),    N = 2 nu0 T (N >= e^(1/2)).

    Accurate for broad-band processes and many cycles; conservative for narrow
    bands (lightly damped responses) and short durations.
    """

    name: ClassVar[str] = "davenport"
    needs_lambda1: ClassVar[bool] = False

    def __call__(self, lam0, lam1, lam2, duration):
        return davenport_peak_factor(_nu0(lam0, lam2), duration)


class Vanmarcke(AbstractPeakFactor):
    """Vanmarcke's (1975) expected peak factor from first passage,

        p = int_0^inf (1 - F(r)) dr,

    with F his first-passage distribution of the peak `vanmarcke_cdf` (nu0,
    T and the bandwidth delta = sqrt(1 - lambda_1^2/(lambda_0 lambda_2)),
    delta_e = delta^1.2). Limits: delta -> 0 (or T -> 0) gives the Rayleigh mean
    sqrt(pi/2) (the envelope does not change over T); delta = 1 and many
    crossings approach Davenport. The integral is by Gauss-Legendre (16 panels of
    16 nodes over 0 < r < sqrt(2 ln(1 + 2 nu0 T)) + 8; against a fine Simpson
    rule its error is below 1e-8 for 2 nu0 T <= 1e9).

    **Arguments:**

    - `exponent`: the exponent of delta_e = delta^exponent (1.2, Vanmarcke's
      empirical value for the two-sided barrier; 1 gives his original form).
    """

    exponent: float = eqx.field(static=True, default=1.2)
    name: ClassVar[str] = "vanmarcke"
    needs_lambda1: ClassVar[bool] = True

    def __check_init__(self):
        e = self.exponent
        if not (isinstance(e, int | float) and math.isfinite(e) and 0 < e <= 3):
            raise ParameterError(
                f"Vanmarcke.exponent = {e!r} is out of range: it must be in (0, 3]."
            )

    def __call__(self, lam0, lam1, lam2, duration):
        lam0, lam1, lam2 = (jnp.asarray(v, dtype=float) for v in (lam0, lam1, lam2))
        finite = jnp.isfinite(lam2) & jnp.isfinite(lam1)
        l0 = jnp.maximum(lam0, 1e-300)
        l2 = jnp.where(finite, jnp.maximum(lam2, 1e-300), 1.0)
        l1 = jnp.where(finite, lam1, 0.0)
        delta = jnp.sqrt(jnp.clip(1 - l1**2 / (l0 * l2), 0.0, 1.0))
        nu0 = _nu0(l0, l2)
        return jnp.where(finite, self._p(nu0, duration, delta), jnp.inf)

    def _p(self, nu0, duration, delta):
        x, w = _NODES
        duration = jnp.asarray(duration, dtype=float)
        nT = 2 * nu0 * duration
        r_hi = jnp.sqrt(2 * jnp.log1p(nT)) + 8.0
        edges = jnp.linspace(0.0, 1.0, _PANELS + 1)
        a, b = edges[:-1, None], edges[1:, None]
        s = (0.5 * (b - a) * x + 0.5 * (a + b)).ravel()  # in (0, 1)
        ws = (0.5 * (b - a) * w).ravel()
        r = jnp.expand_dims(r_hi, -1) * s
        F = vanmarcke_cdf(
            r,
            jnp.expand_dims(nu0, -1),
            jnp.expand_dims(duration, -1),
            jnp.expand_dims(delta, -1),
            self.exponent,
        )
        return r_hi * jnp.sum((1 - F) * ws, axis=-1)


_PANELS = 16
_NODES = tuple(np.polynomial.legendre.leggauss(16))


def as_peak_factor(peak_factor: AbstractPeakFactor) -> AbstractPeakFactor:
    """Check `peak_factor` (an `AbstractPeakFactor` instance)."""
    if not isinstance(peak_factor, AbstractPeakFactor):
        raise ParameterError(
            f"peak_factor = {peak_factor!r} is not a peak factor: pass "
            "tunnel_jax.stochastic.Davenport() or Vanmarcke()."
        )
    return peak_factor
