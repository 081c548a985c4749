"""Handling diagrams of chapter 1 [1.10, Figs. 1.6, 1.9, 1.11, 1.13-1.18]."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.analysis import REASONS, handling_curve, linear_coefficients
from lsdiff_env.analysis.steady_state import REASON_OK
from lsdiff_env.vehicle.params import G_ACC

P = get_preset("compact")
F = linear_coefficients(P)["F"]
MANOEUVRES = [("speed", 10.0), ("speed", 40.0), ("steer", math.radians(3.0)),
              ("steer", math.radians(8.0)), ("radius", 30.0), ("radius", 120.0)]


def _open(tyres: str, slips: str | None, ay: np.ndarray) -> list[np.ndarray]:
    return [handling_curve(P, m, v, ay, differential="open", tyres=tyres, slips=slips).H
            for m, v in MANOEUVRES]


def test_open_differential_one_curve_linear_tyres_1_10() -> None:
    """(1.10): with an open differential H depends on ay alone: linear tyres give one curve
    for every manoeuvre, to solver precision."""
    ay = np.linspace(0.05, 0.9, 10) * G_ACC
    curves = _open("linear", None, ay)
    for h in curves[1:]:
        np.testing.assert_allclose(h, curves[0], rtol=1e-8)


def test_open_differential_one_curve_magic_formula_1_10() -> None:
    """(1.10) with Magic Formula tyres: within 1.5 % up to 0.4 g and 3 % up to 0.6 g
    (linearised slips, as the single-track theory).  The drive force that balances drag
    (about 600 N at 40 m/s) takes a little rear lateral grip through combined slip, which
    the theory ignores; the reference curve is the 10 m/s one (almost no drive force)."""
    ay = np.linspace(0.05, 0.6, 12) * G_ACC
    curves = _open("nonlinear", "linearised", ay)
    low = ay <= 0.4 * G_ACC
    for h in curves[1:]:
        np.testing.assert_allclose(h[low], curves[0][low], rtol=0.015)
        np.testing.assert_allclose(h, curves[0], rtol=0.03)


def test_open_differential_exact_slips_close_to_one_curve() -> None:
    """(1.10) with the exact slips [1.20, 1.21] and moderate manoeuvres (R >= 60 m,
    delta <= 3 deg, up to 0.5 g): within 3 %; the exact front slips of a tight turn are
    no longer delta - (v + a1 r)/u, so H = delta - s drifts from alpha1 - alpha2."""
    ay = np.linspace(0.1, 0.5, 6) * G_ACC
    ref = handling_curve(P, "speed", 20.0, ay, differential="open").H
    for m, v in (("speed", 10.0), ("speed", 40.0), ("steer", math.radians(3.0)),
                 ("radius", 60.0), ("radius", 120.0)):
        h = handling_curve(P, m, v, ay, differential="open").H
        np.testing.assert_allclose(h, ref, rtol=0.03)


@pytest.mark.parametrize("tyres", ["linear", "nonlinear"])
def test_locked_curves_differ_by_manoeuvre_and_value(tyres: str) -> None:
    """Figs. 1.6, 1.9, 1.11: with a locked differential each manoeuvre and each value has
    its own handling curve (differences well above solver precision)."""
    ay = np.linspace(0.05, 0.4, 6) * G_ACC
    curves = {(m, v): handling_curve(P, m, v, ay, tyres=tyres).H for m, v in MANOEUVRES}
    keys = list(curves)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            rel = np.max(np.abs(curves[a] - curves[b]) / np.abs(curves[b]))
            assert rel > 0.03, (a, b, rel)
    # Fig. 1.6: at constant speed the lower speed understeers more (F/u^2 term)
    assert np.all(curves[("speed", 10.0)] > curves[("speed", 40.0)])


def test_open_and_locked_differ() -> None:
    """The locked axle's yaw moment Mz2 (1.19) adds understeer at constant speed (1.52):
    H_locked - H_open ~ F ay / u^2 with linear tyres."""
    u = 15.0
    ay = np.linspace(0.05, 0.3, 5) * G_ACC
    lk = handling_curve(P, "speed", u, ay, tyres="linear")
    op = handling_curve(P, "speed", u, ay, tyres="linear", differential="open")
    np.testing.assert_allclose(op.Mz2, 0.0, atol=1e-6)
    np.testing.assert_allclose(lk.H - op.H, (F / u**2 + linear_coefficients(P)["G"] * lk.chi)
                               * ay, rtol=3e-3)  # agrees to 6e-4


def test_nonlinear_shares_constant_speed_asymptote() -> None:
    """Section 1.5, Fig. 1.13: at constant speed linear and Magic Formula tyres share the
    small-ay asymptote (slope within 1 %)."""
    ay = np.array([0.01, 0.02])
    for u in (10.0, 20.0, 40.0):
        lin = handling_curve(P, "speed", u, ay, tyres="linear")
        nl = handling_curve(P, "speed", u, ay, tyres="nonlinear", slips="linearised")
        assert nl.H[1] / ay[1] == pytest.approx(lin.H[1] / ay[1], rel=0.01)


def _small_ay_gap(manoeuvre: str, value: float) -> float:
    ay = [0.01]
    lin = handling_curve(P, manoeuvre, value, ay, tyres="linear")
    nl = handling_curve(P, manoeuvre, value, ay, tyres="nonlinear", slips="linearised")
    return abs(nl.H[0] / lin.H[0] - 1.0)


def test_nonlinear_parts_at_small_ay_constant_steer() -> None:
    """Section 1.5, Fig. 1.14: at constant steer the ay -> 0 limits of linear and nonlinear
    tyres differ, more the larger the steer angle (the thesis: linear tyres do beyond about
    5 deg; here the gap is under 1 % at 2 deg and over 5 % at 10 deg)."""
    gaps = [_small_ay_gap("steer", math.radians(d)) for d in (2.0, 5.0, 10.0, 15.0)]
    assert all(b > a for a, b in zip(gaps, gaps[1:], strict=False)), gaps
    assert gaps[0] < 0.01 and gaps[2] > 0.05


def test_nonlinear_parts_at_small_ay_constant_radius() -> None:
    """Section 1.5, Fig. 1.15: at constant radius the gap grows as the radius shrinks
    (under 1 % at 100 m, a few % near the thesis' 35 m, about 10 % at 15 m): the rear
    slips -/+ t2/(2R) stay finite as ay -> 0."""
    gaps = [_small_ay_gap("radius", r) for r in (100.0, 35.0, 15.0)]
    assert gaps[0] < gaps[1] < gaps[2], gaps
    assert gaps[0] < 0.01 and gaps[2] > 0.05


def test_mz2_negative_at_small_ay_constant_steer_and_radius() -> None:
    """Section 1.5 (Figs. 1.17, 1.18): Mz2 < 0 at ay -> 0 and larger in size for a larger
    steer angle or a smaller radius; the rear lateral force is negative (1.65)."""
    mz_d = [handling_curve(P, "steer", math.radians(d), [0.05]).Mz2[0] for d in (2, 4, 10)]
    mz_r = [handling_curve(P, "radius", r, [0.05]).Mz2[0] for r in (100, 40, 15)]
    assert mz_d[0] < 0 and mz_d[2] < mz_d[1] < mz_d[0]
    assert mz_r[0] < 0 and mz_r[2] < mz_r[1] < mz_r[0]
    c = handling_curve(P, "radius", 15.0, [0.05])
    fy2 = P.chassis.m * c.ay[0] * P.chassis.a1 / P.chassis.l + c.Mz2[0] / P.chassis.l
    assert fy2 < 0


def test_no_steady_state_beyond_grip_is_nan_with_reason() -> None:
    """Beyond the grip limit (about 0.85 g on compact) points are NaN with a reason,
    never an unconverged number; the curve's solved part ends below the limit."""
    ay = np.array([0.3, 0.6, 1.2, 1.5]) * G_ACC
    for m, v in (("speed", 20.0), ("radius", 50.0), ("steer", math.radians(4.0))):
        c = handling_curve(P, m, v, ay)
        assert c.valid[:2].all() and not c.valid[2:].any(), (m, c.reasons)
        assert np.isnan(c.H[2:]).all() and np.isnan(c.delta[2:]).all()
        assert all(r != REASONS[REASON_OK] for r in c.reasons[2:])
        assert np.array_equal(c.solved().ay, ay[:2])


def test_curve_keeps_input_order_and_outside_domain() -> None:
    ay = np.array([3.0, 1.0, -1.0, 2.0])
    c = handling_curve(P, "speed", 20.0, ay)
    assert np.array_equal(c.ay, ay)
    assert c.valid.tolist() == [True, True, False, True]
    assert "outside the domain" in c.reasons[2]
    assert c.H[1] < c.H[3] < c.H[0]
    d = c.to_dict()
    assert d["H"][2] is None and d["reasons"][0] == "ok"
