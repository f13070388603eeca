"""Rollout throughput: all test contexts of the default ``cup`` split rolled out together
in PhysicsEnv, for every built-in method; prints steps per second (trajectory steps of
the whole batch per wall second) and the environment's own share measured by replaying
the demonstrations in the same run.

    python benchmarks/bench_rollout.py [method ...]
"""

import sys
import time

import torch

from pourbench.data import split
from pourbench.lab import synthetic_dataset
from pourbench.methods import default_methods
from pourbench.methods import get_method, rollout
from pourbench.sim import PhysicsEnv


def main(methods):
    torch.set_num_threads(1)
    train, test = split(synthetic_dataset(), "cup")
    env = PhysicsEnv(test)
    t0 = time.perf_counter()
    env.replay(test.theta, test.lengths)
    t_env = time.perf_counter() - t0
    steps = test.lengths.sum()
    print(f"{len(test)} test contexts; PhysicsEnv replay alone: {steps / t_env:,.0f} steps/s")
    for name in methods:
        params = {"preset": "smoke", "train_frc": False, "progress": False} if name == "lstm" else {}
        m = get_method(name, **params).fit(train)
        t0 = time.perf_counter()
        r = rollout(m, PhysicsEnv(test), test.context, test.theta[:, 0], t_max=test.t_max)
        dt = time.perf_counter() - t0
        print(f"  {name:7s} {r.lengths.sum() / dt:10,.0f} steps/s  ({dt:.2f} s for {r.lengths.sum()} steps)")


if __name__ == "__main__":
    main(sys.argv[1:] or list(default_methods()))
