"""The synthetic lab's instruments: what the force/torque sensor (1 kHz) and the tracker
(60 Hz) record of a simulated pour, each with its noise, as a real lab's raw streams
(:class:`~pourbench.data.RawTrial`) that :func:`~pourbench.data.ingest` reads.

The sensor holds the cup still and level before and after the pour (the empty, initial
and final blocks of ``LEVEL_SAMPLES``) and records the pour between; the content's
weight acts at the cup's side, so the torque carries it too.  The tracker follows the
cup's lever, its orientation a tilt with the hand's own pitch and yaw.
"""

from __future__ import annotations

import numpy as np

from .. import _libm as libm
from .._utils import child_seeds
from ..data import LEVEL_SAMPLES, RawTrial, roll_for_tilt
from ..sim import MATERIALS
from ..units import FT_NOISE_N, G_SI, LAB_DT, TRACKER_HZ

TORQUE_NOISE_NM = 0.0004
TRACKER_ANGLE_NOISE = 0.01  # deg (the tracker's resolution)
TRACKER_POS_NOISE = 0.2  # mm


def level_block(mass_kg, rng, torque_arm_m):
    """500 samples of the sensor holding a still, level cup of ``mass_kg``."""
    f = np.zeros((LEVEL_SAMPLES, 6))
    f[:, 2] = mass_kg * G_SI
    f[:, 4] = -mass_kg * G_SI * torque_arm_m
    f[:, :3] += rng.normal(0, FT_NOISE_N, (LEVEL_SAMPLES, 3))
    f[:, 3:] += rng.normal(0, TORQUE_NOISE_NM, (LEVEL_SAMPLES, 3))
    return f


def raw_streams(meta, params, theta_1k, force_1k, n_steps, final_volume, seed) -> list[RawTrial]:
    """What the lab's instruments record of each simulated pour of ``meta`` (the 1 kHz
    ``theta_1k`` and ``force_1k``, ``n_steps`` long; ``final_volume`` in mm^3): the
    force/torque sensor's four blocks and the tracker at 60 Hz, each with its noise."""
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
        m = int(np.floor((n - 1) * LAB_DT * TRACKER_HZ)) + 1
        t = np.arange(m) / TRACKER_HZ
        theta = np.interp(t, np.arange(n) * LAB_DT, theta_1k[i, :n])
        pitch = rng.normal(0, 1.0) + 0.8 * libm.sin(2 * np.pi * t / rng.uniform(3, 6))
        yaw = rng.uniform(-20, 20) + rng.normal(0, 0.3) * t
        roll = roll_for_tilt(theta, pitch)
        lever_mm = params.lever_m[i] * 1000.0
        pos = np.stack([lever_mm * libm.cos(np.radians(theta)), np.zeros(m),
                        -lever_mm * libm.sin(np.radians(theta))], axis=1) + rng.normal(0, TRACKER_POS_NOISE, (m, 3))
        ang = np.stack([yaw, pitch, roll], axis=1) + rng.normal(0, TRACKER_ANGLE_NOISE, (m, 3))
        info = {k: row[k] for k in ("subject", "cup", "container", "material")}
        # the lab's protocol sheet: the material's nominal density, not this batch's
        info.update(d_cup=2 * row.r_top_mm, h_cup=row.height_mm, d_ctn=row.ctn_diameter_mm,
                    h_ctn=row.ctn_height_mm, rho=MATERIALS[row.material].rho)
        info.update({k: row[k] for k in meta.columns if k not in info and k != "trial_id"})
        raws.append(RawTrial(
            trial_id=row.trial_id,
            ft={"empty": level_block(cup_kg, rng, arm), "initial": level_block(full_kg, rng, arm),
                "pour": ft, "final": level_block(final_kg, rng, arm)},
            tracker_t=t, tracker=np.concatenate([pos, ang], axis=1), info=info))
    return raws
