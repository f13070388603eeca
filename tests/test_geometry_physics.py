import numpy as np
import pytest

from pourbench.sim import CupGeometry, cup_table, cylinder_retained_volume, retained_volume, weir_flow
from pourbench.sim._geometry import G_MM


def monte_carlo_volume(cup, theta_deg, n=400_000, seed=0):
    """Independent check: sample the cup's bounding cylinder, count points below the lip plane."""
    rng = np.random.default_rng(seed)
    R = max(cup.r_bottom, cup.r_top)
    x, y = rng.uniform(-R, R, (2, n))
    z = rng.uniform(0, cup.height, n)
    inside = x**2 + y**2 <= cup.radius(z) ** 2
    th = np.radians(theta_deg)
    below = -x * np.sin(th) + z * np.cos(th) <= -cup.r_top * np.sin(th) + cup.height * np.cos(th)
    return (inside & below).mean() * (2 * R) ** 2 * cup.height


@pytest.mark.parametrize("theta", [0.0, 15.0, 35.0, 55.0, 65.0, 72.0])
def test_frustum_volume_matches_monte_carlo(theta):
    cup = CupGeometry(28, 40, 110)
    v = retained_volume(cup, [theta])[0]
    mc = monte_carlo_volume(cup, theta)
    assert abs(v - mc) / mc < 0.01


def test_cylinder_numeric_equals_closed_form():
    th = np.linspace(0, 89, 60)
    num = retained_volume(CupGeometry(35, 35, 80), th)
    exact = cylinder_retained_volume(35, 80, th)
    np.testing.assert_allclose(num, exact, rtol=1e-4, atol=50.0)


def test_table_is_monotone_and_critical_angle_inverts_it():
    t = cup_table(30, 36, 95)
    assert np.all(np.diff(t.v_max) <= 0)
    assert t.v_max[0] == pytest.approx(t.cup.volume)
    for v in (0.2, 0.5, 0.8):
        ang = t.critical_angle(v * t.cup.volume)
        vol = np.interp(ang, t.grid, t.v_max)
        assert vol == pytest.approx(v * t.cup.volume, rel=2e-3)


def test_weir_flow_small_head_is_quadratic_and_matches_closed_form():
    R, th, cd = 40.0, 60.0, 0.6
    h = np.array([0.1, 0.2])
    q = weir_flow(h, np.full(2, R), np.full(2, th), cd)
    # small heads: w(y) ~ 2 sqrt(2 R y / sin th)  =>  Q = cd sqrt(2g) 2 sqrt(2R/sin th) pi h^2 / 8
    exact = cd * np.sqrt(2 * G_MM) * 2 * np.sqrt(2 * R / np.sin(np.radians(th))) * np.pi * h**2 / 8
    np.testing.assert_allclose(q, exact, rtol=0.01)
    assert q[1] / q[0] == pytest.approx(4.0, rel=0.02)
    assert weir_flow(np.zeros(1), np.full(1, R), np.full(1, th), cd)[0] == 0.0
