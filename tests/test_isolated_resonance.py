"""The isolated-only frame's resonance reported by `tj.frequency_response` against an
eigen-solve and a scipy maximisation of |a_c / a| built from the Lagrangian matrices
of `test_lagrangian.py` (written from Sect. 2, not taken from `Model.matrices()`)."""

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from test_lagrangian import lagrangian_matrices

import tunnel_jax as tj


S1 = tj.Structure.content("c1")


def _mats(design):
    return {
        k: np.asarray(v) for k, v in lagrangian_matrices(S1, design, "isolated").items()
    }


def natural_frequency(m):
    """The lowest undamped natural frequency: the isolation mode (the soil modes are
    two orders of magnitude stiffer)."""
    lam = np.linalg.eigvals(np.linalg.solve(m["M"], m["K"]))
    assert np.all(np.abs(lam.imag) < 1e-9 * np.abs(lam).max())
    return float(np.sqrt(lam.real.min()))


def a_c_ratio(m, Omega, y_c):
    """|a_c / a| under xdd_G = a e^{i Omega t}: a_c = u2'' - phi1'' y_c + xdd_G
    (NOTES.md), with q = (K - Omega^2 M + i Omega C)^-1 (-r a), a = 1."""
    q = np.linalg.solve(m["K"] - Omega**2 * m["M"] + 1j * Omega * m["C"], -m["r"])
    u2, phi1 = q[3], q[2]
    return abs(-(Omega**2) * (u2 - phi1 * y_c) + 1.0)


def peak_location(m, w_n):
    y_c = float(S1.y_c)
    res = minimize_scalar(
        lambda w: -a_c_ratio(m, w, y_c),
        bounds=(0.8 * w_n, 1.1 * w_n),
        method="bounded",
        options={"xatol": 1e-12, "maxiter": 500},
    )
    assert res.success
    return float(res.x)


def sdof_peak(w_n, zeta):
    """Closed form: the peak of the SDOF absolute-acceleration transmissibility
    sqrt((1 + (2 zeta r)^2) / ((1 - r^2)^2 + (2 zeta r)^2)) is at
    r^2 = (sqrt(1 + 8 zeta^2) - 1) / (4 zeta^2)."""
    return w_n * np.sqrt((np.sqrt(1 + 8 * zeta**2) - 1) / (4 * zeta**2))


# A 1 s settle time is all the resonance attributes need; the peaks are not used.
@pytest.mark.filterwarnings("ignore:frequency_response.*did not settle")
@pytest.mark.parametrize("T_is", [2.0, 3.0])
def test_isolated_resonance(T_is):
    d = tj.Design(T_is=T_is, zeta_is=0.1)
    m = _mats(d)
    w_n = natural_frequency(m)
    w_pk = peak_location(m, w_n)
    # The frame on rigid ground would be an SDOF of period T_is (Eq. 17); the
    # soil's flexibility and the rocking coupling move it only slightly.
    assert abs(w_n - 2 * np.pi / T_is) / (2 * np.pi / T_is) < 2e-3
    assert abs(w_pk - sdof_peak(2 * np.pi / T_is, 0.1)) / w_pk < 2e-3
    if T_is == 2.0:
        assert abs(w_pk - 3.111) < 1e-3

    ds = tj.frequency_response(
        S1,
        d,
        [w_pk],
        systems=("isolated",),
        settle_time=1.0,
        measure_periods=1,
    )
    assert not bool(ds["failed"].any())
    np.testing.assert_allclose(ds.attrs["isolated_natural_frequency"], w_n, rtol=1e-10)
    np.testing.assert_allclose(ds.attrs["isolated_resonance"], w_pk, rtol=1e-6)
    np.testing.assert_allclose(float(ds["isolated_resonance"]), w_pk, rtol=1e-6)
