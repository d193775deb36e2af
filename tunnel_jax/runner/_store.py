"""Where a batch's chunks go while it runs: the store interface of the one runner
loop, and the in-memory store (`out=None`).

The runner (`run_batch`) writes every chunk it computes through this interface
and nothing else: `MemoryStore` keeps the chunks in NumPy arrays for a study
without `out`; `ZarrStore` (`_zarr.py`) writes each as a region of a resumable
Zarr store shared by the processes of a `jax.distributed` run.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np


__all__ = ["AbstractStore", "MemoryStore"]

#: {output: (shape of one point, dtype)}, as the runner traces it.
Layout = dict[str, tuple[tuple[int, ...], np.dtype]]


class AbstractStore(abc.ABC):
    """The flat results of one batch, written chunk by chunk.

    Chunk `c` holds the points `order[c * chunk_size : (c + 1) * chunk_size]`
    (`order` a permutation of the batch, e.g. grouped by run length); the runner
    writes a chunk's outputs with `write_chunk`, which marks it done only once
    its data are whole, so a chunk cut off is computed again on resume.

    **Class attribute:** `shared`, True where the processes of a
    `jax.distributed` run share the store (each runs its own chunks and process 0
    gathers them); False where every process computes the whole batch.
    """

    shared: ClassVar[bool]
    n_chunks: int

    @abc.abstractmethod
    def prepare(
        self,
        n: int,
        chunk_size: int,
        layout: Layout,
        order: np.ndarray,
        *,
        process: int = 0,
    ) -> int:
        """Open the store for `n` points in chunks of `chunk_size` with the
        outputs of `layout`.

        **Returns:** the chunk size of the store (a store being resumed keeps its
        own)."""

    @abc.abstractmethod
    def done_chunks(self) -> np.ndarray:
        """The completed-chunk mask, (n_chunks,) bool."""

    @abc.abstractmethod
    def write_chunk(self, c: int, results: dict[str, np.ndarray]) -> None:
        """Write chunk `c` (the first `chunk_points(c)` rows of every output),
        then mark it done."""

    @abc.abstractmethod
    def chunk_points(self, c: int) -> int:
        """The number of points of chunk `c` (the last may be short)."""

    @abc.abstractmethod
    def gather(self) -> dict[str, np.ndarray]:
        """The flat results in batch order, with the point mask `done`."""

    def wait_all(self, on_new: Callable[[int], None] | None = None) -> None:
        """Block until every chunk is done (process 0 of a shared store waits for
        the others); `on_new(n_points)` is told of chunks finished meanwhile."""
        if not self.done_chunks().all():
            raise RuntimeError(f"{type(self).__name__}: chunks are missing.")

    @abc.abstractmethod
    def remove(self) -> None:
        """Delete what the store keeps."""


class MemoryStore(AbstractStore):
    """The chunks in NumPy arrays: the store of a study without `out` (every
    process of a `jax.distributed` run computes the whole batch)."""

    shared = False

    def __init__(self) -> None:
        self.n_chunks = 0
        self._chunk = 0
        self._order = np.zeros(0, dtype=np.int64)
        self._buffers: dict[str, np.ndarray] = {}
        self._done = np.zeros(0, dtype=bool)

    def prepare(self, n, chunk_size, layout, order, *, process=0):
        self._chunk = int(chunk_size)
        self.n_chunks = math.ceil(n / self._chunk)
        self._order = np.asarray(order, dtype=np.int64)
        self._buffers = {}
        for k, (shape, dtype) in layout.items():
            dtype = np.dtype(dtype)
            fill = False if dtype.kind == "b" else (np.nan if dtype.kind in "fc" else 0)
            self._buffers[k] = np.full((n, *shape), fill, dtype=dtype)
        self._done = np.zeros(self.n_chunks, dtype=bool)
        return self._chunk

    def _points(self, c: int) -> np.ndarray:
        return self._order[c * self._chunk : (c + 1) * self._chunk]

    def done_chunks(self):
        return self._done.copy()

    def write_chunk(self, c, results):
        idx = self._points(c)
        for k, buf in self._buffers.items():
            buf[idx] = np.asarray(results[k])[: idx.size]
        self._done[c] = True  # last: the chunk is whole

    def chunk_points(self, c):
        return int(self._points(c).size)

    def gather(self):
        done = np.zeros(self._order.size, dtype=bool)
        done[self._order] = np.repeat(self._done, self._chunk)[: self._order.size]
        return {**self._buffers, "done": done}

    def remove(self):
        self._buffers, self._done = {}, np.zeros(0, dtype=bool)
