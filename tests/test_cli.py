import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import KOBE, OPENSEES_HOW, require_file, require_module

import tunnel_jax as tj
from tunnel_jax.cli import main


def test_simulate_json_matches_library(capsys, tmp_path):
    require_file(KOBE)
    # the first 8 s of Kobe as a one-column cm/s^2 file
    path = tmp_path / "kobe8.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:801])
    argv = [
        "simulate",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--set",
        "T_h=1.5",
        "--set",
        "beta=0.5",
        "--json",
        "--out",
        str(tmp_path / "th.csv"),
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(got) == {
        "a_c_max",
        "a_c_max_g",
        "u2_max",
        "u2_norm",
        "stroke_max",
        "u_h_max",
    }
    rec = tj.read_one_column(path, 0.01, "cm/s2")
    d = tj.Design(T_h=1.5, beta=0.5)
    ref = tj.simulate(tj.Structure.content("c2"), d, rec).peaks
    assert got["a_c_max"] == pytest.approx(float(ref.a_c_max), rel=1e-9)
    assert got["u2_norm"] == pytest.approx(float(ref.u2_max) / 4.85, rel=1e-9)
    header = (tmp_path / "th.csv").read_text().splitlines()[0].split(",")
    assert {"t", "a_c", "u2", "u_h", "F_h", "z", "phi1"} <= set(header)


def test_simulate_reference_is_the_adaptive_solve(capsys, tmp_path):
    require_file(KOBE)
    path = tmp_path / "kobe4.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:401])
    argv = [
        "simulate",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--json",
    ]
    rec = tj.read_one_column(path, 0.01, "cm/s2")
    got = {}
    for flag, method in (([], "fixed"), (["--reference"], "adaptive")):
        assert main(argv + flag) == 0
        got[method] = json.loads(capsys.readouterr().out)
        ref = tj.simulate(tj.Structure.content("c2"), tj.Design(), rec, method=method)
        assert got[method]["a_c_max"] == pytest.approx(
            float(ref.peaks.a_c_max), rel=1e-9
        )
    # two methods, one answer to 1e-4, but not the same program
    assert got["fixed"]["a_c_max"] == pytest.approx(
        got["adaptive"]["a_c_max"], rel=1e-4
    )
    assert got["fixed"]["a_c_max"] != got["adaptive"]["a_c_max"]


def test_simulate_json_fixed_has_nulls(capsys):
    assert main(["simulate", "--harmonic", "3.0", "--system", "fixed", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["u2_max"] is None and got["u_h_max"] is None
    assert got["a_c_max"] > 0.981  # the tunnel follows (and amplifies) the ground


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--harmonic", "3", "--set", "T_x=1"], "unknown parameter"),
        (["simulate", "--harmonic", "3", "--set", "T_h=-1"], "Design.T_h = -1.0"),
        (["simulate", "--harmonic", "3", "--set", "psi=2"], "psi"),
        (["simulate", "--harmonic", "3", "--set", "T_h"], "NAME=VALUE"),
        (["simulate"], "exactly one of"),
        (["simulate", "--record", "missing.AT2"], "missing.AT2"),
    ],
)
def test_bad_input_exit_code(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_demo_console_script(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "tunnel_jax.cli",
        "demo",
        "--out-dir",
        str(tmp_path),
        "--resolution",
        "5",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "isolated" in out.stdout and "hmdi" in out.stdout and "a_c/g" in out.stdout
    assert "min a_c/g" in out.stdout and "isolated frame without HMDI" in out.stdout
    assert "against isolation alone" in out.stdout
    assert "Design(T_is=2 s," in out.stdout
    for name in ("tunnel-jax-demo-map.png", "tunnel-jax-demo-time-histories.png"):
        png = tmp_path / name
        assert png.stat().st_size > 10_000
        assert (
            f"wrote {'performance map' if 'map' in name else 'time histories'} {png}"
            in out.stdout
        )
    assert out.stderr == ""  # not a terminal: no progress


def _has_opensees() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
    except (ImportError, RuntimeError, OSError):  # RuntimeError: no BLAS/LAPACK
        return False
    return True


def test_validate_json(capsys, tmp_path):
    require_module("openseespy.opensees", OPENSEES_HOW)
    require_file(KOBE)
    path = tmp_path / "kobe6.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:601])
    argv = [
        "validate",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--json",
        "--plots-dir",
        str(tmp_path),
    ]
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    # The cases carry the user's record name, not "Kobe".
    assert {r["case"] for r in rows} >= {"HMDI hardening c2, kobe6.txt"}
    for r in rows:
        assert set(r) == {"case", "quantity", "tunnel_jax", "opensees", "rel_diff"}
        assert r["rel_diff"] < (0.01 if r["quantity"].endswith("peak") else 0.02)
    assert (tmp_path / "validate_tmd.png").stat().st_size > 10_000


def test_map_command_writes_netcdf_and_png(capsys, tmp_path):
    require_file(KOBE)
    import xarray as xr  # a core dependency

    path = tmp_path / "kobe5.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:501])
    out, png = tmp_path / "map.nc", tmp_path / "map.png"
    argv = [
        "map",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--x",
        "T_h=1.0:2.0:3",
        "--y",
        "eta_I=0:0.4:2",
        "--no-progress",
        "--json",
        "--out",
        str(out),
        "--plot",
        str(png),
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    ds = xr.open_dataset(out)
    assert ds["a_c_max_g"].dims == ("T_h", "eta_I")
    assert summary["min_a_c_max_g"] == pytest.approx(float(ds["a_c_max_g"].min()))
    assert "ref_isolated_a_c_max_g" in ds and summary["failed_points"] == 0
    assert png.stat().st_size > 10_000
    ds.close()


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["map", "--x", "T_h=0.5:3:4", "--y", "eta_I=0:0.5:3"],
            "--record PATH or --suite",
        ),
        (
            ["map", "--record", "r.txt", "--x", "T_h", "--y", "eta_I=0:1:3"],
            "NAME=START",
        ),
        (
            ["map", "--record", "r.txt", "--x", "T_h=3:0.5:4", "--y", "eta_I=0:1:3"],
            "STOP > START",
        ),
        (["frf", "--omega", "1:2"], "START:STOP:COUNT"),
    ],
)
def test_map_frf_bad_input(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_frf_json(capsys):
    argv = [
        "frf",
        "--omega",
        "2.5:3.5:2",
        "--system",
        "isolated",
        "--content",
        "c1",
        "--json",
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["isolated_resonance"] == pytest.approx(3.11, abs=0.02)
    assert len(got["systems"]["isolated"]["a_c_max_g"]) == 2


def test_frf_transient_measure(capsys):
    """`--measure transient --duration` is frequency_response(measure=...)."""
    argv = [
        "frf",
        "--omega",
        "2.5:3.5:2",
        "--system",
        "isolated",
        "--content",
        "c1",
        "--measure",
        "transient",
        "--duration",
        "4",
        "--json",
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)["systems"]["isolated"]["a_c_max_g"]
    ds = tj.frequency_response(
        tj.Structure.content("c1"),
        tj.Design(),
        [2.5, 3.5],
        systems=("isolated",),
        measure="transient",
        duration=4.0,
    )
    assert got == pytest.approx(np.asarray(ds["a_c_max_g"][0]).tolist(), rel=1e-12)
    assert main(argv[:-3] + ["--json"]) == 2  # transient needs a duration
    assert "needs the length of the run" in capsys.readouterr().err


def test_tune_json(capsys, tmp_path):
    require_file(KOBE)
    path = tmp_path / "kobe8.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:801])
    argv = [
        "tune",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--vary",
        "T_h",
        "--bounds",
        "T_h=1.0:2.5",
        "--starts",
        "2",
        "--json",
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert {"design", "a_c_max_g", "u2_norm", "converged"} <= set(got)
    assert 1.0 <= got["design"]["T_h"] <= 2.5
    # the optimum is no worse than a few designs on the same record
    rec = tj.read_one_column(path, 0.01, "cm/s2")
    s = tj.Structure.content("c2")
    for T in (1.0, 1.5, 2.0, 2.5):
        other = float(tj.peaks(s, tj.Design(T_h=T), rec).a_c_max_g)
        assert got["a_c_max_g"] <= other + 1e-9
    assert main(argv[:-1] + ["--vary", "T_x"]) == 2


# ------------------------------------------------------------ short records
@pytest.fixture(scope="module")
def syn3(tmp_path_factory):
    """The first 3 s of a synthetic record as a one-column file in cm/s^2."""
    rec = tj.synthetic_record(duration=3.0)
    path = tmp_path_factory.mktemp("rec") / "syn3.txt"
    np.savetxt(path, np.asarray(rec.accel) * 100.0)
    return path


def _rec_args(path):
    return ["--record", str(path), "--dt", "0.01", "--units", "cm/s2"]


def test_spectrum_text_json_and_plot(syn3, tmp_path, capsys):
    png = tmp_path / "sp.png"
    argv = ["spectrum", *_rec_args(syn3), "--periods", "0.1:2:4", "--plot", str(png)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "syn3.txt: 301 samples, dt = 0.01 s, PGA = 0.3500 g; zeta = 0.05" in out
    assert len([ln for ln in out.splitlines() if ln.startswith("   ")]) == 1 + 4
    assert f"wrote record and spectrum plot {png}" in out
    assert png.stat().st_size > 10_000
    assert main(["spectrum", *_rec_args(syn3), "--periods", "0.1:2:4", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["record"] == "syn3.txt" and len(got["spectrum"]) == 4
    sp = tj.response_spectrum(
        tj.read_one_column(syn3, 0.01, "cm/s2"), np.linspace(0.1, 2, 4)
    )
    assert got["spectrum"][2]["PSa_g"] == pytest.approx(float(sp.PSa_g[2]))


def test_map_plot_prints_its_path(syn3, tmp_path, capsys):
    png, nc = tmp_path / "m.png", tmp_path / "m.nc"
    argv = [
        "map",
        *_rec_args(syn3),
        "--x",
        "T_h=1:2:2",
        "--y",
        "eta_I=0:0.2:2",
        "--plot",
        str(png),
        "--out",
        str(nc),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"wrote map plot {png}" in out and f"wrote map (netCDF) {nc}" in out
    assert png.stat().st_size > 10_000 and nc.exists()


def test_map_suite(syn3, tmp_path, capsys, monkeypatch):
    from tunnel_jax.cli import _maps
    from tunnel_jax.ground import suites

    recs = [tj.synthetic_record(duration=2.0, seed=s, name=f"s{s}") for s in (1, 2)]
    monkeypatch.setattr(_maps, "_need_fema", lambda: None)
    monkeypatch.setattr(suites, "load_suite", lambda name: recs)
    png = tmp_path / "suite.png"
    argv = [
        "map",
        "--suite",
        "fema-p695-far-field",
        "--x",
        "T_h=1:2:2",
        "--y",
        "eta_I=0:0.2:2",
        "--plot",
        str(png),
        "--json",
    ]
    assert main(argv) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert summary["failed_points"] == 0
    assert f"wrote map plot {png}" in cap.err  # stdout stays JSON
    assert png.stat().st_size > 10_000


def test_frf_plot_prints_its_path(tmp_path, capsys):
    png = tmp_path / "frf.png"
    argv = [
        "frf",
        "--omega",
        "2.5:3.5:2",
        "--system",
        "isolated",
        "--content",
        "c1",
        "--plot",
        str(png),
    ]
    assert main(argv) == 0
    assert f"wrote frequency-response plot {png}" in capsys.readouterr().out
    assert png.stat().st_size > 10_000


def test_frf_progress_only_on_a_terminal(capsys, monkeypatch):
    argv = ["frf", "--omega", "2.5:3.5:2", "--system", "isolated", "--content", "c1"]
    assert main(argv) == 0
    assert capsys.readouterr().err == ""  # stderr is not a terminal here
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "tunnel-jax: frf: 2 frequencies x 1 system(s) (isolated)" in err
    assert "tunnel-jax: frf: done in" in err
    assert main([*argv, "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def _stub_figure(out, n, records, stage=None):
    out.write_bytes(b"png")


def test_figure_fig8_prints_both_files(tmp_path, capsys, monkeypatch):
    from tunnel_jax import figures

    def fig8(out, n, records, stage=None):
        (out.parent / "fig8a.png").write_bytes(b"a")
        out.write_bytes(b"b")

    monkeypatch.setitem(figures.FIGURES, "fig8", fig8)
    assert main(["figure", "fig8", "--out-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"wrote fig8 {tmp_path / 'fig8a.png'} (" in out
    assert f"wrote fig8 {tmp_path / 'fig8.png'} (" in out


def test_figure_stage_lines_on_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert (
        main(["figure", "fig2", "--out-dir", str(tmp_path), "--resolution", "2"]) == 0
    )
    assert "tunnel-jax: [1/1] fig2 ..." in capsys.readouterr().err
    assert (tmp_path / "fig2.png").stat().st_size > 10_000


def test_figure_all_with_an_empty_records_folder(tmp_path, capsys, monkeypatch):
    from tunnel_jax import figures

    records = tmp_path / "records"
    records.mkdir()
    for name in ("fig2", "fig7", "fig8", "fig9", "fig10"):  # no records needed
        monkeypatch.setitem(figures.FIGURES, name, _stub_figure)
    argv = ["figure", "all", "--records-dir", str(records), "--out-dir", str(tmp_path)]
    assert main(argv) == 2
    cap = capsys.readouterr()
    skipped = "fig11, fig12, fig13, fig14, fig15, fig16, fig17, fig18"
    assert f"records missing in {records}; skipping {skipped}" in cap.err
    assert cap.err.count("Get it: Kobe 1995") == 1  # said once, at the start
    assert "RSN 8123" in cap.err and "Parkfield 1966" in cap.err
    assert f"skipped for missing records: {skipped}" in cap.err
    for name in ("fig2", "fig7", "fig8", "fig9", "fig10"):
        assert f"{tmp_path / name}.png" in cap.out
    assert not (tmp_path / "fig12.png").exists()


def test_figure_one_missing_record_refused_at_once(tmp_path, capsys):
    assert main(["figure", "fig12", "--records-dir", str(tmp_path)]) == 2
    assert "the kobe record is not in" in capsys.readouterr().err


def test_simulate_prints_the_design(capsys):
    assert main(["simulate", "--harmonic", "3", "--set", "T_h=1.5"]) == 0
    out = capsys.readouterr().out
    assert "design used (all fields):" in out
    assert "T_h     = 1.5 s" in out and "u_y     = 0.2 m" in out
    assert "f64[]" not in out


def test_solver_failure_exit_code_3(capsys, monkeypatch):
    def fail(*a, **k):
        raise tj.SolverError("the step size collapsed at t = 1.2 s")

    monkeypatch.setattr(tj, "steady_state", fail)
    assert main(["simulate", "--harmonic", "3"]) == 3
    assert (
        "tunnel-jax: solver failed: the step size collapsed" in capsys.readouterr().err
    )


def test_tune_limit_u2_infeasible_exit_code_3(syn3, capsys):
    argv = [
        "tune",
        *_rec_args(syn3),
        "--vary",
        "T_h",
        "--bounds",
        "T_h=1.0:2.5",
        "--starts",
        "2",
        "--limit-u2",
        "1e-5",
    ]
    assert main(argv) == 3
    cap = capsys.readouterr()
    assert "feasible: False" in cap.out
    assert "no feasible design: u2/(2 l_x) <= 1e-05 cannot be met" in cap.err


def test_tune_pareto(syn3, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)  # stage lines on
    prefix = tmp_path / "front"
    argv = [
        "tune",
        *_rec_args(syn3),
        "--vary",
        "T_h",
        "--bounds",
        "T_h=1.0:2.5",
        "--starts",
        "1",
        "--pareto",
        str(prefix),
        "--pareto-points",
        "2",
    ]
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert f"wrote Pareto front (JSON) {prefix}.json" in cap.out
    assert (
        "tunnel-jax: tune: 1 starts over T_h (single over 1 record(s)) ..." in cap.err
    )
    assert "tunnel-jax: tune --pareto: sweeping the u2 limit (2 limits" in cap.err
    front = json.loads((tmp_path / "front.json").read_text())
    assert front["vary"] == ["T_h"] and len(front["front"]) == 2
    assert front["front"][1]["u2_norm"] <= front["front"][0]["u2_norm"] * (1 + 1e-3)
    assert main([*argv[:-2], "--pareto-points", "1"]) == 2
    assert "--pareto-points 1: need at least 2" in capsys.readouterr().err


def _fake_validation(monkeypatch, ok=True):
    from tunnel_jax.cli import _paper
    from tunnel_jax.validate import opensees as vo

    seen = {}

    def table(records, cases, substeps, progress):
        seen["cases"] = [c.name for c in cases]
        for c in cases:
            progress(c.name)
        return [
            {
                "case": c.name,
                "quantity": "a_c peak",
                "tunnel_jax": 1.0,
                "opensees": 1.0 if ok else 1.1,
                "rel_diff": 0.0 if ok else 0.1,
                "limit": 0.01,
                "ok": ok,
            }
            for c in cases
        ]

    monkeypatch.setattr(_paper, "_need_opensees", lambda: None)
    monkeypatch.setattr(vo, "validation_table", table)
    return seen


def test_validate_labels_cases_with_the_record_name(
    syn3, tmp_path, capsys, monkeypatch
):
    seen = _fake_validation(monkeypatch)
    monkeypatch.chdir(tmp_path)
    assert main(["validate", *_rec_args(syn3)]) == 0
    assert len(seen["cases"]) == 6
    assert all(n.endswith(", syn3.txt") for n in seen["cases"]), seen["cases"]
    assert "Kobe" not in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []  # no plot unless --plots-dir


def test_validate_disagreement_exit_code_4(syn3, capsys, monkeypatch):
    _fake_validation(monkeypatch, ok=False)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["validate", *_rec_args(syn3)]) == 4
    err = capsys.readouterr().err
    assert "tunnel-jax: validate [1/6] TMD benchmark c1, uncontrolled, syn3.txt" in err
    assert "validate: 6 comparison(s) outside the limits (peaks 1%, RMS 2%)" in err


# -------------------------------------------- labelled suites, windowed studies
def test_map_suite_labels_every_record(tmp_path, capsys, fema_p695):
    """`map --suite`: a row per record (RSN, component, dt, substeps) in JSON at
    full precision and in the text to 4 significant digits; no failed point."""
    argv = [
        "map",
        "--suite",
        "fema-p695-far-field",
        "--x",
        "T_h=1:2:2",
        "--y",
        "eta_I=0.1:0.2:2",
        "--json",
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    rows = got["records"]
    assert len(rows) == 44 and got["failed_points"] == 0 and not got["failed_records"]
    assert rows[20]["rsn"] == 900 and rows[20]["component"] == "YER270"
    assert rows[20]["dt"] == 0.02 and rows[20]["substeps"] == 2
    assert rows[0]["substeps"] == 1
    ds = tj.performance_map_suite(
        tj.Structure.content("c2"),
        tj.Design(),
        tj.fema_p695_far_field()[20:21],
        ("T_h", [1.0, 2.0]),
        ("eta_I", [0.1, 0.2]),
        progress=False,
    )
    # full precision: the suite's run (traced dt) and the map's agree to rounding
    assert rows[20]["min_a_c_max_g"] == pytest.approx(
        float(ds["min_a_c_max_g"][0]), rel=1e-13
    )
    assert main(argv[:-1]) == 0
    text = capsys.readouterr().out
    line = next(ln for ln in text.splitlines() if " YER270 " in ln)
    v = rows[20]["min_a_c_max_g"]
    assert f"{float(f'{v:.4g}'):g}" in line.split() and f"{v!r}" not in line


def test_windowed_tune_reports_the_full_records(tmp_path, capsys):
    """`tune --window`: the chosen design's peaks on the full record beside the
    windowed objective, and a warning when they differ by more than 5 %."""
    require_file(KOBE)
    path = tmp_path / "kobe.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:1501])  # 15 s; its peak comes after 4 s
    argv = [
        "tune",
        "--record",
        str(path),
        "--dt",
        "0.01",
        "--units",
        "cm/s2",
        "--vary",
        "T_h",
        "--bounds",
        "T_h=1.0:2.5",
        "--starts",
        "2",
        "--window",
        "4",
        "--json",
    ]
    assert main(argv) == 0
    cap = capsys.readouterr()
    got = json.loads(cap.out)
    full = got["full_records"]
    rec = tj.read_one_column(path, 0.01, "cm/s2")
    pk = tj.peaks(tj.Structure.content("c2"), tj.Design(T_h=got["design"]["T_h"]), rec)
    assert full["a_c_max_g"] == pytest.approx(float(pk.a_c_max_g), rel=1e-12)
    assert full["a_c_max_g_windowed"] == got["a_c_max_g"] and full["window_s"] == 4
    diff = full["a_c_max_g"] / got["a_c_max_g"] - 1
    assert full["relative_difference"] == pytest.approx(diff)
    assert abs(diff) > 0.05 and "the window changes the answer" in cap.err
    # a window as long as the record: same answer, no warning
    assert main(argv[:-2] + ["15", "--json"]) == 0
    cap = capsys.readouterr()
    assert abs(json.loads(cap.out)["full_records"]["relative_difference"]) < 1e-12
    assert "window changes" not in cap.err


def test_windowed_map_reruns_its_minimum_on_the_full_record(syn3, capsys):
    argv = [
        "map",
        *_rec_args(syn3),
        "--x",
        "T_h=1:2:3",
        "--y",
        "eta_I=0:0.2:2",
        "--window",
        "1.5",
        "--json",
    ]
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    full = got["full_records"]
    d = tj.Design(T_h=full["T_h"], eta_I=full["eta_I"])
    rec = tj.read_one_column(syn3, 0.01, "cm/s2")
    pk = tj.peaks(tj.Structure.content("c2"), d, rec)
    assert full["a_c_max_g"] == pytest.approx(float(pk.a_c_max_g), rel=1e-12)
    assert full["a_c_max_g_windowed"] == got["min_a_c_max_g"]


# ------------------------------------------------------------ start-up
ROOT = Path(tj.__file__).resolve().parents[1]  # this checkout's tunnel_jax first
HEAVY = ("jax", "jaxlib", "diffrax", "equinox", "matplotlib", "xarray")

_NO_JAX_SCRIPT = """
import contextlib, io, json, sys
from tunnel_jax.cli import build_parser, main
argvs = [["--version"], ["--help"], ["map", "--x"], ["tune", "--starts", "0"],
         ["simulate", "--system", "nope"], ["simulate", "--set", "T_h=abc"]]
sub = next(a for a in build_parser()._actions if hasattr(a, "choices") and
           isinstance(a.choices, dict))
argvs += [[name, "--help"] for name in sub.choices]
codes = {}
for argv in argvs:
    with contextlib.redirect_stdout(io.StringIO()), \\
         contextlib.redirect_stderr(io.StringIO()):
        try:
            codes[" ".join(argv)] = main(argv)
        except SystemExit as e:
            codes[" ".join(argv)] = e.code
print(json.dumps({"codes": codes, "modules": sorted(sys.modules)}))
"""


def test_help_version_and_argument_errors_import_no_jax():
    """`--version`, `--help` (of every command) and argument errors answer before
    JAX, numpy or matplotlib is imported: checked on `sys.modules` in a new process
    (benchmarks/cli_startup.py times them against `import jax, diffrax`)."""
    p = subprocess.run(
        [sys.executable, "-c", _NO_JAX_SCRIPT],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    got = json.loads(p.stdout)
    codes = got["codes"]
    assert len(codes) >= 6 + 14 and codes.pop("--version") == 0
    for argv in (
        "map --x",
        "tune --starts 0",
        "simulate --system nope",
        "simulate --set T_h=abc",
    ):
        assert codes.pop(argv) == 2, argv
    assert set(codes.values()) == {0}, codes  # every --help
    top = {m.split(".")[0] for m in got["modules"]}
    assert not top & {*HEAVY, "numpy"}, sorted(top & {*HEAVY, "numpy"})


def test_console_help_under_importtime_imports_no_jax():
    """`python -X importtime -m tunnel_jax.cli --help`: the list of every module the
    command imported has no JAX (nor diffrax, equinox, matplotlib, xarray)."""
    p = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "tunnel_jax.cli", "--help"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0 and "usage: tunnel-jax" in p.stdout
    names = {
        line.rsplit("|", 1)[-1].strip()
        for line in p.stderr.splitlines()
        if line.startswith("import time:")
    }
    assert "tunnel_jax.cli" in names and "argparse" in names  # the list is read
    assert not {n.split(".")[0] for n in names} & set(HEAVY)


def test_import_tunnel_jax_is_lazy_and_keeps_every_name():
    """`import tunnel_jax` imports no JAX; every name of `__all__` (and every
    subpackage) loads on first use; the static imports read by type checkers and
    griffe are the same names as the lazy table."""
    import ast

    code = (
        "import sys, tunnel_jax as tj; assert 'jax' not in sys.modules; "
        "tj.peaks; assert 'jax' in sys.modules; import tunnel_jax.solve as s; "
        "assert tj.peaks is s.peaks; print(len(tj.__all__))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert int(p.stdout) == len(tj.__all__) >= 97
    for name in tj.__all__:
        assert getattr(tj, name) is not None, name
    assert set(tj.__all__) <= set(dir(tj)) and "configure" in tj.__all__
    assert tj.runner.read_netcdf is not None and tj.figures.fig8 is not None
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        tj.nope  # noqa: B018
    tree = ast.parse(Path(tj.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If))  # if TYPE_CHECKING
    static = {a.name: n.module for n in block.body for a in n.names}
    assert static == tj._WHERE
    from importlib.metadata import version

    assert tj.__version__ == version("tunnel-jax")
