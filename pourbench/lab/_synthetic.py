"""The synthetic pouring lab (v2): the default dataset, generated from raw sensor streams.

The lab is designed like a real one (:func:`design_trials`): uneven numbers of trials per
cup x container x material combination, some combinations never recorded, three subjects
who did different numbers of trials over several sessions, one batch of each granular
material per session.  Each trial has hidden conditions that only the force reveals
(:func:`hidden_conditions`): the cup's lip, the batch's friction and packing, the
container's catch, a dry or wetted lip, the ice's piece sizes, where the stream is aimed.
The demonstrators (:mod:`pourbench.sim._demonstrator`) and the physics are simulated
together at 1 kHz, the lab's raw streams are synthesised (:mod:`._sensors`: force/torque
with sensor noise at 1 kHz, tracker at 60 Hz with its noise) and then ingested exactly as
recorded data would be (:mod:`pourbench.data._ingest`).  The model and the sources of its ranges are in
``docs/design.md``.  ``lab="v1"`` runs the frozen first lab (:mod:`._lab_v1`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import _libm as libm
from .._utils import child_seeds
from ..data import DEFAULT_FOLDS, PourDataset, RawTrial, ingest
from ..sim import HIDDEN_FIELDS, MATERIALS, PourParams, cup_table
from ..units import G_MM, LAB_DT
from ._demonstrator import SUBJECTS, PolicyParams, simulate_demonstrations
from ._sensors import raw_streams

LAB_VERSIONS = ("v1", "v2")
LAB_VERSION = "v2"


@dataclass(frozen=True)
class Cup:
    name: str
    r_bottom_mm: float
    r_top_mm: float
    height_mm: float
    mass_g: float


@dataclass(frozen=True)
class Container:
    name: str
    diameter_mm: float
    height_mm: float

    @property
    def capacity_ml(self) -> float:
        return float(np.pi * (self.diameter_mm / 2) ** 2 * self.height_mm / 1000.0)


CUPS = (
    Cup("cup1", 30, 36, 95, 110), Cup("cup2", 28, 40, 110, 150), Cup("cup3", 35, 35, 80, 90),
    Cup("cup4", 25, 33, 120, 200), Cup("cup5", 38, 45, 90, 240), Cup("cup6", 22, 30, 85, 85),
)
CONTAINERS = (
    Container("ctn1", 70, 60), Container("ctn2", 80, 90), Container("ctn3", 90, 70),
    Container("ctn4", 100, 110), Container("ctn5", 110, 80), Container("ctn6", 120, 100),
    Container("ctn7", 130, 60), Container("ctn8", 150, 90), Container("ctn9", 95, 140),
    Container("ctn10", 140, 120),
)
MATERIAL_NAMES = ("water", "beans", "ice")

N_SESSIONS = 6
SUBJECT_SHARE = (0.42, 0.33, 0.25)
ABSENT_COMBINATIONS = 0.12  # share of cup x container x material never recorded
COMBINATION_SPREAD = 0.8  # log-sd of how often a recorded combination was used
# the paper's three-way test set has about 8 trials; the default fold's combination gets that many
DEFAULT_THREE_WAY = DEFAULT_FOLDS["cup+container+material"]
DEFAULT_THREE_WAY_TRIALS = 8
STYLE_SPREAD = 0.25  # log-sd of a trial's style around its subject's
FLOW_SPREAD = 0.4  # log-sd of the flow a subject goes for in a trial
MIN_SECONDS, MAX_SECONDS = 3.0, 12.0
_REDO_CANDIDATES = 4


def _combination_counts(n_trials: int, rng) -> dict:
    combos = [(c.name, k.name, m) for c in CUPS for k in CONTAINERS for m in MATERIAL_NAMES]
    weight = rng.lognormal(0.0, COMBINATION_SPREAD, len(combos))
    weight[rng.random(len(combos)) < ABSENT_COMBINATIONS] = 0.0
    fixed = combos.index(DEFAULT_THREE_WAY)
    weight[fixed] = 0.0
    share = weight / weight.sum() * (n_trials - DEFAULT_THREE_WAY_TRIALS)
    counts = np.floor(share).astype(int)
    # largest remainders get the trials that rounding down left over
    left = n_trials - DEFAULT_THREE_WAY_TRIALS - counts.sum()
    counts[np.argsort(-(share - counts), kind="stable")[:left]] += 1
    counts[fixed] = DEFAULT_THREE_WAY_TRIALS
    return dict(zip(combos, counts))


def _amounts(full_ml, capacity_ml, rng):
    """Initial fill and target of each trial: what the protocol asks the subject to pour."""
    n = np.size(full_ml)
    v_init = rng.uniform(0.4, 0.88, n) * full_ml
    # sometimes the protocol asks for about as much as the container takes
    room = capacity_ml * np.where(rng.random(n) < 0.3, rng.uniform(0.92, 1.0, n), rng.uniform(0.5, 0.92, n))
    target = np.minimum(rng.uniform(0.3, 0.9, n) * v_init, room)
    return v_init, target


def design_trials(n_trials: int, seed) -> pd.DataFrame:
    """Which cup, container, material, subject, session and amounts each trial uses.

    Combinations are used unevenly (log-normal weights), about 12 % never; subjects did
    42/33/25 % of the trials over :data:`N_SESSIONS` sessions; rows are in recording
    order (by subject and session).
    """
    rng = np.random.default_rng(seed)
    counts = _combination_counts(n_trials, rng)
    chosen = [combo for combo, k in counts.items() for _ in range(k)]
    chosen = [chosen[i] for i in rng.permutation(len(chosen))]
    subject = rng.choice(len(SUBJECTS), len(chosen), p=SUBJECT_SHARE)
    session = rng.integers(N_SESSIONS, size=len(chosen))
    order = np.lexsort((session, subject))
    cups = {c.name: c for c in CUPS}
    ctns = {k.name: k for k in CONTAINERS}
    rows = []
    for i, j in enumerate(order):
        c, k, m = chosen[j]
        cup, ctn = cups[c], ctns[k]
        rows.append(dict(
            trial_id=f"T{i:04d}", subject=SUBJECTS[subject[j]].name, session=int(session[j]),
            cup=c, container=k, material=m,
            r_bottom_mm=cup.r_bottom_mm, r_top_mm=cup.r_top_mm, height_mm=cup.height_mm,
            mass_g=cup.mass_g, ctn_diameter_mm=ctn.diameter_mm, ctn_height_mm=ctn.height_mm,
            capacity_ml=ctn.capacity_ml))
    meta = pd.DataFrame(rows)
    full = np.array([cup_table(r.r_bottom_mm, r.r_top_mm, r.height_mm).cup.volume / 1000.0
                     for r in meta.itertuples()])
    meta["v_init_ml"], meta["v_target_ml"] = _amounts(full, meta["capacity_ml"].to_numpy(), rng)
    meta["lever_m"] = rng.uniform(0.05, 0.12, len(meta))
    meta["physics_seed"] = rng.integers(2**31, size=len(meta))
    return meta


def hidden_conditions(meta: pd.DataFrame, seed) -> pd.DataFrame:
    """The ground truth that ``z`` does not carry, one column per factor (see HIDDEN_FIELDS).

    Element factors are drawn once per cup, container or material batch (session); trial
    factors once per trial.  Ranges and their sources: ``docs/design.md``.
    """
    rng = np.random.default_rng(seed)
    lip = {c.name: rng.uniform(0.85, 1.25) for c in CUPS}  # sharp glass rim .. rolled rim
    catch = {k.name: rng.uniform(0.75, 1.0) for k in CONTAINERS}  # flared .. inturned opening
    batch = {}
    for m in MATERIAL_NAMES:
        mat = MATERIALS[m]
        for s in range(N_SESSIONS):
            repose = mat.repose_deg + rng.uniform(-1, 1) * mat.repose_spread_deg
            lo = rng.uniform(6.0, 10.0) if mat.chunk_ml else np.inf
            batch[m, s] = dict(
                rho_true=mat.rho * (1 + rng.uniform(-1, 1) * mat.rho_spread),
                cd=mat.discharge_coeff * (1 + rng.uniform(-1, 1) * mat.discharge_spread),
                repose_deg=repose,
                stability_deg=repose + rng.uniform(4.0, 7.0) if mat.granular else 0.0,
                chunk_ml_min=lo, chunk_ml_max=lo * rng.uniform(1.4, 1.9))
    b = [batch[m, s] for m, s in zip(meta["material"], meta["session"])]
    out = pd.DataFrame({k: [row[k] for row in b] for k in ("rho_true", "repose_deg", "stability_deg",
                                                         "chunk_ml_min", "chunk_ml_max")})
    out["discharge_coeff"] = [row["cd"] * lip[c] for row, c in zip(b, meta["cup"])]
    out["catch_radius_mm"] = [catch[k] * d / 2 for k, d in zip(meta["container"], meta["ctn_diameter_mm"])]
    for name, values in trial_conditions(meta, rng).items():
        out[name] = values
    return out[list(HIDDEN_FIELDS)]


#: the hidden conditions drawn afresh for every trial (the others belong to an element or a batch)
TRIAL_CONDITIONS = ("wet_head_mm", "drop_mm", "aim_mm")


def trial_conditions(meta: pd.DataFrame, rng) -> dict:
    """The hidden conditions of :data:`TRIAL_CONDITIONS`: a dry or wetted lip, the height
    the stream drops, where it is aimed."""
    n = len(meta)
    liquid = (meta["material"] == "water").to_numpy()
    # a dry lip holds a meniscus up to about water's capillary length (2.7 mm)
    dry = liquid & (rng.random(n) < 0.6)
    out = {"wet_head_mm": np.where(dry, rng.uniform(0.5, 2.5, n), 0.0), "drop_mm": rng.uniform(20.0, 80.0, n)}
    # the subject holds the lip back by the throw they expect (from the heads they are used
    # to), give or take a few millimetres
    expected_head = rng.uniform(2.0, 8.0, n)
    throw = np.sqrt(2 * G_MM * expected_head) * np.sqrt(2 * out["drop_mm"] / G_MM)
    out["aim_mm"] = -throw * rng.uniform(0.8, 1.2, n) + rng.normal(0.0, 10.0, n)
    return out


def _lognormal(rng, n, sd=STYLE_SPREAD):
    return rng.lognormal(0.0, sd, n)


def _experience(meta: pd.DataFrame) -> np.ndarray:
    """How many trials with the same cup and material the subject had done before."""
    return meta.groupby(["subject", "cup", "material"]).cumcount().to_numpy()


def _policies(meta: pd.DataFrame, seed, experience: np.ndarray | None = None) -> PolicyParams:
    """Each trial's style and plan; ``experience``: how many trials like it the subject had
    done before (default: counted in ``meta``, rows in recording order)."""
    rng = np.random.default_rng(seed)
    n = len(meta)
    style = {s.name: s for s in SUBJECTS}
    get = lambda attr: np.array([getattr(style[s], attr) for s in meta["subject"]], float)
    nominal = [MATERIALS[m] for m in meta["material"]]
    # the subject's estimate of where flow starts: from the fill level they see (off by
    # ~15 %), the material's usual start angle, and an error that shrinks with practice
    seen_fill = meta["v_init_ml"].to_numpy() * _lognormal(rng, n, 0.15)
    onset = np.array([cup_table(r.r_bottom_mm, r.r_top_mm, r.height_mm).critical_angle(v * 1000.0)
                      for r, v in zip(meta.itertuples(), seen_fill)])
    onset = onset + np.array([m.stability_deg for m in nominal])
    practice_sd = 3.0 + 6.0 / (1.0 + (_experience(meta) if experience is None else experience) / 3.0)
    onset = onset + rng.normal(0.0, 1.0, n) * practice_sd
    amount = meta["v_target_ml"].to_numpy()
    flow = (get("preferred_flow") * _lognormal(rng, n, FLOW_SPREAD)
            * libm.power(meta["ctn_diameter_mm"].to_numpy() / 90.0, 0.7) * libm.power(amount / 150.0, 0.3))
    pause = rng.random(n) < 0.10
    two_pours = rng.random(n) < 0.06
    return PolicyParams(
        theta_1=np.clip(rng.normal(0.0, 1.2, n), -3.0, 3.0),
        approach_speed=get("approach_speed") * _lognormal(rng, n),
        approach_angle=onset - get("margin") * _lognormal(rng, n),
        seek_speed=get("seek_speed") * _lognormal(rng, n),
        target_flow=flow * 1000.0,
        gain=get("gain") * _lognormal(rng, n) / 1000.0,
        delay_steps=np.round(rng.uniform(0.15, 0.30, n) / LAB_DT).astype(np.int64),
        lead=get("lead") * _lognormal(rng, n),
        return_speed=get("return_speed") * _lognormal(rng, n),
        motor_tau=get("motor_tau") * _lognormal(rng, n),
        rest=get("rest") * _lognormal(rng, n),
        hold=rng.uniform(0.25, 0.5, n),
        target_mm3=amount * 1000.0,
        rho_nominal=np.array([m.rho for m in nominal]),
        haptic_weight=np.clip(get("haptic_weight") + rng.uniform(-0.1, 0.1, n), 0.0, 1.0),
        weber=rng.uniform(0.02, 0.05, n),
        sight_gain=_lognormal(rng, n, 0.3),
        tremor_deg=rng.uniform(0.01, 0.03, n),
        drift_deg_s=rng.uniform(0.5, 2.0, n),
        pause_at=np.where(pause, rng.uniform(0.2, 1.0, n), np.inf),
        pause_s=rng.uniform(0.3, 0.7, n),
        first_stop=np.where(two_pours, rng.uniform(0.5, 0.8, n), 1.0),
        noise_seed=int(rng.integers(2**31)),
    )


def _simulate(meta, seed, experience=None):
    params = PourParams.from_table(meta)
    return simulate_demonstrations(params, _policies(meta, seed, experience), max_seconds=MAX_SECONDS + 0.05)


def _widen(arr, width):
    if arr.shape[1] >= width:
        return arr
    pad = np.zeros((arr.shape[0], width - arr.shape[1]) + arr.shape[2:], arr.dtype)
    return np.concatenate([arr, pad], axis=1)


# ground truth kept in the dataset's metadata: what the physics environment needs to
# replay a trial in its own conditions, and the demonstration's outcome
GROUND_TRUTH_COLUMNS = ("session", "v_init_ml", "v_target_ml", "v_poured_ml", "v_spilled_ml", "v_final_ml",
                        "r_bottom_mm", "r_top_mm", "height_mm", "mass_g", "capacity_ml", "lever_m",
                        "physics_seed") + HIDDEN_FIELDS


def simulate_lab(n_trials: int = 1138, seed: int = 0, keep_raw: bool = False,
                 lab: str = LAB_VERSION) -> tuple[PourDataset, list[RawTrial] | None]:
    """Run the synthetic lab.

    Parameters
    ----------
    n_trials, seed : int
    keep_raw : bool
        Also return the raw streams the dataset was ingested from.
    lab : {"v2", "v1"}
        The lab's version; ``"v1"`` reproduces the first lab bit for bit (for comparison).

    Returns
    -------
    dataset : PourDataset
    raws : list of RawTrial or None
    """
    if lab not in LAB_VERSIONS:
        raise ValueError(f"unknown lab version {lab!r}; choose one of {', '.join(LAB_VERSIONS)}")
    if lab == "v1":
        from ._lab_v1 import simulate_lab as simulate_v1

        ds, raws = simulate_v1(n_trials, seed, keep_raw)
        ds.lab = "v1"
        return ds, raws
    s_design, s_hidden, s_policy, s_raw, s_redraw = child_seeds(seed, 5)
    meta = design_trials(n_trials, s_design)
    meta = pd.concat([meta, hidden_conditions(meta, s_hidden)], axis=1)
    theta, force, n_steps, state = _simulate(meta, s_policy)
    # a few draws of amount and style give a trial outside the lab's 3-12 s protocol;
    # like a lab would, redo those trials (with fresh amounts and style) until every one
    # fits; several candidate redos run in one batch, the first that fits is kept
    redraw_rng = np.random.default_rng(s_redraw)
    for _ in range(20):
        seconds = n_steps * LAB_DT
        bad = np.flatnonzero((seconds < MIN_SECONDS) | (seconds > MAX_SECONDS))
        if bad.size == 0:
            break
        sub = meta.iloc[np.tile(bad, _REDO_CANDIDATES)].reset_index(drop=True)
        full = np.array([cup_table(r.r_bottom_mm, r.r_top_mm, r.height_mm).cup.volume / 1000.0
                         for r in sub.itertuples()])
        sub["v_init_ml"], sub["v_target_ml"] = _amounts(full, sub["capacity_ml"].to_numpy(), redraw_rng)
        sub["physics_seed"] = redraw_rng.integers(2**31, size=len(sub))
        th2, f2, n2, st2 = _simulate(sub, int(redraw_rng.integers(2**31)))
        fits = ((n2 * LAB_DT >= MIN_SECONDS) & (n2 * LAB_DT <= MAX_SECONDS)).reshape(_REDO_CANDIDATES, bad.size)
        found = fits.any(axis=0)
        pick = np.argmax(fits, axis=0) * bad.size + np.arange(bad.size)
        # trials with no fitting candidate take their first one and are tried again
        pick = np.where(found, pick, np.arange(bad.size))
        for col in ("v_init_ml", "v_target_ml", "physics_seed"):
            meta.loc[meta.index[bad], col] = sub[col].to_numpy()[pick]
        width = max(theta.shape[1], th2.shape[1])
        theta = _widen(theta, width)
        force = _widen(force, width)
        theta[bad], force[bad], n_steps[bad] = _widen(th2, width)[pick], _widen(f2, width)[pick], n2[pick]
        for attr in ("volume", "in_container", "spilled"):
            getattr(state, attr)[bad] = getattr(st2, attr)[pick]
    params = PourParams.from_table(meta)
    meta["v_poured_ml"] = state.in_container / 1000.0
    meta["v_spilled_ml"] = state.spilled / 1000.0
    meta["v_final_ml"] = state.volume / 1000.0
    raws = raw_streams(meta, params, theta, force, n_steps, state.volume, s_raw)
    cols = ["trial_id", "subject", "cup", "container", "material", *GROUND_TRUTH_COLUMNS]
    ds = ingest(raws, meta=meta[cols].copy(), source=f"synthetic(lab={lab}, seed={seed}, n={n_trials})")
    ds.lab = lab
    return ds, (raws if keep_raw else None)


def lab_fingerprint(seed: int = 0, n_trials: int = 1138, lab: str = LAB_VERSION) -> str:
    """A digest of everything :func:`synthetic_dataset` depends on: its arguments and the
    source of the lab (``pourbench/lab``, ``pourbench/data``, ``pourbench/sim``, the units).
    Equal fingerprints mean an equal dataset, so a saved copy can stand in for
    regenerating it (~25 s)."""
    h = hashlib.sha256(f"{seed}|{n_trials}|{lab}".encode())
    root = Path(__file__).parents[1]
    h.update((root / "units.py").read_bytes())
    for package in (root / "lab", root / "data", root / "sim"):
        for src in sorted(package.rglob("*.py")):
            h.update(src.relative_to(package.parent).as_posix().encode())
            h.update(src.read_bytes())
    return h.hexdigest()[:16]


def synthetic_dataset(seed: int = 0, n_trials: int = 1138, lab: str = LAB_VERSION) -> PourDataset:
    """The default dataset: 1,138 trials, 3 subjects, 6 cups, 10 containers, 3 materials."""
    return simulate_lab(n_trials, seed, lab=lab)[0]
