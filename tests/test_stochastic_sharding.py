"""The HMDI stochastic map sharded over two host devices equals the unsharded one
(it deadlocked before: jaxlib's batched LAPACK kernels wait on XLA:CPU's intra-op
pool, which the sharded fixed point already occupies; see
`tunnel_jax.stochastic._lyapunov.eig_inverse`). In a subprocess (the device count
is set before JAX starts), under a timeout so that a deadlock fails the test."""

import textwrap

import numpy as np
from conftest import run_two_devices


_SCRIPT = textwrap.dedent(
    """
    import json
    import warnings
    import jax
    import numpy as np
    import tunnel_jax as tj
    tj.configure(xla_cpu_flags=True)

    s, d = tj.Structure.content("c2"), tj.Design()
    psd = tj.stochastic.KanaiTajimi(0.01, 5 * np.pi, 0.6)
    x, y = ("T_h", np.linspace(1.0, 3.0, 5)), ("eta_I", np.array([0.0, 0.2, 0.4]))
    out = {"devices": jax.device_count()}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no failed point
        for method in ("newton", "iteration"):
            kw = dict(method=method, chunk_size=4, progress=False)
            a = tj.stochastic_map(s, d, psd, x, y, shard=True, **kw)
            b = tj.stochastic_map(s, d, psd, x, y, shard=False, **kw)
            out[method] = [a["a_c_rms"].values.ravel().tolist(),
                           b["a_c_rms"].values.ravel().tolist(),
                           a["u2_norm"].values.ravel().tolist(),
                           b["u2_norm"].values.ravel().tolist()]
        vm = dict(peak_factor=tj.stochastic.Vanmarcke(), progress=False)
        a = tj.stochastic_map(s, d, psd, x, y, shard=True, **vm)
        b = tj.stochastic_map(s, d, psd, x, y, shard=False, **vm)
        out["vanmarcke"] = [a["a_c_max_g"].values.ravel().tolist(),
                            b["a_c_max_g"].values.ravel().tolist()]
    print(json.dumps(out))
    """
)


def test_sharded_hmdi_stochastic_map_equals_unsharded():
    out = run_two_devices(_SCRIPT, timeout=600)
    assert out["devices"] == 2
    for method in ("newton", "iteration"):
        a, b, ua, ub = (np.asarray(v) for v in out[method])
        assert np.all(np.isfinite(a))
        np.testing.assert_allclose(a, b, rtol=1e-12, err_msg=method)
        np.testing.assert_allclose(ua, ub, rtol=1e-12, err_msg=method)
    np.testing.assert_allclose(out["newton"][0], out["iteration"][0], rtol=1e-8)
    a, b = (np.asarray(v) for v in out["vanmarcke"])  # lambda_1's eigensolver too
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(a, b, rtol=1e-12)
