"""The package's annotations are checked at run time in the test suite (jaxtyping's
import hook with beartype, tests/conftest.py): shapes, dtypes and types of every
call into tunnel_jax."""

import jax.numpy as jnp
import jaxtyping
import pytest
from conftest import TYPECHECK, in_ci, require

import tunnel_jax as tj


REC = tj.synthetic_record(duration=2.0, seed=1)


def test_the_hook_is_on_in_ci():
    assert TYPECHECK or not in_ci(), "CI runs the tests with the runtime type checks"


def test_a_wrong_type_is_caught_by_the_annotations():
    require(
        TYPECHECK, "the runtime type checks", "TUNNEL_JAX_TYPECHECK=0 switched them off"
    )
    with pytest.raises(jaxtyping.TypeCheckError, match="substeps"):
        tj.peaks(tj.Structure(), tj.Design(), REC, substeps=1.5)
    with pytest.raises(jaxtyping.TypeCheckError, match="years"):
        tj.probability_of_exceedance(1e-3, years="50")


def test_a_wrong_shape_is_caught_by_the_annotations():
    require(
        TYPECHECK, "the runtime type checks", "TUNNEL_JAX_TYPECHECK=0 switched them off"
    )
    from tunnel_jax.ground._spectrum import Spectrum

    m = jnp.ones(3)
    with pytest.raises(jaxtyping.TypeCheckError, match="Sd"):
        Spectrum(m, jnp.asarray(0.05), *[jnp.ones(4)] * 4)
    b = jnp.ones((2, 3))
    Spectrum(m, jnp.asarray(0.05), b, b, b, b)  # a batch of spectra: (r, m)


@pytest.mark.wrong_types
def test_marked_tests_see_the_packages_own_message():
    with pytest.raises(tj.ParameterError, match="substeps"):
        tj.peaks(tj.Structure(), tj.Design(), REC, substeps=1.5)
