"""Issue 6: the reduced-order model rebuilt in OpenSeesPy against tunnel-jax.

Most tests need OpenSeesPy (`pip install "tunnel-jax[validate]"`; its library needs
`apt-get install libblas3 liblapack3`) through the `openseespy` fixture: they skip
locally without it and fail under CI (tests/conftest.py). The tests of the API that
needs no OpenSees always run. The record comparisons use the first 15 s of Kobe;
`python -m tunnel_jax.validate.opensees` runs the full table.
"""

import sys

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.validate import opensees as vo


WINDOW = 15.0  # s of Kobe for the record comparisons
C1, C2 = tj.Structure.content("c1"), tj.Structure.content("c2")
TMD = tj.Design.tmd_benchmark()
HMDI = {
    beta: tj.Design(eta_h=0.1, eta_I=0.2, T_h=1.5, u_y=0.2, beta=beta)
    for beta in (-0.5, 0.5)
}
CASES = {
    "tmd-uncontrolled": (C1, TMD, "isolated"),
    "tmd-controlled": (C1, TMD, "hmdi"),
    "hmdi-hardening": (C2, HMDI[-0.5], "hmdi"),
    "hmdi-softening": (C2, HMDI[0.5], "hmdi"),
}


@pytest.fixture(scope="module")
def kobe_window(kobe):
    return kobe.window(WINDOW)


@pytest.fixture(scope="module")
def histories(kobe_window, openseespy):
    """run_both(...) of each case, computed once."""
    cache = {}

    def get(name):
        if name not in cache:
            s, d, system = CASES[name]
            cache[name] = vo.run_both(s, d, kobe_window, system)
        return cache[name]

    return get


# ----------------------------------------------------------------- the model
@pytest.mark.parametrize(
    ("structure", "design"),
    [(C1, TMD), (C2, HMDI[0.5].replace(zeta_h=0.05))],
    ids=["tmd-c1", "hmdi-c2-damped"],
)
@pytest.mark.parametrize("system", ["fixed", "isolated", "hmdi"])
def test_assembled_matrices_equal_eq16(structure, design, system, openseespy):
    """T^T M T of the OpenSees nodal masses (and C, K) is Eq. 16 / Eq. 27."""
    got = vo.assembled_matrices(structure, design, system)
    ref = {
        k: np.asarray(v)
        for k, v in tj.Model(structure, design, system).matrices().items()
    }
    c = tj.calibrate(structure, design)
    # The Bouc-Wen link enters K with its initial tangent k_h (psi + (1 - psi) A).
    extra = (1 - float(design.psi)) * float(design.A) * float(c.k_h)
    K = ref["K"] + extra * np.outer(ref["b"], ref["b"])
    assert got["dofs"] == tj.DOFS[system]
    for key, expected in (("M", ref["M"]), ("C", ref["C"]), ("K", K)):
        np.testing.assert_allclose(
            got[key], expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max()
        )
    periods = vo.natural_periods(structure, design, system)
    lam = np.linalg.eigvals(np.linalg.solve(ref["M"], K)).real
    np.testing.assert_allclose(
        periods, np.sort(2 * np.pi / np.sqrt(lam))[::-1], rtol=1e-9
    )


@pytest.mark.parametrize(("beta", "psi"), [(-0.5, 0.0), (0.5, 0.0), (-0.5, 0.3)])
def test_bouc_wen_mapping_loop(beta, psi, openseespy):
    """OpenSees BoucWen (mapped per NOTES.md) vs tj.hysteresis_loop, within 1 %."""
    u_y, k_h = 0.2, 2.0e4
    ts = np.linspace(0.0, 4 * np.pi, 2001)  # two cycles, 1000 steps each
    kw = dict(k_h=k_h, psi=psi, A=1.0, beta=beta, gamma=0.25, n=1.0, u_y=u_y)
    delta, force = vo.hysteresis_loop_opensees(ts, 2 * u_y, **kw)
    delta_ref, _, force_ref = tj.hysteresis_loop(ts, 2 * u_y, **kw)
    force_ref = np.asarray(force_ref)
    np.testing.assert_allclose(delta, np.asarray(delta_ref), atol=1e-14)
    err = np.max(np.abs(force - force_ref)) / np.max(np.abs(force_ref))
    assert err < 0.01, err
    # hardening: the force outgrows the linear k_h Delta; softening: it falls short
    assert (np.max(force) > k_h * 2 * u_y) == (beta < 0)


def test_inerter_transfer_function(openseespy):
    """Linear HMDI (psi = 1): OpenSees steady state vs the exact transfer function
    of Model.matrices(); this checks the grounded-inerter load compensation."""
    d = HMDI[-0.5].replace(psi=1.0, zeta_h=0.1)
    rows = vo.transfer_function_check(C2, d, [2.0, 2 * np.pi / 1.5, 6.0])
    assert len(rows) == 9
    for r in rows:
        assert r["rel_diff"] < 0.01, r


def test_gravity_does_not_change_the_dynamics(kobe, openseespy):
    rec = kobe.window(3.0)
    with_g = vo.run_opensees(C2, HMDI[-0.5], rec, "hmdi", gravity=True)
    without = vo.run_opensees(C2, HMDI[-0.5], rec, "hmdi", gravity=False)
    for key in ("a_c", "u2", "Delta_h", "F_h"):
        scale = np.max(np.abs(without[key]))
        np.testing.assert_allclose(with_g[key], without[key], atol=1e-9 * scale)
    # u_c and u_h carry the static offsets -phi1 y_c and phi1 l_y* of the
    # equilibrium, as in tunnel-jax
    phi1 = float(tj.Model(C2, HMDI[-0.5], "hmdi").equilibrium()[2])
    for key, offset in (
        ("u_c", -phi1 * float(C2.y_c)),
        ("u_h", phi1 * float(C2.l_y_star)),
    ):
        np.testing.assert_allclose(with_g[key] - without[key], offset, rtol=1e-6)


# --------------------------------------------------------------- comparisons
@pytest.mark.parametrize("name", list(CASES))
def test_compare_kobe_window(name, histories, kobe_window):
    s, d, system = CASES[name]
    rows = vo.compare(s, d, kobe_window, system, name, histories=histories(name))
    assert [r["quantity"] for r in rows] == [
        "a_c_peak",
        "u2_peak",
        "a_c_rms_diff",
        "u2_rms_diff",
    ]
    for r in rows:
        assert r["rel_diff"] <= r["limit"], r
        assert r["ok"]
    assert {"case", "quantity", "tunnel_jax", "opensees", "rel_diff"} <= set(rows[0])


def test_step_convergence(histories, kobe_window):
    """dt/10 vs dt/20: the two step sizes agree within 0.5 %, and halving the step
    halves the distance to tunnel-jax (OpenSees' BoucWen update is first order)."""
    s, d, system = CASES["hmdi-softening"]
    tj_out, coarse = histories("hmdi-softening")
    fine = vo.run_opensees(s, d, kobe_window, system, substeps=20)
    for q in ("a_c", "u2"):
        e_coarse = np.sqrt(np.mean((coarse[q] - tj_out[q]) ** 2))
        e_fine = np.sqrt(np.mean((fine[q] - tj_out[q]) ** 2))
        assert e_fine < 0.6 * e_coarse, (q, e_fine, e_coarse)
        rel = np.sqrt(np.mean((coarse[q] - fine[q]) ** 2)) / np.sqrt(
            np.mean(fine[q] ** 2)
        )
        assert rel < 0.005, (q, rel)


def test_overlay_plot(tmp_path, histories, kobe_window):
    path = vo.overlay_plot(
        C1,
        TMD,
        kobe_window,
        tmp_path / "fig6.png",
        histories={
            k: histories(f"tmd-{v}")
            for k, v in (("isolated", "uncontrolled"), ("hmdi", "controlled"))
        },
    )
    assert path.exists()
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert path.stat().st_size > 10_000


# ----------------------------------------------------------------------- API
def test_standard_cases():
    cases = vo.standard_cases()
    assert len(cases) == 10
    assert len({c.name for c in cases}) == 10
    assert {c.record for c in cases} == {"kobe", "parkfield"}
    tmd = [c for c in cases if c.name.startswith("TMD")]
    assert [c.system for c in tmd] == ["isolated", "hmdi"]
    for c in cases[2:]:
        assert float(c.structure.m_c) == pytest.approx(4221.24)
        assert float(c.design.eta_I) in (0.0, 0.2)
        assert abs(float(c.design.beta)) == 0.5


def test_bouc_wen_parameter_mapping():
    d = tj.Design(psi=0.1, beta=-0.5, gamma=0.25, n=2.0, u_y=0.2, A=1.0)
    bw = vo.bouc_wen_parameters(d, 1234.0)
    assert list(bw) == [
        "alpha",
        "ko",
        "n",
        "gamma",
        "beta",
        "Ao",
        "deltaA",
        "deltaNu",
        "deltaEta",
    ]
    assert bw["alpha"] == pytest.approx(0.1) and bw["ko"] == 1234.0
    assert bw["gamma"] == pytest.approx(-0.5 / 0.04)
    assert bw["beta"] == pytest.approx(0.25 / 0.04)


def test_missing_openseespy_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "openseespy.opensees", None)
    with pytest.raises(ImportError, match=r"tunnel-jax\[validate\].*libblas3"):
        vo.build_model(C1, TMD, "isolated")


@pytest.mark.wrong_types
def test_batched_parameters_are_refused(openseespy):
    # build_model imports OpenSees before it reads the parameters
    with pytest.raises(tj.ParameterError, match="scalar"):
        vo.build_model(C1.replace(m_c=np.array([1e3, 2e3])), TMD, "isolated")
