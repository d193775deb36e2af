"""One process of a multi-process map, for tests/test_distributed.py.

usage: python _distributed_driver.py OUT COORDINATOR N ID [SLOW_S]

Prints, as JSON on its last line, the number of points already done when it
started (a resume) and the number it computed itself.
"""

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
    import tunnel_jax as tj
    from tunnel_jax.runner import initialize

    initialize(coordinator, n, pid)
    seen = []

    def progress(done, total):
        seen.append(done)
        if slow:
            time.sleep(slow)

    rec = tj.synthetic_record().window(3.0)
    tj.performance_map(tj.Structure(), tj.Design(), rec, *AXES, chunk_size=4,
                       out=out, progress=progress)  # fmt: skip
    print(json.dumps({"resumed_from": seen[0], "calls": len(seen)}))


AXES = (("T_h", np.linspace(0.5, 3.0, 8)), ("eta_I", np.linspace(0.0, 0.5, 6)))

if __name__ == "__main__":
    main()
