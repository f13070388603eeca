"""Batched ground-truth physics of pouring: outflow, container, and the sensed force.

Free functions over a :class:`PourState`; both the synthetic lab (which drives it with
the demonstrators at 1 kHz) and :class:`~pourbench.sim.PhysicsEnv` (which drives it with
a generated rotation) use exactly this code.
Units: mm, mm^3, s, degrees; forces in newtons inside, lbf at the sensor's output.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ... import _libm as libm
from ._geometry import G_MM, StackedTables, cup_table, weir_flow
from ._materials import MATERIALS

N_PER_LBF = 4.4482216152605
G_SI = G_MM / 1000.0
MAX_CHUNKS = 256


@dataclass
class PourParams:
    """Static physical description of a batch of pours (arrays of shape (n,))."""

    tables: StackedTables
    cup_index: np.ndarray
    rim_radius_mm: np.ndarray
    cup_mass_g: np.ndarray
    rho: np.ndarray
    discharge_coeff: np.ndarray
    repose_deg: np.ndarray
    stability_deg: np.ndarray
    chunked: np.ndarray
    chunk_sizes_mm3: np.ndarray  # (n, MAX_CHUNKS)
    capacity_mm3: np.ndarray
    lever_m: np.ndarray
    v_init_mm3: np.ndarray

    @property
    def n(self) -> int:
        return self.cup_index.size

    @classmethod
    def from_table(cls, meta) -> PourParams:
        """Build from a metadata table with the synthetic lab's ground-truth columns."""
        required = ["r_bottom_mm", "r_top_mm", "height_mm", "mass_g", "material",
                    "capacity_ml", "v_init_ml", "lever_m", "physics_seed"]
        missing = [c for c in required if c not in meta.columns]
        if missing:
            raise ValueError(
                "the physics environment needs the synthetic lab's ground truth; "
                f"metadata lacks the field(s) {missing}")
        geoms = list(zip(meta["r_bottom_mm"].astype(float), meta["r_top_mm"].astype(float),
                         meta["height_mm"].astype(float)))
        uniq = sorted(set(geoms))
        index = {g: i for i, g in enumerate(uniq)}
        tables = StackedTables([cup_table(*g) for g in uniq])
        mats = [MATERIALS[m] for m in meta["material"]]
        n = len(meta)
        chunks = np.full((n, MAX_CHUNKS), np.inf)
        for i, (mat, seed) in enumerate(zip(mats, meta["physics_seed"])):
            if mat.chunk_ml is not None:
                rng = np.random.default_rng(int(seed))
                chunks[i] = rng.uniform(*mat.chunk_ml, MAX_CHUNKS) * 1000.0
        return cls(
            tables=tables,
            cup_index=np.array([index[g] for g in geoms], dtype=np.intp),
            rim_radius_mm=meta["r_top_mm"].to_numpy(float),
            cup_mass_g=meta["mass_g"].to_numpy(float),
            rho=np.array([m.rho for m in mats]),
            discharge_coeff=np.array([m.discharge_coeff for m in mats]),
            repose_deg=np.array([m.repose_deg for m in mats]),
            stability_deg=np.array([m.stability_deg for m in mats]),
            chunked=np.array([m.chunk_ml is not None for m in mats]),
            chunk_sizes_mm3=chunks,
            capacity_mm3=meta["capacity_ml"].to_numpy(float) * 1000.0,
            lever_m=meta["lever_m"].to_numpy(float),
            v_init_mm3=meta["v_init_ml"].to_numpy(float) * 1000.0,
        )


@dataclass
class PourState:
    """Dynamic state of a batch of pours."""

    theta: np.ndarray  # deg
    omega: np.ndarray  # deg/s
    alpha: np.ndarray  # deg/s^2
    volume: np.ndarray  # mm^3 still in the cup (chunks waiting at the lip included)
    pending: np.ndarray  # mm^3 that has flowed to the lip but not yet left as a chunk
    flowing: np.ndarray  # granular media: avalanche in progress
    chunk_count: np.ndarray
    outflow: np.ndarray  # mm^3/s that left the cup during the last step
    in_container: np.ndarray = field(default=None)
    spilled: np.ndarray = field(default=None)

    @classmethod
    def initial(cls, params: PourParams, theta0) -> PourState:
        n = params.n
        z = np.zeros(n)
        return cls(theta=np.broadcast_to(np.asarray(theta0, float), (n,)).copy(), omega=z.copy(),
                   alpha=z.copy(), volume=params.v_init_mm3.copy(), pending=z.copy(),
                   flowing=np.zeros(n, bool), chunk_count=np.zeros(n, np.intp),
                   outflow=z.copy(), in_container=z.copy(), spilled=z.copy())


def _excess(params: PourParams, free_volume, theta_eff):
    v_max, area = params.tables.lookup(params.cup_index, theta_eff)
    return free_volume - v_max, area


def advance(params: PourParams, state: PourState, theta_new, dt: float) -> None:
    """Move every cup to ``theta_new`` over ``dt`` seconds and let material flow.

    Updates ``state`` in place (it is the simulator's own state, never a caller's data).
    """
    theta_new = np.asarray(theta_new, dtype=float)
    omega = (theta_new - state.theta) / dt
    state.alpha = (omega - state.omega) / dt
    state.omega = omega
    state.theta = theta_new.copy()

    free = state.volume - state.pending
    # granular media hold until the surface reaches the angle of maximal stability and
    # then flow down to the angle of repose (hysteresis); a liquid has both at zero
    ex_start, _ = _excess(params, free, theta_new - params.stability_deg)
    state.flowing |= ex_start > 0
    ex_run, area = _excess(params, free, theta_new - params.repose_deg)
    state.flowing &= ex_run > 0
    excess = np.where(state.flowing, np.maximum(ex_run, 0.0), 0.0)
    head = excess / area
    q = weir_flow(head, params.rim_radius_mm, theta_new - params.repose_deg, params.discharge_coeff)
    out = np.minimum(q * dt, excess)

    # chunky material: flow collects at the lip and leaves as whole pieces
    leave = np.where(params.chunked, 0.0, out)
    state.pending = state.pending + np.where(params.chunked, out, 0.0)
    if params.chunked.any():
        idx = np.minimum(state.chunk_count, MAX_CHUNKS - 1)
        size = params.chunk_sizes_mm3[np.arange(params.n), idx]
        release = params.chunked & (state.pending >= size)
        leave = leave + np.where(release, size, 0.0)
        state.pending = state.pending - np.where(release, size, 0.0)
        state.chunk_count = state.chunk_count + release
    state.volume = state.volume - leave
    state.outflow = leave / dt

    room = np.maximum(params.capacity_mm3 - state.in_container, 0.0)
    kept = np.minimum(leave, room)
    state.in_container = state.in_container + kept
    state.spilled = state.spilled + (leave - kept)


def sensor_force(params: PourParams, state: PourState, omega=None, alpha=None) -> np.ndarray:
    """Force (N) that the wrist sensor applies to the cup, in the sensor frame.

    ``F = m (a_com - g) + F_jet``: the mass of cup and content, the acceleration of the
    centre of mass swinging about the wrist at ``lever_m``, and the reaction of the
    outflowing jet.  Returns shape (n, 3); the sensor's x axis points to the lip.
    ``omega``/``alpha`` (deg/s, deg/s^2) override the state's own rates, for callers that
    know the motion only at a coarser clock than the physics step.
    """
    th = np.radians(state.theta)
    w = np.radians(state.omega if omega is None else omega)
    a = np.radians(state.alpha if alpha is None else alpha)
    mass = (params.cup_mass_g + params.rho * state.volume / 1000.0) / 1000.0  # kg
    L = params.lever_m
    # centre of mass at L (cos th, -sin th) in the vertical pouring plane (x out, z up)
    ax = L * (-a * libm.sin(th) - w * w * libm.cos(th))
    az = L * (-a * libm.cos(th) + w * w * libm.sin(th))
    fx_w = mass * ax
    fz_w = mass * (az + G_SI)
    # jet: mass flow leaves over the lip with speed ~ sqrt(2 g h); its reaction pushes
    # the cup back, so the sensor must push along the lip direction (cos th, -sin th)
    mdot = params.rho * state.outflow / 1e6  # kg/s
    lip_speed = 0.3  # m/s, typical for heads of a few mm
    fx_w = fx_w + mdot * lip_speed * libm.cos(th)
    fz_w = fz_w - mdot * lip_speed * libm.sin(th)
    # rotate into the sensor frame (tilted by th about the y axis)
    fx = libm.cos(th) * fx_w - libm.sin(th) * fz_w
    fz = libm.sin(th) * fx_w + libm.cos(th) * fz_w
    return np.stack([fx, np.zeros_like(fx), fz], axis=-1)


def static_weight_lbf(mass_g) -> np.ndarray:
    return np.asarray(mass_g, float) / 1000.0 * G_SI / N_PER_LBF
