"""Linear closed forms and the compact calibration [thesis 1.30, 1.45-1.64, Figs. 1.7, 1.8]."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.analysis import handling_curve, linear_coefficients
from lsdiff_env.analysis.steady_state import linear_tyre_constants
from lsdiff_env.vehicle.params import G_ACC
from lsdiff_env.vehicle.tyre import magic_formula

ROOT = Path(__file__).resolve().parents[1]
P = get_preset("compact")
COEF = linear_coefficients(P)


@pytest.mark.parametrize("name, target", [("K0", 0.00333), ("G", -0.0163), ("F", 0.519)])
def test_compact_calibrated_to_thesis_coefficients(name: str, target: float) -> None:
    """Section 1.4 after (1.54): K0 = 0.00333 s^2/m, G = -0.0163 s^2/m, F = 0.519 m, 2 %."""
    assert COEF[name] == pytest.approx(target, rel=0.02)


def test_compact_k0_in_deg_per_g() -> None:
    """K0 = 1.87 deg/g (section 1.4)."""
    assert COEF["K0_deg_per_g"] == pytest.approx(1.87, rel=0.02)


def test_compact_parameters_are_plausible() -> None:
    """A compact car: mass, wheelbase, tracks, weight split, roll split, tyre stiffness."""
    c = P.chassis
    assert 1000 <= c.m <= 1600 and 2.3 <= c.l <= 2.8
    assert 1.35 <= c.t1 <= 1.65 and 1.35 <= c.t2 <= 1.65
    assert 0.45 <= c.a2 / c.l <= 0.62  # front weight share
    assert 0.4 <= c.k_phi1 / (c.k_phi1 + c.k_phi2) <= 0.75
    assert 0.4 <= c.h <= 0.65
    f01, f02 = P.static_loads()
    for stiffness, load in ((COEF["C1"], f01), (COEF["C2"], f02)):
        assert 8.0 <= stiffness / load <= 25.0  # cornering stiffness per rad over load
    assert 0.9 <= P.tyres.front.friction(f01) <= 1.2
    assert 0.9 <= P.tyres.rear.friction(f02) <= 1.2
    assert COEF["k2"] > 0  # rear stiffness rises with load at the static point (G < 0)


def test_calibration_script_rederives_the_preset() -> None:
    """examples/calibrate_compact.py solves the tyre coefficients; the preset holds them
    rounded to 10 N."""
    spec = importlib.util.spec_from_file_location("calibrate_compact",
                                                  ROOT / "examples" / "calibrate_compact.py")
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    q3f, q3r, q4r = mod.solve()
    assert P.chassis == mod.CHASSIS
    assert P.tyres.front.q3 == pytest.approx(q3f, abs=5.0)
    assert P.tyres.rear.q3 == pytest.approx(q3r, abs=5.0)
    assert P.tyres.rear.q4 == pytest.approx(q4r, abs=5.0)
    exact = linear_coefficients(mod.with_tyres(q3f, q3r, q4r))
    for k, target in mod.TARGETS.items():
        assert exact[k] == pytest.approx(target, rel=1e-6)


def test_linear_tyre_constants_are_magic_formula_derivatives() -> None:
    """(1.30): C0 = dFt/ds and k = d2Ft/(ds dFz) of (1.27) at (0, F0)."""
    t = P.tyres.rear
    f0 = P.static_loads()[1]
    c0, k = linear_tyre_constants(t.q3, t.q4, f0)

    def ft(s: float, fz: float) -> float:
        return s * magic_formula(s, fz, 1.0, t.q1, t.q2, t.q3, t.q4, t.C, t.E)

    h, hz = 1e-5, 1.0
    assert ft(h, f0) / h == pytest.approx(c0, rel=1e-4)
    k_num = (ft(h, f0 + hz) - ft(h, f0 - hz)) / (2 * hz * h)
    assert k_num == pytest.approx(k, rel=1e-3)


@pytest.mark.parametrize("u", [10.0, 20.0, 30.0, 40.0])
def test_linear_solver_matches_closed_form_1_52(u: float) -> None:
    """(1.52): alpha1 - alpha2 = (K0 + G chi + F/u^2) ay along constant-speed curves at
    small ay; the closed form neglects |chi| and |r| t2/u against 1 (here < 0.5 %)."""
    ay = np.linspace(0.02, 0.2, 6) * G_ACC
    c = handling_curve(P, "speed", u, ay, tyres="linear")
    assert c.valid.all() and c.slips == "linearised"
    closed = (COEF["K0"] + COEF["G"] * c.chi + COEF["F"] / u**2) * ay
    np.testing.assert_allclose(c.H, closed, rtol=1e-3)
    np.testing.assert_allclose(c.H, c.alpha1 - c.alpha2, rtol=1e-12)


def test_chi_closed_form_1_49() -> None:
    """(1.49): chi = (-m v r + Cm ay / R + 2 C1 alpha1 delta + Fa) / (2 C2)."""
    u = 25.0
    c = handling_curve(P, "speed", u, np.array([1.0, 2.0, 3.0]), tyres="linear")
    m, a = P.chassis.m, P.aero
    v = c.beta * u
    r = c.ay / u
    fa = 0.5 * a.rho * a.S * a.cx * u * u
    chi = (-m * v * r + COEF["Cm"] * c.ay * r / u + 2 * COEF["C1"] * c.alpha1 * c.delta + fa)
    chi /= 2 * COEF["C2"]
    np.testing.assert_allclose(c.chi, chi, rtol=4e-3)  # agrees to 8e-4


def test_mz2_closed_form_1_46() -> None:
    """(1.46): Mz2 ~ (A/u^2 + Cm chi) ay with linear tyres."""
    u = 15.0
    c = handling_curve(P, "speed", u, np.array([0.5, 1.5, 2.5]), tyres="linear")
    np.testing.assert_allclose(c.Mz2, (COEF["A"] / u**2 + COEF["Cm"] * c.chi) * c.ay,
                               rtol=3e-3)  # agrees to 5e-4


@pytest.mark.parametrize("u", [10.0, 25.0, 40.0])
def test_constant_speed_limit_1_57(u: float) -> None:
    """(1.57): constant speed, alpha1 - alpha2 -> 0 as ay -> 0, with slope K0 + G chi + F/u^2."""
    ay = np.array([1e-3, 2e-3])
    c = handling_curve(P, "speed", u, ay, tyres="linear")
    assert abs(c.H[0]) < 1e-5
    assert c.H[1] / ay[1] == pytest.approx(COEF["K0"] + COEF["G"] * c.chi[1] + COEF["F"] / u**2,
                                           rel=1e-3)


@pytest.mark.parametrize("deg", [2.0, 4.0, 10.0])
def test_constant_steer_limit_1_61(deg: float) -> None:
    """(1.61): constant steer, alpha1 - alpha2 -> F/(F + l) delta as ay -> 0."""
    delta = math.radians(deg)
    c = handling_curve(P, "steer", delta, [1e-3], tyres="linear")
    assert c.H[0] == pytest.approx(COEF["F"] / (COEF["F"] + P.chassis.l) * delta, rel=2e-3)


@pytest.mark.parametrize("radius", [15.0, 40.0, 100.0])
def test_constant_radius_limit_1_64(radius: float) -> None:
    """(1.64): constant radius, alpha1 - alpha2 -> F/R as ay -> 0."""
    c = handling_curve(P, "radius", radius, [1e-3], tyres="linear")
    assert c.H[0] == pytest.approx(COEF["F"] / radius, rel=2e-3)


@pytest.mark.parametrize("tyres", ["linear", "nonlinear"])
def test_chi_small_fig_1_7(tyres: str) -> None:
    """Fig. 1.7: 0 < chi < 0.012 up to 0.4 g at 10-40 m/s on compact."""
    ay = np.linspace(0.01, 0.4, 12) * G_ACC
    for u in (10.0, 20.0, 30.0, 40.0):
        c = handling_curve(P, "speed", u, ay, tyres=tyres)
        assert c.valid.all()
        assert np.all(c.chi > 0) and np.all(c.chi < 0.012), (u, c.chi.max())


def test_mz2_understeering_fig_1_8() -> None:
    """Fig. 1.8: Mz2 < 0 (understeering) in the constant-speed manoeuvres up to 0.4 g, and
    the larger in size the lower the speed."""
    ay = np.linspace(0.02, 0.4, 10) * G_ACC
    mz = [handling_curve(P, "speed", u, ay, tyres="linear").Mz2 for u in (10, 20, 30, 40)]
    assert all(np.all(m < 0) for m in mz)
    assert np.all(mz[0] < mz[1]) and np.all(mz[1] < mz[2]) and np.all(mz[2] < mz[3])
