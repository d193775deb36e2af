"""Differentiable tuning: gradients of peak responses, smooth peaks, sensitivity maps,
gradient-based (robust) HMDI design and Pareto fronts.

- `peak_function`: a pure `f(theta) -> scalar` peak response of any fields of
  `Design` or `Structure`, to jit/grad/vmap in other JAX code;
- `sensitivities`: the value and the gradient dict at the current parameters;
- `sensitivity_map`: value and gradients over a two-field grid (one jitted vmap);
- `tune`: minimise the (smooth) peak a_c/g for one record, or the mean / worst over a
  suite, inside box bounds and an optional u2/(2 l_x) limit, from several starts in
  parallel; the optimum is re-evaluated with the true peaks of `tunnel_jax.peaks`;
- `pareto_front`: the (a_c/g, u2/(2 l_x)) front by sweeping the displacement limit,
  and `plot_pareto`, the front drawn over a map;
- `FrequencyBand`: harmonic excitation over a band of Omega for the linear systems
  (the TMD, psi = 1), with steady-state amplitudes from the exact transfer function
  of `Model.matrices()`; it stands wherever a record does (e.g. H-infinity tuning).

The peaks come from a fixed-step RK4 scan of the same vector field as
`tunnel_jax.peaks` (same tableau, same grid, same ground interpolation: the running
maxima agree with it to rounding), with the four stages written out instead of
diffrax's stage loop: diffrax runs the stages in a `custom_vjp` while loop, which
forward-mode autodiff cannot enter, and the unrolled step runs about 4x faster.

Differentiation mode. With k = 1-3 parameters forward mode is cheaper and stores
nothing per step; reverse mode stores the scan carry and the step's residuals, about
0.3 kB per step and trajectory (1.3 MB for the 4096-sample Kobe record, measured with
XLA's memory analysis), so it needs no `jax.checkpoint` even for long records. The
default `mode="fwd"` wraps the function in a `jax.custom_jvp` whose rule computes the
whole gradient by forward mode (k tangents in the same scan), so `jax.grad`,
`jax.jacfwd`, `jax.linearize` and optimisers that use reverse mode all get it
without per-step storage.

Where the response is not smooth:

- the running max over time: the true peak is the response at the arg-max sample;
  it is continuous in the parameters but has kinks where the arg-max jumps (between
  two local peaks of equal height, or between neighbouring samples). Its gradient is
  exact between kinks and undefined on them. `smooth=p` replaces the max by the
  p-norm over the samples, (sum_i |x_i|^p)^(1/p), which is smooth, never below the
  true peak and at most n^(1/p) times it;
- the Bouc-Wen law: sign(dDelta_h z) and |z|^n switch across dDelta_h z = 0 and
  z = 0. The vector field stays continuous there (dz/dt = 0 on both sides), so the
  exact flow remains differentiable (no saltation jump), but the fixed-step map has
  small jumps in its derivative, O(h), wherever a stage's sign flips. Finite
  differences with very small steps see them as noise; the autodiff gradient of the
  discrete map converges to the flow's one as h -> 0;
- `n` cannot be differentiated: at n = 1 the Bouc-Wen rate takes the shortcut |z|
  for |z|^n, whose derivative in n is zero (the derivative it should have,
  |z| ln|z|, is not).
"""

from __future__ import annotations

import dataclasses
import datetime
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._solve import RK4, SolverError, _abs_outputs, _finite, _model, _term, peaks
from ._systems import DOFS, SYSTEMS
from .ground._motion import Record
from .model._params import (
    _UNITS,
    Design,
    ParameterError,
    Structure,
    _as_float,
    _concrete,
)


__all__ = [
    "DEFAULT_BOUNDS",
    "OUTPUTS",
    "FrequencyBand",
    "ParetoFront",
    "TuneResult",
    "parse_bounds",
    "pareto_front",
    "peak_function",
    "plot_pareto",
    "sensitivities",
    "sensitivity_map",
    "tune",
]

_DESIGN_FIELDS = Design.field_names()
_STRUCTURE_FIELDS = Structure.field_names()

#: Peak outputs: name -> (time signal, normalisation).
OUTPUTS: dict[str, tuple[str, str]] = {
    "a_c_max_g": ("a_c", "g"),
    "a_c_max": ("a_c", "1"),
    "u2_norm": ("u2", "2 l_x"),
    "u2_max": ("u2", "1"),
    "stroke_max": ("stroke", "1"),
    "u_h_max": ("u_h", "1"),
}
_SIGNALS = {"fixed": ("a_c",), "isolated": ("a_c", "u2", "stroke"),
            "hmdi": ("a_c", "u2", "stroke", "u_h")}  # fmt: skip
# Fields that a system does not read (their gradient is identically zero).
_IRRELEVANT = {
    "hmdi": frozenset(),
    "isolated": (frozenset(_DESIGN_FIELDS) - {"T_is", "zeta_is"})
    | {"l_x_star", "l_y_star"},
    "fixed": frozenset(_DESIGN_FIELDS) | {"J2", "l_x_star", "l_y_star"},
}
# Fields whose derivative the vector field does not carry.
_NOT_DIFFERENTIABLE = {
    "n": "at n = 1 (the paper's value) the Bouc-Wen rate uses |z| in place of |z|^n "
    "(bouc_wen_rate), whose derivative in n is zero, so the gradient would be "
    "silently wrong"
}

#: Box bounds used by `tune` where the caller gives none (the map ranges of
#: NOTES.md and the physical ranges of the other common design fields).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "T_h": (0.5, 3.0),
    "eta_I": (0.0, 0.5),
    "eta_h": (0.01, 0.3),
    "zeta_h": (0.0, 0.3),
    "beta": (-0.75, 0.75),
    "gamma": (0.05, 1.0),
    "u_y": (0.05, 0.5),
    "T_is": (1.0, 4.0),
    "zeta_is": (0.01, 0.3),
    "psi": (0.0, 1.0),
}

_TINY = 1e-300  # scale floor of the running p-norm (a signal that is still 0)


# ------------------------------------------------------------------ validation
def _check_system(system: str) -> str:
    if system not in SYSTEMS:
        raise ParameterError(
            f"system = {system!r} is unknown: use one of {', '.join(SYSTEMS)}."
        )
    return system


def _check_output(output: str, system: str) -> str:
    if not isinstance(output, str) or output not in OUTPUTS:
        raise ParameterError(
            f"output = {output!r} is unknown: use one of {', '.join(OUTPUTS)}."
        )
    if OUTPUTS[output][0] not in _SIGNALS[system]:
        raise ParameterError(
            f"output = {output!r} does not exist for system {system!r}; it has "
            f"{', '.join(k for k, v in OUTPUTS.items() if v[0] in _SIGNALS[system])}."
        )
    return output


def _check_smooth(smooth) -> float | None:
    if smooth is None:
        return None
    try:
        p = float(smooth)
    except (TypeError, ValueError):
        p = float("nan")
    if isinstance(smooth, bool) or not (math.isfinite(p) and p >= 2):
        raise ParameterError(
            f"smooth = {smooth!r} is out of range: it is the exponent p of the "
            "p-norm over time and must be a finite number >= 2 (or None for the "
            "true running max)."
        )
    return p


def _check_substeps(substeps) -> int:
    if isinstance(substeps, bool) or int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1.")
    return int(substeps)


def _known_fields() -> str:
    return (
        f"Design: {', '.join(_DESIGN_FIELDS)}; "
        f"Structure: {', '.join(_STRUCTURE_FIELDS)}"
    )


def _check_fields(fields, *, what: str = "fields") -> tuple[str, ...]:
    if isinstance(fields, str):
        fields = tuple(f.strip() for f in fields.split(",") if f.strip())
    try:
        fields = tuple(fields)
    except TypeError:
        raise ParameterError(
            f"{what} must be a sequence of field names, got {fields!r}."
        ) from None
    if not fields:
        raise ParameterError(f"{what} is empty: name at least one field.")
    for f in fields:
        if not isinstance(f, str) or (
            f not in _DESIGN_FIELDS and f not in _STRUCTURE_FIELDS
        ):
            raise ParameterError(
                f"{what}: {f!r} is not a field of Design or Structure. Known "
                f"fields: {_known_fields()}."
            )
        if f in _NOT_DIFFERENTIABLE:
            raise ParameterError(
                f"{what}: {f!r} cannot be used: {_NOT_DIFFERENTIABLE[f]}."
            )
    dup = sorted({f for f in fields if fields.count(f) > 1})
    if dup:
        raise ParameterError(f"{what}: {dup[0]!r} is named more than once.")
    return fields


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

    Omega: Float[Array, " m"] = eqx.field(converter=_as_float)
    a: Float[Array, ""] = eqx.field(converter=_as_float, default=0.981)
    name: str = eqx.field(static=True, default="band")

    def __check_init__(self):
        w, a = _concrete(self.Omega), _concrete(self.a)
        if w is not None and (
            w.ndim != 1 or w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0)
            or np.any(np.diff(w) <= 0)
        ):  # fmt: skip
            raise ParameterError(
                f"FrequencyBand {self.name!r}: Omega must be 1-D with at least 2 "
                "finite, positive, strictly increasing values (rad/s)."
            )
        if a is not None and not (np.all(np.isfinite(a)) and np.all(a > 0)):
            raise ParameterError(
                f"FrequencyBand {self.name!r}: a = {a!r} must be > 0 and finite (m/s^2)."
            )


def _check_record(record) -> Record | FrequencyBand:
    if not isinstance(record, Record | FrequencyBand):
        raise ParameterError(
            "record must be a tunnel_jax.Record (or a FrequencyBand for linear "
            f"systems), got {type(record).__name__}."
        )
    return record


def _check_linear(record, structure, design, system, fields) -> None:
    """A FrequencyBand needs a linear system: psi = 1 for the HMDI."""
    if not isinstance(record, FrequencyBand) or system != "hmdi":
        return
    if "psi" in fields or float(design.psi) != 1.0:
        raise ParameterError(
            f"a FrequencyBand uses the exact transfer function of Model.matrices(), "
            f"valid for linear systems only, but psi = {float(design.psi)!r}"
            f"{' is varied' if 'psi' in fields else ''}: set psi = 1 (the TMD) and do "
            "not vary it, or use a Record."
        )


def _check_modules(structure, design) -> None:
    _model(structure, design, "hmdi")  # type checks with clear errors
    for m in (structure, design):
        for f in dataclasses.fields(m):
            v = getattr(m, f.name)
            if not isinstance(v, jax.core.Tracer) and np.ndim(v) != 0:
                raise ParameterError(
                    f"{type(m).__name__}.{f.name} has shape {np.shape(v)}: pass "
                    "scalar fields (the batch is theta, or an outer jax.vmap)."
                )


def _anonymous(record):
    """The record without its static name, so that records of one length share one
    compiled function."""
    if isinstance(record, FrequencyBand):
        return FrequencyBand(record.Omega, record.a, name="band")
    return Record(record.accel, record.dt, name="record")


def _current(structure, design, fields) -> np.ndarray:
    return np.array(
        [
            float(getattr(design if f in _DESIGN_FIELDS else structure, f))
            for f in fields
        ]
    )


def _apply(structure, design, fields, theta):
    """`structure` and `design` with `fields` set from the vector `theta`."""
    s_changes = {f: theta[i] for i, f in enumerate(fields) if f in _STRUCTURE_FIELDS}
    d_changes = {f: theta[i] for i, f in enumerate(fields) if f in _DESIGN_FIELDS}
    if s_changes:
        structure = dataclasses.replace(structure, **s_changes)
    if d_changes:
        design = dataclasses.replace(design, **d_changes)
    return structure, design


# ------------------------------------------------------------ the peak scan
def _rk4_step(vf, t0, h, y):
    """One classical RK4 step with the tableau of `tunnel_jax.RK4`, stages unrolled."""
    tab = RK4.tableau
    ks = [vf(t0, y, None)]
    for a_row, c in zip(tab.a_lower, tab.c, strict=True):
        yi = tuple(
            y[m]
            + h
            * sum(
                float(a) * k[m] for a, k in zip(a_row, ks, strict=True) if a != 0
            )  # fmt: skip
            for m in range(len(y))
        )
        ks.append(vf(t0 + float(c) * h, yi, None))
    return tuple(
        y[m] + h * sum(float(b) * k[m] for b, k in zip(tab.b_sol, ks, strict=True))
        for m in range(len(y))
    )


def _accumulate(acc, x, p):
    """Running max (p None) or running p-norm state (scale m, sum s) of |x|."""
    if p is None:
        return jnp.maximum(acc, x)
    m, s = acc
    m_new = jax.lax.stop_gradient(jnp.maximum(m, x))
    return m_new, s * (m / m_new) ** p + (x / m_new) ** p


def _start(x, p):
    if p is None:
        return x
    m = jax.lax.stop_gradient(jnp.maximum(x, _TINY))
    return m, (x / m) ** p


def _finish(acc, p):
    if p is None:
        return acc
    m, s = acc
    # d/dm of m s^(1/p) is exactly zero, so stopping its gradient is exact.
    return m * s ** (1.0 / p)


def _pnorm(x, p):
    """(sum |x_i|^p)^(1/p) of a non-negative vector, scaled by its (gradient-free)
    max for range safety."""
    m = jax.lax.stop_gradient(jnp.maximum(jnp.max(x), _TINY))
    return m * jnp.sum((x / m) ** p) ** (1.0 / p)


def _peak_scan(
    structure: Structure,
    design: Design,
    record: Record,
    system: str,
    substeps: int,
    smooth: float | None,
) -> dict[str, Array]:
    """Peaks (or smooth p-norm peaks) of every output, by fixed-step RK4.

    Same grid as `tunnel_jax.peaks`: h = dt / substeps, the output sampled at the
    record's samples. Returns a dict with the `Peaks` field names and `failed`.
    """
    model = _model(structure, design, system)
    dyn = model.prepare()
    vf = _term(dyn, record).vf
    h = record.dt / substeps
    y0 = model.equilibrium()
    acc0 = {k: _start(v, smooth) for k, v in
            _abs_outputs(dyn, y0, record.accel[0]).items()}  # fmt: skip

    def body(carry, i):
        y, acc = carry
        t_i = i * record.dt
        for j in range(substeps):
            y = _rk4_step(vf, t_i + j * h, h, y)
        new = _abs_outputs(dyn, y, record.accel[i + 1])
        acc = {k: _accumulate(acc[k], new[k], smooth) for k in acc}
        return (y, acc), None

    (y, acc), _ = jax.lax.scan(body, (y0, acc0), jnp.arange(record.n - 1))
    pk = {k: _finish(v, smooth) for k, v in acc.items()}
    return _peak_dict(structure, pk, _finite(pk) & _finite(y))


def _band_peaks(structure, design, band, system, smooth) -> dict[str, Array]:
    """Steady-state amplitude peaks over a FrequencyBand from the exact transfer
    function of `Model.matrices()` (linear systems). Same keys as `_peak_scan`."""
    model = _model(structure, design, system)
    mat = model.matrices()
    M, C, K, r = mat["M"], mat["C"], mat["K"], mat["r"]
    dofs = DOFS[system]
    i_u = dofs.index("u1" if system == "fixed" else "u2")
    i_p = dofs.index("phi1")
    y_c = structure.y_c

    def amplitudes(W):
        A = K - W**2 * M + 1j * W * C
        Q = jnp.linalg.solve(A, -(r * band.a).astype(A.dtype))
        out = {"a_c": -(W**2) * (Q[i_u] - y_c * Q[i_p]) + band.a}
        if system != "fixed":
            out.update(u2=Q[i_u], stroke=Q[i_u] - Q[dofs.index("u1")])
        if system == "hmdi":
            out["u_h"] = Q[dofs.index("u_h")]
        return {k: jnp.abs(v) for k, v in out.items()}

    amps = jax.vmap(amplitudes)(band.Omega)
    if smooth is None:
        pk = {k: jnp.max(v) for k, v in amps.items()}
    else:
        pk = {k: _pnorm(v, smooth) for k, v in amps.items()}
    return _peak_dict(structure, pk, _finite(pk))


def _peak_dict(s, pk, ok) -> dict[str, Array]:
    out = {"a_c_max": pk["a_c"], "a_c_max_g": pk["a_c"] / s.g}
    if "u2" in pk:
        out.update(u2_max=pk["u2"], u2_norm=pk["u2"] / (2 * s.l_x),
                   stroke_max=pk["stroke"])  # fmt: skip
    if "u_h" in pk:
        out["u_h_max"] = pk["u_h"]
    out["failed"] = ~ok
    return out


def _values(
    theta, structure, design, record, fields, system, substeps, smooth, outputs
):
    """The outputs (a vector, in the order of `outputs`) as a function of theta."""
    theta = jnp.asarray(theta)
    if theta.shape != (len(fields),):
        raise ParameterError(
            f"theta has shape {theta.shape}, but {len(fields)} fields "
            f"({', '.join(fields)}) need shape ({len(fields)},)."
        )
    s, d = _apply(structure, design, fields, theta)
    if isinstance(record, FrequencyBand):
        pk = _band_peaks(s, d, record, system, smooth)
    else:
        pk = _peak_scan(s, d, record, system, substeps, smooth)
    return jnp.stack([pk[o] for o in outputs]), pk["failed"]


def _value_and_jacfwd(fn):
    """theta -> (fn(theta), d fn / d theta) by forward mode: one scan carrying the
    k tangents next to the primal (the primal is not batched)."""

    def wrapped(theta):
        def both(t):
            v = fn(t)
            return v, v

        jac, value = jax.jacfwd(both, has_aux=True)(theta)
        return value, jac

    return wrapped


def _forward_mode(fn):
    """`fn` with a custom JVP rule that computes the full gradient by forward mode.

    Any transformation (grad, jacfwd, jvp, linearize, vmap) then sees a JVP of the
    form `jac @ dtheta` whose residual is just `jac`: nothing is stored per time
    step, and reverse mode costs k forward tangents.
    """

    @jax.custom_jvp
    def f(theta):
        return fn(theta)

    @f.defjvp
    def f_jvp(primals, tangents):
        (theta,), (dtheta,) = primals, tangents
        value, jac = _value_and_jacfwd(fn)(theta)
        return value, jac @ dtheta

    return f


# ------------------------------------------------------------- peak function
def peak_function(
    structure: Structure,
    design: Design,
    record: Record,
    fields: Sequence[str] | str,
    *,
    system: str = "hmdi",
    output: str = "a_c_max_g",
    smooth: float | None = None,
    substeps: int = 1,
    mode: Literal["fwd", "rev"] = "fwd",
) -> Callable[[Float[Array, " k"]], Float[Array, ""]]:
    """A pure peak response `f(theta)` of some fields of `Design` or `Structure`.

    `theta[i]` replaces `fields[i]`; every other parameter keeps its value in
    `structure` and `design`. `f` is pure and traceable: jit it, vmap it over
    rows of theta, differentiate it (see the module docstring for where the
    response is not smooth). A run that goes non-finite returns a non-finite
    value (check with `jnp.isfinite`); `sensitivities` and `tune` raise instead.

    **Arguments:**

    - `structure`, `design`: the fixed parameters (scalar fields).
    - `record`: the ground motion, a `Record` (or a `FrequencyBand`, linear
      systems only).
    - `fields`: names of `Design` or `Structure` fields, e.g. `("T_h", "eta_I")`
      (or a comma-separated string). Any numeric field but `n`.
    - `system`: `"hmdi"`, `"isolated"` or `"fixed"`.
    - `output`: `"a_c_max_g"` (default), `"a_c_max"`, `"u2_norm"`, `"u2_max"`,
      `"stroke_max"` or `"u_h_max"`.
    - `smooth`: None for the true running max (as `tunnel_jax.peaks`), or the
      exponent p >= 2 of the smooth peak (sum_i |x_i|^p)^(1/p) over the samples.
    - `substeps`: RK4 steps per record sample (static), as in `peaks`.
    - `mode`: `"fwd"` (default): a `custom_jvp` computes the gradient by forward
      mode, whatever transformation asks for it (cheapest for a few fields, no
      per-step storage). `"rev"`: the plain scan, every transformation applied
      natively (`jax.grad` is reverse mode, storing ~0.3 kB per step; on the
      CPU it was slower than forward mode for every k up to 11 measured).

    **Returns:** `f(theta: Float[Array, "k"]) -> Float[Array, ""]`.
    """
    system = _check_system(system)
    output = _check_output(output, system)
    smooth = _check_smooth(smooth)
    substeps = _check_substeps(substeps)
    fields = _check_fields(fields)
    record = _check_record(record)
    _check_modules(structure, design)
    _check_linear(record, structure, design, system, fields)
    if mode not in ("fwd", "rev"):
        raise ParameterError(f"mode = {mode!r} is unknown: use 'fwd' or 'rev'.")

    def raw(theta):
        v, _ = _values(theta, structure, design, record, fields, system, substeps,
                       smooth, (output,))  # fmt: skip
        return v[0]

    return _forward_mode(raw) if mode == "fwd" else raw


# ------------------------------------------------------------- sensitivities
_AUTO_FWD_MAX = 16  # forward mode up to this many fields (see `sensitivities`)


def _pick_mode(mode: str, k: int) -> str:
    if mode == "auto":
        return "fwd" if k <= _AUTO_FWD_MAX else "rev"
    if mode not in ("fwd", "rev"):
        raise ParameterError(f"mode = {mode!r} is unknown: use 'auto', 'fwd' or 'rev'.")
    return mode


@eqx.filter_jit
def _value_grad_jit(theta, structure, design, record, fields, system, substeps,
                    smooth, outputs, mode):  # fmt: skip
    def fn(t):
        return _values(t, structure, design, record, fields, system, substeps,
                       smooth, outputs)  # fmt: skip

    def both(t):
        v, failed = fn(t)
        return v, (v, failed)

    jacobian = jax.jacfwd if mode == "fwd" else jax.jacrev
    jac, (value, failed) = jacobian(both, has_aux=True)(theta)
    return value, jac, failed


def sensitivities(
    structure: Structure,
    design: Design,
    record: Record,
    fields: Sequence[str] | str,
    *,
    system: str = "hmdi",
    output: str = "a_c_max_g",
    smooth: float | None = None,
    substeps: int = 1,
    mode: Literal["auto", "fwd", "rev"] = "auto",
) -> tuple[Float[Array, ""], dict[str, Float[Array, ""]]]:
    """A peak response and its gradient with respect to some fields, at the current
    values of `structure` and `design`.

    **Arguments:**

    - `structure`, `design`, `record`, `fields`, `system`, `output`, `smooth`,
      `substeps`: as for `peak_function`.
    - `mode`: `"fwd"` (jacfwd: k tangents in one scan, nothing stored per step),
      `"rev"` (reverse mode through the scan), or `"auto"`: forward mode up to 16
      fields, reverse above. Measured on the CPU for the 4096-sample Kobe record,
      forward mode took 0.08-0.14 s for 1-11 fields and reverse mode 0.10-0.38 s
      (with 1-3 MB of stored residuals).

    **Returns:** `(value, grads)`: the peak (a scalar array) and a dict
    `{field: d value / d field}` in SI units of the output per unit of the field.
    Raises `SolverError` if the run went non-finite.
    """
    system = _check_system(system)
    output = _check_output(output, system)
    smooth = _check_smooth(smooth)
    substeps = _check_substeps(substeps)
    fields = _check_fields(fields)
    record = _check_record(record)
    _check_modules(structure, design)
    _check_linear(record, structure, design, system, fields)
    mode = _pick_mode(mode, len(fields))
    theta = jnp.asarray(_current(structure, design, fields))
    value, jac, failed = _value_grad_jit(
        theta, structure, design, _anonymous(record), fields, system, substeps,
        smooth, (output,), mode,
    )  # fmt: skip
    if bool(failed) or not bool(jnp.all(jnp.isfinite(jac))):
        raise SolverError(
            f"sensitivities: the run under {record.name!r} went non-finite at "
            + ", ".join(
                f"{f} = {float(v):g}" for f, v in zip(fields, theta, strict=True)
            )
            + "."
        )
    return value[0], {f: jac[0, i] for i, f in enumerate(fields)}


# ----------------------------------------------------------- sensitivity map
def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def _version() -> str:
    from . import __version__

    return __version__


def _field_attrs(name: str) -> dict[str, str]:
    cls = Design if name in _DESIGN_FIELDS else Structure
    doc = {f.name: f.metadata.get("doc", name) for f in dataclasses.fields(cls)}[name]
    unit = _UNITS.get(name, "").strip() or "1"
    return {"long_name": doc.split(",")[0], "units": unit}


def _fixed_attrs(structure, design) -> dict[str, float]:
    out = {}
    for prefix, m in (("structure", structure), ("design", design)):
        for f in dataclasses.fields(m):
            out[f"{prefix}.{f.name}"] = float(getattr(m, f.name))
    return out


def _record_attrs(record) -> dict[str, Any]:
    if isinstance(record, FrequencyBand):
        w = np.asarray(record.Omega)
        return {"record_name": record.name, "band_Omega_min": float(w[0]),
                "band_Omega_max": float(w[-1]), "band_n": np.int32(w.size),
                "band_a": float(record.a)}  # fmt: skip
    return {"record_name": record.name, "record_sha256": record.sha256(),
            "record_dt": float(record.dt), "record_n": np.int32(record.n)}  # fmt: skip


def _parse_axis(which: str, axis, structure, design, system) -> tuple[str, np.ndarray]:
    """The map's axis checks (`_maps._parse_axis`), then the fields tuning accepts."""
    from ._maps import _parse_axis as _map_axis

    ax = _map_axis(which, axis, structure, design, system)
    (name,) = _check_fields((ax.name,), what=which)
    return name, ax.values


@eqx.filter_jit
def _map_jit(points, structure, design, record, fields, wrt_idx, system, substeps,
             smooth, outputs):  # fmt: skip
    def at(p):
        def fn(w):
            return _values(p.at[wrt_idx].set(w), structure, design, record, fields,
                           system, substeps, smooth, outputs)  # fmt: skip

        def both(w):
            v, failed = fn(w)
            return v, (v, failed)

        jac, (value, failed) = jax.jacfwd(both, has_aux=True)(p[wrt_idx])
        return value, jac, failed

    return jax.vmap(at)(points)


def sensitivity_map(
    structure: Structure,
    design: Design,
    record: Record,
    x: tuple[str, Float[ArrayLike, " nx"]],
    y: tuple[str, Float[ArrayLike, " ny"]],
    wrt: Sequence[str] | str = ("T_h", "eta_I"),
    output: str | Sequence[str] = "a_c_max_g",
    *,
    system: str = "hmdi",
    smooth: float | None = None,
    substeps: int = 1,
):
    """Peak responses and their gradients over a grid of two fields.

    `jax.vmap` of a forward-mode Jacobian (`jax.jacfwd`, the `wrt` fields as
    tangents) over the flattened grid, in one jitted call. The gradients are those
    of the true peaks unless `smooth` is given (see `peak_function`).

    **Arguments:**

    - `structure`, `design`, `record`: as for `peak_function`.
    - `x`, `y`: `(field_name, values)`, the two axes (strictly increasing values),
      e.g. `("T_h", np.linspace(0.5, 3.0, 21))`, as for `performance_map`.
    - `wrt`: the fields to differentiate with respect to (default the axes of the
      paper's maps, `("T_h", "eta_I")`); they need not be the axes.
    - `output`: one output name or several (see `peak_function`).
    - `system`, `smooth`, `substeps`: as for `peak_function`.

    **Returns:** an `xarray.Dataset` with dims `(x name, y name)` and coordinates
    named after the fields; for each output `o` a variable `o` (the peak) and
    `d_<o>_d_<field>` for each `wrt` field (SI units of the output per unit of the
    field); `failed` (True where the run went non-finite; its values are NaN);
    attributes with every fixed field, `system`, `substeps`, `smooth` (0 for the
    true peak), the record's name, sha256, dt and n, `wall_time_s`.
    """
    import time

    import xarray as xr

    system = _check_system(system)
    outputs = (output,) if isinstance(output, str) else tuple(output)
    if not outputs:
        raise ParameterError("output is empty: name at least one output.")
    outputs = tuple(_check_output(o, system) for o in outputs)
    smooth = _check_smooth(smooth)
    substeps = _check_substeps(substeps)
    record = _check_record(record)
    _check_modules(structure, design)
    xname, xv = _parse_axis("x", x, structure, design, system)
    yname, yv = _parse_axis("y", y, structure, design, system)
    if xname == yname:
        raise ParameterError(f"x and y are both {xname!r}: use two different fields.")
    wrt = _check_fields(wrt, what="wrt")
    fields = tuple(dict.fromkeys((xname, yname, *wrt)))
    _check_linear(record, structure, design, system, fields)
    base = _current(structure, design, fields)
    X, Y = np.meshgrid(xv, yv, indexing="ij")
    points = np.tile(base, (X.size, 1))
    points[:, 0], points[:, 1] = X.ravel(), Y.ravel()
    wrt_idx = jnp.asarray([fields.index(f) for f in wrt])
    t0 = time.perf_counter()
    value, jac, failed = _map_jit(
        jnp.asarray(points), structure, design, _anonymous(record), fields, wrt_idx,
        system, substeps, smooth, outputs,
    )  # fmt: skip
    value, jac = np.asarray(value), np.asarray(jac)
    failed = np.asarray(failed) | ~np.all(np.isfinite(jac), axis=(1, 2))
    wall = time.perf_counter() - t0
    shape = X.shape
    dims = (xname, yname)
    coords = {xname: (xname, xv, _field_attrs(xname)),
              yname: (yname, yv, _field_attrs(yname))}  # fmt: skip
    data: dict[str, Any] = {}
    for i, o in enumerate(outputs):
        unit = "m" if o in ("u2_max", "stroke_max", "u_h_max") else (
            "m/s^2" if o == "a_c_max" else "1")  # fmt: skip
        v = np.where(failed, np.nan, value[:, i]).reshape(shape)
        data[o] = (dims, v, {"long_name": f"peak {o}" if smooth is None else
                             f"smooth (p = {smooth:g}) peak {o}", "units": unit})  # fmt: skip
        for j, f in enumerate(wrt):
            funit = _UNITS.get(f, "").strip() or "1"
            g = np.where(failed, np.nan, jac[:, i, j]).reshape(shape)
            data[f"d_{o}_d_{f}"] = (dims, g, {"long_name": f"d {o} / d {f}",
                                              "units": f"{unit} / {funit}"})  # fmt: skip
    data["failed"] = (dims, failed.reshape(shape),
                      {"long_name": "the run failed (values are NaN)"})  # fmt: skip
    ds = xr.Dataset(data, coords=coords)
    ds.attrs = {
        **_fixed_attrs(structure, design),
        "system": system,
        "substeps": np.int32(substeps),
        "smooth": float(smooth or 0.0),
        "wrt": ",".join(wrt),
        **_record_attrs(record),
        "tunnel_jax_version": _version(),
        "created": _now(),
        "wall_time_s": float(wall),
        "n_failed": np.int32(failed.sum()),
    }
    return ds


# --------------------------------------------------------------------- tuning
def parse_bounds(specs: Sequence[str]) -> dict[str, tuple[float, float]]:
    """Parse command-line bounds `NAME=LO:HI` (e.g. `T_h=0.5:3.0`).

    **Arguments:** a sequence of strings.

    **Returns:** `{name: (lo, hi)}`. Raises `ParameterError` on a malformed one.
    """
    out: dict[str, tuple[float, float]] = {}
    for spec in specs:
        name, eq, rng = str(spec).partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            if not (eq and colon):
                raise ValueError
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise ParameterError(
                f"bounds {spec!r} is not of the form NAME=LO:HI, e.g. T_h=0.5:3.0."
            ) from None
    return out


def _check_bounds(bounds, vary, structure, design) -> tuple[np.ndarray, np.ndarray]:
    bounds = {} if bounds is None else dict(bounds)
    extra = sorted(set(bounds) - set(vary))
    if extra:
        raise ParameterError(
            f"bounds names {extra[0]!r}, which is not varied (vary = {', '.join(vary)})."
        )
    lo, hi = np.empty(len(vary)), np.empty(len(vary))
    for i, f in enumerate(vary):
        if f in bounds:
            b = bounds[f]
        elif f in DEFAULT_BOUNDS:
            b = DEFAULT_BOUNDS[f]
        else:
            raise ParameterError(
                f"bounds: {f!r} has no default range; give bounds={{{f!r}: (lo, hi)}}."
            )
        try:
            a, c = (float(v) for v in b)
        except (TypeError, ValueError):
            raise ParameterError(
                f"bounds[{f!r}] = {b!r} must be a pair (lo, hi) of numbers."
            ) from None
        if not (math.isfinite(a) and math.isfinite(c)) or a >= c:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}): the lower bound must be finite and "
                "below the upper bound."
            )
        try:
            _apply(structure, design, (f,), [np.array([a, c])])
        except ParameterError as e:
            raise ParameterError(
                f"bounds[{f!r}] = ({a!r}, {c!r}) is out of range: {e}"
            ) from e
        lo[i], hi[i] = a, c
    return lo, hi


def _halton(n: int, k: int) -> np.ndarray:
    """The first n points (after the origin) of the Halton sequence in [0, 1)^k."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61]
    if k > len(primes):
        raise ParameterError(f"at most {len(primes)} varied fields, got {k}.")
    out = np.empty((n, k))
    for j in range(k):
        b = primes[j]
        for i in range(n):
            f, r, m = 1.0, 0.0, i + 1
            while m > 0:
                f /= b
                r += f * (m % b)
                m //= b
            out[i, j] = r
    return out


def _check_starts(starts, structure, design, vary, lo, hi) -> np.ndarray:
    start = _current(structure, design, vary)
    for f, v, a, c in zip(vary, start, lo, hi, strict=True):
        if not a <= v <= c:
            raise ParameterError(
                f"the start {f} = {float(v):g} (the value in the given "
                f"{'Design' if f in _DESIGN_FIELDS else 'Structure'}) lies outside "
                f"its bounds [{float(a):g}, {float(c):g}]."
            )
    if isinstance(starts, bool):
        raise ParameterError(f"starts = {starts!r} must be an int or an array.")
    if isinstance(starts, int | np.integer):
        if starts < 1:
            raise ParameterError(f"starts = {starts!r} must be >= 1.")
        u = _halton(int(starts) - 1, len(vary))
        return np.vstack([start, lo + (hi - lo) * u])
    pts = np.asarray(starts, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != len(vary) or pts.shape[0] < 1:
        raise ParameterError(
            f"starts has shape {pts.shape}; it must be an int or an array of shape "
            f"(n, {len(vary)}) (one row per start, columns {', '.join(vary)})."
        )
    bad = ~np.all((pts >= lo) & (pts <= hi) & np.isfinite(pts), axis=1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"start {i} = {pts[i].tolist()} lies outside the bounds "
            f"{list(zip(lo.tolist(), hi.tolist(), strict=True))}."
        )
    return pts


# The box is mapped by theta = lo + (hi - lo) sin^2(phi): every phi is feasible,
# the model is never evaluated outside the box, and an optimum on a bound is a
# regular (quadratic) minimum in phi, reached at finite phi.
_EDGE = 1e-3  # starts on a bound are moved this fraction of the range inside
_RHO0, _RHO_MAX = 10.0, 1e4  # augmented-Lagrangian penalty: first and largest


def _to_phi(theta, lo, hi):
    u = np.clip((theta - lo) / (hi - lo), _EDGE, 1 - _EDGE)
    return np.arcsin(np.sqrt(u))


def _to_theta(phi, lo, hi):
    return lo + (hi - lo) * jnp.sin(phi) ** 2


def _aggregate(a, objective, p):
    if objective == "worst":
        return _pnorm(a, p)
    return jnp.mean(a)


class _Problem(eqx.Module):
    """The smooth augmented-Lagrangian objective of one tuning problem."""

    structure: Structure
    design: Design
    records: tuple
    lo: Array
    hi: Array
    vary: tuple = eqx.field(static=True)
    system: str = eqx.field(static=True)
    substeps: int = eqx.field(static=True)
    objective: str = eqx.field(static=True)

    def responses(self, theta, p):
        """Smooth peaks [a_c/g of each record, u2/(2 l_x) of each record]."""
        outs = []
        for rec in self.records:
            v, _ = _values(theta, self.structure, self.design, rec, self.vary,
                           self.system, self.substeps, p, ("a_c_max_g", "u2_norm"))  # fmt: skip
            outs.append(v)
        v = jnp.stack(outs)
        return jnp.concatenate([v[:, 0], v[:, 1]])

    def __call__(self, phi, args):
        lam, rho, limit, p = args
        theta = _to_theta(phi, self.lo, self.hi)
        r = _forward_mode(lambda t: self.responses(t, p))(theta)
        n = len(self.records)
        a, u = r[:n], r[n:]
        obj = _aggregate(a, self.objective, p)
        c = u / limit - 1.0  # limit = inf without a limit: c = -1, no penalty
        pen = jnp.sum(jnp.maximum(0.0, lam + rho * c) ** 2 - lam**2) / (2 * rho)
        L = obj + pen
        return L, {"lagrangian": L, "objective": obj, "violation": jnp.max(c),
                   "c": c}  # fmt: skip


#: The per-step history `_minimise` records, in its buffer's column order.
_HISTORY = ("lagrangian", "objective", "violation")


def _minimise(problem, phi0, args, solver, max_steps):
    """BFGS from phi0 with the per-step history (optimistix's iteration, written
    out with the solver's public init/step/terminate so that it can record)."""
    import optimistix as optx

    tags = frozenset()
    options: dict = {}
    f_struct = jax.ShapeDtypeStruct((), phi0.dtype)
    aux_struct = jax.eval_shape(lambda: problem(phi0, args)[1])
    state = solver.init(problem, phi0, args, options, f_struct, aux_struct, tags)
    dyn_state, static_state = eqx.partition(state, eqx.is_array)
    # One (max_steps, 3) buffer and one write per step, not three arrays written
    # at the same index: XLA:CPU's multi-output fusion (a default, see _config.py)
    # fuses sibling scatters that share their indices, and its loop emitter then
    # aborts the process (benchmarks/xla_flag_crash_repro.py).
    hist0 = jnp.full((max_steps, len(_HISTORY)), jnp.nan)
    aux0 = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), aux_struct)
    carry0 = (phi0, jnp.array(0), dyn_state, aux0, jnp.array(False),
              optx.RESULTS.successful, hist0)  # fmt: skip

    def cond(carry):
        _, k, _, _, done, result, _ = carry
        return ~done & (result == optx.RESULTS.successful) & (k < max_steps)

    def body(carry):
        phi, k, dyn, _, _, _, hist = carry
        st = eqx.combine(static_state, dyn)
        phi_new, st_new, aux = solver.step(problem, phi, args, options, st, tags)
        done, result = solver.terminate(problem, phi_new, args, options, st_new, tags)
        result = optx.RESULTS.where(jnp.all(jnp.isfinite(phi_new)), result,
                                    optx.RESULTS.nonfinite)  # fmt: skip
        hist = hist.at[k].set(jnp.stack([aux[h] for h in _HISTORY]))
        dyn_new, _ = eqx.partition(st_new, eqx.is_array)
        return phi_new, k + 1, dyn_new, aux, done, result, hist

    phi, k, _, _, done, result, hist = jax.lax.while_loop(cond, body, carry0)
    ok = done & (result == optx.RESULTS.successful)
    return phi, k, ok, {h: hist[:, i] for i, h in enumerate(_HISTORY)}


@eqx.filter_jit
def _solve_starts(problem, phis, lams, rhos, limit, p, rtol, atol, max_steps):
    import optimistix as optx

    solver = optx.BFGS(rtol=rtol, atol=atol)

    def one(phi0, lam, rho):
        phi, k, ok, hist = _minimise(problem, phi0, (lam, rho, limit, p), solver,
                                     max_steps)  # fmt: skip
        _, aux = problem(phi, (lam, rho, limit, p))
        return phi, k, ok, hist, aux

    return jax.vmap(one)(phis, lams, rhos)


@eqx.filter_jit
def _true_peaks(thetas, structure, design, record, vary, system, substeps):
    def one(theta):
        s, d = _apply(structure, design, vary, theta)
        if isinstance(record, FrequencyBand):  # exact transfer function, max over Omega
            pk = _band_peaks(s, d, record, system, None)
            return pk["a_c_max_g"], pk["u2_norm"], pk["failed"]
        pk = peaks(s, d, record, system, substeps=substeps)
        return pk.a_c_max_g, pk.u2_norm, pk.failed

    return jax.vmap(one)(thetas)


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """The outcome of `tune`.

    **Fields:**

    - `vary`: the varied fields; `values`: `{field: optimum value}`;
      `structure`, `design`: the full modules at the optimum.
    - `a_c_max_g`: the objective at the optimum with the true peaks of
      `tunnel_jax.peaks`: the record's peak (single), the mean or the maximum
      over the records (mean / worst); `a_c_max_g_records`, per record.
    - `u2_norm`: the largest true u2/(2 l_x) over the records;
      `u2_norm_records`, per record.
    - `objective`, `records` (names), `limit_u2`, `bounds` `{field: (lo, hi)}`,
      `smooth` (the p schedule).
    - `feasible`: the true u2_norm of every record is within the limit (to
      `feas_tol`); `converged`: the last BFGS solve of the chosen start terminated
      on its tolerances, the multipliers settled and the point is feasible.
    - `active`: the active constraints, e.g. `"eta_I <= 0.5"`,
      `"u2_norm <= 0.05 (kobe)"`.
    - `history`: per BFGS step of the chosen start, arrays `smooth` (p),
      `outer` (multiplier update), `lagrangian`, `objective` (smooth) and
      `violation` (max of u2/limit - 1), at the last accepted iterate (a value
      repeats where the line search rejected a trial step).
    - `starts`: per start, arrays `theta0`, `theta`, `a_c_max_g`, `u2_norm`,
      `feasible`, `converged`; `best`: the chosen start's index.
    - `wall_time_s`: the time of the whole run (compilation included).
    """

    vary: tuple[str, ...]
    values: dict[str, float]
    structure: Structure
    design: Design
    a_c_max_g: float
    a_c_max_g_records: tuple[float, ...]
    u2_norm: float
    u2_norm_records: tuple[float, ...]
    objective: str
    records: tuple[str, ...]
    limit_u2: float | None
    bounds: dict[str, tuple[float, float]]
    smooth: tuple[float, ...]
    feasible: bool
    converged: bool
    active: tuple[str, ...]
    history: dict[str, np.ndarray]
    starts: dict[str, np.ndarray]
    best: int
    wall_time_s: float

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready summary: `design`, `a_c_max_g`, `u2_norm`, `converged`, and
        `feasible`, `active`, `objective`, `records`, per-record peaks, `limit_u2`,
        `bounds`, `wall_time_s`."""
        return {
            "design": {k: float(v) for k, v in self.values.items()},
            "a_c_max_g": float(self.a_c_max_g),
            "u2_norm": float(self.u2_norm),
            "converged": bool(self.converged),
            "feasible": bool(self.feasible),
            "active": list(self.active),
            "objective": self.objective,
            "records": list(self.records),
            "a_c_max_g_records": [float(v) for v in self.a_c_max_g_records],
            "u2_norm_records": [float(v) for v in self.u2_norm_records],
            "limit_u2": None if self.limit_u2 is None else float(self.limit_u2),
            "bounds": {k: [float(a), float(b)] for k, (a, b) in self.bounds.items()},
            "wall_time_s": float(self.wall_time_s),
        }


def tune(
    structure: Structure,
    design: Design,
    records: Record | Sequence[Record],
    objective: Literal["mean", "worst", "single"] = "mean",
    vary: Sequence[str] | str = ("T_h", "eta_I"),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    limit_u2: float | None = None,
    starts: int | Float[ArrayLike, "n k"] = 8,
    *,
    system: str = "hmdi",
    smooth: float | Sequence[float] = (64.0, 256.0, 1024.0),
    substeps: int = 1,
    max_steps: int = 200,
    max_outer: int = 8,
    rtol: float = 1e-6,
    atol: float = 1e-8,
    feas_tol: float = 1e-3,
) -> TuneResult:
    """Minimise the peak content acceleration a_c/g over some design fields.

    The objective is the smooth peak (p-norm over time, see `peak_function`) of
    a_c/g for one record (`"single"`), its mean over the records (`"mean"`) or
    its p-norm over the records, a smooth maximum (`"worst"`). It is minimised by
    `optimistix.BFGS`, gradients by forward mode, from all `starts` at once
    (`jax.vmap`), on the box-transformed parameters theta = lo + (hi - lo)
    sin^2(phi). Every iterate is inside the bounds (the model is never run
    outside them, and its parameter checks are off under tracing), and an
    optimum on a bound is a regular quadratic minimum in phi, reached at finite
    phi (a sigmoid would only approach it). With 1-3 parameters and the narrow
    valleys of the peak maps a quasi-Newton method converges in 20-50 steps per
    p stage, where projected gradient descent (optax, or the notebook's) is
    still creeping along the valley after 60.

    The limit u2/(2 l_x) <= `limit_u2` of every record is an augmented-Lagrangian
    term (Powell-Hestenes-Rockafellar; multipliers updated and the penalty raised
    x10, up to 1e4, while the violation does not fall below a quarter; a start
    that ends a p stage infeasible begins the next with fresh multipliers). The
    smooth peak is never below the true one, so a point that meets the smooth
    limit meets the true one. The solve runs through the p schedule `smooth`
    (each stage warm-started from the last); every start's result is then
    evaluated with the true peaks of `tunnel_jax.peaks`, feasibility is checked
    on them, and the best feasible start is returned.

    **Arguments:**

    - `structure`, `design`: the parameters; the values of the `vary` fields in
      them are the first start and must lie inside the bounds.
    - `records`: a `Record` or a sequence of them (any lengths); `FrequencyBand`s
      for linear systems (their true peak is the maximum of the exact
      steady-state amplitude over the band's Omega values).
    - `objective`: `"mean"`, `"worst"` or `"single"` (one record only).
    - `vary`: fields of `Design` or `Structure` to tune (not `n`).
    - `bounds`: `{field: (lo, hi)}`, lo < hi, inside the field's own range;
      `DEFAULT_BOUNDS` for the fields not given.
    - `limit_u2`: the largest allowed u2/(2 l_x), or None for no limit.
    - `starts`: a number of starts (the design's values, then Halton points of
      the box) or an array `(n, len(vary))` of starts inside the bounds.
    - `system`: `"hmdi"` (or `"isolated"` when only T_is, zeta_is or Structure
      fields vary).
    - `smooth`: the exponent p of the smooth peak, or an increasing schedule.
    - `substeps`: RK4 steps per record sample.
    - `max_steps`: BFGS steps per solve; `max_outer`: multiplier updates per p.
    - `rtol`, `atol`: BFGS tolerances (on phi and the objective).
    - `feas_tol`: relative tolerance of the u2 limit.

    **Returns:** a `TuneResult`. Raises `ParameterError` on bad input and
    `SolverError` if the true peaks at the optimum are non-finite.
    """
    import time

    t_start = time.perf_counter()
    system = _check_system(system)
    if system == "fixed":
        raise ParameterError("system = 'fixed' has no design to tune: use 'hmdi'.")
    if isinstance(records, Record | FrequencyBand):
        records = (records,)
    records = tuple(records)
    if not records:
        raise ParameterError("records is empty: give at least one Record.")
    for r in records:
        _check_record(r)
    if objective not in ("mean", "worst", "single"):
        raise ParameterError(
            f"objective = {objective!r} is unknown: use 'mean', 'worst' or 'single'."
        )
    if objective == "single" and len(records) != 1:
        raise ParameterError(
            f"objective = 'single' needs exactly one record, got {len(records)}."
        )
    vary = _check_fields(vary, what="vary")
    irrelevant = [f for f in vary if f in _IRRELEVANT[system]]
    if irrelevant:
        raise ParameterError(
            f"vary: {irrelevant[0]!r} does not enter system {system!r}; nothing to tune."
        )
    _check_modules(structure, design)
    for r in records:
        _check_linear(r, structure, design, system, vary)
    schedule = (smooth,) if isinstance(smooth, int | float) else tuple(smooth)
    if not schedule:
        raise ParameterError("smooth is empty: give p or a schedule of p values.")
    schedule = tuple(_check_smooth(p) for p in schedule)
    if any(b <= a for a, b in zip(schedule, schedule[1:], strict=False)):
        raise ParameterError(f"smooth = {schedule!r} must increase.")
    substeps = _check_substeps(substeps)
    if limit_u2 is not None:
        try:
            limit = float(limit_u2)
        except (TypeError, ValueError):
            limit = float("nan")
        if not (math.isfinite(limit) and limit > 0):
            raise ParameterError(
                f"limit_u2 = {limit_u2!r} is out of range: it must be > 0 and finite."
            )
    else:
        limit = math.inf
    for name, v, ok in (("max_steps", max_steps, isinstance(max_steps, int) and max_steps >= 1),
                        ("max_outer", max_outer, isinstance(max_outer, int) and max_outer >= 1),
                        ("rtol", rtol, rtol > 0), ("atol", atol, atol > 0),
                        ("feas_tol", feas_tol, feas_tol >= 0)):  # fmt: skip
        if not ok:
            raise ParameterError(f"{name} = {v!r} is out of range.")
    lo, hi = _check_bounds(bounds, vary, structure, design)
    theta0 = _check_starts(starts, structure, design, vary, lo, hi)

    problem = _Problem(
        structure, design, tuple(_anonymous(r) for r in records), jnp.asarray(lo),
        jnp.asarray(hi), vary, system, substeps, objective,
    )  # fmt: skip
    n_starts, n_rec = theta0.shape[0], len(records)
    phi = jnp.asarray(_to_phi(theta0, lo, hi))
    lam = jnp.zeros((n_starts, n_rec))
    rho = jnp.full((n_starts,), _RHO0)
    ok = np.zeros(n_starts, bool)
    settled = np.ones(n_starts, bool)
    viol = np.zeros(n_starts)
    hist_parts: list[dict[str, np.ndarray]] = []
    for p in schedule:
        # A start whose limit could not be met with the last (more conservative)
        # smoothing starts this stage with fresh multipliers and penalty.
        fresh = jnp.asarray(viol > feas_tol)
        lam = jnp.where(fresh[:, None], 0.0, lam)
        rho = jnp.where(fresh, _RHO0, rho)
        prev_viol = np.full(n_starts, np.inf)
        for outer in range(max_outer if limit_u2 is not None else 1):
            phi, k, ok, hist, aux = _solve_starts(
                problem, phi, lam, rho, jnp.asarray(limit), jnp.asarray(p), rtol,
                atol, max_steps,
            )  # fmt: skip
            hist_parts.append({**{h: np.asarray(v) for h, v in hist.items()},
                               "k": np.asarray(k), "smooth": p, "outer": outer})  # fmt: skip
            if limit_u2 is None:
                break
            c = aux["c"]
            lam_new = jnp.maximum(0.0, lam + rho[:, None] * c)
            viol = np.asarray(jnp.max(jnp.maximum(c, 0.0), axis=1))
            settled = np.asarray(
                jnp.all(jnp.abs(lam_new - lam) <= 1e-3 * (1.0 + lam), axis=1)
            ) & (viol <= feas_tol)
            grow = (viol > 0.25 * prev_viol) & (viol > feas_tol)
            rho = jnp.where(jnp.asarray(grow), jnp.minimum(10.0 * rho, _RHO_MAX), rho)
            prev_viol = viol
            lam = lam_new
            if settled.all():
                break
    ok = np.asarray(ok)
    thetas = np.asarray(_to_theta(phi, jnp.asarray(lo), jnp.asarray(hi)))

    # The true peaks (tunnel_jax.peaks) at every start's result.
    a_true = np.empty((n_starts, n_rec))
    u_true = np.empty((n_starts, n_rec))
    for j, rec in enumerate(records):
        a, u, failed = _true_peaks(jnp.asarray(thetas), structure, design,
                                   _anonymous(rec), vary, system, substeps)  # fmt: skip
        a, u = np.asarray(a), np.asarray(u)
        bad = np.asarray(failed) | ~np.isfinite(a) | ~np.isfinite(u)
        a_true[:, j] = np.where(bad, np.inf, a)
        u_true[:, j] = np.where(bad, np.inf, u)
    if objective == "worst":
        obj_true = a_true.max(axis=1)
    else:
        obj_true = a_true.mean(axis=1)
    u_worst = u_true.max(axis=1)
    feasible = np.isfinite(obj_true) & (
        (u_worst <= limit * (1 + feas_tol)) if limit_u2 is not None else True
    )
    converged = ok & settled & feasible
    if feasible.any():
        best = int(np.argmin(np.where(feasible, obj_true, np.inf)))
    elif np.isfinite(obj_true).any():
        best = int(np.argmin(np.where(np.isfinite(u_worst), u_worst, np.inf)))
    else:
        raise SolverError(
            "tune: the true peaks are non-finite at every start's result; check the "
            "bounds (very short periods may need substeps > 1)."
        )
    theta_b = thetas[best]
    s_opt, d_opt = _apply(structure, design, vary, theta_b)
    active = []
    for f, v, a, c in zip(vary, theta_b, lo, hi, strict=True):
        if (v - a) <= 1e-4 * (c - a):
            active.append(f"{f} >= {a:g}")
        elif (c - v) <= 1e-4 * (c - a):
            active.append(f"{f} <= {c:g}")
    if limit_u2 is not None:
        for j, rec in enumerate(records):
            if (
                u_true[best, j] >= limit * (1 - 10 * feas_tol)
                or float(lam[best, j]) > 0
            ):
                active.append(f"u2_norm <= {limit:g} ({rec.name})")
    history = {
        "smooth": np.concatenate(
            [np.full(h["k"][best], h["smooth"]) for h in hist_parts]
        ),
        "outer": np.concatenate(
            [np.full(h["k"][best], h["outer"]) for h in hist_parts]
        ),
    }
    for key in ("lagrangian", "objective", "violation"):
        history[key] = np.concatenate(
            [h[key][best, : h["k"][best]] for h in hist_parts]
        )
    return TuneResult(
        vary=vary,
        values={f: float(v) for f, v in zip(vary, theta_b, strict=True)},
        structure=s_opt,
        design=d_opt,
        a_c_max_g=float(obj_true[best]),
        a_c_max_g_records=tuple(float(v) for v in a_true[best]),
        u2_norm=float(u_worst[best]),
        u2_norm_records=tuple(float(v) for v in u_true[best]),
        objective=objective,
        records=tuple(r.name for r in records),
        limit_u2=None if limit_u2 is None else limit,
        bounds={f: (float(a), float(c)) for f, a, c in zip(vary, lo, hi, strict=True)},
        smooth=schedule,
        feasible=bool(feasible[best]),
        converged=bool(converged[best]),
        active=tuple(active),
        history=history,
        starts={
            "theta0": theta0,
            "theta": thetas,
            "a_c_max_g": obj_true,
            "u2_norm": u_worst,
            "feasible": np.asarray(feasible),
            "converged": np.asarray(converged),
        },  # fmt: skip
        best=best,
        wall_time_s=time.perf_counter() - t_start,
    )


# ---------------------------------------------------------------- Pareto front
@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """The (a_c/g, u2/(2 l_x)) trade-off of `pareto_front`, one row per limit.

    **Fields:** `limits` (the u2/(2 l_x) limits swept; the first is the
    unconstrained optimum's own u2, i.e. no active limit), `a_c_max_g`,
    `u2_norm` (true peaks at each optimum), `feasible`, `converged`,
    `nondominated` (feasible and not dominated by another row), `values`
    (`{field: array}` of the optima), `vary`, and `results`, the `TuneResult`s.
    """

    vary: tuple[str, ...]
    limits: np.ndarray
    a_c_max_g: np.ndarray
    u2_norm: np.ndarray
    feasible: np.ndarray
    converged: np.ndarray
    nondominated: np.ndarray
    values: dict[str, np.ndarray]
    results: tuple[TuneResult, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: one dict per limit (as `TuneResult.as_dict`, plus `limit`
        and `nondominated`)."""
        rows = []
        for i, r in enumerate(self.results):
            rows.append({"limit": float(self.limits[i]), **r.as_dict(),
                         "nondominated": bool(self.nondominated[i])})  # fmt: skip
        return {"vary": list(self.vary), "front": rows}


def _nondominated(a, u, ok) -> np.ndarray:
    out = np.zeros(a.shape, bool)
    for i in range(a.size):
        if not ok[i]:
            continue
        better = ok & (a <= a[i]) & (u <= u[i]) & ((a < a[i]) | (u < u[i]))
        out[i] = not better.any()
    return out


def pareto_front(
    structure: Structure,
    design: Design,
    records: Record | Sequence[Record],
    limits: Float[ArrayLike, " m"] | None = None,
    *,
    n: int = 6,
    lowest: float = 0.6,
    objective: Literal["mean", "worst", "single"] = "mean",
    vary: Sequence[str] | str = ("T_h", "eta_I"),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    starts: int = 8,
    **tune_kwargs,
) -> ParetoFront:
    """The front of (a_c/g, u2/(2 l_x)) by sweeping the displacement limit of `tune`.

    First the unconstrained optimum (its u2 is the largest limit worth asking);
    then `tune` with each limit, from the same starts plus the previous optimum
    (warm start). The compiled solve is shared by all limits.

    **Arguments:**

    - `structure`, `design`, `records`, `objective`, `vary`, `bounds`, `starts`
      and `**tune_kwargs`: as for `tune`.
    - `limits`: the u2/(2 l_x) limits; default `n` values from the unconstrained
      optimum's u2 down to `lowest` times it.
    - `n`, `lowest`: the default sweep.

    **Returns:** a `ParetoFront`. Rows whose limit cannot be met are kept with
    `feasible = False` (and left out of `nondominated`).
    """
    if not (isinstance(n, int) and n >= 2):
        raise ParameterError(f"n = {n!r} must be an integer >= 2.")
    if not 0 < lowest < 1:
        raise ParameterError(f"lowest = {lowest!r} must be in (0, 1).")
    vary = _check_fields(vary, what="vary")
    lo, hi = _check_bounds(bounds, vary, structure, design)
    base = _check_starts(starts, structure, design, vary, lo, hi)
    # Every run has len(base) + 1 starts (the warm start first), so that all of
    # them share one compiled solve.
    free = tune(structure, design, records, objective, vary, bounds, None,
                np.vstack([base[:1], base]), **tune_kwargs)  # fmt: skip
    if limits is None:
        limits = free.u2_norm * np.linspace(1.0, lowest, n)[1:]
    else:
        limits = np.asarray(limits, dtype=float)
        if (
            limits.ndim != 1
            or limits.size == 0
            or not np.all(np.isfinite(limits) & (limits > 0))
        ):
            raise ParameterError("limits must be a non-empty 1-D array of values > 0.")
        limits = np.sort(limits)[::-1]
    results = [free]
    prev = np.array([free.values[f] for f in vary])
    for lim in limits:
        r = tune(structure, design, records, objective, vary, free.bounds, float(lim),
                 np.vstack([prev, base]), **tune_kwargs)  # fmt: skip
        results.append(r)
        if r.feasible:
            prev = np.array([r.values[f] for f in vary])
    a = np.array([r.a_c_max_g for r in results])
    u = np.array([r.u2_norm for r in results])
    feasible = np.array([r.feasible for r in results])
    return ParetoFront(
        vary=vary,
        limits=np.concatenate([[free.u2_norm], limits]),
        a_c_max_g=a,
        u2_norm=u,
        feasible=feasible,
        converged=np.array([r.converged for r in results]),
        nondominated=_nondominated(a, u, feasible),
        values={f: np.array([r.values[f] for r in results]) for f in vary},
        results=tuple(results),
    )


def plot_pareto(front: ParetoFront, ds, path: str | None = None, *, title: str = ""):
    """The front drawn over a map: (left) contours of a_c/g over the map's two
    fields with the u2/(2 l_x) limits as lines and the optimal designs as points;
    (right) the front in the (u2/(2 l_x), a_c/g) plane over the map's points.

    **Arguments:**

    - `front`: a `ParetoFront` whose first two varied fields are the map's dims.
    - `ds`: a Dataset with two dims named after fields and variables `a_c_max_g`
      and `u2_norm` (`performance_map`, or `sensitivity_map` with
      `output=("a_c_max_g", "u2_norm")`).
    - `path`: where to save the PNG (None: do not save).
    - `title`: the figure title.

    **Returns:** the matplotlib Figure.
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    for k in ("a_c_max_g", "u2_norm"):
        if k not in ds:
            raise ParameterError(f"plot_pareto: the map has no variable {k!r}.")
    xname, yname = ds["a_c_max_g"].dims
    if not {xname, yname} <= set(front.vary):
        raise ParameterError(
            f"plot_pareto: the map's fields ({xname}, {yname}) are not varied by the "
            f"front ({', '.join(front.vary)})."
        )
    xv, yv = ds[xname].values, ds[yname].values
    A, U = ds["a_c_max_g"].values.T, ds["u2_norm"].values.T
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.4), constrained_layout=True)
    cf = ax.contourf(xv, yv, A, levels=20, cmap="viridis")
    fig.colorbar(cf, ax=ax, label="a_c,max / g")
    levels = np.unique(np.round(front.limits[1:], 6))
    if levels.size and np.nanmin(U) < levels.max() and np.nanmax(U) > levels.min():
        cs = ax.contour(xv, yv, U, levels=levels, colors="w", linewidths=0.8)
        ax.clabel(cs, fmt="%.3f", fontsize=7)
    ok = front.feasible
    px, py = front.values[xname], front.values[yname]
    ax.plot(
        px[ok], py[ok], "o-", color="tab:red", mfc="w", label="optima (limit sweep)"
    )
    if (~ok).any():
        ax.plot(px[~ok], py[~ok], "x", color="tab:red", label="limit not met")
    ax.set_xlabel(xname)
    ax.set_ylabel(yname)
    ax.legend(loc="upper right", fontsize=8)
    bx.scatter(U.ravel(), A.ravel(), s=6, color="0.7", label="map points")
    nd = front.nondominated
    order = np.argsort(front.u2_norm[nd])
    uf, af = front.u2_norm[nd][order], front.a_c_max_g[nd][order]
    bx.plot(uf, af, "o-", color="tab:red", label="Pareto front (tuned)")
    if uf.size:  # zoom on the front and the map points around it
        u0, u1 = min(uf.min(), np.nanmin(U)), max(uf.max(), np.nanquantile(U, 0.25))
        a0, a1 = min(af.min(), np.nanmin(A)), max(af.max(), np.nanquantile(A, 0.25))
        bx.set_xlim(u0 - 0.05 * (u1 - u0), u1 + 0.05 * (u1 - u0))
        bx.set_ylim(a0 - 0.05 * (a1 - a0), a1 + 0.05 * (a1 - a0))
    bx.set_xlabel("u2,max / (2 l_x)")
    bx.set_ylabel("a_c,max / g")
    bx.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    if path is not None:
        fig.savefig(path, dpi=130)
    return fig
