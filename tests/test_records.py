"""Record readers (tunnel_jax.ground.records) and the synthetic Kanai-Tajimi record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tunnel_jax import G_RECORD, ParameterError, Record
from tunnel_jax.ground._motion import synthetic_record
from tunnel_jax.ground.records import (
    RecordFormatError,
    read_at2,
    read_csv,
    read_one_column,
    read_record,
    read_v2a,
    v2a_components,
)


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"
AT2 = "ALT_parkfield_cholame5_085_RSN30.AT2"
V2A = "ALT_christchurch_2016-02-14_REHS_geonet.V2A"

# Skips locally, fails under CI (tests/conftest.py, `require`).
needs_records = pytest.mark.usefixtures("shared_records")


def _pga_g(record: Record) -> float:
    return float(np.max(np.abs(np.asarray(record.accel)))) / G_RECORD


def _check(record: Record, npts: int, dt: float, pga_g: float) -> None:
    assert isinstance(record, Record)
    assert record.n == npts
    assert float(record.dt) == pytest.approx(dt, rel=1e-12)
    assert abs(_pga_g(record) - pga_g) < 5e-5, _pga_g(record)


# --------------------------------------------------------------------------------------
# (a) The shared real records


@needs_records
@pytest.mark.parametrize(
    "file, units, pga_g",
    [
        ("kobe_takarazuka_000.slammer_full_cmps2.txt", "cm/s2", 0.6934),
        ("kobe_takarazuka_090.slammer_full_cmps2.txt", "gal", 0.6936),
        ("parkfield_cholame2_065.slammer_g.txt", "g", 0.4759),
    ],
)
def test_one_column_records(file, units, pga_g):
    path = RECORDS / file
    record = read_one_column(path, 0.01, units)
    npts = 4166 if "parkfield" in file else 4096
    _check(record, npts, 0.01, pga_g)
    assert record.name == file
    again = read_record(path, dt=0.01, units=units)
    np.testing.assert_array_equal(np.asarray(again.accel), np.asarray(record.accel))


@needs_records
def test_kobe_peak_time():
    record = read_one_column(
        RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt", 0.01, "cm/s2"
    )
    a = np.asarray(record.accel)
    k = int(np.argmax(np.abs(a)))
    assert a[k] < 0 and k * 0.01 == pytest.approx(6.01)


@needs_records
def test_at2_record():
    record = read_at2(RECORDS / AT2)
    _check(record, 4402, 0.01, 0.4438)
    assert record.name == AT2
    assert read_record(RECORDS / AT2).sha256() == record.sha256()


@needs_records
@pytest.mark.parametrize(
    "component, pga_g, header_peak_mm",
    [("N00E", 0.1608, 1576.7), ("N90W", 0.1513, 1483.5), ("Up", 0.0611, 598.8)],
)
def test_v2a_record(component, pga_g, header_peak_mm):
    record = read_v2a(RECORDS / V2A, component)
    _check(record, 8192, 0.02, pga_g)
    # The peak stated in the block header (mm/s^2, one decimal).
    assert _pga_g(record) * G_RECORD * 1e3 == pytest.approx(header_peak_mm, abs=0.06)
    assert component in record.name and V2A in record.name
    lower = read_record(RECORDS / V2A, component=component.lower())
    assert lower.sha256() == record.sha256()


@needs_records
def test_v2a_components_and_unknown():
    assert v2a_components(RECORDS / V2A) == ["N00E", "N90W", "Up"]
    with pytest.raises(RecordFormatError, match=r"'N45E' not found.*N00E, N90W, Up"):
        read_v2a(RECORDS / V2A, "N45E")
    with pytest.raises(RecordFormatError, match="needs a component"):
        read_record(RECORDS / V2A)


@needs_records
def test_v2a_truncated(tmp_path):
    lines = (RECORDS / V2A).read_text().splitlines()
    path = tmp_path / "cut.V2A"
    path.write_text("\n".join(lines[:-30]) + "\n")
    with pytest.raises(RecordFormatError) as info:
        read_v2a(path, "N00E")  # a good block, but the file is incomplete
    msg = str(info.value)
    assert "cut.V2A" in msg and "truncated" in msg and "Up displacement" in msg


# --------------------------------------------------------------------------------------
# (b) Bad files


def _at2_text(values, header4="NPTS=   {n}, DT=   .0100 SEC,", per_line=5):
    head = ["PEER NGA STRONG MOTION DATABASE RECORD", "Test record", "UNITS OF G"]
    head.append(header4.format(n=len(values)))
    rows = [
        "".join(f"{v:15.7E}" for v in values[i : i + per_line])
        for i in range(0, len(values), per_line)
    ]
    return "\n".join(head + rows) + "\n"


def _msg(info) -> str:
    return str(info.value)


@needs_records
def test_truncated_at2(tmp_path):
    lines = (RECORDS / AT2).read_text().splitlines()
    path = tmp_path / "short.AT2"
    path.write_text("\n".join(lines[:-3]) + "\n")
    with pytest.raises(RecordFormatError) as info:
        read_at2(path)
    msg = _msg(info)
    assert "short.AT2" in msg
    assert "expected NPTS=4402 values, found 4390" in msg
    assert f"line {len(lines) - 3}" in msg


def test_at2_too_many_values(tmp_path):
    path = tmp_path / "long.AT2"
    path.write_text(_at2_text([0.1] * 10).replace("NPTS=   10", "NPTS=   8"))
    with pytest.raises(RecordFormatError, match="expected NPTS=8 values, found 10"):
        read_at2(path)


@pytest.mark.parametrize(
    "header",
    [
        "NPTS= {n}, DT= .0100 SEC",
        "NPTS=  {n}, DT=   .01000 SEC,",
        "npts={n} dt=0.01 sec",
        "{n}    .0100    NPTS, DT",
        "NPTS = {n} , DT = 1.0E-02 SEC",
    ],
)
def test_at2_header_spellings(tmp_path, header):
    values = np.linspace(-0.2, 0.3, 13)
    path = tmp_path / "ok.at2"
    path.write_text(_at2_text(values, header4=header, per_line=4))
    record = read_record(path)
    assert record.n == 13 and float(record.dt) == pytest.approx(0.01)
    np.testing.assert_allclose(np.asarray(record.accel), values * G_RECORD, rtol=1e-6)


@pytest.mark.parametrize(
    "header, missing",
    [("DT= .0100 SEC", "NPTS"), ("NPTS= {n}", "DT"), ("", "NPTS")],
)
def test_at2_missing_header_field(tmp_path, header, missing):
    path = tmp_path / "nohead.AT2"
    path.write_text(_at2_text([0.1, 0.2, 0.3], header4=header))
    with pytest.raises(RecordFormatError) as info:
        read_at2(path)
    msg = _msg(info)
    assert "nohead.AT2" in msg and "line 4" in msg and f"missing {missing}" in msg


def test_at2_nan_value(tmp_path):
    text = _at2_text([0.01 * i for i in range(20)]).splitlines()
    text[6] = text[6].replace(text[6].split()[2], "NaN")  # line 7
    path = tmp_path / "nan.AT2"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(RecordFormatError) as info:
        read_at2(path)
    msg = _msg(info)
    assert "nan.AT2" in msg and "line 7" in msg and "NaN" in msg


@pytest.mark.parametrize("bad", ["inf", "-Infinity"])
def test_one_column_infinite(tmp_path, bad):
    path = tmp_path / "inf.txt"
    path.write_text(f"0.1\n0.2\n{bad}\n0.3\n")
    with pytest.raises(RecordFormatError) as info:
        read_one_column(path, 0.01, "g")
    msg = _msg(info)
    assert "inf.txt" in msg and "line 3" in msg and "not finite" in msg


def test_non_numeric_token(tmp_path):
    path = tmp_path / "word.txt"
    path.write_text("0.1\n0.2\n0.3x\n")
    with pytest.raises(RecordFormatError) as info:
        read_one_column(path, 0.01, "g")
    msg = _msg(info)
    assert "word.txt" in msg and "line 3" in msg and "'0.3x' is not a number" in msg

    at2 = tmp_path / "word.AT2"
    at2.write_text(_at2_text([0.1] * 7).replace("1.0000000E-01", "abc", 1))
    with pytest.raises(RecordFormatError, match=r"word\.AT2, line 5: 'abc' is not a"):
        read_at2(at2)


def test_one_column_rejects_two_columns(tmp_path):
    path = tmp_path / "two.txt"
    path.write_text("0.0 0.1\n0.01 0.2\n")
    with pytest.raises(
        RecordFormatError, match=r"two\.txt, line 1: expected one value"
    ):
        read_one_column(path, 0.01, "g")


def test_csv_non_uniform_time(tmp_path):
    path = tmp_path / "jitter.csv"
    rows = ["t,a"] + [f"{0.01 * i:.4f},{0.1 * i}" for i in range(10)]
    rows[6] = "0.0510,0.5"  # line 7: sample 5 at 0.051 s instead of 0.05 s
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(RecordFormatError) as info:
        read_csv(path)
    msg = _msg(info)
    assert "jitter.csv" in msg and "line 7" in msg and "non-uniform time step" in msg


def test_csv_bad_rows(tmp_path):
    path = tmp_path / "cols.csv"
    path.write_text("time,accel\n0,1\n0.01,2,3\n")
    with pytest.raises(RecordFormatError, match=r"cols\.csv, line 3: expected 2 col"):
        read_csv(path)
    path.write_text("time,accel\n0,1\nt2,a2\n")  # a second header line
    with pytest.raises(RecordFormatError, match=r"line 3: 't2' is not a number"):
        read_csv(path)
    path.write_text("0,1\n0.01,nan\n")
    with pytest.raises(RecordFormatError, match=r"line 2: value 'nan' is not finite"):
        read_csv(path)
    path.write_text("0,1\n0,2\n")
    with pytest.raises(RecordFormatError, match="time does not increase"):
        read_csv(path)


@pytest.mark.parametrize("text", ["", "\n\n   \n"])
@pytest.mark.parametrize(
    "reader",
    [
        lambda p: read_at2(p),
        lambda p: read_csv(p),
        lambda p: read_one_column(p, 0.01, "g"),
        lambda p: read_v2a(p, "N00E"),
    ],
)
def test_empty_file(tmp_path, text, reader):
    path = tmp_path / "blank.dat"
    path.write_text(text)
    with pytest.raises(RecordFormatError) as info:
        reader(path)
    assert "blank.dat" in _msg(info) and "empty" in _msg(info)


def test_too_few_samples(tmp_path):
    path = tmp_path / "one.txt"
    path.write_text("0.1\n")
    with pytest.raises(RecordFormatError, match=r"one\.txt: found 1 sample"):
        read_one_column(path, 0.01, "g")


@pytest.mark.parametrize("units", ["ft/s2", "", "G-force"])
def test_unknown_units(tmp_path, units):
    path = tmp_path / "units.txt"
    path.write_text("0.1\n0.2\n")
    with pytest.raises(RecordFormatError) as info:
        read_one_column(path, 0.01, units)
    msg = _msg(info)
    assert "units.txt" in msg and f"unknown units {units!r}" in msg and "cm/s2" in msg
    with pytest.raises(RecordFormatError, match="unknown units"):
        read_csv(path, units=units)


@pytest.mark.wrong_types
@pytest.mark.parametrize("dt", [0.0, -0.01, float("nan"), None])
def test_bad_dt(tmp_path, dt):
    path = tmp_path / "dt.txt"
    path.write_text("0.1\n0.2\n")
    with pytest.raises(ParameterError, match=r"dt\.txt: dt = .* must be > 0"):
        read_one_column(path, dt, "g")


def test_read_record_arguments(tmp_path):
    txt = tmp_path / "a.txt"
    txt.write_text("0.1\n0.2\n")
    with pytest.raises(ParameterError, match="needs dt and units"):
        read_record(txt)
    with pytest.raises(ParameterError, match="needs units"):
        read_record(txt, dt=0.01)
    csv = tmp_path / "a.csv"
    csv.write_text("0,1\n0.5,2\n")
    with pytest.raises(ParameterError, match="dt=0.01 does not apply"):
        read_record(csv, dt=0.01)
    with pytest.raises(ParameterError, match="fmt='wav'"):
        read_record(csv, fmt="wav")
    assert read_record(txt, fmt="One_Column", dt=0.1, units="g").n == 2
    with pytest.raises(RecordFormatError, match=r"a\.txt, line 1: expected 2 col"):
        read_record(txt, fmt="csv")


def test_missing_file(tmp_path):
    with pytest.raises(RecordFormatError, match="nothere.AT2.*cannot be read"):
        read_at2(tmp_path / "nothere.AT2")


# --------------------------------------------------------------------------------------
# A tiny V2A written here: fixed fields that touch, lower-case component names


def _v2a_block(component: str, acc: np.ndarray, dt: float) -> list[str]:
    n = acc.shape[0]
    text = [f"text header line {i + 1}" for i in range(16)]
    text[12] = f"Component {component}  Test Axis"
    ints = [" " * 80] * 4
    ints[3] = "".join(f"{v:8d}" for v in (1, 1, 1, n, n, n, 0, 0, 0, 0))
    reals = ["".join(f"{0.0:8.1f}" for _ in range(10))] * 6
    reals[2] = "".join(f"{v:8.4f}" for v in (0, 0, 0, (n - 1) * dt, 0.005, dt, 0, 0))
    data = []
    for series in (acc, acc / 10, acc / 100):
        data += [
            "".join(f"{v:8.1f}" for v in series[i : i + 10]) for i in range(0, n, 10)
        ]
    return text + ints + reals + data


def test_tiny_v2a(tmp_path):
    acc_x = np.array([-12345.6, -1234.5, 0.0, 5.5, 7.3, 1.0] * 4)
    acc_z = np.arange(23, dtype=float)
    lines = _v2a_block("N45E", acc_x, 0.005) + _v2a_block("UP", acc_z, 0.005)
    path = tmp_path / "tiny.v2a"
    path.write_text("\n".join(lines) + "\n")
    assert "1.0-12345.6" in path.read_text()  # no space between the fields
    assert v2a_components(path) == ["N45E", "UP"]
    x = read_record(path, component="n45e")
    np.testing.assert_allclose(np.asarray(x.accel), np.round(acc_x, 1) * 1e-3)
    assert float(x.dt) == 0.005 and x.name == "tiny.v2a [N45E]"
    z = read_v2a(path, "Up")
    np.testing.assert_allclose(np.asarray(z.accel), acc_z * 1e-3)

    bad = list(lines)
    bad[26 + 1] = bad[26 + 1][:16] + "  oops  " + bad[26 + 1][24:]  # line 28
    path.write_text("\n".join(bad) + "\n")
    with pytest.raises(RecordFormatError, match=r"tiny\.v2a, line 28: 'oops'"):
        read_v2a(path, "UP")


# --------------------------------------------------------------------------------------
# (c) Round trips


UNIT_FACTORS = {
    "g": G_RECORD,
    "m/s2": 1.0,
    "m/s^2": 1.0,
    "cm/s2": 0.01,
    "cm/s^2": 0.01,
    "gal": 0.01,
    "mm/s2": 0.001,
    "mm/s^2": 0.001,
}


def _signal(n: int = 257) -> np.ndarray:
    t = np.arange(n) * 0.005
    return 3.0 * np.sin(2 * np.pi * 1.7 * t) * np.exp(-0.2 * t)  # m/s^2


@pytest.mark.parametrize("units, factor", UNIT_FACTORS.items())
def test_one_column_round_trip(tmp_path, units, factor):
    a = _signal()
    path = tmp_path / "one.txt"
    np.savetxt(path, a / factor, fmt="%.17g")
    record = read_one_column(path, 0.005, units)
    assert record.n == a.shape[0] and float(record.dt) == 0.005
    np.testing.assert_allclose(np.asarray(record.accel), a, rtol=1e-13, atol=1e-15)
    upper = read_record(path, dt=0.005, units=units.upper())
    np.testing.assert_allclose(np.asarray(upper.accel), a, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("units, factor", UNIT_FACTORS.items())
@pytest.mark.parametrize(
    "sep, header", [(",", "time_s,accel"), ("  ", None), ("\t", "")]
)
def test_csv_round_trip(tmp_path, units, factor, sep, header):
    a = _signal()
    t = 12.5 + np.arange(a.shape[0]) * 0.005  # the start time is dropped
    rows = [f"{ti:.6f}{sep}{ai / factor:.17g}" for ti, ai in zip(t, a, strict=True)]
    rows.insert(3, "# a comment line")
    rows[10] += "   # trailing comment"
    if header is not None:
        rows.insert(0, header if header else "# only comments before the data")
    path = tmp_path / "rec.csv"
    path.write_text("\n".join(rows) + "\n\n")
    record = read_csv(path, units=units)
    assert record.n == a.shape[0] and record.name == "rec.csv"
    assert float(record.dt) == pytest.approx(0.005, rel=1e-9)
    assert float(record.times[0]) == 0.0
    np.testing.assert_allclose(np.asarray(record.accel), a, rtol=1e-13, atol=1e-15)


def test_csv_default_units_and_dispatch(tmp_path):
    path = tmp_path / "r.CSV"
    path.write_text("t a\n0 1.5\n0.02 -2.5\n0.04 0.5\n")
    record = read_record(path)
    np.testing.assert_array_equal(np.asarray(record.accel), [1.5, -2.5, 0.5])
    assert float(record.dt) == pytest.approx(0.02)
    assert float(read_record(path, units="g").pga) == pytest.approx(2.5 * G_RECORD)


# --------------------------------------------------------------------------------------
# (d) Synthetic Kanai-Tajimi record


def test_synthetic_defaults():
    record = synthetic_record()
    a = np.asarray(record.accel)
    assert record.name == "synthetic-KT (seed 0)"
    assert record.n == 2001 and float(record.dt) == 0.01
    assert float(record.duration) == pytest.approx(20.0)
    assert np.max(np.abs(a)) == 0.35 * G_RECORD
    assert a[0] == 0.0 and a[-1] == 0.0
    # The envelope is (t / t_rise)^2 = 0.01 at 0.2 s.
    assert np.max(np.abs(a[:20])) < 1e-2 * np.max(np.abs(a))  # first 0.2 s
    assert np.max(np.abs(a[-20:])) < 1e-2 * np.max(np.abs(a))  # last 0.2 s
    # Baseline corrected: the ground ends at rest (trapezoidal integration).
    v = np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1])) * 0.01])
    d = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1])) * 0.01])
    assert abs(v[-1]) < 1e-10 * np.max(np.abs(v))
    assert abs(d[-1]) < 1e-8 * np.max(np.abs(d))


def test_synthetic_seeded():
    a0 = np.asarray(synthetic_record(seed=3).accel)
    a1 = np.asarray(synthetic_record(seed=3).accel)
    b = np.asarray(synthetic_record(seed=4).accel)
    np.testing.assert_array_equal(a0, a1)
    assert np.max(np.abs(a0 - b)) > 0.1 * np.max(np.abs(a0))
    assert synthetic_record(seed=4).name == "synthetic-KT (seed 4)"
    assert synthetic_record(seed=4, name="demo").name == "demo"


@pytest.mark.parametrize(
    "kwargs, n",
    [
        (dict(duration=12.5, dt=0.005), 2501),
        (dict(duration=7.0, dt=0.02, t_rise=1.0, t_strong=3.0), 351),
        (dict(duration=0.3, dt=0.01, t_rise=0.1, t_strong=0.0, decay=0.0), 31),
    ],
)
def test_synthetic_sizes(kwargs, n):
    pga = 2.0
    record = synthetic_record(pga=pga, **kwargs)
    a = np.asarray(record.accel)
    assert record.n == n and float(record.dt) == kwargs["dt"]
    assert float(record.duration) == pytest.approx(kwargs["duration"])
    assert np.max(np.abs(a)) == pga and float(record.pga) == pga
    assert a[0] == 0.0 and a[-1] == 0.0


@pytest.mark.parametrize("f_g, zeta_g", [(2.5, 0.6), (5.0, 0.3)])
def test_synthetic_spectrum_peaks_near_site_frequency(f_g, zeta_g):
    # Fourier amplitude of the 40 s strong phase, averaged over 6 seeds and
    # smoothed over +-0.5 Hz; the Kanai-Tajimi amplitude peaks near (just below)
    # f_g, at 0.82 f_g for zeta_g = 0.6.
    t_rise, t_strong, dt = 2.0, 40.0, 0.01
    i0, i1 = int(t_rise / dt), int((t_rise + t_strong) / dt)
    power = 0.0
    for seed in range(6):
        record = synthetic_record(
            duration=46.0, dt=dt, f_g=f_g, zeta_g=zeta_g, t_strong=t_strong, seed=seed
        )
        power = power + np.abs(np.fft.rfft(np.asarray(record.accel)[i0:i1])) ** 2
    f = np.fft.rfftfreq(i1 - i0, dt)
    m = int(round(0.5 / f[1]))
    smooth = np.convolve(np.sqrt(power), np.ones(2 * m + 1), mode="same")
    peak = f[np.argmax(smooth)]
    assert f_g / 1.6 < peak < 1.6 * f_g, peak


@pytest.mark.wrong_types
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(duration=0.0), "duration"),
        (dict(duration=0.1), "duration"),  # fewer than 16 samples
        (dict(dt=-0.01), "dt"),
        (dict(dt=float("nan")), "dt"),
        (dict(pga=0.0), "pga"),
        (dict(pga=float("inf")), "pga"),
        (dict(f_g=0.0), "f_g"),
        (dict(f_g=50.0), "f_g"),  # Nyquist of dt = 0.01 s
        (dict(zeta_g=0.0), "zeta_g"),
        (dict(t_rise=0.0), "t_rise"),
        (dict(t_strong=-1.0), "t_strong"),
        (dict(decay=-0.3), "decay"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(pga="big"), "pga"),
    ],
)
def test_synthetic_rejects_bad_arguments(kwargs, name):
    ((key, value),) = kwargs.items()
    with pytest.raises(ParameterError) as info:
        synthetic_record(**kwargs)
    msg = str(info.value)
    assert f"{name} = {value!r}" in msg and "must be" in msg
