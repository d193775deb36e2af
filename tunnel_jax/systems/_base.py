"""The abstract system: what every system of the paper provides.

A system is static configuration (it has no fields): its degrees of freedom, its
equations of motion (Eq. 16 or Eq. 27) as dense matrices and as the nonlinear
vector field's forces, its static equilibrium, its outputs and its energies. The
parameters live in `Structure`, `Design` and the calibrated `Coefficients`.

The state of every system is a flat tuple of scalars `(q..., qdot..., z...)`, so
that `jax.vmap` over parameters turns it into a struct of arrays.
"""

import abc

import equinox as eqx
from equinox import AbstractClassVar
from jaxtyping import Array

from ..model._params import Coefficients, Design, Structure


__all__ = ["AbstractSystem"]


class AbstractSystem(eqx.Module):
    """One of the paper's systems. Subclasses are final and have no fields.

    **Class attributes:**

    - `name`: the alias used by the API and the CLI (`"fixed"`, `"isolated"`,
      `"hmdi"`).
    - `label`: a human-readable name.
    - `dofs`: the generalised coordinates, in the order of the matrices.
    - `n_hysteretic`: the number of hysteretic variables z after the velocities.
    - `peak_outputs`: the outputs whose peaks `peaks` reports.
    - `unread_fields`: `Design`/`Structure` fields that the system does not read
      (an axis over one of them gives a constant map).
    - `outputs_filter_stiff_mode`: True where the outputs (a_c, u2) are filtered
      from the stiffest (soil) mode by the isolators, so that a step needs only to be
      stable for it; False where an output is that mode itself (the non-isolated
      tunnel), so that the step must also resolve it (`solve._step`).
    """

    name: AbstractClassVar[str]
    label: AbstractClassVar[str]
    dofs: AbstractClassVar[tuple[str, ...]]
    n_hysteretic: AbstractClassVar[int]
    peak_outputs: AbstractClassVar[tuple[str, ...]]
    unread_fields: AbstractClassVar[frozenset[str]]
    outputs_filter_stiff_mode: AbstractClassVar[bool]

    # ------------------------------------------------------------ structure
    @property
    def n_dof(self) -> int:
        return len(self.dofs)

    @property
    def n_state(self) -> int:
        return 2 * self.n_dof + self.n_hysteretic

    @property
    def state_names(self) -> tuple[str, ...]:
        z = ("z",) if self.n_hysteretic else ()
        return self.dofs + tuple("d" + d for d in self.dofs) + z

    def __str__(self) -> str:
        return self.name

    # Systems of one type are equal (they have no fields); compare names with
    # `system.name == "hmdi"` (or `as_system("hmdi")`).
    def __eq__(self, other) -> bool:
        return type(self) is type(other)

    def __hash__(self) -> int:
        return hash(type(self))

    # ------------------------------------------------------- the model
    @abc.abstractmethod
    def matrices(self, s: Structure, c: Coefficients, d: Design) -> dict[str, list]:
        """Dense M, C, K, r, G, b (nested lists of scalars) so that

            M q'' + C q' + K q + F_nl b = -r xdd_G + G,

        with F_nl the hysteretic part of the HMDI force (zero for linear systems).
        """

    @abc.abstractmethod
    def mass_inverse(self, s: Structure, c: Coefficients) -> tuple:
        """The time-invariant inverse of the mass matrix, in the form that
        `accelerations` uses."""

    @abc.abstractmethod
    def forces(self, s: Structure, c: Coefficients, d: Design, q, qd, z, ag):
        """The generalised forces f (M q'' = f) at state (q, q', z) under xdd_G = ag,
        and the hysteretic rate dz (a tuple, empty for linear systems)."""

    @abc.abstractmethod
    def accelerations(self, Minv: tuple, f: tuple) -> tuple[Array, ...]:
        """q'' = M^-1 f."""

    def prepared_rates(self, s: Structure, c: Coefficients, d: Design):
        """The vector field with its per-design constants computed once, as a
        callable `(y, ag) -> (dy, qdd)`, or None (the default): then `Dynamics`
        uses `forces` and `accelerations`."""
        return None

    @abc.abstractmethod
    def equilibrium(self, s: Structure, c: Coefficients) -> dict[str, Array]:
        """The static equilibrium under gravity, as a dict over `dofs`."""

    @abc.abstractmethod
    def outputs(self, s: Structure, c: Coefficients, d: Design, y, qdd, ag):
        """Physical outputs at one instant (dict): at least `a_c` (absolute) and
        `u_c`."""

    @abc.abstractmethod
    def displacement_outputs(self, s: Structure) -> dict[str, list]:
        """The displacement outputs as linear combinations of q (coefficient lists
        over `dofs`): `u_c` and, where they apply, `u2`, `stroke`, `u_h`. Used by the
        exact transfer functions; a_c = -Omega^2 u_c + a."""

    # ------------------------------------------------------------ energies
    @abc.abstractmethod
    def kinetic_energy(self, s: Structure, c: Coefficients, v: dict) -> Array:
        """Eq. 11 in coordinates relative to the ground (v: velocities by DOF)."""

    @abc.abstractmethod
    def ground_momentum(self, s: Structure, c: Coefficients, v: dict) -> Array:
        """The momentum that the ground acceleration works on: the input power is
        -xdd_G times it."""

    @abc.abstractmethod
    def device_energies(self, s, c, d, q: dict, v: dict, z: tuple):
        """The devices' energies and power: (elastic energy of the isolators, their
        dissipation rate, elastic energy of the HMDI link's linear part, its viscous
        dissipation rate, the rate of hysteretic work); zeros where absent."""
