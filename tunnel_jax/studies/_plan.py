"""The study plan: what every study on the runner checks, fixes and records
before anything is computed or written (a map, a suite of maps, an IDA).

A plan checks the parameters, the system, the substeps rule, the chunking and
`out`; keeps the fields that the study's axes do not vary (`fixed_attrs`); and
gives the two records of what produced a result: the fingerprint (every argument
that shapes it, compared key by key when `out` is reused) and the Dataset's
attributes.
"""

from __future__ import annotations

import json

import numpy as np

from ..model._params import ParameterError, check_parameters
from ..runner._axes import parse_axis
from ..runner._provenance import now, scalar_fields, version
from ..runner._result import check_out
from ..runner._runner import chunking
from ..solve._step import check_substeps
from ..systems._model import as_system


__all__ = ["StudyPlan", "check_size", "record_coords"]


def check_size(n: int, max_points, what: str) -> None:
    """Refuse a study of more than `max_points` points (`what` says how `n` is
    made, e.g. "the grid has 3 x 4 = 12 points")."""
    if not (isinstance(max_points, int | float) and max_points >= 1):
        raise ParameterError(f"max_points = {max_points!r} must be a number >= 1.")
    if n > max_points:
        raise ParameterError(
            f"{what}, more than max_points = {int(max_points)}; use fewer values or "
            "raise max_points."
        )


class StudyPlan:
    """The checked inputs shared by every study; a study's plan subclasses it.

    **Attributes:** `structure`, `design`, `system` (an `AbstractSystem`),
    `substeps_arg` (the checked rule), `chunk_size`, `shard`, `progress`, `out`
    (a Path or None), `study` (its name in the fingerprint and attributes) and,
    after `fix`, `fixed_attrs` (`design.<field>`/`structure.<field>` -> value of
    every scalar field not on an axis).
    """

    study: str

    def __init__(self, structure, design, *, system, substeps, out):
        check_parameters(structure, design)
        self.structure, self.design = structure, design
        self.system = as_system(system)
        self.substeps_arg = check_substeps(substeps)
        self.out = check_out(out)
        # checks now that every field is a scalar (before any computation)
        self._scalars = {
            **scalar_fields(design, "design"),
            **scalar_fields(structure, "structure"),
        }

    def grid_axes(self, x, y) -> None:
        """The study's two axes `x`, `y` (checked by `parse_axis`), over two
        different fields."""
        self.x = parse_axis("x", x, self.structure, self.design, self.system)
        self.y = parse_axis("y", y, self.structure, self.design, self.system)
        if self.x.name == self.y.name:
            raise ParameterError(
                f"x and y are the same field {self.x.name!r}: choose two different "
                "fields."
            )

    def chunking(self, n: int, chunk_size, shard, progress=False) -> None:
        """Check `chunk_size` for `n` points now, and keep the run's options."""
        chunking(n, chunk_size, shard)
        self.chunk_size, self.shard, self.progress = chunk_size, shard, progress

    def fix(self, axis_names) -> None:
        """The scalar fields the study does not vary (`fixed_attrs`)."""
        varied = set(axis_names)
        self.fixed_attrs = {
            k: v for k, v in self._scalars.items() if k.split(".", 1)[1] not in varied
        }

    def base_fingerprint(self) -> dict:
        """The fingerprint's common part: version, study, system and the fixed
        fields (bit-exact, as `float.hex`)."""
        return {
            "tunnel_jax_version": version(),
            "study": self.study,
            "system": self.system.name,
            **{k: float.hex(v) for k, v in self.fixed_attrs.items()},
        }

    def base_attrs(self, fingerprint: dict, wall_s: float, n_failed: int) -> dict:
        """The result's common attributes: the fixed fields, study, system, the
        substeps rule, version, time of creation, wall time, failures and the
        fingerprint (JSON)."""
        return {
            **self.fixed_attrs,
            "study": self.study,
            "system": self.system.name,
            "substeps_rule": str(self.substeps_arg),
            "tunnel_jax_version": version(),
            "created": now(),
            "wall_time_s": float(wall_s),
            "n_failed": np.int32(n_failed),
            "fingerprint": json.dumps(fingerprint),
        }


def record_coords(records, names, substeps) -> dict:
    """The coordinates over `record` of a study with the records as an axis:
    names, SHA-256, dt, length and RK4 substeps of each."""
    return {
        "record": ("record", names),
        "record_sha256": ("record", [r.sha256() for r in records]),
        "record_dt": ("record", [float(r.dt) for r in records], {"units": "s"}),
        "record_n": ("record", [int(r.n) for r in records]),
        "substeps": (
            "record",
            np.asarray(substeps, dtype=np.int32),
            {"long_name": "RK4 steps per record sample"},
        ),
    }
