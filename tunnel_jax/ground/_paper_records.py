"""The paper's records by name (`"kobe"`, `"parkfield"`, `"christchurch"`), found by
file name in a records folder (`TUNNEL_JAX_RECORDS`, `--records-dir`, or the
nearest `shared/records`), each read with the units and dt of its format."""

from __future__ import annotations

import fnmatch
import os
from pathlib import Path

from ..model._params import ParameterError
from ._motion import Record
from .records import read_record


__all__ = ["RECORDS", "RecordNotFound", "find_record", "records_dir"]


class RecordNotFound(FileNotFoundError):
    """A record needed by a figure is not in the records folder."""


# name -> (accepted file patterns with their reader arguments, where to get it)
RECORDS: dict[str, tuple[list[tuple[str, dict]], str]] = {
    "kobe": (
        [
            ("kobe_takarazuka_000*.txt", dict(dt=0.01, units="cm/s2")),
            ("*KOBE*TAZ000*.AT2", {}),
            ("*TAZ000*.AT2", {}),
        ],
        "Kobe 1995, Takarazuka, component 000: PEER NGA-West2 RSN 1119 "
        "(RSN1119_KOBE_TAZ000.AT2, https://ngawest2.berkeley.edu, free account), or "
        "SLAMMER's records/Kobe, Japan 1995/TAZ-000 saved as "
        "kobe_takarazuka_000.txt (cm/s^2, dt = 0.01 s)",
    ),
    "parkfield": (
        [
            ("parkfield_cholame2_065*.txt", dict(dt=0.01, units="g")),
            ("*PARKF*C02065*.AT2", {}),
            ("*C02065*.AT2", {}),
        ],
        "Parkfield 1966, Cholame-Shandon array no. 2, component 065: PEER record "
        "PARKF/C02065 (*_PARKF_C02065.AT2 from https://ngawest2.berkeley.edu), or "
        "SLAMMER's records/Parkfield 1966/C02-065 saved as "
        "parkfield_cholame2_065.txt (g, dt = 0.01 s)",
    ),
    "christchurch": (
        [
            ("*CCHURCH*REHS*.AT2", {}),
            ("*REHS*.AT2", {}),
            ("20110221_235142_REHS*.V2A", dict(component="N02E")),
        ],
        "Christchurch 22 Feb 2011, Resthaven (REHS): PEER NGA-West2 RSN 8123 "
        "(RSN8123_CCHURCH_REHSN02E.AT2, https://ngawest2.berkeley.edu, free account) "
        "or GeoNet's Volume 2 file 20110221_235142_REHS*.V2A of event 3468575 "
        "(https://www.geonet.org.nz/data/types/strong_motion); the 2016 REHS record is "
        "a different earthquake and is not accepted",
    ),
}


def records_dir(path: str | os.PathLike | None = None) -> Path:
    """The records folder: `path`, else $TUNNEL_JAX_RECORDS, else the first
    `shared/records` found in the working directory or one of its parents."""
    if path is None:
        path = os.environ.get("TUNNEL_JAX_RECORDS")
    if path is None:
        for folder in (Path.cwd(), *Path.cwd().parents):
            if (folder / "shared" / "records").is_dir():
                return folder / "shared" / "records"
        return Path.cwd() / "shared" / "records"
    return Path(path)


def find_record(name: str, folder: str | os.PathLike | None = None) -> Record:
    """Load the paper's record `name` ("kobe", "parkfield", "christchurch").

    **Returns:** the `Record`. Raises `RecordNotFound` saying which record to get and
    where when no accepted file name is in the folder.
    """
    if name not in RECORDS:
        raise ParameterError(
            f"record {name!r} is unknown: use one of {', '.join(RECORDS)}."
        )
    folder = records_dir(folder)
    patterns, where = RECORDS[name]
    files = sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []
    for pattern, kwargs in patterns:
        hits = [f for f in files if fnmatch.fnmatch(f, pattern)]
        if hits:
            return read_record(folder / hits[0], **kwargs)
    accepted = ", ".join(p for p, _ in patterns)
    raise RecordNotFound(
        f"the {name} record is not in {folder} (accepted names: {accepted}). "
        f"Get it: {where}. Point --records-dir (or TUNNEL_JAX_RECORDS) at its folder."
    )
