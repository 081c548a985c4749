"""Magic Formula tyre [1.25-1.29, 4.6-4.10] and its singular points."""

import math

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env.vehicle.layout import V_REG
from lsdiff_env.vehicle.tyre import magic_formula, tyre_forces

TYRE = lsdiff_env.get_preset("sports").tyres.rear
COEF = (TYRE.q1, TYRE.q2, TYRE.q3, TYRE.q4, TYRE.C, TYRE.E)
FZ = 4000.0


def force(s, fz=FZ, mu=1.0):
    return s * magic_formula(s, fz, mu, *COEF)


def test_small_slip_limit_is_the_slip_stiffness_bcd():
    # Ft ~ BCD s as s -> 0, BCD = q3 sin(2 atan(Fz/q4)) [1.27]; no 0/0 at s = 0
    bcd = TYRE.slip_stiffness(FZ)
    assert magic_formula(0.0, FZ, 1.0, *COEF) == pytest.approx(bcd)
    assert force(1e-6) / 1e-6 == pytest.approx(bcd, rel=1e-6)


def test_peak_force_is_d_mu_fz():
    # D = (q1 Fz + q2) Fz [1.26]: the curve's maximum
    s = np.linspace(0.0, 1.0, 20001)
    peak = max(force(x) for x in s)
    assert peak == pytest.approx(TYRE.friction(FZ) * FZ, rel=1e-6)


def test_road_friction_scales_the_peak_but_not_the_slope():
    assert max(force(x, mu=0.5) for x in np.linspace(0, 1, 5001)) == pytest.approx(
        0.5 * TYRE.friction(FZ) * FZ, rel=1e-5)
    assert magic_formula(0.0, FZ, 0.5, *COEF) == magic_formula(0.0, FZ, 1.0, *COEF)


def test_linearised_tyre_coefficients_1_30():
    # C0 = BCD(F0) and k = dBCD/dFz at F0 [1.30]
    f0, q3, q4 = FZ, TYRE.q3, TYRE.q4
    c0 = 2 * q3 * q4 * f0 / (q4**2 + f0**2)
    k = 2 * q3 * q4 * (q4**2 - f0**2) / (q4**2 + f0**2) ** 2
    assert TYRE.slip_stiffness(f0) == pytest.approx(c0)
    h = 1.0
    assert (TYRE.slip_stiffness(f0 + h) - TYRE.slip_stiffness(f0 - h)) / (2 * h) == pytest.approx(
        k, rel=1e-6)


def test_force_opposes_the_slip_and_is_isotropic():
    fx, fy, sx, sy, _ = tyre_forces(20.0, 1.0, 19.0 / 0.33, 0.33, FZ, 1.0, *COEF, V_REG)
    assert sx > 0 and sy > 0 and fx < 0 and fy < 0
    assert math.atan2(fy, fx) == pytest.approx(math.atan2(-sy, -sx))
    assert math.hypot(fx, fy) == pytest.approx(force(math.hypot(sx, sy)))


def test_locked_wheel_gives_finite_sliding_force_along_the_slip_velocity():
    # W = 0: the slips of [4.4, 4.5] are infinite; the force saturates at the sliding value
    fx, fy, *_ = tyre_forces(25.0, 2.0, 0.0, 0.33, FZ, 1.0, *COEF, V_REG)
    assert np.isfinite([fx, fy]).all()
    assert math.atan2(fy, fx) == pytest.approx(math.atan2(-2.0, -25.0), abs=1e-9)
    sliding = TYRE.friction(FZ) * FZ * math.sin(TYRE.C * math.pi / 2)  # Ft(s -> inf)
    assert math.hypot(fx, fy) == pytest.approx(sliding, rel=0.02)


def test_standstill_and_lifted_tyre_give_no_force():
    assert tyre_forces(0.0, 0.0, 0.0, 0.33, FZ, 1.0, *COEF, V_REG)[:2] == (0.0, 0.0)
    assert tyre_forces(20.0, 3.0, 50.0, 0.33, 0.0, 1.0, *COEF, V_REG)[:2] == (0.0, 0.0)


def test_reverse_rotation_is_finite_and_opposes_sliding():
    fx, fy, *_ = tyre_forces(-3.0, 0.0, -3.0 / 0.33 * 1.05, 0.33, FZ, 1.0, *COEF, V_REG)
    assert np.isfinite([fx, fy]).all() and fx < 0  # wheel spinning backwards faster: pushes back
