"""Handling surfaces and understeer gradients of chapters 2 and 3 [2.8-2.24, 3.1-3.21]."""

from __future__ import annotations

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.analysis import (
    handling_curve,
    handling_surface,
    handling_surfaces_uv,
    linear_coefficients,
    understeer_gradient,
    w_from_manoeuvres,
)
from lsdiff_env.vehicle.params import G_ACC

P = get_preset("compact")
L = P.chassis.l


def _curve_slope(manoeuvre: str, value: float, ay: float, tyres: str, h: float = 0.01) -> float:
    c = handling_curve(P, manoeuvre, value, [ay - h, ay + h], tyres=tyres)
    assert c.valid.all()
    return float((c.H[1] - c.H[0]) / (2 * h))


@pytest.mark.parametrize("tyres", ["nonlinear", "linear"])
@pytest.mark.parametrize("ay, u", [(2.0, 12.0), (4.0, 20.0), (6.0, 28.0)])
def test_km_from_surface_equals_curve_slope_2_14(tyres: str, ay: float, u: float) -> None:
    """(2.14), Figs. 2.4, 2.5: Km = w . t equals the slope dH/day of the handling curve of
    each manoeuvre through the point: t = (1, l/u^2) at constant speed, (1, 0) at constant
    radius, and Km = w_a/(1 + w_s) at constant steer (2.24).  Tolerance 0.5 %: the curve
    slope is a central difference over +-0.01 m/s^2."""
    s = L * ay / u**2
    surf = handling_surface(P, [ay], [s], tyres=tyres)
    assert surf.valid.all()
    w = surf.w[0, 0]
    delta = float(surf.delta[0, 0])
    cases = {"speed": u, "radius": L / s, "steer": delta}
    for manoeuvre, value in cases.items():
        km = float(understeer_gradient(w, manoeuvre, ay=ay, s=s))
        assert km == pytest.approx(_curve_slope(manoeuvre, value, ay, tyres), rel=5e-3), manoeuvre
    # the surface's own helper agrees
    assert surf.km("speed")[0, 0] == pytest.approx(
        float(understeer_gradient(w, "speed", ay=ay, s=s)))
    # the three manoeuvres give three different Km with a locked differential
    kms = [float(understeer_gradient(w, m, ay=ay, s=s)) for m in ("speed", "radius", "steer")]
    assert min(abs(a - b) for a, b in ((kms[0], kms[1]), (kms[1], kms[2]), (kms[0], kms[2]))) \
        > 0.02 * abs(kms[1])


def test_w_matches_grid_differences() -> None:
    """w from the implicit-function theorem equals the finite differences of H on a grid."""
    ay = np.linspace(2.0, 5.0, 31)
    s = np.linspace(0.03, 0.09, 31)
    surf = handling_surface(P, ay, s)
    assert surf.valid.all()
    da, ds = np.gradient(surf.H, ay, s)
    inner = (slice(1, -1), slice(1, -1))
    # central differences on this grid agree to 2e-4: 1e-3 leaves room, not regressions
    np.testing.assert_allclose(surf.w[..., 0][inner], da[inner], rtol=1e-3)
    np.testing.assert_allclose(surf.w[..., 1][inner], ds[inner], rtol=1e-3)


def test_linear_tyres_w_is_kr_and_f_over_l() -> None:
    """Section 2.4: with linear tyres H = (K0 + G chi) ay + F s / l, so w ~ (K_R, F/l) at
    small ay (chi ~ 0); K_R ~ K0 + G chi."""
    coef = linear_coefficients(P)
    surf = handling_surface(P, [0.05, 0.5], [0.02, 0.1], tyres="linear")
    assert surf.valid.all()
    np.testing.assert_allclose(surf.w[..., 1], coef["F"] / L, rtol=3e-3)  # off by 5e-4
    np.testing.assert_allclose(surf.w[..., 0], coef["K0"], rtol=0.02)  # off by 0.7 %: chi


def test_open_differential_w_has_no_s_component() -> None:
    """Section 2.8: for the single-track (open differential) car H = H(ay), so w_s = 0
    (linear tyres and linearised slips: exactly; Magic Formula: nearly)."""
    ay = np.array([1.0, 3.0, 5.0])
    s = np.array([0.02, 0.06, 0.12])
    lin = handling_surface(P, ay, s, differential="open", tyres="linear")
    np.testing.assert_allclose(lin.w[..., 1], 0.0, atol=1e-6)
    nl = handling_surface(P, ay, s, differential="open", slips="linearised")
    assert np.all(np.abs(nl.w[..., 1]) < 0.05 * np.abs(nl.w[..., 0]) * ay[:, None] / s[None, :])


def test_surface_marks_points_beyond_grip() -> None:
    """No steady state beyond the grip limit: NaN, valid False and a reason, in H and w."""
    surf = handling_surface(P, np.array([2.0, 12.0]), np.array([0.05, 0.1]))
    assert surf.valid[0].all() and not surf.valid[1].any()
    assert np.isnan(surf.H[1]).all() and np.isnan(surf.w[1]).all()
    assert all(r != "ok" for r in surf.reasons[1])
    d = surf.to_dict()
    assert d["H"][1][0] is None and d["valid"][0] == [True, True]


def test_understeer_gradient_arguments() -> None:
    w = np.array([[0.004, 0.2], [0.005, 0.3]])
    np.testing.assert_allclose(understeer_gradient(w, "radius"), w[:, 0])
    np.testing.assert_allclose(understeer_gradient(w, "steer"), w[:, 0] / (1 + w[:, 1]))
    np.testing.assert_allclose(understeer_gradient(w, 0.01), w[:, 0] + 0.01 * w[:, 1])
    ay, s = np.array([2.0, 4.0]), np.array([0.05, 0.05])
    np.testing.assert_allclose(understeer_gradient(w, "speed", ay=ay, s=s),
                               w[:, 0] + s / ay * w[:, 1])
    with pytest.raises(ValueError, match="needs the point's ay and s"):
        understeer_gradient(w, "speed")
    with pytest.raises(ValueError, match="'zigzag'"):
        understeer_gradient(w, "zigzag")
    with pytest.raises(ValueError, match="length 2"):
        understeer_gradient(np.ones(3), "radius")


def test_w_from_manoeuvres_2_21_inverts_2_20() -> None:
    """(2.20) -> (2.21): Ks = w_a, Ku = w_a + w_s l/u^2, solved back for w."""
    wa, ws, u = 0.0045, 0.21, 18.0
    ks, ku = wa, wa + ws * L / u**2
    assert w_from_manoeuvres(ks, ku, u, L) == pytest.approx((wa, ws))
    with pytest.raises(ValueError, match="u = -1"):
        w_from_manoeuvres(ks, ku, -1.0, L)


U = np.linspace(10.0, 30.0, 6)
DELTA = np.radians(np.linspace(0.5, 3.0, 6))


def test_open_differential_e_parallel_f_3_21() -> None:
    """(3.21): for the open differential e = grad A and f = grad Y are parallel (the
    contour lines of A and Y coincide), so Km = (e . t)/(f . t) does not depend on t."""
    lin = handling_surfaces_uv(P, U, DELTA, differential="open", tyres="linear")
    assert lin.valid.all()
    assert np.nanmax(lin.parallelism()) < 1e-6
    for m in ("steer", "radius", [1.0, 0.3]):
        np.testing.assert_allclose(lin.km(m), lin.km("speed"), rtol=1e-5)
    nl = handling_surfaces_uv(P, U, DELTA, differential="open")
    assert nl.valid.all()
    assert np.nanmax(nl.parallelism()) < 2e-3  # combined slip: nearly parallel
    low = nl.Y < 0.5 * G_ACC  # near the limit small angles still move Km
    np.testing.assert_allclose(nl.km("steer")[low], nl.km("speed")[low], rtol=0.03)


def test_locked_differential_e_not_parallel_f() -> None:
    """Chapter 3: with a locked differential e and f are not parallel, so Km depends on
    the manoeuvre (Figs. 3.2, 3.6)."""
    uv = handling_surfaces_uv(P, U, DELTA, tyres="linear")
    assert uv.valid.all()
    assert np.nanmin(uv.parallelism()) > 1e-5  # open differential: < 1e-6
    assert np.all(np.abs(uv.km("steer") / uv.km("speed") - 1) > 0.02)


def test_uv_surfaces_agree_with_handling_surface_3_12() -> None:
    """(3.12) and (2.14) describe the same car: at the point (u, delta) the constant-speed
    Km = (e . t)/(f . t), t = (0, 1), equals w . (1, l/u^2) of H(ay, s) at the same
    (ay, s), and A = H, Y = ay there."""
    uv = handling_surfaces_uv(P, [15.0, 25.0], np.radians([1.0, 2.0]))
    assert uv.valid.all()
    for i in range(2):
        for j in range(2):
            ay, s = float(uv.Y[i, j]), float(uv.s[i, j])
            surf = handling_surface(P, [ay], [s])
            assert surf.H[0, 0] == pytest.approx(uv.A[i, j], rel=1e-7)
            assert surf.delta[0, 0] == pytest.approx(uv.delta[j], rel=1e-7)
            for m in ("speed", "steer", "radius"):
                km_h = float(understeer_gradient(surf.w[0, 0], m, ay=ay, s=s))
                assert uv.km(m)[i, j] == pytest.approx(km_h, rel=1e-3), m


def test_uv_marks_points_without_steady_state() -> None:
    """A large steer angle at high speed has no steady state: NaN and a reason."""
    uv = handling_surfaces_uv(P, [10.0, 40.0], np.radians([1.0, 12.0]))
    assert uv.valid[0, 0] and uv.valid[1, 0] and not uv.valid[1, 1]
    assert np.isnan(uv.A[1, 1]) and np.isnan(uv.e[1, 1]).all()
    assert uv.reasons[1, 1] != "ok"


def test_any_pair_fixes_the_same_steady_state_2_5() -> None:
    """(2.4)-(2.6): seven unknowns, any two fixed: (ay, s), (ay, u), (u, R), (u, delta),
    (ay, delta) and (delta, R) all give back the same equilibrium."""
    from lsdiff_env.analysis import steady_state

    ref = steady_state(P, ay=4.0, s=0.05)
    assert ref["valid"] and ref["reason"] == "ok"
    u, delta, R = ref["u"], ref["delta"], L / 0.05
    for pair in ({"ay": 4.0, "u": u}, {"u": u, "R": R}, {"u": u, "delta": delta},
                 {"ay": 4.0, "delta": delta}, {"delta": delta, "R": R}, {"s": 0.05, "u": u}):
        got = steady_state(P, **pair)
        assert got["valid"], pair
        for k in ("ay", "s", "u", "delta", "chi", "Mz2"):
            assert got[k] == pytest.approx(ref[k], rel=1e-6, abs=1e-9), (pair, k)
    with pytest.raises(ValueError, match="exactly two"):
        steady_state(P, ay=4.0)
    with pytest.raises(ValueError, match="not s and R"):
        steady_state(P, s=0.05, R=50.0)
    beyond = steady_state(P, ay=15.0, s=0.05)
    assert not beyond["valid"] and np.isnan(beyond["H"])
