"""A stationary ground spectrum as a load case of the tuner (`tunnel_jax.tune`):
it stands where a `Record` stands, and its response is the stationary random one
(`stochastic_response`), smooth and differentiable, so no p-norm is needed."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from ..model._params import ParameterError, as_float, concrete
from ._peak import AbstractPeakFactor, as_peak_factor
from ._response import _DAVENPORT, stochastic_response
from ._spectra import AbstractGroundSpectrum


__all__ = ["StationaryLoad"]

_STATISTICS = ("rms", "peak")


class StationaryLoad(eqx.Module):
    """A stationary ground-acceleration spectrum as a load case of `tune`.

    Under it the tuner's objective is the RMS (`statistic="rms"`) or the expected
    peak (`"peak"`, with `peak_factor` over `duration`) of a_c / g, and its
    u2 limit applies to the expected peak u2 / (2 l_x); both from
    `stochastic_response` (a Lyapunov solve; for the HMDI the equivalent-linear
    fixed point, differentiated implicitly). The response is smooth, so the
    tuner's p schedule does not change it, and its "true" value (the re-evaluation
    at the optimum) is the same function.

    **Arguments:**

    - `psd`: a `KanaiTajimi`, `CloughPenzien` or `WhiteNoise`.
    - `duration`: the duration of the expected peaks (s), > 0.
    - `peak_factor`: `Davenport()` (default) or `Vanmarcke()`.
    - `statistic`: `"rms"` or `"peak"`, of a_c (static).
    - `name`: a label (static).
    """

    psd: AbstractGroundSpectrum
    duration: Array | float = eqx.field(converter=as_float, default=20.0)
    peak_factor: AbstractPeakFactor = _DAVENPORT
    statistic: str = eqx.field(static=True, default="rms")
    name: str = eqx.field(static=True, default="stationary")

    def __check_init__(self):
        if not isinstance(self.psd, AbstractGroundSpectrum):
            raise ParameterError(
                f"StationaryLoad.psd must be a KanaiTajimi, CloughPenzien or "
                f"WhiteNoise, got {type(self.psd).__name__}."
            )
        as_peak_factor(self.peak_factor)
        if self.statistic not in _STATISTICS:
            raise ParameterError(
                f"StationaryLoad.statistic = {self.statistic!r} is unknown: use "
                "'rms' or 'peak'."
            )
        c = concrete(self.duration)
        if c is not None and not (np.all(np.isfinite(c)) and np.all(c > 0)):
            raise ParameterError(
                f"StationaryLoad.duration = {float(np.ravel(c)[0])!r} s is out of "
                "range: it must be > 0 and finite."
            )

    def evaluate(self, structure, design, system) -> tuple[Array, Array, Array]:
        """(a_c / g, expected peak u2 / (2 l_x), failed) at one design.

        **Arguments:** `structure`, `design`, `system` as for
        `stochastic_response`.

        **Returns:** the objective's value (RMS or expected peak of a_c / g), the
        constrained value, and whether the fixed point failed or the equivalent
        system is unstable.
        """
        r = stochastic_response(
            structure,
            design,
            self.psd,
            system,
            duration=self.duration,
            peak_factor=self.peak_factor,
        )
        a = (r.rms if self.statistic == "rms" else r.peak)["a_c"] / structure.g
        u = r.peak["u2"] / (2 * structure.l_x)
        failed = ~(r.converged & r.stable & jnp.isfinite(a) & jnp.isfinite(u))
        return a, u, failed
