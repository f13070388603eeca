"""Choose the baselines' default hyperparameters on training data only.

Inner validation inside the default ``cup`` split's *training* set: one of its cups
(``cup1``) is held out as a validation cup, each candidate is fitted on the remaining
training cups and rolled out in PhysicsEnv on the validation cup's trials.  Score: the
median relative pour error (lower is better), with the median paired DTW beside it.
The test split is never touched.  Prints one line per candidate and writes
``results/validation/hyperparams.csv``.

    python benchmarks/validate_hyperparams.py [method ...]
"""

import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from pourbench.data import split, synthetic_dataset
from pourbench.eval import dtw
from pourbench.methods import get_method, rollout
from pourbench.sim import PhysicsEnv

GRIDS = {
    "dmp": [dict(n_basis=b) for b in (10, 25, 40)],
    "fpca": [dict(n_components=k) for k in (3, 6, 10)],
    "gmr": [dict(n_components=k, reg_covar=r) for k in (12, 30) for r in (0.02, 0.1)],
    "gmr-ds": [dict(n_components=k, reg_covar=r, subsample=4) for k in (16, 30) for r in (0.02, 0.1)],
}


def main(methods):
    train, _ = split(synthetic_dataset(), "cup")
    inner_train = train.subset((train.meta.cup != "cup1").to_numpy())
    val = train.subset((train.meta.cup == "cup1").to_numpy())
    rows = []
    for name in methods:
        for params in GRIDS[name]:
            t0 = time.perf_counter()
            m = get_method(name, **params).fit(inner_train, seed=0)
            env = PhysicsEnv(val)
            r = rollout(m, env, val.context, val.theta[:, 0], t_max=int(1.5 * val.lengths.max()))
            err = np.abs(env.poured_ml - val.meta.v_poured_ml) / val.meta.v_poured_ml
            paired = np.median([dtw(a, b) for a, b in zip(r.theta_list(), val.theta_list())])
            row = dict(method=name, params=str(params), pour_error=float(np.median(err)),
                       paired_dtw=float(paired), seconds=time.perf_counter() - t0)
            rows.append(row)
            print(row, flush=True)
    out = Path("results/validation/hyperparams.csv")
    out.parent.mkdir(parents=True, exist_ok=True)
    old = pd.read_csv(out) if out.exists() else pd.DataFrame()
    new = pd.DataFrame(rows)
    if len(old):
        old = old[~old.method.isin(new.method.unique())]
    pd.concat([old, new]).to_csv(out, index=False)


if __name__ == "__main__":
    main(sys.argv[1:] or list(GRIDS))
