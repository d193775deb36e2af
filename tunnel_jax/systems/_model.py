"""A configuration (structure, design, system) and its vector field.

`Model` holds the parameters and the system; `Model.prepare()` gives the
`Dynamics`, the one vector field that every solver integrates.
"""

from __future__ import annotations

import typing
from typing import Literal, TypeAlias

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..model._params import (
    Coefficients,
    Design,
    ParameterError,
    Structure,
    calibrate,
    check_parameters,
)
from ._base import AbstractSystem
from ._frame import HMDIFrame, IsolatedFrame
from ._tunnel import NonIsolatedTunnel


__all__ = [
    "DOFS",
    "SYSTEMS",
    "Dynamics",
    "Model",
    "SystemLike",
    "SystemName",
    "as_system",
]

#: The name of one of the paper's systems.
SystemName: TypeAlias = Literal["fixed", "isolated", "hmdi"]
#: What a public function takes as `system`: an alias or a system object.
SystemLike: TypeAlias = SystemName | AbstractSystem

#: The alias table: the only place where a system's name is interpreted.
_ALIASES: dict[str, AbstractSystem] = {
    s.name: s for s in (NonIsolatedTunnel(), IsolatedFrame(), HMDIFrame())
}
SYSTEMS: tuple[SystemName, ...] = typing.get_args(SystemName)
DOFS: dict[str, tuple[str, ...]] = {k: _ALIASES[k].dofs for k in SYSTEMS}


def as_system(system: SystemLike) -> AbstractSystem:
    """The system object for an alias (`"fixed"`, `"isolated"`, `"hmdi"`) or a
    system object itself.

    **Arguments:**

    - `system`: an alias or an `AbstractSystem`.

    **Returns:** an `AbstractSystem`. Raises `ParameterError` for an unknown name.
    """
    if isinstance(system, AbstractSystem):
        return system
    try:
        return _ALIASES[system]
    except (KeyError, TypeError):
        raise ParameterError(
            f"system = {system!r} is unknown: use one of {', '.join(SYSTEMS)}."
        ) from None


def dense(nested) -> Array:
    """A nested list of scalars (a vector or a matrix; Python numbers or arrays of
    one shape) as one array, of shape `(n,)` or `(n, m)` + the entries' shape.

    What `jnp.asarray(nested)` gives, built as a sum of entries times one-hot
    constants instead of by concatenation: under `jit(vmap)` over inputs placed
    with a `NamedSharding`, the concatenation of sharded (batched) and unsharded
    (unbatched or literal) entries failed ("Resource axis: p ... not found in
    mesh: ()", issue #22); multiplication broadcasts them as any arithmetic does.

    **Arguments:**

    - `nested`: a list of scalars or a list of equal-length lists of scalars.

    **Returns:** the array, in the entries' promoted dtype.
    """
    rows = [list(r) for r in nested] if isinstance(nested[0], list | tuple) else None
    flat = [x for r in rows for x in r] if rows is not None else list(nested)
    shape: tuple[int, ...] = (len(flat),)
    if rows is not None:
        shape = (len(rows), len(rows[0]))
        if any(len(r) != len(rows[0]) for r in rows):
            raise ValueError("dense: the rows have different lengths.")
    dtype = jnp.result_type(*flat)
    batch = jnp.broadcast_shapes(*(jnp.shape(x) for x in flat))
    basis = np.eye(len(flat), dtype=dtype).reshape((len(flat),) + shape)
    out = jnp.zeros(shape + batch, dtype)
    for k, x in enumerate(flat):
        e = basis[k].reshape(shape + (1,) * len(batch))
        out = out + e * jnp.asarray(x, dtype)
    return jax.lax.convert_element_type(out, dtype)


class Model(eqx.Module):
    """One configuration: the structure, the design and which system to simulate.

    **Arguments:**

    - `structure`: a `Structure`.
    - `design`: a `Design` (ignored by `"fixed"`; only T_is and zeta_is are used by
      `"isolated"`).
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem` (static).
    """

    structure: Structure
    design: Design
    system: AbstractSystem = eqx.field(static=True)

    def __init__(
        self, structure: Structure, design: Design, system: SystemLike = "hmdi"
    ) -> None:
        check_parameters(structure, design)
        self.structure = structure
        self.design = design
        self.system = as_system(system)

    @property
    def dofs(self) -> tuple[str, ...]:
        return self.system.dofs

    @property
    def n_dof(self) -> int:
        return self.system.n_dof

    @property
    def n_state(self) -> int:
        return self.system.n_state

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.system.state_names

    def coefficients(self) -> Coefficients:
        return calibrate(self.structure, self.design)

    def matrices(self) -> dict[str, Float[Array, "..."]]:
        """Dense M, C, K, the ground influence vector r, the gravity load G and the
        HMDI direction b, transcribed from Eq. 16 (or Eq. 27) so that

            M q'' + C q' + K q + F_nl b = -r xdd_G + G,

        with F_nl = k_h u_y (1 - psi) z the hysteretic part of F_h (zero for the
        linear systems; psi k_h and c_h are inside K and C).

        **Returns:** a dict with keys `M`, `C`, `K`, `r`, `G`, `b`.
        """
        m = self.system.matrices(self.structure, self.coefficients(), self.design)
        return {k: dense(v) for k, v in m.items()}

    def linear_matrices(self) -> dict[str, Float[Array, "..."]]:
        """`matrices()` of the linear(ised) system: the hysteretic part of the HMDI
        link by its initial tangent, k_h (1 - psi) A, added to K.

        **Returns:** a dict with keys `M`, `C`, `K`, `r`, `G`, `b`.
        """
        m = self.matrices()
        if self.system.n_hysteretic:
            c, d = self.coefficients(), self.design
            k_nl = c.k_h * (1 - d.psi) * d.A
            m["K"] = m["K"] + k_nl * jnp.outer(m["b"], m["b"])
        return m

    def equilibrium(self) -> tuple[Array, ...]:
        """The static equilibrium under gravity, as a state tuple (at rest, z = 0).

        Gravity deflects only v1 and phi1; u1 = u2 = 0 and u_h = phi1 l_y*, so that
        Delta_h = 0.
        """
        z0 = jnp.zeros_like(self.structure.m1 + self.design.T_h)
        q = self.system.equilibrium(self.structure, self.coefficients())
        qs = tuple(q[d] + z0 for d in self.dofs)
        return qs + (z0,) * (self.n_dof + self.system.n_hysteretic)

    def prepare(self) -> Dynamics:
        """Precompute everything that is constant in time (calibration, the inverse
        of the mass matrix) for the vector field."""
        return Dynamics.from_model(self)


class Dynamics(eqx.Module):
    """The vector field of one system with its time-invariant coefficients.

    Built by `Model.prepare()`. Call it as `dyn.rates(y, xdd_G)`; it returns the
    time derivative of the state and the generalised accelerations.
    """

    system: AbstractSystem = eqx.field(static=True)
    c: Coefficients
    s: Structure
    d: Design
    Minv: tuple
    prepared: object = None

    @classmethod
    def from_model(cls, model: Model) -> Dynamics:
        s, c, d = model.structure, model.coefficients(), model.design
        Minv = model.system.mass_inverse(s, c)
        return cls(model.system, c, s, d, Minv, model.system.prepared_rates(s, c, d))

    def split(self, y):
        """(q, q', z) of a state tuple."""
        nd = self.system.n_dof
        return y[:nd], y[nd : 2 * nd], y[2 * nd :]

    def forces(self, y, ag):
        """The generalised forces f (M q'' = f) of Eqs. 24-26 with the ground and
        gravity loads, and the rates of the hysteretic variables."""
        q, qd, z = self.split(y)
        return self.system.forces(self.s, self.c, self.d, q, qd, z, ag)

    def rates(self, y, ag):
        """State derivative and generalised accelerations at state `y`, xdd_G = `ag`.

        **Returns:** `(dy, qdd)`, tuples of scalars.
        """
        if self.prepared is not None:  # the per-design constants folded
            return self.prepared(tuple(y), ag)
        _, qd, _ = self.split(y)
        f, dz = self.forces(y, ag)
        qdd = self.system.accelerations(self.Minv, f)
        return tuple(qd) + tuple(qdd) + tuple(dz), qdd

    def outputs(self, y, qdd, ag) -> dict[str, Array]:
        """Physical outputs at one instant: a_c (absolute, m/s^2), u_c, and for the
        isolated systems u2, the stroke u2 - u1, and for the HMDI u_h, a_h
        (absolute), Delta_h, F_h and z."""
        return self.system.outputs(self.s, self.c, self.d, y, qdd, ag)
