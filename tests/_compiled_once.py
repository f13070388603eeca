"""numba's kernels compiled once per test session, not once per pytest-xdist worker.

On a fresh clone numba's cache is empty and every worker that needs a kernel compiles it
(the LSTM kernel 5 s, the lab's 1 kHz loop 5 s, the DTW 2 s, ...), both workers the same
ones at the same time.  Here each worker walks the same list of small workloads, one from
each end, each under a lock of its own: a workload the other worker already ran loads from
the cache it wrote (milliseconds), so the two compile half the list each.  A warm cache
makes the walk cost about a second per worker.

The workloads call the public functions the tests and the harness call, so that numba
compiles the signatures they use (a kernel called with other array layouts would compile
again, unhelped).
"""

import os

import numpy as np
from filelock import FileLock

from pourbench.sim import Environment


_LAB = {}


def _lab():
    from pourbench.lab import simulate_lab

    _LAB["data"] = simulate_lab(n_trials=2, seed=0, keep_raw=True)[0]


def _physics():
    from pourbench.methods import get_method, rollout
    from pourbench.sim import PhysicsEnv

    ds = _LAB["data"]  # _lab ran before, in this process
    mean = get_method("mean").fit(ds.recorded(), seed=0)  # its barycenter: the DBA kernel too
    rollout(mean, PhysicsEnv(ds, noise=False), ds.context, ds.theta[:, 0], t_max=40)


def _handmade(n=6, length=50):
    """Trials drawn by hand, not by the lab: a workload on them waits for no lab compilation."""
    import pandas as pd

    from pourbench.data import PourDataset

    t = np.linspace(0.0, 1.0, length)
    theta = np.stack([90.0 * np.sin(np.pi * t) * (1 + 0.1 * i) for i in range(n)])
    force = np.stack([1.0 - 0.5 * t for _ in range(n)])
    meta = pd.DataFrame({"trial_id": [f"W{i}" for i in range(n)], "subject": "S1", "cup": "cup1",
                         "container": "ctn1", "material": "water"})
    return PourDataset(theta, force, np.full(n, length), np.random.default_rng(0).uniform(size=(n, 8)), meta)


class _ConstantForce(Environment):
    """A force of 1 lbf throughout."""

    dt = 1 / 60

    def __init__(self, n):
        self.n = n

    def reset(self, theta_1):
        return np.ones(self.n)

    def step(self, theta):
        return np.ones(self.n)


def _lstm():
    from pourbench.methods import get_method, rollout

    ds = _handmade()
    lstm = type(get_method("lstm"))(preset="smoke", epochs={"vel": 1, "stp": 1}, train_frc=False, progress=False)
    lstm.fit(ds, seed=0)
    rollout(lstm, _ConstantForce(2), ds.context[:2], ds.theta[:2, 0], t_max=5)


def _dtw_and_bootstrap():
    from pourbench.eval import dtw_matrix
    from pourbench.eval.metrics._bootstrap import resample_counts, w1_ratio_replicates

    demos = [np.linspace(0.0, 1.0, n) for n in (30, 40, 50)]
    generated = [np.linspace(0.0, 1.1, n) for n in (35, 45, 40)]
    w1_ratio_replicates(dtw_matrix(demos), dtw_matrix(generated, demos), resample_counts(len(demos), 4))


def _mixture():
    from pourbench.methods._em import fit_gaussian_mixture

    fit_gaussian_mixture(np.random.default_rng(0).normal(size=(60, 3)), 2, random_state=0)


# the physics workload runs on the lab's trials: in both orders the lab comes first
ON_THE_LAB = [_lab, _physics]
ON_NOTHING = [_lstm, _dtw_and_bootstrap, _mixture]


def compile_once(lock_dir) -> None:
    """Run every workload, this worker from one end of the list and the other from the other."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    even = int(worker.removeprefix("gw") or 0) % 2 == 0
    order = ON_THE_LAB + ON_NOTHING if even else ON_NOTHING[::-1] + ON_THE_LAB
    for workload in order:
        with FileLock(str(lock_dir / f"numba-{workload.__name__.strip('_')}.lock")):
            workload()
