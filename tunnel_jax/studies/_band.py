"""`FrequencyBand`: harmonic base excitation over a band of Omega, for the linear
systems (the TMD, psi = 1), with steady-state amplitudes from the exact transfer
function of `Model.matrices()`; it stands wherever a record does in the tuner,
the peak functions and the sensitivity maps (e.g. H-infinity tuning)."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..model._params import (
    ParameterError,
    as_float,
    concrete,
)
from ..solve._kernel import all_finite
from ..systems._model import Model
from ._linear import transfer
from ._reduction import pnorm


__all__ = ["FrequencyBand"]


class FrequencyBand(eqx.Module):
    """Harmonic base excitation xdd_G = a sin(Omega t) over a band of Omega.

    For linear systems only (`"isolated"`, `"fixed"`, or `"hmdi"` with psi = 1,
    the TMD): the steady-state amplitudes come from the exact transfer function
    of `Model.matrices()`, (K - Omega^2 M + i Omega C) Q = -r a, and the peak is
    the maximum over the band's Omega values (or their p-norm with `smooth`).
    It can stand wherever a `Record` is taken in this module.

    **Arguments:**

    - `Omega`: the circular frequencies (rad/s), 1-D, increasing, > 0.
    - `a`: the amplitude (m/s^2), default 0.1 g with g = 9.81 m/s^2.
    - `name`: a label (static).
    """

    Omega: Float[Array, " m"] = eqx.field(converter=as_float)
    a: Float[Array, ""] = eqx.field(converter=as_float, default=0.981)
    name: str = eqx.field(static=True, default="band")

    def __check_init__(self):
        w, a = concrete(self.Omega), concrete(self.a)
        if w is not None and (
            w.ndim != 1
            or w.size < 2
            or not np.all(np.isfinite(w))
            or np.any(w <= 0)
            or np.any(np.diff(w) <= 0)
        ):
            raise ParameterError(
                f"FrequencyBand {self.name!r}: Omega must be 1-D with at least 2 "
                "finite, positive, strictly increasing values (rad/s)."
            )
        if a is not None and not (np.all(np.isfinite(a)) and np.all(a > 0)):
            raise ParameterError(
                f"FrequencyBand {self.name!r}: a = {a!r} must be > 0 and finite (m/s^2)."
            )

    def maxima(self, model: Model, smooth) -> tuple[dict[str, Array], Array]:
        """The band's peak of every output signal of the system (its maximum over
        Omega, or the p-norm with `smooth`) from the exact transfer function, and
        whether they are finite.

        **Arguments:** `model`, a linear `Model`; `smooth`, None or the p-norm's p.

        **Returns:** ({signal: peak}, ok).
        """
        amps = transfer(model, self.Omega, self.a)
        amps = {k: jnp.abs(amps[k]) for k in model.system.peak_outputs}
        if smooth is None:
            pk = {k: jnp.max(v) for k, v in amps.items()}
        else:
            pk = {k: pnorm(v, smooth) for k, v in amps.items()}
        return pk, all_finite(pk)

    def anonymous(self) -> "FrequencyBand":
        """The band without its (static) name: equal bands share one compiled
        function."""
        return FrequencyBand(self.Omega, self.a, name="band")

    def attrs(self) -> dict:
        """The band's provenance attributes."""
        w = np.asarray(self.Omega)
        return {
            "record_name": self.name,
            "band_Omega_min": float(w[0]),
            "band_Omega_max": float(w[-1]),
            "band_n": np.int32(w.size),
            "band_a": float(self.a),
        }
