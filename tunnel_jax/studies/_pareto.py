"""Pareto fronts of (a_c/g, u2/(2 l_x)) by sweeping the displacement limit of
`tune`, and their plot over a map."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from jaxtyping import ArrayLike, Float

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ._band import FrequencyBand
from ._checks import _check_fields
from ._reduction import AbstractReduction
from ._tune import TuneResult, _check_bounds, _check_starts, tune


__all__ = ["ParetoFront", "pareto_front", "plot_pareto"]


# ---------------------------------------------------------------- Pareto front
@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """The (a_c/g, u2/(2 l_x)) trade-off of `pareto_front`, one row per limit.

    **Fields:** `limits` (the u2/(2 l_x) limits swept; the first is the
    unconstrained optimum's own u2, i.e. no active limit), `a_c_max_g`,
    `u2_norm` (true peaks at each optimum), `feasible`, `converged`,
    `nondominated` (feasible and not dominated by another row), `values`
    (`{field: array}` of the optima), `vary`, and `results`, the `TuneResult`s.
    """

    vary: tuple[str, ...]
    limits: np.ndarray
    a_c_max_g: np.ndarray
    u2_norm: np.ndarray
    feasible: np.ndarray
    converged: np.ndarray
    nondominated: np.ndarray
    values: dict[str, np.ndarray]
    results: tuple[TuneResult, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: one dict per limit (as `TuneResult.as_dict`, plus `limit`
        and `nondominated`)."""
        rows = []
        for i, r in enumerate(self.results):
            rows.append(
                {
                    "limit": float(self.limits[i]),
                    **r.as_dict(),
                    "nondominated": bool(self.nondominated[i]),
                }
            )
        return {"vary": list(self.vary), "front": rows}


def _nondominated(a, u, ok) -> np.ndarray:
    out = np.zeros(a.shape, bool)
    for i in range(a.size):
        if not ok[i]:
            continue
        better = ok & (a <= a[i]) & (u <= u[i]) & ((a < a[i]) | (u < u[i]))
        out[i] = not better.any()
    return out


def pareto_front(
    structure: Structure,
    design: Design,
    records: Record | FrequencyBand | Sequence[Record],
    limits: Float[ArrayLike, " m"] | Sequence[float] | None = None,
    *,
    n: int = 6,
    lowest: float = 0.6,
    objective: Literal["mean", "worst", "single"] | AbstractReduction = "mean",
    vary: Sequence[str] | str = ("T_h", "eta_I"),
    bounds: Mapping[str, tuple[float, float]] | None = None,
    starts: int = 8,
    **tune_kwargs,
) -> ParetoFront:
    """The front of (a_c/g, u2/(2 l_x)) by sweeping the displacement limit of `tune`.

    First the unconstrained optimum (its u2 is the largest limit worth asking);
    then `tune` with each limit, from the same starts plus the previous optimum
    (warm start). The compiled solve is shared by all limits.

    **Arguments:**

    - `structure`, `design`, `records`, `objective`, `vary`, `bounds`, `starts`
      and `**tune_kwargs`: as for `tune`.
    - `limits`: the u2/(2 l_x) limits; default `n` values from the unconstrained
      optimum's u2 down to `lowest` times it.
    - `n`, `lowest`: the default sweep.

    **Returns:** a `ParetoFront`. Rows whose limit cannot be met are kept with
    `feasible = False` (and left out of `nondominated`).
    """
    if not (isinstance(n, int) and n >= 2):
        raise ParameterError(f"n = {n!r} must be an integer >= 2.")
    if not 0 < lowest < 1:
        raise ParameterError(f"lowest = {lowest!r} must be in (0, 1).")
    vary = _check_fields(vary, what="vary")
    lo, hi = _check_bounds(bounds, vary, structure, design)
    base = _check_starts(starts, structure, design, vary, lo, hi)
    # Every run has len(base) + 1 starts (the warm start first), so that all of
    # them share one compiled solve.
    free = tune(
        structure,
        design,
        records,
        objective,
        vary,
        bounds,
        None,
        np.vstack([base[:1], base]),
        **tune_kwargs,
    )
    if limits is None:
        limits = free.u2_norm * np.linspace(1.0, lowest, n)[1:]
    else:
        limits = np.asarray(limits, dtype=float)
        if (
            limits.ndim != 1
            or limits.size == 0
            or not np.all(np.isfinite(limits) & (limits > 0))
        ):
            raise ParameterError("limits must be a non-empty 1-D array of values > 0.")
        limits = np.sort(limits)[::-1]
    results = [free]
    prev = np.array([free.values[f] for f in vary])
    for lim in limits:
        r = tune(
            structure,
            design,
            records,
            objective,
            vary,
            free.bounds,
            float(lim),
            np.vstack([prev, base]),
            **tune_kwargs,
        )
        results.append(r)
        if r.feasible:
            prev = np.array([r.values[f] for f in vary])
    a = np.array([r.a_c_max_g for r in results])
    u = np.array([r.u2_norm for r in results])
    feasible = np.array([r.feasible for r in results])
    return ParetoFront(
        vary=vary,
        limits=np.concatenate([[free.u2_norm], limits]),
        a_c_max_g=a,
        u2_norm=u,
        feasible=feasible,
        converged=np.array([r.converged for r in results]),
        nondominated=_nondominated(a, u, feasible),
        values={f: np.array([r.values[f] for r in results]) for f in vary},
        results=tuple(results),
    )


def plot_pareto(front: ParetoFront, ds, path: str | None = None, *, title: str = ""):
    """The front drawn over a map, in the grayscale style of the performance maps:
    (a) a_c/g shaded over the map's two fields (lighter = lower, a robust upper
    limit stated on the colour bar, `plot.colour_limits`), the u2/(2 l_x) limits as labelled dashed
    contours and the tuned optima as points; (b) the front in the
    (u2/(2 l_x), a_c/g) plane over the map's points.

    **Arguments:**

    - `front`: a `ParetoFront` whose first two varied fields are the map's dims.
    - `ds`: a Dataset with two dims named after fields and variables `a_c_max_g`
      and `u2_norm` (`performance_map`, or `sensitivity_map` with
      `output=("a_c_max_g", "u2_norm")`).
    - `path`: where to save the PNG (None: do not save).
    - `title`: the figure title.

    **Returns:** the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    for k in ("a_c_max_g", "u2_norm"):
        if k not in ds:
            raise ParameterError(f"plot_pareto: the map has no variable {k!r}.")
    xname, yname = ds["a_c_max_g"].dims
    if not {xname, yname} <= set(front.vary):
        raise ParameterError(
            f"plot_pareto: the map's fields ({xname}, {yname}) are not varied by the "
            f"front ({', '.join(front.vary)})."
        )
    from .. import plot as _plot

    xv, yv = ds[xname].values, ds[yname].values
    A, U = ds["a_c_max_g"].values.T, ds["u2_norm"].values.T
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(7.2, 3.3), constrained_layout=True)
    # (left) the a_c/g map in the house style of the performance maps
    lo, hi, vmax = _plot.colour_limits(ds, "a_c_max_g")
    bounds = _plot._nice_levels(lo, hi, 14)
    clipped = vmax > bounds[-1] * (1 + 1e-9)
    cf = ax.contourf(
        xv,
        yv,
        np.minimum(A, bounds[-1]),
        levels=bounds,
        cmap="Greys",
        extend="max" if clipped else "neither",
    )
    ax.contour(xv, yv, A, levels=bounds, colors="0.35", linewidths=0.3)
    label = r"$a_c/g$ (shading)"
    if clipped:
        label += _plot._clip_note(bounds[-1], vmax)
    cb = fig.colorbar(cf, ax=ax, pad=0.02)
    cb.set_label(label, fontsize=7)
    cb.ax.tick_params(labelsize=7)
    handles = []
    levels = np.unique(np.round(front.limits[1:], 6))
    if levels.size and np.nanmin(U) < levels.max() and np.nanmax(U) > levels.min():
        cs = ax.contour(
            xv, yv, U, levels=levels, colors="k", linewidths=1.0, linestyles="--"
        )
        ax.clabel(cs, fmt="%.3g", fontsize=6)
        handles.append(
            plt.Line2D(
                [],
                [],
                color="k",
                lw=1.0,
                ls="--",
                label=r"$u_2/(2l_x)$ = limit (labelled)",
            )
        )
    ok = front.feasible
    px, py = front.values[xname], front.values[yname]
    ax.plot(px[ok], py[ok], "o-", color="k", mfc="w", ms=4, lw=0.8, clip_on=False)
    handles.append(
        plt.Line2D(
            [],
            [],
            color="k",
            mfc="w",
            marker="o",
            lw=0.8,
            label="tuned optima, one per limit",
        )
    )
    if (~ok).any():
        ax.plot(px[~ok], py[~ok], "x", color="k", ms=5, clip_on=False)
        handles.append(
            plt.Line2D([], [], color="k", marker="x", ls="", label="limit not met")
        )
    ax.set_xlim(xv[0], xv[-1])
    ax.set_ylim(yv[0], yv[-1])
    ax.set_xlabel(_plot._label(xname), fontsize=9)
    ax.set_ylabel(_plot._label(yname), fontsize=9)
    ax.tick_params(labelsize=8)
    ax.set_title("(a) designs", fontsize=9, loc="left")
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.2),
        ncol=2,
        fontsize=7,
        frameon=False,
        handlelength=2.5,
    )
    # (right) the trade-off plane
    bx.scatter(U.ravel(), A.ravel(), s=4, color="0.75", lw=0, label="map points")
    nd = front.nondominated
    order = np.argsort(front.u2_norm[nd])
    uf, af = front.u2_norm[nd][order], front.a_c_max_g[nd][order]
    bx.plot(
        uf, af, "o-", color="k", mfc="w", ms=4, lw=1.4, label="Pareto front (tuned)"
    )
    if uf.size:  # zoom on the front and the map points around it
        u0, u1 = min(uf.min(), np.nanmin(U)), max(uf.max(), np.nanquantile(U, 0.25))
        a0, a1 = min(af.min(), np.nanmin(A)), max(af.max(), np.nanquantile(A, 0.25))
        bx.set_xlim(u0 - 0.05 * (u1 - u0), u1 + 0.05 * (u1 - u0))
        bx.set_ylim(a0 - 0.05 * (a1 - a0), a1 + 0.05 * (a1 - a0))
    bx.set_xlabel(r"peak $u_2/(2l_x)$", fontsize=9)
    bx.set_ylabel(r"peak $a_c/g$", fontsize=9)
    bx.tick_params(labelsize=8)
    bx.set_title("(b) trade-off", fontsize=9, loc="left")
    from matplotlib.ticker import MaxNLocator

    bx.xaxis.set_major_locator(MaxNLocator(5))
    bx.legend(
        loc="upper center",
        bbox_to_anchor=(0.5, -0.2),
        ncol=2,
        fontsize=7,
        frameon=False,
    )
    if title:
        fig.suptitle(title, fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=200)
    return fig
