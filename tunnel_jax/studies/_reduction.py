"""How the tuner reduces the peaks of several records to one objective: their
mean, their worst (a smooth maximum while it optimises), or the one record.

The reductions are types (`Mean`, `Worst`, `Single`); `tune`, `pareto_front` and
the CLI also take their names (`"mean"`, `"worst"`, `"single"`), turned into the
type at the boundary by `as_reduction`.
"""

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from equinox import AbstractClassVar
from jaxtyping import Array, Float

from ..model._params import ParameterError


__all__ = ["AbstractReduction", "Mean", "Single", "Worst", "as_reduction", "pnorm"]


def pnorm(x, p):
    """(sum |x_i|^p)^(1/p) of a non-negative vector, scaled by its (gradient-free)
    max for range safety."""
    m = jax.lax.stop_gradient(jnp.maximum(jnp.max(x), 1e-300))
    return m * jnp.sum((x / m) ** p) ** (1.0 / p)


class AbstractReduction(eqx.Module):
    """The tuning objective over records. Subclasses are final and have no fields.

    **Class attribute:** `name`, the alias (`"mean"`, `"worst"`, `"single"`).
    """

    name: AbstractClassVar[str]

    @abc.abstractmethod
    def smooth(self, a: Float[Array, " r"], p) -> Float[Array, ""]:
        """The differentiable objective of the records' smooth peaks `a` at the
        smoothing exponent `p` (what BFGS minimises)."""

    @abc.abstractmethod
    def true(self, a: np.ndarray) -> np.ndarray:
        """The objective of the true peaks `a` (..., r), over the last axis."""

    def check(self, n_records: int) -> None:
        """Refuse a number of records the reduction does not take."""


class Mean(AbstractReduction):
    """The mean over the records (EN 1998-1 4.3.3.4.3 with at least 7 records)."""

    name = "mean"

    def smooth(self, a, p):
        return jnp.mean(a)

    def true(self, a):
        return np.mean(a, axis=-1)


class Worst(AbstractReduction):
    """The worst record: the p-norm over the records while optimising (a smooth
    maximum), the maximum of the true peaks."""

    name = "worst"

    def smooth(self, a, p):
        return pnorm(a, p)

    def true(self, a):
        return np.max(a, axis=-1)


class Single(AbstractReduction):
    """One record only."""

    name = "single"

    def smooth(self, a, p):
        return jnp.mean(a)

    def true(self, a):
        return np.mean(a, axis=-1)

    def check(self, n_records):
        if n_records != 1:
            raise ParameterError(
                f"objective = 'single' needs exactly one record, got {n_records}."
            )


_REDUCTIONS: dict[str, type[AbstractReduction]] = {
    "mean": Mean,
    "worst": Worst,
    "single": Single,
}


def as_reduction(objective) -> AbstractReduction:
    """The reduction of `objective`: an `AbstractReduction`, or its name.

    **Arguments:** `objective`, `Mean()`, `Worst()`, `Single()` or `"mean"`,
    `"worst"`, `"single"`.

    **Returns:** the `AbstractReduction`.
    """
    if isinstance(objective, AbstractReduction):
        return objective
    if isinstance(objective, str) and objective in _REDUCTIONS:
        return _REDUCTIONS[objective]()
    raise ParameterError(
        f"objective = {objective!r} is unknown: use 'mean', 'worst' or 'single' "
        "(or tunnel_jax.studies.Mean(), Worst(), Single())."
    )
