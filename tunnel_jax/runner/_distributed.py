"""Several processes (on one host or many) on one map: `jax.distributed`.

Every process runs the same command. The runner gives each process its share
of the chunks (chunk `c` on process `c % process_count`) and runs them on that
process's local devices only: the points are independent, so there is no
cross-process computation and no collective. Each process writes its own
regions of the Zarr store; process 0 waits for the store's completed-chunk mask
and then writes the reference levels, minima and attributes.
"""

from __future__ import annotations

import os

from ..model._params import ParameterError


__all__ = ["initialize", "cluster_detected"]


def cluster_detected() -> bool:
    """Whether this process was started as one task of several by SLURM (srun)
    or Open MPI (mpirun), which `jax.distributed.initialize()` detects."""
    for var in ("SLURM_NTASKS", "SLURM_STEP_NUM_TASKS", "OMPI_COMM_WORLD_SIZE"):
        try:
            if int(os.environ.get(var, "1")) > 1:
                return "SLURM_PROCID" in os.environ or var.startswith("OMPI")
        except ValueError:
            continue
    return False


def initialize(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    auto: bool = True,
) -> bool:
    """Join a multi-process run, or do nothing when there is only one process.

    **Arguments:**

    - `coordinator`: `HOST:PORT` of process 0's coordination service.
    - `num_processes`, `process_id`: this run's size and this process's rank.
    - `auto`: with none of them given, initialize anyway when SLURM or Open MPI
      started several tasks (jax finds the coordinator, size and rank itself).

    Must be called before any JAX computation. **Returns:** True if
    `jax.distributed` was initialized (now or before), False if single-process.
    """
    import jax

    given = (coordinator, num_processes, process_id)
    if all(v is None for v in given):
        if not (auto and cluster_detected()):
            return False
        jax.distributed.initialize()
        return True
    if num_processes == 1 and process_id in (None, 0):
        return False
    if coordinator is None or num_processes is None or process_id is None:
        raise ParameterError(
            "a multi-process run needs the coordinator (HOST:PORT), the number of "
            "processes and this process's id together (or none of them under "
            "SLURM or Open MPI)."
        )
    if not (0 <= process_id < num_processes):
        raise ParameterError(
            f"process id {process_id} is not in 0 .. {num_processes - 1}."
        )
    if ":" not in coordinator:
        raise ParameterError(f"coordinator {coordinator!r} must be HOST:PORT.")
    jax.distributed.initialize(
        coordinator_address=coordinator,
        num_processes=int(num_processes),
        process_id=int(process_id),
    )
    return True
