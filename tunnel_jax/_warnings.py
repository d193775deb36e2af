"""Warnings attributed to the user's code: the first frame outside tunnel-jax."""

from __future__ import annotations

import sys
import warnings


__all__ = ["warn_user"]

#: Modules whose frames are skipped: the package, and the wrappers that runtime type
#: checking (jaxtyping's import hook with beartype) puts around its functions.
_INTERNAL = frozenset({"tunnel_jax", "jaxtyping", "beartype"})


def warn_user(message: str, category: type[Warning] = RuntimeWarning) -> None:
    """`warnings.warn(message, category)` attributed to the first frame outside
    tunnel-jax: the user's call of the public function, however deep inside the
    package the warning is raised (no `stacklevel` to count by hand).

    **Arguments:**

    - `message`: the warning's text.
    - `category`: its class (default `RuntimeWarning`).
    """
    frame = sys._getframe(1)  # the caller: stacklevel 2 of warnings.warn here
    level = 2
    while frame.f_back is not None:
        if frame.f_globals.get("__name__", "").split(".", 1)[0] not in _INTERNAL:
            break
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
