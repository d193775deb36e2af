"""M, C, K, r and G from the Lagrangian of Sect. 2, written here from the paper.

The energies are built from the geometry of Sect. 2 (Eq. 1 kinematics, Eq. 11 kinetic
energy, Eq. 12 gravity, the two Winkler sides of Fig. 3 / Sect. 2.4 integrated by
quadrature, the four isolators of Sect. 2.2 and the HMDI link of Eq. 3), not from
`Model.matrices()`. Only the calibrated coefficients come from `tj.calibrate` (they
are checked against Tables 1-2 elsewhere). JAX differentiates them:

    M = d2T/dqd2,  r = d2T/(dqd dxd_G),  K = d2V/dq2,  C = d2D/dqd2,  G = -dV_g/dq.

These are compared with `Model.matrices()` and with the linearisation of the vector
field `Model.prepare().rates` at the static equilibrium.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


DOFS = {
    "fixed": ("u1", "v1", "phi1"),
    "isolated": ("u1", "v1", "phi1", "u2"),
    "hmdi": ("u1", "v1", "phi1", "u2", "u_h"),
}

# Gauss-Legendre rule on [-1, 1]; exact for the quadratic integrands of the soil.
_XG, _WG = np.polynomial.legendre.leggauss(4)


def _side_integral(f, half_length):
    """int_{-L}^{L} f(s) ds by Gauss-Legendre quadrature."""
    return sum(
        w * half_length * f(half_length * x) for x, w in zip(_XG, _WG, strict=True)
    )


def _named(system, v):
    return dict(zip(DOFS[system], v, strict=True))


def _delta_h(s, q):
    """Delta_h = (u2 + phi1 l_y*) - u_h (Sect. 2.3.1)."""
    return q["u2"] + q["phi1"] * s.l_y_star - q["u_h"]


def kinetic(s, c, system, qd, xd_G):
    """Eq. 11 with the absolute mass-centre velocities of Eq. 1."""
    q = _named(system, qd)
    du1, dv1, dp = q["u1"], q["v1"], q["phi1"]
    # Content: on the frame (isolated systems) or on the tunnel (App. B).
    du_carrier = du1 if system == "fixed" else q["u2"]
    T = 0.5 * s.m1 * ((du1 + xd_G) ** 2 + dv1**2) + 0.5 * s.J1 * dp**2
    T += 0.5 * s.m_c * ((du_carrier - dp * s.y_c + xd_G) ** 2 + (dv1 + dp * s.x_c) ** 2)
    if system != "fixed":
        T += 0.5 * s.m2 * ((q["u2"] + xd_G) ** 2 + dv1**2) + 0.5 * s.J2 * dp**2
    if system == "hmdi":
        # The point mass moves with u_h + x_G; the grounded inerter sees u_h only.
        T += 0.5 * c.M_h * (q["u_h"] + xd_G) ** 2 + 0.5 * c.M_I * q["u_h"] ** 2
    return T


def gravity_potential(s, system, qv):
    """Eq. 12: (m1 v_m1 + m2 v_m2 + m_c v_mc) g with v_m2 = v1, v_mc = v1 + phi1 x_c."""
    q = _named(system, qv)
    v1, p = q["v1"], q["phi1"]
    m_v = s.m1 if system == "fixed" else s.m1 + s.m2
    return (m_v * v1 + s.m_c * (v1 + p * s.x_c)) * s.g


def _soil(s, k, q):
    """Winkler soil on x = l_x (Delta_sx = phi1 y - u1) and y = -l_y
    (Delta_sy = v1 + phi1 x), Eq. 9 with k = k_s (energy) or c_s (dissipation)."""
    u1, v1, p = q["u1"], q["v1"], q["phi1"]
    vx = _side_integral(lambda y: 0.5 * k * (p * y - u1) ** 2, s.l_y)
    vy = _side_integral(lambda x: 0.5 * k * (v1 + p * x) ** 2, s.l_x)
    return vx + vy


def _isolators(k, q):
    """Two devices on each side: Delta^+ = u1 - u2 (right), Delta^- = u2 - u1 (left)."""
    d_plus, d_minus = q["u1"] - q["u2"], q["u2"] - q["u1"]
    return 2 * 0.5 * k * d_plus**2 + 2 * 0.5 * k * d_minus**2


def elastic_potential(s, c, d, system, qv):
    """Soil + isolators + the linear part psi k_h of the HMDI link (no gravity)."""
    q = _named(system, qv)
    V = _soil(s, c.k_s, q)
    if system != "fixed":
        V += _isolators(c.k_is, q)
    if system == "hmdi":
        V += 0.5 * d.psi * c.k_h * _delta_h(s, q) ** 2
    return V


def dissipation(s, c, system, qd):
    """Rayleigh function: soil dampers, isolator dampers and c_h."""
    q = _named(system, qd)
    D = _soil(s, c.c_s, q)
    if system != "fixed":
        D += _isolators(c.c_is, q)
    if system == "hmdi":
        D += 0.5 * c.c_h * _delta_h(s, q) ** 2
    return D


def lagrangian_matrices(s, d, system):
    """M, C, K, r, G, b from the energies above, by JAX differentiation."""
    c = tj.calibrate(s, d)
    n = len(DOFS[system])
    zero = jnp.zeros(n)
    M = jax.hessian(lambda v: kinetic(s, c, system, v, 0.0))(zero)
    # d/dt dT/dqd = M qdd + r xdd_G: the ground load on the left is r xdd_G.
    r = jax.jacfwd(jax.grad(lambda v, x: kinetic(s, c, system, v, x)), argnums=1)(
        zero, 0.0
    )
    K = jax.hessian(lambda v: elastic_potential(s, c, d, system, v))(zero)
    C = jax.hessian(lambda v: dissipation(s, c, system, v))(zero)
    G = -jax.grad(lambda v: gravity_potential(s, system, v))(zero)
    if system == "hmdi":
        b = jax.grad(lambda v: _delta_h(s, _named(system, v)))(zero)
    else:
        b = zero
    return {"M": M, "C": C, "K": K, "r": r, "G": G, "b": b}


CASES = {
    "fixed-c1": ("fixed", "c1", tj.Design()),
    "fixed-c2": ("fixed", "c2", tj.Design()),
    "isolated-c1": ("isolated", "c1", tj.Design()),
    "isolated-c2-Tis3": ("isolated", "c2", tj.Design(T_is=3.0, zeta_is=0.05)),
    "hmdi-tmd": ("hmdi", "c1", tj.Design.tmd_benchmark()),
    "hmdi-default": ("hmdi", "c2", tj.Design()),
    "hmdi-psi-etaI": (
        "hmdi",
        "c2",
        tj.Design(psi=0.35, eta_I=0.3, zeta_h=0.07, T_h=1.4, u_y=0.12, A=1.3),
    ),
}


def assert_entries_close(actual, expected, rtol, what=""):
    """|a - e| <= rtol |e| + 1e-14 max|e| entry by entry: each entry on its own
    scale, so the isolator terms (~1e4) are checked beside the soil terms (~1e9).
    The floor absorbs the quadrature's round-off in the zero entries."""
    a, e = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    tol = rtol * np.abs(e) + 1e-14 * np.abs(e).max()
    bad = np.abs(a - e) > tol
    if bad.any():
        i = tuple(np.argwhere(bad)[0])
        rel = abs(a[i] - e[i]) / max(abs(e[i]), 1e-300)
        raise AssertionError(
            f"{what}: entry {i} is {a[i]!r}, expected {e[i]!r} (rel. diff {rel:.3e})"
            f"\nactual\n{a}\nexpected\n{e}"
        )


@pytest.mark.parametrize("case", CASES)
def test_matrices_from_lagrangian(case):
    system, content, d = CASES[case]
    s = tj.Structure.content(content)
    mine = lagrangian_matrices(s, d, system)
    theirs = tj.Model(s, d, system).matrices()
    assert set(theirs) == set(mine)
    for key in mine:
        assert np.shape(theirs[key]) == np.shape(mine[key]), key
        assert_entries_close(theirs[key], mine[key], 1e-12, key)


def _state_jacobians(dyn, y0, ag=0.0):
    def f(yv, a):
        dy, _ = dyn.rates(tuple(yv[i] for i in range(yv.shape[0])), a)
        return jnp.stack([jnp.asarray(v) for v in dy])

    yv = jnp.stack([jnp.asarray(v, dtype=float) for v in y0])
    J = jax.jacfwd(f, argnums=0)(yv, ag)
    g = jax.jacfwd(f, argnums=1)(yv, jnp.asarray(ag, dtype=float))
    return np.asarray(J), np.asarray(g), np.asarray(f(yv, ag))


def expected_linearisation(s, d, system):
    """[[0, I, 0], [-M^-1 K, -M^-1 C, -M^-1 b k_h u_y (1 - psi)], [0, A b^T/u_y, 0]]
    and the ground column [0, -M^-1 r, 0], from the Lagrangian matrices."""
    m = {k: np.asarray(v) for k, v in lagrangian_matrices(s, d, system).items()}
    n = m["M"].shape[0]
    Minv = np.linalg.inv(m["M"])
    nz = 1 if system == "hmdi" else 0
    J = np.zeros((2 * n + nz, 2 * n + nz))
    J[:n, n : 2 * n] = np.eye(n)
    J[n : 2 * n, :n] = -Minv @ m["K"]
    J[n : 2 * n, n : 2 * n] = -Minv @ m["C"]
    g = np.zeros(2 * n + nz)
    g[n : 2 * n] = -Minv @ m["r"]
    if system == "hmdi":
        c = tj.calibrate(s, d)
        u_y = float(d.u_y)
        f_z = float(c.k_h) * u_y * (1 - float(d.psi))  # F_nl = f_z z
        J[n : 2 * n, -1] = -Minv @ m["b"] * f_z
        # dz/dt = (dDelta_h/dt / u_y) [A - |z| (...)]: at z = 0, dDelta_h/dt = 0
        J[-1, n : 2 * n] = float(d.A) / u_y * m["b"]
    return J, g, m


@pytest.mark.parametrize("case", CASES)
def test_vector_field_linearisation(case):
    system, content, d = CASES[case]
    s = tj.Structure.content(content)
    model = tj.Model(s, d, system)
    y0 = model.equilibrium()
    J, g, f0 = _state_jacobians(model.prepare(), y0)
    J_ref, g_ref, m = expected_linearisation(s, d, system)
    assert J.shape == J_ref.shape
    # The equilibrium is K q = G from the Lagrangian, at rest, z = 0, with
    # Delta_h = b.q = 0 (with psi = 0 and z = 0 the link carries no force, so K
    # alone leaves u_h free; NOTES.md fixes it by Delta_h = 0).
    n = m["M"].shape[0]
    A_eq = np.vstack([m["K"], m["b"][None, :] * np.abs(m["K"]).max()])
    q_eq = np.linalg.lstsq(A_eq, np.append(m["G"], 0.0), rcond=None)[0]
    np.testing.assert_allclose(
        np.asarray(y0[:n], dtype=float), q_eq, rtol=1e-12, atol=1e-15
    )
    assert np.abs(np.asarray(y0[n:], dtype=float)).max() == 0.0
    # ... and the vector field vanishes there.
    assert np.abs(f0).max() < 1e-12
    assert_entries_close(J, J_ref, 1e-10, "d rates / d y")
    assert_entries_close(g, g_ref, 1e-10, "d rates / d xdd_G")


@pytest.mark.parametrize("case", CASES)
def test_vector_field_at_random_states(case):
    """Away from equilibrium, with z != 0: M q'' from `rates` equals the generalised
    forces of the energies, -dV/dq - dD/dqd + G - r xdd_G - F_nl dDelta_h/dq with
    F_nl = k_h u_y (1 - psi) z (Eq. 3), and dz/dt is Eq. 4 written here."""
    system, content, d = CASES[case]
    s = tj.Structure.content(content)
    model = tj.Model(s, d, system)
    dyn = model.prepare()
    c = tj.calibrate(s, d)
    m = lagrangian_matrices(s, d, system)
    n = len(DOFS[system])
    grad_V = jax.grad(lambda v: elastic_potential(s, c, d, system, v))
    grad_D = jax.grad(lambda v: dissipation(s, c, system, v))
    rng = np.random.default_rng(7)
    for _ in range(4):
        y = (
            rng.normal(size=model.n_state)
            * np.r_[np.full(2 * n, 1e-2), [0.8]][: model.n_state]
        )
        ag = float(rng.normal() * 3.0)
        dy, qdd = dyn.rates(tuple(jnp.asarray(v) for v in y), ag)
        q, qd = jnp.asarray(y[:n]), jnp.asarray(y[n : 2 * n])
        Q = -grad_V(q) - grad_D(qd) + m["G"] - m["r"] * ag
        if system == "hmdi":
            z = y[-1]
            Q = Q - c.k_h * d.u_y * (1 - d.psi) * z * m["b"]
            dd = float(m["b"] @ y[n : 2 * n])
            dz = (
                dd
                / d.u_y
                * (d.A - abs(z) ** d.n * (d.beta + d.gamma * np.sign(dd * z)))
            )
            np.testing.assert_allclose(float(dy[-1]), float(dz), rtol=1e-12)
        lhs = np.asarray(m["M"] @ jnp.stack(qdd))
        assert_entries_close(lhs, np.asarray(Q), 1e-9, "M q''")
        np.testing.assert_array_equal(np.asarray(dy[:n]), y[n : 2 * n])
