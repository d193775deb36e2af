"""The batch runner (layer 4): axes, the chunked/sharded/resumable run of a
batch, labelled results, the store and the provenance attributes."""

from ._axes import Axis, parse_axis, with_fields
from ._distributed import initialize
from ._provenance import now, record_attrs, scalar_fields, version
from ._runner import cache_info, clear_cache, grid, label, run_batch
from ._store import Sidecar, cached, read_netcdf, write_netcdf
from ._zarr import ZarrStore, read_zarr, write_zarr


__all__ = [
    "Axis",
    "Sidecar",
    "ZarrStore",
    "cache_info",
    "cached",
    "clear_cache",
    "grid",
    "initialize",
    "label",
    "now",
    "parse_axis",
    "read_netcdf",
    "read_zarr",
    "record_attrs",
    "run_batch",
    "scalar_fields",
    "version",
    "with_fields",
    "write_netcdf",
    "write_zarr",
]
