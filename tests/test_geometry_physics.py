import numpy as np
import pandas as pd
import pytest
from scipy import integrate, optimize

from pourbench.sim import (CupGeometry, PourParams, PourState, advance, cup_table, cylinder_retained_volume,
                           interior_volume_below, opening_flow, retained_volume)
from pourbench.sim import G_MM


def monte_carlo_volume(cup, theta_deg, level=0.0, n=400_000, seed=0):
    """Independent check: sample the cup's bounding cylinder, count points below the plane."""
    rng = np.random.default_rng(seed)
    R = max(cup.r_bottom, cup.r_top)
    x, y = rng.uniform(-R, R, (2, n))
    z = rng.uniform(0, cup.height, n)
    inside = x**2 + y**2 <= cup.radius(z) ** 2
    th = np.radians(theta_deg)
    below = -x * np.sin(th) + z * np.cos(th) <= -cup.r_top * np.sin(th) + cup.height * np.cos(th) + level
    return (inside & below).mean() * (2 * R) ** 2 * cup.height


@pytest.mark.parametrize("theta,level", [(0.0, 0.0), (35.0, 0.0), (72.0, 0.0), (100.0, 20.0), (150.0, 30.0)])
def test_frustum_volume_matches_monte_carlo(theta, level):
    cup = CupGeometry(28, 40, 110)
    v = interior_volume_below(cup, [theta], level)[0]
    mc = monte_carlo_volume(cup, theta, level)
    assert abs(v - mc) / mc < 0.01


def test_cylinder_numeric_equals_closed_form_at_any_tilt():
    th = np.linspace(0, 180, 91)
    num = retained_volume(CupGeometry(35, 35, 80), th)
    exact = cylinder_retained_volume(35, 80, th)
    np.testing.assert_allclose(num, exact, rtol=1e-4, atol=50.0)
    # lab v1's closed form gave more than the full volume past 90 deg
    assert exact.max() <= np.pi * 35**2 * 80 and np.all(exact[th >= 90] == 0)


def test_surface_level_inverts_the_volume_at_any_tilt():
    t = cup_table(30, 36, 95)
    for theta in (10.0, 60.0, 95.0, 130.0, 175.0):
        for frac in (0.01, 0.2, 0.6, 0.95):
            v = frac * t.cup.volume
            level = t.surface_level(theta, v)[0]
            # the table's level grid is ~1 mm: a 1 % fill near a corner is off by < 2 %
            rel = 2e-2 if frac < 0.05 else 2e-3
            assert interior_volume_below(t.cup, theta, level)[0] == pytest.approx(v, rel=rel)


def test_critical_angle_matches_root_finding():
    t = cup_table(30, 36, 95)
    for frac in (0.2, 0.5, 0.8):
        v = frac * t.cup.volume
        root = optimize.brentq(lambda a, v=v: retained_volume(t.cup, a)[0] - v, 0.01, 179.0)
        assert t.critical_angle(v) == pytest.approx(root, abs=0.05)


def _reference_flow(h, R, theta):
    """Adaptive quadrature of Torricelli over the submerged part of the rim's disk."""
    s = np.sin(np.radians(theta))
    u_max = min(2 * R, h / s)
    v = integrate.quad(lambda u: 2 * np.sqrt(u * (2 * R - u)) * np.sqrt(max(h - u * s, 0.0)), 0, u_max,
                       limit=200, epsrel=1e-11)[0]
    return (s if theta < 90 else 1.0) * np.sqrt(2 * G_MM) * v


@pytest.mark.parametrize("theta", [20.0, 60.0, 89.0, 100.0, 135.0, 179.0])
def test_opening_flow_matches_adaptive_quadrature_in_weir_and_orifice_regimes(theta):
    R = 18.0
    rise = 2 * R * np.sin(np.radians(theta))
    for h in (0.2, 2.0, 0.5 * rise, 0.999 * rise, 1.001 * rise, 2 * rise + 5.0, 60.0):
        q, _ = opening_flow(h, R, theta)
        assert float(q) == pytest.approx(_reference_flow(h, R, theta), rel=1e-4)


def test_opening_flow_limits():
    # small heads over a lip: width ~ 2 sqrt(2 R y / sin), so Q = sqrt(2g) 2 sqrt(2R/sin) pi h^2 / 8
    R, th = 40.0, 60.0
    h = np.array([0.05, 0.1])
    q, _ = opening_flow(h, R, th)
    exact = np.sqrt(2 * G_MM) * 2 * np.sqrt(2 * R / np.sin(np.radians(th))) * np.pi * h**2 / 8
    np.testing.assert_allclose(q, exact, rtol=0.01)
    # upside down: a bottom orifice, Q = A sqrt(2 g h), and the jet leaves at sqrt(2 g h)
    q, jet = opening_flow(30.0, R, 180.0)
    assert float(q) == pytest.approx(np.pi * R**2 * np.sqrt(2 * G_MM * 30.0), rel=1e-3)
    assert float(jet) == pytest.approx(np.sqrt(2 * G_MM * 30.0), rel=1e-3)
    assert float(opening_flow(0.0, R, th)[0]) == 0.0


def _single(material, v_ml, cup=(38.0, 45.0, 90.0), **hidden):
    meta = pd.DataFrame(dict(r_bottom_mm=[cup[0]], r_top_mm=[cup[1]], height_mm=[cup[2]], mass_g=[100.0],
                             material=[material], capacity_ml=[1e4], v_init_ml=[v_ml], lever_m=[0.08],
                             physics_seed=[1], **{k: [v] for k, v in hidden.items()}))
    return PourParams.from_table(meta)


def _hold(params, theta, seconds, dt=1e-3, ramp_s=0.0):
    state = PourState.initial(params, 0.0)
    volumes = []
    for k in range(int(round(seconds / dt))):
        th = theta if ramp_s == 0 else min(theta, theta * (k + 1) * dt / ramp_s)
        advance(params, state, np.array([th]), dt)
        volumes.append(state.volume[0])
    return state, np.array(volumes)


def test_water_held_past_vertical_empties_and_conserves_mass():
    # lab v1 kept 155 of these 300 mL for ever
    params = _single("water", 300.0)
    state, _ = _hold(params, 100.0, 4.0)
    assert state.volume[0] < 1e-6 * 300e3
    assert state.volume[0] + state.in_container[0] + state.spilled[0] == pytest.approx(300e3, abs=1e-9 * 300e3)


def _torricelli_t90_horizontal_cylinder(R, H, v0, cd):
    """Independent: a cylinder on its side (90 deg) drains through its round end as a weir.

    V(h) = H * segment(R, h) in closed form; Q(h) from adaptive quadrature of the weir
    integral; integrate dh/dt = -cd Q(h) / (dV/dh) to 10 % of the initial volume.
    """
    seg = lambda h: R * R * np.arccos((R - h) / R) - (R - h) * np.sqrt(max(2 * R * h - h * h, 0.0))
    vol = lambda h: H * seg(h)
    h0 = optimize.brentq(lambda h: vol(h) - v0, 1e-9, 2 * R)
    h90 = optimize.brentq(lambda h: vol(h) - 0.1 * v0, 1e-9, 2 * R)
    weir = lambda h: np.sqrt(2 * G_MM) * integrate.quad(
        lambda y: 2 * np.sqrt(y * (2 * R - y)) * np.sqrt(h - y), 0, h, limit=200)[0]
    width = lambda h: 2 * np.sqrt(max(2 * R * h - h * h, 1e-12))  # dV/dh = H * chord width
    return integrate.quad(lambda h: H * width(h) / (cd * weir(h)), h90, h0, limit=200)[0]


def test_time_to_90_percent_matches_weir_flow_of_a_cylinder_on_its_side():
    R, H, cd = 35.0, 80.0, 0.6
    params = _single("water", 250.0, cup=(R, R, H), discharge_coeff=cd)
    _, vol = _hold(params, 90.0, 3.0)
    t90 = (np.argmax(vol <= 25e3) + 1) * 1e-3
    assert t90 == pytest.approx(_torricelli_t90_horizontal_cylinder(R, H, 250e3, cd), rel=0.02)


def test_time_to_90_percent_matches_torricelli_upside_down():
    R, H, cd = 35.0, 80.0, 0.6
    v0 = 250e3
    params = _single("water", v0 / 1000, cup=(R, R, H), discharge_coeff=cd)
    state = PourState.initial(params, 180.0)
    vol = []
    for _ in range(1000):
        advance(params, state, np.array([180.0]), 1e-3)
        vol.append(state.volume[0])
    t90 = (np.argmax(np.array(vol) <= 0.1 * v0) + 1) * 1e-3
    h0 = v0 / (np.pi * R * R)
    exact = 2 * (np.sqrt(h0) - np.sqrt(0.1 * h0)) / (cd * np.sqrt(2 * G_MM))
    assert t90 == pytest.approx(exact, rel=0.02)


@pytest.mark.parametrize("material,repose", [("beans", 24.0), ("ice", 36.0)])
def test_granular_held_past_repose_empties(material, repose):
    # once even the cup's side wall is steeper than the repose angle nothing holds
    params = _single(material, 300.0, repose_deg=repose, stability_deg=repose + 5.0)
    state, _ = _hold(params, 90.0 + repose + 12.0, 6.0, ramp_s=0.3)
    assert state.volume[0] < 1e-6 * 300e3
    assert state.volume[0] + state.in_container[0] + state.spilled[0] == pytest.approx(300e3, rel=1e-9)


@pytest.mark.parametrize("material", ["water", "beans", "ice"])
def test_nothing_leaves_below_the_critical_angle(material):
    params = _single(material, 200.0)
    crit = optimize.brentq(lambda a: retained_volume(CupGeometry(38, 45, 90), a)[0] - 200e3, 0.01, 179.0)
    crit += params.stability_deg[0]
    state = PourState.initial(params, 0.0)
    for th in np.linspace(0, crit - 0.3, 600):
        advance(params, state, np.array([th]), 1e-3)
    assert state.volume[0] == 200e3 and state.in_container[0] == 0.0
    for _ in range(1500):
        advance(params, state, np.array([crit + 8.0]), 1e-3)
    assert state.volume[0] < 200e3 - 1e3


def test_ice_leaves_in_pieces_spread_over_50_to_100_ms():
    params = _single("ice", 200.0)
    state = PourState.initial(params, 100.0)
    left = []
    for _ in range(3000):
        before = state.volume[0]
        advance(params, state, np.array([100.0]), 1e-3)
        left.append(before - state.volume[0])
    left = np.array(left)
    moving = left > 0
    starts = np.flatnonzero(moving & ~np.r_[False, moving[:-1]])
    ends = np.flatnonzero(moving & ~np.r_[moving[1:], False])
    # consecutive pieces can follow each other without a gap: measure pieces by the counter
    assert state.chunk_count[0] >= 3 and starts.size >= 1
    per_piece_ms = moving.sum() / state.chunk_count[0]
    assert 50 <= per_piece_ms <= 101
    assert left.max() < 15e3 * 1e-3 / 0.05 + 1e-9  # never a whole piece in one step
    assert ends.size == starts.size


def test_jet_reaction_uses_the_outflow_speed():
    from pourbench.sim import sensor_force

    params = _single("water", 300.0)
    state = PourState.initial(params, 0.0)
    for th in np.linspace(0, 80, 200):
        advance(params, state, np.array([th]), 1e-3)
    still = state.copy()
    still.outflow = 0.0
    push = sensor_force(params, state, 0.0, 0.0) - sensor_force(params, still, 0.0, 0.0)
    expected = params.rho[0] * state.outflow[0] / 1e6 * state.jet_speed[0] / 1000.0
    assert np.linalg.norm(push) == pytest.approx(expected, rel=1e-9)
    assert 100.0 < state.jet_speed[0] < 1000.0  # mm/s: heads of a few mm to a few cm
