"""Process-wide settings (tunnel_jax/_config.py): `import tunnel_jax` changes
nothing; `configure()` sets float64, XLA flags, host devices and the cache.

XLA reads XLA_FLAGS once per process and JAX's cache settings are global, so every
test that imports tunnel_jax runs it in a fresh subprocess with a clean
environment (no XLA_FLAGS, TUNNEL_JAX_* or JAX_* of the parent).
"""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tunnel_jax import _config


ROOT = Path(__file__).resolve().parents[1]
MOF = "xla_cpu_use_multi_output_fusion"


def run_child(code: str, tmp_path: Path, timeout: float = 300, **env: str) -> dict:
    """Run `code` in a fresh Python (this checkout first on the path) and return
    the JSON it prints last; fails the test if the child does not exit 0."""
    base = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("XLA_", "TUNNEL_JAX_", "JAX_", "XDG_"))
    }
    base.update(
        PYTHONPATH=str(ROOT),
        JAX_PLATFORMS="cpu",
        HOME=str(tmp_path),
        TUNNEL_JAX_CACHE_DIR=str(tmp_path / "jaxcache"),
        TUNNEL_JAX_HOST_DEVICES="off",
    )
    base.update(env)
    base = {k: v for k, v in base.items() if v is not None}
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=base,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, (
        f"child exited with {proc.returncode}\n{proc.stderr[-3000:]}"
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


FLAGS = """
import json, os
import tunnel_jax
tunnel_jax.configure(xla_cpu_flags=True)
from tunnel_jax import _config
again = _config.apply_xla_defaults()  # a second call adds nothing
print(json.dumps({"flags": os.environ.get("XLA_FLAGS"), "again": again}))
"""


def test_flags_added_by_configure(tmp_path):
    got = run_child(FLAGS, tmp_path)
    assert got["flags"].split() == _config.xla_cpu_flags()
    assert got["again"] == []


def test_flags_keep_the_users_options(tmp_path):
    user = "--xla_cpu_prefer_vector_width=256 --xla_backend_extra_options=foo=1"
    got = run_child(FLAGS, tmp_path, XLA_FLAGS=user)
    tokens = got["flags"].split()
    widths = [t for t in tokens if t.startswith("--xla_cpu_prefer_vector_width")]
    assert widths == ["--xla_cpu_prefer_vector_width=256"]  # not overridden
    extra = [t for t in tokens if t.startswith("--xla_backend_extra_options")]
    assert extra == [f"--xla_backend_extra_options=foo=1,{MOF}"]  # merged, once
    assert got["again"] == []


def test_merge_never_repeats_an_option():
    flags, added = _config._merge(
        f"--xla_backend_extra_options={MOF} --xla_dump_to=/x", _config.xla_cpu_flags()
    )
    assert flags.split() == [
        f"--xla_backend_extra_options={MOF}",
        "--xla_dump_to=/x",
        "--xla_cpu_prefer_vector_width=512",
    ]
    assert added == ["--xla_cpu_prefer_vector_width=512"]


@pytest.mark.parametrize("value", ["0", "off"])
def test_opt_out_env_var(tmp_path, value):
    got = run_child(FLAGS, tmp_path, TUNNEL_JAX_XLA_DEFAULTS=value)
    assert got["flags"] is None
    got = run_child(
        FLAGS,
        tmp_path,
        TUNNEL_JAX_XLA_DEFAULTS=value,
        XLA_FLAGS="--xla_cpu_prefer_vector_width=256",
    )
    assert got["flags"] == "--xla_cpu_prefer_vector_width=256"


def test_flags_only_on_a_checked_jaxlib(tmp_path):
    assert _config._checked_jaxlib("0.10.2")
    assert not _config._checked_jaxlib("0.11.0")
    assert not _config._checked_jaxlib("0.1.0")
    code = """
    import json, os
    import importlib.metadata as md
    real = md.version
    md.version = lambda name: "9.0.0" if name == "jaxlib" else real(name)
    import tunnel_jax
    tunnel_jax.configure(xla_cpu_flags=True)
    print(json.dumps({"flags": os.environ.get("XLA_FLAGS")}))
    """
    assert run_child(code, tmp_path)["flags"] is None  # unknown jaxlib: no flags
    forced = run_child(code, tmp_path, TUNNEL_JAX_XLA_DEFAULTS="1")
    assert forced["flags"].split() == _config.xla_cpu_flags()


def test_nothing_once_a_backend_has_started(tmp_path):
    code = """
    import json, os, jax
    jax.devices()  # starts the CPU backend: XLA has read its flags
    import tunnel_jax
    got = tunnel_jax.configure(xla_cpu_flags=True, host_devices="all")
    print(json.dumps({"flags": os.environ.get("XLA_FLAGS"), "n": got["host_devices"],
                      "devices": len(jax.devices())}))
    """
    got = run_child(code, tmp_path, TUNNEL_JAX_HOST_DEVICES=None)
    assert got["flags"] is None
    assert got["n"] == got["devices"] == 1


CACHE = """
import json, os, jax, jax.numpy as jnp
import tunnel_jax
tunnel_jax.configure(compilation_cache=True)
jax.jit(lambda x: jnp.sin(x) * 2 + 1)(jnp.arange(3.0)).block_until_ready()
print(json.dumps({"dir": jax.config.jax_compilation_cache_dir,
                  "min_s": jax.config.jax_persistent_cache_min_compile_time_secs}))
"""


def test_cache_dir_env_var(tmp_path):
    where = tmp_path / "elsewhere"
    # with the user's threshold of 0 s, even this tiny compile is written
    got = run_child(
        CACHE,
        tmp_path,
        TUNNEL_JAX_CACHE_DIR=str(where),
        JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0",
    )
    assert got["dir"] == str(where)
    assert got["min_s"] == 0.0
    assert any(where.iterdir()), "nothing was written to the cache"


def test_cache_default_location_and_threshold(tmp_path):
    got = run_child(
        CACHE, tmp_path, TUNNEL_JAX_CACHE_DIR=None, XDG_CACHE_HOME=str(tmp_path / "xdg")
    )
    assert got["dir"] == str(tmp_path / "xdg" / "tunnel-jax" / "jax")
    assert got["min_s"] <= 0.5  # our 1-4 s compiles are cached
    got = run_child(CACHE, tmp_path, TUNNEL_JAX_CACHE_DIR=None)  # no XDG: ~/.cache
    assert got["dir"] == str(tmp_path / ".cache" / "tunnel-jax" / "jax")


@pytest.mark.parametrize("value", ["off", "0"])
def test_cache_off(tmp_path, value):
    got = run_child(
        CACHE,
        tmp_path,
        TUNNEL_JAX_CACHE_DIR=value,
        XDG_CACHE_HOME=str(tmp_path / "xdg"),
    )
    assert got["dir"] is None
    assert not (tmp_path / "xdg").exists()


def test_cache_folder_that_cannot_be_made(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    code = """
    import json, warnings
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        import jax, jax.numpy as jnp
        import tunnel_jax
        tunnel_jax.configure(compilation_cache=True)
    jnp.ones(2).block_until_ready()
    print(json.dumps({"dir": jax.config.jax_compilation_cache_dir,
                      "warned": any("compilation cache" in str(x.message) for x in w)}))
    """
    got = run_child(code, tmp_path, TUNNEL_JAX_CACHE_DIR=str(blocker / "jax"))
    assert got == {"dir": None, "warned": True}


def test_default_flags_compile_the_tune_graph(tmp_path):
    """The graph that made XLA:CPU abort with multi-output fusion (`tune`'s
    vmapped BFGS loop, whose history was three scatters at one index) compiles
    and runs with the default flags."""
    code = """
    import json, os
    import tunnel_jax as tj
    tj.configure(xla_cpu_flags=True)
    rec = tj.synthetic_record(duration=4.0)
    r = tj.tune(tj.Structure.content("c2"), tj.Design(T_h=1.5), rec, "single",
                vary=("T_h",), bounds={"T_h": (1.0, 2.5)}, starts=2, smooth=64.0,
                max_steps=20)
    print(json.dumps({"flags": os.environ["XLA_FLAGS"],
                      "T_h": float(r.design.T_h)}))
    """
    got = run_child(code, tmp_path, timeout=600)
    assert MOF in got["flags"]
    assert 1.0 <= got["T_h"] <= 2.5


def test_configure_gives_one_device_per_core(tmp_path):
    code = """
    import json, os
    import tunnel_jax
    n = tunnel_jax.configure(host_devices="all")["host_devices"]
    import jax
    print(json.dumps({"n": n, "devices": len(jax.devices()),
                      "cpus": os.cpu_count()}))
    """
    got = run_child(code, tmp_path, TUNNEL_JAX_HOST_DEVICES=None)
    assert got["n"] == got["devices"] == got["cpus"]
    got = run_child(code, tmp_path, TUNNEL_JAX_HOST_DEVICES="3")
    assert got["n"] == got["devices"] == 3
    got = run_child(code.replace('"all"', "3"), tmp_path)
    assert got["n"] == got["devices"] == 3


def test_cli_asks_for_all_cores_first(tmp_path):
    code = """
    import json, os
    from tunnel_jax.cli import main
    rc = main(["map", "--x", "T_h=1:2:2", "--y", "eta_I=0:0.2:2"])  # no record: 2
    assert rc == 2
    import jax
    print(json.dumps({"devices": len(jax.devices()), "cpus": os.cpu_count(),
                      "x64": jax.config.jax_enable_x64}))
    """
    got = run_child(code, tmp_path, TUNNEL_JAX_HOST_DEVICES=None)
    assert got["devices"] == got["cpus"] and got["x64"]


IMPORT = """
import json, os, sys
import jax, jax.numpy as jnp
import numpy as np

def state():
    return {"x64": bool(jax.config.jax_enable_x64),
            "xla_flags": os.environ.get("XLA_FLAGS"),
            "cpu_devices": jax.config.jax_num_cpu_devices,
            "cache_dir": jax.config.jax_compilation_cache_dir}

START = sys.argv[1] == "start"
f = jax.jit(lambda x: x * 2)
if START:  # the user's JAX has started (a jitted function has run)
    f(jnp.ones(2)).block_until_ready()
before = state()
import tunnel_jax as tj
from tunnel_jax._config import compiler_options
after = state()
y = f(jnp.ones(2))
# the scatter program that multi-output fusion aborts (XLA Check failed)
g = jax.jit(lambda a, b, i: (a.at[i].set(1.0), b.at[i].set(2.0)))
a, b = g(jnp.zeros(4), jnp.zeros(4), 2)
pk = tj.peaks(tj.Structure(), tj.Design(), tj.synthetic_record(duration=2.0))
# a map: the runner's jit takes its per-compile XLA options (compiler_options())
MAP = sys.argv[1] == "map"
if MAP:
    m = tj.performance_map(tj.Structure(), tj.Design(), tj.synthetic_record(duration=2.0),
                           ("T_h", [1.5, 2.0]), ("eta_I", [0.1, 0.2]), progress=False)
a2, b2 = g(jnp.zeros(4), jnp.zeros(4), 1)
print(json.dumps({"before": before, "after": after, "dtype": str(y.dtype),
                  "devices": len(jax.devices()), "scatter": [float(a[2]), float(b[2])],
                  "peaks_dtype": str(pk.a_c_max_g.dtype), "after_map": state(),
                  "scatter_after_map": [float(a2[1]), float(b2[1])],
                  "map_ok": bool(np.isfinite(m["a_c_max_g"].values).all()) if MAP else None,
                  "options": compiler_options()}))
"""


@pytest.mark.parametrize("when", ["start", "fresh"])
def test_import_changes_nothing(tmp_path, when):
    """Before and after `import tunnel_jax`: x64, XLA_FLAGS, the CPU device count
    and the cache folder are the user's; a function the user had jitted keeps its
    dtype; the scatter program runs; the peaks follow the user's precision."""
    code = IMPORT.replace('sys.argv[1] == "start"', repr(when == "start"))
    code = code.replace('sys.argv[1] == "map"', repr(when == "fresh"))
    for env in ({}, {"JAX_ENABLE_X64": "0"}):
        got = run_child(code, tmp_path, TUNNEL_JAX_HOST_DEVICES=None, **env)
        assert got["before"] == got["after"], got
        assert got["after"]["x64"] is False and got["after"]["xla_flags"] is None
        assert got["after"]["cache_dir"] is None and got["devices"] == 1
        assert got["dtype"] == "float32" and got["peaks_dtype"] == "float32"
        assert got["scatter"] == [1.0, 2.0]
        # a map ran with its per-compile options; the process is still the user's
        assert got["map_ok"] is (True if when == "fresh" else None)
        assert got["after_map"] == got["before"]
        assert got["scatter_after_map"] == [1.0, 2.0]
        assert got["options"] == {"xla_cpu_prefer_vector_width": "512"}


@pytest.mark.parametrize("value", ["0", "off"])
def test_per_compile_options_can_be_vetoed(monkeypatch, value):
    monkeypatch.setenv("TUNNEL_JAX_XLA_DEFAULTS", value)
    assert _config.compiler_options() is None
    monkeypatch.delenv("TUNNEL_JAX_XLA_DEFAULTS")
    assert _config.compiler_options() == {"xla_cpu_prefer_vector_width": "512"}
    # no multi-output fusion per compile, ever: that one is only asked for
    assert not any(MOF in v for v in _config.compiler_options().values())


def test_precision_follows_the_users_x64(tmp_path):
    code = """
    import json
    import tunnel_jax as tj
    rec = tj.synthetic_record(duration=2.0)
    fixed = tj.simulate(tj.Structure(), tj.Design(), rec)  # follows the inputs
    try:
        tj.simulate(tj.Structure(), tj.Design(), rec, method="adaptive")
        msg = None
    except tj.ParameterError as e:
        msg = str(e)
    tj.configure()
    th = tj.simulate(tj.Structure(), tj.Design(), rec, method="adaptive")
    print(json.dumps({"msg": msg, "dtype": str(th.outputs["a_c"].dtype),
                      "fixed_dtype": str(fixed.outputs["a_c"].dtype)}))
    """
    got = run_child(code, tmp_path)
    assert "float64 is off in this process" in got["msg"]
    assert got["fixed_dtype"] == "float32"
    assert "tunnel_jax.configure()" in got["msg"]
    assert got["dtype"] == "float64"


def test_host_devices_after_the_backend_warns(tmp_path):
    code = """
    import json, warnings, jax
    jax.devices()
    import tunnel_jax
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        got = tunnel_jax.configure(host_devices=4)
    print(json.dumps({"n": got["host_devices"], "warned": [str(x.message) for x in w]}))
    """
    got = run_child(code, tmp_path)
    assert got["n"] == 1 and "already started with 1 CPU device" in got["warned"][0]
    with pytest.raises(ValueError, match="host_devices"):
        _config._host_device_count(0)


MPL = """
import json, sys
import matplotlib
matplotlib.use("svg")
import tunnel_jax as tj
import tunnel_jax.plot, tunnel_jax.studies._pareto, tunnel_jax.reproduction._report
import numpy as np
import xarray as xr
v = np.array([[0.3, 0.2], [0.25, 0.1]])
ds = xr.Dataset({"a_c_max_g": (("T_h", "eta_I"), v), "u2_norm": (("T_h", "eta_I"), v)},
                coords={"T_h": [1.0, 2.0], "eta_I": [0.0, 0.2]})
tunnel_jax.plot.performance_map(ds, sys.argv[1])
print(json.dumps({"backend": matplotlib.get_backend()}))
"""


def test_plotting_leaves_the_users_matplotlib_backend(tmp_path):
    """Importing the plotting modules and saving a figure keep the backend the
    user chose (no `matplotlib.use` in the package)."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", MPL, str(tmp_path / "pareto.png")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout.splitlines()[-1]) == {"backend": "svg"}
    assert (tmp_path / "pareto.png").stat().st_size > 0
