"""Lab v1 (frozen, see the package docstring): the synthetic pouring lab of pourbench 0.1.

Trials are designed (cup x container x material combinations, subject, amounts), the
demonstrators and the physics are simulated together at 1 kHz
(:func:`pourbench.sim.simulate_demonstrations`), the lab's raw streams are synthesised
(force/torque with sensor noise at 1 kHz, tracker at 60 Hz with its noise) and then
ingested exactly as recorded data would be (:mod:`pourbench.data._ingest`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ... import _libm as libm
from ..._utils import child_seeds
from ._demonstrator import LAB_DT, SUBJECTS, PolicyParams, simulate_demonstrations
from ._geometry import cup_table
from ._physics import G_SI, PourParams
from ...data import LEVEL_SAMPLES, PourDataset, RawTrial, ingest, roll_for_tilt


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

FT_NOISE_N = 0.004  # N per axis per 1 kHz sample
TORQUE_NOISE_NM = 0.0004
TRACKER_ANGLE_NOISE = 0.01  # deg (the tracker's resolution)
TRACKER_POS_NOISE = 0.2  # mm


def design_trials(n_trials: int, seed) -> pd.DataFrame:
    """Which cup, container, material, subject and amounts each trial uses.

    Every cup x container x material combination appears ``n_trials // 180`` times and
    the remainder is spread at random; amounts are drawn per trial.
    """
    rng = np.random.default_rng(seed)
    combos = [(c, k, m) for c in range(len(CUPS)) for k in range(len(CONTAINERS)) for m in range(3)]
    reps, extra = divmod(n_trials, len(combos))
    chosen = combos * reps + [combos[i] for i in rng.choice(len(combos), extra, replace=extra > len(combos))]
    order = rng.permutation(len(chosen))
    rows = []
    for i, j in enumerate(order):
        c, k, m = chosen[j]
        cup, ctn, mat = CUPS[c], CONTAINERS[k], MATERIAL_NAMES[m]
        full = cup_table(cup.r_bottom_mm, cup.r_top_mm, cup.height_mm).cup.volume / 1000.0
        v_init = rng.uniform(0.45, 0.85) * full
        target = min(rng.uniform(0.35, 0.9) * v_init, 0.9 * ctn.capacity_ml)
        rows.append(dict(
            trial_id=f"T{i:04d}", subject=SUBJECTS[int(rng.integers(len(SUBJECTS)))].name,
            cup=cup.name, container=ctn.name, material=mat,
            v_init_ml=v_init, v_target_ml=target,
            r_bottom_mm=cup.r_bottom_mm, r_top_mm=cup.r_top_mm, height_mm=cup.height_mm,
            mass_g=cup.mass_g, ctn_diameter_mm=ctn.diameter_mm, ctn_height_mm=ctn.height_mm,
            capacity_ml=ctn.capacity_ml, lever_m=rng.uniform(0.05, 0.12),
            physics_seed=int(rng.integers(2**31)),
        ))
    return pd.DataFrame(rows)


def _policies(meta: pd.DataFrame, params: PourParams, seed) -> PolicyParams:
    rng = np.random.default_rng(seed)
    n = len(meta)
    style = {s.name: s for s in SUBJECTS}
    get = lambda attr: np.array([getattr(style[s], attr) for s in meta["subject"]], float)
    jitter = lambda: rng.uniform(0.85, 1.15, n)
    onset = np.empty(n)
    for i, (rb, rt, h, v) in enumerate(zip(meta.r_bottom_mm, meta.r_top_mm, meta.height_mm, meta.v_init_ml)):
        onset[i] = cup_table(rb, rt, h).critical_angle(v * 1000.0)
    onset = onset + params.stability_deg
    amount = meta["v_target_ml"].to_numpy()
    flow = get("preferred_flow") * jitter() * libm.power(meta["ctn_diameter_mm"].to_numpy() / 90.0, 0.7) \
        * libm.power(amount / 150.0, 0.3)
    return PolicyParams(
        approach_speed=get("approach_speed") * jitter(),
        approach_angle=onset * rng.uniform(0.97, 1.03, n) - get("margin") * jitter(),
        seek_speed=get("seek_speed") * jitter(),
        target_flow=flow * 1000.0,
        gain=get("gain") * jitter() / 1000.0,
        delay_steps=np.round(get("delay") * jitter() / LAB_DT).astype(np.int64),
        lead=get("lead") * jitter(),
        return_speed=get("return_speed") * jitter(),
        motor_tau=get("motor_tau") * jitter(),
        rest=get("rest") * jitter(),
        target_mm3=amount * 1000.0,
        perception_bias=rng.normal(1.0, 0.04, n),
        tremor_seed=int(rng.integers(2**31)),
    )


def _level_block(mass_kg, rng, torque_arm_m):
    """500 samples of the sensor holding a still, level cup of ``mass_kg``."""
    f = np.zeros((LEVEL_SAMPLES, 6))
    f[:, 2] = mass_kg * G_SI
    f[:, 4] = -mass_kg * G_SI * torque_arm_m
    f[:, :3] += rng.normal(0, FT_NOISE_N, (LEVEL_SAMPLES, 3))
    f[:, 3:] += rng.normal(0, TORQUE_NOISE_NM, (LEVEL_SAMPLES, 3))
    return f


def _raw_streams(meta, params, theta_1k, force_1k, n_steps, final_volume, seed) -> list[RawTrial]:
    raws = []
    for i, ss in enumerate(child_seeds(seed, len(meta))):
        rng = np.random.default_rng(ss)
        row = meta.iloc[i]
        n = int(n_steps[i])
        arm = row.r_top_mm / 1000.0
        cup_kg = row.mass_g / 1000.0
        ft = np.zeros((n, 6))
        ft[:, :3] = force_1k[i, :n] + rng.normal(0, FT_NOISE_N, (n, 3))
        # torque about the sensor from the content's weight acting at the cup's side
        ft[:, 4] = -force_1k[i, :n, 2] * arm + force_1k[i, :n, 0] * (row.height_mm / 2000.0)
        ft[:, 3:] += rng.normal(0, TORQUE_NOISE_NM, (n, 3))
        full_kg = cup_kg + params.rho[i] * row.v_init_ml / 1000.0
        final_kg = cup_kg + params.rho[i] * final_volume[i] / 1e6
        # tracker at 60 Hz on the pour's clock
        m = int(np.floor((n - 1) * LAB_DT * 60.0)) + 1
        t = np.arange(m) / 60.0
        theta = np.interp(t, np.arange(n) * LAB_DT, theta_1k[i, :n])
        pitch = rng.normal(0, 1.0) + 0.8 * libm.sin(2 * np.pi * t / rng.uniform(3, 6))
        yaw = rng.uniform(-20, 20) + rng.normal(0, 0.3) * t
        roll = roll_for_tilt(theta, pitch)
        lever_mm = params.lever_m[i] * 1000.0
        pos = np.stack([lever_mm * libm.cos(np.radians(theta)), np.zeros(m),
                        -lever_mm * libm.sin(np.radians(theta))], axis=1) + rng.normal(0, TRACKER_POS_NOISE, (m, 3))
        ang = np.stack([yaw, pitch, roll], axis=1) + rng.normal(0, TRACKER_ANGLE_NOISE, (m, 3))
        info = {k: row[k] for k in ("subject", "cup", "container", "material")}
        info.update(d_cup=2 * row.r_top_mm, h_cup=row.height_mm, d_ctn=row.ctn_diameter_mm,
                    h_ctn=row.ctn_height_mm, rho=params.rho[i])
        info.update({k: row[k] for k in meta.columns if k not in info and k != "trial_id"})
        raws.append(RawTrial(
            trial_id=row.trial_id,
            ft={"empty": _level_block(cup_kg, rng, arm), "initial": _level_block(full_kg, rng, arm),
                "pour": ft, "final": _level_block(final_kg, rng, arm)},
            tracker_t=t, tracker=np.concatenate([pos, ang], axis=1), info=info))
    return raws


MIN_SECONDS, MAX_SECONDS = 3.0, 12.0


def _simulate(meta, seed):
    params = PourParams.from_table(meta)
    return simulate_demonstrations(params, _policies(meta, params, seed))


def _widen(arr, width):
    if arr.shape[1] >= width:
        return arr
    pad = np.zeros((arr.shape[0], width - arr.shape[1]) + arr.shape[2:], arr.dtype)
    return np.concatenate([arr, pad], axis=1)


def simulate_lab(n_trials: int = 1138, seed: int = 0, keep_raw: bool = False):
    """Run the synthetic lab.

    Returns
    -------
    dataset : PourDataset
    raws : list of RawTrial or None
        The raw streams the dataset was ingested from (when ``keep_raw``).
    """
    s_design, s_policy, s_raw, s_redraw = child_seeds(seed, 4)
    meta = design_trials(n_trials, s_design)
    theta, force, n_steps, state = _simulate(meta, s_policy)
    # a few draws of amount and style give a trial outside the lab's 3-12 s protocol;
    # like a lab would, redo those trials (with fresh amounts) until every one fits
    redraw_rng = np.random.default_rng(s_redraw)
    for _ in range(20):
        seconds = n_steps * LAB_DT
        bad = np.flatnonzero((seconds < MIN_SECONDS) | (seconds > MAX_SECONDS))
        if bad.size == 0:
            break
        sub = meta.iloc[bad].copy()
        full = np.array([cup_table(r.r_bottom_mm, r.r_top_mm, r.height_mm).cup.volume / 1000.0
                         for r in sub.itertuples()])
        sub["v_init_ml"] = redraw_rng.uniform(0.45, 0.85, bad.size) * full
        sub["v_target_ml"] = np.minimum(redraw_rng.uniform(0.35, 0.9, bad.size) * sub["v_init_ml"],
                                        0.9 * sub["capacity_ml"])
        sub["physics_seed"] = redraw_rng.integers(2**31, size=bad.size)
        meta.iloc[bad] = sub
        th2, f2, n2, st2 = _simulate(sub.reset_index(drop=True), int(redraw_rng.integers(2**31)))
        width = max(theta.shape[1], th2.shape[1])
        theta = _widen(theta, width)
        force = _widen(force, width)
        theta[bad], force[bad], n_steps[bad] = _widen(th2, width), _widen(f2, width), n2
        for attr in ("volume", "in_container", "spilled"):
            getattr(state, attr)[bad] = getattr(st2, attr)
    params = PourParams.from_table(meta)
    meta["v_poured_ml"] = state.in_container / 1000.0
    meta["v_spilled_ml"] = state.spilled / 1000.0
    meta["v_final_ml"] = state.volume / 1000.0
    raws = _raw_streams(meta, params, theta, force, n_steps, state.volume, s_raw)
    cols = ["trial_id", "subject", "cup", "container", "material", "v_init_ml", "v_target_ml",
            "v_poured_ml", "v_spilled_ml", "r_bottom_mm", "r_top_mm", "height_mm", "mass_g",
            "capacity_ml", "lever_m", "physics_seed", "v_final_ml"]
    ds = ingest(raws, meta=meta[cols].copy(), source=f"synthetic(seed={seed}, n={n_trials})")
    return ds, (raws if keep_raw else None)


def synthetic_dataset(seed: int = 0, n_trials: int = 1138) -> PourDataset:
    """The default dataset: 1,138 trials, 3 subjects, 6 cups, 10 containers, 3 materials."""
    return simulate_lab(n_trials, seed)[0]
