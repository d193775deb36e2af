from pathlib import Path

import numpy as np
import pytest

import tunnel_jax as tj


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"
KOBE = RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt"
PARKFIELD = RECORDS / "parkfield_cholame2_065.slammer_g.txt"


def _load(path, factor):
    if not path.exists():
        pytest.skip(f"shared record {path.name} not found in {RECORDS}")
    return tj.Record(np.loadtxt(path) * factor, 0.01, name=path.name)


@pytest.fixture(scope="session")
def kobe():
    """Kobe-Takarazuka 000 (cm/s^2 in the file), as a Record in m/s^2."""
    return _load(KOBE, 0.01)


@pytest.fixture(scope="session")
def parkfield():
    return _load(PARKFIELD, tj.G_RECORD)
