"""Transient analyses of the OpenSees model: the ground excitation, Newmark steps
with retries, and the harmonic check against the exact transfer function.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ..ground._motion import Record
from ..model._params import Design, ParameterError, Structure
from ..systems._model import DOFS, Model, SystemName
from ._build import (
    _PAT_GROUND,
    _PAT_INERTER,
    _TS_GROUND,
    _TS_INERTER,
    OpenSeesModel,
    _ops,
    _scalar,
    _static_setup,
    build_model,
)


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
    system: SystemName = "hmdi",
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
    mats = {
        k: np.asarray(v, dtype=float)
        for k, v in Model(structure, design, "hmdi").matrices().items()
    }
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
        basis = np.stack(
            [
                np.ones_like(out["t"]),
                np.sin(omega * out["t"]),
                np.cos(omega * out["t"]),
            ],
            axis=1,
        )
        for q in ("u1", "u2", "u_h"):
            coef, *_ = np.linalg.lstsq(basis, out[q], rcond=None)
            x_os = coef[1] + 1j * coef[2]
            x = X[names.index(q)]
            rows.append(
                {
                    "Omega": omega,
                    "quantity": q,
                    "exact": complex(x),
                    "opensees": complex(x_os),
                    "rel_diff": float(abs(x_os - x) / abs(x)),
                }
            )
    return rows
