"""benchmarks/kernel_ops.py: its counters on a small map, and the op count of one
HMDI step (issue #22) kept from growing back."""

import sys
from collections import Counter
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj


BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
sys.path.insert(0, str(BENCH))

import kernel_ops  # noqa: E402
from scaling import profile_counts  # noqa: E402


S = tj.Structure.content("c2")
D = tj.Design(T_is=2.0, zeta_is=0.1, eta_h=0.1, beta=-0.5, gamma=0.25, u_y=0.2)


@pytest.fixture(scope="module")
def record():
    return tj.synthetic_record(duration=0.5, seed=4)


def _one(record):
    def one(T, E):
        pk = tj.peaks(S, D.replace(T_h=T, eta_I=E), record)
        return pk.a_c_max_g, pk.u2_norm

    return one


def test_hlo_counts_of_the_time_loop(record):
    n = 13  # a batch size no other array has
    T, E = jnp.linspace(0.5, 3.0, n), jnp.linspace(0.0, 0.5, n)
    text = jax.jit(jax.vmap(_one(record))).lower(T, E).compile().as_text()
    body, size = kernel_ops.time_loop_body(text)
    assert size == str(n) and body
    ops, kernels, reads, writes = kernel_ops.hlo_counts(text)
    # the four Bouc-Wen rates: |z| and sign(dDelta z) in each evaluation
    assert ops["sign"] == 4 and ops["abs"] >= 4
    assert "power" not in ops  # n = 1 is concrete: no pow
    assert 300 < sum(ops.values()) <= 350
    assert 0 < kernels < reads and 0 < writes < reads


def test_jaxpr_counts_per_design_and_per_state(record):
    n = 7
    T, E = jnp.linspace(0.5, 3.0, n), jnp.linspace(0.0, 0.5, n)
    top = jax.make_jaxpr(jax.vmap(_one(record)))(T, E).jaxpr
    scan = kernel_ops._time_scan(top, record.n - 1)
    assert scan is not None
    per_design = kernel_ops.batched_ops(scan.params["jaxpr"].jaxpr, n)
    per_rhs, per_step = profile_counts(S, D, record)
    # what the README and CHANGELOG state (issue #22: 492 and 72 before, 406 and 56
    # after, for psi = zeta_h = 0 concrete)
    assert sum(per_rhs.values()) <= 56 and "pow" not in per_rhs
    assert sum(per_step.values()) <= 406
    assert sum(per_design.values()) <= sum(per_step.values())


def test_hlo_parsing_on_a_hand_written_module():
    text = """HloModule m

%fused (p0: f64[8], p1: f64[8]) -> f64[8] {
  %p0 = f64[8]{0} parameter(0)
  %p1 = f64[8]{0} parameter(1)
  %m = f64[8]{0} multiply(%p0, %p1)
  ROOT %a = f64[8]{0} add(%m, %p0)
}

%body (t: (s64[], f64[8], f64[8])) -> (s64[], f64[8], f64[8]) {
  %t = (s64[], f64[8]{0}, f64[8]{0}) parameter(0)
  %g1 = f64[8]{0} get-tuple-element(%t), index=1
  %g2 = f64[8]{0} get-tuple-element(%t), index=2
  %f = f64[8]{0} fusion(%g1, %g2), kind=kLoop, calls=%fused
  %s = f64[8]{0} subtract(%f, %g2)
  %i = s64[] get-tuple-element(%t), index=0
  ROOT %r = (s64[], f64[8]{0}, f64[8]{0}) tuple(%i, %f, %s)
}

ENTRY %main (a: f64[8]) -> f64[8] {
  %a = f64[8]{0} parameter(0)
  %z = s64[] constant(0)
  %t0 = (s64[], f64[8]{0}, f64[8]{0}) tuple(%z, %a, %a)
  %w = (s64[], f64[8]{0}, f64[8]{0}) while(%t0), condition=%body, body=%body
  ROOT %o = f64[8]{0} get-tuple-element(%w), index=1
}
"""
    ops, kernels, reads, writes = kernel_ops.hlo_counts(text)
    assert ops == Counter({"multiply": 1, "add": 1, "subtract": 1})
    assert (kernels, reads, writes) == (2, 4, 2)
    assert np.isfinite(kernels)
