"""Monte Carlo check of the stochastic response: stationary records from the same
spectrum (spectral representation), integrated by the kernel, mean squares over a
window after the transient.

Records (Shinozuka & Deodatis 1991), for a two-sided S:

    xdd_G(t) = sqrt(2) sum_k sqrt(2 S(omega_k) d_omega) cos(omega_k t + phi_k),

omega_k = k d_omega (k = 1 .. N - 1, up to `omega_max`), phi_k uniform, evaluated by
one FFT per record; d_omega = 2 pi / (n_fft dt), so the process is periodic over
n_fft dt, longer than the record. Its variance is 2 sum S(omega_k) d_omega, the
integral of S over |omega| <= omega_max.
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model._params import ParameterError
from ..solve._accumulators import AbstractAccumulator, Windowed
from ..solve._forcing import SampledForcing
from ..solve._kernel import integrate
from ..systems._model import Model, SystemLike, as_system
from ._spectra import AbstractGroundSpectrum


__all__ = ["MeanSquare", "monte_carlo", "stationary_record"]


class MeanSquare(AbstractAccumulator):
    """The mean of output^2 over the samples it sees (with `Windowed`: over a
    window).

    **Arguments:**

    - `keys`: the outputs.
    """

    keys: tuple[str, ...] = eqx.field(static=True)

    def init(self, out, t):
        return {k: out[k] ** 2 for k in self.keys}, jnp.ones_like(out[self.keys[0]])

    def update(self, state, out, i, t):
        s, n = state
        return {k: s[k] + out[k] ** 2 for k in self.keys}, n + 1

    def finish(self, state):
        s, n = state
        return {k: v / jnp.maximum(n, 1) for k, v in s.items()}


def _fft_size(n: int) -> int:
    return 1 << int(np.ceil(np.log2(2 * n)))


def stationary_record(
    key, psd: AbstractGroundSpectrum, n: int, dt: float, omega_max: float
):
    """One stationary sample of xdd_G at t = 0, dt, ..., (n - 1) dt (m/s^2).

    **Arguments:**

    - `key`: a `jax.random` key.
    - `psd`: the spectrum.
    - `n`: the number of samples; `dt`: the sample interval (s).
    - `omega_max`: the highest frequency (rad/s), at most the Nyquist pi / dt.

    **Returns:** the samples (n,).
    """
    m = _fft_size(n)
    d_omega = 2 * np.pi / (m * dt)
    k = np.arange(m)
    omega = k * d_omega
    keep = (k >= 1) & (omega <= omega_max) & (k < m // 2)
    amp = jnp.where(keep, jnp.sqrt(2 * psd.psd(omega) * d_omega), 0.0)
    phi = jax.random.uniform(key, (m,), maxval=2 * jnp.pi)
    x = jnp.fft.ifft(amp * jnp.exp(1j * phi)).real * m
    return np.sqrt(2) * x[:n]


def monte_carlo(
    structure,
    design,
    psd: AbstractGroundSpectrum,
    system: SystemLike = "hmdi",
    *,
    n_records: int = 10_000,
    duration: float = 30.0,
    skip: float = 15.0,
    dt: float = 0.01,
    substeps: int = 2,
    omega_max: float | None = None,
    seed: int = 0,
    keys: tuple[str, ...] = ("a_c", "u2", "stroke", "z"),
    chunk_size: int | None = None,
    progress=False,
) -> dict[str, Any]:
    """RMS responses by Monte Carlo with the kernel (a check of
    `stochastic_response`).

    Each record runs from the static equilibrium at rest for `duration`; the mean
    square of every output is taken over the samples after `skip` (the transient),
    per record; the RMS is the square root of the mean over the records, with its
    standard error by the delta method, se(RMS) = se(mean square) / (2 RMS).

    **Arguments:**

    - `structure`, `design`, `psd`, `system`: as for `stochastic_response`.
    - `n_records`, `duration`, `skip`, `dt`, `substeps`: the records (s) and the
      RK4 steps per sample.
    - `omega_max`: the records' cut-off (rad/s), default the Nyquist pi / dt.
    - `seed`: the random seed (record i uses fold_in(key(seed), i)).
    - `keys`: the outputs (of `Dynamics.outputs`, plus `xdd_G`).
    - `chunk_size`, `progress`: as for `tunnel_jax.runner.run_batch`.

    **Returns:** `{output: {"rms", "se", "n"}}` and `"failed"` (the number of
    records that failed).
    """
    from ..runner._runner import run_batch

    system = as_system(system)
    if not (isinstance(n_records, int) and n_records >= 2):
        raise ParameterError(f"n_records = {n_records!r} must be an integer >= 2.")
    if not (0 <= skip < duration):
        raise ParameterError(
            f"skip = {skip!r} s is out of range: it must be in [0, duration = "
            f"{duration!r} s)."
        )
    omega_max = np.pi / dt if omega_max is None else float(omega_max)
    n = int(round(duration / dt)) + 1
    start = int(round(skip / dt))
    model_keys = tuple(k for k in keys if k != "xdd_G")

    def point(i):
        rec = stationary_record(
            jax.random.fold_in(jax.random.key(seed), i), psd, n, dt, omega_max
        )
        model = Model(structure, design, system)
        acc = Windowed(MeanSquare(model_keys), start, n)
        res = integrate(model, SampledForcing(rec, dt), acc, substeps=substeps)
        out = dict(res.result)
        out["xdd_G"] = jnp.mean(rec[start:] ** 2)
        out["failed"] = res.failed
        return out

    idx = np.arange(n_records)
    buf = run_batch(
        point,
        (idx,),
        statics=(structure, design, psd),
        config=("mc", system, n, start, dt, substeps, omega_max, seed, model_keys),
        chunk_size=chunk_size,
        progress=progress,
        desc="Monte Carlo",
    )
    assert buf is not None  # None only with a store, on a process other than 0
    ok = ~buf["failed"]
    out: dict[str, Any] = {"failed": int((~ok).sum())}
    for k in model_keys + ("xdd_G",):
        if k not in keys:
            continue
        ms = np.asarray(buf[k])[ok]
        mean = ms.mean()
        se_ms = ms.std(ddof=1) / np.sqrt(ms.size)
        rms = float(np.sqrt(mean))
        out[k] = {"rms": rms, "se": float(se_ms / (2 * rms)), "n": int(ms.size)}
    return out
