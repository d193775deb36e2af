"""Peak responses as differentiable functions of the parameters.

- `peak_function`: a pure `f(theta) -> scalar` peak response of any fields of
  `Design` or `Structure`, to jit/grad/vmap in other JAX code;
- `sensitivities`: the value and the gradient dict at the current parameters;
- `FrequencyBand`: harmonic excitation over a band of Omega for the linear systems
  (the TMD, psi = 1), with steady-state amplitudes from the exact transfer function
  of `Model.matrices()`; it stands wherever a record does (e.g. H-infinity tuning).

The peaks come from the one kernel (`integrate`) with the `RunningMax` accumulator
(the numbers of `tunnel_jax.peaks`) or the `SmoothMax` one (`smooth=p`). Its
`FsalRK4` step is written out, not diffrax's stage loop: diffrax runs the stages in
a `custom_vjp` while loop, which forward-mode autodiff cannot enter.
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
import math
from collections.abc import Callable, Sequence
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..ground._motion import Record
from ..model._params import (
    Design,
    ParameterError,
    Structure,
    _as_float,
    _concrete,
    in_range,
)
from ..runner._axes import DESIGN_FIELDS, STRUCTURE_FIELDS, known_fields
from ..solve._accumulators import RunningMax, SmoothMax
from ..solve._forcing import SampledForcing
from ..solve._kernel import _finite, integrate
from ..solve._peaks import SolverError
from ..solve._step import check_substeps, record_substeps, spectral_bound
from ..systems._base import AbstractSystem
from ..systems._model import Model, SystemLike, as_system
from ._linear import transfer


__all__ = [
    "OUTPUTS",
    "FrequencyBand",
    "peak_function",
    "sensitivities",
]

#: Peak outputs: name -> (time signal, normalisation).
OUTPUTS: dict[str, tuple[str, str]] = {
    "a_c_max_g": ("a_c", "g"),
    "a_c_max": ("a_c", "1"),
    "u2_norm": ("u2", "2 l_x"),
    "u2_max": ("u2", "1"),
    "stroke_max": ("stroke", "1"),
    "u_h_max": ("u_h", "1"),
}
# Fields whose derivative the vector field does not carry.
_NOT_DIFFERENTIABLE = {
    "n": "at n = 1 (the paper's value) the Bouc-Wen rate uses |z| in place of |z|^n "
    "(bouc_wen_rate), whose derivative in n is zero, so the gradient would be "
    "silently wrong"
}


# ------------------------------------------------------------------ validation
def _check_output(output: str, system) -> str:
    if not isinstance(output, str) or output not in OUTPUTS:
        raise ParameterError(
            f"output = {output!r} is unknown: use one of {', '.join(OUTPUTS)}."
        )
    signals = system.peak_outputs
    if OUTPUTS[output][0] not in signals:
        raise ParameterError(
            f"output = {output!r} does not exist for system {system.name!r}; it has "
            f"{', '.join(k for k, v in OUTPUTS.items() if v[0] in signals)}."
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
            f not in DESIGN_FIELDS and f not in STRUCTURE_FIELDS
        ):
            raise ParameterError(
                f"{what}: {f!r} is not a field of Design or Structure. Known "
                f"fields: {known_fields()}."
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
    if not isinstance(record, FrequencyBand) or not as_system(system).n_hysteretic:
        return
    if "psi" in fields or float(design.psi) != 1.0:
        raise ParameterError(
            f"a FrequencyBand uses the exact transfer function of Model.matrices(), "
            f"valid for linear systems only, but psi = {float(design.psi)!r}"
            f"{' is varied' if 'psi' in fields else ''}: set psi = 1 (the TMD) and do "
            "not vary it, or use a Record."
        )


def _check_modules(structure, design) -> None:
    Model(structure, design, "hmdi")  # type checks with clear errors
    for m in (structure, design):
        for f in dataclasses.fields(m):
            v = getattr(m, f.name)
            if not isinstance(v, jax.core.Tracer) and np.ndim(v) != 0:
                raise ParameterError(
                    f"{type(m).__name__}.{f.name} has shape {np.shape(v)}: pass "
                    "scalar fields (the batch is theta, or an outer jax.vmap)."
                )


def _check_system(system: SystemLike) -> AbstractSystem:
    return as_system(system)


def _anonymous(record):
    """The record without its static name, so that records of one length share one
    compiled function."""
    if isinstance(record, FrequencyBand):
        return FrequencyBand(record.Omega, record.a, name="band")
    return Record(record.accel, record.dt, name="record")


def current(structure, design, fields) -> np.ndarray:
    """The values of `fields` in `structure` and `design`."""
    return np.array(
        [float(getattr(design if f in DESIGN_FIELDS else structure, f)) for f in fields]
    )


def apply(structure, design, fields, theta):
    """`structure` and `design` with `fields` set from the vector `theta`."""
    s_changes = {f: theta[i] for i, f in enumerate(fields) if f in STRUCTURE_FIELDS}
    d_changes = {f: theta[i] for i, f in enumerate(fields) if f in DESIGN_FIELDS}
    if s_changes:
        structure = dataclasses.replace(structure, **s_changes)
    if d_changes:
        design = dataclasses.replace(design, **d_changes)
    return structure, design


# ---------------------------------------------------------------- the peaks
def peak_values(structure, design, record, system, substeps, smooth) -> dict:
    """Peaks (or smooth p-norm peaks) of every output of the system, with the
    `Peaks` field names and `failed`: by the kernel under a `Record`, from the
    exact transfer function over a `FrequencyBand`."""
    model = Model(structure, design, system)
    keys = model.system.peak_outputs
    if isinstance(record, FrequencyBand):
        amps = transfer(model, record.Omega, record.a)
        amps = {k: jnp.abs(amps[k]) for k in keys}
        if smooth is None:
            pk = {k: jnp.max(v) for k, v in amps.items()}
        else:
            pk = {k: _pnorm(v, smooth) for k, v in amps.items()}
        return _peak_dict(structure, pk, _finite(pk), design)
    acc = RunningMax(keys) if smooth is None else SmoothMax(keys, smooth)
    run = integrate(model, SampledForcing.from_record(record), acc, substeps=substeps)
    return _peak_dict(structure, run.result, ~run.failed, design)


def _pnorm(x, p):
    """(sum |x_i|^p)^(1/p) of a non-negative vector, scaled by its (gradient-free)
    max for range safety."""
    m = jax.lax.stop_gradient(jnp.maximum(jnp.max(x), 1e-300))
    return m * jnp.sum((x / m) ** p) ** (1.0 / p)


def _peak_dict(s, pk, ok, d=None) -> dict[str, Array]:
    if d is not None:  # out-of-range (traced) parameters: failed, NaN
        valid = in_range(s, d)
        ok = ok & valid
        pk = {k: v * jnp.where(valid, jnp.ones((), v.dtype), jnp.full((), jnp.nan, v.dtype))
              for k, v in pk.items()}  # fmt: skip
    out = {"a_c_max": pk["a_c"], "a_c_max_g": pk["a_c"] / s.g}
    if "u2" in pk:
        out.update(u2_max=pk["u2"], u2_norm=pk["u2"] / (2 * s.l_x),
                   stroke_max=pk["stroke"])  # fmt: skip
    if "u_h" in pk:
        out["u_h_max"] = pk["u_h"]
    out["failed"] = ~ok
    return out


def values(theta, structure, design, record, fields, system, substeps, smooth, outputs):
    """The outputs (a vector, in the order of `outputs`) as a function of theta."""
    theta = jnp.asarray(theta)
    if theta.shape != (len(fields),):
        raise ParameterError(
            f"theta has shape {theta.shape}, but {len(fields)} fields "
            f"({', '.join(fields)}) need shape ({len(fields)},)."
        )
    s, d = apply(structure, design, fields, theta)
    pk = peak_values(s, d, record, system, substeps, smooth)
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


def forward_mode(fn):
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
def _check_inputs(structure, design, record, fields, system, output, smooth,
                  substeps):  # fmt: skip
    """The checked (system, output, smooth, substeps, fields, record) of a peak
    function or its sensitivities."""
    system = _check_system(system)
    output = _check_output(output, system)
    smooth = _check_smooth(smooth)
    substeps = check_substeps(substeps)
    fields = _check_fields(fields)
    record = _check_record(record)
    _check_modules(structure, design)
    _check_linear(record, structure, design, system, fields)
    if isinstance(record, Record):
        bound = spectral_bound(structure, design, system)
        substeps = int(record_substeps(substeps, [float(record.dt)], [record.name],
                                       bound, system)[0])  # fmt: skip
    return system, output, smooth, substeps, fields, record


def peak_function(
    structure: Structure,
    design: Design,
    record: Record | FrequencyBand,
    fields: Sequence[str] | str,
    *,
    system: SystemLike = "hmdi",
    output: str = "a_c_max_g",
    smooth: float | None = None,
    substeps: int | str = "auto",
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
    - `substeps`: RK4 steps per record sample, as in `peaks`: `"auto"` (default)
      from the record's dt and the spectrum at the current `structure` and
      `design`, or an integer (refused where unstable there).
    - `mode`: `"fwd"` (default): a `custom_jvp` computes the gradient by forward
      mode, whatever transformation asks for it (cheapest for a few fields, no
      per-step storage). `"rev"`: the plain scan, every transformation applied
      natively (`jax.grad` is reverse mode, storing ~0.3 kB per step; on the
      CPU it was slower than forward mode for every k up to 11 measured).

    **Returns:** `f(theta: Float[Array, "k"]) -> Float[Array, ""]`.
    """
    system, output, smooth, substeps, fields, record = _check_inputs(
        structure, design, record, fields, system, output, smooth, substeps
    )
    if mode not in ("fwd", "rev"):
        raise ParameterError(f"mode = {mode!r} is unknown: use 'fwd' or 'rev'.")

    def raw(theta):
        v, _ = values(theta, structure, design, record, fields, system, substeps,
                       smooth, (output,))  # fmt: skip
        return v[0]

    return forward_mode(raw) if mode == "fwd" else raw


# ------------------------------------------------------------- sensitivities
_AUTO_FWD_MAX = 16  # forward mode up to this many fields (see `sensitivities`)


def _pick_mode(mode: str, k: int) -> Literal["fwd", "rev"]:
    if mode == "auto":
        return "fwd" if k <= _AUTO_FWD_MAX else "rev"
    if mode == "fwd":
        return "fwd"
    if mode == "rev":
        return "rev"
    raise ParameterError(f"mode = {mode!r} is unknown: use 'auto', 'fwd' or 'rev'.")


@eqx.filter_jit
def _value_grad_jit(theta, structure, design, record, fields, system, substeps,
                    smooth, outputs, mode):  # fmt: skip
    def fn(t):
        return values(t, structure, design, record, fields, system, substeps,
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
    system: SystemLike = "hmdi",
    output: str = "a_c_max_g",
    smooth: float | None = None,
    substeps: int | str = "auto",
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
    system, output, smooth, substeps, fields, record = _check_inputs(
        structure, design, record, fields, system, output, smooth, substeps
    )
    mode = _pick_mode(mode, len(fields))
    theta = jnp.asarray(current(structure, design, fields))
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
