"""Minimal reproduction of the XLA:CPU abort behind the once opt-in XLA flags.

With `--xla_backend_extra_options=xla_cpu_use_multi_output_fusion`, XLA:CPU fuses
two scatters that share their indices operand (siblings) into one multi-output loop
fusion; its loop emitter then composes indexing maps of different ranks and a CHECK
in symbolic_map.cc aborts the whole process (SIGABRT in backend_compile):

    Check failed: GetNumDims() == other.GetNumResults() (2 vs. 1) Number of
    dimensions of this map must match number of results of other map

`CpuMultiOutputFusion` excludes dot and dynamic-update-slice from fusion, not
scatter. In tunnel-jax the trigger was `tune`'s per-step history, three arrays
written with `.at[k].set(...)` at the same k inside a vmapped while loop (three
sibling scatters, one kernel `wrapped_scatter.2`); it now writes one stacked buffer.

Each variant runs in its own subprocess, so a crash never takes this script with
it. Run: `python benchmarks/xla_flag_crash_repro.py` (about 15 s); exit status 0
when the results are the expected ones below (crash only for the shared-indices
pair with multi-output fusion).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap


#: The crashing function: two scatters with the same indices array.
SHARED = """
import jax, jax.numpy as jnp
i = jnp.array([3, 5])
f = jax.jit(lambda a, b: (a.at[i].set(1.0), b.at[i].set(2.0)))
jax.block_until_ready(f(jnp.zeros(200), jnp.ones(200)))
"""

#: The same writes on one stacked buffer (one scatter): no sibling scatters.
STACKED = """
import jax, jax.numpy as jnp
i = jnp.array([3, 5])
f = jax.jit(lambda a, b: jnp.stack([a, b], 1).at[i].set(jnp.array([1.0, 2.0])))
jax.block_until_ready(f(jnp.zeros(200), jnp.ones(200)))
"""

#: Two scatters with different indices arrays: they share no operand.
DIFFERENT = """
import jax, jax.numpy as jnp
i, j = jnp.array([3, 5]), jnp.array([7, 9])
f = jax.jit(lambda a, b: (a.at[i].set(1.0), b.at[j].set(2.0)))
jax.block_until_ready(f(jnp.zeros(200), jnp.ones(200)))
"""

MOF = "--xla_backend_extra_options=xla_cpu_use_multi_output_fusion"
VEC = "--xla_cpu_prefer_vector_width=512"

#: (name, code, XLA_FLAGS, crash expected)
VARIANTS = (
    ("shared indices, no flags", SHARED, "", False),
    ("shared indices, 512-bit vectors", SHARED, VEC, False),
    ("shared indices, multi-output fusion", SHARED, MOF, True),
    ("shared indices, multi-output fusion + 512", SHARED, f"{MOF} {VEC}", True),
    ("stacked buffer, multi-output fusion + 512", STACKED, f"{MOF} {VEC}", False),
    ("different indices, multi-output fusion", DIFFERENT, MOF, False),
)


def run_variant(code: str, flags: str, timeout: float = 120.0) -> tuple[int, str]:
    """Run `code` in a fresh Python with XLA_FLAGS = `flags`.

    **Arguments:**

    - `code`: Python source to run.
    - `flags`: the XLA_FLAGS of the child (replacing the caller's).
    - `timeout`: seconds before the child is killed.

    **Returns:** the child's exit status (negative: killed by that signal) and the
    first XLA CHECK line of its stderr ("" if none).
    """
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["XLA_FLAGS"] = flags
    env["JAX_PLATFORMS"] = "cpu"
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    check = next((ln for ln in proc.stderr.splitlines() if "Check failed" in ln), "")
    return proc.returncode, check


def main() -> int:
    import jax
    import jaxlib

    print(f"jax {jax.__version__}, jaxlib {jaxlib.__version__}, {sys.platform}")
    ok = True
    for name, code, flags, expect_crash in VARIANTS:
        rc, check = run_variant(code, flags)
        crashed = rc != 0
        what = "ran"
        if crashed:
            sig = -rc if rc < 0 else rc - 128
            what = f"CRASHED (exit {rc}" + (
                f", {signal.Signals(sig).name})" if 0 < sig < 65 else ")"
            )
        mark = "" if crashed == expect_crash else "   <-- not as expected"
        ok &= crashed == expect_crash
        print(f"  {name:<44} {what}{mark}")
        if check:
            print(f"      {check.split('] ', 1)[-1][:120]}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
