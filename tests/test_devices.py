import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


def loop(beta, gamma, u_y=0.1):
    """Fig. 2: Delta_h = 2 u_y sin t, psi = 0, k_h = 1; the second cycle."""
    ts = jnp.linspace(0.0, 4 * np.pi, 4001)
    delta, z, F = tj.hysteresis_loop(ts, 2 * u_y, beta=beta, gamma=gamma, u_y=u_y)
    keep = ts >= 2 * np.pi
    return np.asarray(delta[keep]), np.asarray(F[keep]), u_y


def area(delta, F):
    # energy dissipated in one cycle: closed-path integral of F dDelta
    return float(np.sum(0.5 * (F[1:] + F[:-1]) * np.diff(delta)))


def test_hardening_vs_softening():
    dh, Fh, u_y = loop(beta=-0.75, gamma=0.25)
    ds, Fs, _ = loop(beta=0.75, gamma=0.25)
    # F/F_y at the peak displacement: softening saturates (|z| -> (A/(beta+gamma))^(1/n)
    # = 1), hardening grows beyond the elastic value.
    Fy = u_y  # k_h = 1
    assert Fs.max() / Fy < 1.0
    assert Fh.max() / Fy > 2.0
    # the secant stiffness at the peak is larger for hardening
    assert Fh[np.argmax(dh)] > Fs[np.argmax(ds)]


@pytest.mark.parametrize("beta", [-0.75, 0.75])
def test_loop_area_grows_with_gamma(beta):
    areas = [area(*loop(beta=beta, gamma=g)[:2]) for g in (0.1, 0.25, 0.5)]
    assert all(a > 0 for a in areas)  # the loops dissipate energy
    assert areas[0] < areas[1] < areas[2]


def test_bouc_wen_elastic_start_and_rate():
    # From z = 0 the link is elastic with stiffness k_h: dz/dDelta = A/u_y.
    assert float(
        tj.bouc_wen_rate(0.3, 0.0, 0.1, 1.0, -0.5, 0.25, 1.0)
    ) == pytest.approx(3.0)
    # Eq. 4 by hand: dDelta = 0.2, z = 0.5 (loading), beta + gamma
    got = float(tj.bouc_wen_rate(0.2, 0.5, 0.1, 1.0, 0.5, 0.25, 2.0))
    assert got == pytest.approx(2.0 * (1 - 0.25 * 0.75))
    # unloading uses beta - gamma
    got = float(tj.bouc_wen_rate(-0.2, 0.5, 0.1, 1.0, 0.5, 0.25, 1.0))
    assert got == pytest.approx(-2.0 * (1 - 0.5 * 0.25))
    # Eq. 3
    F = float(tj.bouc_wen_force(0.1, 0.2, 0.5, 1000.0, 10.0, 0.3, 0.05))
    assert F == pytest.approx(0.3 * 1000 * 0.1 + 1000 * 0.05 * 0.7 * 0.5 + 10 * 0.2)


def test_inertance_two_flywheels():
    # Eq. 8 by hand: 0.5*10*(0.2/0.05)^2 + 0.5*5*(0.2/0.05)^2*(0.3/0.03)^2
    got = tj.inertance_two_flywheels(10.0, 0.2, 0.05, 5.0, 0.3, 0.03)
    assert got == pytest.approx(80.0 + 4000.0)
    with pytest.raises(tj.ParameterError, match="rho1 = 0.0"):
        tj.inertance_two_flywheels(10.0, 0.2, 0.0, 5.0, 0.3, 0.03)
