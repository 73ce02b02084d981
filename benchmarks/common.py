"""Shared timing helper of the benchmark scripts."""
from __future__ import annotations

import time

import numpy as np


def per_call(fn, reps: int) -> float:
    """Best-of-5 mean wall time of ``fn()`` over ``reps`` calls [s] (after one warm-up call)."""
    fn()
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best
