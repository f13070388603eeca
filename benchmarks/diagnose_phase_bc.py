"""Does ``phase-bc`` pour *by* the force?  The ablation of ``make diagnosis``.

For every split (default fold, seed 0), ``phase-bc`` is fitted on the training trials as
the harness fits it and rolled out on the test trials in the physics twice: reading the
sensed force, and with the force frozen at its first value (``force_input="frozen"``:
the policy then sees no pour at all).  Writes ``results/phase_bc/ablation.md`` and
``ablation.json``: median |pour error| %, stopped, and the median of each rollout's
peak tilt.

    python benchmarks/diagnose_phase_bc.py [--splits cup,...] [--seed 0] [--out results/phase_bc]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from pourbench.data import SPLITS, default_fold, split
from pourbench.eval.metrics import outcome
from pourbench.lab import synthetic_dataset
from pourbench.methods import get_method, rollout
from pourbench.sim import PhysicsEnv


def score(method, test, seed):
    r = rollout(method, PhysicsEnv(test, noise=True, seed=seed), test.context, test.theta[:, 0], t_max=test.t_max)
    out = outcome(test, r.theta, r.lengths, r.stopped)
    return {"pour_error_pct": float(np.median(np.abs(out["pour_error_pct"]))), "stopped": float(r.stopped.mean()),
            "peak_deg": float(np.median((r.theta - r.theta[:, :1]).max(1)))}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--splits", default=",".join(SPLITS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/phase_bc")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    ds = synthetic_dataset(seed=0)
    rows = []
    for name in args.splits.split(","):
        train, test = split(ds, name, default_fold(name, ds))
        m = get_method("phase-bc", progress=False).fit(train.recorded(), seed=args.seed)
        sensed = score(m, test, args.seed)
        m.set_params(force_input="frozen")
        frozen = score(m, test, args.seed)
        rows.append({"split": name, "sensed": sensed, "frozen": frozen})
        print(rows[-1], flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ablation.json").write_text(json.dumps(rows, indent=1))
    lines = ["# phase-bc with the sensed force and with the force frozen at its first value", "",
             f"Default folds, seed {args.seed}, test trials, physics environment "
             "(`python benchmarks/diagnose_phase_bc.py`).", "",
             "| split | median pour error %, sensed | frozen | stopped, sensed | frozen "
             "| median peak tilt, sensed | frozen |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        s, f = r["sensed"], r["frozen"]
        lines.append(f"| {r['split']} | {s['pour_error_pct']:.1f} | {f['pour_error_pct']:.1f} | {s['stopped']:.2f} | "
                     f"{f['stopped']:.2f} | {s['peak_deg']:.0f} | {f['peak_deg']:.0f} |")
    rises = sum(r["frozen"]["pour_error_pct"] > r["sensed"]["pour_error_pct"] for r in rows)
    lines += ["", f"With the force frozen the median pour error rises on {rises} of {len(rows)} splits."]
    (out / "ablation.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
