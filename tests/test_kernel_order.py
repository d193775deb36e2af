"""The fixed-step kernel (`tj.peaks`, FsalRK4) without the shared records: on a
linear system (the TMD benchmark) the classical RK4 error falls by 2^4 per halving
of the step, measured against diffrax's adaptive Tsit5 (`tj.simulate`, a different
solver) at tight tolerances. A slip in a stage (a wrong stage time or weight)
lowers the order and shows here."""

import pytest

import tunnel_jax as tj


S1 = tj.Structure.content("c1")


@pytest.fixture(scope="module")
def record8():
    return tj.synthetic_record(duration=8.0, seed=4)  # dt = 0.01 s, as the records


def rel(a, b):
    return abs(float(a) - float(b)) / abs(float(b))


def test_rk4_is_fourth_order_on_a_linear_system(record8):
    key = "u2_max"  # a_c carries the stiff soil modes, resolved only at dt / 2
    d = tj.Design.tmd_benchmark()
    ref = getattr(tj.simulate(S1, d, record8, rtol=1e-11, atol=1e-13).peaks, key)
    e = [
        rel(getattr(tj.peaks(S1, d, record8, substeps=m), key), ref) for m in (1, 2, 4)
    ]
    assert e[0] < 1e-3, e
    # two halvings: 16^2 = 256 for a 4th-order method, 16 for a 2nd-order one (the
    # peak's sample can move, so one halving alone is noisy)
    assert e[0] / e[2] > 60, e


def test_kernel_state_matches_the_adaptive_time_history(record8):
    """The state itself, not only its peaks: a slip that shifts the forcing in time
    within a step leaves the peaks almost unchanged but not the state at a given
    instant. 300 samples of the TMD benchmark, substeps = 2."""
    from tunnel_jax.solve import SampledForcing, integrate

    d = tj.Design.tmd_benchmark()
    model = tj.Model(S1, d, "hmdi")
    k = 300
    end = integrate(model, SampledForcing.from_record(record8), n_steps=k, substeps=2).y
    th = tj.simulate(S1, d, record8, rtol=1e-11, atol=1e-13)
    for i, name in enumerate(model.state_names):
        if name in ("u2", "du2", "u_h", "du_h"):
            ref = float(th.state[name][k])
            scale = float(abs(th.state[name][: k + 1]).max())
            assert abs(float(end[i]) - ref) < 1e-6 * scale, name
