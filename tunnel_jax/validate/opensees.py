"""The reduced-order model of Eq. 16 rebuilt in OpenSeesPy, and the comparison with
tunnel-jax (issue 6).

The OpenSees model is a 2-D frame model (ndm 2, ndf 3) with these nodes:

- `ground` at (0, 0), fixed: the far end of the soil springs;
- `tunnel` at (0, 0), mass m1, m1, J1; its u is the free DOF u1, its v and phi are
  tied to the frame node by `equalDOF` (Eq. 16 shares v1 and phi1);
- `frame` at (0, 0), mass m2, m2, J2: the retained node of every constraint, with
  DOFs (u2, v1, phi1);
- `content` at (x_c, y_c), a point mass m_c in u and v, tied to the frame by a
  rigid beam link (u = u2 - phi1 y_c, v = v1 + phi1 x_c);
- `corner` at (-l_x*, -l_y*), massless, tied to the frame by a rigid beam link, so
  its u is u2 + phi1 l_y*;
- `hmdi` at the corner's position, u free (u_h), v and phi fixed; mass M_h + M_I.

No node is both retained and constrained, so the Transformation handler needs no
chained constraints, and T^T M T of the nodal masses is exactly the mass matrix of
Eq. 16 (see `assembled_matrices`).

Elements (all `zeroLength`):

- soil, ground-tunnel: Elastic with damping, 2 k_s l_y / 2 c_s l_y (u),
  2 k_s l_x / 2 c_s l_x (v), (2/3)(l_x^3 + l_y^3) k_s / c_s (rotation);
- isolators, tunnel-frame in u: Elastic 4 k_is with damping 4 c_is;
- HMDI link, hmdi-corner in u (deformation u_corner - u_h = Delta_h): OpenSees
  `BoucWen` with alpha = psi, ko = k_h, n, gamma_OS = beta/u_y^n,
  beta_OS = gamma/u_y^n, Ao = A, deltaA = deltaNu = deltaEta = 0 (the mapping of
  the paper notes, `shared/paper/NOTES.md`; OpenSees' z is u_y z of the paper), in
  parallel with a dashpot c_h when c_h > 0; a linear Elastic(k_h, c_h) for psi = 1.

The grounded inerter: the hmdi node carries M_h + M_I, so the inertance adds to the
u_h inertia, and a nodal load +M_I xdd_G (a Path series of the same record scaled
by M_I) cancels the part of the UniformExcitation load -(M_h + M_I) xdd_G that the
inerter does not feel: the u_h row gets -M_h xdd_G, as in Eq. 16.

Gravity is applied as nodal loads (-m g in v on the tunnel, frame and content nodes;
the HMDI mass has no vertical DOF in Eq. 16), solved statically and held with
`loadConst`. It deflects only v1 and phi1 and leaves Delta_h = 0 and z = 0, and the
model is linear in v1 and phi1, so it does not change the dynamic response; it is
applied anyway so that displacements match tunnel-jax, which starts from the static
equilibrium (u_c holds the static -phi1 y_c and u_h the static phi1 l_y*).

Time integration: Newmark average acceleration (gamma = 1/2, beta = 1/4), Newton
iterations, h = dt / substeps (10 by default) so every step ends on the linear
interpolation of the record between samples. OpenSees would start with zero
accelerations although xdd_G(0) != 0; one step of 1e-8 dt first puts the
accelerations in equilibrium with the load at t = 0. Outputs are taken at the
record's samples; the absolute content acceleration is the relative nodal
acceleration plus the ground acceleration.

OpenSeesPy holds one global model: every function here starts with `wipe()` and
leaves its own model in the domain.

Install: `pip install "tunnel-jax[validate]"` (or `pip install openseespy`); on
Debian/Ubuntu the OpenSees library also needs `apt-get install libblas3 liblapack3`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..ground._motion import Record
from ..model._params import Design, Structure
from ..systems._model import SystemName
from ._build import (
    OpenSeesModel,
    _scalar,
    assembled_matrices,
    bouc_wen_parameters,
    build_model,
    hysteresis_loop_opensees,
    natural_periods,
)
from ._compare import (
    PEAK_TOL,
    RECORD_FILES,
    RMS_TOL,
    Case,
    compare,
    convergence_check,
    format_table,
    load_records,
    run_both,
    standard_cases,
    validation_table,
)
from ._run import run_opensees, transfer_function_check


__all__ = [
    "PEAK_TOL",
    "RECORD_FILES",
    "RMS_TOL",
    "Case",
    "OpenSeesModel",
    "assembled_matrices",
    "bouc_wen_parameters",
    "build_model",
    "compare",
    "convergence_check",
    "format_table",
    "hysteresis_loop_opensees",
    "load_records",
    "natural_periods",
    "overlay_plot",
    "run_both",
    "run_opensees",
    "standard_cases",
    "transfer_function_check",
    "validation_table",
]


# ------------------------------------------------------------------------ plot
def overlay_plot(
    structure: Structure,
    design: Design,
    record: Record,
    path: str | os.PathLike,
    *,
    systems: Sequence[SystemName] = ("isolated", "hmdi"),
    substeps: int = 10,
    histories: Mapping[str, tuple[Mapping, Mapping]] | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Write a PNG of a_c and u_c against time for both engines (as Fig. 6).

    One column per system (default: uncontrolled and controlled). Rows: a_c (in g)
    with tunnel-jax solid grey and OpenSees dashed black, then their difference
    (OpenSees minus tunnel-jax) on its own scale, so that curves that coincide do
    not hide one another; then the same for u_c (m). Each difference panel states
    its peak relative to the response's peak.

    **Arguments:**

    - `structure`, `design`, `record`: the case (Fig. 6: content c1,
      `Design.tmd_benchmark()`, Kobe).
    - `path`: the PNG file to write.
    - `systems`: the systems to plot, one column each.
    - `substeps`: OpenSees steps per record interval.
    - `histories`: optional `{system: run_both(...)}` to skip the runs.
    - `title`, `dpi`: figure title and resolution.

    **Returns:** the path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    histories = dict(histories or {})
    g = _scalar("structure.g", structure.g) or 9.81
    fig = Figure(figsize=(3.6 * len(systems), 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(
        4,
        len(systems),
        squeeze=False,
        sharex=True,
        gridspec_kw=dict(height_ratios=[3, 1.3, 3, 1.3]),
    )
    labels = {"fixed": "non-isolated", "isolated": "uncontrolled", "hmdi": "controlled"}
    quantities = ((r"a_c", "a_c", g, "g"), (r"u_c", "u_c", 1.0, "m"))
    for j, system in enumerate(systems):
        if system not in histories:
            histories[system] = run_both(
                structure, design, record, system, substeps=substeps
            )
        a, b = histories[system]
        for i, (sym, q, scale, unit) in enumerate(quantities):
            ax, dx = axes[2 * i][j], axes[2 * i + 1][j]
            ta, ya = np.asarray(a["t"]), np.asarray(a[q]) / scale
            tb, yb = np.asarray(b["t"]), np.asarray(b[q]) / scale
            ax.plot(ta, ya, color="0.6", lw=1.6, label="tunnel-jax")
            ax.plot(tb, yb, "k--", lw=0.7, label="OpenSees")
            ax.set_ylabel(f"${sym}$ ({unit})", fontsize=8)
            diff = yb - np.interp(tb, ta, ya)
            big = float(np.max(np.abs(diff)))
            e = int(np.floor(np.log10(big))) if big > 0 else 0
            dx.plot(tb, diff / 10.0**e, "k", lw=0.6)
            dx.axhline(0.0, color="0.7", lw=0.5, zorder=0)
            m = big / 10.0**e or 1.0
            dx.set_ylim(-1.15 * m, 2.0 * m)  # headroom for the note, off the trace
            peak = float(np.max(np.abs(ya))) or 1.0
            dx.set_ylabel(rf"$\Delta {sym}$ ($10^{{{e}}}$ {unit})", fontsize=7)
            dx.text(
                0.01,
                0.93,
                f"OpenSees − tunnel-jax; max {big / peak:.1e} of the peak",
                transform=dx.transAxes,
                ha="left",
                va="top",
                fontsize=6,
                bbox=dict(fc="w", ec="none", alpha=0.8, pad=1),
            )
            for x in (ax, dx):
                x.tick_params(labelsize=7)
                x.grid(alpha=0.3)
        axes[0][j].set_title(labels.get(system, system), fontsize=9)
        axes[-1][j].set_xlabel("t (s)", fontsize=8)
        axes[0][j].legend(loc="upper right", fontsize=7, frameon=False)
    fig.suptitle(title or f"tunnel-jax vs OpenSees: {record.name}", fontsize=10)
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def _main() -> None:  # pragma: no cover - manual run
    import sys

    folder = (
        sys.argv[1]
        if len(sys.argv) > 1
        else (Path(__file__).resolve().parents[3] / "shared" / "records")
    )
    rows = validation_table(folder, progress=lambda s: print("...", s, flush=True))
    print(format_table(rows))
    print("all within limits:", all(r["ok"] for r in rows))


if __name__ == "__main__":  # pragma: no cover
    _main()
