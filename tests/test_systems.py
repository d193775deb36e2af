"""The equations of motion against independent derivations: the Lagrangian
(Eq. 11 with Eq. 1, differentiated by JAX), exact transfer functions of the linear
cases, and the energy balance of a hysteretic run."""

import typing

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


S1 = tj.Structure.content("c1")
S2 = tj.Structure.content("c2")


def kinetic(s, c, system, qd):
    """Eq. 11 with the mass-centre velocities of Eq. 1 (relative part, xdot_G = 0)."""
    if system == "fixed":
        du1, dv1, dp = qd
        return 0.5 * (
            s.m1 * (du1**2 + dv1**2)
            + s.J1 * dp**2
            + s.m_c * ((du1 - dp * s.y_c) ** 2 + (dv1 + dp * s.x_c) ** 2)
        )
    du1, dv1, dp, du2 = qd[:4]
    T = 0.5 * (
        s.m1 * (du1**2 + dv1**2)
        + s.J1 * dp**2
        + s.m2 * (du2**2 + dv1**2)
        + s.J2 * dp**2
        + s.m_c * ((du2 - dp * s.y_c) ** 2 + (dv1 + dp * s.x_c) ** 2)
    )
    if system == "hmdi":
        T = T + 0.5 * (c.M_h + c.M_I) * qd[4] ** 2
    return T


def test_system_name_literal_matches_alias_table():
    """`SystemName` (the `Literal` in `SystemLike`) names exactly the systems that
    `as_system` knows, in the order of `SYSTEMS`."""
    from tunnel_jax.systems import SystemName, _model

    assert typing.get_args(SystemName) == tj.SYSTEMS == tuple(_model._ALIASES)
    for name in tj.SYSTEMS:
        assert tj.as_system(name).name == name


@pytest.mark.parametrize("system", tj.SYSTEMS)
@pytest.mark.parametrize("s", [S1, S2], ids=["c1", "c2"])
def test_mass_matrix_is_hessian_of_kinetic_energy(system, s):
    d = tj.Design(eta_I=0.3)
    model = tj.Model(s, d, system)
    c = model.coefficients()
    M = model.matrices()["M"]
    H = jax.hessian(lambda v: kinetic(s, c, system, v))(jnp.zeros(model.n_dof))
    np.testing.assert_allclose(M, H, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("system", tj.SYSTEMS)
def test_vector_field_matches_dense_equations(system):
    """M q'' = -C q' - K q - F_nl b - r xdd_G + G for random states."""
    d = tj.Design(psi=0.3, zeta_h=0.05, eta_I=0.2)
    model = tj.Model(S2, d, system)
    mats = model.matrices()
    dyn = model.prepare()
    c = model.coefficients()
    rng = np.random.default_rng(0)
    for _ in range(5):
        y = tuple(jnp.asarray(v) for v in rng.normal(size=model.n_state) * 1e-2)
        ag = 1.7
        _, qdd = dyn.rates(y, ag)
        q = jnp.stack(y[: model.n_dof])
        qd = jnp.stack(y[model.n_dof : 2 * model.n_dof])
        f_nl = (1 - d.psi) * c.k_h * d.u_y * y[-1] if system == "hmdi" else 0.0
        rhs = -mats["C"] @ qd - mats["K"] @ q - f_nl * mats["b"] - mats["r"] * ag
        rhs = rhs + mats["G"]
        np.testing.assert_allclose(
            mats["M"] @ jnp.stack(qdd), rhs, rtol=1e-9, atol=1e-6
        )


@pytest.mark.parametrize("system", tj.SYSTEMS)
def test_equilibrium_is_at_rest(system):
    """Test 5: no ground motion -> the state stays at the static equilibrium."""
    model = tj.Model(S2, tj.Design(), system)
    y0 = model.equilibrium()
    dy, _ = model.prepare().rates(y0, 0.0)
    assert max(abs(float(v)) for v in dy) < 1e-12
    assert float(y0[1]) < 0  # gravity pushes the tunnel down (v1 < 0)
    quiet = tj.Record(jnp.zeros(501), 0.01, name="quiet")
    th = tj.simulate(S2, tj.Design(), quiet, system)
    for k, v in th.state.items():
        i = model.state_names.index(k)
        np.testing.assert_allclose(
            v, float(y0[i]), rtol=0, atol=1e-14 + 1e-9 * abs(float(y0[i]))
        )
    assert float(th.peaks.a_c_max) < 1e-10


def exact_amplitudes(model, Omega, a):
    """Steady-state amplitudes from (K - Omega^2 M + i Omega C)^-1 (-r a)."""
    m = {k: np.asarray(v) for k, v in model.matrices().items()}
    H = np.linalg.solve(m["K"] - Omega**2 * m["M"] + 1j * Omega * m["C"], -m["r"] * a)
    yc = float(model.structure.y_c)
    if model.system.name == "fixed":
        a_c = -(Omega**2) * (H[0] - yc * H[2]) + a
        return abs(a_c), None
    a_c = -(Omega**2) * (H[3] - yc * H[2]) + a
    return abs(a_c), abs(H[3])


LINEAR = {
    "fixed": ("fixed", tj.Design()),
    "isolated": ("isolated", tj.Design()),
    "tmd": ("hmdi", tj.Design.tmd_benchmark()),
    "tmdi": ("hmdi", tj.Design.tmd_benchmark().replace(eta_I=0.2, T_h=1.6)),
}


@pytest.mark.parametrize("case", LINEAR)
@pytest.mark.parametrize("Omega", [1.2, 3.1, 6.0])
def test_linear_transfer_function(case, Omega):
    """Test 2: steady-state a_c and u2 amplitudes vs the exact transfer function."""
    system, d = LINEAR[case]
    s = S2 if case == "tmdi" else S1
    model = tj.Model(s, d, system)
    a = 0.981
    pk = tj.steady_state(s, d, tj.Harmonic(Omega, a), system)
    ac, u2 = exact_amplitudes(model, Omega, a)
    assert abs(float(pk.a_c_max) - ac) / ac < 1e-3
    if u2 is not None:
        assert abs(float(pk.u2_max) - u2) / u2 < 1e-3


@pytest.mark.parametrize("system", ["isolated", "hmdi"])
def test_energy_balance_under_record(system, kobe):
    """Test 3: work of the ground acceleration = kinetic + elastic + dissipated."""
    rec = kobe.window(12.0)
    d = tj.Design(T_h=1.5, beta=-0.5, eta_I=0.2, u_y=0.05)
    model = tj.Model(S2, d, system)
    eb = tj.energy_balance(model, rec, rec.times, jump_ts=rec.times[1:-1])
    E_in = np.asarray(eb.E_in)
    res = np.abs(np.asarray(eb.residual)).max() / np.abs(E_in).max()
    assert res < 1e-4
    if system == "hmdi":
        assert float(eb.W_hys[-1]) > 0.05 * E_in.max()  # hysteresis really works


def test_prepared_hmdi_rates_equal_forces_and_mass_inverse():
    """The HMDI vector field with its constants folded (systems/_rates.py) equals
    `forces` + `accelerations` to rounding, with every term on (psi, zeta_h,
    n != 1, z != 0), and with n traced (vmap over n) it equals the concrete n."""
    import dataclasses

    rng = np.random.default_rng(3)
    for n in (1.0, 1.7):
        d = tj.Design(psi=0.3, zeta_h=0.05, eta_I=0.2, n=n, beta=-0.5, gamma=0.25)
        dyn = tj.Model(S2, d, "hmdi").prepare()
        assert dyn.prepared is not None
        ref = dataclasses.replace(dyn, prepared=None)
        for _ in range(5):
            y = tuple(jnp.asarray(v) for v in rng.normal(size=11) * 1e-2)
            y = y[:10] + (jnp.asarray(0.6 * rng.uniform(-1, 1)),)
            (dy, qdd), (dy0, qdd0) = dyn.rates(y, 1.3), ref.rates(y, 1.3)
            np.testing.assert_allclose(dy, dy0, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(qdd, qdd0, rtol=1e-12, atol=1e-14)

    y = (0.0,) * 10 + (0.4,)
    y = y[:5] + (0.1, 0.0, 0.02, 0.3, -0.2) + y[10:]

    def dz(n):
        dyn = tj.Model(S2, tj.Design(n=n), "hmdi").prepare()
        return dyn.rates(tuple(jnp.asarray(v) for v in y), 0.0)[0][-1]

    ns = jnp.array([1.0, 2.0, 1.5])
    traced = jax.vmap(dz)(ns)
    np.testing.assert_allclose(traced, [float(dz(float(k))) for k in ns], rtol=1e-14)


def test_prepared_hmdi_rates_leave_out_known_zero_link_terms():
    """psi = 0 and zeta_h = 0 concrete (the paper's maps): the link's spring and
    dashpot terms are left out, the rates unchanged; traced, they are kept and
    give the same rates."""
    import dataclasses

    y = tuple(jnp.asarray(v) for v in np.random.default_rng(5).normal(size=11) * 1e-2)

    def rates(psi, zeta_h):
        dyn = tj.Model(S2, tj.Design(psi=psi, zeta_h=zeta_h), "hmdi").prepare()
        return dyn, jnp.stack(dyn.rates(y, 0.8)[0])

    dyn, got = rates(0.0, 0.0)
    assert dyn.prepared.k_psi is None and dyn.prepared.c_h is None
    ref = jnp.stack(dataclasses.replace(dyn, prepared=None).rates(y, 0.8)[0])
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)
    traced = jax.vmap(lambda p, zh: rates(p, zh)[1])(
        jnp.array([0.0, 0.2]), jnp.array([0.0, 0.05])
    )
    np.testing.assert_allclose(traced[0], got, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(traced[1], rates(0.2, 0.05)[1], rtol=1e-14)


def test_abs_power_has_no_power_for_a_concrete_n_of_one():
    """|z|^n: a concrete n = 1 gives |z| with no pow or select in the jaxpr; a
    traced n keeps them and gives the same values."""
    from tunnel_jax.model._devices import abs_power

    prims = lambda f, *a: {e.primitive.name for e in jax.make_jaxpr(f)(*a).eqns}
    one, two = jnp.asarray(1.0), jnp.asarray(2.0)  # concrete, closed over
    assert prims(lambda z: abs_power(z, one), 0.3) == {"abs"}
    assert "pow" in prims(lambda z: abs_power(z, two), 0.3)
    assert "pow" in prims(abs_power, 0.3, 1.0)  # n traced
    for n in (1.0, 2.0, 0.5):
        z = jnp.array([-0.7, 0.0, 0.4])
        np.testing.assert_allclose(jax.jit(abs_power)(z, n), np.abs(z) ** n)
        np.testing.assert_allclose(abs_power(z, n), np.abs(z) ** n)
