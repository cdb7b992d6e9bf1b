"""OpenMP settings of the training processes (run.py, bench_train), applied before torch loads.

torch's CPU build runs its intra-op threads on libgomp. After each parallel region a worker
spins for ``GOMP_SPINCOUNT`` iterations before it sleeps (libgomp's default: 300 000). In the
training loop every env step follows a few small torch calls (the actor, the style reward), so
spinning workers take cores from the physics pool. 10 000 measured faster than the default on
the 2-core machine, in the rollout and over whole iterations; ``OMP_WAIT_POLICY=PASSIVE`` (no
spin) was slower than both, in the PPO update (docs/training.md, "Throughput", changes 3 and 5).
"""

from __future__ import annotations

import os
import sys

GOMP_SPINCOUNT = "10000"


def set_openmp_env() -> str:
    """Set GOMP_SPINCOUNT to ``GOMP_SPINCOUNT`` unless the environment already sets it, and return
    what is in effect. libgomp reads it once, when torch loads it, so in a process that imported
    torch before (a test calling a tool's main) nothing is set and the answer says so."""
    if "GOMP_SPINCOUNT" not in os.environ and "torch" in sys.modules:
        return "libgomp's default (torch was loaded first)"
    return os.environ.setdefault("GOMP_SPINCOUNT", GOMP_SPINCOUNT)
