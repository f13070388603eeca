"""The C library's transcendental functions (``pourbench.cpu.libm``) against numpy's own.

For each function pourbench maps, the time of ``libm.X`` and of ``numpy.X`` on float64
arrays of 1, 100, 10,000 and 1,000,000 points, in this run, and their ratio.  numpy's
kernels are the ones this process got: its AVX2 ones (the C library's, for the float64
transcendental functions) when pourbench was imported first and pinned them, its
AVX-512 (SVML) ones with ``POURBENCH_NATIVE_CPU=1`` on a CPU that has them; the first line
says which.

    python benchmarks/bench_libm.py
    POURBENCH_NATIVE_CPU=1 python benchmarks/bench_libm.py
"""

import pourbench  # noqa: F401  (first: it pins numpy's dispatch, unless switched off)

import numpy as np

from pourbench.cpu import libm, numpy_avx512_active
from _timing import timed


def main():
    rng = np.random.default_rng(0)
    print(f"numpy's AVX-512 kernels: {'on' if numpy_avx512_active() else 'off'}")
    print(f"{'function':8s} {'points':>9s} {'libm':>10s} {'numpy':>10s} {'libm/numpy':>10s}")
    for name in libm.FUNCTIONS:
        ours, theirs = getattr(libm, name), getattr(np, name)
        for n in (1, 100, 10_000, 1_000_000):
            lo, hi = (-0.99, 0.99) if name in ("arcsin", "arccos") else (0.01, 5.0)
            args = [rng.uniform(lo, hi, n) for _ in range(ours.nin)]
            reps = max(1, 200_000 // n)
            t_ours, t_np = (timed(lambda f=f, a=args, k=reps: [f(*a) for _ in range(k)], 3) / reps
                            for f in (ours, theirs))
            print(f"{name:8s} {n:9d} {t_ours * 1e6:8.2f}us {t_np * 1e6:8.2f}us {t_ours / t_np:10.2f}")


if __name__ == "__main__":
    main()
