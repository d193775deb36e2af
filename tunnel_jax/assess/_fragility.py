"""Lognormal fragility functions from IDA capacities and from multiple stripes
(numpy only).

- `ida_capacities`, `fit_capacities`, `bootstrap_capacities`: the IDA way
  (Vamvatsikos & Cornell 2002, "Incremental dynamic analysis", EESD 31(3); FEMA
  P-695 takes the median collapse capacity the same way): each record's
  capacity is the IM of its first exceedance, interpolated between the levels;
  records that never exceed are right-censored at the highest level; ln
  capacity is normal, fitted by maximum likelihood with the censored records'
  survival terms, and bootstrapped over records.

- `fit_fragility`: maximum-likelihood lognormal fragility from a multiple-stripe
  analysis, i.e. from the number of records exceeding the limit state at each
  intensity level (Baker 2015, "Efficient analytical fragility function fitting
  using dynamic structural analysis", Earthquake Spectra 31(1), Eq. 11):

      P(LS | IM = x) = Phi((ln x - ln theta) / beta),
      max over theta, beta of  sum_j [z_j ln p_j + (n_j - z_j) ln(1 - p_j)].

  Solved as the equivalent probit regression Phi(a + b ln x), b = 1 / beta,
  a = -ln theta / beta, by Fisher scoring (iteratively reweighted least squares)
  with step halving on the likelihood.
- `bootstrap_fragility`: the median's (and beta's) confidence interval from
  refits to records resampled with replacement (seeded).

The limit-state risk from a fragility and a hazard curve is in `_hazard`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model._params import ParameterError


__all__ = [
    "Fragility",
    "FragilityCI",
    "bootstrap_capacities",
    "bootstrap_fragility",
    "fit_capacities",
    "fit_fragility",
    "ida_capacities",
    "normal_cdf",
]

_erfc = np.frompyfunc(math.erfc, 1, 1)
_SQRT2 = math.sqrt(2.0)


def normal_cdf(z):
    """Standard normal CDF, accurate in both tails."""
    return np.asarray(_erfc(-np.asarray(z, float) / _SQRT2), dtype=float) / 2.0


def _phi(z):
    z = np.asarray(z, float)
    return np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


@dataclasses.dataclass(frozen=True)
class Fragility:
    """A lognormal fragility P(LS | im) = Phi(ln(im / theta) / beta).

    **Fields:** `theta` (median, units of the IM), `beta` (log standard
    deviation), `loglik` (log-likelihood at the fit; nan if not fitted),
    `n_levels` (number of intensity levels used), `n_records` (records per level,
    or the largest count).
    """

    theta: float
    beta: float
    loglik: float = float("nan")
    n_levels: int = 0
    n_records: int = 0

    def __post_init__(self):
        for name in ("theta", "beta"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(
                    f"Fragility.{name} = {v!r} is out of range: it must be > 0 and "
                    "finite."
                )

    def __call__(self, im):
        """P(LS | IM = im) for im > 0 (0 at im <= 0).

        **Arguments:** `im`: intensity values (array-like).

        **Returns:** probabilities, shape of `im`.
        """
        im = np.asarray(im, float)
        with np.errstate(divide="ignore"):
            z = (np.log(np.where(im > 0, im, 0.0)) - math.log(self.theta)) / self.beta
        return normal_cdf(z)


@dataclasses.dataclass(frozen=True)
class FragilityCI:
    """Bootstrap confidence intervals of a fragility fit.

    **Fields:** `fit` (the `Fragility` of the original data), `level` (e.g. 0.9),
    `theta_ci` and `beta_ci` ((lo, hi) percentile intervals), `thetas` and
    `betas` (the bootstrap refits), `n_failed` (resamples that had no finite MLE
    (all or none exceeding, or perfectly separated) and were skipped), `seed`.
    """

    fit: Fragility
    level: float
    theta_ci: tuple[float, float]
    beta_ci: tuple[float, float]
    thetas: np.ndarray
    betas: np.ndarray
    n_failed: int
    seed: int


def _interval(samples: list[float], level) -> tuple[np.ndarray, tuple[float, float]]:
    """The bootstrap samples as an array and their central `level` percentile
    interval (lo, hi)."""
    v = np.array(samples)
    lo, hi = np.percentile(v, [(1 - level) / 2 * 100, (1 + level) / 2 * 100])
    return v, (float(lo), float(hi))


def _counts(im, exceed, n):
    im = np.asarray(im, dtype=float)
    if im.ndim != 1 or im.size < 2:
        raise ParameterError(
            f"im must be 1-D with at least 2 intensity levels, got shape {im.shape}."
        )
    bad = ~(np.isfinite(im) & (im > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"im[{i}] = {float(im[i])!r} is out of range: intensity levels must be > 0 and "
            "finite."
        )
    e = np.asarray(exceed)
    if e.ndim == 2:
        if n is not None:
            raise ParameterError(
                "n is taken from the boolean array (records x levels); leave it out."
            )
        if e.dtype != bool:
            raise ParameterError(
                f"a 2-D exceed must be boolean (records x levels), got dtype {e.dtype}."
            )
        if e.shape[1] != im.size:
            raise ParameterError(
                f"exceed has {e.shape[1]} levels (columns) but im has {im.size}."
            )
        z = e.sum(axis=0).astype(float)
        nn = np.full(im.size, float(e.shape[0]))
    elif e.ndim == 1:
        if n is None:
            raise ParameterError(
                "n (records per level) is required with exceedance counts."
            )
        z = e.astype(float)
        nn = np.broadcast_to(np.asarray(n, dtype=float), im.shape).astype(float)
        if z.shape != im.shape:
            raise ParameterError(
                f"exceed has {z.size} counts but im has {im.size} levels."
            )
        badn = ~(np.isfinite(nn) & (nn >= 1) & (nn == np.round(nn)))
        if badn.any():
            i = int(np.flatnonzero(badn)[0])
            raise ParameterError(
                f"n[{i}] = {float(nn[i])!r} is out of range: it must be an integer >= 1."
            )
        badz = ~((z >= 0) & (z <= nn) & (z == np.round(z)))
        if badz.any():
            i = int(np.flatnonzero(badz)[0])
            raise ParameterError(
                f"exceed[{i}] = {float(z[i])!r} is out of range: counts must be integers in "
                f"[0, n] = [0, {nn[i]:g}]."
            )
    else:
        raise ParameterError(
            "exceed must be counts per level (1-D) or a boolean array records x "
            f"levels (2-D), got shape {e.shape}."
        )
    return im, z, nn


def _loglik(a, b, x, z, n):
    eta = a + b * x
    with np.errstate(divide="ignore"):
        lp = np.log(normal_cdf(eta))
        lq = np.log(normal_cdf(-eta))
    return float(
        np.sum(np.where(z > 0, z * lp, 0.0) + np.where(n > z, (n - z) * lq, 0.0))
    )


def _mle(x, z, n, max_iter=200):
    """Probit MLE (a, b) by Fisher scoring; None if no finite MLE exists."""
    if z.sum() == 0 or z.sum() == n.sum():
        return None
    p = z / n
    # separation: all levels below some x have p = 0 and all above p = 1
    order = np.argsort(x)
    ps = p[order]
    if np.all((ps == 0) | (ps == 1)) and np.all(np.diff(ps) >= 0):
        return None
    # start: least squares of probit(p) on x, with p clipped
    pc = np.clip((z + 0.5) / (n + 1.0), 1e-3, 1 - 1e-3)
    from statistics import NormalDist

    q = np.array([NormalDist().inv_cdf(v) for v in pc])
    A = np.stack([np.ones_like(x), x], axis=1)
    w0 = n
    a, b = np.linalg.lstsq(A * np.sqrt(w0)[:, None], q * np.sqrt(w0), rcond=None)[0]
    if not b > 0:
        b = 1.0 / max(np.std(x), 0.1)
        a = -b * np.average(x, weights=w0)
    ll = _loglik(a, b, x, z, n)
    for _ in range(max_iter):
        eta = a + b * x
        mu = np.clip(normal_cdf(eta), 1e-300, 1 - 1e-16)
        d = _phi(eta)
        w = n * d * d / (mu * (1 - mu))
        work = eta + (p - mu) / np.maximum(d, 1e-300)
        sw = np.sqrt(w)
        new = np.linalg.lstsq(A * sw[:, None], work * sw, rcond=None)[0]
        step = new - np.array([a, b])
        t = 1.0
        while True:
            a1, b1 = a + t * step[0], b + t * step[1]
            ll1 = _loglik(a1, b1, x, z, n)
            if ll1 >= ll - 1e-12 * abs(ll) or t < 1e-8:
                break
            t /= 2
        converged = abs(ll1 - ll) < 1e-13 * max(1.0, abs(ll)) and np.all(
            np.abs(t * step) < 1e-10 * (1 + np.abs([a, b]))
        )
        a, b, ll = a1, b1, ll1
        if not (np.isfinite(a) and np.isfinite(b)) or b > 1e8:
            return None
        if converged:
            break
    if not b > 0:
        return None
    return a, b, ll


def fit_fragility(im, exceed, n=None) -> Fragility:
    """Maximum-likelihood lognormal fragility from a multiple-stripe analysis.

    Baker (2015), Earthquake Spectra 31(1), Eq. 11: the number of exceedances
    z_j out of n_j records at intensity im_j is binomial with
    p_j = Phi(ln(im_j / theta) / beta); theta and beta maximise the likelihood.

    **Arguments:**

    - `im`: intensity levels (> 0), shape (m,), m >= 2.
    - `exceed`: either exceedance counts per level, shape (m,) (then `n` is
      required), or a boolean array records x levels, shape (r, m).
    - `n`: records per level (int or shape (m,)) for counts.

    **Returns:** a `Fragility` (theta in the units of `im`, beta).

    **Raises:** `ParameterError` for bad input, or where no finite MLE exists:
    no or every record exceeding at all levels, or a perfect separation (all
    levels below some im have no exceedance and all above only exceedances).
    """
    im, z, nn = _counts(im, exceed, n)
    res = _mle(np.log(im), z, nn)
    if res is None:
        raise ParameterError(
            "no finite maximum-likelihood fragility: the exceedance fractions "
            f"{np.round(z / nn, 3).tolist()} at im = {im.tolist()} are all 0, all 1 "
            "or perfectly separated (beta -> 0); add intensity levels where some "
            "but not all records exceed."
        )
    a, b, ll = res
    return Fragility(
        theta=float(math.exp(-a / b)),
        beta=float(1.0 / b),
        loglik=ll,
        n_levels=int(im.size),
        n_records=int(nn.max()),
    )


def bootstrap_fragility(
    im, exceed, *, n_boot: int = 1000, level: float = 0.90, seed: int = 0
) -> FragilityCI:
    """Bootstrap over records of the fragility fit: CIs of theta and beta.

    Each resample draws r records (rows of `exceed`) with replacement and refits
    by `fit_fragility`; the CI is the central `level` percentile interval of the
    refits. Resamples without a finite MLE are skipped and counted.

    **Arguments:**

    - `im`: intensity levels (> 0), shape (m,).
    - `exceed`: boolean array records x levels, shape (r, m).
    - `n_boot`: number of resamples, >= 10.
    - `level`: confidence level, in (0, 1).
    - `seed`: seed of `numpy.random.default_rng`.

    **Returns:** a `FragilityCI`.
    """
    e = np.asarray(exceed)
    if e.ndim != 2 or e.dtype != bool:
        raise ParameterError(
            "bootstrap_fragility needs a boolean array records x levels, got shape "
            f"{e.shape} and dtype {e.dtype}."
        )
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 10:
        raise ParameterError(f"n_boot = {n_boot!r} is out of range: it must be >= 10.")
    if not (0 < float(level) < 1):
        raise ParameterError(
            f"level = {level!r} is out of range: it must be in (0, 1)."
        )
    fit = fit_fragility(im, e)
    x = np.log(np.asarray(im, float))
    rng = np.random.default_rng(seed)
    r = e.shape[0]
    nn = np.full(x.size, float(r))
    thetas: list[float] = []
    betas: list[float] = []
    failed = 0
    for _ in range(n_boot):
        rows = rng.integers(0, r, size=r)
        res = _mle(x, e[rows].sum(axis=0).astype(float), nn)
        if res is None:
            failed += 1
            continue
        a, b, _ = res
        thetas.append(math.exp(-a / b))
        betas.append(1.0 / b)
    if len(thetas) < max(10, n_boot // 2):
        raise ParameterError(
            f"{failed} of {n_boot} bootstrap resamples had no finite fit; the data "
            "are too sparse for a bootstrap interval."
        )
    theta_v, theta_ci = _interval(thetas, level)
    beta_v, beta_ci = _interval(betas, level)
    return FragilityCI(
        fit=fit,
        level=float(level),
        theta_ci=theta_ci,
        beta_ci=beta_ci,
        thetas=theta_v,
        betas=beta_v,
        n_failed=failed,
        seed=int(seed),
    )


# --------------------------------------------------------------------------------------
# Per-record IDA capacities
# --------------------------------------------------------------------------------------


def ida_capacities(im, values, threshold, failed=None):
    """Each record's capacity: the IM of its first exceedance of a threshold.

    Between the last level below the threshold and the first above it, the IDA
    curve (IM against the response) is taken as linear and the IM where it
    crosses the threshold is the capacity; below the first level the curve is
    taken through the origin (capacity im_0 threshold / value_0). A failed run
    (or a non-finite value) at the first exceeding level gives that level's IM
    (no crossing can be interpolated). Records that never exceed are censored:
    their capacity is only known to be above the highest level.

    **Arguments:**

    - `im`: the levels, strictly increasing, > 0, shape (m,).
    - `values`: the response of each record at each level, shape (r, m).
    - `threshold`: the limit, > 0, in the units of `values`.
    - `failed`: bool (r, m), runs that failed (counted as exceeding); default
      the non-finite values.

    **Returns:** `(capacity, censored)`: shape (r,) each; `capacity` is the
    highest level for censored records.
    """
    im = np.asarray(im, float)
    v = np.asarray(values, float)
    if im.ndim != 1 or im.size < 2 or np.any(np.diff(im) <= 0) or im[0] <= 0:
        raise ParameterError(
            f"im must be strictly increasing levels > 0, at least 2, got {im.tolist()}."
        )
    if v.ndim != 2 or v.shape[1] != im.size:
        raise ParameterError(
            f"values must be records x levels ({im.size} columns), got {v.shape}."
        )
    thr = float(threshold)
    if not (math.isfinite(thr) and thr > 0):
        raise ParameterError(
            f"threshold = {threshold!r} is out of range: it must be > 0 and finite."
        )
    bad = ~np.isfinite(v)
    if failed is not None:
        bad = bad | np.asarray(failed, bool)
    exceed = bad | (np.nan_to_num(v, nan=-np.inf) > thr)
    cap = np.full(v.shape[0], im[-1])
    censored = ~exceed.any(axis=1)
    for i in np.flatnonzero(~censored):
        j = int(np.argmax(exceed[i]))
        if bad[i, j]:
            cap[i] = im[j]
            continue
        x0, y0 = (0.0, 0.0) if j == 0 else (im[j - 1], v[i, j - 1])
        x1, y1 = im[j], v[i, j]
        cap[i] = x0 + (thr - y0) / (y1 - y0) * (x1 - x0) if y1 > y0 else x1
    return cap, censored


def _lam(s):
    """phi(s) / Phi(s), the inverse Mills ratio, stable for s << 0."""
    s = np.asarray(s, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = _phi(s) / normal_cdf(s)
    return np.where(s < -30, -s - 1.0 / np.minimum(s, -30), r)


def _cens_loglik(a, b, y, yc):
    with np.errstate(divide="ignore"):
        return float(
            np.sum(np.log(b) - 0.5 * (b * y - a) ** 2)
            + np.sum(np.log(normal_cdf(a - b * yc)))
        )


def _cens_mle(y, yc, max_iter=200):
    """Censored normal MLE of ln capacity, in (a, b) = (mu / beta, 1 / beta)
    where the log-likelihood is concave; None without a finite maximum."""
    if y.size < 2 or np.ptp(y) <= 0:
        return None
    mu, sd = float(np.mean(y)), float(np.std(y))
    b = 1.0 / max(sd, 1e-3)
    a = mu * b
    ll = _cens_loglik(a, b, y, yc)
    for _ in range(max_iter):
        r = b * y - a
        s = a - b * yc
        lam = _lam(s)
        d = lam * (s + lam)
        g = np.array(
            [np.sum(r) + np.sum(lam), y.size / b - np.sum(r * y) - np.sum(yc * lam)]
        )
        H = np.array(
            [
                [-y.size - np.sum(d), np.sum(y) + np.sum(yc * d)],
                [
                    np.sum(y) + np.sum(yc * d),
                    -y.size / b**2 - np.sum(y * y) - np.sum(yc * yc * d),
                ],
            ]
        )
        try:
            step = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            return None
        t = 1.0
        while True:
            a1, b1 = a + t * step[0], b + t * step[1]
            if b1 > 0:
                ll1 = _cens_loglik(a1, b1, y, yc)
                if ll1 >= ll - 1e-12 * abs(ll):
                    break
            t /= 2
            if t < 1e-10:
                return None
        done = np.all(np.abs(t * step) < 1e-12 * (1 + np.abs([a, b])))
        a, b, ll = a1, b1, ll1
        if not (np.isfinite(a) and np.isfinite(b)) or b > 1e8:
            return None
        if done:
            break
    return a / b, 1.0 / b, ll


def _check_capacities(capacity, censored):
    c = np.asarray(capacity, float)
    if c.ndim != 1 or c.size < 2:
        raise ParameterError(
            f"capacity must be 1-D with at least 2 records, got shape {c.shape}."
        )
    bad = ~(np.isfinite(c) & (c > 0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(
            f"capacity[{i}] = {float(c[i])!r} is out of range: it must be > 0 and "
            "finite."
        )
    cen = np.zeros(c.size, bool) if censored is None else np.asarray(censored, bool)
    if cen.shape != c.shape:
        raise ParameterError(
            f"censored has shape {cen.shape}, capacity {c.shape}: one flag per record."
        )
    return c, cen


def fit_capacities(capacity, censored=None) -> Fragility:
    """Lognormal fragility from per-record capacities, some right-censored.

    ln C ~ N(ln theta, beta^2); maximum likelihood over the records,

        sum_(exceeding) ln[phi((ln c_i - ln theta) / beta) / beta]
      + sum_(censored) ln[1 - Phi((ln c_k - ln theta) / beta)],

    a censored record contributing the probability that its capacity exceeds
    the highest level c_k it was run at. Without censoring this is the sample
    mean and (population) standard deviation of ln c.

    **Arguments:**

    - `capacity`: capacities (> 0), shape (r,), r >= 2 (e.g. `ida_capacities`).
    - `censored`: bool (r,), records whose capacity is only known to exceed
      `capacity` (default none).

    **Returns:** a `Fragility` (theta in the units of the capacities, beta),
    `n_records` = r, `n_levels` = 0.

    **Raises:** `ParameterError` for bad input or where no finite MLE exists
    (fewer than 2 distinct uncensored capacities).
    """
    c, cen = _check_capacities(capacity, censored)
    res = _cens_mle(np.log(c[~cen]), np.log(c[cen]))
    if res is None:
        raise ParameterError(
            f"no finite capacity fit: {int((~cen).sum())} of {c.size} records exceed "
            "the limit (with distinct capacities, at least 2 are needed); raise the "
            "highest level or lower the limit."
        )
    mu, beta, ll = res
    return Fragility(
        theta=float(math.exp(mu)),
        beta=float(beta),
        loglik=ll,
        n_levels=0,
        n_records=int(c.size),
    )


def bootstrap_capacities(
    capacity,
    censored=None,
    *,
    n_boot: int = 1000,
    level: float = 0.90,
    seed: int = 0,
) -> FragilityCI:
    """Bootstrap over records of `fit_capacities`: CIs of theta and beta.

    **Arguments:** `capacity`, `censored`: as `fit_capacities`; `n_boot` (>= 10),
    `level` (in (0, 1)), `seed`: as `bootstrap_fragility`.

    **Returns:** a `FragilityCI`; resamples without a finite fit are skipped and
    counted in `n_failed`.
    """
    c, cen = _check_capacities(capacity, censored)
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 10:
        raise ParameterError(f"n_boot = {n_boot!r} is out of range: it must be >= 10.")
    if not (0 < float(level) < 1):
        raise ParameterError(
            f"level = {level!r} is out of range: it must be in (0, 1)."
        )
    fit = fit_capacities(c, cen)
    y = np.log(c)
    rng = np.random.default_rng(seed)
    thetas: list[float] = []
    betas: list[float] = []
    failed = 0
    for _ in range(n_boot):
        rows = rng.integers(0, c.size, size=c.size)
        res = _cens_mle(y[rows][~cen[rows]], y[rows][cen[rows]])
        if res is None:
            failed += 1
            continue
        thetas.append(math.exp(res[0]))
        betas.append(res[1])
    if len(thetas) < max(10, n_boot // 2):
        raise ParameterError(
            f"{failed} of {n_boot} bootstrap resamples had no finite fit; the data "
            "are too sparse for a bootstrap interval."
        )
    theta_v, theta_ci = _interval(thetas, level)
    beta_v, beta_ci = _interval(betas, level)
    return FragilityCI(
        fit=fit,
        level=float(level),
        theta_ci=theta_ci,
        beta_ci=beta_ci,
        thetas=theta_v,
        betas=beta_v,
        n_failed=failed,
        seed=int(seed),
    )
