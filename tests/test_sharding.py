"""Sharding through the public API: `tj.performance_map(..., system="hmdi",
shard=True)` on two forced host devices equals the unsharded map.

The device count must be set before JAX starts, so the maps run in a subprocess
with XLA_FLAGS=--xla_force_host_platform_device_count=2. The grid has an odd
number of points (3 x 3) and a chunk size that is not a multiple of the device
count, so the padding of the last, short chunk is exercised too."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
from conftest import two_device_env


_SCRIPT = textwrap.dedent(
    """
    import json
    import warnings
    import jax
    import numpy as np
    import tunnel_jax as tj
    tj.configure(xla_cpu_flags=True)

    rec = tj.synthetic_record().window(3.0)
    s, d = tj.Structure.content("c2"), tj.Design(u_y=0.05)
    x, y = ("T_h", np.array([1.0, 1.5, 2.0])), ("eta_I", np.array([0.0, 0.2, 0.4]))
    kw = dict(system="hmdi", chunk_size=5, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no failed point, no silent fallback
        a = tj.performance_map(s, d, rec, x, y, shard=True, **kw)
        b = tj.performance_map(s, d, rec, x, y, shard=False, **kw)
    names = [k for k in a.data_vars if a[k].dtype.kind == "f"]
    out = {"devices": jax.device_count(),
           "names": names,
           "a": {k: a[k].values.ravel().tolist() for k in names},
           "b": {k: b[k].values.ravel().tolist() for k in names},
           "failed": bool(a["failed"].any() or b["failed"].any())}
    print(json.dumps(out))
    """
)


def test_sharded_map_equals_unsharded_through_public_api():
    root = Path(__file__).resolve().parents[1]
    env = two_device_env()
    proc = subprocess.run(
        [sys.executable, "-c", _SCRIPT],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    assert res["devices"] == 2
    assert not res["failed"]
    assert {"a_c_max_g", "u2_norm", "u_h_max", "ref_fixed_a_c_max_g"} <= set(
        res["names"]
    )
    for k in res["names"]:
        a, b = np.asarray(res["a"][k]), np.asarray(res["b"][k])
        assert a.shape == b.shape, k
        assert np.all(np.isfinite(a)), k
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0, err_msg=k)
    # the map is not trivially constant: the axes really vary the peaks
    assert np.ptp(res["a"]["a_c_max_g"]) > 1e-3 * np.max(res["a"]["a_c_max_g"])
