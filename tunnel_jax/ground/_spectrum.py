"""Elastic response spectra of a ground-acceleration record.

A linear single-degree-of-freedom (SDOF) oscillator of natural period T and damping
ratio zeta, at rest at t = 0, is driven by the ground acceleration a_g(t):

    u'' + 2 zeta omega u' + omega^2 u = -a_g(t),    omega = 2 pi / T,

with u the displacement relative to the ground. Between samples a_g is taken as
linear (the same convention as `Record.acceleration`), for which the response at
the samples follows exactly from the recurrence of Nigam & Jennings (1969),

    [u_{i+1}, v_{i+1}] = A [u_i, v_i] + B [a_i, a_{i+1}],

evaluated with `jax.lax.scan` (A and B are built in `_nigam_jennings`). The
spectrum is `jax.vmap` of it over periods.

Peaks taken at the samples only read low for periods spanning few samples (at
T = 0.05 s, dt = 0.01 s, about 1 % on real records). With `points_per_period` the
step of such periods is split into K equal sub-steps, each again exact for the
linear interpolation of the record, and the peak is taken over all sub-step points:
the K sub-step states follow from the step's start state in one matrix product
(x(t_i + j h) = A(j h) x_i + B(j h) [a_i, a(t_i + j h)]), so the cost is K small
products per step and the scan over the samples is unchanged.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..model._params import ParameterError, as_float, concrete
from ._motion import G_RECORD, Record
from ._nigam_jennings import (
    _closed_form_coefficients as _closed_form_coefficients,  # re-exported (tests)
    _coefficients,
    _series_coefficients as _series_coefficients,  # re-exported (tests)
    _substep_coefficients,
    nigam_jennings_coefficients,
)


__all__ = [
    "Spectrum",
    "nigam_jennings_coefficients",
    "response_spectra",
    "response_spectrum",
    "sdof_response",
]


# --------------------------------------------------------------------------------------
# Checks
# --------------------------------------------------------------------------------------


def _strong_float(x) -> Array:
    """A float array without JAX's weak type (one compiled version per dtype)."""
    x = as_float(x)
    return jnp.asarray(x, dtype=x.dtype)


def _check_accel(accel) -> None:
    a = concrete(accel)
    if a is None:
        return
    if a.ndim != 1 or a.shape[0] < 2:
        raise ParameterError(
            f"accel must be 1-D with at least 2 samples, got shape {a.shape}."
        )
    if not np.all(np.isfinite(a)):
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise ParameterError(f"accel sample {i} is {a[i]!r}; samples must be finite.")


def _check_dt(dt) -> None:
    d = concrete(dt)
    if d is not None and not (np.isfinite(d).all() and (d > 0).all()):
        raise ParameterError(
            f"dt = {float(np.ravel(d)[0])!r} s must be > 0 and finite."
        )


def _check_periods(periods) -> None:
    p = concrete(periods)
    if p is None:
        return
    ok = np.isfinite(p) & (p > 0)
    if not np.all(ok):
        bad = float(p if p.ndim == 0 else p[~ok].ravel()[0])
        raise ParameterError(
            f"period T = {bad!r} s is out of range: periods must be > 0 and finite."
        )


def _check_zeta(zeta) -> None:
    z = concrete(zeta)
    if z is None:
        return
    if z.ndim != 0:
        raise ParameterError(f"zeta must be a scalar, got shape {z.shape}.")
    if not (np.isfinite(z) and 0 <= z < 1):
        raise ParameterError(
            f"zeta = {float(z)!r} is out of range: the damping ratio must be in "
            "[0, 1) (the recurrence is written for underdamped oscillators)."
        )


# --------------------------------------------------------------------------------------
# Time history
# --------------------------------------------------------------------------------------


def _steps(accel, dt, T, zeta):
    omega = 2.0 * jnp.pi / T
    A, B = _coefficients(omega, zeta, dt)
    accel = accel.astype(A.dtype)
    pairs = jnp.stack([accel[:-1], accel[1:]], axis=1)
    return omega, A, B, pairs


def _history(accel, dt, T, zeta):
    omega, A, B, pairs = _steps(accel, dt, T, zeta)

    def step(x, ab):
        x = A @ x + B @ ab
        return x, x

    _, xs = jax.lax.scan(step, jnp.zeros(2, A.dtype), pairs)
    xs = jnp.concatenate([jnp.zeros((1, 2), A.dtype), xs], axis=0)
    u, v = xs[:, 0], xs[:, 1]
    a_abs = -2.0 * zeta * omega * v - omega**2 * u
    return u, v, a_abs


def _peak_displacement(accel, dt, T, zeta):
    """max_i |u_i| without storing the history (u_0 = 0)."""
    _, A, B, pairs = _steps(accel, dt, T, zeta)

    def step(carry, ab):
        x, peak = carry
        x = A @ x + B @ ab
        return (x, jnp.maximum(peak, jnp.abs(x[0]))), None

    init = (jnp.zeros(2, A.dtype), jnp.zeros((), A.dtype))
    (_, peak), _ = jax.lax.scan(step, init, pairs)
    return peak


def _peak_displacement_sub(accel, dt, T, zeta, n_valid, K: int):
    """max |u| over the samples and K - 1 points inside each step.

    Only the first `n_valid` samples count (records padded to a common length).
    """
    omega = 2.0 * jnp.pi / T
    A, B = _substep_coefficients(omega, zeta, dt, K)
    accel = accel.astype(A.dtype)
    pairs = jnp.stack([accel[:-1], accel[1:]], axis=1)
    valid = jnp.arange(pairs.shape[0]) < n_valid - 1

    def step(carry, inp):
        x, peak = carry
        ab, ok = inp
        xs = A @ x + B @ ab  # (K, 2)
        peak = jnp.where(ok, jnp.maximum(peak, jnp.max(jnp.abs(xs[:, 0]))), peak)
        return (jnp.where(ok, xs[-1], x), peak), None

    init = (jnp.zeros(2, A.dtype), jnp.zeros((), A.dtype))
    (_, peak), _ = jax.lax.scan(step, init, (pairs, valid))
    return peak


_history_jit = jax.jit(_history)


def sdof_response(
    accel: Float[ArrayLike, " n"],
    dt: Float[ArrayLike, ""],
    T: Float[ArrayLike, ""],
    zeta: Float[ArrayLike, ""] = 0.05,
) -> tuple[Float[Array, " n"], Float[Array, " n"], Float[Array, " n"]]:
    """Response of a linear SDOF oscillator to a sampled ground acceleration.

    Solves u'' + 2 zeta omega u' + omega^2 u = -a_g(t), omega = 2 pi / T, from rest
    (u = u' = 0 at t = 0), with a_g linear between samples. The Nigam-Jennings
    recurrence is exact for such input, whatever dt.

    **Arguments:**

    - `accel`: ground acceleration samples a_g(i dt) (m/s^2), shape (n,), n >= 2.
    - `dt`: sample interval (s), > 0.
    - `T`: natural period (s), > 0.
    - `zeta`: damping ratio, 0 <= zeta < 1.

    **Returns:**

    `(u, v, a)`, each of shape (n,) at t_i = i dt: relative displacement u (m),
    relative velocity v = u' (m/s) and absolute acceleration a = u'' + a_g (m/s^2).
    """
    accel, dt, T, zeta = (_strong_float(x) for x in (accel, dt, T, zeta))
    _check_accel(accel)
    _check_dt(dt)
    _check_periods(T)
    _check_zeta(zeta)
    if T.ndim != 0:
        raise ParameterError(f"T must be a scalar period, got shape {T.shape}.")
    return _history_jit(accel, dt, T, zeta)


# --------------------------------------------------------------------------------------
# Spectrum
# --------------------------------------------------------------------------------------


class Spectrum(eqx.Module):
    """Elastic response spectrum of one record (or of several: a leading axis r).

    **Fields:**

    - `periods`: natural periods T (s), shape (m,).
    - `zeta`: damping ratio.
    - `Sd`: spectral displacement max_t |u| (m), shape (m,) or (r, m).
    - `Sv`: pseudo-velocity omega Sd (m/s).
    - `Sa`: pseudo-acceleration omega^2 Sd (m/s^2).
    - `PSa_g`: Sa in units of g (g = 9.80665 m/s^2).
    """

    periods: Float[Array, " m"]
    zeta: Float[Array, ""]
    Sd: Float[Array, "*r m"]
    Sv: Float[Array, "*r m"]
    Sa: Float[Array, "*r m"]
    PSa_g: Float[Array, "*r m"]


@jax.jit
def _spectrum(accel, dt, periods, zeta):
    flat = jnp.ravel(periods)
    Sd = jax.vmap(_peak_displacement, in_axes=(None, None, 0, None))(
        accel, dt, flat, zeta
    ).reshape(periods.shape)
    omega = 2.0 * jnp.pi / periods
    Sa = omega**2 * Sd
    return Spectrum(
        periods=periods, zeta=zeta, Sd=Sd, Sv=omega * Sd, Sa=Sa, PSa_g=Sa / G_RECORD
    )


@functools.partial(jax.jit, static_argnames="K")
def _spectrum_sub(accel, dt, n_valid, periods, zeta, K):
    """Sd of records (r, n) x periods (m,) with K sub-steps: shape (r, m)."""
    peak = functools.partial(_peak_displacement_sub, K=K)
    per_period = jax.vmap(peak, in_axes=(None, None, 0, None, None))
    per_record = jax.vmap(per_period, in_axes=(0, 0, None, None, 0))
    return per_record(accel, dt, periods, zeta, n_valid)


def _substeps(periods: np.ndarray, dt_max: float, points_per_period) -> np.ndarray:
    """Sub-steps per step for each period, ceil(points_per_period dt / T) >= 1."""
    if isinstance(points_per_period, bool) or not isinstance(
        points_per_period, int | np.integer
    ):
        raise ParameterError(
            f"points_per_period = {points_per_period!r} must be None or an integer "
            ">= 2."
        )
    if points_per_period < 2:
        raise ParameterError(
            f"points_per_period = {points_per_period!r} is out of range: it must be "
            ">= 2 (or None for peaks at the samples only)."
        )
    return np.maximum(1, np.ceil(points_per_period * dt_max / periods - 1e-9)).astype(
        int
    )


def _sd_subdivided(accel, dt, n_valid, periods, zeta, points_per_period, p, d):
    """Sd (r, m): periods needing no sub-steps in one call, the others in another.

    `p` and `d` are the concrete values of `periods` and `dt` (None if traced).
    """
    if p is None or d is None:
        raise ParameterError(
            "points_per_period needs concrete (not traced) periods and dt: the "
            "number of sub-steps is chosen from them; pass points_per_period=None "
            "for peaks at the samples under jax.jit."
        )
    flat = np.ravel(p)
    K = _substeps(flat, float(np.max(d)), points_per_period)
    Sd = jnp.zeros((accel.shape[0], flat.size), dtype=accel.dtype)
    periods_flat = jnp.ravel(periods)
    for k in sorted({1, int(K.max())}):
        sel = np.flatnonzero(K == 1) if k == 1 else np.flatnonzero(K > 1)
        if sel.size:
            part = _spectrum_sub(accel, dt, n_valid, periods_flat[sel], zeta, K=k)
            Sd = Sd.at[:, sel].set(part)
    return Sd


def _as_spectrum(periods, zeta, Sd) -> Spectrum:
    omega = 2.0 * jnp.pi / periods
    Sa = omega**2 * Sd
    return Spectrum(
        periods=periods, zeta=zeta, Sd=Sd, Sv=omega * Sd, Sa=Sa, PSa_g=Sa / G_RECORD
    )


def response_spectrum(
    record_or_accel: Record | Float[ArrayLike, " n"],
    periods: Float[ArrayLike, " m"] | Sequence[float],
    zeta: Float[ArrayLike, ""] = 0.05,
    dt: Float[ArrayLike, ""] | None = None,
    *,
    points_per_period: int | None = 100,
) -> Spectrum:
    """Elastic displacement / pseudo-velocity / pseudo-acceleration spectrum.

    One jitted call: the Nigam-Jennings recurrence (`sdof_response`) is
    `jax.vmap`-ped over the periods. Sd is the largest |u| of the continuous
    response to the linearly interpolated record, sampled at least
    `points_per_period` times per period (default 100, the same as
    `response_spectra` and `scale_records`; None: the largest |u| at the samples
    only, which reads low for periods spanning few samples) (each step of a period T <
    points_per_period dt is split into K = ceil(points_per_period dt / T) exact
    sub-steps). The worst-case relative shortfall of the peak of a pure sine is
    then 1 - cos(pi / points_per_period) (0.05 % for 100 points per period).

    **Arguments:**

    - `record_or_accel`: a `Record`, or acceleration samples (m/s^2), shape (n,).
    - `periods`: natural periods T (s), each > 0; shape (m,) (or any shape, kept).
    - `zeta`: damping ratio, 0 <= zeta < 1 (default 0.05).
    - `dt`: sample interval (s); required for bare samples, and if given with a
        `Record` it must equal `record.dt`.
    - `points_per_period`: an integer >= 2, the least number of response points
        per period used for the peak (default 100), or None (peaks at the samples
        only). An integer needs concrete (untraced) periods and dt; under
        `jax.jit` over the periods or dt pass None.

    **Returns:**

    A `Spectrum` with `periods`, `zeta`, `Sd` (m), `Sv` (m/s), `Sa` (m/s^2) and
    `PSa_g` (g), each spectral ordinate with the shape of `periods`.
    """
    accel: Float[ArrayLike, " n"]
    if isinstance(record_or_accel, Record):
        accel, rec_dt = record_or_accel.accel, record_or_accel.dt
        if dt is not None:
            given, own = concrete(as_float(dt)), concrete(rec_dt)
            if given is not None and own is not None and not np.allclose(given, own):
                raise ParameterError(
                    f"dt = {float(given)!r} s disagrees with the record's "
                    f"dt = {float(own)!r} s; leave dt out for a Record."
                )
        dt = rec_dt
    else:
        accel = record_or_accel
        if dt is None:
            raise ParameterError(
                "dt (s) is required when the record is given as bare samples."
            )
    p, d = concrete(periods), concrete(dt)  # before any jnp op (jit traces those)
    accel, dt, periods, zeta = (_strong_float(x) for x in (accel, dt, periods, zeta))
    _check_accel(accel)
    _check_dt(dt)
    _check_periods(periods)
    _check_zeta(zeta)
    if points_per_period is None:
        return _spectrum(accel, dt, periods, zeta)
    n = jnp.asarray([accel.shape[0]])
    Sd = _sd_subdivided(
        accel[None], dt[None], n, periods, zeta, points_per_period, p, d
    )
    return _as_spectrum(periods, zeta, Sd[0].reshape(periods.shape))


def response_spectra(
    records: list[Record],
    periods: Float[ArrayLike, " m"] | Sequence[float],
    zeta: Float[ArrayLike, ""] = 0.05,
    *,
    points_per_period: int | None = 100,
) -> Spectrum:
    """Spectra of several records in one call, vmapped over records x periods.

    Records are batched by dt; within a batch they are padded with zeros to a
    common length and the samples past each record's end are masked out of the
    peak, so each row equals
    `response_spectrum(record, periods, zeta, points_per_period=...)`.

    **Arguments:**

    - `records`: a non-empty list of `Record`.
    - `periods`: natural periods T (s), each > 0, shape (m,).
    - `zeta`: damping ratio, 0 <= zeta < 1 (default 0.05).
    - `points_per_period`: least number of response points per period for the
        peak (default 100; see `response_spectrum`); None for the sample peaks.

    **Returns:** a `Spectrum` whose `Sd`, `Sv`, `Sa`, `PSa_g` have shape (r, m).
    """
    if not records or not all(isinstance(r, Record) for r in records):
        raise ParameterError("records must be a non-empty list of Record.")
    periods = _strong_float(periods)
    zeta = _strong_float(zeta)
    _check_periods(periods)
    _check_zeta(zeta)
    if periods.ndim != 1:
        raise ParameterError(f"periods must be 1-D, got shape {periods.shape}.")
    dts = np.array([float(r.dt) for r in records])
    sd_rows: dict[int, Array] = {}
    for d in np.unique(dts):  # one batch per dt: padding only within a group
        group = np.flatnonzero(dts == d)
        n = max(records[i].n for i in group)
        padded = np.zeros((group.size, n))
        for row, i in enumerate(group):
            padded[row, : records[i].n] = np.asarray(records[i].accel, dtype=float)
        accel = jnp.asarray(padded)
        dt = jnp.full(group.size, d)
        n_valid = jnp.asarray([records[i].n for i in group])
        if points_per_period is None:
            part = _spectrum_sub(accel, dt, n_valid, periods, zeta, K=1)
        else:
            part = _sd_subdivided(
                accel,
                dt,
                n_valid,
                periods,
                zeta,
                points_per_period,
                concrete(periods),
                np.array([d]),
            )
        for row, i in enumerate(group):
            sd_rows[int(i)] = part[row]
    Sd = jnp.stack([sd_rows[i] for i in range(len(records))])
    return _as_spectrum(periods, zeta, Sd)
