"""matplotlib drawing in the paper's grayscale style."""

from __future__ import annotations

import matplotlib


matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


__all__ = ["hysteresis", "time_histories"]

#: line styles per system, as in the paper's figures
STYLES = {
    "fixed": dict(color="0.55", lw=0.8, ls="-", label="non-isolated"),
    "isolated": dict(color="k", lw=0.8, ls="-", label="isolated only"),
    "hmd": dict(color="k", lw=1.6, ls="--", label="HMD"),
    "hmdi": dict(color="k", lw=1.8, ls="-", label="HMDI"),
}


def time_histories(histories: dict, path: str | None = None, *, g: float = 9.81):
    """Draw a_c/g, u2 and u_h against time for several runs.

    **Arguments:**

    - `histories`: `{label: TimeHistory}`; labels `"fixed"`, `"isolated"`, `"hmd"`,
      `"hmdi"` get the paper's styles.
    - `path`: PNG to write (optional).
    - `g`: to normalise accelerations.

    **Returns:** the matplotlib Figure.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for label, th in histories.items():
        style = dict(STYLES.get(label, dict(lw=1.0, label=label)))
        t = np.asarray(th.t)
        axes[0].plot(t, np.asarray(th.outputs["a_c"]) / g, **style)
        if "u2" in th.outputs:
            axes[1].plot(t, np.asarray(th.outputs["u2"]), **style)
        if "u_h" in th.outputs:
            axes[2].plot(t, np.asarray(th.outputs["u_h"]), **style)
    axes[0].set_ylabel(r"$a_c/g$")
    axes[1].set_ylabel(r"$u_2$ (m)")
    axes[2].set_ylabel(r"$u_h$ (m)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(loc="upper right", frameon=False, fontsize=8)
    for ax in axes:
        ax.axhline(0.0, color="0.8", lw=0.5, zorder=0)
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
    return fig


def hysteresis(th, path: str | None = None, *, ax=None):
    """HMDI hysteresis loop: F_h against Delta_h (Fig. 14, right column).

    **Arguments:** a `TimeHistory` of the `"hmdi"` system, an optional PNG path and
    axes.

    **Returns:** the matplotlib Figure.
    """
    fig = None
    if ax is None:
        fig, ax = plt.subplots(figsize=(4, 3.5))
    ax.plot(np.asarray(th.outputs["Delta_h"]), np.asarray(th.outputs["F_h"]) / 1e3,
            color="k", lw=0.8)  # fmt: skip
    ax.set_xlabel(r"$\Delta_h$ (m)")
    ax.set_ylabel(r"$F_h$ (kN)")
    fig = fig or ax.figure
    fig.tight_layout()
    if path:
        fig.savefig(path, dpi=120)
    return fig
