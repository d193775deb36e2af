"""The OpenSees model of Eq. 16: nodes, elements, gravity, and the checks of the
assembled model (matrices, periods, the BoucWen link alone).

The layout of the model (nodes, elements, the grounded inerter, gravity) is
described in `tunnel_jax.validate.opensees`, which re-exports everything here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..model._params import Design, ParameterError, Structure, calibrate
from ..systems._model import DOFS, SYSTEMS, SystemName, as_system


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


def _check_system(system: SystemName) -> None:
    if system not in SYSTEMS:
        raise ParameterError(
            f"system = {system!r} is unknown: use one of {', '.join(SYSTEMS)}."
        )


@dataclass(frozen=True)
class OpenSeesModel:
    """What `build_model` put into the OpenSees domain.

    **Fields:** `system`; `nodes` (name -> tag); `dofs` (tunnel-jax DOF name ->
    (node tag, OpenSees dof)); `values` (the SI numbers used: masses, device
    coefficients, geometry); `bouc_wen` (the OpenSees BoucWen arguments, or None
    for a linear link or no link); `gravity` (whether gravity was applied).
    """

    system: SystemName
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
    system: SystemName = "hmdi",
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
    - `gravity`: apply gravity (see the module docstring of
      `tunnel_jax.validate.opensees` for why it does not change the dynamic
      response).
    - `bw_tol`, `bw_max_iter`: tolerance on z (in OpenSees' length units) and
      iteration cap of the BoucWen material's local Newton solve.

    **Returns:** an `OpenSeesModel` describing the tags.
    """
    _check_system(system)
    # What to build follows from the system's DOFs: a frame where it has u2, the
    # HMDI where it has u_h.
    system_dofs = as_system(system).dofs
    has_frame, has_hmdi = "u2" in system_dofs, "u_h" in system_dofs
    ops = _ops()
    v = _values(structure, design)
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)

    master, nodes, dofs = _add_nodes(ops, v, has_frame)
    _add_soil(ops, v)
    elements = {"soil": _ELE_SOIL}
    bw = None
    if has_frame:
        _add_isolators(ops, v, master)
        elements["isolators"] = _ELE_ISO
    if has_hmdi:
        bw = _add_hmdi(ops, v, design, master, bw_tol, bw_max_iter)
        nodes.update(corner=_N["corner"], hmdi=_N["hmdi"])
        dofs["u_h"] = (_N["hmdi"], 1)
        elements["link"] = _ELE_LINK

    gravity = bool(gravity) and v["g"] > 0
    if gravity:
        _apply_gravity(ops, v, master, has_frame)
    return OpenSeesModel(system, nodes, dofs, v, bw, gravity, elements)


def _add_nodes(
    ops, v: Mapping[str, float], has_frame: bool
) -> tuple[int, dict[str, int], dict[str, tuple[int, int]]]:
    """The ground, tunnel, frame (if isolated) and content nodes.

    **Returns:** `(master, nodes, dofs)`: the tag of the node that retains every
    constraint (the frame, or the tunnel without one), name -> tag, and tunnel-jax
    DOF name -> (node tag, OpenSees dof).
    """
    N = _N
    ops.node(N["ground"], 0.0, 0.0)
    ops.fix(N["ground"], 1, 1, 1)
    ops.node(N["tunnel"], 0.0, 0.0)
    ops.mass(N["tunnel"], v["m1"], v["m1"], v["J1"])
    nodes = {"ground": N["ground"], "tunnel": N["tunnel"]}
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
    return master, nodes, dofs


def _add_soil(ops, v: Mapping[str, float]) -> None:
    """Soil: Kelvin-Voigt springs in u, v and rotation at the tunnel centre."""
    lx3ly3 = 2.0 / 3.0 * (v["l_x"] ** 3 + v["l_y"] ** 3)
    for tag, factor in zip(
        _MAT_SOIL, (2 * v["l_y"], 2 * v["l_x"], lx3ly3), strict=True
    ):
        ops.uniaxialMaterial("Elastic", tag, factor * v["k_s"], factor * v["c_s"])
    ops.element(
        "zeroLength",
        _ELE_SOIL,
        _N["ground"],
        _N["tunnel"],
        "-mat",
        *_MAT_SOIL,
        "-dir",
        1,
        2,
        3,
    )


def _add_isolators(ops, v: Mapping[str, float], master: int) -> None:
    """The isolators, tunnel-frame in u: Elastic 4 k_is with damping 4 c_is."""
    ops.uniaxialMaterial("Elastic", _MAT_ISO, 4 * v["k_is"], 4 * v["c_is"])
    ops.element(
        "zeroLength", _ELE_ISO, _N["tunnel"], master, "-mat", _MAT_ISO, "-dir", 1
    )


def _add_hmdi(
    ops,
    v: Mapping[str, float],
    design: Design,
    master: int,
    bw_tol: float,
    bw_max_iter: int,
) -> dict[str, float] | None:
    """The corner and hmdi nodes and the HMDI link between them.

    The link is a linear Elastic(k_h, c_h) for psi = 1, else the OpenSees
    `BoucWen` material, in parallel with a dashpot c_h when c_h > 0.

    **Returns:** the BoucWen arguments (`bouc_wen_parameters`), or None for a
    linear link.
    """
    N = _N
    xs, ys = -v["l_x_star"], -v["l_y_star"]
    ops.node(N["corner"], xs, ys)
    ops.rigidLink("beam", master, N["corner"])
    ops.node(N["hmdi"], xs, ys)
    ops.fix(N["hmdi"], 0, 1, 1)
    ops.mass(N["hmdi"], v["M_h"] + v["M_I"], 0.0, 0.0)
    bw = None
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
        "zeroLength",
        _ELE_LINK,
        N["hmdi"],
        N["corner"],
        "-mat",
        _MAT_LINK,
        "-dir",
        1,
    )
    return bw


def _apply_gravity(ops, v: Mapping[str, float], master: int, has_frame: bool) -> None:
    """Solve the static gravity state and hold it (`loadConst`, time reset to 0)."""
    ops.timeSeries("Constant", _TS_GRAVITY)
    ops.pattern("Plain", _PAT_GRAVITY, _TS_GRAVITY)
    ops.load(_N["tunnel"], 0.0, -v["m1"] * v["g"], 0.0)
    if has_frame:
        ops.load(master, 0.0, -v["m2"] * v["g"], 0.0)
    ops.load(_N["content"], 0.0, -v["m_c"] * v["g"], 0.0)
    _static_setup(ops)
    ops.integrator("LoadControl", 1.0)
    ops.analysis("Static")
    if ops.analyze(1) != 0:
        raise RuntimeError("OpenSees: the static gravity analysis failed.")
    ops.loadConst("-time", 0.0)
    ops.wipeAnalysis()


def _static_setup(ops, tol: float = 1e-12, max_iter: int = 50) -> None:
    ops.wipeAnalysis()
    ops.constraints("Transformation")
    ops.numberer("Plain")
    ops.system("FullGeneral")
    ops.test("NormDispIncr", tol, max_iter)
    ops.algorithm("Newton")


# ------------------------------------------------------------- model checks
def assembled_matrices(
    structure: Structure, design: Design, system: SystemName = "hmdi"
) -> dict[str, np.ndarray | tuple[str, ...]]:
    """The M, C and K that OpenSees assembles, in tunnel-jax's DOF order.

    Uses the `GimmeMCK` integrator on a fresh model without gravity. K holds the
    initial tangent of the HMDI link, k_h (psi + (1 - psi) A), so it equals
    `Model.matrices()["K"] + (1 - psi) A k_h b b^T`.

    **Returns:** a dict with keys `M`, `C`, `K` and `dofs` (the names).
    """
    ops = _ops()
    info = build_model(structure, design, system, gravity=False)
    out: dict[str, np.ndarray | tuple[str, ...]] = {}
    for key, coef in (
        ("M", (1.0, 0.0, 0.0)),
        ("C", (0.0, 1.0, 0.0)),
        ("K", (0.0, 0.0, 1.0)),
    ):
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
    structure: Structure, design: Design, system: SystemName = "isolated"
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
