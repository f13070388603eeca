"""How ``examples/recordings/raw`` was made: a small recording-like dataset with no ground truth.

The synthetic lab records raw streams as a real lab would (a 6-axis force/torque sensor at
1 kHz, a motion tracker at 60 Hz; ``pourbench.data`` documents the layout).  This script
keeps 28 of its trials over 3 cups x 3 containers x 3 materials (every combination the
draw holds once, the paper's held-out cup3 / ctn4 / beans combination three times, so every
split's default fold has test trials), rounds the streams to a sensor's resolution (1 mN, 0.01 mN m; the
tracker to 0.01 mm and 0.01 deg), gzips the stream files and writes a ``trials.csv``
with only what a lab knows: identities and the static features.  The lab's ground truth
(true volumes, hidden conditions) is not written, so pourbench judges it as it would a
real recording: in the learned force environment, with the outcome metrics not available.

    python examples/recordings/generate.py        # rewrites examples/recordings/raw
    pourbench run --data examples/recordings/raw --out results/local/recordings
"""

from __future__ import annotations

import gzip
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from pourbench.data import RawTrial, write_raw_dir
from pourbench.lab import simulate_lab

HERE = Path(__file__).resolve().parent
CUPS, CONTAINERS, MATERIALS = ("cup1", "cup2", "cup3"), ("ctn1", "ctn2", "ctn4"), ("water", "ice", "beans")
HELD_OUT = ("cup3", "ctn4", "beans")
RECORDED = ("trial_id", "subject", "cup", "container", "material", "d_cup", "h_cup", "d_ctn", "h_ctn", "rho")


def _rounded(raw: RawTrial) -> RawTrial:
    step = np.array([1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5])  # N, N m: the sensor's resolution
    ft = {seg: np.round(a / step) * step for seg, a in raw.ft.items()}
    return RawTrial(raw.trial_id, ft, raw.tracker_t, np.round(raw.tracker, 2), raw.info)


def choose_trials(raws: list[RawTrial]) -> list[RawTrial]:
    """Every combination of the example's elements that the draw holds once, the held-out one three times."""
    chosen, seen = [], {}
    for raw in raws:
        key = (raw.info["cup"], raw.info["container"], raw.info["material"])
        if key[0] in CUPS and key[1] in CONTAINERS and key[2] in MATERIALS:
            if seen.get(key, 0) < (3 if key == HELD_OUT else 1):
                seen[key] = seen.get(key, 0) + 1
                chosen.append(raw)
    if seen.get(HELD_OUT, 0) < 3:
        raise RuntimeError(f"the lab's draw has {seen.get(HELD_OUT, 0)} trials of {HELD_OUT}; draw more trials")
    return chosen


def main(out: Path = HERE / "raw", n_trials: int = 600, seed: int = 3) -> Path:
    _, raws = simulate_lab(n_trials=n_trials, seed=seed, keep_raw=True)
    trials = [_rounded(r) for r in choose_trials(raws)]
    with tempfile.TemporaryDirectory() as tmp:
        staged = write_raw_dir(trials, Path(tmp) / "raw")
        for f in sorted((staged / "ft").glob("*.csv")) + sorted((staged / "tracker").glob("*.csv")):
            with open(f, "rb") as src, gzip.GzipFile(f.with_suffix(".csv.gz"), "wb", compresslevel=9, mtime=0) as dst:
                shutil.copyfileobj(src, dst)
            f.unlink()
        index = pd.read_csv(staged / "trials.csv")
        index[list(RECORDED)].to_csv(staged / "trials.csv", index=False)
        if out.exists():
            shutil.rmtree(out)
        shutil.copytree(staged, out)
    print(f"wrote {len(trials)} trials to {out}")
    return out


if __name__ == "__main__":
    main()
