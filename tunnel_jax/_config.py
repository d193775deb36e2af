"""Process-wide settings, applied only when asked for: `configure()`.

`import tunnel_jax` changes nothing in the process: not `jax_enable_x64`, not
`XLA_FLAGS`, not the device count, not the compilation cache. A program that wants
tunnel-jax's speed settings calls `tunnel_jax.configure(...)` first (the command
line, the notebooks and the benchmarks do); each setting says below what it does to
the rest of the program.

- `x64=True`: `jax.config.update("jax_enable_x64", True)`: every JAX program of
  the process computes in float64 by default from then on (functions already
  jitted retrace). tunnel-jax's precision follows this setting: with x64 off its
  fixed-step studies run in float32, and the adaptive reference `simulate`
  refuses with one message saying how to switch it on.
- `host_devices="all"` (or N): `jax.config.update("jax_num_cpu_devices", N)`, one
  host device per core, so that the batch runner shards every map over the cores;
  every JAX program of the process then sees N CPU devices (`jax.devices()`,
  `pmap`). Only before JAX starts a backend.
- `compilation_cache=True` (or a folder): JAX's persistent compilation cache in
  `cache_dir()`; every program of the process that compiles for 0.2 s or more is
  written there.
- `xla_cpu_flags=True`: `xla_cpu_flags()` appended to `XLA_FLAGS` (multi-output
  fusion and 512-bit vectors, 3-5x per map chunk on jaxlib 0.10): they apply to
  every XLA:CPU program of the process, and multi-output fusion aborts XLA:CPU on
  sibling scatters that share their indices (benchmarks/xla_flag_crash_repro.py),
  so only a process that runs tunnel-jax alone (the CLI, the benchmarks) should
  ask for them. Only before JAX starts a backend.
- `error_if=True`: a traced out-of-range parameter stops the computation with an
  error naming the field and its range (`equinox.error_if`, raised when the
  compiled function runs) instead of coming back `failed=True` with NaN. This is
  tunnel-jax's own setting: it changes nothing in JAX or in the user's other
  programs. It is read when a function is traced (the batch runner keys its
  compiled functions on it; a function the user jitted before keeps what it was
  traced with).

Without `configure`, tunnel-jax's own compiled maps still take the XLA options that
can be given per compile (`compiler_options()`, passed to `jax.jit` by the batch
runner): they apply to those computations alone. Multi-output fusion cannot be given
per compile with jaxlib 0.10.2, so it stays behind `xla_cpu_flags=True`.

The environment variables `TUNNEL_JAX_XLA_DEFAULTS` (`0`: no flags even when
asked, and no per-compile options), `TUNNEL_JAX_CACHE_DIR` (the cache folder, or
`off`) and `TUNNEL_JAX_HOST_DEVICES` (N or `off`, overriding `host_devices="all"`)
are read by `configure` and `compiler_options` alone.
"""

from __future__ import annotations

import os
import sys
import warnings
from pathlib import Path


#: XLA:CPU options that speed up the map path (3-5x per chunk) and compiled every
#: graph of the package's solve, spectrum, maps, tune and CLI tests (jaxlib 0.10.2).
#: Multi-output fusion (off by default on CPU) lets one RK4 step share its
#: intermediates across a few kernels; 512-bit vectors use all of AVX-512.
#: Multi-output fusion aborts XLA:CPU (jaxlib 0.10.2) on sibling scatters that share
#: their indices, which the package's graphs avoid (benchmarks/xla_flag_crash_repro.py,
#: benchmarks/README.md).
_MULTI_OUTPUT_FUSION = "xla_cpu_use_multi_output_fusion"
_SAFE_FLAGS = (
    f"--xla_backend_extra_options={_MULTI_OUTPUT_FUSION}",
    "--xla_cpu_prefer_vector_width=512",
)
#: jaxlib versions (prefixes) on which every graph of the package was compiled with
#: the flags.
_CHECKED_JAXLIB = ("0.10.",)
_EXTRA_OPTIONS = "xla_backend_extra_options"
_DEVICE_COUNT = "xla_force_host_platform_device_count"
_OFF = ("0", "off", "false", "no", "none")
_ON = ("1", "on", "true", "yes")


def xla_cpu_flags() -> list[str]:
    """The XLA:CPU options tunnel-jax sets by default.

    **Returns:** a list of `--flag=value` strings, in the form of `XLA_FLAGS`.
    """
    return list(_SAFE_FLAGS)


#: The XLA:CPU option that tunnel-jax's own compiled maps take per compile
#: (`jax.jit(..., compiler_options=...)`): it applies to those computations alone,
#: never to the user's. Multi-output fusion cannot be given this way (jaxlib 0.10.2
#: refuses every text form of `xla_backend_extra_options` per compile: "not a
#: valid message value"), so it stays behind `configure(xla_cpu_flags=True)`.
_PER_COMPILE = {"xla_cpu_prefer_vector_width": "512"}


def compiler_options() -> dict[str, str] | None:
    """The XLA options of tunnel-jax's compiled maps, given per compile.

    512-bit vectors on XLA:CPU, on a jaxlib the option was checked on, unless
    `TUNNEL_JAX_XLA_DEFAULTS` is `0`; None elsewhere (GPU, other jaxlibs). They
    change no other program of the process.

    **Returns:** a dict for `jax.jit(..., compiler_options=...)`, or None.
    """
    choice = os.environ.get("TUNNEL_JAX_XLA_DEFAULTS", "").strip().lower()
    if choice in _OFF or (choice not in _ON and not _checked_jaxlib()):
        return None
    import jax

    if jax.default_backend() != "cpu":
        return None
    return dict(_PER_COMPILE)


def _checked_jaxlib(version: str | None = None) -> bool:
    """Whether the flags were checked on this jaxlib (the installed one if None)."""
    if version is None:
        from importlib.metadata import PackageNotFoundError, version as dist_version

        try:
            version = dist_version("jaxlib")
        except PackageNotFoundError:
            return False
    return version.startswith(_CHECKED_JAXLIB)


def _backends_initialised() -> bool:
    """Whether JAX has started a backend (after which XLA_FLAGS has no effect)."""
    xb = sys.modules.get("jax._src.xla_bridge")
    if xb is None:  # jax not imported yet: nothing started
        return False
    check = getattr(xb, "backends_are_initialized", None)
    if check is not None:
        return bool(check())
    backends = getattr(xb, "_backends", None)
    return True if backends is None else bool(backends)  # unknown jax: assume so


def _name(flag: str) -> str:
    return flag.lstrip("-").split("=", 1)[0]


def _merge(current: str, new: list[str]) -> tuple[str, list[str]]:
    """`current` XLA_FLAGS with the `new` flags whose option is not set in it.

    An `--xla_backend_extra_options` entry is merged key by key into the user's
    own entry, if there is one.
    """
    tokens = current.split()
    added = []
    for flag in new:
        name = _name(flag)
        if name == _EXTRA_OPTIONS:
            keys = flag.split("=", 1)[1]
            idx = [i for i, t in enumerate(tokens) if _name(t) == _EXTRA_OPTIONS]
            if idx:
                i = idx[-1]  # XLA keeps the last one
                theirs = tokens[i].split("=", 1)[1] if "=" in tokens[i] else ""
                have = {kv.split("=", 1)[0] for kv in theirs.split(",") if kv}
                missing = [k for k in keys.split(",") if k.split("=", 1)[0] not in have]
                if missing:
                    joined = ",".join([theirs, *missing] if theirs else missing)
                    tokens[i] = f"--{_EXTRA_OPTIONS}={joined}"
                    added.extend(missing)
                continue
        elif any(_name(t) in (name, f"no{name}") for t in tokens):
            continue
        tokens.append(flag)
        added.append(flag)
    return " ".join(tokens), added


def apply_xla_defaults() -> list[str]:
    """Append `xla_cpu_flags()` to `os.environ["XLA_FLAGS"]`.

    Options the user has already set in XLA_FLAGS are kept as they are (an
    option is never given twice). Does nothing if `TUNNEL_JAX_XLA_DEFAULTS` is
    `0` (or `off`), if a JAX backend has already started (XLA has then read
    its flags), or if the installed jaxlib is not one the flags were checked on
    (0.10.x) unless `TUNNEL_JAX_XLA_DEFAULTS` is `1`. Called by
    `configure(xla_cpu_flags=True)`.

    **Returns:** the flags (or `xla_backend_extra_options` keys) it added; empty
    when it did nothing.
    """
    choice = os.environ.get("TUNNEL_JAX_XLA_DEFAULTS", "").strip().lower()
    if choice in _OFF:
        return []
    if choice not in _ON and not _checked_jaxlib():
        return []
    if _backends_initialised():
        return []
    flags, added = _merge(os.environ.get("XLA_FLAGS", ""), xla_cpu_flags())
    if added:
        os.environ["XLA_FLAGS"] = flags
    return added


def cache_dir() -> Path | None:
    """Where `enable_compilation_cache` puts JAX's persistent compilation cache.

    **Returns:** `$TUNNEL_JAX_CACHE_DIR` if set, else
    `$XDG_CACHE_HOME/tunnel-jax/jax`, else `~/.cache/tunnel-jax/jax`; None if
    `TUNNEL_JAX_CACHE_DIR` is `0` or `off`.
    """
    env = os.environ.get("TUNNEL_JAX_CACHE_DIR")
    if env is not None and env.strip():
        if env.strip().lower() in _OFF:
            return None
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "tunnel-jax" / "jax"


def enable_compilation_cache() -> Path | None:
    """Switch on JAX's persistent compilation cache in `cache_dir()`.

    A compiled map, solve or tune is then read back from disk by the next process
    instead of being compiled again (the key includes the XLA flags and versions).
    Compiles of at least 0.2 s, of any size, are cached. A cache directory the
    user gave JAX (`JAX_COMPILATION_CACHE_DIR` or `jax.config`) is kept unless
    `TUNNEL_JAX_CACHE_DIR` is set, and so are the user's own thresholds. If the
    folder cannot be created, it warns and leaves the cache off. Called by
    `configure(compilation_cache=True)`.

    **Returns:** the cache directory in use, or None if the cache is off.
    """
    import jax

    path = cache_dir()
    if path is None:
        return None
    theirs = jax.config.jax_compilation_cache_dir  # type: ignore[attr-defined]
    if theirs and "TUNNEL_JAX_CACHE_DIR" not in os.environ:
        return Path(theirs)
    try:
        path.mkdir(parents=True, exist_ok=True)
        if not os.access(path, os.W_OK | os.X_OK):
            raise PermissionError(f"{path} is not writable")
    except OSError as e:
        warnings.warn(
            f"tunnel-jax: no persistent compilation cache ({e}); set "
            "TUNNEL_JAX_CACHE_DIR to a writable folder, or to 0 to silence this.",
            RuntimeWarning,
            stacklevel=2,
        )
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    if "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES" not in os.environ:
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return path


def _host_device_count(host_devices) -> int | None:
    """The number of host devices asked for (None: leave XLA's)."""
    env = os.environ.get("TUNNEL_JAX_HOST_DEVICES", "").strip().lower()
    if host_devices is None:
        return None
    if host_devices == "all":
        if env in _OFF + ("1",):
            return None
        if any(
            _name(t) == _DEVICE_COUNT for t in os.environ.get("XLA_FLAGS", "").split()
        ):
            return None  # the user's own device count in XLA_FLAGS
        if env and env not in ("auto",) + _ON:
            try:
                return max(1, int(env))
            except ValueError:
                warnings.warn(
                    f"TUNNEL_JAX_HOST_DEVICES = {env!r} is not a number, 'auto' or "
                    "'off'; using one device per core.",
                    stacklevel=3,
                )
        return os.cpu_count() or 1
    if isinstance(host_devices, bool) or not isinstance(host_devices, int):
        raise ValueError(
            f"host_devices = {host_devices!r} must be None, 'all' or an integer >= 1."
        )
    if host_devices < 1:
        raise ValueError(f"host_devices = {host_devices} must be >= 1.")
    return host_devices


def configure(
    *,
    x64: bool = True,
    host_devices: int | str | None = None,
    compilation_cache: bool | str | Path = False,
    xla_cpu_flags: bool = False,
    error_if: bool | None = None,
) -> dict:
    """Apply tunnel-jax's process-wide settings (nothing is applied at import).

    **Arguments:**

    - `x64`: switch `jax_enable_x64` on (default; `False` leaves the process's
      setting as it is).
    - `host_devices`: `"all"` for one host (CPU) device per core, an integer for
      that many, None (default) to leave XLA's. Needs JAX not to have started a
      backend yet (otherwise it changes nothing, and warns for an integer).
    - `compilation_cache`: True for JAX's persistent compilation cache in
      `cache_dir()`, a folder for that folder, False (default) for none.
    - `xla_cpu_flags`: True to append `xla_cpu_flags()` to `XLA_FLAGS` (see the
      module docstring for what they do to other programs); before a backend
      starts only.
    - `error_if`: True to make a traced out-of-range parameter raise (through
      `equinox.error_if`, naming the field and its range) instead of coming back
      `failed` with NaN outputs; False for the default; None (default) to leave it.

    **Returns:** a dict of what was applied: `x64`, `host_devices`,
    `compilation_cache` (the folder or None), `xla_flags` (the flags added),
    `error_if`.
    """
    import jax

    done: dict = {"x64": bool(jax.config.jax_enable_x64)}  # type: ignore[attr-defined]
    n = _host_device_count(host_devices)
    if n is not None:
        if _backends_initialised():
            have = len(jax.devices("cpu"))
            if have != n and host_devices != "all":
                warnings.warn(
                    f"tunnel_jax.configure(host_devices={host_devices!r}): JAX has "
                    f"already started with {have} CPU device(s); call configure "
                    "before any JAX computation to get more.",
                    RuntimeWarning,
                    stacklevel=2,
                )
            done["host_devices"] = have
        else:
            jax.config.update("jax_num_cpu_devices", int(n))
            done["host_devices"] = int(n)
    done["xla_flags"] = apply_xla_defaults() if xla_cpu_flags else []
    if compilation_cache:
        if not isinstance(compilation_cache, bool):
            os.environ["TUNNEL_JAX_CACHE_DIR"] = str(compilation_cache)
        done["compilation_cache"] = enable_compilation_cache()
    else:
        done["compilation_cache"] = None
    if x64:
        jax.config.update("jax_enable_x64", True)
        done["x64"] = True
    if error_if is not None:
        _LIBRARY["error_if"] = bool(error_if)
    done["error_if"] = _LIBRARY["error_if"]
    return done


#: tunnel-jax's own settings (no JAX or process state): see `configure`.
_LIBRARY = {"error_if": False}


def traced_error_if() -> bool:
    """True when `configure(error_if=True)` asked traced out-of-range parameters to
    raise (`equinox.error_if`) instead of failing the point with NaN outputs."""
    return _LIBRARY["error_if"]
