"""One process of a multi-process study, for tests/test_distributed.py and
tests/test_ida_store.py.

usage: python _distributed_driver.py OUT COORDINATOR N ID [SLOW_S [MODE]]

MODE is `map` (the default: a performance map) or `ida` (a small IDA over two
short records, three levels and a 2 x 2 design grid, `ida_case`). Prints, as
JSON on its last line, the number of points already done when it started (a
resume), the number of progress calls it made itself, and a digest of the
Dataset it returned (None if it returned none).
"""

import hashlib
import json
import sys
import time

import numpy as np


def main():
    out, coordinator, n, pid = (
        sys.argv[1],
        sys.argv[2],
        int(sys.argv[3]),
        int(sys.argv[4]),
    )
    slow = float(sys.argv[5]) if len(sys.argv) > 5 else 0.0
    mode = sys.argv[6] if len(sys.argv) > 6 else "map"
    import tunnel_jax as tj

    tj.configure(xla_cpu_flags=True)  # as the test process and the CLI
    from tunnel_jax.runner import initialize

    initialize(coordinator, n, pid)
    seen = []

    def progress(done, total):
        seen.append(done)
        if slow:
            time.sleep(slow)

    if mode == "ida":
        args, kw = ida_case()
        ds = tj.ida(*args, **kw, out=out, progress=progress)
    else:
        rec = tj.synthetic_record().window(3.0)
        ds = tj.performance_map(
            tj.Structure(),
            tj.Design(),
            rec,
            *AXES,
            chunk_size=4,
            out=out,
            progress=progress,
        )
    print(
        json.dumps({"resumed_from": seen[0], "calls": len(seen), "digest": digest(ds)})
    )


def digest(ds) -> str | None:
    """SHA-256 of the data variables' values (names sorted), or None."""
    if ds is None:
        return None
    h = hashlib.sha256()
    for k in sorted(ds.data_vars):
        h.update(k.encode())
        h.update(np.ascontiguousarray(ds[k].values).tobytes())
    return h.hexdigest()


AXES = (("T_h", np.linspace(0.5, 3.0, 8)), ("eta_I", np.linspace(0.0, 0.5, 6)))


def ida_case():
    """(positional arguments, keyword arguments) of the small IDA: 2 records of
    different lengths x 3 levels x 2 x 2 designs = 24 points in 6 chunks of 4."""
    import tunnel_jax as tj

    tj.configure(xla_cpu_flags=True)  # as the test process and the CLI

    rec = tj.synthetic_record(seed=0)
    a = np.asarray(rec.accel)
    records = [
        tj.Record(a[:300], rec.dt, name="short"),
        tj.Record(0.7 * a[150:550], rec.dt, name="long"),
    ]
    args = (tj.Structure.content("c2"), tj.Design(), records, [0.05, 0.1, 0.2])
    kw = dict(designs=[("T_h", [1.5, 2.5]), ("eta_I", [0.1, 0.3])], chunk_size=4)
    return args, kw


if __name__ == "__main__":
    main()
