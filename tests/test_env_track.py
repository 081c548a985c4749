"""Corner geometry, path frame and the driver's grip estimate (scenario, no Gymnasium)."""

import math

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.scenario.driver import corner_speed, grip_limit
from lsdiff_env.scenario.track import (
    DS,
    NTR,
    ROAD,
    CornerGeometry,
    build_centreline,
    path_frame,
    sample,
)


def _table(direction=1, radius=40.0, theta=math.pi / 2, share=0.3):
    g = CornerGeometry(radius=radius, turn_angle=theta, direction=direction,
                       clothoid_share=share, entry_length=80.0, exit_distance=30.0,
                       half_width=5.0)
    n = g.n_points()
    tab = np.zeros((n, NTR))
    st = g.stations()
    build_centreline(tab, n, st["s0"], *g.lengths(1), direction / radius)
    return g, st, tab, n


@pytest.mark.parametrize("direction", [1, -1])
def test_heading_turns_by_theta_and_arc_has_radius_r(direction):
    g, st, tab, n = _table(direction)
    assert tab[-1, ROAD.heading] == pytest.approx(direction * g.turn_angle, abs=1e-12)
    j1, j2 = int(st["s1"] / DS) + 2, int(st["s2"] / DS) - 2
    assert np.allclose(tab[j1:j2, ROAD.kappa], direction / g.radius)
    # points of the arc lie on a circle of radius R around one centre
    h, x, y = tab[j1, ROAD.heading], tab[j1, ROAD.x], tab[j1, ROAD.y]
    cx, cy = x - direction * g.radius * math.sin(h), y + direction * g.radius * math.cos(h)
    dist = np.hypot(tab[j1:j2, ROAD.x] - cx, tab[j1:j2, ROAD.y] - cy)
    assert np.allclose(dist, g.radius, atol=1e-4)
    # curvature is continuous (clothoids): no jump bigger than one table step's ramp
    assert np.max(np.abs(np.diff(tab[:n, ROAD.kappa]))) <= DS / (g.radius * g.lengths(1)[0]) + 1e-12


def test_pure_arc_when_no_clothoid():
    g, st, tab, n = _table(share=0.0)
    assert g.lengths(1) == (0.0, pytest.approx(g.radius * g.turn_angle))
    assert tab[-1, ROAD.heading] == pytest.approx(g.turn_angle)


@pytest.mark.parametrize("direction", [1, -1])
def test_path_frame_recovers_station_offset_and_heading_error(direction):
    g, st, tab, n = _table(direction)
    rng = np.random.default_rng(1)
    hint = 0
    for s in np.linspace(5.0, st["s_exit"], 40):
        off, dpsi = rng.uniform(-3, 3), rng.uniform(-0.3, 0.3)
        x0, y0 = sample(tab, n, s, ROAD.x), sample(tab, n, s, ROAD.y)
        h = sample(tab, n, s, ROAD.heading)
        x, y = x0 - off * math.sin(h), y0 + off * math.cos(h)
        hint, s_got, e_y, e_psi = path_frame(tab, n, x, y, h + dpsi, hint)
        # chord interpolation: errors of order DS^2 / R
        assert s_got == pytest.approx(s, abs=0.05 + abs(off) * DS / g.radius)
        assert e_y == pytest.approx(off, abs=0.01)
        assert e_psi == pytest.approx(dpsi, abs=0.01)


def test_grip_limit_without_downforce_is_mu_g_r():
    """No aero (compact has cz = 0): m v^2 / R = lateral capacity of the limiting axle."""
    p = get_preset("compact")
    v, mu_eff = grip_limit(p, 0.8, 50.0)
    f0_front, f0_rear = p.static_loads()
    mu_front = 0.8 * p.tyres.front.friction(f0_front)
    mu_rear = 0.8 * p.tyres.rear.friction(f0_rear)
    assert v == pytest.approx(math.sqrt(min(mu_front, mu_rear) * 9.81 * 50.0), rel=1e-6)
    assert mu_eff == pytest.approx(min(mu_front, mu_rear), rel=1e-6)
    assert corner_speed(1 / 50.0, mu_eff, 0.0, 9.81, 1e3) == pytest.approx(v, rel=1e-6)


def test_downforce_raises_the_grip_limit_faster_than_sqrt_r():
    """The F1 car's downforce (thesis ch. 4) makes v_grip grow faster than sqrt(R)."""
    p = get_preset("f1")
    v1, _ = grip_limit(p, 1.0, 40.0)
    v2, _ = grip_limit(p, 1.0, 80.0)
    assert v2 / v1 > math.sqrt(2.0) * 1.05
