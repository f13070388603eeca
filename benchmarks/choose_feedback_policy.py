"""Develop ``phase-bc`` on the development lab draw, which no reported result uses.

Every design choice of :class:`~pourbench.methods.PhaseBCPolicy` is made here, on lab
draw ``--lab-seed`` (the Makefile's ``DEV_LAB_SEED``, 1), then frozen; lab draw 0 (the
reported one, ``results/default``) and the fresh draws (``FRESH_LAB_SEEDS``) are run
once.  Because the development draw is never reported, its own test splits are fair
ground: each variant is fitted on each split's default-fold training trials, over
three seeds, and rolled out in the physics on the test trials, scored as the harness's
validation scores a method (W1-ratio, median |pour error| %, stopped).  Baselines are
scored beside them so that the issue's targets can be read on this draw too.

    python benchmarks/choose_feedback_policy.py [--lab-seed 1] [--splits all] [--seeds 0,1,2]
        [--variants '{"name": {"param": value}}'] [--baselines dmp,knn,force-servo] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from joblib import Parallel, delayed

from pourbench.data import SPLITS, default_fold, split
from pourbench.eval.harness._tuning import validation_scores
from pourbench.lab import synthetic_dataset
from pourbench.methods import get_method

# what was compared on the development draw (docs/results.md, "phase-bc: development"):
# the class's defaults and one change from them each
VARIANTS = {
    "row_step 2 (0.6.0's default)": {"row_step": 2},
    "defaults (row_step 4)": {},
    "context_noise 3": {"context_noise": 3.0},
    "chunk 1": {"chunk": 1},
}
BASELINES = "dmp,knn,force-servo"


def _score(train, test, split_name, method, params, seed):
    torch.set_num_threads(1)
    t0 = time.process_time()
    m = get_method(method, **params)
    m.fit(train.recorded(), seed=seed)
    fit_s = time.process_time() - t0
    return {"split": split_name, "seed": seed, **validation_scores(m, None, test, seed), "fit_cpu_s": round(fit_s, 1)}


def summarise(rows: list[dict]) -> list[str]:
    """A markdown table: per (variant, split) the three seeds' W1-ratio / pour error / stopped,
    then per variant the means over its (split, seed) values."""
    lines = ["| variant | split | W1-ratio (seeds) | median pour error % (seeds) | stopped (seeds) | fit CPU-s |",
             "|---|---|---|---|---|---|"]
    for key in dict.fromkeys((r["variant"], r["split"]) for r in rows):
        sel = [r for r in rows if (r["variant"], r["split"]) == key]
        cells = [" / ".join(f"{r[m]:.3g}" for r in sel) for m in ("w1_ratio", "pour_error_pct", "stopped")]
        fit_s = np.mean([r["fit_cpu_s"] for r in sel])
        lines.append(f"| {key[0]} | {key[1]} | " + " | ".join(cells) + f" | {fit_s:.1f} |")
    lines += ["", "| variant | mean W1-ratio | mean median pour error % | least stopped | worst seed / best, "
              "largest over splits | mean fit CPU-s |", "|---|---|---|---|---|---|"]
    for name in dict.fromkeys(r["variant"] for r in rows):
        sel = [r for r in rows if r["variant"] == name]
        worst = max(max(r["w1_ratio"] for r in sel if r["split"] == sp) / min(r["w1_ratio"] for r in sel
                    if r["split"] == sp) for sp in dict.fromkeys(r["split"] for r in sel))
        lines.append(f"| {name} | {np.mean([r['w1_ratio'] for r in sel]):.3g} | "
                     f"{np.mean([r['pour_error_pct'] for r in sel]):.3g} | {min(r['stopped'] for r in sel):.3g} | "
                     f"{worst:.3g} | {np.mean([r['fit_cpu_s'] for r in sel]):.1f} |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--lab-seed", type=int, default=1)
    ap.add_argument("--splits", default=",".join(SPLITS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--variants", default=None, help="JSON {name: params}; default: VARIANTS")
    ap.add_argument("--baselines", default=BASELINES, help="comma-separated methods scored on seed 0 ('' none)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    if args.lab_seed == 0:
        raise SystemExit("lab draw 0 is the reported one: develop on another draw (the Makefile's DEV_LAB_SEED)")
    variants = json.loads(args.variants) if args.variants else VARIANTS
    splits = args.splits.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    tasks = [(name, "phase-bc", {**params, "progress": False}, sp, seed)
             for name, params in variants.items() for sp in splits for seed in seeds]
    tasks += [(b, b, {}, sp, 0) for b in filter(None, args.baselines.split(",")) for sp in splits]
    ds = synthetic_dataset(seed=args.lab_seed)
    parts = {sp: split(ds, sp, default_fold(sp, ds)) for sp in splits}
    results = Parallel(n_jobs=args.jobs, verbose=5)(
        delayed(_score)(*parts[sp], sp, method, params, seed) for _, method, params, sp, seed in tasks)
    rows = [{"variant": name, "params": params, **r} for (name, _, params, _, _), r in zip(tasks, results)]
    if args.out:
        path = Path(args.out)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_outputs(path, args.lab_seed, rows)
    print("\n".join(summarise(rows)))


def write_outputs(path: Path, lab_seed: int, rows: list[dict]) -> None:
    """``path`` (JSON) and the same name with ``.md`` (the tables), each written whole."""
    md = [f"# phase-bc on the development draw (lab {lab_seed})", "",
          "`benchmarks/choose_feedback_policy.py` (`make development`): each variant fitted on each split's "
          "default-fold training trials, seeds 0 / 1 / 2, rolled out in the physics on the test trials; "
          "baselines seed 0.  Fit CPU-s with two fits sharing the two cores.", "", *summarise(rows), ""]
    for target, text in ((path, json.dumps({"lab_seed": lab_seed, "rows": rows}, indent=1)),
                         (path.with_suffix(".md"), "\n".join(md))):
        tmp = target.with_suffix(target.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(target)


if __name__ == "__main__":
    main()
