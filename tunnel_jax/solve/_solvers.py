"""Fixed-step Runge-Kutta solvers for the one integration kernel."""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax
import numpy as np


__all__ = ["RK4", "FsalRK4"]


_rk4_tableau = diffrax.ButcherTableau(
    a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
    b_error=np.zeros(4),
    c=np.array([0.5, 0.5, 1.0]),
)


class RK4(diffrax.AbstractERK):
    """The classical 4th-order Runge-Kutta method, for constant steps only.

    (diffrax has no classical RK4; it is written here as a Butcher tableau. Its
    error estimate is zero, so do not pair it with an adaptive controller.)
    """

    tableau = _rk4_tableau
    interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

    def order(self, terms):
        return 4


class FsalRK4(diffrax.AbstractSolver):
    """The classical 4th-order Runge-Kutta method with its stages unrolled, carrying
    f(t1, y1) from one step to the next (first same as last), for constant steps.

    Each step evaluates the vector field four times: at the midpoint twice, at t1
    (stage 4), and at the new point (t1, y1). The last one is the next step's first
    stage, so a step costs four evaluations like `RK4`, and the derivative at the new
    point (the accelerations there) comes for free. The numbers are those of `RK4`
    up to rounding; dense output is the cubic Hermite interpolant. For `ODETerm`s
    only, and without an error estimate (do not pair it with an adaptive controller).
    """

    term_structure: ClassVar = diffrax.ODETerm
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = (
        diffrax.ThirdOrderHermitePolynomialInterpolation
    )

    def order(self, terms):
        return 4

    def init(self, terms, t0, t1, y0, args):
        return terms.vf(t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        f0 = solver_state
        if made_jump is not False:  # after a jump the carried f(t0, y0) is stale
            f0 = jax.lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: f0)
        h = t1 - t0
        y1, f1 = self.advance(terms.vf, t0, t1, y0, args, f0)
        dense_info = dict(
            y0=y0,
            y1=y1,
            k0=jax.tree.map(lambda f: h * f, f0),
            k1=jax.tree.map(lambda f: h * f, f1),
        )
        return y1, None, dense_info, f1, diffrax.RESULTS.successful

    @staticmethod
    def advance(vf, t0, t1, y0, args, f0):
        """One step from (t0, y0) with f0 = vf(t0, y0, args): `(y1, f1)`, the new
        state and vf(t1, y1, args) (the next step's first stage). `step` without
        its dense output: the kernel's hot path.

        **Arguments:** the vector field `vf(t, y, args)`, the step's ends `t0` and
        `t1`, the state `y0` (a pytree), `args` and the carried `f0`.

        **Returns:** `(y1, f1)`.
        """
        h = t1 - t0
        t_half = t0 + 0.5 * h

        def ahead(c, k):
            return jax.tree.map(lambda y, k: y + c * k, y0, k)

        # Stages written out, no stage loop over stacked buffers: XLA fuses the step.
        k2 = vf(t_half, ahead(0.5 * h, f0), args)
        k3 = vf(t_half, ahead(0.5 * h, k2), args)
        k4 = vf(t1, ahead(h, k3), args)
        combine = lambda y, a, b, c, d: y + h / 6 * ((a + d) + 2 * (b + c))
        y1 = jax.tree.map(combine, y0, f0, k2, k3, k4)
        return y1, vf(t1, y1, args)  # FSAL: the next step's first stage

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
