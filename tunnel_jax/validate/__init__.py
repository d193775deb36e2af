"""Cross-checks of tunnel-jax against independent engines.

- `tunnel_jax.validate.opensees`: the same reduced-order model (Eq. 16) built in
  OpenSeesPy, with the comparison table of issue 6. It needs the optional
  dependency OpenSeesPy (`pip install "tunnel-jax[validate]"`), which is imported
  only when one of its functions runs.
"""

__all__ = ["opensees"]


def __getattr__(name):
    if name == "opensees":
        import importlib

        return importlib.import_module(f"{__name__}.opensees")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
