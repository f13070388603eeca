"""The benchmarks' one timer: the best wall time of ``repeat`` calls (the least disturbed)."""

import time

import numpy as np


def timed(fn, repeat=1):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best
