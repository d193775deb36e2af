"""float32 against float64: `tj.peaks`, `tj.performance_map` and `tj.simulate` on
inputs cast to float32 the way the README ("Precision") and
benchmarks/map_throughput.py do it (every floating leaf of the structure, design and
record pytrees), within 1e-5 relative on the peaks.

Agreement alone would also hold if a float32 input were silently promoted back to
float64, so each path is also checked to really compute in float32: the peaks'
dtype, and for `performance_map` (whose outputs are float64 numpy buffers in any
case) a run under `jax.numpy_dtype_promotion("strict")`, which refuses to mix
float32 with float64.
"""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.model._peak_table import PEAK_VARIABLES


sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from map_throughput import cast  # noqa: E402  (the benchmark's float32 inputs)


RTOL = 1e-5
S = tj.Structure.content("c2")
D = tj.Design(T_h=1.5, u_y=0.05, eta_I=0.2, beta=-0.5)
PEAK_FIELDS = ("a_c_max", "a_c_max_g", "u2_max", "u2_norm", "stroke_max", "u_h_max")


@pytest.fixture(scope="module")
def record():
    return tj.synthetic_record().window(8.0)


def _peak_errors(p64, p32):
    out = {}
    for k in PEAK_FIELDS:
        a, b = getattr(p64, k), getattr(p32, k)
        if a is None:
            assert b is None
            continue
        out[k] = abs(float(b) - float(a)) / abs(float(a))
    return out


@pytest.mark.parametrize("system", tj.SYSTEMS)
def test_peaks_float32(system, record):
    S32, D32, R32 = cast((S, D, record), jnp.float32)
    assert R32.accel.dtype == jnp.float32 and D32.T_h.dtype == jnp.float32
    p64 = tj.peaks(S, D, record, system)
    p32 = tj.peaks(S32, D32, R32, system)
    assert not bool(p64.failed) and not bool(p32.failed)
    assert p64.a_c_max.dtype == jnp.float64
    assert p32.a_c_max.dtype == jnp.float32  # really ran in float32
    err = _peak_errors(p64, p32)
    assert max(err.values()) < RTOL, err
    # and with no implicit float32/float64 mixing anywhere on the way
    with jax.numpy_dtype_promotion("strict"):
        tj.peaks(S32, D32, R32, system)


AXES = (("T_h", np.array([1.0, 1.5, 2.0])), ("eta_I", np.array([0.0, 0.2, 0.4])))
MAP_KEYS = PEAK_VARIABLES  # the one peak table
REF_KEYS = ("ref_fixed_a_c_max_g", "ref_isolated_a_c_max_g", "ref_isolated_u2_norm")


def test_performance_map_float32(record):
    S32, D32, R32 = cast((S, D, record), jnp.float32)
    m64 = tj.performance_map(S, D, record, *AXES, progress=False)
    m32 = tj.performance_map(S32, D32, R32, *AXES, progress=False)
    assert not bool(m64["failed"].any()) and not bool(m32["failed"].any())
    for k in MAP_KEYS + REF_KEYS:
        a, b = np.asarray(m64[k]), np.asarray(m32[k])
        err = np.abs(b - a).max() / np.abs(a).max()
        assert err < RTOL, (k, err)


def test_performance_map_float32_stays_float32(record):
    S32, D32, R32 = cast((S, D, record), jnp.float32)
    with jax.numpy_dtype_promotion("strict"):
        tj.performance_map(S32, D32, R32, *AXES, progress=False)


def test_simulate_float32(record):
    S32, D32, R32 = cast((S, D, record), jnp.float32)
    th64 = tj.simulate(S, D, record, "hmdi")  # the same method, in float64
    th32 = tj.simulate(S32, D32, R32, "hmdi")  # the fixed-step kernel, in float32
    assert th32.peaks.a_c_max.dtype == jnp.float32
    err = _peak_errors(th64.peaks, th32.peaks)
    assert max(err.values()) < RTOL, err


def test_simulate_is_the_float64_reference(record):
    """The adaptive solve is the accuracy reference: float32 inputs are promoted
    (its tolerances are out of float32's reach), as its docstring says."""
    S32, D32, R32 = cast((S, D, record), jnp.float32)
    th32 = tj.simulate(S32, D32, R32, "hmdi", method="adaptive")
    assert th32.peaks.a_c_max.dtype == jnp.float64
