"""The result of `scale_records`: the selected records, their factors and the
check of the scaling rule, with netCDF save/load.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
from pathlib import Path

import numpy as np

from ..model._params import ParameterError
from ._motion import Record


@dataclasses.dataclass(frozen=True)
class ScaledRecord:
    """One selected record and its amplitude factor.

    **Fields:** `name` (the `Record` name), `rsn` (PEER record sequence number,
    or None), `component` (component name, e.g. "NORTHR/MUL009", or None),
    `station` (the station key used for one-per-station), `factor`.
    """

    name: str
    rsn: int | None
    component: str | None
    station: str
    factor: float


@dataclasses.dataclass(frozen=True)
class ScaledSuite:
    """A scaled record set and the check of the scaling rule.

    **Fields:**

    - `records`: tuple of `ScaledRecord`, in selection order.
    - `period_range`: (T_lo, T_hi) (s) of the rule.
    - `periods`: the check grid (s), shape (m,), log-spaced over the range.
    - `target`: target Sa (g) on the grid.
    - `spectra`: unscaled Sa (g) of the selected records, shape (N, m).
    - `mean`: mean Sa (g) of the scaled records on the grid.
    - `mean_to_target_min`: min over the grid of mean / target.
    - `fraction`: the bound (0.9).
    - `factor_limits`: (f_min, f_max).
    - `misfit`: mean over the grid of ln(mean / target)^2.
    - `record_misfit`: mean over records and grid of ln(f_i Sa_i / target)^2.
    - `zeta`: damping ratio of the spectra.
    - `description`: the target and rule, as text.
    - `pga`: unscaled PGA (g) of the selected records, shape (N,) (None in files
      written before it was stored).
    - `mean_pga_g`: mean PGA (g) of the scaled records, the mean of their
      zero-period spectral values (nan if unknown).
    - `required_mean_pga_g`: a_g S (g) of EN 1998-1 3.2.3.1.2(4)(b), or None
      where the clause does not apply.
    - `clauses`: the code clauses checked, each a dict `{clause, text, required,
      achieved, ok, note}` (`ok` None where a clause could not be checked).
    - `target_parameters`: the target's inputs and derived values
      (`AbstractTargetSpectrum.as_dict`).
    - `source`: where the candidate records came from, for commands that read
      them again (the CLI writes `{"suite": NAME}` or `{"records_dir": PATH,
      ...}`); empty if unknown.
    - `code`: the code whose rules the suite follows, `"EC8"` or `"ASCE7"` (its
      combination rule: `combination_rule`).
    """

    records: tuple[ScaledRecord, ...]
    period_range: tuple[float, float]
    periods: np.ndarray
    target: np.ndarray
    spectra: np.ndarray
    mean: np.ndarray
    mean_to_target_min: float
    fraction: float
    factor_limits: tuple[float, float]
    misfit: float
    record_misfit: float
    zeta: float
    description: str
    pga: np.ndarray | None = None
    mean_pga_g: float = float("nan")
    required_mean_pga_g: float | None = None
    clauses: tuple[dict, ...] = ()
    target_parameters: dict = dataclasses.field(default_factory=dict)
    source: dict = dataclasses.field(default_factory=dict)
    code: str = "ASCE7"

    @property
    def combination_rule(self) -> tuple[str, str]:
        """How the responses to the records combine, by the suite's code: EN
        1998-1 4.3.3.4.3 (the mean for >= 7 records, the most unfavourable for
        fewer); ASCE 7-22 16.2.4 / 17.6.3.3 (the mean).

        **Returns:** `("mean" | "worst", the rule in words)`.
        """
        n = len(self.records)
        if self.code == "EC8":
            if n >= 7:
                return "mean", f"EN 1998-1 4.3.3.4.3: mean over the {n} records (>= 7)"
            return "worst", (
                f"EN 1998-1 4.3.3.4.3: most unfavourable of the {n} records (< 7)"
            )
        return "mean", f"ASCE 7-22: mean over the {n} records"

    @property
    def clauses_ok(self) -> bool:
        """Whether every checked clause is met (unchecked ones, ok None, aside)."""
        return all(c["ok"] is not False for c in self.clauses)

    @property
    def factors(self) -> np.ndarray:
        return np.array([r.factor for r in self.records])

    def scaled_records(self, records: list[Record]) -> list[Record]:
        """The selected records, scaled, picked by name from `records`.

        **Arguments:** `records`: a list containing the selected records (e.g. the
        suite it was made from).

        **Returns:** a list of `Record` (samples times the factor), in selection order.
        """
        by_name = {r.name: r for r in records}
        out = []
        for s in self.records:
            if s.name not in by_name:
                raise ParameterError(f"record {s.name!r} is not in the given list.")
            r = by_name[s.name]
            out.append(Record(r.accel * s.factor, r.dt, name=r.name))
        return out

    def to_dataset(self):
        """The suite as an `xarray.Dataset` (dims `record`, `period`).

        **Returns:** variables `factor`, `name`, `rsn` (-1 where unknown),
        `component` ("" where unknown), `station`, `spectrum` (unscaled Sa, g),
        `target`, `mean`; the scalars as attributes.
        """
        import xarray as xr

        rec = self.records
        return xr.Dataset(
            {
                "factor": ("record", np.array([r.factor for r in rec])),
                "name": ("record", np.array([r.name for r in rec], dtype=object)),
                "rsn": (
                    "record",
                    np.array([-1 if r.rsn is None else r.rsn for r in rec]),
                ),
                "component": (
                    "record",
                    np.array([r.component or "" for r in rec], dtype=object),
                ),
                "station": ("record", np.array([r.station for r in rec], dtype=object)),
                "spectrum": (("record", "period"), self.spectra),
                "target": ("period", self.target),
                "mean": ("period", self.mean),
                "pga": (
                    "record",
                    np.full(len(rec), np.nan)
                    if self.pga is None
                    else np.asarray(self.pga, float),
                ),
            },
            coords={"period": self.periods, "record": np.arange(len(rec))},
            attrs={
                "period_range_lo": self.period_range[0],
                "period_range_hi": self.period_range[1],
                "mean_to_target_min": self.mean_to_target_min,
                "fraction": self.fraction,
                "factor_min": self.factor_limits[0],
                "factor_max": self.factor_limits[1],
                "misfit": self.misfit,
                "record_misfit": self.record_misfit,
                "zeta": self.zeta,
                "description": self.description,
                "mean_pga_g": self.mean_pga_g,
                "required_mean_pga_g": (
                    np.nan
                    if self.required_mean_pga_g is None
                    else self.required_mean_pga_g
                ),
                "clauses": json.dumps(list(self.clauses)),
                "target_parameters": json.dumps(self.target_parameters),
                "source": json.dumps(self.source),
                "code": self.code,
                "units": "periods s, spectra g, pga g",
            },
        )

    def save(self, path: str | Path) -> Path:
        """Write `to_dataset()` to a netCDF file (h5netcdf).

        **Arguments:** `path`: the file, usually `*.nc`.

        **Returns:** the path.
        """
        path = Path(path)
        self.to_dataset().to_netcdf(path, engine=_engine())
        return path

    @classmethod
    def from_dataset(cls, ds) -> ScaledSuite:
        """Inverse of `to_dataset`."""
        a = ds.attrs
        recs = tuple(
            ScaledRecord(
                name=str(ds["name"].values[i]),
                rsn=None if int(ds["rsn"].values[i]) < 0 else int(ds["rsn"].values[i]),
                component=str(ds["component"].values[i]) or None,
                station=str(ds["station"].values[i]),
                factor=float(ds["factor"].values[i]),
            )
            for i in range(ds.sizes["record"])
        )
        return cls(
            records=recs,
            period_range=(float(a["period_range_lo"]), float(a["period_range_hi"])),
            periods=np.asarray(ds["period"].values, float),
            target=np.asarray(ds["target"].values, float),
            spectra=np.asarray(ds["spectrum"].values, float),
            mean=np.asarray(ds["mean"].values, float),
            mean_to_target_min=float(a["mean_to_target_min"]),
            fraction=float(a["fraction"]),
            factor_limits=(float(a["factor_min"]), float(a["factor_max"])),
            misfit=float(a["misfit"]),
            record_misfit=float(a["record_misfit"]),
            zeta=float(a["zeta"]),
            description=str(a["description"]),
            pga=np.asarray(ds["pga"].values, float) if "pga" in ds else None,
            mean_pga_g=float(a.get("mean_pga_g", np.nan)),
            required_mean_pga_g=(
                None
                if not math.isfinite(float(a.get("required_mean_pga_g", np.nan)))
                else float(a["required_mean_pga_g"])
            ),
            clauses=tuple(json.loads(str(a.get("clauses", "[]")))),
            target_parameters=json.loads(str(a.get("target_parameters", "{}"))),
            source=json.loads(str(a.get("source", "{}"))),
            code=str(a["code"]) if "code" in a else _code_of(str(a["description"])),
        )

    @classmethod
    def load(cls, path: str | Path) -> ScaledSuite:
        """Read a suite written by `save`.

        **Arguments:** `path`: the netCDF file.

        **Returns:** a `ScaledSuite`.
        """
        import xarray as xr

        from ._record_checks import file_kind

        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"scaled suite file {str(path)!r} not found.")
        try:
            with xr.open_dataset(path, engine=_engine()) as ds:
                return cls.from_dataset(ds.load())
        except Exception:
            raise ParameterError(
                f"{path}: is {file_kind(path)}, not a scaled suite: give the netCDF "
                "file written by `tunnel-jax scale --out`."
            ) from None


def load_scaled_suite(path: str | Path) -> ScaledSuite:
    """`ScaledSuite.load(path)`."""
    return ScaledSuite.load(path)


def _code_of(description: str) -> str:
    """The code of a suite file written before `code` was stored, from the target
    it names (EN 1998-1 for EC8 targets, else ASCE 7)."""
    return "EC8" if "EN 1998-1" in description else "ASCE7"


def _engine() -> str:
    if importlib.util.find_spec("h5netcdf") and importlib.util.find_spec("h5py"):
        return "h5netcdf"
    return "scipy"  # pragma: no cover
