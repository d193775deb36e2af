import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import KOBE

import tunnel_jax as tj
from tunnel_jax.cli import main


def test_simulate_json_matches_library(capsys, tmp_path):
    if not KOBE.exists():
        pytest.skip("shared Kobe record missing")
    # the first 8 s of Kobe as a one-column cm/s^2 file
    path = tmp_path / "kobe8.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:801])
    argv = ["simulate", "--record", str(path), "--dt", "0.01", "--units", "cm/s2",
            "--set", "T_h=1.5", "--set", "beta=0.5", "--json", "--out",
            str(tmp_path / "th.csv")]  # fmt: skip
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert set(got) == {"a_c_max", "a_c_max_g", "u2_max", "u2_norm", "stroke_max",
                        "u_h_max"}  # fmt: skip
    rec = tj.read_one_column(path, 0.01, "cm/s2")
    d = tj.Design(T_h=1.5, beta=0.5)
    ref = tj.simulate(tj.Structure.content("c2"), d, rec).peaks
    assert got["a_c_max"] == pytest.approx(float(ref.a_c_max), rel=1e-9)
    assert got["u2_norm"] == pytest.approx(float(ref.u2_max) / 4.85, rel=1e-9)
    header = (tmp_path / "th.csv").read_text().splitlines()[0].split(",")
    assert {"t", "a_c", "u2", "u_h", "F_h", "z", "phi1"} <= set(header)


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
    cmd = [sys.executable, "-m", "tunnel_jax.cli", "demo", "--out-dir", str(tmp_path),
           "--resolution", "5"]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "isolated" in out.stdout and "hmdi" in out.stdout and "a_c/g" in out.stdout
    assert "min a_c/g" in out.stdout and "isolated frame without HMDI" in out.stdout
    assert "against isolation alone" in out.stdout
    assert "Design(T_is=2 s," in out.stdout
    for name in ("tunnel-jax-demo-map.png", "tunnel-jax-demo-time-histories.png"):
        png = tmp_path / name
        assert png.stat().st_size > 10_000
        assert f"wrote {'performance map' if 'map' in name else 'time histories'} {png}" in out.stdout
    assert out.stderr == ""  # not a terminal: no progress


def _has_opensees() -> bool:
    try:
        import openseespy.opensees  # noqa: F401
    except (ImportError, RuntimeError, OSError):  # RuntimeError: no BLAS/LAPACK
        return False
    return True


def test_validate_json(capsys, tmp_path):
    if not _has_opensees():
        pytest.skip("openseespy not installed or its library does not load")
    if not KOBE.exists():
        pytest.skip("shared Kobe record missing")
    path = tmp_path / "kobe6.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:601])
    argv = ["validate", "--record", str(path), "--dt", "0.01", "--units", "cm/s2",
            "--json", "--plots-dir", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["case"] for r in rows} >= {"HMDI hardening c2, Kobe"}
    for r in rows:
        assert set(r) == {"case", "quantity", "tunnel_jax", "opensees", "rel_diff"}
        assert r["rel_diff"] < (0.01 if r["quantity"].endswith("peak") else 0.02)
    assert (tmp_path / "validate_tmd.png").stat().st_size > 10_000


def test_map_command_writes_netcdf_and_png(capsys, tmp_path):
    if not KOBE.exists():
        pytest.skip("shared Kobe record missing")
    xr = pytest.importorskip("xarray")
    path = tmp_path / "kobe5.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:501])
    out, png = tmp_path / "map.nc", tmp_path / "map.png"
    argv = ["map", "--record", str(path), "--dt", "0.01", "--units", "cm/s2",
            "--x", "T_h=1.0:2.0:3", "--y", "eta_I=0:0.4:2", "--no-progress", "--json",
            "--out", str(out), "--plot", str(png)]  # fmt: skip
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
    argv = ["frf", "--omega", "2.5:3.5:2", "--system", "isolated", "--content", "c1",
            "--json"]  # fmt: skip
    assert main(argv) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["isolated_resonance"] == pytest.approx(3.11, abs=0.02)
    assert len(got["systems"]["isolated"]["a_c_max_g"]) == 2


def test_tune_json(capsys, tmp_path):
    if not KOBE.exists():
        pytest.skip("shared Kobe record missing")
    path = tmp_path / "kobe8.txt"
    np.savetxt(path, np.loadtxt(KOBE)[:801])
    argv = ["tune", "--record", str(path), "--dt", "0.01", "--units", "cm/s2",
            "--vary", "T_h", "--bounds", "T_h=1.0:2.5", "--starts", "2", "--json"]  # fmt: skip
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
