"""The stationary response of a system to a filtered white noise: the covariance
of the state augmented with the ground filter, from one Lyapunov equation (the
linear systems) or a fixed point of the equivalent-linear Bouc-Wen link (HMDI).

Augmented state x = (q, q', z, xf) (z for the HMDI only), driven by the white
noise w of two-sided density S0 (E[w(t) w(t+tau)] = 2 pi S0 delta(tau)):

    x' = A x + B w,    A P + P A^T + 2 pi S0 B B^T = 0.

Rows of A: q' = q'; M q'' = -K q - C q' - k_h u_y (1 - psi) z b - r xdd_G;
z' = c_eq b.q' + k_eq z; xf' = Af xf + Bf w, xdd_G = Cf xf + Df w.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from ..model._params import Design, ParameterError, Structure, concrete
from ..systems._base import AbstractSystem
from ..systems._model import Model, SystemLike, as_system
from ._equivalent import bouc_wen_equivalent
from ._lyapunov import eig_inverse, lyapunov
from ._peak import AbstractPeakFactor, Davenport, Vanmarcke, as_peak_factor
from ._spectra import AbstractGroundSpectrum


__all__ = [
    "PEAK_FACTORS",
    "StochasticResponse",
    "spectral_lambda1",
    "stochastic_response",
]

_DAVENPORT = Davenport()

#: The peak factors by name (the CLI's `--peak-factor`).
PEAK_FACTORS: dict[str, type[AbstractPeakFactor]] = {
    "davenport": Davenport,
    "vanmarcke": Vanmarcke,
}


class StochasticResponse(eqx.Module):
    """The stationary random response of one configuration.

    **Fields:**

    - `rms`: {output: RMS} in SI units: `a_c` (absolute content acceleration,
      m/s^2), `u_c` (m), and where they apply `u2`, `stroke`, `u_h`, `Delta_h` (m)
      and `z` (1).
    - `rms_rate`: {output: RMS of its time derivative} (inf where the derivative
      carries white noise, e.g. a_c under `WhiteNoise`).
    - `nu0`: {output: mean zero-upcrossing rate, Hz}.
    - `peak_factor`, `peak`: {output: the peak factor, the expected peak |x| over
      `duration`} (of the `peak_factor` passed, Davenport by default).
    - `bandwidth`: {output: Vanmarcke's delta = sqrt(1 - lambda_1^2 / (lambda_0
      lambda_2))}, only where the peak factor uses lambda_1 (Vanmarcke), else {}.
    - `duration`: the duration of the expected peaks (s).
    - `c_eq`, `k_eq`: the equivalent-linear Bouc-Wen coefficients (NaN for the
      linear systems).
    - `converged`: the fixed point converged (True for the linear systems);
      `n_steps`: its iterations; `stable`: the (equivalent) linear system is
      asymptotically stable (otherwise the covariance is meaningless).
    - `covariance`: the covariance of the augmented state; `state_names` (static).
    """

    rms: dict[str, Array]
    rms_rate: dict[str, Array]
    nu0: dict[str, Array]
    peak_factor: dict[str, Array]
    peak: dict[str, Array]
    bandwidth: dict[str, Array]
    duration: Array
    c_eq: Array
    k_eq: Array
    converged: Array
    n_steps: Array
    stable: Array
    covariance: Float[Array, "n n"]
    state_names: tuple[str, ...] = eqx.field(static=True)


def _blocks(model: Model, psd: AbstractGroundSpectrum, lin=None):
    """(A, B, output rows, z index or None) of the augmented system. `lin` =
    (c_eq, k_eq) for the HMDI's hysteretic state; None gives, for the HMDI, the
    initial-tangent system without z (z = A Delta_h / u_y)."""
    m = model.matrices()
    M, C, K, r, b = m["M"], m["C"], m["K"], m["r"], m["b"]
    d = model.design
    nd = M.shape[0]
    hyst = model.system.n_hysteretic > 0
    Af, Bf, Cf, Df = psd.filter()
    nf = Af.shape[0]
    if hyst:
        kz = model.coefficients().k_h * d.u_y * (1 - d.psi)
    tangent = hyst and lin is None
    if tangent:
        K = K + kz * d.A / d.u_y * jnp.outer(b, b)
    nz = 1 if (hyst and not tangent) else 0
    n = 2 * nd + nz + nf
    Minv = jnp.linalg.inv(M)
    iv, iz, i_f = slice(nd, 2 * nd), 2 * nd, 2 * nd + nz
    A = jnp.zeros((n, n), dtype=M.dtype)
    A = A.at[:nd, iv].set(jnp.eye(nd))
    A = A.at[iv, :nd].set(-Minv @ K)
    A = A.at[iv, iv].set(-Minv @ C)
    A = A.at[iv, i_f:].set(-jnp.outer(Minv @ r, Cf))
    A = A.at[i_f:, i_f:].set(Af)
    B = jnp.zeros((n,), dtype=M.dtype)
    B = B.at[iv].set(-(Minv @ r) * Df)
    B = B.at[i_f:].set(Bf)
    if nz:
        c_eq, k_eq = lin
        A = A.at[iv, iz].set(-kz * (Minv @ b))
        A = A.at[iz, iv].set(c_eq * b)
        A = A.at[iz, iz].set(k_eq)

    def on_q(coef):
        return jnp.zeros((n,), M.dtype).at[:nd].set(jnp.asarray(coef, M.dtype))

    rows = {
        k: on_q(v)
        for k, v in model.system.displacement_outputs(model.structure).items()
    }
    # a_c = row_c . q'' + xdd_G (the feedthrough Df (1 - row_c M^-1 r) w is zero:
    # M^-1 r is the rigid translation, which row_c reads as 1).
    row_c = model.system.displacement_outputs(model.structure)["u_c"]
    a_c = jnp.zeros((n,), M.dtype).at[iv].set(jnp.asarray(row_c, M.dtype)) @ A
    rows = {"a_c": a_c.at[i_f:].add(Cf), **rows}
    if hyst:
        rows["Delta_h"] = on_q(b)
        if nz:
            rows["z"] = jnp.zeros((n,), M.dtype).at[iz].set(1.0)
        else:
            rows["z"] = on_q(d.A / d.u_y * b)
    return A, B, rows, (iz if nz else None), b


def _covariance(model, psd, lin=None):
    A, B, rows, iz, b = _blocks(model, psd, lin)
    P = lyapunov(A, 2 * jnp.pi * psd.S0 * jnp.outer(B, B))
    return A, B, rows, iz, b, P


@jax.custom_jvp
def spectral_lambda1(A, B, row, S0):
    """The first spectral moment lambda_1 = int_-inf^inf |omega| S_y(omega) d omega
    of the output y = row . x of x' = A x + B w (w white, two-sided density S0),
    in closed form from the eigen-decomposition A = V diag(a) V^-1.

    With H(i omega) = sum_i r_i / (i omega - a_i), r_i = (row V)_i (V^-1 B)_i,
    S_y = S0 |H|^2 and, for every pair, the principal logarithm (Re(-a) > 0),

        int_0^W omega d omega / ((i omega - a_i)(-i omega - conj a_j))
          = ln W + [i pi/2 (a_i - conj a_j) - a_i ln(-a_i) - conj a_j ln(-conj a_j)]
                   / (a_i + conj a_j) + o(1);

    the ln W terms sum to |sum_i r_i|^2 ln W = (row . B)^2 ln W, zero unless y
    carries white noise (then lambda_1 = inf). A neutral mode (|a| <= 1e-11
    max |a|, the drift of an HMDI link with psi = 0) is left out, as in
    `lyapunov`.

    **Arguments:**

    - `A` (n, n), `B` (n,): the augmented system; `row` (n,): the output.
    - `S0`: the white noise's two-sided density (m^2/s^3).

    **Returns:** lambda_1 (units of y^2 / s). The value uses the eigensolver one
    matrix at a time (`eig_inverse`: no batched LAPACK call, which deadlocks
    under `shard_map`); its derivative is the JVP of the same formula with
    jaxlib's differentiable (batched) `eig`.
    """
    return _lambda1(A, B, row, S0, serial=True)


@spectral_lambda1.defjvp
def _spectral_lambda1_jvp(primals, tangents):
    value = spectral_lambda1(*primals)
    _, dv = jax.jvp(lambda *a: _lambda1(*a, serial=False), primals, tangents)
    return value, dv


def _lambda1(A, B, row, S0, serial):
    bad = ~jnp.all(jnp.isfinite(A))
    A = jnp.where(bad, -jnp.eye(A.shape[0], dtype=A.dtype), A)
    if serial:
        a, V, Vinv = eig_inverse(A)
    else:
        # lambda_1 does not depend on the eigenvectors' scaling, so their
        # derivative (valid for distinct eigenvalues) gives its derivative.
        a, V = jax.lax.linalg.eig(
            A, compute_left_eigenvectors=False, enable_eigvec_derivs=True
        )
        Vinv = jnp.linalg.inv(V)
    r = (row.astype(V.dtype) @ V) * (Vinv @ B.astype(V.dtype))
    r = jnp.where(jnp.abs(a) <= 1e-11 * jnp.max(jnp.abs(a)), 0.0, r)
    a = jnp.where(jnp.abs(r) == 0, -1.0, a)  # keeps the logs finite where r = 0
    ai, bj = a[:, None], a.conj()[None, :]
    term = (0.5j * jnp.pi * (ai - bj) - ai * jnp.log(-ai) - bj * jnp.log(-bj)) / (
        ai + bj
    )
    lam1 = 2 * S0 * jnp.real(jnp.sum(r[:, None] * r.conj()[None, :] * term))
    white = jnp.abs(row @ B) > 0
    return jnp.where(bad, jnp.nan, jnp.where(white, jnp.inf, lam1))


def _link_statistics(model, psd, lin):
    """(sigma of Delta_h', sigma of z, E[Delta_h' z]) of the equivalent system."""
    A, B, rows, iz, b, P = _covariance(model, psd, lin)
    nd = b.shape[0]
    n = P.shape[0]
    bv = jnp.zeros((n,), P.dtype).at[nd : 2 * nd].set(b)
    zr = rows["z"]
    s_dd = jnp.sqrt(jnp.maximum(bv @ P @ bv, 0.0))
    s_z = jnp.sqrt(jnp.maximum(zr @ P @ zr, 0.0))
    return s_dd, s_z, bv @ P @ zr


def _fixed_point(model, psd, max_steps, rtol, atol, relaxation, method):
    d = model.design

    def wen(theta, args):
        """The closed form of the statistics of the system with theta."""
        model, psd = args
        d = model.design
        lin = (theta[0] / d.u_y, theta[1] / d.u_y)
        s_dd, s_z, e_dz = _link_statistics(model, psd, lin)
        c_eq, k_eq = bouc_wen_equivalent(s_dd, s_z, e_dz, d.u_y, d.A, d.beta, d.gamma)
        return jnp.stack([c_eq * d.u_y, k_eq * d.u_y])

    def update(theta, args):
        # The plain iteration alternates about the fixed point (a contraction of
        # about -0.4 on the paper's designs); relaxation damps it.
        return theta + relaxation * (wen(theta, args) - theta)

    # Start from the initial-tangent system (z = A Delta_h / u_y, E[Delta_h' z] = 0).
    s_dd, s_z, _ = jax.lax.stop_gradient(_link_statistics(model, psd, None))
    c0, k0 = bouc_wen_equivalent(s_dd, s_z, 0.0 * s_dd, d.u_y, d.A, d.beta, d.gamma)
    theta0 = jax.lax.stop_gradient(jnp.stack([c0 * d.u_y, k0 * d.u_y]))
    if method == "newton":

        def newton(theta, args):
            # theta - J^-1 F(theta), F = wen - id, J = dF/dtheta by forward mode
            # (an explicit 2 x 2 solve, no lineax). J is taken at stop-gradient
            # inputs: at the fixed point F = 0, so the implicit derivative
            # dtheta* = -J^-1 dF/dargs needs no derivative of J (nor of the
            # eigenvectors inside it).
            sg = jax.lax.stop_gradient
            J = jax.jacfwd(lambda t: wen(t, sg(args)) - t)(sg(theta))
            det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            inv = (
                jnp.stack(
                    [jnp.stack([J[1, 1], -J[0, 1]]), jnp.stack([-J[1, 0], J[0, 0]])]
                )
                / det
            )
            return theta - inv @ (wen(theta, args) - theta)

        sol = optx.fixed_point(
            newton,
            optx.FixedPointIteration(rtol=rtol, atol=atol),
            theta0,
            args=(model, psd),
            max_steps=max_steps,
            throw=False,
        )
    else:
        sol = optx.fixed_point(
            update,
            optx.FixedPointIteration(rtol=rtol, atol=atol),
            theta0,
            args=(model, psd),
            max_steps=max_steps,
            throw=False,
        )
    theta = sol.value
    lin = (theta[0] / d.u_y, theta[1] / d.u_y)
    ok = (sol.result == optx.RESULTS.successful) & jnp.all(jnp.isfinite(theta))
    return lin, ok, sol.stats["num_steps"]


def _check(
    structure, design, psd, system: SystemLike, duration, peak_factor
) -> AbstractSystem:
    as_peak_factor(peak_factor)
    if not isinstance(psd, AbstractGroundSpectrum):
        raise ParameterError(
            f"psd must be a KanaiTajimi, CloughPenzien or WhiteNoise, got "
            f"{type(psd).__name__}."
        )
    if not isinstance(structure, Structure) or not isinstance(design, Design):
        raise ParameterError("structure and design must be a Structure and a Design.")
    c = concrete(duration)
    if c is not None and not (np.all(np.isfinite(c)) and np.all(c > 0)):
        raise ParameterError(
            f"duration = {float(np.ravel(c)[0])!r} s is out of range: it must be > 0 "
            "and finite."
        )
    system = as_system(system)
    if system.n_hysteretic:
        n = concrete(design.n)
        if n is not None and not np.all(n == 1):
            raise ParameterError(
                f"Design.n = {float(np.ravel(n)[0])!r} is out of range for the "
                "equivalent linearisation: only n = 1 (Wen's closed form) is "
                "implemented."
            )
    return system


def stochastic_response(
    structure: Structure,
    design: Design,
    psd: AbstractGroundSpectrum,
    system: SystemLike = "hmdi",
    *,
    duration: float | Array = 20.0,
    peak_factor: AbstractPeakFactor = _DAVENPORT,
    max_steps: int = 256,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    relaxation: float = 0.7,
    method: str = "newton",
) -> StochasticResponse:
    """The stationary random response to a ground spectrum (Lyapunov equation).

    For `"fixed"` and `"isolated"` (and the HMDI with psi = 1, where z does not act
    on the structure) the result is exact for the linear model. For `"hmdi"` the
    Bouc-Wen link is replaced by its statistically equivalent linear element
    (Gaussian closure, n = 1), whose coefficients are iterated to a fixed point
    (`optimistix.fixed_point`, starting from the initial-tangent system);
    gradients are by implicit differentiation of the fixed point. jit, vmap and
    grad work through it (the parameter checks are skipped under tracing).

    **Arguments:**

    - `structure`, `design`: the parameters (scalar fields; vmap for batches).
    - `psd`: a `KanaiTajimi`, `CloughPenzien` or `WhiteNoise`.
    - `system`: `"fixed"`, `"isolated"`, `"hmdi"` or an `AbstractSystem`.
    - `duration`: the duration T of the expected peaks (s).
    - `peak_factor`: `Davenport()` (default): E[max |x|] = p sigma,
      p = sqrt(2 ln N) + 0.5772 / sqrt(2 ln N), N = 2 nu0 T; or `Vanmarcke()`
      (first passage with the bandwidth delta; lambda_1 by `spectral_lambda1`).
    - `max_steps`, `rtol`, `atol`: the fixed-point iteration's limits (on
      theta = (u_y c_eq, u_y k_eq)).
    - `method`: `"newton"` (default: Newton steps theta - J^-1 (wen(theta) -
      theta) as an `optimistix.fixed_point`, where wen is Wen's closed form of the
      statistics of the system with theta and J the 2 x 2 Jacobian of wen - id by
      forward mode, solved explicitly; 3-8 steps) or `"iteration"`
      (`optimistix.fixed_point` of the relaxed iteration theta + relaxation
      (wen(theta) - theta); 15-35 steps). Both reach the same fixed point (to
      2e-11 in RMS over a 41 x 41 map) and differentiate implicitly
      (`ImplicitAdjoint`; Newton's J is held constant there, exact at the fixed
      point).
    - `relaxation`: the damping factor of `"iteration"`, in (0, 1].

    With psi = 0 the link has no elastic stiffness: Delta_h (and u_h) has no
    stationary variance (it drifts, as the hysteretic system does), and their RMS
    is inf; every other output is finite.

    **Returns:** a `StochasticResponse`.
    """
    system = _check(structure, design, psd, system, duration, peak_factor)
    model = Model(structure, design, system)
    if system.n_hysteretic:
        lin, ok, steps = _fixed_point(
            model, psd, max_steps, rtol, atol, relaxation, method
        )
    else:
        lin, ok, steps = None, jnp.asarray(True), jnp.asarray(0)
    A, B, rows, iz, b, P = _covariance(model, psd, lin)
    rms, rate, nu0, pf, peak, delta = {}, {}, {}, {}, {}, {}
    for k, row in rows.items():
        var = jnp.maximum(row @ P @ row, 0.0)
        rd = row @ A
        white = jnp.abs(row @ B) > 0
        var_d = jnp.maximum(rd @ P @ rd, 0.0)
        rms[k] = jnp.sqrt(var)
        rate[k] = jnp.where(white, jnp.inf, jnp.sqrt(var_d))
        nu0[k] = rate[k] / (2 * jnp.pi * jnp.maximum(rms[k], 1e-300))
        lam2 = rate[k] ** 2
        lam1 = jnp.nan * var
        if peak_factor.needs_lambda1:
            lam1 = spectral_lambda1(A, B, row, psd.S0)
            ratio = lam1**2 / jnp.maximum(var * lam2, 1e-300)
            delta[k] = jnp.where(
                jnp.isfinite(lam2), jnp.sqrt(jnp.clip(1 - ratio, 0.0, 1.0)), 1.0
            )
        pf[k] = peak_factor(var, lam1, lam2, duration)
        peak[k] = pf[k] * rms[k]
    if system.n_hysteretic:
        for k in ("u_h", "Delta_h"):  # a neutral drift mode without psi k_h
            drift = design.psi == 0
            rms[k], peak[k] = (jnp.where(drift, jnp.inf, v) for v in (rms[k], peak[k]))
    finite = jnp.all(jnp.isfinite(A))
    A_sg = jax.lax.stop_gradient(jnp.where(finite, A, -jnp.eye(A.shape[0])))
    lam = eig_inverse(A_sg)[0].real  # a flag: no derivative
    lam = jnp.where(finite, lam, jnp.nan)
    # stable, apart from the neutral drift mode of psi = 0
    stable = (
        jnp.max(jnp.where(jnp.abs(lam) <= 1e-11 * jnp.max(jnp.abs(lam)), -1.0, lam)) < 0
    )
    nan = jnp.nan * jnp.ones_like(P[0, 0])
    c_eq, k_eq = (nan, nan) if lin is None else lin
    names = (
        model.state_names if iz is not None else model.state_names[: 2 * model.n_dof]
    )
    names = names + tuple(f"xf{i}" for i in range(P.shape[0] - len(names)))
    return StochasticResponse(
        rms,
        rate,
        nu0,
        pf,
        peak,
        delta,
        jnp.asarray(duration, dtype=P.dtype),
        c_eq,
        k_eq,
        jnp.asarray(ok),
        jnp.asarray(steps),
        stable,
        P,
        names,
    )
