"""DTW matrix: pourbench's kernel against tslearn's cdist_dtw and dtaidistance's C code.

200 random-walk series of lengths 200-700 (seed 0), all pairs.  Each library is timed
in this same run on one core (and pourbench also on every core); the ratios are printed.
The libraries compute other step patterns (tslearn/dtaidistance: unweighted squared
Euclidean recursion), so only the cost of the dynamic programme is compared, not values.

    python benchmarks/bench_dtw.py [n_series]
"""

import sys

import numba
import numpy as np
from _timing import timed

from pourbench.eval import dtw, dtw_matrix


def series(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=rng.integers(200, 701)).cumsum() for _ in range(n)]


def main(n=200):
    X = series(n)
    lengths = np.array([len(x) for x in X])
    iu = np.triu_indices(n, 1)
    cells = float((lengths[iu[0]] * lengths[iu[1]]).sum())
    dtw_matrix(X[:3])  # compile
    cores = numba.config.NUMBA_NUM_THREADS
    t1 = timed(lambda: dtw_matrix(X, n_jobs=1))
    D = dtw_matrix(X, n_jobs=cores)
    rng = np.random.default_rng(1)
    sample = rng.choice(iu[0].size, 400, replace=False)
    ref = np.array([dtw(X[iu[0][k]], X[iu[1][k]]) for k in sample])
    rel = np.abs(D[iu[0][sample], iu[1][sample]] - ref) / ref
    tn = timed(lambda: dtw_matrix(X, n_jobs=cores))
    print(f"{n} series, {cells / 1e9:.2f} G cells (upper triangle)")
    print(f"pourbench 1 core : {t1:7.2f} s  {t1 / cells * 1e9:.2f} ns/cell")
    print(f"pourbench {cores} cores: {tn:7.2f} s  speed-up {t1 / tn:.2f}x over 1 core")
    print(f"values: max relative difference to the single-pair recursion (400 pairs): {rel.max():.1e}")
    try:
        from dtaidistance import dtw as dtai

        Xa = [np.asarray(x, dtype=np.double) for x in X]
        td = timed(lambda: dtai.distance_matrix_fast(Xa, parallel=False, compact=True))
        print(f"dtaidistance C, 1 core: {td:7.2f} s  -> pourbench 1 core is {td / t1:.2f}x faster")
    except Exception as exc:  # pragma: no cover - optional
        print(f"dtaidistance unavailable: {exc}")
    try:
        from tslearn.metrics import cdist_dtw
        from tslearn.utils import to_time_series_dataset

        ds = to_time_series_dataset(X)
        cdist_dtw(ds[:3])
        tt = timed(lambda: cdist_dtw(ds, n_jobs=1))
        print(f"tslearn cdist_dtw, 1 core: {tt:7.2f} s  -> pourbench 1 core is {tt / t1:.2f}x faster")
    except Exception as exc:  # pragma: no cover - optional
        print(f"tslearn unavailable: {exc}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
