"""The batch runner (layer 4): axes, the chunked/sharded/resumable run of a
batch over a store, the one cache of compiled study functions, labelled results
and the provenance attributes."""

from ._axes import Axis, parse_axis, with_fields
from ._distributed import initialize
from ._provenance import now, record_attrs, scalar_fields, version
from ._result import cached, read_netcdf, write_netcdf
from ._runner import (
    batch_mesh,
    batch_sharding,
    cache_info,
    cached_jit,
    chunk_calls,
    clear_cache,
    content_key,
    grid,
    label,
    run_batch,
)
from ._store import AbstractStore, MemoryStore
from ._zarr import ZarrStore, read_zarr, write_zarr


__all__ = [
    "AbstractStore",
    "Axis",
    "MemoryStore",
    "ZarrStore",
    "batch_mesh",
    "batch_sharding",
    "cache_info",
    "cached",
    "cached_jit",
    "chunk_calls",
    "clear_cache",
    "content_key",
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
