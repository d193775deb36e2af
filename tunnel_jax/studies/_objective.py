"""Peak responses as differentiable functions of the parameters.

- `peak_function`: a pure `f(theta) -> scalar` peak response of any fields of
  `Design` or `Structure`, to jit/grad/vmap in other JAX code;
- `values`: the peaks of some outputs as a vector function of theta, under a
  `Record` (the kernel) or a `FrequencyBand` (`_band`);
- `sensitivities` (`_sensitivity`) gives the value and gradient dict at the current
  parameters.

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

from collections.abc import Callable, Sequence
from typing import Literal

import jax.numpy as jnp
from jaxtyping import Array, Float

from ..ground._motion import Record
from ..model._params import (
    Design,
    ParameterError,
    Structure,
    in_range,
)
from ..model._peak_table import peaks_from_maxima
from ..solve._accumulators import RunningMax, SmoothMax
from ..solve._forcing import SampledForcing
from ..solve._kernel import integrate
from ..systems._model import Model, SystemLike
from ._band import FrequencyBand
from ._checks import _check_inputs
from ._forward import forward_mode
from ._theta import apply


__all__ = ["peak_function", "peak_values", "values"]


# ---------------------------------------------------------------- the peaks
def peak_values(structure, design, record, system, substeps, smooth) -> dict:
    """Peaks (or smooth p-norm peaks) of every output of the system, with the
    `Peaks` field names and `failed`: by the kernel under a `Record`, from the
    exact transfer function over a `FrequencyBand`."""
    model = Model(structure, design, system)
    if isinstance(record, FrequencyBand):
        pk, ok = record.maxima(model, smooth)
        return _peak_dict(structure, pk, ok, design)
    keys = model.system.peak_outputs
    acc = RunningMax(keys) if smooth is None else SmoothMax(keys, smooth)
    run = integrate(model, SampledForcing.from_record(record), acc, substeps=substeps)
    return _peak_dict(structure, run.result, ~run.failed, design)


def _peak_dict(s, pk, ok, d=None) -> dict[str, Array]:
    if d is not None:  # out-of-range (traced) parameters: failed, NaN
        valid = in_range(s, d)
        ok = ok & valid
        pk = {
            k: v
            * jnp.where(valid, jnp.ones((), v.dtype), jnp.full((), jnp.nan, v.dtype))
            for k, v in pk.items()
        }
    out = peaks_from_maxima(s, pk)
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
        v, _ = values(
            theta,
            structure,
            design,
            record,
            fields,
            system,
            substeps,
            smooth,
            (output,),
        )
        return v[0]

    return forward_mode(raw) if mode == "fwd" else raw
