"""Time to generate the default synthetic dataset (target: under 30 s on the 2-core machine).

Prints the wall time of the full lab v2 (physics + demonstrators at 1 kHz, raw streams,
ingest) beside its physics alone and beside the frozen lab v1, as ratios measured in the
same run.
"""

import time

from pourbench.lab import simulate_lab


def _timed(**kw):
    t0 = time.perf_counter()
    ds, _ = simulate_lab(1138, seed=0, **kw)
    return ds, time.perf_counter() - t0


def main():
    ds, v2 = _timed(lab="v2")
    _, v1 = _timed(lab="v1")
    print(f"default dataset, lab v2 ({len(ds)} trials): {v2:.1f} s  (target < 30 s)")
    print(f"  lab v1 in the same run: {v1:.1f} s; v2/v1 = {v2 / v1:.2f}")


if __name__ == "__main__":
    main()
