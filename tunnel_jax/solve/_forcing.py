"""The forcing of the one kernel: the ground acceleration over a uniform grid of
intervals.

The kernel steps interval i = [t_i, t_i + dt] with `substeps` solver steps; the
forcing gives each interval's arguments once (`interval(i)`) and the acceleration
at a local time tau in [0, dt] from them (`at(args, tau)`), so no step computes
floor(t / dt).
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from ..ground._motion import Harmonic, Record
from ..model._params import as_float


__all__ = ["AbstractForcing", "HarmonicForcing", "SampledForcing"]


class AbstractForcing(eqx.Module):
    """The ground acceleration xdd_G on a uniform grid of intervals."""

    @property
    @abc.abstractmethod
    def dt(self) -> Float[Array, ""]:
        """The length of one interval (s)."""

    @property
    @abc.abstractmethod
    def n_intervals(self) -> int | Int[Array, ""]:
        """The default number of intervals to integrate."""

    @abc.abstractmethod
    def interval(self, i: Int[ArrayLike, ""]):
        """The arguments of interval i (a pytree of scalars)."""

    @abc.abstractmethod
    def at(self, args, tau: Float[ArrayLike, ""]) -> Float[Array, ""]:
        """xdd_G (m/s^2) at local time tau in [0, dt] of the interval `args`."""

    def end(self, args) -> Float[Array, ""]:
        """xdd_G at the end of the interval (the next sample)."""
        return self.at(args, self.dt)


class SampledForcing(AbstractForcing):
    """A sampled record, linearly interpolated between its samples and multiplied
    by `scale` (a batchable amplitude factor, as IDA needs).

    **Arguments:**

    - `accel`: the samples (m/s^2).
    - `sample_dt`: the sample interval (s).
    - `scale`: the amplitude factor (default 1).
    """

    accel: Float[Array, " n"]
    sample_dt: Float[Array, ""] = eqx.field(converter=as_float)
    scale: Float[ArrayLike, ""] = 1.0  # a Python float stays weakly typed

    @classmethod
    def from_record(
        cls, record: Record, scale: Float[ArrayLike, ""] = 1.0
    ) -> SampledForcing:
        return cls(record.accel, record.dt, scale)

    @property
    def dt(self):
        return self.sample_dt

    @property
    def n_intervals(self) -> int:
        return self.accel.shape[-1] - 1

    def interval(self, i):
        a0, a1 = self.accel[i], self.accel[i + 1]
        return self.scale * a0, self.scale * (a1 - a0) / self.sample_dt

    def at(self, args, tau):
        a_i, slope_i = args
        return a_i + slope_i * tau


class HarmonicForcing(AbstractForcing):
    """xdd_G = a sin(Omega t) with `steps_per_period` intervals per period. The
    phase is taken modulo the period, so the time never grows.

    **Arguments:**

    - `Omega`: circular frequency (rad/s).
    - `a`: amplitude (m/s^2).
    - `steps_per_period`: intervals per period (an integer, may be traced).
    - `periods`: the default number of periods to integrate.
    """

    Omega: Float[Array, ""] = eqx.field(converter=as_float)
    a: Float[Array, ""] = eqx.field(converter=as_float)
    steps_per_period: Int[ArrayLike, ""] = eqx.field(converter=jnp.asarray)
    periods: Int[ArrayLike, ""] = eqx.field(converter=jnp.asarray, default=1)

    @classmethod
    def from_harmonic(cls, harmonic: Harmonic, steps_per_period, periods=1):
        return cls(harmonic.Omega, harmonic.a, steps_per_period, periods)

    @property
    def period(self):
        return 2 * jnp.pi / self.Omega

    @property
    def dt(self):
        return self.period / self.steps_per_period

    @property
    def n_intervals(self):
        return self.periods * self.steps_per_period

    def interval(self, i):
        return (i % self.steps_per_period) * self.dt

    def at(self, args, tau):
        return self.a * jnp.sin(self.Omega * (args + tau))
