"""The tuner's reductions over records (`Mean`, `Worst`, `Single`): their values
against closed forms, the names a user may give, and `tune` taking either."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import tunnel_jax as tj
from tunnel_jax.studies import Mean, Single, Worst
from tunnel_jax.studies._reduction import as_reduction


A = np.array([0.12, 0.31, 0.27])


def test_names_give_the_types_and_a_bad_name_is_refused():
    assert as_reduction("mean") == Mean() and as_reduction("worst") == Worst()
    assert as_reduction("single") == Single()
    assert as_reduction(Worst()) == Worst()
    with pytest.raises(tj.ParameterError, match="objective = 'median' is unknown"):
        as_reduction("median")


def test_values_against_closed_forms():
    assert float(Mean().smooth(jnp.asarray(A), 8.0)) == pytest.approx(A.mean(), 1e-15)
    assert Worst().true(A[None, :]).tolist() == [0.31]
    # the smooth maximum is the p-norm: (sum a^p)^(1/p), above the max, to it as p grows
    for p in (4.0, 16.0, 64.0):
        want = np.sum(A**p) ** (1 / p)
        assert float(Worst().smooth(jnp.asarray(A), p)) == pytest.approx(want, 1e-13)
    assert float(Worst().smooth(jnp.asarray(A), 400.0)) == pytest.approx(0.31, 1e-2)
    # its gradient is the p-norm's: a_i^(p-1) / ||a||_p^(p-1)
    p = 8.0
    g = jax.grad(lambda a: Worst().smooth(a, p))(jnp.asarray(A))
    norm = np.sum(A**p) ** (1 / p)
    np.testing.assert_allclose(g, (A / norm) ** (p - 1), rtol=1e-12)


def test_single_takes_one_record_only():
    Single().check(1)
    with pytest.raises(tj.ParameterError, match="exactly one record, got 2"):
        Single().check(2)


def test_tune_takes_the_type_or_its_name():
    recs = [tj.synthetic_record(duration=3.0, seed=s, name=f"s{s}") for s in (1, 2)]
    kw = dict(
        vary=("T_h",), bounds={"T_h": (1.0, 2.5)}, starts=2, smooth=32.0, max_steps=15
    )
    by_name = tj.tune(tj.Structure(), tj.Design(), recs, "worst", **kw)
    by_type = tj.tune(tj.Structure(), tj.Design(), recs, Worst(), **kw)
    assert by_type.objective == by_name.objective == "worst"
    assert by_type.values == by_name.values
    assert by_type.a_c_max_g == max(by_type.a_c_max_g_records)
