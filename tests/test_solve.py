import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


S2 = tj.Structure.content("c2")
CASES = {
    "hardening": tj.Design(T_h=1.5, beta=-0.5, eta_I=0.2),
    "softening": tj.Design(T_h=1.0, beta=0.5, eta_I=0.2),
}
KEYS = ("a_c_max", "u2_max", "stroke_max", "u_h_max")


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


@pytest.mark.parametrize("case", CASES)
def test_fixed_step_matches_adaptive(case, kobe):
    """Test 4: the fixed-step running-peak path vs the adaptive solve, 0.1 %."""
    d = CASES[case]
    ref = tj.simulate(S2, d, kobe, method="adaptive").peaks
    fast = jax.jit(tj.peaks)(S2, d, kobe)
    assert not bool(fast.failed) and not bool(ref.failed)
    for k in KEYS:
        assert rel(getattr(fast, k), getattr(ref, k)) < 1e-3, k


@pytest.mark.parametrize("system", ["fixed", "isolated"])
def test_reference_systems_fixed_step(system, kobe):
    ref = tj.simulate(S2, tj.Design(), kobe, system, method="adaptive").peaks
    fast = tj.peaks(S2, tj.Design(), kobe, system, substeps=2)
    assert rel(fast.a_c_max, ref.a_c_max) < 1e-3
    if system == "isolated":
        assert rel(fast.u2_max, ref.u2_max) < 1e-3


def test_convergence_under_step_refinement(kobe):
    """Linear TMD: RK4 error falls by ~2^4 per halving. Hysteretic: the sign() kink
    of Eq. 4 spoils the order, but the error still shrinks under refinement."""
    rec = kobe.window(15.0)

    def errors(d, key, ms):
        ref = getattr(tj.simulate(S2, d, rec, rtol=1e-11, atol=1e-13).peaks, key)
        return [rel(getattr(tj.peaks(S2, d, rec, substeps=m), key), ref) for m in ms]

    e = errors(tj.Design.tmd_benchmark(), "u2_max", (1, 2, 4))
    assert e[0] / e[1] > 12 and e[1] / e[2] > 12
    e = errors(CASES["hardening"], "a_c_max", (1, 8))
    assert e[1] < e[0] / 10 and e[0] < 1e-4


def test_adaptive_tolerance_convergence(kobe):
    rec = kobe.window(10.0)
    d = CASES["softening"]
    a = tj.simulate(S2, d, rec, rtol=1e-6, atol=1e-8).peaks
    b = tj.simulate(S2, d, rec, rtol=1e-10, atol=1e-12).peaks
    assert rel(a.a_c_max, b.a_c_max) < 1e-4


def test_vmap_over_design_field(kobe):
    rec = kobe.window(8.0)
    T = jnp.array([1.0, 1.5, 2.0])
    batch = jax.jit(jax.vmap(lambda T: tj.peaks(S2, tj.Design(T_h=T), rec)))(T)
    for i, Ti in enumerate(np.asarray(T)):
        one = tj.peaks(S2, tj.Design(T_h=float(Ti)), rec)
        np.testing.assert_allclose(batch.a_c_max[i], one.a_c_max, rtol=1e-12)


def test_failed_solve_is_flagged_not_silent(kobe):
    """A blow-up (absurd hardening) comes back flagged under vmap."""
    rec = kobe.window(8.0).scaled(5.0)
    beta = jnp.array([-0.5, -200.0])
    out = jax.vmap(lambda b: tj.peaks(S2, tj.Design(beta=b, u_y=0.01), rec))(beta)
    assert not bool(out.failed[0])
    assert bool(out.failed[1])


def test_adaptive_failure_raises(kobe):
    with pytest.raises(tj.SolverError, match="max_steps = 50"):
        tj.simulate(S2, tj.Design(), kobe.window(5.0), max_steps=50)


def test_time_history_contents(kobe):
    rec = kobe.window(6.0)
    th = tj.simulate(S2, tj.Design(), rec)
    assert th.t.shape == rec.times.shape
    for k in ("a_c", "u_c", "u2", "stroke", "u_h", "a_h", "F_h", "z", "Delta_h"):
        assert th.outputs[k].shape == th.t.shape
    for k in (
        "u1",
        "v1",
        "phi1",
        "u2",
        "u_h",
        "du1",
        "dv1",
        "dphi1",
        "du2",
        "du_h",
        "z",
    ):
        assert th.state[k].shape == th.t.shape
    np.testing.assert_allclose(th["stroke"], th["u2"] - th["u1"], atol=1e-15)
    assert float(th.peaks.u2_norm) == pytest.approx(
        float(th.peaks.u2_max) / (2 * 2.425)
    )
    assert float(th.peaks.a_c_max_g) == pytest.approx(float(th.peaks.a_c_max) / 9.81)
    fixed = tj.simulate(S2, tj.Design(), rec, "fixed")
    assert fixed.peaks.u2_max is None and "u2" not in fixed.outputs


def test_bad_inputs():
    rec = tj.Record(jnp.zeros(10), 0.01)
    with pytest.raises(tj.ParameterError, match="substeps"):
        tj.peaks(S2, tj.Design(), rec, substeps=0)
    with pytest.raises(tj.ParameterError, match="needs t_end"):
        tj.simulate(S2, tj.Design(), tj.Harmonic(3.0))
    with pytest.raises(tj.ParameterError, match="Omega"):
        tj.Harmonic(-1.0)
    with pytest.raises(tj.ParameterError, match="finite"):
        tj.Record(jnp.array([0.0, jnp.nan, 1.0]), 0.01)
