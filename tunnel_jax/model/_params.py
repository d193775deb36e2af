"""Parameter pytrees: the fixed structure (tunnel, frame, content, soil) and the design.

Every numeric field is an array leaf, so `jax.vmap` and `jax.grad` work over any of
them. Values are SI (kg, m, s, N). Names follow the paper (Sects. 2-4, Table 1).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float


__all__ = [
    "FIELD_UNITS",
    "Coefficients",
    "Design",
    "ParameterError",
    "Structure",
    "as_float",
    "calibrate",
    "concrete",
    "in_range",
]


class ParameterError(ValueError):
    """A parameter value outside its allowed range."""


def as_float(x) -> Array:
    """`x` as a JAX array of a floating dtype (integers and booleans become the
    default float; a float keeps its precision): the converter of the parameter
    fields."""
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(float)
    return x


def _leaf(doc: str):
    return eqx.field(converter=as_float, metadata={"doc": doc})


def concrete(x) -> np.ndarray | None:
    """The value of `x` as numpy, or None under a JAX transformation."""
    if isinstance(x, jax.core.Tracer):
        return None
    try:
        return np.asarray(x)
    except Exception:  # pragma: no cover - abstract values
        return None


# (predicate, description) of each allowed range.
_RANGES = {
    "pos": (lambda v: v > 0, "> 0"),
    "nonneg": (lambda v: v >= 0, ">= 0"),
    "unit": (lambda v: (v >= 0) & (v <= 1), "in [0, 1]"),
    "finite": (lambda v: v == v, "finite"),  # NaN fails; inf is caught by isfinite
}


#: The allowed range of every field (checked at construction where the values
#: are concrete, and by `in_range` where they are traced).
_STRUCTURE_RULES = {
    **dict.fromkeys(
        ["m1", "J1", "l_x", "l_y", "l_z", "m2", "J2", "l_x_star", "l_y_star"], "pos"
    ),
    "m_c": "pos",
    "x_c": "finite",
    "y_c": "finite",
    "K": "pos",
    "zeta_s": "nonneg",
    "g": "nonneg",
}
_DESIGN_RULES = {
    "T_is": "pos",
    "zeta_is": "nonneg",
    "T_h": "pos",
    "zeta_h": "nonneg",
    "eta_h": "pos",
    "eta_I": "nonneg",
    "psi": "unit",
    "A": "pos",
    "beta": "finite",
    "gamma": "pos",
    "n": "pos",
    "u_y": "pos",
}


def in_range(structure, design):
    """True where every field of `structure` and `design` lies in its range, as a
    JAX boolean (traceable: the check that holds under jit, vmap and grad, where
    the constructors' checks cannot see the values). The studies make a point
    whose parameters are out of range `failed`, with NaN outputs.

    After `tunnel_jax.configure(error_if=True)`, an out-of-range value raises
    instead, when the compiled function runs (`equinox.error_if`, the message
    naming the field and its range; the value itself is traced and cannot be
    printed).

    **Returns:** a boolean array (the batch shape of the leaves).
    """
    from .._config import traced_error_if

    raise_ = traced_error_if()
    ok = jnp.asarray(True)
    for module, rules in ((structure, _STRUCTURE_RULES), (design, _DESIGN_RULES)):
        for name, rule in rules.items():
            v = jnp.asarray(getattr(module, name))
            good = jnp.isfinite(v) & _RANGES[rule][0](v)
            if raise_:
                cls = type(module).__name__
                text = _RANGES[rule][1]
                good = eqx.error_if(
                    good,
                    ~good,
                    f"{cls}.{name} is out of range (a traced value): it must be "
                    f"{text}{' and finite' if rule != 'finite' else ''}.",
                )
            ok = ok & good
    return ok


def _check(module: eqx.Module, rules: dict[str, str]) -> None:
    cls = type(module).__name__
    for name, rule in rules.items():
        value = concrete(getattr(module, name))
        if value is None:
            continue
        pred, text = _RANGES[rule]
        ok = np.isfinite(value) & pred(value)
        if not np.all(ok):
            bad = value if value.ndim == 0 else value[~ok].ravel()[0]
            unit = FIELD_UNITS.get(name, "")
            raise ParameterError(
                f"{cls}.{name} = {float(bad)!r}{unit} is out of range: it must be "
                f"{text}{' and finite' if rule != 'finite' else ''}."
            )


FIELD_UNITS = {
    "m1": " kg",
    "J1": " kg m^2",
    "l_x": " m",
    "l_y": " m",
    "l_z": " m",
    "m2": " kg",
    "J2": " kg m^2",
    "l_x_star": " m",
    "l_y_star": " m",
    "m_c": " kg",
    "x_c": " m",
    "y_c": " m",
    "K": " N/m^3",
    "g": " m/s^2",
    "T_is": " s",
    "T_h": " s",
    "u_y": " m",
}


class _Replaceable(eqx.Module):
    def replace(self, **changes):
        """Return a copy with some fields changed, e.g. `design.replace(T_h=1.5)`.

        **Arguments:** field names and their new values.

        **Returns:** a new module of the same type (validated like the original).
        """
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ParameterError(
                f"{type(self).__name__} has no field {unknown[0]!r}; "
                f"known fields: {', '.join(sorted(names))}."
            )
        return dataclasses.replace(self, **changes)

    def astype(self, dtype):
        """The same parameters with every leaf in `dtype` (e.g. `jnp.float32`): the
        computations on them then run in that precision.

        **Arguments:**

        - `dtype`: a floating dtype.

        **Returns:** a new module of the same type.
        """
        if not jnp.issubdtype(dtype, jnp.floating):
            raise ParameterError(
                f"{type(self).__name__}.astype: dtype = {dtype!r} must be a floating "
                "dtype (jnp.float32 or jnp.float64)."
            )
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), self)

    @classmethod
    def stack(cls, modules):
        """Modules of this type stacked leaf by leaf along a new leading axis, so
        that `jax.vmap(f)(stacked)` maps over them.

        **Arguments:**

        - `modules`: a non-empty sequence of modules of this type, each leaf of
          the same shape across them.

        **Returns:** one module whose every leaf has a leading axis of
        `len(modules)`.
        """
        modules = list(modules)
        if not modules:
            raise ParameterError(f"{cls.__name__}.stack needs at least one module.")
        for i, m in enumerate(modules):
            if type(m) is not cls:
                raise ParameterError(
                    f"{cls.__name__}.stack: item {i} is a {type(m).__name__}, not a "
                    f"{cls.__name__}."
                )
        return jax.tree.map(lambda *xs: jnp.stack(xs), *modules)

    @classmethod
    def in_axes(cls, *batched: str, axis: int = 0):
        """The `in_axes` of `jax.vmap` for a module of this type whose fields
        `batched` carry a batch axis and the others not, e.g.
        `jax.vmap(f, in_axes=(None, Design.in_axes("T_h", "eta_I")))(structure,
        Design(T_h=T_h_values, eta_I=eta_I_values))`.

        **Arguments:**

        - `batched`: the names of the batched fields.
        - `axis`: their batch axis (default 0).

        **Returns:** a module of this type with `axis` at the batched fields and
        None at the others (a pytree prefix for `in_axes`).
        """
        names = cls.field_names()
        unknown = sorted(set(batched) - set(names))
        if unknown:
            raise ParameterError(
                f"{cls.__name__} has no field {unknown[0]!r}; known fields: "
                f"{', '.join(names)}."
            )
        treedef = jax.tree.structure(cls())
        return jax.tree.unflatten(
            treedef, [axis if n in batched else None for n in names]
        )

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def __repr__(self) -> str:
        """One line with the values and their units, e.g. `Design(T_is=2 s, ...)`."""
        from ._format import format_fields

        return format_fields(self, FIELD_UNITS)

    def __str__(self) -> str:
        """One field per line: name, value with its unit, meaning."""
        from ._format import _field_docs, format_module

        return format_module(self, FIELD_UNITS, _field_docs(self))


class Structure(_Replaceable):
    """The fixed system per tunnel interval l_z: tunnel, internal frame, content, soil.

    Defaults are Table 1 of the paper with content case c1 (Sect. 4.1).

    **Arguments:**

    - `m1`, `J1`: tunnel mass (kg) and moment of inertia about z (kg m^2).
    - `l_x`, `l_y`: tunnel half-width and half-height (m).
    - `l_z`: spacing of the internal frames (m).
    - `m2`, `J2`: frame mass (kg) and moment of inertia (kg m^2).
    - `l_x_star`, `l_y_star`: frame half-width and half-height (m). (Paper: l_x*, l_y*.)
    - `m_c`, `x_c`, `y_c`: content mass (kg) and centre of mass (m).
    - `K`: subgrade reaction modulus (N/m^3); k_s = K l_z.
    - `zeta_s`: soil damping ratio of Eq. 10.
    - `g`: gravitational acceleration of the model (m/s^2).
    """

    m1: Float[Array, "*b"] = _leaf("tunnel mass, kg")
    J1: Float[Array, "*b"] = _leaf("tunnel moment of inertia, kg m^2")
    l_x: Float[Array, "*b"] = _leaf("tunnel half-width, m")
    l_y: Float[Array, "*b"] = _leaf("tunnel half-height, m")
    l_z: Float[Array, "*b"] = _leaf("frame spacing, m")
    m2: Float[Array, "*b"] = _leaf("frame mass, kg")
    J2: Float[Array, "*b"] = _leaf("frame moment of inertia, kg m^2")
    l_x_star: Float[Array, "*b"] = _leaf("frame half-width, m")
    l_y_star: Float[Array, "*b"] = _leaf("frame half-height, m")
    m_c: Float[Array, "*b"] = _leaf("content mass, kg")
    x_c: Float[Array, "*b"] = _leaf("content centre x, m")
    y_c: Float[Array, "*b"] = _leaf("content centre y, m")
    K: Float[Array, "*b"] = _leaf("subgrade reaction modulus, N/m^3")
    zeta_s: Float[Array, "*b"] = _leaf("soil damping ratio")
    g: Float[Array, "*b"] = _leaf("gravity, m/s^2")

    def __init__(
        self,
        m1: ArrayLike = 117_660.6,
        J1: ArrayLike = 724_715.5,
        l_x: ArrayLike = 2.425,
        l_y: ArrayLike = 1.85,
        l_z: ArrayLike = 6.0,
        m2: ArrayLike = 1_368.78,
        J2: ArrayLike = 3_903.6,
        l_x_star: ArrayLike = 1.65,
        l_y_star: ArrayLike = 1.275,
        m_c: ArrayLike = 1_407.08,
        x_c: ArrayLike = 0.0,
        y_c: ArrayLike = -0.802,
        K: ArrayLike = 166_667e3,
        zeta_s: ArrayLike = 0.1,
        g: ArrayLike = 9.81,
    ):
        self.m1, self.J1, self.l_x, self.l_y, self.l_z = m1, J1, l_x, l_y, l_z  # type: ignore[assignment]  # the field converter makes an Array
        self.m2, self.J2, self.l_x_star, self.l_y_star = m2, J2, l_x_star, l_y_star  # type: ignore[assignment]  # the field converter makes an Array
        self.m_c, self.x_c, self.y_c = m_c, x_c, y_c  # type: ignore[assignment]  # the field converter makes an Array
        self.K, self.zeta_s, self.g = K, zeta_s, g  # type: ignore[assignment]  # the field converter makes an Array

    def __check_init__(self):
        _check(self, _STRUCTURE_RULES)

    @classmethod
    def content(cls, case: str = "c1", **changes) -> Structure:
        """Table 1 with content case `"c1"` or `"c2"` of Sect. 4.1.

        c1: m_c = 1407.08 kg at (0, -0.802) m. c2: m_c = 3 m_c1 = 4221.24 kg at
        (1, -0.802) m.
        """
        if case == "c1":
            base = cls()
        elif case == "c2":
            base = cls(m_c=4_221.24, x_c=1.0, y_c=-0.802)
        else:
            raise ParameterError(f"content case {case!r} is unknown: use 'c1' or 'c2'.")
        return base.replace(**changes) if changes else base

    @property
    def k_s(self) -> Array:
        """Winkler stiffness per unit side length, k_s = K l_z (N/m^2)."""
        return self.K * self.l_z

    @property
    def c_s(self) -> Array:
        """Winkler damping per unit side length from Eq. 10 (kg/(s m)).

        Uses the total mass m1 + m2 + m_c, also for the non-isolated reference
        system, because the soil is the same soil.
        """
        m_tot = self.m1 + self.m2 + self.m_c
        return self.zeta_s * jnp.sqrt(2 * self.K * self.l_z * m_tot / self.l_y)


class Design(_Replaceable):
    """The isolation and HMDI design (Sects. 2.6 and 4).

    Defaults are the fixed parameters of Sect. 4.2 (zeta_is = 0.1, zeta_h = 0,
    psi = 0, A = 1, gamma = 0.25, n = 1) with the map parameters of Figs. 12-16
    (T_is = 2 s, eta_h = 0.1, eta_I = 0.2, u_y = 0.2 m), hardening (beta = -0.5)
    and T_h = 2 s.

    **Arguments:**

    - `T_is`, `zeta_is`: isolation target period (s) and damping ratio (Eq. 17).
    - `T_h`, `zeta_h`: HMDI target period (s) and damping ratio (Eq. 19).
    - `eta_h`, `eta_I`: HMD mass and inertance as fractions of m2 + m_c (Eqs. 20-21).
    - `psi`: post-yield to initial stiffness ratio, in [0, 1] (Eq. 3).
    - `A`, `beta`, `gamma`, `n`: Bouc-Wen parameters (Eq. 4; paper's A_h is `A`).
      beta < 0 is hardening, beta > 0 softening.
    - `u_y`: yield displacement (m).
    """

    T_is: Float[Array, "*b"] = _leaf("isolation period, s")
    zeta_is: Float[Array, "*b"] = _leaf("isolation damping ratio")
    T_h: Float[Array, "*b"] = _leaf("HMDI period, s")
    zeta_h: Float[Array, "*b"] = _leaf("HMDI damping ratio")
    eta_h: Float[Array, "*b"] = _leaf("HMD mass ratio")
    eta_I: Float[Array, "*b"] = _leaf("inertance ratio")
    psi: Float[Array, "*b"] = _leaf("post-yield stiffness ratio")
    A: Float[Array, "*b"] = _leaf("Bouc-Wen A")
    beta: Float[Array, "*b"] = _leaf("Bouc-Wen beta (<0 hardening)")
    gamma: Float[Array, "*b"] = _leaf("Bouc-Wen gamma")
    n: Float[Array, "*b"] = _leaf("Bouc-Wen exponent")
    u_y: Float[Array, "*b"] = _leaf("yield displacement, m")

    def __init__(
        self,
        T_is: ArrayLike = 2.0,
        zeta_is: ArrayLike = 0.1,
        T_h: ArrayLike = 2.0,
        zeta_h: ArrayLike = 0.0,
        eta_h: ArrayLike = 0.1,
        eta_I: ArrayLike = 0.2,
        psi: ArrayLike = 0.0,
        A: ArrayLike = 1.0,
        beta: ArrayLike = -0.5,
        gamma: ArrayLike = 0.25,
        n: ArrayLike = 1.0,
        u_y: ArrayLike = 0.2,
    ):
        self.T_is, self.zeta_is, self.T_h, self.zeta_h = T_is, zeta_is, T_h, zeta_h  # type: ignore[assignment]  # the field converter makes an Array
        self.eta_h, self.eta_I, self.psi = eta_h, eta_I, psi  # type: ignore[assignment]  # the field converter makes an Array
        self.A, self.beta, self.gamma, self.n, self.u_y = A, beta, gamma, n, u_y  # type: ignore[assignment]  # the field converter makes an Array

    def __check_init__(self):
        _check(self, _DESIGN_RULES)

    @classmethod
    def tmd_benchmark(cls) -> Design:
        """The FE benchmark of Sect. 3 (Table 2): a linear TMD, psi = 1, eta_I = 0."""
        return cls(
            T_is=2.0, zeta_is=0.1, T_h=2.0, zeta_h=0.1, eta_h=0.1, eta_I=0.0, psi=1.0
        )


class Coefficients(eqx.Module):
    """Calibrated stiffness, damping and mass coefficients (Eqs. 10, 17-21).

    **Fields:** `k_s`, `c_s` (soil, per unit length), `k_is`, `c_is` (each of the
    four isolators), `M_h`, `M_I`, `k_h`, `c_h` (HMDI): JAX arrays, or numpy
    where the parameters are (the host's step bound).
    """

    k_s: Float[ArrayLike, "*b"]
    c_s: Float[ArrayLike, "*b"]
    k_is: Float[ArrayLike, "*b"]
    c_is: Float[ArrayLike, "*b"]
    M_h: Float[ArrayLike, "*b"]
    M_I: Float[ArrayLike, "*b"]
    k_h: Float[ArrayLike, "*b"]
    c_h: Float[ArrayLike, "*b"]


def check_parameters(structure, design) -> None:
    """Raise a `ParameterError` unless `structure` is a `Structure` and `design` a
    `Design` (the one type check of every study's parameters)."""
    if not isinstance(structure, Structure):
        raise ParameterError(
            f"structure must be a Structure, got {type(structure).__name__}."
        )
    if not isinstance(design, Design):
        raise ParameterError(f"design must be a Design, got {type(design).__name__}.")


def calibrate(structure: Structure, design: Design) -> Coefficients:
    """Device coefficients from target periods and damping ratios.

    **Arguments:**

    - `structure`: the fixed system.
    - `design`: the isolation and HMDI design.

    **Returns:** a `Coefficients` module (Eq. 10 for the soil, Eq. 17 for the
    isolators, Eqs. 18-21 for the HMDI).
    """
    m_is = structure.m2 + structure.m_c
    k_is = jnp.pi**2 * m_is / design.T_is**2
    c_is = jnp.pi * m_is / design.T_is * design.zeta_is
    M_h = design.eta_h * m_is
    M_I = design.eta_I * m_is
    M = M_h + M_I
    k_h = 4 * jnp.pi**2 * M / design.T_h**2
    c_h = 4 * jnp.pi * M / design.T_h * design.zeta_h
    return Coefficients(
        k_s=structure.k_s,
        c_s=structure.c_s,
        k_is=k_is,
        c_is=c_is,
        M_h=M_h,
        M_I=M_I,
        k_h=k_h,
        c_h=c_h,
    )
