"""Choose the learned force-feedback policy's remedy on the shared inner validation.

Each variant of :class:`~pourbench.methods.PhaseBCPolicy` (the copycat remedies: no
motion history with an explicit progress input, action chunking with temporal
ensembling, a learned phase switch) is fitted on the inner fold's training trials of
each split asked for and scored closed loop on its held-out training elements, as the
harness's inner validation scores every method (the test split is never looked at).
Three seeds each.  The choice: ``stopped`` >= 0.95 as a constraint, then the W1-ratio,
then the median pour error (``pourbench.eval.choose``).

    python benchmarks/choose_feedback_policy.py [--splits cup,material] [--seeds 0,1,2] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from pourbench.data import default_fold, split
from pourbench.eval import inner_split, validation_scores
from pourbench.lab import synthetic_dataset
from pourbench.methods import get_method

VARIANTS = {
    "no history + progress (phases none, chunk 1)": {"phases": "none", "chunk": 1},
    "+ action chunking (phases none, chunk 10)": {"phases": "none", "chunk": 10},
    "+ learned phase switch (chunk 1)": {"phases": "learned", "chunk": 1},
    "+ learned phase switch + chunking (chunk 10)": {"phases": "learned", "chunk": 10},
}
BASELINES = ("dmp", "knn", "force-servo")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--splits", default="cup")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--variants", default=None, help="comma-separated indices into VARIANTS (default: all)")
    ap.add_argument("--baselines", action="store_true")
    ap.add_argument("--frozen", action="store_true", help="also score each fit with the force frozen")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    ds = synthetic_dataset(seed=0)
    names = list(VARIANTS)
    if args.variants:
        names = [names[int(i)] for i in args.variants.split(",")]
    rows = []
    for split_name in args.splits.split(","):
        train, _ = split(ds, split_name, default_fold(split_name, ds))
        fold, inner_train, inner_test = inner_split(train, split_name)
        print(f"{split_name}: inner fold {fold}: {len(inner_train)} training trials, {len(inner_test)} held out")
        for name in BASELINES if args.baselines else ():
            rows.append({"split": split_name, "method": name, "seed": 0,
                         **validation_scores(get_method(name), inner_train, inner_test, 0)})
            print(rows[-1], flush=True)
        for name in names:
            for seed in (int(s) for s in args.seeds.split(",")):
                t0 = time.perf_counter()
                m = get_method("phase-bc", **VARIANTS[name], progress=False)
                m.fit(inner_train.recorded(), seed=seed)
                fit_s = time.perf_counter() - t0
                rows.append({"split": split_name, "method": name, "seed": seed,
                             **validation_scores(m, None, inner_test, seed), "fit_s": round(fit_s, 1),
                             **m.training_errors_})
                print(rows[-1], flush=True)
                if args.frozen:
                    m.set_params(force_input="frozen")
                    rows.append({"split": split_name, "method": name + ", force frozen", "seed": seed,
                                 **validation_scores(m, None, inner_test, seed)})
                    print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)
    order = {name: i for i, name in enumerate(names)}
    for key in sorted({(r["split"], r["method"]) for r in rows}, key=lambda k: (k[0], order.get(k[1], -1))):
        sel = [r for r in rows if (r["split"], r["method"]) == key]
        cells = [" / ".join(f"{r[m]:.3g}" for r in sel) for m in ("w1_ratio", "pour_error_pct", "stopped")]
        print(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
