"""Process-level defaults: XLA:CPU flags, host devices and the compilation cache.

`import tunnel_jax` calls `apply_xla_defaults` and `apply_device_default` (before
any JAX backend starts) and `enable_compilation_cache`; the command line also calls
`use_all_cores` first thing.
Each one leaves alone what the user has already set, and each can be switched off
by an environment variable:

- `TUNNEL_JAX_XLA_DEFAULTS=0`: no XLA flags are added; `=1` adds them even on a
  jaxlib they were not checked on (by default they are added only on jaxlib
  0.10.x: XLA aborts the process on a flag it does not know, and the crash study
  in benchmarks/README.md is version-specific).
- `TUNNEL_JAX_HOST_DEVICES=N`: N host (CPU) devices; `off` (or `1`) leaves XLA's
  single CPU device; by default one per core, so that the batch runner shards every
  map over all cores.
- `TUNNEL_JAX_CACHE_DIR=/path`: the persistent compilation cache lives there
  (default `$XDG_CACHE_HOME/tunnel-jax/jax`, else `~/.cache/tunnel-jax/jax`);
  `TUNNEL_JAX_CACHE_DIR=0` or `off` switches it off.

XLA reads `XLA_FLAGS` once, when JAX starts its first backend (the first
computation or `jax.devices()`), not when jax is imported; flags set later are
ignored, so these functions then do nothing.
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
    `import tunnel_jax`.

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


def use_all_cores() -> int:
    """Ask XLA for one host (CPU) device per core, for sharded maps.

    Sets `--xla_force_host_platform_device_count=<os.cpu_count()>` in XLA_FLAGS,
    unless the user has set that option or a JAX backend has already started.
    Called first thing by the command line, whatever `TUNNEL_JAX_HOST_DEVICES`
    says; `import tunnel_jax` calls it through `apply_device_default`.

    **Returns:** the number of host devices JAX has or will have: the user's
    value if set, the number of CPU devices if the backend has started, else
    `os.cpu_count()`.
    """
    for token in os.environ.get("XLA_FLAGS", "").split():
        if _name(token) == _DEVICE_COUNT and "=" in token:
            try:
                return int(token.split("=", 1)[1])
            except ValueError:
                break
    if _backends_initialised():
        import jax

        return len(jax.devices("cpu"))
    n = os.cpu_count() or 1
    flags, _ = _merge(os.environ.get("XLA_FLAGS", ""), [f"--{_DEVICE_COUNT}={n}"])
    os.environ["XLA_FLAGS"] = flags
    return n


def apply_device_default() -> int:
    """One host (CPU) device per core by default, for the runner to shard over.

    `TUNNEL_JAX_HOST_DEVICES=N` asks for N, `off` (or `0`, `1`) for XLA's single
    device. Like `use_all_cores`, it keeps a device count the user has set in
    XLA_FLAGS and does nothing once a JAX backend has started. Called by
    `import tunnel_jax`: JAX programs of the importing process see the CPU as
    several devices (`jax.devices()`); computations still run on the first one
    unless they are sharded.

    **Returns:** the number of host devices JAX has or will have.
    """
    choice = os.environ.get("TUNNEL_JAX_HOST_DEVICES", "").strip().lower()
    if choice in _OFF + ("1",):
        return 1
    if choice and choice not in ("auto",) + _ON:
        try:
            n = int(choice)
        except ValueError:
            warnings.warn(
                f"TUNNEL_JAX_HOST_DEVICES = {choice!r} is not a number, 'auto' or "
                "'off'; using one device per core.",
                stacklevel=2,
            )
        else:
            if n >= 1 and not _backends_initialised():
                if not any(_name(t) == _DEVICE_COUNT
                           for t in os.environ.get("XLA_FLAGS", "").split()):  # fmt: skip
                    flags, _ = _merge(os.environ.get("XLA_FLAGS", ""),
                                      [f"--{_DEVICE_COUNT}={n}"])  # fmt: skip
                    os.environ["XLA_FLAGS"] = flags
                return use_all_cores()
    return use_all_cores()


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
    `import tunnel_jax`.

    **Returns:** the cache directory in use, or None if the cache is off.
    """
    import jax

    path = cache_dir()
    if path is None:
        return None
    theirs = jax.config.jax_compilation_cache_dir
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
