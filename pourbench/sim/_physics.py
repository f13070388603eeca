"""Batched ground-truth physics of pouring: outflow, container, and the sensed force.

Free functions over a :class:`PourState`; both the synthetic lab (which drives it with
the demonstrators at 1 kHz) and :class:`~pourbench.sim.PhysicsEnv` (which drives it with
a generated rotation) use exactly this code, with each trial's hidden conditions
(:data:`HIDDEN_FIELDS`) taken from its ground truth.
Units: mm, mm^3, s, degrees; forces in newtons inside, lbf at the sensor's output.
The model is described in ``docs/design.md`` ("The lab's physics").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _libm as libm
from ..units import G_MM, G_SI, N_PER_LBF
from . import _kernels
from ._geometry import StackedTables, cup_table, opening_flow
from ._materials import MATERIALS

MAX_CHUNKS = 256
CHUNK_SECONDS = (0.05, 0.10)  # a piece of ice takes this long to slide over the lip
STREAM_WIDTH_MM = _kernels.STREAM_WIDTH_MM  # the stream's landing spot is this wide (caught fraction ramps)
_SLIDE_SPEED = _kernels.SLIDE_SPEED  # mm/s, a chunk leaving with no liquid head

REQUIRED_FIELDS = ("r_bottom_mm", "r_top_mm", "height_mm", "mass_g", "material", "capacity_ml",
                   "v_init_ml", "lever_m", "physics_seed")
# ground truth a method never sees; data without it (lab v1, real data) gets the nominal
# material, a wetted lip and a container that catches every drop
HIDDEN_FIELDS = ("rho_true", "discharge_coeff", "repose_deg", "stability_deg", "wet_head_mm",
                 "chunk_ml_min", "chunk_ml_max", "catch_radius_mm", "aim_mm", "drop_mm")


@dataclass
class PourParams:
    """Static physical description of a batch of pours (arrays of shape (n,))."""

    tables: StackedTables
    cup_index: np.ndarray
    rim_radius_mm: np.ndarray
    cup_mass_g: np.ndarray
    rho: np.ndarray  # true (bulk) density relative to water
    discharge_coeff: np.ndarray
    repose_deg: np.ndarray
    stability_deg: np.ndarray
    wet_head_mm: np.ndarray  # head a dry lip's meniscus holds back before the first drop
    chunked: np.ndarray
    chunk_sizes_mm3: np.ndarray  # (n, MAX_CHUNKS)
    chunk_seconds: np.ndarray  # (n, MAX_CHUNKS)
    capacity_mm3: np.ndarray
    catch_radius_mm: np.ndarray  # the container's opening catches a stream within this radius
    aim_mm: np.ndarray  # where the lip is held, relative to the opening's centre, along the pour
    drop_mm: np.ndarray  # height of the lip above the container's rim
    lever_m: np.ndarray
    v_init_mm3: np.ndarray

    @property
    def n(self) -> int:
        return self.cup_index.size

    def kernel_args(self) -> tuple:
        """What the compiled step reads (:mod:`._kernels`): the per-trial values packed in one
        array (rows ``P_*``), the cups' tables and the pieces; built once (the parameters
        of a batch do not change while it runs)."""
        if getattr(self, "_kernel_args", None) is None:
            K = _kernels
            packed = np.empty((K.N_PARAMS, self.n))
            for row, values in ((K.P_CUP, self.cup_index), (K.P_RIM, self.rim_radius_mm), (K.P_RHO, self.rho),
                                (K.P_DISCHARGE, self.discharge_coeff), (K.P_REPOSE, self.repose_deg),
                                (K.P_STABILITY, self.stability_deg), (K.P_WET_HEAD, self.wet_head_mm),
                                (K.P_CHUNKED, self.chunked), (K.P_CAPACITY, self.capacity_mm3),
                                (K.P_CATCH, self.catch_radius_mm), (K.P_AIM, self.aim_mm), (K.P_DROP, self.drop_mm),
                                (K.P_MASS, self.cup_mass_g), (K.P_LEVER, self.lever_m)):
                packed[row] = values
            c = np.ascontiguousarray
            self._kernel_args = (packed, c(self.tables.level, float), c(self.tables.full, float),
                                 c(self.tables.retained_table, float), c(self.chunk_sizes_mm3, float),
                                 c(self.chunk_seconds, float))
        return self._kernel_args

    @property
    def any_chunked(self) -> bool:
        """Whether any trial pours in pieces (the step then runs the pieces' arithmetic on all)."""
        if getattr(self, "_any_chunked", None) is None:
            self._any_chunked = bool(np.any(self.chunked))
        return self._any_chunked

    @classmethod
    def from_table(cls, meta) -> PourParams:
        """Build from a metadata table with the synthetic lab's ground-truth columns."""
        missing = [c for c in REQUIRED_FIELDS if c not in meta.columns]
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

        def column(name, nominal):
            if name in meta.columns:
                return meta[name].to_numpy(float)
            return np.array([nominal(m) for m in mats], float)

        lo = column("chunk_ml_min", lambda m: m.chunk_ml[0] if m.chunk_ml else np.inf)
        hi = column("chunk_ml_max", lambda m: m.chunk_ml[1] if m.chunk_ml else np.inf)
        chunked = np.isfinite(lo)
        sizes = np.full((n, MAX_CHUNKS), np.inf)
        seconds = np.full((n, MAX_CHUNKS), CHUNK_SECONDS[0])
        for i in np.flatnonzero(chunked):
            rng = np.random.default_rng(int(meta["physics_seed"].iloc[i]))
            sizes[i] = rng.uniform(lo[i], hi[i], MAX_CHUNKS) * 1000.0
            seconds[i] = rng.uniform(*CHUNK_SECONDS, MAX_CHUNKS)
        return cls(
            tables=tables,
            cup_index=np.array([index[g] for g in geoms], dtype=np.intp),
            rim_radius_mm=meta["r_top_mm"].to_numpy(float),
            cup_mass_g=meta["mass_g"].to_numpy(float),
            rho=column("rho_true", lambda m: m.rho),
            discharge_coeff=column("discharge_coeff", lambda m: m.discharge_coeff),
            repose_deg=column("repose_deg", lambda m: m.repose_deg),
            stability_deg=column("stability_deg", lambda m: m.stability_deg),
            wet_head_mm=column("wet_head_mm", lambda m: 0.0),
            chunked=chunked,
            chunk_sizes_mm3=sizes,
            chunk_seconds=seconds,
            capacity_mm3=meta["capacity_ml"].to_numpy(float) * 1000.0,
            catch_radius_mm=column("catch_radius_mm", lambda m: np.inf),
            aim_mm=column("aim_mm", lambda m: 0.0),
            drop_mm=column("drop_mm", lambda m: 40.0),
            lever_m=meta["lever_m"].to_numpy(float),
            v_init_mm3=meta["v_init_ml"].to_numpy(float) * 1000.0,
        )


def _state_field(row: int, kind=None, doc: str = ""):
    """A field of :class:`PourState`: a view of its row of ``values`` (flags and the piece
    counter: a converted copy); assigning writes into the row."""
    if kind is None:
        return property(lambda self: self.values[row], lambda self, v: self.values.__setitem__(row, v), doc=doc)
    return property(lambda self: self.values[row].astype(kind), lambda self, v: self.values.__setitem__(row, v),
                    doc=doc)


class PourState:
    """Dynamic state of a batch of pours: one array ``values (N_STATE, n)``, a row per field.

    One array so that the compiled step takes it as one argument (:mod:`._kernels`); the
    fields below are views of its rows (``flowing``, ``wet``, ``chunk_count``: converted
    copies), and assigning a field writes into its row.
    """

    theta = _state_field(_kernels.S_THETA, doc="deg")
    omega = _state_field(_kernels.S_OMEGA, doc="deg/s")
    alpha = _state_field(_kernels.S_ALPHA, doc="deg/s^2")
    volume = _state_field(_kernels.S_VOLUME, doc="mm^3 still in the cup (pieces at or sliding over the lip included)")
    pending = _state_field(_kernels.S_PENDING, doc="mm^3 that has reached the lip but not yet left as a piece")
    transit = _state_field(_kernels.S_TRANSIT, doc="mm^3 of the piece now sliding over the lip")
    transit_rate = _state_field(_kernels.S_TRANSIT_RATE, doc="mm^3/s at which it slides off")
    flowing = _state_field(_kernels.S_FLOWING, bool, doc="granular media: avalanche in progress")
    wet = _state_field(_kernels.S_WET, bool, doc="the lip has been wetted (the first drop has left)")
    chunk_count = _state_field(_kernels.S_CHUNK_COUNT, np.intp, doc="pieces that have left")
    outflow = _state_field(_kernels.S_OUTFLOW, doc="mm^3/s that left the cup during the last step")
    jet_speed = _state_field(_kernels.S_JET_SPEED, doc="mm/s of what left")
    in_container = _state_field(_kernels.S_IN_CONTAINER)
    spilled = _state_field(_kernels.S_SPILLED)

    #: the fields in the order of their rows
    FIELDS = ("theta", "omega", "alpha", "volume", "pending", "transit", "transit_rate", "flowing", "wet",
              "chunk_count", "outflow", "jet_speed", "in_container", "spilled")

    def __init__(self, values: np.ndarray):
        values = np.asarray(values, dtype=float)
        if values.ndim != 2 or values.shape[0] != _kernels.N_STATE:
            raise ValueError(f"PourState values must have shape ({_kernels.N_STATE}, n), got {values.shape}")
        self.values = np.array(values, dtype=float, order="C", copy=True)

    @property
    def n(self) -> int:
        return self.values.shape[1]

    def copy(self) -> PourState:
        return PourState(self.values)

    @classmethod
    def initial(cls, params: PourParams, theta0) -> PourState:
        state = cls(np.zeros((_kernels.N_STATE, params.n)))
        state.theta = np.broadcast_to(np.asarray(theta0, float), (params.n,))
        state.volume = params.v_init_mm3
        state.wet = params.wet_head_mm <= 0
        return state


def _landing_caught(params: PourParams, speed_mm_s, theta_deg):
    """Fraction of what leaves now that lands inside the container's opening.

    The stream leaves horizontally over the lip below 90 deg and along the cup's axis past
    it; it falls ``drop_mm`` to the rim, thrown forward by its horizontal speed, and lands
    ``aim_mm`` plus that throw from the opening's centre.
    """
    th = np.radians(theta_deg)
    horizontal = speed_mm_s * np.where(theta_deg < 90.0, 1.0, libm.sin(th))
    throw = horizontal * np.sqrt(2.0 * params.drop_mm / G_MM)
    offset = np.abs(params.aim_mm + throw)
    return np.minimum(np.maximum((params.catch_radius_mm - offset) / STREAM_WIDTH_MM + 0.5, 0.0), 1.0)


def _check_batch(params: PourParams, state: PourState) -> None:
    # the kernels index without bounds checks: a state of another batch must not reach them
    if state.values.shape != (_kernels.N_STATE, params.n) or not state.values.flags.c_contiguous:
        raise ValueError(f"the state holds {state.values.shape[1]} trials, the parameters {params.n}")


def _per_trial(x, n: int) -> np.ndarray:
    """``x`` broadcast to ``(n,)`` as a new, writable, C-contiguous float64 array: one array
    type for the kernels whatever the caller passed (a read-only view would compile each
    kernel a second time, 4 s for ``interpolated_steps``, for the same arithmetic)."""
    return np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)), dtype=float, order="C")


def advance(params: PourParams, state: PourState, theta_new, dt: float) -> None:
    """Move every cup to ``theta_new`` over ``dt`` seconds and let material flow.

    Updates ``state`` in place (it is the simulator's own state, never a caller's data).
    Volume is conserved exactly: what leaves the cup lands in the container or is spilled.
    Compiled (:mod:`._kernels`); bit-identical to :func:`advance_numpy`, the specification.
    """
    _check_batch(params, state)
    theta_new = _per_trial(theta_new, params.n)
    _kernels.advance_batch(theta_new, float(dt), params.any_chunked, *params.kernel_args(), state.values)


def advance_substeps(params: PourParams, state: PourState, target, substeps: int, dt: float) -> None:
    """``substeps`` calls of :func:`advance`, each ``dt / substeps`` long, along the straight
    line in theta from the state's angle to ``target`` (one compiled call)."""
    _check_batch(params, state)
    target = _per_trial(target, params.n)
    _kernels.interpolated_steps(target, int(substeps), float(dt) / int(substeps), params.any_chunked,
                                *params.kernel_args(), state.values)


def advance_numpy(params: PourParams, state: PourState, theta_new, dt: float) -> None:
    """:func:`advance` as array code: the specification of the compiled step, kept for its
    tests and as the benchmark's baseline (``benchmarks/bench_physics.py``)."""
    theta_new = np.asarray(theta_new, dtype=float)
    omega = (theta_new - state.theta) / dt
    state.alpha = (omega - state.omega) / dt
    state.omega = omega
    state.theta = theta_new.copy()
    tables, cup = params.tables, params.cup_index

    held = state.volume - state.transit  # what is still on the cup's side of the lip
    free = held - state.pending
    # granular media hold until the surface reaches the angle of maximal stability and
    # then flow down to the angle of repose (hysteresis); a liquid has both at zero
    run_tilt = theta_new - params.repose_deg
    start_level = tables.surface_level(cup, theta_new - params.stability_deg, free)
    state.flowing |= start_level > 0
    level = tables.surface_level(cup, run_tilt, free)
    state.flowing &= level > 0
    # a dry lip's meniscus holds the liquid back until the head exceeds it (capillarity)
    state.wet |= level > params.wet_head_mm
    go = state.flowing & state.wet
    q, jet = opening_flow(np.where(go, level, 0.0), params.rim_radius_mm, run_tilt)
    above_lip = np.maximum(held - tables.retained(cup, run_tilt), 0.0)
    # pieces waiting at the lip slide back when the tilt no longer holds them there
    state.pending = np.minimum(state.pending, above_lip)
    out = np.where(go, np.minimum(params.discharge_coeff * q * dt, np.maximum(above_lip - state.pending, 0.0)), 0.0)

    leave = np.where(params.chunked, 0.0, out)
    speed = np.where(params.chunked, np.maximum(jet, _SLIDE_SPEED), jet)
    if params.chunked.any():
        # chunky material collects at the lip; whole pieces tip over and slide off in
        # 50-100 ms each; the last piece goes whatever its size once nothing else is left
        state.pending = state.pending + np.where(params.chunked, out, 0.0)
        idx = np.minimum(state.chunk_count, MAX_CHUNKS - 1)
        rows = np.arange(params.n)
        size = params.chunk_sizes_mm3[rows, idx]
        last = (held - state.pending) <= 1e-6
        start = params.chunked & (state.transit <= 0) & (
            (state.pending >= size) | (last & (state.pending > 0)))
        piece = np.where(start, np.minimum(size, state.pending), 0.0)
        state.pending = state.pending - piece
        state.transit = state.transit + piece
        state.transit_rate = np.where(start, piece / params.chunk_seconds[rows, idx], state.transit_rate)
        state.chunk_count = state.chunk_count + start
        slide = np.where(params.chunked, np.minimum(state.transit, state.transit_rate * dt), 0.0)
        state.transit = state.transit - slide
        leave = leave + slide
    state.volume = state.volume - leave
    state.outflow = leave / dt
    state.jet_speed = np.where(leave > 0, speed, 0.0)

    caught = leave * _landing_caught(params, state.jet_speed, theta_new)
    room = np.maximum(params.capacity_mm3 - state.in_container, 0.0)
    kept = np.minimum(caught, room)
    state.in_container = state.in_container + kept
    state.spilled = state.spilled + (leave - kept)


def sensor_force(params: PourParams, state: PourState, omega=None, alpha=None) -> np.ndarray:
    """Force (N) that the wrist sensor applies to the cup, in the sensor frame, shape (n, 3).

    Compiled (:mod:`._kernels`); bit-identical to :func:`sensor_force_numpy`, whose
    docstring states the model.
    """
    _check_batch(params, state)
    w = _per_trial(state.omega if omega is None else omega, params.n)
    a = _per_trial(state.alpha if alpha is None else alpha, params.n)
    out = np.empty((params.n, 3))
    _kernels.force_batch(params.kernel_args()[0], state.values, w, a, out)
    return out


def sensor_force_numpy(params: PourParams, state: PourState, omega=None, alpha=None) -> np.ndarray:
    """Force (N) that the wrist sensor applies to the cup, in the sensor frame.

    ``F = m (a_com - g) + mdot v d``: the mass of cup and content, the acceleration of the
    centre of mass swinging about the wrist at ``lever_m``, and the momentum the
    outflow carries away at its own exit speed ``v`` along its direction ``d``
    (horizontal over the lip below 90 deg, along the cup's axis past it).  Returns shape
    (n, 3); the sensor's x axis points to the lip.  ``omega``/``alpha`` (deg/s, deg/s^2)
    override the state's own rates, for callers that know the motion only at a coarser
    clock than the physics step.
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
    mdot = params.rho * state.outflow / 1e6  # kg/s
    push = mdot * state.jet_speed / 1000.0  # N
    past = state.theta >= 90.0
    fx_w = fx_w + push * np.where(past, libm.sin(th), 1.0)
    fz_w = fz_w + push * np.where(past, libm.cos(th), 0.0)
    # rotate into the sensor frame (tilted by th about the y axis)
    fx = libm.cos(th) * fx_w - libm.sin(th) * fz_w
    fz = libm.sin(th) * fx_w + libm.cos(th) * fz_w
    return np.stack([fx, np.zeros_like(fx), fz], axis=-1)




def static_weight_lbf(mass_g) -> np.ndarray:
    return np.asarray(mass_g, float) / 1000.0 * G_SI / N_PER_LBF
