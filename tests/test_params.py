import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


def test_table1_soil_damping():
    s = tj.Structure.content("c1")
    assert rel(s.k_s, 1.0e9) < 1e-5  # K l_z = 166 667 kN/m^3 * 6 m
    assert rel(s.c_s, 1_141_412.73) < 5e-4  # Table 1 (Eq. 10), within 0.05 %


def test_table2_calibration():
    c = tj.calibrate(tj.Structure.content("c1"), tj.Design.tmd_benchmark())
    assert rel(c.k_is, 6_849.0) < 1e-4
    assert rel(c.c_is, 436.031) < 1e-5
    assert rel(c.k_h, 2_740.0) < 2e-4  # printed to 3 significant digits
    assert rel(c.c_h, 174.412) < 1e-5
    assert rel(c.M_h, 277.586) < 1e-6
    assert float(c.M_I) == 0.0


def test_eqs_18_21_with_inerter():
    s = tj.Structure.content("c2")
    d = tj.Design(T_h=1.5, eta_h=0.1, eta_I=0.3, zeta_h=0.05)
    c = tj.calibrate(s, d)
    m = 1_368.78 + 4_221.24
    M = 0.4 * m
    assert rel(c.M_I, 0.3 * m) < 1e-12
    assert rel(c.k_h, 4 * np.pi**2 * M / 1.5**2) < 1e-12
    assert rel(c.c_h, 4 * np.pi * M / 1.5 * 0.05) < 1e-12


def test_content_cases():
    c2 = tj.Structure.content("c2")
    assert float(c2.m_c) == pytest.approx(4_221.24)
    assert (float(c2.x_c), float(c2.y_c)) == (1.0, -0.802)
    # c_s changes with the content case (Eq. 10 with the actual total mass)
    assert float(c2.c_s) > float(tj.Structure.content("c1").c_s)
    with pytest.raises(tj.ParameterError, match="c3"):
        tj.Structure.content("c3")


def test_replace_and_batching():
    d = tj.Design()
    assert float(d.replace(T_h=1.5).T_h) == 1.5
    assert float(d.T_h) == 2.0
    s = tj.Structure()
    k_h = jax.vmap(lambda T: tj.calibrate(s, d.replace(T_h=T)).k_h)(
        jnp.array([1.0, 2.0])
    )
    np.testing.assert_allclose(k_h[0] / k_h[1], 4.0, rtol=1e-12)
    g = jax.grad(lambda T: tj.calibrate(s, d.replace(T_h=T)).k_h)(2.0)
    # d/dT (4 pi^2 M / T^2) = -2 k_h / T
    np.testing.assert_allclose(g, -2 * tj.calibrate(s, d).k_h / 2.0, rtol=1e-12)
    assert d.T_h.dtype == jnp.float64


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(T_h=0.0), "T_h"),
        (dict(T_is=-2.0), "T_is"),
        (dict(psi=1.5), "psi"),
        (dict(psi=-0.1), "psi"),
        (dict(gamma=0.0), "gamma"),
        (dict(u_y=-0.1), "u_y"),
        (dict(eta_h=-0.1), "eta_h"),
        (dict(eta_I=-0.2), "eta_I"),
        (dict(zeta_is=float("nan")), "zeta_is"),
        (dict(T_h=np.array([1.0, -1.0])), "T_h"),
    ],
)
def test_bad_design_rejected(kwargs, name):
    with pytest.raises(tj.ParameterError) as e:
        tj.Design(**kwargs)
    msg = str(e.value)
    assert f"Design.{name} = " in msg and "out of range" in msg


@pytest.mark.wrong_types
def test_bad_structure_and_names_rejected():
    with pytest.raises(tj.ParameterError, match=r"Structure.m_c = -1.0 kg"):
        tj.Structure(m_c=-1.0)
    with pytest.raises(tj.ParameterError, match="no field 'T_x'"):
        tj.Design().replace(T_x=1.0)
    with pytest.raises(tj.ParameterError, match="system = 'tmd'"):
        tj.Model(tj.Structure(), tj.Design(), "tmd")
