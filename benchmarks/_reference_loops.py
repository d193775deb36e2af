"""The alternatives to tunnel-jax that the benchmarks compare against.

Everything here is written from the paper, not from tunnel-jax: the calibration
(Eqs. 10, 17-21) and the equations of motion of the internally isolated tunnel with
the HMDI (Eq. 16, with Eqs. 3-4 for the Bouc-Wen link), in the dense form

    M q'' + C q' + K q + F_nl b = -r xdd_G + G,    q = (u1, v1, phi1, u2, u_h),

with F_nl = k_h u_y (1 - psi) z the hysteretic part of F_h (psi k_h and c_h are in
K and C) and b the direction of the link, Delta_h = b . q = u2 + phi1 l_y* - u_h.
tests/test_benchmarks.py checks these matrices against `tunnel_jax.Model.matrices`.

Two integrators use them:

- `scipy_peaks`: one `scipy.integrate.solve_ivp` solve per design point, the loop a
  Python user would write;
- `numba_peaks`: a numba-compiled fixed-step RK4 loop over the whole grid (`prange`
  over all cores, scratch allocated once per thread, running peaks), the way an
  expert would write it.

Parameters are plain floats or numpy arrays (one entry per grid point), SI units.
"""

from __future__ import annotations

import numpy as np


__all__ = [
    "PARAM_NAMES",
    "calibrate",
    "equilibrium",
    "eq16_matrices",
    "numba_peaks",
    "scipy_peaks",
]

#: Structure and design parameters the transcription needs (names of the paper).
PARAM_NAMES = (
    "m1",
    "J1",
    "l_x",
    "l_y",
    "l_z",
    "m2",
    "J2",
    "l_y_star",
    "m_c",
    "x_c",
    "y_c",
    "K",
    "zeta_s",
    "g",
    "T_is",
    "zeta_is",
    "T_h",
    "zeta_h",
    "eta_h",
    "eta_I",
    "psi",
    "A",
    "beta",
    "gamma",
    "n",
    "u_y",
)


def calibrate(p: dict) -> dict:
    """Device coefficients of Sect. 2.4 and 2.6 (Eqs. 10 and 17-21).

    **Arguments:** `p`, a dict with the entries of `PARAM_NAMES`.

    **Returns:** a dict with `k_s`, `c_s`, `k_is`, `c_is`, `M_h`, `M_I`, `k_h`, `c_h`.
    """
    k_s = p["K"] * p["l_z"]  # k_s = K l_z
    m_tot = p["m1"] + p["m2"] + p["m_c"]
    c_s = p["zeta_s"] * np.sqrt(2 * p["K"] * p["l_z"] * m_tot / p["l_y"])  # Eq. 10
    m_is = p["m2"] + p["m_c"]
    k_is = np.pi**2 * m_is / p["T_is"] ** 2  # Eq. 17
    c_is = np.pi * m_is / p["T_is"] * p["zeta_is"]
    M_h = p["eta_h"] * m_is  # Eq. 20
    M_I = p["eta_I"] * m_is  # Eq. 21
    M = M_h + M_I  # Eq. 18
    k_h = 4 * np.pi**2 * M / p["T_h"] ** 2  # Eq. 19
    c_h = 4 * np.pi * M / p["T_h"] * p["zeta_h"]
    return dict(
        k_s=k_s, c_s=c_s, k_is=k_is, c_is=c_is, M_h=M_h, M_I=M_I, k_h=k_h, c_h=c_h
    )


def eq16_matrices(p: dict) -> dict[str, np.ndarray]:
    """M, C, K, r, G and b of Eq. 16 (internally isolated tunnel with the HMDI).

    Rows and columns are (u1, v1, phi1, u2, u_h). Entries broadcast over the grid:
    the matrices have shape (..., 5, 5) and the vectors (..., 5).

    **Arguments:** `p`, a dict with the entries of `PARAM_NAMES`.

    **Returns:** a dict with `M`, `C`, `K`, `r`, `G`, `b`.
    """
    c = calibrate(p)
    shape = np.broadcast(*[np.asarray(p[k]) for k in PARAM_NAMES]).shape
    M = np.zeros(shape + (5, 5))
    C = np.zeros(shape + (5, 5))
    K = np.zeros(shape + (5, 5))
    r = np.zeros(shape + (5,))
    G = np.zeros(shape + (5,))
    b = np.zeros(shape + (5,))
    u1, v1, ph, u2, uh = range(5)
    m_t = p["m1"] + p["m2"] + p["m_c"]
    mcx, mcy = p["m_c"] * p["x_c"], p["m_c"] * p["y_c"]
    lx3ly3 = 2 / 3 * (p["l_x"] ** 3 + p["l_y"] ** 3)
    # Row u1: m1 u1'' + 4 k_is (u1 - u2) + 4 c_is (u1' - u2') + 2 k_s l_y u1
    #         + 2 c_s l_y u1' = -m1 xdd_G
    M[..., u1, u1] = p["m1"]
    K[..., u1, u1] = 4 * c["k_is"] + 2 * c["k_s"] * p["l_y"]
    K[..., u1, u2] = -4 * c["k_is"]
    C[..., u1, u1] = 4 * c["c_is"] + 2 * c["c_s"] * p["l_y"]
    C[..., u1, u2] = -4 * c["c_is"]
    r[..., u1] = p["m1"]
    # Row v1: m_t v1'' + m_c x_c phi1'' + 2 k_s l_x v1 + 2 c_s l_x v1' = -m_t g
    M[..., v1, v1] = m_t
    M[..., v1, ph] = mcx
    K[..., v1, v1] = 2 * c["k_s"] * p["l_x"]
    C[..., v1, v1] = 2 * c["c_s"] * p["l_x"]
    G[..., v1] = -m_t * p["g"]
    # Row phi1: [J1 + J2 + m_c (x_c^2 + y_c^2)] phi1'' + m_c (x_c v1'' - y_c u2'')
    #           + 2/3 k_s (l_x^3 + l_y^3) phi1 + 2/3 c_s (...) phi1' + F_h l_y*
    #           = m_c y_c xdd_G - m_c x_c g
    M[..., ph, ph] = p["J1"] + p["J2"] + p["m_c"] * (p["x_c"] ** 2 + p["y_c"] ** 2)
    M[..., ph, v1] = mcx
    M[..., ph, u2] = -mcy
    K[..., ph, ph] = lx3ly3 * c["k_s"]
    C[..., ph, ph] = lx3ly3 * c["c_s"]
    r[..., ph] = -mcy
    G[..., ph] = -mcx * p["g"]
    # Row u2: (m2 + m_c) u2'' - m_c y_c phi1'' + 4 k_is (u2 - u1) + 4 c_is (u2' - u1')
    #         + F_h = -(m_c + m2) xdd_G
    M[..., u2, u2] = p["m2"] + p["m_c"]
    M[..., u2, ph] = -mcy
    K[..., u2, u2] = 4 * c["k_is"]
    K[..., u2, u1] = -4 * c["k_is"]
    C[..., u2, u2] = 4 * c["c_is"]
    C[..., u2, u1] = -4 * c["c_is"]
    r[..., u2] = p["m2"] + p["m_c"]
    # Row u_h: (M_h + M_I) u_h'' - F_h = -M_h xdd_G (the inerter is grounded)
    M[..., uh, uh] = c["M_h"] + c["M_I"]
    r[..., uh] = c["M_h"]
    # F_h = psi k_h Delta_h + c_h Delta_h' + k_h u_y (1 - psi) z (Eq. 3) enters rows
    # phi1 (times l_y*), u2 (+1) and u_h (-1): the direction b, with Delta_h = b . q.
    b[..., ph], b[..., u2], b[..., uh] = p["l_y_star"], 1.0, -1.0
    bb = b[..., :, None] * b[..., None, :]
    K = K + (p["psi"] * c["k_h"])[..., None, None] * bb
    C = C + np.asarray(c["c_h"])[..., None, None] * bb
    return dict(M=M, C=C, K=K, r=r, G=G, b=b)


def equilibrium(p: dict) -> np.ndarray:
    """Static equilibrium under gravity, displacements (..., 5), at rest and z = 0.

    The link is unstretched (Delta_h = 0, so F_h = 0): the first four rows give
    K0 q = G with K0 the structure's stiffness, and u_h = u2 + phi1 l_y*.
    """
    mats = eq16_matrices(p)
    bb = mats["b"][..., :, None] * mats["b"][..., None, :]
    K0 = mats["K"] - np.asarray(p["psi"] * calibrate(p)["k_h"])[..., None, None] * bb
    q4 = np.linalg.solve(K0[..., :4, :4], mats["G"][..., :4, None])[..., 0]
    u_h = q4[..., 3] + q4[..., 2] * p["l_y_star"]
    return np.concatenate([q4, u_h[..., None]], axis=-1)


def _first_order(p: dict) -> dict[str, np.ndarray]:
    """The constant arrays of the first-order form y' = (q', q'', z').

    q'' = -Minv C q' - Minv K q - F_nl Minv b - Minv r xdd_G + Minv G.
    """
    mats = eq16_matrices(p)
    Minv = np.linalg.inv(mats["M"])
    mv = lambda v: np.einsum("...ij,...j->...i", Minv, v)
    c = calibrate(p)
    bw = np.stack(
        np.broadcast_arrays(
            1 / np.asarray(p["u_y"]), p["A"], p["beta"], p["gamma"], p["n"]
        ),
        axis=-1,
    )
    return dict(
        MC=Minv @ mats["C"],
        MK=Minv @ mats["K"],
        Mb=mv(mats["b"]),
        Mr=mv(mats["r"]),
        MG=mv(mats["G"]),
        b=mats["b"],
        k_z=np.asarray(c["k_h"] * p["u_y"] * (1 - p["psi"]), dtype=float),
        bw=bw,
        q0=equilibrium(p),
    )


# -------------------------------------------------------------------- scipy loop
def scipy_peaks(
    p: dict,
    accel: np.ndarray,
    dt: float,
    *,
    method: str = "DOP853",
    rtol: float = 1e-7,
    atol: float = 1e-10,
) -> tuple[float, float, int]:
    """Peaks of one design point by `scipy.integrate.solve_ivp`.

    The ground acceleration is linearly interpolated between samples (`np.interp`),
    the peaks are taken at the samples.

    **Arguments:** `p` (scalar entries of `PARAM_NAMES`), the record `accel` (m/s^2)
    and its `dt` (s); the solver `method`, `rtol` and `atol`.

    **Returns:** `(max |a_c| (m/s^2), max |u2| (m), number of RHS evaluations)`.
    """
    from scipy.integrate import solve_ivp

    f = _first_order(p)
    MC, MK, Mb, Mr, MG, b = f["MC"], f["MK"], f["Mb"], f["Mr"], f["MG"], f["b"]
    k_z = float(f["k_z"])
    uy_inv, A, beta, gamma, n = (float(v) for v in f["bw"])
    times = np.arange(accel.shape[0]) * dt

    def rhs(t, y):
        q, qd, z = y[:5], y[5:10], y[10]
        ag = np.interp(t, times, accel)
        qdd = -MC @ qd - MK @ q - (k_z * z) * Mb - ag * Mr + MG
        dd = b @ qd
        dz = dd * uy_inv * (A - abs(z) ** n * (beta + gamma * np.sign(dd * z)))
        return np.concatenate([qd, qdd, [dz]])

    y0 = np.concatenate([f["q0"], np.zeros(6)])
    sol = solve_ivp(
        rhs, (0.0, times[-1]), y0, method=method, t_eval=times, rtol=rtol, atol=atol
    )
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    ys = sol.y
    qdd = (
        -MC @ ys[5:10] - MK @ ys[:5] - np.outer(Mb, k_z * ys[10]) - np.outer(Mr, accel)
    )
    qdd = qdd + MG[:, None]
    a_c = qdd[3] - qdd[2] * p["y_c"] + accel  # u2'' - phi1'' y_c + xdd_G
    return float(np.max(np.abs(a_c))), float(np.max(np.abs(ys[3]))), int(sol.nfev)


# -------------------------------------------------------------------- numba loop
# The kernel works on scalars (the state is a tuple of 11 floats, kept in registers)
# and on the nonzero entries of Eq. 16 only: the structure's K0 and C0 (the matrices
# without the link), the block-diagonal inverse mass matrix (u1 | v1, phi1, u2 | u_h)
# and the link as one force F_h along b. `numba_prepare` checks that the matrices
# have exactly this sparsity, so nothing of Eq. 16 is dropped.
_U1, _V1, _PH, _U2, _UH = range(5)
_K0_PATTERN = ((_U1, _U1), (_U1, _U2), (_V1, _V1), (_PH, _PH), (_U2, _U1), (_U2, _U2))
_COEFFS = (
    "k11",
    "k14",
    "k22",
    "k33",
    "k41",
    "k44",  # K0 entries (1-based DOF indices)
    "c11",
    "c14",
    "c22",
    "c33",
    "c41",
    "c44",  # C0 entries
    "m1_inv",
    "B22",
    "B23",
    "B24",
    "B32",
    "B33",
    "B34",
    "B42",
    "B43",
    "B44",  # Minv
    "mh_inv",
    "r1",
    "r2",
    "r3",
    "r4",
    "r5",
    "G2",
    "G3",  # loads
    "l_b",
    "k_d",
    "c_h",
    "k_z",  # b = (0, 0, l_b, 1, -1); F_h = k_d D + c_h D' + k_z z
    "uy_inv",
    "A",
    "beta",
    "gamma",
    "n",
    "y_c",
)


def numba_prepare(p: dict) -> np.ndarray:
    """The kernel's per-point coefficients for a grid (entries of `p` broadcast).

    **Returns:** an array (n_points, len(_COEFFS)) and the initial displacements
    (n_points, 5), as a tuple.
    """
    mats = eq16_matrices(p)
    c = calibrate(p)
    shape = mats["M"].shape[:-2]
    b = mats["b"]
    bb = b[..., :, None] * b[..., None, :]
    k_d = np.broadcast_to(p["psi"] * c["k_h"], shape)
    c_h = np.broadcast_to(c["c_h"], shape)
    K0 = mats["K"] - k_d[..., None, None] * bb
    C0 = mats["C"] - c_h[..., None, None] * bb
    Minv = np.linalg.inv(mats["M"])
    pattern = np.zeros((5, 5), bool)
    pattern[tuple(zip(*_K0_PATTERN, strict=True))] = True
    block = np.zeros((5, 5), bool)
    block[_U1, _U1] = block[_UH, _UH] = True
    block[1:4, 1:4] = True
    scale = lambda A: np.abs(A).max(axis=(-2, -1), keepdims=True)
    for name, A, mask in (
        ("K0", K0, pattern),
        ("C0", C0, pattern),
        ("Minv", Minv, block),
    ):
        if np.any(np.abs(A[..., ~mask]) > 1e-12 * scale(A)[..., 0]):
            raise ValueError(f"{name} has entries outside the kernel's sparsity.")
    if (
        np.any(b[..., [_U1, _V1]] != 0)
        or np.any(b[..., _U2] != 1)
        or np.any(b[..., _UH] != -1)
    ):
        raise ValueError("b is not (0, 0, l_y*, 1, -1).")
    if np.any(mats["G"][..., [_U1, _U2, _UH]] != 0):
        raise ValueError("gravity loads outside v1 and phi1.")
    cols = dict(
        k11=K0[..., 0, 0],
        k14=K0[..., 0, 3],
        k22=K0[..., 1, 1],
        k33=K0[..., 2, 2],
        k41=K0[..., 3, 0],
        k44=K0[..., 3, 3],
        c11=C0[..., 0, 0],
        c14=C0[..., 0, 3],
        c22=C0[..., 1, 1],
        c33=C0[..., 2, 2],
        c41=C0[..., 3, 0],
        c44=C0[..., 3, 3],
        m1_inv=Minv[..., 0, 0],
        mh_inv=Minv[..., 4, 4],
        r1=mats["r"][..., 0],
        r2=mats["r"][..., 1],
        r3=mats["r"][..., 2],
        r4=mats["r"][..., 3],
        r5=mats["r"][..., 4],
        G2=mats["G"][..., 1],
        G3=mats["G"][..., 2],
        l_b=b[..., _PH],
        k_d=k_d,
        c_h=c_h,
        k_z=c["k_h"] * p["u_y"] * (1 - p["psi"]),
        uy_inv=1 / np.asarray(p["u_y"]),
        A=p["A"],
        beta=p["beta"],
        gamma=p["gamma"],
        n=p["n"],
        y_c=p["y_c"],
    )
    for i in range(3):
        for j in range(3):
            cols[f"B{i + 2}{j + 2}"] = Minv[..., 1 + i, 1 + j]
    table = np.stack([np.broadcast_to(cols[k], shape) for k in _COEFFS], axis=-1)
    q0 = np.broadcast_to(equilibrium(p), shape + (5,))
    n = int(np.prod(shape))
    return (
        np.ascontiguousarray(table.reshape(n, len(_COEFFS))),
        np.ascontiguousarray(q0.reshape(n, 5)),
    )


def _numba_kernel():
    """Compile (once) and return the numba grid kernel."""
    global _KERNEL
    if _KERNEL is not None:
        return _KERNEL
    import numba

    jit = numba.njit(inline="always", fastmath=True)

    @jit
    def rhs(x, ag, P):
        # (q', q'', z') at x = (q, q', z); P: one design point's coefficients.
        u1, v1, ph, u2, uh, du1, dv1, dph, du2, duh, z = x
        delta = P[30] * ph + u2 - uh  # Delta_h = b . q
        ddelta = P[30] * dph + du2 - duh
        F_h = P[31] * delta + P[32] * ddelta + P[33] * z  # Eq. 3
        f1 = -(P[0] * u1 + P[1] * u2 + P[6] * du1 + P[7] * du2) - P[23] * ag
        f2 = -(P[2] * v1 + P[8] * dv1) - P[24] * ag + P[28]
        f3 = -(P[3] * ph + P[9] * dph) - P[25] * ag + P[29] - P[30] * F_h
        f4 = -(P[4] * u1 + P[5] * u2 + P[10] * du1 + P[11] * du2) - P[26] * ag - F_h
        f5 = F_h - P[27] * ag
        a1 = P[12] * f1
        a2 = P[13] * f2 + P[14] * f3 + P[15] * f4
        a3 = P[16] * f2 + P[17] * f3 + P[18] * f4
        a4 = P[19] * f2 + P[20] * f3 + P[21] * f4
        a5 = P[22] * f5
        az = abs(z)
        azn = az if P[38] == 1.0 else az ** P[38]
        s = ddelta * z
        sgn = 1.0 if s > 0 else (-1.0 if s < 0 else 0.0)
        dz = ddelta * P[34] * (P[35] - azn * (P[36] + P[37] * sgn))  # Eq. 4
        return (du1, dv1, dph, du2, duh, a1, a2, a3, a4, a5, dz)

    @jit
    def axpy(x, c, k):
        return (
            x[0] + c * k[0],
            x[1] + c * k[1],
            x[2] + c * k[2],
            x[3] + c * k[3],
            x[4] + c * k[4],
            x[5] + c * k[5],
            x[6] + c * k[6],
            x[7] + c * k[7],
            x[8] + c * k[8],
            x[9] + c * k[9],
            x[10] + c * k[10],
        )

    @jit
    def rk4_sum(x, h, k1, k2, k3, k4):
        w = h / 6
        return (
            x[0] + w * (k1[0] + 2 * (k2[0] + k3[0]) + k4[0]),
            x[1] + w * (k1[1] + 2 * (k2[1] + k3[1]) + k4[1]),
            x[2] + w * (k1[2] + 2 * (k2[2] + k3[2]) + k4[2]),
            x[3] + w * (k1[3] + 2 * (k2[3] + k3[3]) + k4[3]),
            x[4] + w * (k1[4] + 2 * (k2[4] + k3[4]) + k4[4]),
            x[5] + w * (k1[5] + 2 * (k2[5] + k3[5]) + k4[5]),
            x[6] + w * (k1[6] + 2 * (k2[6] + k3[6]) + k4[6]),
            x[7] + w * (k1[7] + 2 * (k2[7] + k3[7]) + k4[7]),
            x[8] + w * (k1[8] + 2 * (k2[8] + k3[8]) + k4[8]),
            x[9] + w * (k1[9] + 2 * (k2[9] + k3[9]) + k4[9]),
            x[10] + w * (k1[10] + 2 * (k2[10] + k3[10]) + k4[10]),
        )

    @numba.njit(parallel=True, fastmath=True)
    def kernel(accel, h, table, q0, out):
        for p in numba.prange(table.shape[0]):
            P = table[p]
            x = (
                q0[p, 0],
                q0[p, 1],
                q0[p, 2],
                q0[p, 3],
                q0[p, 4],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            )
            a_max = 0.0
            u_max = 0.0
            for i in range(accel.shape[0] - 1):
                a0, a1 = accel[i], accel[i + 1]
                am = 0.5 * (a0 + a1)
                k1 = rhs(x, a0, P)
                # k1 is the derivative at sample i: a_c there costs nothing.
                a_max = max(a_max, abs(k1[8] - k1[7] * P[39] + a0))
                u_max = max(u_max, abs(x[3]))
                k2 = rhs(axpy(x, 0.5 * h, k1), am, P)
                k3 = rhs(axpy(x, 0.5 * h, k2), am, P)
                k4 = rhs(axpy(x, h, k3), a1, P)
                x = rk4_sum(x, h, k1, k2, k3, k4)
            a_n = accel[accel.shape[0] - 1]
            k1 = rhs(x, a_n, P)
            out[p, 0] = max(a_max, abs(k1[8] - k1[7] * P[39] + a_n))
            out[p, 1] = max(u_max, abs(x[3]))

    _KERNEL = kernel
    return kernel


_KERNEL = None


def numba_peaks(prepared: tuple, accel: np.ndarray, dt: float) -> np.ndarray:
    """Peaks over a grid by the numba RK4 kernel at h = dt.

    **Arguments:** `prepared` from `numba_prepare`, the record `accel` (m/s^2) and
    its `dt` (s).

    **Returns:** an array (n_points, 2) of max |a_c| (m/s^2) and max |u2| (m).
    """
    table, q0 = prepared
    out = np.empty((table.shape[0], 2))
    accel = np.ascontiguousarray(accel, dtype=np.float64)
    _numba_kernel()(accel, float(dt), table, q0, out)
    return out
