"""Each figure recipe runs at low resolution and writes a non-empty PNG."""

import pytest
from conftest import RECORDS, require

from tunnel_jax import figures


NEEDS_RECORDS = {"fig11", "fig12", "fig13", "fig14", "fig15", "fig16", "fig17", "fig18"}


@pytest.mark.parametrize("name", sorted(set(figures.FIGURES) - {"fig17"}))
def test_figure_writes_png(name, tmp_path):
    if name in NEEDS_RECORDS:
        require(RECORDS.is_dir(), f"the shared records {RECORDS}", "../shared/records")
    path = figures.make_figure(name, tmp_path, resolution=2, records_dir_=RECORDS)
    assert path.stat().st_size > 10_000


def test_missing_record_says_where_to_get_it(tmp_path):
    # the Christchurch 2011 record is not among the shared files (PROVENANCE.md)
    with pytest.raises(figures.RecordNotFound, match="RSN 8123"):
        figures.make_figure("fig17", tmp_path, resolution=2, records_dir_=tmp_path)
    assert not (tmp_path / "fig17.png").exists()


def test_unknown_figure():
    with pytest.raises(figures.ParameterError, match="fig99"):
        figures.make_figure("fig99")
