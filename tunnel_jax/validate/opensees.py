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
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure, calibrate
from ..systems._model import DOFS, SYSTEMS, Model, as_system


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

#: Acceptance limits of issue 6: peaks within 1 %, RMS differences within 2 %.
PEAK_TOL = 0.01
RMS_TOL = 0.02

#: The shared records used by `standard_cases`: key -> (file name, dt, units).
RECORD_FILES: dict[str, tuple[str, float, str]] = {
    "kobe": ("kobe_takarazuka_000.slammer_full_cmps2.txt", 0.01, "cm/s2"),
    "parkfield": ("parkfield_cholame2_065.slammer_g.txt", 0.01, "g"),
}

_INSTALL_HINT = (
    "tunnel_jax.validate.opensees needs OpenSeesPy. Install it with "
    '`pip install "tunnel-jax[validate]"` (or `pip install openseespy`); on '
    "Debian/Ubuntu the OpenSees library also needs BLAS and LAPACK: "
    "`apt-get install libblas3 liblapack3`."
)

# Tags.
_N = {"ground": 1, "tunnel": 2, "frame": 3, "content": 4, "corner": 5, "hmdi": 6}
_MAT_SOIL = (1, 2, 3)
_MAT_ISO, _MAT_LINK, _MAT_BW, _MAT_DASH = 4, 5, 6, 7
_ELE_SOIL, _ELE_ISO, _ELE_LINK = 1, 2, 3
_TS_GRAVITY, _TS_GROUND, _TS_INERTER = 1, 2, 3
_PAT_GRAVITY, _PAT_GROUND, _PAT_INERTER = 1, 2, 3


def _ops():
    """openseespy.opensees, imported on first use."""
    try:
        import openseespy.opensees as ops
    except (ImportError, OSError, RuntimeError) as exc:  # missing package or libs
        raise ImportError(f"{_INSTALL_HINT} (import failed: {exc})") from exc
    return ops


def _scalar(name: str, x) -> float:
    a = np.asarray(x, dtype=float)
    if a.ndim != 0:
        raise ParameterError(
            f"{name} has shape {a.shape}: the OpenSees model takes scalar parameters "
            "only (no batches)."
        )
    return float(a)


def _check_system(system: str) -> None:
    if system not in SYSTEMS:
        raise ParameterError(
            f"system = {system!r} is unknown: use one of {', '.join(SYSTEMS)}."
        )


# ------------------------------------------------------------------------- model
@dataclass(frozen=True)
class OpenSeesModel:
    """What `build_model` put into the OpenSees domain.

    **Fields:** `system`; `nodes` (name -> tag); `dofs` (tunnel-jax DOF name ->
    (node tag, OpenSees dof)); `values` (the SI numbers used: masses, device
    coefficients, geometry); `bouc_wen` (the OpenSees BoucWen arguments, or None
    for a linear link or no link); `gravity` (whether gravity was applied).
    """

    system: str
    nodes: dict[str, int]
    dofs: dict[str, tuple[int, int]]
    values: dict[str, float]
    bouc_wen: dict[str, float] | None = None
    gravity: bool = True
    elements: dict[str, int] = field(default_factory=dict)


def bouc_wen_parameters(design: Design, k_h: float) -> dict[str, float]:
    """OpenSees `BoucWen` arguments for the paper's Bouc-Wen law (NOTES.md).

    alpha = psi, ko = k_h, n = n, gamma_OS = beta/u_y^n, beta_OS = gamma/u_y^n,
    Ao = A and no degradation (deltaA = deltaNu = deltaEta = 0). OpenSees' z is
    u_y z of the paper, so its force alpha ko Delta + (1 - alpha) ko z_OS equals
    psi k_h Delta + (1 - psi) k_h u_y z.

    **Returns:** a dict in the order of the OpenSees command.
    """
    n = _scalar("design.n", design.n)
    u_y = _scalar("design.u_y", design.u_y)
    return {
        "alpha": _scalar("design.psi", design.psi),
        "ko": float(k_h),
        "n": n,
        "gamma": _scalar("design.beta", design.beta) / u_y**n,
        "beta": _scalar("design.gamma", design.gamma) / u_y**n,
        "Ao": _scalar("design.A", design.A),
        "deltaA": 0.0,
        "deltaNu": 0.0,
        "deltaEta": 0.0,
    }


def _values(structure: Structure, design: Design) -> dict[str, float]:
    c = calibrate(structure, design)
    names_s = ("m1", "J1", "l_x", "l_y", "m2", "J2", "l_x_star", "l_y_star")
    v = {k: _scalar(f"structure.{k}", getattr(structure, k)) for k in names_s}
    for k in ("m_c", "x_c", "y_c", "g"):
        v[k] = _scalar(f"structure.{k}", getattr(structure, k))
    for k in ("k_s", "c_s", "k_is", "c_is", "M_h", "M_I", "k_h", "c_h"):
        v[k] = _scalar(k, getattr(c, k))
    v["psi"] = _scalar("design.psi", design.psi)
    return v


def _bouc_wen_material(ops, tag, bw: Mapping[str, float], tol, max_iter) -> None:
    ops.uniaxialMaterial("BoucWen", tag, *bw.values(), float(tol), int(max_iter))


def build_model(
    structure: Structure,
    design: Design,
    system: str = "hmdi",
    *,
    gravity: bool = True,
    bw_tol: float = 1e-12,
    bw_max_iter: int = 50,
) -> OpenSeesModel:
    """Build the reduced-order model of Eq. 16 (or Eq. 27) in the OpenSees domain.

    The domain is wiped first. With `gravity=True` the static gravity state is
    solved and held (`loadConst`, time reset to 0), so the model is ready for a
    transient analysis from the static equilibrium.

    **Arguments:**

    - `structure`, `design`: scalar parameters (no batches).
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"`.
    - `gravity`: apply gravity (see the module docstring for why it does not change
      the dynamic response).
    - `bw_tol`, `bw_max_iter`: tolerance on z (in OpenSees' length units) and
      iteration cap of the BoucWen material's local Newton solve.

    **Returns:** an `OpenSeesModel` describing the tags.
    """
    _check_system(system)
    # What to build follows from the system's DOFs: a frame where it has u2, the
    # HMDI where it has u_h.
    dofs = as_system(system).dofs
    has_frame, has_hmdi = "u2" in dofs, "u_h" in dofs
    ops = _ops()
    v = _values(structure, design)
    N = _N
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)

    ops.node(N["ground"], 0.0, 0.0)
    ops.fix(N["ground"], 1, 1, 1)
    ops.node(N["tunnel"], 0.0, 0.0)
    ops.mass(N["tunnel"], v["m1"], v["m1"], v["J1"])
    nodes = {"ground": N["ground"], "tunnel": N["tunnel"]}
    elements = {"soil": _ELE_SOIL}
    if not has_frame:
        master = N["tunnel"]
        dofs = {"u1": (master, 1), "v1": (master, 2), "phi1": (master, 3)}
    else:
        master = N["frame"]
        ops.node(master, 0.0, 0.0)
        ops.mass(master, v["m2"], v["m2"], v["J2"])
        ops.equalDOF(master, N["tunnel"], 2, 3)
        nodes["frame"] = master
        dofs = {"u1": (N["tunnel"], 1), "v1": (master, 2), "phi1": (master, 3)}
        dofs["u2"] = (master, 1)
    ops.node(N["content"], v["x_c"], v["y_c"])
    ops.mass(N["content"], v["m_c"], v["m_c"], 0.0)
    ops.rigidLink("beam", master, N["content"])
    nodes["content"] = N["content"]

    # Soil: Kelvin-Voigt springs in u, v and rotation at the tunnel centre.
    lx3ly3 = 2.0 / 3.0 * (v["l_x"] ** 3 + v["l_y"] ** 3)
    for tag, factor in zip(
        _MAT_SOIL, (2 * v["l_y"], 2 * v["l_x"], lx3ly3), strict=True
    ):
        ops.uniaxialMaterial("Elastic", tag, factor * v["k_s"], factor * v["c_s"])
    ops.element(
        "zeroLength", _ELE_SOIL, N["ground"], N["tunnel"],
        "-mat", *_MAT_SOIL, "-dir", 1, 2, 3,
    )  # fmt: skip

    bw = None
    if has_frame:
        ops.uniaxialMaterial("Elastic", _MAT_ISO, 4 * v["k_is"], 4 * v["c_is"])
        ops.element(
            "zeroLength", _ELE_ISO, N["tunnel"], master, "-mat", _MAT_ISO, "-dir", 1
        )
        elements["isolators"] = _ELE_ISO
    if has_hmdi:
        xs, ys = -v["l_x_star"], -v["l_y_star"]
        ops.node(N["corner"], xs, ys)
        ops.rigidLink("beam", master, N["corner"])
        ops.node(N["hmdi"], xs, ys)
        ops.fix(N["hmdi"], 0, 1, 1)
        ops.mass(N["hmdi"], v["M_h"] + v["M_I"], 0.0, 0.0)
        nodes.update(corner=N["corner"], hmdi=N["hmdi"])
        dofs["u_h"] = (N["hmdi"], 1)
        if v["psi"] == 1.0:
            ops.uniaxialMaterial("Elastic", _MAT_LINK, v["k_h"], v["c_h"])
        else:
            bw = bouc_wen_parameters(design, v["k_h"])
            if v["c_h"] > 0:
                _bouc_wen_material(ops, _MAT_BW, bw, bw_tol, bw_max_iter)
                ops.uniaxialMaterial("Elastic", _MAT_DASH, 0.0, v["c_h"])
                ops.uniaxialMaterial("Parallel", _MAT_LINK, _MAT_BW, _MAT_DASH)
            else:
                _bouc_wen_material(ops, _MAT_LINK, bw, bw_tol, bw_max_iter)
        # i = hmdi, j = corner: deformation u_corner - u_h = Delta_h.
        ops.element(
            "zeroLength", _ELE_LINK, N["hmdi"], N["corner"], "-mat", _MAT_LINK,
            "-dir", 1,
        )  # fmt: skip
        elements["link"] = _ELE_LINK

    gravity = bool(gravity) and v["g"] > 0
    if gravity:
        ops.timeSeries("Constant", _TS_GRAVITY)
        ops.pattern("Plain", _PAT_GRAVITY, _TS_GRAVITY)
        ops.load(N["tunnel"], 0.0, -v["m1"] * v["g"], 0.0)
        if has_frame:
            ops.load(master, 0.0, -v["m2"] * v["g"], 0.0)
        ops.load(N["content"], 0.0, -v["m_c"] * v["g"], 0.0)
        _static_setup(ops)
        ops.integrator("LoadControl", 1.0)
        ops.analysis("Static")
        if ops.analyze(1) != 0:
            raise RuntimeError("OpenSees: the static gravity analysis failed.")
        ops.loadConst("-time", 0.0)
        ops.wipeAnalysis()
    return OpenSeesModel(system, nodes, dofs, v, bw, gravity, elements)


def _static_setup(ops, tol: float = 1e-12, max_iter: int = 50) -> None:
    ops.wipeAnalysis()
    ops.constraints("Transformation")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", tol, max_iter)
    ops.algorithm("Newton")


# ------------------------------------------------------------- model checks
def assembled_matrices(
    structure: Structure, design: Design, system: str = "hmdi"
) -> dict[str, np.ndarray]:
    """The M, C and K that OpenSees assembles, in tunnel-jax's DOF order.

    Uses the `GimmeMCK` integrator on a fresh model without gravity. K holds the
    initial tangent of the HMDI link, k_h (psi + (1 - psi) A), so it equals
    `Model.matrices()["K"] + (1 - psi) A k_h b b^T`.

    **Returns:** a dict with keys `M`, `C`, `K` and `dofs` (the names).
    """
    ops = _ops()
    info = build_model(structure, design, system, gravity=False)
    out = {}
    for key, coef in (("M", (1.0, 0.0, 0.0)), ("C", (0.0, 1.0, 0.0)),
                      ("K", (0.0, 0.0, 1.0))):  # fmt: skip
        _static_setup(ops)
        ops.algorithm("Linear")
        ops.integrator("GimmeMCK", *coef)
        ops.analysis("Transient")
        ops.analyze(1, 0.0)
        size = ops.systemSize()
        A = np.array(ops.printA("-ret"), dtype=float).reshape(size, size)
        eqs = [ops.nodeDOFs(node)[dof - 1] for node, dof in info.dofs.values()]
        out[key] = A[np.ix_(eqs, eqs)]
        ops.wipeAnalysis()
    out["dofs"] = tuple(info.dofs)
    return out


def natural_periods(
    structure: Structure, design: Design, system: str = "isolated"
) -> np.ndarray:
    """Undamped natural periods (s, descending) of the OpenSees model by `ops.eigen`.

    For the HMDI the link enters with its initial tangent (see
    `assembled_matrices`).
    """
    ops = _ops()
    build_model(structure, design, system, gravity=False)
    _static_setup(ops)
    n = len(DOFS[system])
    lam = np.asarray(ops.eigen("-fullGenLapack", n), dtype=float)
    ops.wipeAnalysis()
    return np.sort(2 * np.pi / np.sqrt(lam))[::-1]


def hysteresis_loop_opensees(
    ts: Sequence[float] | np.ndarray,
    amplitude: float,
    *,
    omega: float = 1.0,
    k_h: float = 1.0,
    psi: float = 0.0,
    A: float = 1.0,
    beta: float = -0.5,
    gamma: float = 0.25,
    n: float = 1.0,
    u_y: float = 0.1,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """The OpenSees `BoucWen` link under Delta = amplitude sin(omega t).

    A zeroLength element with the mapped material (`bouc_wen_parameters`) between
    a fixed node and a node driven by `DisplacementControl` through the
    displacements at `ts` (static; the law is rate-independent). The same set-up
    as `tunnel_jax.hysteresis_loop`, which it is meant to be compared with.

    **Returns:** `(delta, F_h)` at `ts`.
    """
    ops = _ops()
    ts = np.asarray(ts, dtype=float)
    delta = amplitude * np.sin(omega * ts)
    design = Design(psi=psi, A=A, beta=beta, gamma=gamma, n=n, u_y=u_y)
    bw = bouc_wen_parameters(design, k_h)
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    ops.node(1, 0.0, 0.0)
    ops.node(2, 0.0, 0.0)
    ops.fix(1, 1, 1, 1)
    ops.fix(2, 0, 1, 1)
    _bouc_wen_material(ops, 1, bw, tol, 50)
    ops.element("zeroLength", 1, 1, 2, "-mat", 1, "-dir", 1)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.load(2, 1.0, 0.0, 0.0)
    force = np.zeros_like(delta)
    force[0] = ops.eleResponse(1, "force")[3] if delta[0] == 0 else np.nan
    for i in range(1, delta.size):
        _static_setup(ops)
        ops.integrator("DisplacementControl", 2, 1, float(delta[i] - delta[i - 1]))
        ops.analysis("Static")
        if ops.analyze(1) != 0:
            raise RuntimeError(
                f"OpenSees: the displacement-controlled step {i} failed."
            )
        force[i] = ops.eleResponse(1, "force")[3]
    ops.wipeAnalysis()
    return delta, force


# -------------------------------------------------------------------- transient
def _transient_setup(ops, tol: float = 1e-12, max_iter: int = 50) -> None:
    _static_setup(ops, tol, max_iter)
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")


def _add_excitation(
    ops, info: OpenSeesModel, make_series: Callable[[int, float], None]
) -> None:
    """UniformExcitation in x plus, for an inerter, the compensating nodal load."""
    make_series(_TS_GROUND, 1.0)
    ops.pattern("UniformExcitation", _PAT_GROUND, 1, "-accel", _TS_GROUND)
    M_I = info.values["M_I"]
    if "hmdi" in info.nodes and M_I > 0:
        # The nodal mass M_h + M_I draws -(M_h + M_I) xdd_G; the inerter is
        # grounded, so +M_I xdd_G gives back the -M_h xdd_G of Eq. 16.
        make_series(_TS_INERTER, M_I)
        ops.pattern("Plain", _PAT_INERTER, _TS_INERTER)
        ops.load(info.nodes["hmdi"], 1.0, 0.0, 0.0)


def _sampler(ops, info: OpenSeesModel):
    nodes, dofs = info.nodes, info.dofs
    has_frame = "frame" in nodes
    hmdi = "hmdi" in nodes

    def sample(ag: float) -> dict[str, float]:
        out = {
            "a_c": ops.nodeAccel(nodes["content"], 1) + ag,
            "u_c": ops.nodeDisp(nodes["content"], 1),
            "u1": ops.nodeDisp(*dofs["u1"]),
            "v1": ops.nodeDisp(*dofs["v1"]),
            "phi1": ops.nodeDisp(*dofs["phi1"]),
        }
        if has_frame:
            out["u2"] = ops.nodeDisp(*dofs["u2"])
            out["stroke"] = out["u2"] - out["u1"]
        if hmdi:
            out["u_h"] = ops.nodeDisp(*dofs["u_h"])
            out["Delta_h"] = ops.nodeDisp(nodes["corner"], 1) - out["u_h"]
            out["F_h"] = ops.eleResponse(info.elements["link"], "force")[3]
        return out

    return sample


def _step(ops, substeps: int, h: float, t_now: float) -> None:
    if ops.analyze(substeps, h) == 0:
        return
    # Retry the interval with smaller steps and a looser test before giving up.
    # (A failed step is reverted to the last committed state.)
    done = ops.getTime() - t_now
    remaining = substeps * h - done
    k = max(1, round(remaining / h)) * 8
    _transient_setup(ops, tol=1e-10, max_iter=200)
    ok = ops.analyze(k, remaining / k)
    _transient_setup(ops)
    if ok != 0:
        raise RuntimeError(
            f"OpenSees: the transient analysis did not converge at t = "
            f"{ops.getTime():.4f} s."
        )


def _initial_acceleration(ops, dt: float) -> None:
    """Start from accelerations in equilibrium with the load at t = 0.

    OpenSees starts a transient analysis with zero accelerations, although
    xdd_G(0) != 0 asks for M qdd(0) = -r xdd_G(0). One Newmark step of 1e-8 dt
    solves that equilibrium (the increments of u and v are of order 1e-16 dt^2
    and 1e-8 dt times the acceleration: negligible); the clock is then reset to 0.
    """
    if ops.analyze(1, 1e-8 * dt) != 0:
        raise RuntimeError("OpenSees: the initial-acceleration step failed.")
    ops.setTime(0.0)


def _run(
    info: OpenSeesModel,
    make_series: Callable[[int, float], None],
    ag: np.ndarray,
    dt: float,
    substeps: int,
    record_from: int = 0,
) -> dict[str, np.ndarray]:
    ops = _ops()
    _add_excitation(ops, info, make_series)
    _transient_setup(ops)
    _initial_acceleration(ops, dt)
    sample = _sampler(ops, info)
    h = dt / substeps
    n = ag.size
    rows = []
    if record_from == 0:
        rows.append(sample(float(ag[0])))
    elif record_from > 1:
        _step(ops, substeps * (record_from - 1), h, 0.0)
    for i in range(max(1, record_from), n):
        _step(ops, substeps, h, (i - 1) * dt)
        rows.append(sample(float(ag[i])))
    out = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    out["t"] = np.arange(n - len(rows), n) * dt
    out["xdd_G"] = np.asarray(ag[n - len(rows) :], dtype=float)
    return out


def run_opensees(
    structure: Structure,
    design: Design,
    record: Record,
    system: str = "hmdi",
    *,
    substeps: int = 10,
    gravity: bool = True,
) -> dict[str, np.ndarray]:
    """Time histories of the OpenSees model under a record.

    Newmark average acceleration with h = record.dt / substeps, from the static
    equilibrium (see `build_model`).

    **Arguments:**

    - `structure`, `design`: scalar parameters.
    - `record`: a `tunnel_jax.Record` (m/s^2).
    - `system`: `"fixed"`, `"isolated"` or `"hmdi"`.
    - `substeps`: integer subdivision of the record's dt, >= 1.
    - `gravity`: apply gravity first.

    **Returns:** a dict of numpy arrays at the record's samples: `t`, `a_c`
    (absolute, m/s^2), `u_c`, `u1`, `v1`, `phi1`, `xdd_G`; for the isolated systems
    `u2` and `stroke`; for the HMDI `u_h`, `Delta_h` and `F_h`.
    """
    if int(substeps) != substeps or substeps < 1:
        raise ParameterError(f"substeps = {substeps!r} must be an integer >= 1.")
    ops = _ops()
    accel = np.asarray(record.accel, dtype=float)
    dt = float(record.dt)
    info = build_model(structure, design, system, gravity=gravity)
    values = [float(a) for a in accel]

    def make_series(tag: int, factor: float) -> None:
        # -useLast: the step that ends on the last sample may overshoot it by
        # round-off in the accumulated time; the series must not drop to 0 there.
        ops.timeSeries(
            "Path", tag, "-dt", dt, "-values", *values, "-factor", factor, "-useLast"
        )

    return _run(info, make_series, accel, dt, int(substeps))


def transfer_function_check(
    structure: Structure,
    design: Design,
    omegas: Iterable[float],
    *,
    a: float = 0.981,
    steps_per_period: int = 200,
    settle: float = 14.0,
    measure_periods: int = 4,
) -> list[dict[str, Any]]:
    """Steady-state harmonic response of the OpenSees model against the exact
    transfer function of Eq. 16 (linear link, psi = 1, system `"hmdi"`).

    For each Omega the OpenSees model is driven by xdd_G = a sin(Omega t) (Trig
    series, for the UniformExcitation and for the inerter's compensating load)
    until transients have decayed by exp(-settle) (from the slowest decay rate of
    the linear system), and the last `measure_periods` periods of u1, u2 and u_h
    are fitted by c0 + B sin + A cos. The exact complex amplitude is
    X = (K - Omega^2 M + i Omega C)^{-1} (-r a) from `Model.matrices()`, so
    q(t) = Re(X) sin(Omega t) + Im(X) cos(Omega t).

    **Returns:** rows `{"Omega", "quantity", "exact", "opensees", "rel_diff"}`
    with complex amplitudes and rel_diff = |X_os - X| / |X|.
    """
    if _scalar("design.psi", design.psi) != 1.0:
        raise ParameterError("transfer_function_check needs a linear link: psi = 1.")
    ops = _ops()
    mats = {k: np.asarray(v, dtype=float) for k, v in
            Model(structure, design, "hmdi").matrices().items()}  # fmt: skip
    M, C, K, r = mats["M"], mats["C"], mats["K"], mats["r"]
    nd = M.shape[0]
    Minv = np.linalg.inv(M)
    state = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-Minv @ K, -Minv @ C]])
    decay = float(np.min(-np.linalg.eigvals(state).real))
    t_settle = settle / decay
    names = DOFS["hmdi"]
    rows = []
    for omega in omegas:
        omega = float(omega)
        X = np.linalg.solve(K - omega**2 * M + 1j * omega * C, -r * a)
        period = 2 * np.pi / omega
        n_settle = int(np.ceil(t_settle / period))
        n_out = (n_settle + measure_periods) * steps_per_period + 1
        dt = period / steps_per_period
        t = np.arange(n_out) * dt
        ag = a * np.sin(omega * t)
        info = build_model(structure, design, "hmdi", gravity=False)
        t_end = float(t[-1]) + period

        def make_series(tag, factor, t_end=t_end, period=period):
            ops.timeSeries("Trig", tag, 0.0, t_end, period, "-factor", factor * a)

        first = n_out - measure_periods * steps_per_period
        out = _run(info, make_series, ag, dt, 1, record_from=first)
        basis = np.stack([np.ones_like(out["t"]), np.sin(omega * out["t"]),
                          np.cos(omega * out["t"])], axis=1)  # fmt: skip
        for q in ("u1", "u2", "u_h"):
            coef, *_ = np.linalg.lstsq(basis, out[q], rcond=None)
            x_os = coef[1] + 1j * coef[2]
            x = X[names.index(q)]
            rows.append({"Omega": omega, "quantity": q, "exact": complex(x),
                         "opensees": complex(x_os),
                         "rel_diff": float(abs(x_os - x) / abs(x))})  # fmt: skip
    return rows


# ------------------------------------------------------------------ comparison
def _tj_histories(structure, design, record, system) -> dict[str, np.ndarray]:
    from ..solve._adaptive import simulate

    th = simulate(structure, design, record, system)
    out = {"t": np.asarray(th.t)}
    out.update({k: np.asarray(v) for k, v in th.outputs.items()})
    out["a_c_peak"] = float(th.peaks.a_c_max)
    if th.peaks.u2_max is not None:
        out["u2_peak"] = float(th.peaks.u2_max)
    return out


def run_both(
    structure: Structure,
    design: Design,
    record: Record,
    system: str = "hmdi",
    *,
    substeps: int = 10,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """`(tunnel_jax, opensees)` time histories of one case (dicts of numpy arrays;
    the tunnel-jax one is `simulate(...).outputs` plus `t`, `a_c_peak`,
    `u2_peak`)."""
    tj_out = _tj_histories(structure, design, record, system)
    os_out = run_opensees(structure, design, record, system, substeps=substeps)
    return tj_out, os_out


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _rows_for(case, a: Mapping, b: Mapping, names=("tunnel_jax", "opensees")):
    rows = []
    keys = ("a_c", "u2") if "u2" in a and "u2" in b else ("a_c",)
    ka, kb = names
    for q in keys:
        pa = a.get(f"{q}_peak", float(np.max(np.abs(a[q]))))
        pb = b.get(f"{q}_peak", float(np.max(np.abs(b[q]))))
        rel = abs(pb - pa) / abs(pa)
        rows.append(
            {"case": case, "quantity": f"{q}_peak", ka: pa, kb: pb, "rel_diff": rel,
             "limit": PEAK_TOL}
        )  # fmt: skip
    for q in keys:
        ra, rb = _rms(a[q]), _rms(b[q])
        diff = _rms(np.asarray(b[q]) - np.asarray(a[q]))
        rows.append({"case": case, "quantity": f"{q}_rms_diff", ka: ra, kb: rb,
                     "rel_diff": diff / ra, "limit": RMS_TOL})  # fmt: skip
    for row in rows:
        row["ok"] = bool(row["rel_diff"] <= row["limit"])
    return rows


def compare(
    structure: Structure,
    design: Design,
    record: Record,
    system: str = "hmdi",
    case_name: str | None = None,
    *,
    substeps: int = 10,
    histories: tuple[Mapping, Mapping] | None = None,
) -> list[dict[str, Any]]:
    """Compare tunnel-jax (`simulate`) and OpenSees on one case.

    **Arguments:**

    - `structure`, `design`, `record`, `system`: the case.
    - `case_name`: the label of the rows (default: system and record name).
    - `substeps`: OpenSees steps per record interval.
    - `histories`: a `(tunnel_jax, opensees)` pair from `run_both`, to skip the
      runs.

    **Returns:** rows `{"case", "quantity", "tunnel_jax", "opensees", "rel_diff",
    "limit", "ok"}` for the quantities `a_c_peak`, `u2_peak` (peaks of |a_c|,
    |u2| over the samples; rel_diff relative to tunnel-jax, limit 1 %) and
    `a_c_rms_diff`, `u2_rms_diff` (the two columns hold the RMS of each
    response, rel_diff = RMS(opensees - tunnel_jax) / RMS(tunnel_jax), limit
    2 %). The non-isolated system has no u2 rows.
    """
    _check_system(system)
    if case_name is None:
        case_name = f"{system} / {record.name}"
    if histories is None:
        histories = run_both(structure, design, record, system, substeps=substeps)
    return _rows_for(case_name, *histories)


def convergence_check(
    structure: Structure,
    design: Design,
    record: Record,
    system: str = "hmdi",
    case_name: str | None = None,
    *,
    substeps: tuple[int, int] = (10, 20),
) -> list[dict[str, Any]]:
    """OpenSees against itself at two step sizes (dt/10 against dt/20 by default).

    **Returns:** the rows of `compare` with the columns `coarse` and `fine` in
    place of `tunnel_jax` and `opensees` (rel_diff relative to `fine`).
    """
    coarse = run_opensees(structure, design, record, system, substeps=substeps[0])
    fine = run_opensees(structure, design, record, system, substeps=substeps[1])
    if case_name is None:
        case_name = f"{system} / {record.name}"
    return _rows_for(case_name, fine, coarse, names=("fine", "coarse"))


class Case(NamedTuple):
    """One comparison case: `name`, `structure`, `design`, `system` and the key of
    its record in the mapping given to `validation_table` ("kobe", "parkfield")."""

    name: str
    structure: Structure
    design: Design
    system: str
    record: str


def standard_cases(labels: Mapping[str, str] | None = None) -> list[Case]:
    """The cases of issue 6.

    `labels` maps a record key ("kobe", "parkfield") to the name used in the case
    names (default "Kobe", "Parkfield"), e.g. `{"kobe": "my_record.AT2"}` when the
    Kobe-keyed cases run on another record.

    1. The TMD benchmark of Sect. 3 (Table 2, psi = 1, content c1) under Kobe,
       uncontrolled (`"isolated"`) and controlled (`"hmdi"`).
    2. HMD (eta_I = 0) and HMDI (eta_I = 0.2) with T_h = 1.5 s, u_y = 0.2 m,
       eta_h = 0.1 (and the defaults of Sect. 4.2: T_is = 2 s, zeta_is = 0.1,
       zeta_h = 0, psi = 0, A = 1, gamma = 0.25, n = 1), hardening (beta = -0.5)
       and softening (beta = +0.5), content c2, under Kobe and Parkfield.
    """
    names = {"kobe": "Kobe", "parkfield": "Parkfield", **(labels or {})}
    c1, c2 = Structure.content("c1"), Structure.content("c2")
    tmd = Design.tmd_benchmark()
    kobe = names["kobe"]
    cases = [
        Case(f"TMD benchmark c1, uncontrolled, {kobe}", c1, tmd, "isolated", "kobe"),
        Case(f"TMD benchmark c1, controlled, {kobe}", c1, tmd, "hmdi", "kobe"),
    ]
    for rec in ("kobe", "parkfield"):
        label = names[rec]
        for device, eta_I in (("HMD", 0.0), ("HMDI", 0.2)):
            for kind, beta in (("hardening", -0.5), ("softening", 0.5)):
                d = Design(eta_h=0.1, eta_I=eta_I, T_h=1.5, u_y=0.2, beta=beta)
                name = f"{device} {kind} c2, {label}"
                cases.append(Case(name, c2, d, "hmdi", rec))
    return cases


def load_records(folder: str | os.PathLike) -> dict[str, Record]:
    """Read the records of `RECORD_FILES` that exist in `folder` (m/s^2)."""
    from ..ground.records import read_one_column

    folder = Path(folder)
    out = {}
    for key, (name, dt, units) in RECORD_FILES.items():
        path = folder / name
        if path.exists():
            out[key] = read_one_column(path, dt, units)
    return out


def validation_table(
    records: Mapping[str, Record] | str | os.PathLike,
    *,
    cases: Iterable[Case] | None = None,
    substeps: int = 10,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every case whose record is available and return all `compare` rows.

    **Arguments:**

    - `records`: a mapping from record key ("kobe", "parkfield") to `Record`, or
      the folder holding the files of `RECORD_FILES`.
    - `cases`: default `standard_cases()`.
    - `substeps`: OpenSees steps per record interval.
    - `progress`: called with each case name before it runs (e.g. `print`).
    """
    if not isinstance(records, Mapping):
        records = load_records(records)
    rows = []
    for case in standard_cases() if cases is None else cases:
        if case.record not in records:
            continue
        if progress is not None:
            progress(case.name)
        rows += compare(case.structure, case.design, records[case.record],
                        case.system, case.name, substeps=substeps)  # fmt: skip
    return rows


def format_table(rows: Iterable[Mapping[str, Any]]) -> str:
    """The rows of `compare` / `validation_table` as a Markdown table."""
    rows = list(rows)
    if not rows:
        return ""
    cols = [
        k for k in rows[0] if k not in ("case", "quantity", "rel_diff", "limit", "ok")
    ]
    head = ["case", "quantity", *cols, "rel. diff", "limit", "ok"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["case"]), str(r["quantity"])]
        cells += [f"{r[c]:.5g}" for c in cols]
        cells += [f"{100 * r['rel_diff']:.3f} %", f"{100 * r['limit']:g} %",
                  "yes" if r["ok"] else "NO"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------------ plot
def overlay_plot(
    structure: Structure,
    design: Design,
    record: Record,
    path: str | os.PathLike,
    *,
    systems: Sequence[str] = ("isolated", "hmdi"),
    substeps: int = 10,
    histories: Mapping[str, tuple[Mapping, Mapping]] | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Write a PNG of a_c and u_c against time for both engines (as Fig. 6).

    One column per system (default: uncontrolled and controlled), rows a_c (in g)
    and u_c (m); tunnel-jax solid grey, OpenSees dashed black.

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
    fig = Figure(figsize=(5.0 * len(systems), 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(systems), squeeze=False, sharex=True)
    labels = {"fixed": "non-isolated", "isolated": "uncontrolled", "hmdi": "controlled"}
    for j, system in enumerate(systems):
        if system not in histories:
            histories[system] = run_both(structure, design, record, system,
                                         substeps=substeps)  # fmt: skip
        a, b = histories[system]
        for i, (q, scale, unit) in enumerate((("a_c", g, "g"), ("u_c", 1.0, "m"))):
            ax = axes[i][j]
            ax.plot(a["t"], np.asarray(a[q]) / scale, color="0.6", lw=1.6,
                    label="tunnel-jax")  # fmt: skip
            ax.plot(b["t"], np.asarray(b[q]) / scale, "k--", lw=0.9, label="OpenSees")
            ax.set_ylabel(f"{q} ({unit})")
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(labels.get(system, system))
            else:
                ax.set_xlabel("t (s)")
        axes[0][j].legend(loc="upper right", fontsize=8)
    fig.suptitle(title or f"tunnel-jax vs OpenSees: {record.name}")
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def _main() -> None:  # pragma: no cover - manual run
    import sys

    folder = sys.argv[1] if len(sys.argv) > 1 else (
        Path(__file__).resolve().parents[3] / "shared" / "records")  # fmt: skip
    rows = validation_table(folder, progress=lambda s: print("...", s, flush=True))
    print(format_table(rows))
    print("all within limits:", all(r["ok"] for r in rows))


if __name__ == "__main__":  # pragma: no cover
    _main()
