"""The lab demonstrates again: the human reference a method is scored beside.

Each trial of a lab draw is poured once more by the same subject, with the same cup,
container, material batch, fill and target amount (everything the lab's design and its
elements fix), and with everything a new trial draws afresh: the subject's style and plan
for the trial (:func:`~pourbench.lab._synthetic._policies`: speeds, onset estimate, flow,
lead, tremor, pauses), the trial's hidden conditions (a dry or wetted lip, drop height,
aim: :data:`~pourbench.lab._synthetic.TRIAL_CONDITIONS`), the physics' own noise (a new
``physics_seed``) and the sensors' noise.  It is recorded and ingested like the lab's
trials.  Its DTW histograms against the original demonstrations are the level of shape
agreement a method cannot be asked to beat, and its pour error the demonstrators' own.

The draws come from a seed stream of their own (the dataset's content hash, a constant
and the redo's seed), so the dataset is untouched (its hash does not move) and a redo
does not depend on which split asks for it.  A redo the lab would reject (outside its
3-12 s protocol) is poured again with a fresh style and physics noise (amounts stay:
they are the trial's), up to 20 times, like the lab's own redos; one that never fits is
kept as it is and counted (``outside_protocol``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..data import PourDataset, ingest
from ..sim import HIDDEN_FIELDS, PourParams
from ..units import LAB_DT
from ._sensors import raw_streams
from ._synthetic import (CONTAINERS, MAX_SECONDS, MIN_SECONDS, TRIAL_CONDITIONS, _experience, _simulate, _widen,
                         trial_conditions)

__all__ = ["demonstrate_again", "AGAIN_STREAM", "MAX_REDO_ROUNDS"]

#: a constant of the redo's seed stream, so it never coincides with the lab's own draws
AGAIN_STREAM = 0xA6A1
MAX_REDO_ROUNDS = 20
_DESIGN = ("trial_id", "subject", "session", "cup", "container", "material", "r_bottom_mm", "r_top_mm", "height_mm",
           "mass_g", "capacity_ml", "v_init_ml", "v_target_ml", "lever_m")


def _design(dataset: PourDataset) -> pd.DataFrame:
    meta = dataset.meta
    missing = [c for c in _DESIGN if c not in meta.columns]
    if missing or dataset.lab != "v2":
        raise ValueError(f"demonstrating again needs a draw of the v2 lab with its ground truth; {dataset.source} "
                         + (f"lacks {', '.join(missing)}" if missing else f"is lab {dataset.lab!r}"))
    design = meta[list(_DESIGN)].reset_index(drop=True).copy()
    ctns = {k.name: k for k in CONTAINERS}
    design["ctn_diameter_mm"] = [ctns[k].diameter_mm for k in design["container"]]
    design["ctn_height_mm"] = [ctns[k].height_mm for k in design["container"]]
    return design


def demonstrate_again(dataset: PourDataset, seed: int = 0) -> tuple[PourDataset, dict]:
    """Every trial of ``dataset`` (a v2 lab draw) demonstrated again (see the module docstring).

    Returns the redone trials as a dataset (same trial ids, same order, their own ground
    truth) and what the redo took: ``redone`` (pours the lab's protocol rejected and
    that were poured again), ``outside_protocol`` (trials kept outside it).
    """
    design = _design(dataset)
    n = len(design)
    experience = _experience(design)
    stream = np.random.SeedSequence([int(dataset.content_hash(), 16), AGAIN_STREAM, int(seed)])
    s_hidden, s_policy, s_raw, s_redo = (int(c.generate_state(1)[0]) for c in stream.spawn(4))
    hidden = dataset.meta.reset_index(drop=True)
    element = [c for c in HIDDEN_FIELDS if c not in TRIAL_CONDITIONS]
    meta = pd.concat([design, hidden[element]], axis=1)
    for name, values in trial_conditions(design, np.random.default_rng(s_hidden)).items():
        meta[name] = values
    redo_rng = np.random.default_rng(s_redo)
    meta["physics_seed"] = redo_rng.integers(2**31, size=n)
    theta, force, n_steps, state = _simulate(meta, s_policy, experience)
    redone = 0
    for _ in range(MAX_REDO_ROUNDS):
        seconds = n_steps * LAB_DT
        bad = np.flatnonzero((seconds < MIN_SECONDS) | (seconds > MAX_SECONDS))
        if bad.size == 0:
            break
        redone += bad.size
        sub = meta.iloc[bad].reset_index(drop=True)
        sub["physics_seed"] = redo_rng.integers(2**31, size=bad.size)
        th2, f2, n2, st2 = _simulate(sub, int(redo_rng.integers(2**31)), experience[bad])
        meta.loc[meta.index[bad], "physics_seed"] = sub["physics_seed"].to_numpy()
        width = max(theta.shape[1], th2.shape[1])
        theta, force = _widen(theta, width), _widen(force, width)
        theta[bad], force[bad], n_steps[bad] = _widen(th2, width), _widen(f2, width), n2
        for attr in ("volume", "in_container", "spilled"):
            getattr(state, attr)[bad] = getattr(st2, attr)
    seconds = n_steps * LAB_DT
    outside = int(((seconds < MIN_SECONDS) | (seconds > MAX_SECONDS)).sum())
    params = PourParams.from_table(meta)
    meta["v_poured_ml"] = state.in_container / 1000.0
    meta["v_spilled_ml"] = state.spilled / 1000.0
    meta["v_final_ml"] = state.volume / 1000.0
    raws = raw_streams(meta, params, theta, force, n_steps, state.volume, s_raw)
    cols = [c for c in dataset.meta.columns if c in meta.columns]
    again = ingest(raws, meta=meta[cols].copy(), source=f"demonstrated again ({dataset.source}, seed {seed})")
    again.lab = dataset.lab
    return again, {"redone": redone, "outside_protocol": outside, "seed": int(seed)}
