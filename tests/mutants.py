"""Mutation check: do the record-free tests catch plausible modelling slips?

Run by hand (pytest does not collect this file: its name has no ``test_`` prefix):

    python tests/mutants.py              # every slip, a table at the end
    python tests/mutants.py --list       # the slips, nothing run
    python tests/mutants.py --only NAME  # one slip (repeatable)
    python tests/mutants.py --all        # no -x: every test that catches a slip
    python tests/mutants.py --markdown tests/MUTANTS.md

Each slip is a text patch (old -> new) on files under ``tunnel_jax/``. It is applied
to a temporary copy of the package and of ``tests/`` (the working tree is never
touched), and the record-free part of the suite (``FILES`` below, minus the tests
that need the shared strong-motion records) runs there with ``PYTHONPATH`` on the
copy, ``TUNNEL_JAX_CACHE_DIR=off`` and a per-slip timeout. A slip is *caught* when
at least one test fails. The unpatched copy runs first and must pass.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]

# The record-free part of the suite, fastest and most specific first.
FILES = (
    "tests/test_params.py",
    "tests/test_devices.py",
    "tests/test_bouc_wen_closed_form.py",
    "tests/test_lagrangian.py",
    "tests/test_outputs.py",
    "tests/test_systems.py",
    "tests/test_isolated_resonance.py",
    "tests/test_kernel_order.py",
    "tests/test_solve.py",
)
# Fixtures that need the shared records: their tests are deselected.
RECORD_FIXTURES = {"kobe", "parkfield", "shared_records", "rec", "base_map"}


@dataclasses.dataclass(frozen=True)
class Slip:
    name: str
    what: str
    # (file under tunnel_jax/, old, new, occurrences replaced: all of them, checked)
    patches: tuple[tuple[str, str, str, int], ...]


FRAME = "systems/_frame.py"
TUNNEL = "systems/_tunnel.py"
PARAMS = "model/_params.py"
DEVICES = "model/_devices.py"
SOIL = "systems/_soil.py"

SLIPS = (
    Slip(
        "k_is+5%",
        "isolator stiffness +5 % in matrices(), forces() and the energies alike",
        (
            (FRAME, "k4, c4 = 4 * c.k_is,", "k4, c4 = 4 * 1.05 * c.k_is,", 1),
            (FRAME, "kelvin_voigt(c.k_is,", "kelvin_voigt(1.05 * c.k_is,", 1),
            (FRAME, "4 * 0.5 * c.k_is", "4 * 0.5 * 1.05 * c.k_is", 1),
        ),
    ),
    Slip(
        "k_is-5%",
        "isolator stiffness -5 % in matrices(), forces() and the energies alike",
        (
            (FRAME, "k4, c4 = 4 * c.k_is,", "k4, c4 = 4 * 0.95 * c.k_is,", 1),
            (FRAME, "kelvin_voigt(c.k_is,", "kelvin_voigt(0.95 * c.k_is,", 1),
            (FRAME, "4 * 0.5 * c.k_is", "4 * 0.5 * 0.95 * c.k_is", 1),
        ),
    ),
    Slip(
        "k_is-calibration+5%",
        "Eq. 17 calibrates k_is 5 % too stiff (every system reads it consistently)",
        ((PARAMS, "k_is = jnp.pi**2 * m_is", "k_is = 1.05 * jnp.pi**2 * m_is", 1),),
    ),
    Slip(
        "beta-sign",
        "the sign of beta in the Bouc-Wen law (Eq. 4)",
        ((DEVICES, "(beta + gamma * jnp.sign(", "(-beta + gamma * jnp.sign(", 1),),
    ),
    Slip(
        "gamma-sign-term",
        "sgn(dDelta z) -> sgn(dDelta) in Eq. 4",
        ((DEVICES, "jnp.sign(delta_dot * z)", "jnp.sign(delta_dot)", 1),),
    ),
    Slip(
        "inerter-ground-load",
        "ground load on u_h -M_h xdd_G -> -(M_h + M_I) xdd_G, in forces() and r",
        (
            (FRAME, "F_h - c.M_h * ag", "F_h - (c.M_h + c.M_I) * ag", 1),
            (FRAME, '"r": m["r"] + [c.M_h]', '"r": m["r"] + [c.M_h + c.M_I]', 1),
        ),
    ),
    Slip(
        "inerter-ground-load-forces",
        "the same slip in forces() only",
        ((FRAME, "F_h - c.M_h * ag", "F_h - (c.M_h + c.M_I) * ag", 1),),
    ),
    Slip(
        "y_c-sign-frame",
        "the content's lever arm y_c with the wrong sign in the frame's mass matrix "
        "and its ground load (M, r, forces, mass inverse alike)",
        (
            (FRAME, "[z0, mc * xc, Jt, -mc * yc]", "[z0, mc * xc, Jt, mc * yc]", 1),
            (FRAME, "[z0, z0, -mc * yc, m2c]]", "[z0, z0, mc * yc, m2c]]", 1),
            (
                FRAME,
                '"r": [s.m1, z0, -mc * yc, m2c]',
                '"r": [s.m1, z0, mc * yc, m2c]',
                1,
            ),
            (FRAME, "f_p = C_s + mc * yc * ag", "f_p = C_s - mc * yc * ag", 1),
            (FRAME, "(None, Jt, -mc * yc)", "(None, Jt, mc * yc)", 1),
        ),
    ),
    Slip(
        "y_c-dropped-load",
        "the content's lever arm dropped from the rocking ground load only",
        ((FRAME, "f_p = C_s + mc * yc * ag - ", "f_p = C_s - ", 1),),
    ),
    Slip(
        "y_c-dropped-a_c",
        "a_c = u2'' + xdd_G: the rocking term -phi1'' y_c dropped from the output",
        ((FRAME, '"a_c": qdd[3] - qdd[2] * yc + ag', '"a_c": qdd[3] + ag', 1),),
    ),
    Slip(
        "y_c-sign-tunnel",
        "the non-isolated tunnel's lever arm y_c with the wrong sign (consistently)",
        (
            (TUNNEL, "-mc * yc", "mc * yc", 4),
            (TUNNEL, "+ mc * yc * ag", "- mc * yc * ag", 1),
        ),
    ),
    Slip(
        "c_s-no-2",
        "Eq. 10 without its factor 2: c_s = zeta_s sqrt(K l_z m / l_y)",
        ((PARAMS, "jnp.sqrt(2 * self.K", "jnp.sqrt(self.K", 1),),
    ),
    Slip(
        "c_s-x2-soil",
        "the soil dampers doubled in soil_forces() and soil_matrices() alike",
        (
            (SOIL, "kelvin_voigt(c.k_s, c.c_s,", "kelvin_voigt(c.k_s, 2 * c.c_s,", 1),
            (SOIL, "cc = [w[n] * c.c_s", "cc = [w[n] * 2 * c.c_s", 1),
        ),
    ),
    Slip(
        "gravity-moment-dropped",
        "the content's gravity moment -m_c x_c g dropped (forces, G and equilibrium)",
        (
            (
                FRAME,
                "f_p = C_s + mc * yc * ag - mc * xc * g",
                "f_p = C_s + mc * yc * ag",
                1,
            ),
            (
                FRAME,
                '"G": [z0, -mt * s.g, -mc * xc * s.g, z0]',
                '"G": [z0, -mt * s.g, z0, z0]',
                1,
            ),
            (
                FRAME,
                "phi1 = -s.m_c * s.x_c * s.g",
                "phi1 = 0.0 * s.m_c * s.x_c * s.g",
                1,
            ),
        ),
    ),
    Slip(
        "gravity-frame-mass-dropped",
        "m2 left out of the frame systems' weight (forces, G, equilibrium)",
        (
            (
                FRAME,
                "f_v = F_sv - (s.m1 + s.m2 + mc) * g",
                "f_v = F_sv - (s.m1 + mc) * g",
                1,
            ),
            (FRAME, '"G": [z0, -mt * s.g,', '"G": [z0, -(mt - s.m2) * s.g,', 1),
            (FRAME, "v1 = -(s.m1 + s.m2 + s.m_c)", "v1 = -(s.m1 + s.m_c)", 1),
        ),
    ),
    Slip(
        "l_y*-sign-Delta_h",
        "Delta_h = u2 - phi1 l_y* - u_h in forces() (matrices keep +)",
        (
            (
                FRAME,
                "delta = q[3] + q[2] * s.l_y_star",
                "delta = q[3] - q[2] * s.l_y_star",
                1,
            ),
        ),
    ),
    Slip(
        "l_x*-for-l_y*",
        "the HMDI link at l_x* instead of l_y*, everywhere in HMDIFrame",
        ((FRAME, "s.l_y_star", "s.l_x_star", 9),),
    ),
    Slip(
        "2-isolators",
        "two isolators instead of four (matrices, forces, energies alike)",
        (
            (
                FRAME,
                "k4, c4 = 4 * c.k_is, 4 * c.c_is",
                "k4, c4 = 2 * c.k_is, 2 * c.c_is",
                1,
            ),
            (FRAME, "F_is = 4 * kelvin_voigt", "F_is = 2 * kelvin_voigt", 1),
            (FRAME, "e_is = 4 * 0.5 *", "e_is = 2 * 0.5 *", 1),
            (FRAME, "d_is = 4 * c.c_is", "d_is = 2 * c.c_is", 1),
        ),
    ),
    Slip(
        "psi-dropped-in-K",
        "K carries k_h instead of psi k_h (forces keep psi)",
        ((FRAME, "d.psi * c.k_h * b[i] * b[j]", "c.k_h * b[i] * b[j]", 1),),
    ),
    Slip(
        "psi-dropped-in-F_h",
        "F_h = psi k_h Delta + k_h u_y z + c_h dDelta: (1 - psi) dropped (Eq. 3)",
        ((DEVICES, "k_h * u_y * (1 - psi) * z", "k_h * u_y * z", 1),),
    ),
    Slip(
        "k_h-without-M_I",
        "Eq. 18: k_h tuned on M_h alone instead of M_h + M_I",
        ((PARAMS, "M = M_h + M_I", "M = M_h", 1),),
    ),
    Slip(
        "M_I-not-in-inertia",
        "the inerter left out of the u_h inertia (mass matrix and its inverse)",
        (
            (
                FRAME,
                "[[z0, z0, z0, z0, c.M_h + c.M_I]]",
                "[[z0, z0, z0, z0, c.M_h]]",
                1,
            ),
            (FRAME, "(1.0 / (c.M_h + c.M_I),)", "(1.0 / c.M_h,)", 1),
        ),
    ),
    Slip(
        "J2-dropped-in-inverse",
        "J2 missing from the frame's mass inverse (matrices() keeps it)",
        (
            (
                FRAME,
                "Jt = s.J1 + s.J2 + mc * (xc**2 + yc**2)\n    B",
                "Jt = s.J1 + mc * (xc**2 + yc**2)\n    B",
                1,
            ),
        ),
    ),
    Slip(
        "content-inertia-no-y_c^2",
        "the content's rotary inertia m_c (x_c^2 + y_c^2) -> m_c x_c^2 (consistently)",
        ((FRAME, "mc * (xc**2 + yc**2)", "mc * xc**2", 2),),
    ),
    Slip(
        "soil-rocking-weight",
        "the soil's rocking stiffness 2/3 (l_x^3 + l_y^3) -> 1/3 (...) (consistently)",
        ((SOIL, '"phi1": 2 / 3 *', '"phi1": 1 / 3 *', 1),),
    ),
    Slip(
        "u_h-equilibrium",
        "the static equilibrium with u_h = 0 instead of phi1 l_y* (Delta_h != 0)",
        ((FRAME, '"u_h": q["phi1"] * s.l_y_star', '"u_h": 0.0 * q["phi1"]', 1),),
    ),
    Slip(
        "a_c-relative",
        "a_c reported relative to the ground (+ xdd_G dropped) for the frames",
        (
            (
                FRAME,
                '"a_c": qdd[3] - qdd[2] * yc + ag',
                '"a_c": qdd[3] - qdd[2] * yc',
                1,
            ),
        ),
    ),
    Slip(
        "rk4-stage3-time",
        "RK4's third stage evaluated at t1 instead of the midpoint",
        (("solve/_solvers.py", "k3 = terms.vf(t_half,", "k3 = terms.vf(t1,", 1),),
    ),
)


def apply(slip: Slip, pkg: Path) -> None:
    for rel, old, new, count in slip.patches:
        path = pkg / rel
        text = path.read_text()
        found = text.count(old)
        if found != count:
            raise SystemExit(
                f"{slip.name}: {rel} holds {old!r} {found} times, expected {count}; "
                "the source changed, update the slip."
            )
        path.write_text(text.replace(old, new))


# A pytest plugin, loaded with -p from this file: deselects record-bound tests.
def pytest_collection_modifyitems(config, items):
    keep, drop = [], []
    for item in items:
        needs = RECORD_FIXTURES & set(getattr(item, "fixturenames", ()))
        (drop if needs else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


_FAILED = re.compile(r"^(FAILED|ERROR) (\S+)")


def run_suite(copy: Path, timeout: float, stop_first: bool) -> tuple[str, list, float]:
    env = dict(os.environ, PYTHONPATH=f"{copy}{os.pathsep}{ROOT / 'tests'}")
    env["TUNNEL_JAX_CACHE_DIR"] = "off"
    env.pop("CI", None)
    cmd = [sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider"]
    cmd += ["-p", "mutants", "-W", "ignore::pytest.PytestAssertRewriteWarning"]
    cmd += ["-x"] if stop_first else []
    cmd += [str(copy / f) for f in FILES]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return "timeout", [], time.perf_counter() - t0
    dt = time.perf_counter() - t0
    caught = []
    for line in proc.stdout.splitlines():
        m = _FAILED.match(line)
        if m:
            node = m.group(2).replace(str(copy) + "/", "")
            caught.append(("error: " if m.group(1) == "ERROR" else "") + node)
    if proc.returncode == 0:
        return "survived", caught, dt
    if not caught:
        return "crashed", [proc.stdout[-2000:] + proc.stderr[-2000:]], dt
    return "caught", caught, dt


def make_copy(tmp: Path) -> Path:
    copy = tmp / "tree"
    shutil.copytree(
        ROOT / "tunnel_jax",
        copy / "tunnel_jax",
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    shutil.copytree(
        ROOT / "tests", copy / "tests", ignore=shutil.ignore_patterns("__pycache__")
    )
    shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
    return copy


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--list", action="store_true", help="list the slips and exit")
    p.add_argument("--only", action="append", help="run this slip only (repeatable)")
    p.add_argument("--all", action="store_true", help="no -x: report every catcher")
    p.add_argument("--timeout", type=float, default=600.0, help="per slip, s")
    p.add_argument("--markdown", type=Path, help="write the table there")
    a = p.parse_args(argv)
    if a.list:
        for s in SLIPS:
            print(f"{s.name:28s} {s.what}")
        return 0
    slips = SLIPS
    if a.only:
        unknown = set(a.only) - {s.name for s in SLIPS}
        if unknown:
            raise SystemExit(f"unknown slip(s): {', '.join(sorted(unknown))}")
        slips = [s for s in SLIPS if s.name in a.only]
    rows = []
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tj-mutants-") as tmp:
        base = make_copy(Path(tmp) / "base")
        for s in slips:  # every patch must still apply to today's source
            check = Path(tmp) / "check" / "tunnel_jax"
            shutil.copytree(base / "tunnel_jax", check, dirs_exist_ok=True)
            apply(s, check)
            shutil.rmtree(check.parent)
        status, caught, dt = run_suite(base, a.timeout, stop_first=True)
        print(f"{'(unpatched)':28s} {status:9s} {dt:6.1f} s", flush=True)
        if status != "survived":
            print("the unpatched suite must pass first:\n" + "\n".join(caught))
            return 2
        rows.append(("(unpatched)", "", "passes", [], dt))
        for s in slips:
            copy = make_copy(Path(tmp) / s.name)
            apply(s, copy / "tunnel_jax")
            status, caught, dt = run_suite(copy, a.timeout, stop_first=not a.all)
            print(
                f"{s.name:28s} {status:9s} {dt:6.1f} s  {', '.join(caught)[:200]}",
                flush=True,
            )
            rows.append((s.name, s.what, status, caught, dt))
            shutil.rmtree(copy.parent)
    total = time.perf_counter() - t_start
    table = markdown(rows, total, argv if argv is not None else sys.argv[1:], a.all)
    print("\n" + table)
    if a.markdown:
        a.markdown.write_text(table)
    return 0 if all(r[2] in ("caught", "passes") for r in rows) else 1


def markdown(rows, total, argv, all_catchers) -> str:
    cmd = "PYTHONPATH=. TUNNEL_JAX_CACHE_DIR=off python tests/mutants.py"
    cmd += "".join(f" {x}" for x in argv)
    lines = [
        "# Mutation check of the record-free tests",
        "",
        f"Made by `{cmd}` (total {total:.0f} s, 2 shared CPU cores).",
        "Each slip is a text patch on a temporary copy of `tunnel_jax/`; the files",
        f"{', '.join('`' + f.split('/')[-1] + '`' for f in FILES)} run on it",
        "without the tests that need the shared records"
        + ("." if all_catchers else ", stopping at the first failure (`-x`)."),
        "",
        "| slip | what | result | caught by | s |",
        "|---|---|---|---|---|",
    ]
    for name, what, status, caught, dt in rows:
        by = "<br>".join(f"`{c}`" for c in caught) if status == "caught" else ""
        lines.append(f"| `{name}` | {what} | {status} | {by} | {dt:.0f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
