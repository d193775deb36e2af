"""Ground motions: harmonic base acceleration (Eq. 22) and sampled records.

A ground motion gives the horizontal ground acceleration xdd_G(t) in m/s^2.
"""

from __future__ import annotations

import hashlib

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ..model._params import ParameterError, as_float, concrete


__all__ = ["AbstractGroundMotion", "G_RECORD", "Harmonic", "Record", "RecordLabel"]

#: Standard gravity, used to convert records given in g (the value the files use).
G_RECORD = 9.80665


class AbstractGroundMotion(eqx.Module):
    """Horizontal ground acceleration xdd_G(t), m/s^2."""

    def acceleration(self, t: Float[ArrayLike, ""]) -> Float[Array, ""]:
        raise NotImplementedError


class Harmonic(AbstractGroundMotion):
    """xdd_G(t) = a sin(Omega t), Eq. 22.

    **Arguments:**

    - `Omega`: circular frequency (rad/s), > 0.
    - `a`: amplitude (m/s^2); default 0.1 g with g = 9.81 m/s^2.
    """

    Omega: Float[Array, "*b"] = eqx.field(converter=as_float)
    a: Float[Array, "*b"] = eqx.field(converter=as_float)

    def __init__(
        self, Omega: Float[ArrayLike, "*b"], a: Float[ArrayLike, "*b"] = 0.981
    ):
        self.Omega = Omega  # type: ignore[assignment]  # the converter makes an Array
        self.a = a  # type: ignore[assignment]

    def __check_init__(self):
        for name, allow_zero in (("Omega", False), ("a", True)):
            v = concrete(getattr(self, name))
            if v is None:
                continue
            ok = np.isfinite(v) & ((v >= 0) if allow_zero else (v > 0))
            if not np.all(ok):
                bad = float(v if v.ndim == 0 else v[~ok].ravel()[0])
                rng = ">= 0" if allow_zero else "> 0"
                raise ParameterError(
                    f"Harmonic.{name} = {bad!r} is out of range: it must be {rng}."
                )

    def acceleration(self, t):
        return self.a * jnp.sin(self.Omega * t)

    @property
    def period(self) -> Array:
        return 2 * jnp.pi / self.Omega


class RecordLabel:
    """The metadata of a `Record` (its name, and the names of a stack), kept out of
    the traced structure.

    Every label compares equal to every other and hashes alike, so two records
    that differ only in their names have the same pytree structure: a function
    jitted for one runs for the other without tracing again, and records of any
    names stack under `jax.vmap`. Inside a transformation the name seen is that of
    the record the function was first traced with: use it for messages only.

    **Arguments:**

    - `name`: the record's label, e.g. the file name.
    - `names`: for a stack of records (`Record.stack`), the name of each.
    """

    __slots__ = ("name", "names")

    def __init__(self, name: str = "record", names: tuple[str, ...] | None = None):
        self.name = str(name)
        self.names = None if names is None else tuple(str(n) for n in names)

    def __eq__(self, other) -> bool:
        return isinstance(other, RecordLabel)

    def __hash__(self) -> int:
        return hash(RecordLabel)

    def __repr__(self) -> str:
        return repr(self.name)


def _as_count(x):
    return None if x is None else jnp.asarray(x, dtype=jnp.int32)


class Record(AbstractGroundMotion):
    """A sampled accelerogram, linearly interpolated between samples.

    Time starts at 0 with the first sample; outside the record the acceleration is
    0 after the end (and the first value before 0, which never happens in a solve).
    A `Record` may also hold a stack of records (`Record.stack`): `accel` then has a
    leading record axis, zero-padded to the longest, with `dt` and `n_valid` per
    record; `jax.vmap` over it gives one record per call, and `peaks` takes it
    whole.

    **Arguments:**

    - `accel`: samples of xdd_G in m/s^2, shape (n,), n >= 2; (r, n) for a stack.
    - `dt`: sample interval (s), > 0; shape (r,) for a stack.
    - `name`: a label, e.g. the file name. It is metadata (a `RecordLabel`), not
      part of the traced structure: renaming a record never retraces.
    - `n_valid`: the number of samples that belong to the record (the rest is
      padding); None for all of them.
    """

    accel: Float[Array, "*r n"] = eqx.field(converter=as_float)
    dt: Float[Array, "*r"] = eqx.field(converter=as_float)
    n_valid: Int[Array, "*r"] | None = eqx.field(converter=_as_count)
    label: RecordLabel = eqx.field(static=True)

    def __init__(self, accel, dt, name: str | RecordLabel = "record", n_valid=None):
        self.accel = accel
        self.dt = dt
        self.n_valid = n_valid
        self.label = name if isinstance(name, RecordLabel) else RecordLabel(name)

    @property
    def name(self) -> str:
        """The record's label (metadata: not traced, see `RecordLabel`)."""
        return self.label.name

    def __check_init__(self):
        a = concrete(self.accel)
        if a is not None:
            if a.ndim < 1 or a.shape[-1] < 2:
                raise ParameterError(
                    f"Record {self.name!r}: accel must have at least 2 samples along "
                    f"its last axis, got shape {a.shape}."
                )
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                where = tuple(int(i) for i in bad[0])
                raise ParameterError(
                    f"Record {self.name!r}: sample {where[-1] if a.ndim == 1 else where}"
                    f" is {a[where]!r}; all samples must be finite."
                )
        d = concrete(self.dt)
        if d is not None and not (np.all(np.isfinite(d)) and np.all(d > 0)):
            raise ParameterError(f"Record {self.name!r}: dt = {d!r} must be > 0 (s).")
        if a is not None and d is not None and d.ndim and d.shape != a.shape[:-1]:
            raise ParameterError(
                f"Record {self.name!r}: dt has shape {d.shape}; it must be a "
                f"scalar or one per record, shape {a.shape[:-1]}."
            )
        m = None if self.n_valid is None else concrete(self.n_valid)
        if m is not None and a is not None:
            if np.any(m < 2) or np.any(m > a.shape[-1]):
                raise ParameterError(
                    f"Record {self.name!r}: n_valid = {m!r} must be in [2, "
                    f"{a.shape[-1]}] (the samples along accel's last axis)."
                )

    @classmethod
    def stack(cls, records) -> Record:
        """Records of any lengths and sample intervals as one batched `Record`.

        The samples are zero-padded to the longest record; `dt` and `n_valid` hold
        each record's interval and length, so each record, taken out of the stack
        by `jax.vmap` or `peaks`, gives the same peaks as run alone.

        **Arguments:**

        - `records`: a non-empty sequence of single (1-D) `Record`s.

        **Returns:** a `Record` with `accel` of shape (r, n_max), `dt` and `n_valid`
        of shape (r,), and the records' names in `label.names`.
        """
        records = list(records)
        if not records:
            raise ParameterError("Record.stack needs at least one Record.")
        for i, r in enumerate(records):
            if not isinstance(r, Record):
                raise ParameterError(
                    f"Record.stack: records[{i}] is a {type(r).__name__}, not a Record."
                )
            if np.ndim(r.accel) != 1:
                raise ParameterError(
                    f"Record.stack: records[{i}] must be a single (1-D) Record, not "
                    f"a stack (accel shape {np.shape(r.accel)})."
                )
        n_max = max(r.n for r in records)
        dtype = jnp.result_type(*(r.accel for r in records))
        accel = np.zeros((len(records), n_max), dtype=dtype)
        for i, r in enumerate(records):
            accel[i, : r.n_samples] = np.asarray(r.accel)[: r.n_samples]
        dt = np.array([np.asarray(r.dt) for r in records], dtype=dtype)
        n_valid = np.array([int(r.n_samples) for r in records], dtype=np.int32)
        names = tuple(r.name for r in records)
        label = RecordLabel(f"{len(records)} records", names)
        return cls(accel, dt, label, n_valid)

    @property
    def n(self) -> int:
        """Samples along the last axis of `accel` (the padded length of a stack)."""
        return self.accel.shape[-1]

    @property
    def n_samples(self):
        """Samples that belong to the record: `n_valid`, or `n` without padding."""
        return self.n if self.n_valid is None else self.n_valid

    @property
    def duration(self) -> Array:
        return (self.n_samples - 1) * self.dt

    @property
    def times(self) -> Array:
        return jnp.arange(self.n) * self.dt

    @property
    def pga(self) -> Array:
        """Peak ground acceleration, m/s^2 (per record of a stack)."""
        return jnp.max(jnp.abs(self.accel), axis=-1)

    def sha256(self) -> str:
        """Checksum of the samples (float64, m/s^2) and dt, for provenance."""
        h = hashlib.sha256()
        h.update(np.asarray(self.accel, dtype=np.float64).tobytes())
        h.update(np.asarray(self.dt, dtype=np.float64).tobytes())
        if self.n_valid is not None:
            h.update(np.asarray(self.n_valid, dtype=np.int64).tobytes())
        return h.hexdigest()

    def astype(self, dtype) -> Record:
        """The same record with samples and dt in `dtype` (e.g. `jnp.float32`).

        **Arguments:**

        - `dtype`: a floating dtype.

        **Returns:** a new `Record`, the name and `n_valid` kept.
        """
        _check_float_dtype(dtype, "Record")
        return Record(
            jnp.asarray(self.accel, dtype),
            jnp.asarray(self.dt, dtype),
            self.label,
            self.n_valid,
        )

    def interval(self, i, frac):
        """xdd_G at time (i + frac) dt, for a sample index 0 <= i <= n - 2."""
        a0 = self.accel[i]
        a1 = self.accel[i + 1]
        return a0 + frac * (a1 - a0)

    def acceleration(self, t):
        last = self.n_samples - 1
        s = t / self.dt
        i = jnp.clip(jnp.floor(s).astype(jnp.int32), 0, last - 1)
        value = self.interval(i, s - i)
        # Zero after the end; the tolerance keeps the last sample despite rounding.
        return jnp.where(s <= last * (1 + 1e-9), value, jnp.zeros((), value.dtype))

    def scaled(self, factor: float) -> Record:
        """The same record with amplitudes multiplied by `factor`."""
        return Record(
            self.accel * factor,
            self.dt,
            name=f"{self.name} x{factor:g}",
            n_valid=self.n_valid,
        )

    def window(self, t_end: float) -> Record:
        """The first `t_end` seconds of the record (whole samples)."""
        if self.accel.ndim != 1:
            raise ParameterError("Record.window takes a single record, not a stack.")
        n = int(np.floor(float(t_end) / float(self.dt) + 1e-9)) + 1
        n = max(2, min(n, int(self.n_samples)))
        return Record(self.accel[:n], self.dt, name=f"{self.name}[0:{t_end:g}s]")


def _check_float_dtype(dtype, what: str) -> None:
    if not jnp.issubdtype(dtype, jnp.floating):
        raise ParameterError(
            f"{what}.astype: dtype = {dtype!r} must be a floating "
            "dtype (jnp.float32 or jnp.float64)."
        )


# --------------------------------------------------------------------------------------
# Synthetic record (appended): Kanai-Tajimi filtered white noise with an envelope.

__all__ += ["synthetic_record"]


def _synthetic_check(name: str, value, ok: bool | np.bool_, allowed: str) -> None:
    if not ok:
        raise ParameterError(
            f"synthetic_record: {name} = {value!r} is out of range: it must be "
            f"{allowed}."
        )


def _real_or_nan(value) -> float:
    """`value` as a float, or NaN if it is not a real scalar."""
    if isinstance(value, bool | str):
        return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def _kanai_tajimi_filter(
    noise: np.ndarray, dt: float, f_g: float, zeta_g: float
) -> np.ndarray:
    """White noise filtered through the Kanai-Tajimi transfer function (via FFT).

    H(w) = (w_g^2 + 2i zeta_g w_g w) / (w_g^2 - w^2 + 2i zeta_g w_g w), the absolute
    acceleration of a linear soil column (oscillator) excited by white-noise bedrock
    acceleration. The noise is zero-padded to at least twice its length plus the
    filter's decay time, so the circular convolution equals the causal (linear)
    filter response starting from rest.
    """
    n = noise.shape[0]
    w_g = 2 * np.pi * f_g
    tail = int(np.ceil(30.0 / (zeta_g * w_g * dt)))  # exp(-30) of the free decay
    m = 1 << int(np.ceil(np.log2(2 * n + tail)))
    w = 2 * np.pi * np.fft.rfftfreq(m, d=dt)
    damp = 2j * zeta_g * w_g * w
    h = (w_g**2 + damp) / (w_g**2 - w**2 + damp)
    return np.fft.irfft(np.fft.rfft(noise, n=m) * h, n=m)[:n]


def _jennings_envelope(
    t: np.ndarray, t_rise: float, t_strong: float, decay: float
) -> np.ndarray:
    """(t/t_rise)^2 rise, 1 for the strong phase, then exp(-decay (t - t_1))."""
    t_1 = t_rise + t_strong
    rise = np.minimum(t / t_rise, 1.0) ** 2
    fall = np.exp(-decay * np.maximum(t - t_1, 0.0))
    return rise * fall


def _end_taper(t: np.ndarray, length: float) -> np.ndarray:
    """1, then a half-cosine down to exactly 0 over the last `length` seconds."""
    s = np.clip((t[-1] - t) / length, 0.0, 1.0)
    return 0.5 * (1 - np.cos(np.pi * s))


def _baseline_correct(a: np.ndarray, shape: np.ndarray, dt: float) -> np.ndarray:
    """Subtract shape(t) (c0 + c1 t) so the final velocity and displacement are 0.

    With a(0) = v(0) = d(0) = 0, v(T) = int a dt and d(T) = int (T - t) a dt (both
    by the trapezoidal rule); c0, c1 solve the 2x2 linear system making both zero.
    Because the correction has the same shape as the record, it vanishes wherever
    the record is forced to 0 (start and end).
    """
    n = a.shape[0]
    t = np.arange(n) * dt
    weights = np.full(n, dt)
    weights[[0, -1]] = dt / 2
    moments = np.stack([weights, weights * (t[-1] - t)])  # v(T), d(T) functionals
    basis = np.stack([shape, shape * t / t[-1]])
    coef = np.linalg.solve(moments @ basis.T, moments @ a)
    return a - coef @ basis


def synthetic_record(
    *,
    duration: float = 20.0,
    dt: float = 0.01,
    pga: float = 0.35 * G_RECORD,
    f_g: float = 2.5,
    zeta_g: float = 0.6,
    t_rise: float = 2.0,
    t_strong: float = 6.0,
    decay: float = 0.3,
    seed: int = 0,
    name: str | None = None,
) -> Record:
    """A seeded synthetic accelerogram: Kanai-Tajimi filtered white noise.

    The bedrock motion is Gaussian white noise; the soil deposit above it acts as a
    linear single-degree-of-freedom filter (Kanai-Tajimi) with predominant site
    frequency `f_g` and site damping ratio `zeta_g`. Soft soils have a low `f_g`
    (about 1-2 Hz), firm soils and rock a high one (4-8 Hz); `zeta_g` (typically
    0.3-0.7) sets how narrow-band the surface motion is around `f_g`. The
    stationary filtered noise (computed exactly, in the frequency domain) is
    multiplied by a Jennings-type envelope: a quadratic build-up (t/t_rise)^2 over
    `t_rise`, a strong-motion phase of constant intensity lasting `t_strong`, then
    an exponential decay exp(-decay (t - t_rise - t_strong)). A half-cosine taper
    over the last min(1 s, 10% of `duration`) brings the end to exactly zero, and a
    baseline correction (subtracting the envelope times a linear function of
    time, with its two coefficients solved for exactly) makes the final ground
    velocity and displacement zero, so the record starts and ends at rest.
    Finally the record is scaled so that max |a| equals `pga` exactly.

    The same `seed` always gives the same record (`numpy.random.default_rng`).

    **Arguments:**

    - `duration`: record length (s), > 0; the record has floor(duration/dt) + 1
        samples (at least 16).
    - `dt`: sample interval (s), > 0.
    - `pga`: peak ground acceleration (m/s^2), > 0; default 0.35 g.
    - `f_g`: predominant frequency of the soil site (Hz), > 0 and below the
        Nyquist frequency 1/(2 dt).
    - `zeta_g`: damping ratio of the soil site, > 0.
    - `t_rise`: duration of the quadratic build-up (s), > 0.
    - `t_strong`: duration of the strong-motion phase (s), >= 0.
    - `decay`: decay rate of the coda (1/s), >= 0.
    - `seed`: seed of the random generator, an integer >= 0.
    - `name`: label of the record; default `"synthetic-KT (seed <seed>)"`.

    **Returns:**

    A `Record` with the ground acceleration in m/s^2.
    """
    for key, value in (
        ("duration", duration),
        ("dt", dt),
        ("pga", pga),
        ("zeta_g", zeta_g),
        ("t_rise", t_rise),
    ):
        x = _real_or_nan(value)
        _synthetic_check(key, value, x > 0 and np.isfinite(x), "> 0 and finite")
    for key, value in (("t_strong", t_strong), ("decay", decay)):
        x = _real_or_nan(value)
        _synthetic_check(key, value, x >= 0 and np.isfinite(x), ">= 0 and finite")
    nyquist = 0.5 / float(dt)
    x = _real_or_nan(f_g)
    _synthetic_check(
        "f_g", f_g, 0 < x < nyquist, f"> 0 and below 1/(2 dt) = {nyquist:g} Hz"
    )
    ok = isinstance(seed, int | np.integer) and not isinstance(seed, bool)
    _synthetic_check("seed", seed, bool(ok and seed >= 0), "an integer >= 0")
    n = int(np.floor(float(duration) / float(dt) + 1e-9)) + 1
    _synthetic_check("duration", duration, n >= 16, f">= 15 dt = {15 * float(dt):g} s")

    dt, f_g, zeta_g = float(dt), float(f_g), float(zeta_g)
    t = np.arange(n) * dt
    noise = np.random.default_rng(int(seed)).standard_normal(n)
    a = _kanai_tajimi_filter(noise, dt, f_g, zeta_g)
    shape = _jennings_envelope(t, float(t_rise), float(t_strong), float(decay))
    shape = shape * _end_taper(t, min(1.0, 0.1 * t[-1]))
    a = _baseline_correct(a * shape, shape, dt)

    k = int(np.argmax(np.abs(a)))
    peak = float(pga)
    a = np.clip(a * (peak / abs(a[k])), -peak, peak)
    a[k] = np.copysign(peak, a[k])
    label = f"synthetic-KT (seed {int(seed)})" if name is None else name
    return Record(a, dt, name=label)
