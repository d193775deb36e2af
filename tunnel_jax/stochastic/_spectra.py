"""Stationary ground-acceleration spectra as state-space filters of white noise.

Conventions (SI): S(omega) is two-sided, in m^2/s^3, over -inf < omega < inf, and
the variance of the ground acceleration is its integral over the whole axis. The
driving white noise w has the two-sided spectral density S0, that is
E[w(t) w(t + tau)] = 2 pi S0 delta(tau). Each spectrum is a linear filter

    xf' = Af xf + Bf w,    xdd_G = Cf xf + Df w,

whose squared transfer function from w to xdd_G is S(omega) / S0.
"""

from __future__ import annotations

import abc
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..model._params import ParameterError, as_float, concrete
from ._peak import davenport_peak_factor


__all__ = [
    "AbstractGroundSpectrum",
    "CloughPenzien",
    "KanaiTajimi",
    "WhiteNoise",
    "davenport_peak_factor",
    "pga_to_S0",
]

#: Default cut-off (rad/s) of the spectral moments of the ground acceleration in the
#: PGA relation: 25 Hz, the usual upper limit of processed strong-motion records.
OMEGA_CUT = 2 * math.pi * 25.0


def _check_positive(cls, **values) -> None:
    for name, v in values.items():
        c = concrete(v)
        if c is None:
            continue
        ok = np.isfinite(c) & (c > 0)
        if not np.all(ok):
            bad = c if c.ndim == 0 else c[~ok].ravel()[0]
            raise ParameterError(
                f"{cls}.{name} = {float(bad)!r} is out of range: it must be > 0 and "
                "finite."
            )


class AbstractGroundSpectrum(eqx.Module):
    """A stationary ground-acceleration spectrum given by a white-noise filter.

    Subclasses are final; their fields are arrays (batchable, differentiable).
    """

    S0: eqx.AbstractVar[Float[Array, ""]]

    @abc.abstractmethod
    def filter(self) -> tuple[Array, Array, Array, Array]:
        """The filter (Af, Bf, Cf, Df): xf' = Af xf + Bf w, xdd_G = Cf xf + Df w.

        **Returns:** arrays of shapes (nf, nf), (nf,), (nf,), () (nf may be 0).
        """

    def psd(self, omega: Float[ArrayLike, "*n"]) -> Float[Array, "*n"]:
        """The two-sided spectral density S(omega) (m^2/s^3) from the filter.

        **Arguments:**

        - `omega`: circular frequencies (rad/s).

        **Returns:** S(omega), the shape of `omega`.
        """
        Af, Bf, Cf, Df = self.filter()
        w = jnp.asarray(omega, dtype=float)
        nf = Af.shape[0]
        if nf == 0:
            return self.S0 * jnp.ones_like(w) * Df**2
        eye = jnp.eye(nf)

        def h(wi):
            x = jnp.linalg.solve(1j * wi * eye - Af, Bf.astype(complex))
            return Cf @ x + Df

        H = jnp.vectorize(h)(w)
        return self.S0 * jnp.abs(H) ** 2

    def variance(self) -> Array:
        """The variance of the ground acceleration, the integral of S over the
        whole axis (m^2/s^4); inf for white noise."""
        from ._lyapunov import lyapunov

        Af, Bf, Cf, Df = self.filter()
        if Af.shape[0] == 0:
            return jnp.inf * self.S0
        P = lyapunov(Af, 2 * jnp.pi * self.S0 * jnp.outer(Bf, Bf))
        return jnp.where(Df == 0, Cf @ P @ Cf, jnp.inf)


class KanaiTajimi(AbstractGroundSpectrum):
    """The Kanai-Tajimi spectrum

        S(omega) = S0 (omega_g^4 + 4 zeta_g^2 omega_g^2 omega^2)
                   / ((omega_g^2 - omega^2)^2 + 4 zeta_g^2 omega_g^2 omega^2),

    the absolute acceleration of a soil oscillator (omega_g, zeta_g) on white-noise
    bedrock. Variance: pi S0 omega_g (1 + 4 zeta_g^2) / (2 zeta_g).

    **Arguments:**

    - `S0`: the two-sided white-noise density (m^2/s^3).
    - `omega_g`: the soil frequency (rad/s); `zeta_g`: the soil damping ratio.
    """

    S0: Float[Array, ""] = eqx.field(converter=as_float)
    omega_g: Float[Array, ""] = eqx.field(converter=as_float)
    zeta_g: Float[Array, ""] = eqx.field(converter=as_float)

    def __check_init__(self):
        _check_positive(
            "KanaiTajimi", S0=self.S0, omega_g=self.omega_g, zeta_g=self.zeta_g
        )

    def filter(self):
        wg, zg = self.omega_g, self.zeta_g
        # xf'' + 2 zeta_g omega_g xf' + omega_g^2 xf = -w, xdd_G = xf'' + w.
        Af = jnp.array([[0.0, 1.0], [-(wg**2), -2 * zg * wg]])
        Bf = jnp.array([0.0, -1.0]) + 0 * wg
        Cf = jnp.stack([-(wg**2), -2 * zg * wg])
        return Af, Bf, Cf, 0.0 * wg

    def variance(self):
        wg, zg = self.omega_g, self.zeta_g
        return jnp.pi * self.S0 * wg * (1 + 4 * zg**2) / (2 * zg)


class CloughPenzien(AbstractGroundSpectrum):
    """The Clough-Penzien spectrum: Kanai-Tajimi times the high-pass filter

        omega^4 / ((omega_f^2 - omega^2)^2 + 4 zeta_f^2 omega_f^2 omega^2),

    which removes the Kanai-Tajimi spectrum's finite ground-displacement
    singularity at omega = 0.

    **Arguments:**

    - `S0`, `omega_g`, `zeta_g`: as for `KanaiTajimi`.
    - `omega_f`, `zeta_f`: the high-pass filter's frequency (rad/s) and damping.
    """

    S0: Float[Array, ""] = eqx.field(converter=as_float)
    omega_g: Float[Array, ""] = eqx.field(converter=as_float)
    zeta_g: Float[Array, ""] = eqx.field(converter=as_float)
    omega_f: Float[Array, ""] = eqx.field(converter=as_float)
    zeta_f: Float[Array, ""] = eqx.field(converter=as_float)

    def __check_init__(self):
        _check_positive(
            "CloughPenzien",
            S0=self.S0,
            omega_g=self.omega_g,
            zeta_g=self.zeta_g,
            omega_f=self.omega_f,
            zeta_f=self.zeta_f,
        )

    def filter(self):
        wg, zg, wf, zf = self.omega_g, self.zeta_g, self.omega_f, self.zeta_f
        z0 = 0.0 * wg
        # Kanai-Tajimi (x1, x2) as above; a = -(wg^2 x1 + 2 zg wg x2);
        # xp'' + 2 zf wf xp' + wf^2 xp = a, xdd_G = xp'' (the high pass).
        Af = jnp.array(
            [
                [z0, 1.0 + z0, z0, z0],
                [-(wg**2), -2 * zg * wg, z0, z0],
                [z0, z0, z0, 1.0 + z0],
                [-(wg**2), -2 * zg * wg, -(wf**2), -2 * zf * wf],
            ]
        )
        Bf = jnp.array([0.0, -1.0, 0.0, 0.0]) + z0
        Cf = jnp.stack([-(wg**2), -2 * zg * wg, -(wf**2), -2 * zf * wf])
        return Af, Bf, Cf, z0


class WhiteNoise(AbstractGroundSpectrum):
    """Ideal white noise, S(omega) = S0 at every frequency (infinite variance: the
    response of the filtered systems stays finite, but no PGA relation applies).

    **Arguments:**

    - `S0`: the two-sided density (m^2/s^3).
    """

    S0: Float[Array, ""] = eqx.field(converter=as_float)

    def __check_init__(self):
        _check_positive("WhiteNoise", S0=self.S0)

    def filter(self):
        z = jnp.zeros((0,)) + 0 * self.S0
        return jnp.zeros((0, 0)), z, z, 1.0 + 0 * self.S0


def _moments(psd: AbstractGroundSpectrum, omega_cut, n: int = 20001):
    """lambda_0 and lambda_2 of S(omega) truncated at |omega| <= omega_cut."""
    w = jnp.linspace(0.0, omega_cut, n)
    s = psd.psd(w)
    return 2 * jnp.trapezoid(s, w), 2 * jnp.trapezoid(w**2 * s, w)


def pga_to_S0(
    pga: float,
    duration: float,
    psd: AbstractGroundSpectrum,
    omega_cut: float = OMEGA_CUT,
) -> Array:
    """The S0 whose spectrum has the expected PGA `pga` over `duration`.

    E[PGA] = p sigma_a with sigma_a^2 = lambda_0 and Davenport's peak factor p of
    the zero-upcrossing rate nu0 = sqrt(lambda_2 / lambda_0) / (2 pi); the moments
    lambda_k = int |omega|^k S(omega) d omega are taken over |omega| <= omega_cut
    (default 25 Hz): the Kanai-Tajimi and Clough-Penzien accelerations have an
    infinite lambda_2 without a cut-off. S scales with S0, so

        S0 = (pga / p)^2 / lambda_0(S0 = 1).

    **Arguments:**

    - `pga`: the expected peak ground acceleration (m/s^2).
    - `duration`: the strong-motion duration T (s).
    - `psd`: the spectrum's shape (its own S0 is ignored).
    - `omega_cut`: the cut-off of the moments (rad/s).

    **Returns:** S0 (m^2/s^3).
    """
    for name, v in (("pga", pga), ("duration", duration), ("omega_cut", omega_cut)):
        c = concrete(v)
        if c is not None and not (np.all(np.isfinite(c)) and np.all(c > 0)):
            raise ParameterError(
                f"pga_to_S0: {name} = {float(np.ravel(c)[0])!r} is out of range: it "
                "must be > 0 and finite."
            )
    unit = eqx.tree_at(lambda p: p.S0, psd, jnp.asarray(1.0))
    lam0, lam2 = _moments(unit, omega_cut)
    nu0 = jnp.sqrt(lam2 / lam0) / (2 * jnp.pi)
    p = davenport_peak_factor(nu0, duration)
    return (pga / p) ** 2 / lam0
