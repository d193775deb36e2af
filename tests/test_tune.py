"""Differentiable tuning: gradients, smooth peaks, sensitivity maps, the tuner."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax import studies as tt
from tunnel_jax.studies._objective import peak_values


# ------------------------------------------------------------------ helpers
def _central_differences(f, theta, rel_steps, scales):
    """Central differences of f along every coordinate for several steps, all in
    one vmapped call: an array (coordinate, step)."""
    pts = []
    for i in range(theta.size):
        for r in rel_steps:
            e = np.zeros_like(theta)
            e[i] = r * scales[i]
            pts += [theta + e, theta - e]
    v = np.asarray(jax.jit(jax.vmap(f))(jnp.asarray(np.array(pts))))
    v = v.reshape(theta.size, len(rel_steps), 2)
    hs = np.asarray(rel_steps)[None, :] * np.asarray(scales)[:, None]
    return (v[..., 0] - v[..., 1]) / (2 * hs)


def _converged_fd(d):
    """The FD estimate where two successive step halvings agree best, and that
    relative disagreement (the convergence check)."""
    rel = np.abs(np.diff(d)) / np.maximum(np.abs(d[1:]), 1e-300)
    j = int(np.argmin(rel))
    return d[j + 1], rel[j]


@pytest.fixture(scope="module")
def short(kobe):
    """The first 8 s of Kobe (the strong phase; peak PGA at 6 s)."""
    return kobe.window(8.0)


S2 = tj.Structure.content("c2")


# ------------------------------------------------------- the scan and its AD
def test_scan_reproduces_tj_peaks(short):
    d = tj.Design(T_h=1.6, eta_I=0.15, beta=0.5)
    pk = tj.peaks(S2, d, short)
    mine = jax.jit(lambda: peak_values(S2, d, short, "hmdi", 1, None))()
    for k in ("a_c_max_g", "u2_norm", "stroke_max", "u_h_max"):
        assert float(mine[k]) == pytest.approx(float(getattr(pk, k)), rel=1e-10), k
    assert not bool(mine["failed"])


def test_gradients_match_central_differences(short):
    """AD (forward mode) against central FD for eight fields of the hysteretic HMDI
    (psi = 0), the FD step chosen where successive halvings agree best."""
    d = tj.Design(T_h=2.2, eta_I=0.3, beta=-0.5, u_y=0.2)
    fields = ("T_h", "eta_I", "u_y", "beta", "eta_h", "T_is", "zeta_is", "m_c")
    theta = np.array([2.2, 0.3, 0.2, -0.5, 0.1, 2.0, 0.1, 4221.24])
    scales = np.abs(theta)
    value, grads = tt.sensitivities(S2, d, short, fields)
    f = tt.peak_function(S2, d, short, fields, mode="rev")
    rel_steps = 2.0 ** -np.arange(4, 14)  # 6e-2 ... 1.2e-4 of the value
    report = {}
    fd = _central_differences(f, theta, rel_steps, scales)
    for i, name in enumerate(fields):
        d_fd, spread = _converged_fd(fd[i])
        ad = float(grads[name])
        report[name] = (ad, d_fd, spread)
        assert spread < 2e-3, (name, report[name])  # FD converged
        assert ad == pytest.approx(d_fd, rel=1e-2), (name, report[name])
    # The design fields matter at this point (no agreement of two zeros). m_c
    # barely does: the calibration scales k_is, M_h, M_I, k_h with m2 + m_c.
    for i, name in enumerate(fields[:-1]):
        assert abs(report[name][0] * scales[i]) > 1e-3 * float(value), name
    assert abs(report["m_c"][0] * scales[-1]) < 1e-4 * float(value)


def test_smooth_peak_converges_to_true_peak(short):
    d = tj.Design(T_h=1.5, eta_I=0.2)
    true = tj.peaks(S2, d, short)
    ps = jnp.array([8.0, 32.0, 128.0, 512.0, 2048.0, 8192.0])
    sm = jax.jit(jax.vmap(lambda p: peak_values(S2, d, short, "hmdi", 1, p)))(ps)
    for k in ("a_c_max_g", "u2_norm"):
        v, t = np.asarray(sm[k]), float(getattr(true, k))
        err = v / t - 1
        assert np.all(err >= -1e-12), k  # never below the true peak
        assert np.all(err <= short.n ** (1 / np.asarray(ps)) - 1 + 1e-12), k
        assert np.all(np.diff(err) < 0), k  # monotone in p
        assert err[-1] < 1e-3, k
    # The public function gives the same number.
    f = tt.peak_function(S2, d, short, ("T_h",), smooth=128.0)
    assert float(f(jnp.array([1.5]))) == pytest.approx(float(sm["a_c_max_g"][2]))


def test_grad_through_custom_jvp_matches_plain_forward_mode():
    """jax.grad of the default function (a custom JVP computing the gradient by
    forward mode) equals reverse and forward mode through the plain function and
    the FD slope (on the exact transfer function of a TMD: a fast compile)."""
    s = tj.Structure.content("c1")
    d = tj.Design(psi=1.0, eta_I=0.1, zeta_h=0.1, T_h=2.2)
    band = tt.FrequencyBand(np.linspace(2.0, 4.5, 300))
    fields = ("T_h", "zeta_h", "eta_I")
    th = jnp.array([2.2, 0.1, 0.1])
    f = tt.peak_function(s, d, band, fields, output="u2_norm", smooth=16.0)
    f_plain = tt.peak_function(
        s, d, band, fields, output="u2_norm", smooth=16.0, mode="rev"
    )
    h = 1e-6
    steps = jnp.concatenate([h * jnp.eye(3), -h * jnp.eye(3)])

    @jax.jit
    def all_three(th):
        fd = jax.vmap(lambda e: f(th + e))(steps)
        return (
            jax.grad(f)(th),
            jax.jacfwd(f_plain)(th),
            jax.grad(f_plain)(th),
            (fd[:3] - fd[3:]) / (2 * h),
        )

    g, g_fwd, g_rev, fd = (np.asarray(v) for v in all_three(th))
    np.testing.assert_allclose(g, g_fwd, rtol=1e-10)
    np.testing.assert_allclose(g, g_rev, rtol=1e-10)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    assert np.all(np.abs(g) > 1e-4)


# ---------------------------------------------------------- sensitivity map
def test_sensitivity_map_schema_and_own_differences(short):
    h = 1e-4
    x = ("T_h", [2.2 - h, 2.2, 2.2 + h])
    y = ("eta_I", [0.3 - h, 0.3, 0.3 + h])
    ds = tt.sensitivity_map(S2, tj.Design(), short, x, y)
    assert ds["a_c_max_g"].dims == ("T_h", "eta_I")
    assert set(ds.data_vars) >= {
        "a_c_max_g",
        "d_a_c_max_g_d_T_h",
        "d_a_c_max_g_d_eta_I",
        "failed",
    }
    assert ds.attrs["system"] == "hmdi" and ds.attrs["record_n"] == short.n
    assert not ds["failed"].values.any()
    a = ds["a_c_max_g"].values
    # Its values are the true peaks,
    pk = tj.peaks(S2, tj.Design(T_h=2.2, eta_I=0.3), short)
    assert a[1, 1] == pytest.approx(float(pk.a_c_max_g), rel=1e-10)
    # and its gradients are the slopes of its own values.
    dT = (a[2, 1] - a[0, 1]) / (2 * h)
    de = (a[1, 2] - a[1, 0]) / (2 * h)
    assert float(ds["d_a_c_max_g_d_T_h"][1, 1]) == pytest.approx(dT, rel=1e-2)
    assert float(ds["d_a_c_max_g_d_eta_I"][1, 1]) == pytest.approx(de, rel=1e-2)


# -------------------------------------------------------------------- tuner
def _nishihara_asami(mu):
    """Exact H-infinity optimum of a TMD on an undamped primary (force excitation
    and displacement response, or equally base acceleration and the primary's
    absolute acceleration): frequency ratio and the absorber's damping ratio.
    Nishihara & Asami, J. Vib. Acoust. 124 (2002) 576. Den Hartog's fixed-point
    values 1/(1 + mu) and sqrt(3 mu / (8 (1 + mu))) approximate them."""
    f = (2 / (1 + mu)) * np.sqrt(
        2
        * (16 + 23 * mu + 9 * mu**2 + 2 * (2 + mu) * np.sqrt(4 + 3 * mu))
        / (3 * (64 + 80 * mu + 27 * mu**2))
    )
    z = 0.25 * np.sqrt((8 + 9 * mu - 4 * np.sqrt(4 + 3 * mu)) / (1 + mu))
    return f, z


def test_tuner_recovers_den_hartog_optimum():
    """The frame + content on undamped isolators (zeta_is = 0) over a stiff soil
    is an SDOF of mass m2 + m_c; the linear TMD (psi = 1, eta_I = 0) has mass
    ratio mu = eta_h. Under base acceleration the absolute acceleration of the
    primary has the force-excitation displacement transfer, so the minimax
    optimum of the peak a_c over frequency is the classic one."""
    mu, T_is = 0.1, 2.0
    s = tj.Structure.content("c1", K=1.0e12)
    d = tj.Design(
        T_is=T_is, zeta_is=0.0, psi=1.0, eta_h=mu, eta_I=0.0, zeta_h=0.1, T_h=2.0
    )
    wn = 2 * np.pi / T_is
    band = tt.FrequencyBand(np.linspace(0.6 * wn, 1.4 * wn, 2001))
    r = tt.tune(
        s,
        d,
        band,
        "single",
        vary=("T_h", "zeta_h"),
        bounds={"T_h": (1.6, 2.8), "zeta_h": (0.02, 0.5)},
        starts=3,
    )
    f_opt, z_opt = _nishihara_asami(mu)
    assert r.converged and r.feasible and r.active == ()
    assert T_is / r.values["T_h"] == pytest.approx(f_opt, rel=2e-4)
    assert r.values["zeta_h"] == pytest.approx(z_opt, rel=5e-3)
    # Den Hartog's approximate values are within their known accuracy.
    assert T_is / r.values["T_h"] == pytest.approx(1 / (1 + mu), rel=1e-3)
    assert r.values["zeta_h"] == pytest.approx(np.sqrt(3 * mu / 8 / (1 + mu)), rel=2e-2)
    # The equal-peak value: max |a_c / a_g| = H-inf norm of the classic problem.
    h_inf = 4.589166  # brute-force minimax of the 2-DOF transfer (mu = 0.1)
    assert r.a_c_max_g / (0.981 / 9.81) == pytest.approx(h_inf, rel=2e-4)


def test_tuned_kobe_beats_grid_and_respects_limit(short):
    """Hardening HMDI under the strong phase of Kobe: the tuned optimum is at
    least as good as the best cell of a 21 x 21 T_h-eta_I map, within one grid
    spacing of it; with a u2 limit the constraint holds at the optimum."""
    d = tj.Design(beta=-0.5)
    T = np.linspace(0.5, 3.0, 21)
    E = np.linspace(0.0, 0.5, 21)
    TT, EE = (a.ravel() for a in np.meshgrid(T, E, indexing="ij"))
    grid = jax.jit(
        jax.vmap(lambda t, e: tj.peaks(S2, d.replace(T_h=t, eta_I=e), short))
    )
    pk = grid(jnp.asarray(TT), jnp.asarray(EE))
    a = np.asarray(pk.a_c_max_g)
    i = int(np.argmin(a))
    r = tt.tune(S2, d, short, "single", starts=4)
    assert r.converged
    assert r.a_c_max_g <= a[i] + 1e-9
    assert abs(r.values["T_h"] - TT[i]) <= T[1] - T[0] + 1e-9
    assert abs(r.values["eta_I"] - EE[i]) <= E[1] - E[0] + 1e-9
    # The reported peaks are the true ones at the reported design.
    true = tj.peaks(r.structure, r.design, short)
    assert r.a_c_max_g == pytest.approx(float(true.a_c_max_g), rel=1e-12)
    assert len(r.history["objective"]) > 0
    # A displacement limit below the free optimum's u2 becomes active and holds.
    limit = 0.9 * r.u2_norm
    rc = tt.tune(S2, d, short, "single", limit_u2=limit, starts=4)
    assert rc.feasible and rc.converged
    assert rc.u2_norm <= limit * (1 + 1e-3)
    assert any(a.startswith("u2_norm <=") for a in rc.active)
    assert rc.a_c_max_g >= r.a_c_max_g - 1e-9  # a constraint cannot help
    # Grid points that meet the limit are no better than the constrained optimum.
    ok = np.asarray(pk.u2_norm) <= limit
    assert rc.a_c_max_g <= a[ok].min() + 1e-9
    out = rc.as_dict()
    assert set(out) >= {"design", "a_c_max_g", "u2_norm", "converged"}
    assert set(out["design"]) == {"T_h", "eta_I"}


def test_pareto_front_over_band(tmp_path):
    s = tj.Structure.content("c1", K=1.0e12)
    d = tj.Design(
        T_is=2.0, zeta_is=0.02, psi=1.0, eta_h=0.1, eta_I=0.0, zeta_h=0.15, T_h=2.2
    )
    band = tt.FrequencyBand(np.linspace(1.5, 5.0, 300))
    front = tt.pareto_front(
        s,
        d,
        band,
        [0.094, 0.090],
        objective="single",
        vary=("T_h", "zeta_h"),
        starts=3,
        bounds={"T_h": (1.6, 2.8), "zeta_h": (0.02, 0.5)},
    )
    assert front.feasible.all() and front.converged.all()
    assert front.limits[0] > 0.095  # the free optimum needs more than the limits
    # Tighter limits cost acceleration; each optimum meets its limit.
    assert np.all(np.diff(front.a_c_max_g) >= -1e-9)
    assert np.all(front.u2_norm[1:] <= front.limits[1:] * (1 + 1e-3))
    ds = tt.sensitivity_map(
        s,
        d,
        band,
        ("T_h", np.linspace(1.6, 2.8, 9)),
        ("zeta_h", np.linspace(0.02, 0.5, 9)),
        wrt=("T_h",),
        output=("a_c_max_g", "u2_norm"),
    )
    path = tmp_path / "front.png"
    tt.plot_pareto(front, ds, str(path))
    assert path.stat().st_size > 10_000


# -------------------------------------------------------------- bad input
def test_bad_input_is_rejected(synthetic):
    short = synthetic  # any record: the checks come before any run
    d = tj.Design()
    with pytest.raises(tj.ParameterError, match="T_h = 2 .*outside"):
        tt.tune(S2, d, short, bounds={"T_h": (0.5, 1.5)})
    with pytest.raises(tj.ParameterError, match="'T_hh' is not a field"):
        tt.tune(S2, d, short, vary=("T_hh",))
    with pytest.raises(tj.ParameterError, match="lower bound"):
        tt.tune(S2, d, short, bounds={"T_h": (3.0, 0.5)})
    with pytest.raises(tj.ParameterError, match="lower bound"):
        tt.tune(S2, d, short, bounds={"T_h": (2.0, 2.0)})
    with pytest.raises(tj.ParameterError, match="eta_I.*out of range"):
        tt.tune(S2, d, short, bounds={"eta_I": (-0.1, 0.5)})
    with pytest.raises(tj.ParameterError, match="not varied"):
        tt.tune(S2, d, short, bounds={"u_y": (0.1, 0.3)})
    with pytest.raises(tj.ParameterError, match="no default range"):
        tt.tune(S2, d, short, vary=("m_c",))
    with pytest.raises(tj.ParameterError, match="exactly one record"):
        tt.tune(S2, d, [short, short], "single")
    with pytest.raises(tj.ParameterError, match="limit_u2"):
        tt.tune(S2, d, short, limit_u2=-0.1)
    with pytest.raises(tj.ParameterError, match="shape"):
        tt.tune(S2, d, short, starts=np.ones((3, 3)))
    with pytest.raises(tj.ParameterError, match="'n' cannot be used"):
        tt.peak_function(S2, d, short, ("n",))
    with pytest.raises(tj.ParameterError, match="smooth"):
        tt.peak_function(S2, d, short, ("T_h",), smooth=1.0)
    with pytest.raises(tj.ParameterError, match="output"):
        tt.peak_function(S2, d, short, ("T_h",), output="u2_norm", system="fixed")
    with pytest.raises(tj.ParameterError, match="psi"):
        tt.peak_function(S2, d, tt.FrequencyBand([1.0, 2.0]), ("T_h",))
    with pytest.raises(tj.ParameterError, match="theta has shape"):
        tt.peak_function(S2, d, short, ("T_h", "eta_I"))(jnp.array([1.0]))
    assert tt.parse_bounds(["T_h=0.5:3.0"]) == {"T_h": (0.5, 3.0)}
    with pytest.raises(tj.ParameterError, match="NAME=LO:HI"):
        tt.parse_bounds(["T_h=0.5"])


def test_true_peaks_of_a_suite_run_on_the_record_axis():
    """tune's true peaks over records of different lengths and dt (one at 0.02 s:
    2 substeps) are one runner call per evaluation size, not one compile per
    record, and equal `peaks` at the optimum record by record."""
    recs = [tj.synthetic_record(duration=4.0, seed=s, name=f"s{s}") for s in (1, 2, 3)]
    a = np.asarray(recs[1].accel)
    recs[1] = tj.Record(a[::2], 0.02, name="coarse")
    recs[2] = recs[2].window(3.0)
    tj.runner.clear_cache()
    r = tj.tune(
        tj.Structure(),
        tj.Design(T_h=1.5),
        recs,
        "mean",
        vary=("T_h",),
        bounds={"T_h": (1.0, 2.5)},
        starts=2,
        smooth=64.0,
        max_steps=20,
    )
    # the runner's chunk functions: the starts, the polish stencil
    assert tj.runner.cache_info("chunk")["misses"] <= 2
    got = [float(tj.peaks(tj.Structure(), r.design, x).a_c_max_g) for x in recs]
    np.testing.assert_allclose(r.a_c_max_g_records, got, rtol=1e-12)
    assert r.a_c_max_g == pytest.approx(np.mean(got), rel=1e-12)
