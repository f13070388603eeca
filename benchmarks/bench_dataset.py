"""Time to generate the default synthetic dataset (target: under 30 s on the 2-core machine).

Prints the wall time of the full lab (physics + demonstrators at 1 kHz, raw streams,
ingest) beside the time of the physics alone, as a ratio measured in the same run.
"""

import time

from pourbench.data import simulate_lab
from pourbench.data._synthetic import _simulate, design_trials
from pourbench._utils import child_seeds


def main():
    s_design, s_policy, *_ = child_seeds(0, 4)
    meta = design_trials(1138, s_design)
    t0 = time.perf_counter()
    _simulate(meta, s_policy)
    physics = time.perf_counter() - t0
    t0 = time.perf_counter()
    ds, _ = simulate_lab(1138, seed=0)
    full = time.perf_counter() - t0
    print(f"default dataset ({len(ds)} trials): {full:.1f} s  (target < 30 s)")
    print(f"  physics+demonstrators alone: {physics:.1f} s; full/physics = {full / physics:.2f}")


if __name__ == "__main__":
    main()
