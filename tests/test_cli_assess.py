"""The assessment commands: target-spectrum, scale, ida, fragility (fast: short
synthetic records in a folder, few levels), and their bad input."""

import json

import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.cli import main


def _json(capsys):
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def records_dir(tmp_path_factory):
    """Eight short synthetic records (t, a in m/s^2) of different lengths."""
    d = tmp_path_factory.mktemp("records")
    for k in range(8):
        r = tj.synthetic_record(seed=k)
        n = 300 + 40 * k
        a = np.asarray(r.accel)[:n]
        t = np.arange(n) * float(r.dt)
        np.savetxt(d / f"syn{k}.csv", np.c_[t, a], delimiter=",")
    return d


def test_target_spectrum_ec8_json(capsys):
    rc = main(
        [
            "target-spectrum",
            "--code",
            "ec8",
            "--spectrum-type",
            "1",
            "--ground",
            "B",
            "--ag",
            "0.25",
            "--periods",
            "0.1,0.5,2.0",
            "--json",
        ]
    )
    assert rc == 0
    out = _json(capsys)
    assert out["T"] == [0.1, 0.5, 2.0]
    # S = 1.2, T_B = 0.15, T_C = 0.5, T_D = 2 s (EN 1998-1 Table 3.2)
    np.testing.assert_allclose(out["Sa_g"], [0.6, 0.75, 0.1875], rtol=1e-12)


def test_target_spectrum_asce7_json_and_plot(capsys, tmp_path):
    png = tmp_path / "t.png"
    rc = main(
        [
            "target-spectrum",
            "--code",
            "asce7",
            "--sds",
            "1.0",
            "--sd1",
            "0.6",
            "--tl",
            "8",
            "--periods",
            "0.1,0.5,2.0",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    np.testing.assert_allclose(_json(capsys)["Sa_g"], [0.9, 1.0, 0.3], rtol=1e-12)
    assert png.stat().st_size > 0


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--code", "nz", "--ag", "0.2"], "unknown code"),
        (["--code", "ec8", "--ground", "Z", "--ag", "0.2"], "ground"),
        (["--code", "ec8", "--spectrum-type", "3", "--ag", "0.2"], "spectrum_type"),
    ],
)
def test_target_spectrum_bad_input(capsys, argv, match):
    assert main(["target-spectrum", *argv]) == 2
    assert match in capsys.readouterr().err


def test_scale_a_records_dir(capsys, tmp_path, records_dir):
    nc, png = tmp_path / "suite.nc", tmp_path / "suite.png"
    rc = main(
        [
            "scale",
            "--records-dir",
            str(records_dir),
            "--code",
            "ec8",
            "--ground",
            "C",
            "--ag",
            "0.1",
            "--period-range",
            "0.4:4.0",
            "--records",
            "3",
            "--json",
            "--out",
            str(nc),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    out = _json(capsys)
    assert len(out["records"]) == 3 and out["period_range"] == [0.4, 4.0]
    assert set(out["records"][0]) >= {"name", "rsn", "component", "factor"}
    # the 90 % rule sits on its bound unless EN 1998-1 (4)(b) raised the factors
    c = {x["clause"]: x for x in out["clauses"]}
    assert out["mean_to_target_min"] >= 0.9 * (1 - 1e-9)
    b = c["EN 1998-1 3.2.3.1.2(4)(b)"]
    assert b["required"] == pytest.approx(0.1 * 1.15) == out["required_mean_pga_g"]
    assert b["ok"] is True and out["mean_pga_g"] >= 0.115 * (1 - 1e-9)
    if out["mean_pga_g"] > 0.115 * (1 + 1e-6):  # (b) did not bind: (c) does
        assert out["mean_to_target_min"] == pytest.approx(0.9, rel=1e-6)
    assert c["EN 1998-1 3.2.3.1.2(4)(a)"]["achieved"] == 3
    assert c["EN 1998-1 3.2.3.1.2(4)(c)"]["achieved"] == out["mean_to_target_min"]
    assert out["target_parameters"]["S"] == 1.15 and out["clauses_ok"] is True
    suite = tj.ground.ScaledSuite.load(nc)
    assert [r.name for r in suite.records] == [r["name"] for r in out["records"]]
    assert png.stat().st_size > 0


def test_scale_text_lists_every_clause(capsys, records_dir):
    rc = main(
        [
            "scale",
            "--records-dir",
            str(records_dir),
            "--code",
            "ec8",
            "--ground",
            "C",
            "--agR",
            "0.1",
            "--importance",
            "1.2",
            "--period-range",
            "0.4:4.0",
            "--records",
            "2",
        ]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "a_gR = 0.1 g, gamma_I = 1.2, a_g = 0.12 g" in cap.out
    assert "required a_g S = 0.138 g" in cap.out
    for k in "abc":
        assert f"EN 1998-1 3.2.3.1.2(4)({k})" in cap.out
    # 2 records < 3: (a) is not met, said on stdout and warned on stderr
    assert "at least 3 records: required 3, achieved 2: NOT MET" in cap.out
    assert "warning: EN 1998-1 3.2.3.1.2(4)(a) not met" in cap.err


@pytest.fixture(scope="module")
def ida_file(records_dir, tmp_path_factory):
    nc = tmp_path_factory.mktemp("ida") / "ida.nc"
    rc = main(
        [
            "ida",
            "--records-dir",
            str(records_dir),
            "--window",
            "3",
            "--im",
            "sa",
            "--period",
            "2.0",
            "--levels",
            "0.05:0.45:5",
            "--set",
            "psi=1",
            "--out",
            str(nc),
            "--json",
        ]
    )
    assert rc == 0
    return nc


def test_ida_writes_the_dataset(ida_file):
    ds = tj.runner.read_netcdf(ida_file)
    assert ds["a_c_max_g"].dims == ("record", "level")
    assert ds.sizes["record"] == 8 and ds.sizes["level"] == 5
    assert not ds["failed"].values.any()
    assert "T = 2 s" in ds.attrs["im_definition"]
    # psi = 1: linear, so the peaks scale with the factor
    unit = ds["a_c_max_g"].values / ds["factor"].values
    np.testing.assert_allclose(unit, unit[:, :1] * np.ones((1, 5)), rtol=1e-10)


def test_fragility_json_with_hazard(capsys, ida_file, tmp_path):
    ds = tj.runner.read_netcdf(ida_file)
    thr = float(np.median(ds["a_c_max_g"].values[:, 2]))
    hz = tmp_path / "hazard.csv"
    hz.write_text(
        "# Sa(2 s) g, annual rate\n0.01,0.1\n0.1,0.01\n0.5,0.0005\n1.0,1e-4\n"
    )
    png = tmp_path / "frag.png"
    rc = main(
        [
            "fragility",
            str(ida_file),
            "--limit",
            f"a_c_max_g={thr}",
            "--hazard",
            str(hz),
            "--n-boot",
            "50",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    out = _json(capsys)
    (ls,) = out["limit_states"]
    assert ls["quantity"] == "a_c_max_g" and ls["threshold"] == thr
    assert 0.05 < ls["median"] < 0.45 and ls["beta"] > 0
    lo, hi = ls["median_ci"]
    assert lo <= ls["median"] <= hi
    assert 0 < out["annual_rate"][0] < 0.1
    assert png.stat().st_size > 0


def test_fragility_bad_input(capsys, ida_file, tmp_path):
    assert main(["fragility", str(ida_file), "--limit", "nope=0.3"]) == 2
    assert "'nope' is unknown" in capsys.readouterr().err
    hz = tmp_path / "bad.csv"
    hz.write_text("0.1 0.01\n0.2 0.02\n")
    rc = main(
        ["fragility", str(ida_file), "--limit", "a_c_max_g=0.1", "--hazard", str(hz)]
    )
    assert rc == 2
    assert "non-monotone" in capsys.readouterr().err


def test_fragility_reports_both_fits_and_refuses_a_limit_out_of_range(capsys, ida_file):
    ds = tj.runner.read_netcdf(ida_file)
    thr = float(np.median(ds["a_c_max_g"].values[:, 2]))
    rc = main(
        [
            "fragility",
            str(ida_file),
            "--limit",
            f"a_c_max_g={thr}",
            "--n-boot",
            "30",
            "--json",
        ]
    )
    assert rc == 0
    (ls,) = _json(capsys)["limit_states"]
    assert ls["method"] == "capacities"
    assert ls["median"] == ls["capacities"]["median"]
    assert ls["stripes"]["median"] > 0 and len(ls["capacity"]) == 8
    # the per-record capacities, by hand: linear interpolation between levels
    im, v = ds["level"].values, ds["a_c_max_g"].values
    for i in range(8):
        j = int(np.argmax(v[i] > thr)) if (v[i] > thr).any() else None
        if j is None:
            assert ls["censored"][i] and ls["capacity"][i] == im[-1]
        elif j > 0:
            hand = im[j - 1] + (thr - v[i, j - 1]) / (v[i, j] - v[i, j - 1]) * (
                im[j] - im[j - 1]
            )
            assert ls["capacity"][i] == pytest.approx(hand, rel=1e-12)
    # text: the other fit is printed beside
    assert (
        main(
            [
                "fragility",
                str(ida_file),
                "--limit",
                f"a_c_max_g={thr}",
                "--n-boot",
                "30",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "(capacities)" in out and "stripes: median" in out
    # a threshold in the wrong unit: refused with the range, exit 2, one line
    assert main(["fragility", str(ida_file), "--limit", "a_c_max_g=30"]) == 2
    err = capsys.readouterr().err
    lo, hi = np.nanmin(v), np.nanmax(v)
    assert "no point of the IDA reaches it" in err
    assert f"spans {lo:.4g} g .. {hi:.4g} g" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--im", "pgv", "--levels", "0.1,0.2"], "im = 'pgv' is unknown"),
        (["--levels", "0.3,0.2"], "strictly increasing"),
    ],
)
def test_ida_bad_input(capsys, records_dir, argv, match):
    rc = main(["ida", "--records-dir", str(records_dir), "--window", "1", *argv])
    assert rc == 2
    assert match in capsys.readouterr().err


@pytest.fixture(scope="module")
def scaled_file(records_dir, tmp_path_factory):
    nc = tmp_path_factory.mktemp("scaled") / "suite.nc"
    rc = main(
        [
            "scale",
            "--records-dir",
            str(records_dir),
            "--code",
            "ec8",
            "--ground",
            "C",
            "--ag",
            "0.1",
            "--period-range",
            "0.4:4.0",
            "--records",
            "3",
            "--out",
            str(nc),
        ]
    )
    assert rc == 0
    return nc


def test_map_on_a_scaled_suite_uses_the_code_rule(capsys, records_dir, scaled_file):
    rc = main(
        [
            "map",
            "--scaled",
            str(scaled_file),
            "--records-dir",
            str(records_dir),
            "--x",
            "T_h=1.0:2.0:2",
            "--y",
            "eta_I=0.1:0.3:2",
            "--json",
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    # 3 records < 7: EN 1998-1 4.3.3.4.3 takes the most unfavourable
    assert out["combination"] == "worst" and "4.3.3.4.3" in out["combination_rule"]
    assert out["min_a_c_max_g_combined"] == pytest.approx(
        out["min_a_c_max_g_max_over_records"]
    )


def test_tune_on_a_scaled_suite_uses_the_code_rule(capsys, records_dir, scaled_file):
    rc = main(
        [
            "tune",
            "--scaled",
            str(scaled_file),
            "--records-dir",
            str(records_dir),
            "--window",
            "1.5",
            "--starts",
            "1",
            "--json",
        ]
    )
    assert rc in (0, 3)
    out = json.loads(capsys.readouterr().out)
    assert out["objective"] == "worst"
    assert "most unfavourable" in out["combination_rule"]
    assert (
        main(
            [
                "tune",
                "--scaled",
                str(scaled_file),
                "--records-dir",
                str(records_dir),
                "--objective",
                "mean",
            ]
        )
        == 2
    )


def test_fragility_compares_designs_on_one_plot(capsys, ida_file, tmp_path):
    png = tmp_path / "compare.png"
    rc = main(
        [
            "fragility",
            str(ida_file),
            str(ida_file),
            "--limit",
            "a_c_max_g=0.05",
            "--n-boot",
            "20",
            "--json",
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    out = _json(capsys)
    assert len(out["designs"]) == 2 and out["designs"][0]["system"] == "hmdi"
    assert png.stat().st_size > 0


@pytest.fixture(scope="module")
def wrong_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("wrong")
    (d / "img.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)
    (d / "notes.txt").write_text("hello\n")
    return d


@pytest.mark.parametrize(
    "argv, file, what, expected",
    [
        (
            ["fragility", "{f}", "--limit", "a_c_max_g=0.3"],
            "img.png",
            "a PNG image",
            "not an IDA",
        ),
        (
            ["fragility", "{f}", "--limit", "a_c_max_g=0.3"],
            "notes.txt",
            "a text file",
            "not an IDA",
        ),
        (
            ["fragility", "{f}", "--limit", "a_c_max_g=0.3"],
            "SCALED",
            "a scaled suite",
            "not an IDA",
        ),
        (
            [
                "map",
                "--scaled",
                "{f}",
                "--records-dir",
                "{r}",
                "--x",
                "T_h=1:2:2",
                "--y",
                "eta_I=0.1:0.2:2",
            ],
            "img.png",
            "a PNG image",
            "not a scaled suite",
        ),
        (
            [
                "map",
                "--scaled",
                "{f}",
                "--records-dir",
                "{r}",
                "--x",
                "T_h=1:2:2",
                "--y",
                "eta_I=0.1:0.2:2",
            ],
            "IDA",
            "a tunnel-jax ida file",
            "not a scaled suite",
        ),
        (
            ["tune", "--scaled", "{f}", "--records-dir", "{r}"],
            "notes.txt",
            "a text file",
            "not a scaled suite",
        ),
        (
            ["fragility", "IDA", "--limit", "a_c_max_g=0.3", "--hazard", "{f}"],
            "img.png",
            "a PNG image",
            "not a two-column text table",
        ),
    ],
)
def test_every_wrong_file_is_one_line_and_exit_2(
    capsys,
    wrong_files,
    records_dir,
    scaled_file,
    ida_file,
    argv,
    file,
    what,
    expected,
):
    f = {"SCALED": scaled_file, "IDA": ida_file}.get(file, wrong_files / file)
    argv = [a.format(f=f, r=records_dir) if a != "IDA" else str(ida_file) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(f) in err and what in err and expected in err


@pytest.mark.parametrize(
    "name, partial", [("ida.zarr", "ida.zarr"), ("ida.nc", "ida.nc.partial.zarr")]
)
def test_ctrl_c_is_one_line_exit_130_and_keeps_the_store(
    capsys, monkeypatch, records_dir, tmp_path, name, partial
):
    out = tmp_path / name
    kept = tmp_path / partial

    def interrupted(*args, **kwargs):
        kept.mkdir()  # the partial store the runner leaves
        raise KeyboardInterrupt

    monkeypatch.setattr(tj, "ida", interrupted)
    rc = main(
        [
            "ida",
            "--records-dir",
            str(records_dir),
            "--levels",
            "0.1,0.2",
            "--out",
            str(out),
        ]
    )
    assert rc == 130
    err = capsys.readouterr().err.strip()
    assert err.splitlines() == [err]
    assert err.startswith("tunnel-jax: interrupted") and str(kept) in err
    assert "resume" in err and kept.exists()


def test_ida_scaled_takes_the_records_from_the_scaled_file(capsys, scaled_file):
    # no --suite, no --records-dir: the source is read from the suite file
    suite = tj.ground.ScaledSuite.load(scaled_file)
    assert "records_dir" in suite.source
    rc = main(
        [
            "ida",
            "--scaled",
            str(scaled_file),
            "--window",
            "1",
            "--im",
            "pga",
            "--levels",
            "0.1,0.2",
            "--json",
        ]
    )
    assert rc == 0
    assert _json(capsys)["records"] == len(suite.records) == 3


def test_records_dir_with_at2_and_v2a(capsys, shared_records, tmp_path):
    import shutil

    from tunnel_jax.cli._assess import load_records

    v2a = "ALT_christchurch_2016-02-14_REHS_geonet.V2A"
    at2 = "ALT_parkfield_cholame5_085_RSN30.AT2"
    for n in (v2a, at2):
        shutil.copy(shared_records / n, tmp_path / n)  # a scratch folder, not the repo

    def names(**kw):
        import argparse

        a = argparse.Namespace(
            suite=None,
            records_dir=str(tmp_path),
            dt=None,
            units=None,
            window=None,
            component=None,
        )
        for k, v in kw.items():
            setattr(a, k, v)
        return [r.name for r in load_records(a)]

    # without --component: both horizontals of the V2A (not "Up"), and the AT2
    assert names() == [f"{v2a} [N00E]", f"{v2a} [N90W]", at2]
    assert names(component="N90W") == [f"{v2a} [N90W]", at2]
    rc = main(
        [
            "ida",
            "--records-dir",
            str(tmp_path),
            "--component",
            "N00E",
            "--window",
            "20",
            "--im",
            "pga",
            "--levels",
            "0.1,0.2",
            "--json",
        ]
    )
    assert rc == 0 and _json(capsys)["records"] == 2
    assert (
        main(
            [
                "ida",
                "--records-dir",
                str(tmp_path),
                "--component",
                "E",
                "--window",
                "1",
                "--levels",
                "0.1,0.2",
            ]
        )
        == 2
    )
    assert "component 'E' not found; available: N00E, N90W, Up" in (
        capsys.readouterr().err
    )


def test_hazard_curve_command(capsys, tmp_path):
    out = tmp_path / "curve.csv"
    assert main(["hazard-curve", "--k0", "5.7e-5", "--k", "3", "--out", str(out)]) == 0
    assert "wrote hazard curve" in capsys.readouterr().out
    curve = tj.assess.read_hazard_curve(out)
    assert curve.im.size == 60
    np.testing.assert_allclose(curve.rate, 5.7e-5 * curve.im**-3.0, rtol=1e-9)
    assert (
        main(
            [
                "hazard-curve",
                "--k0",
                "1e-4",
                "--k",
                "2",
                "--im",
                "0.2,0.1",
                "--out",
                str(out),
            ]
        )
        == 2
    )
    assert "increasing" in capsys.readouterr().err
