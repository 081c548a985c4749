"""Measuring w from two simulated manoeuvres [thesis 2.19-2.21, section 2.7].

The dynamic simulator (chapter 4 model, locked differential via p = p_max) drives two
slow ramps with closed-loop controllers written here: a constant-radius test (steer PI
holding r/u = 1/R, i.e. s = l/R, while the speed rises at 0.1 m/s^2) and a constant-speed
test (throttle PI holding u, steer rising at 0.04 deg/s).  Their handling-curve slopes at
the crossing point give Ks, Ku and so w (2.21), compared with the steady-state surface's
gradient (Magic Formula, exact slips).

Tolerances are stated from what differs between the two models: the dynamic model keeps
the (Fy11 - Fy12) t1 delta/2 yaw term and drops the Mz2 terms of the load transfers
[1.36], the ramps are quasi-steady (du/dt = 0.1 m/s^2 adds about 125 N of drive force),
and the slopes are least-squares fits over ay +- 0.5 m/s^2.  Measured differences are
about 4 % (w_a) and 3 % (w_s); the test allows 10 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lsdiff_env import get_preset
from lsdiff_env.analysis import handling_surface, local_slope, w_from_manoeuvres
from lsdiff_env.vehicle.core import VehicleBatch
from lsdiff_env.vehicle.layout import INPUT, STATE

P = get_preset("compact")
L = P.chassis.l
U0, RADIUS = 20.0, 100.0
AY0 = U0**2 / RADIUS  # 4 m/s^2, the crossing point of both manoeuvres
CONTROL_DT = 0.01


def _ramp(t_end: float, u_ref, steer_law) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-loop run in 3rd gear with a locked differential; returns u, r, steer."""
    car = VehicleBatch(P, 1, dt=1e-3)
    car.reset_car(0, u_ref(0.0), 3)
    car.C[0, INPUT.p_cmd] = P.differential.p_max
    n = int(round(t_end / CONTROL_DT))
    rec = np.zeros((n, 3))
    i_u = i_r = 0.0
    for k in range(n):
        t = k * CONTROL_DT
        u, r = car.S[0, STATE.u], car.S[0, STATE.r]
        e_u = u_ref(t) - u
        i_u += e_u * CONTROL_DT
        steer, i_r = steer_law(t, u, r, i_r)
        car.C[0, INPUT.throttle] = min(max(0.25 + 0.5 * e_u + 0.2 * i_u, 0.0), 1.0)
        car.C[0, INPUT.steer] = steer
        car.advance(round(CONTROL_DT / car.dt))
        rec[k] = car.S[0, STATE.u], car.S[0, STATE.r], steer
    return rec[:, 0], rec[:, 1], rec[:, 2]


def _hold_radius(t: float, u: float, r: float, i_r: float) -> tuple[float, float]:
    s_ref = L / RADIUS
    e_r = s_ref * u / L - r
    i_r += e_r * CONTROL_DT
    return s_ref + 2.0 * i_r + 0.2 * e_r, i_r


def _steer_ramp(t: float, u: float, r: float, i_r: float) -> tuple[float, float]:
    return math.radians(0.8 + 0.04 * t), i_r


@pytest.fixture(scope="module")
def measured() -> dict[str, float]:
    u1, r1, d1 = _ramp(110.0, lambda t: 14.0 + 0.1 * t, _hold_radius)
    u2, r2, d2 = _ramp(80.0, lambda t: U0, _steer_ramp)
    ks = local_slope(u1 * r1, d1 - L * r1 / u1, AY0, 0.5)
    ku = local_slope(u2 * r2, d2 - L * r2 / u2, AY0, 0.5)
    k = int(np.argmin(np.abs(u1 - U0)))
    return {"Ks": ks, "Ku": ku, "H_radius": d1[k] - L * r1[k] / u1[k],
            "s_radius": L * r1[k] / u1[k], "u_radius": u1[k]}


def test_radius_controller_holds_the_radius(measured: dict[str, float]) -> None:
    assert measured["s_radius"] == pytest.approx(L / RADIUS, rel=2e-3)
    assert measured["u_radius"] == pytest.approx(U0, abs=0.05)


def test_measured_w_matches_surface_gradient_2_21(measured: dict[str, float]) -> None:
    """(2.20, 2.21): w_a = Ks, w_s = u^2 (Ku - Ks)/l from the two simulated tests equals
    the gradient of the steady-state handling surface at (ay, s) = (4 m/s^2, l/100 m)."""
    wa, ws = w_from_manoeuvres(measured["Ks"], measured["Ku"], U0, L)
    surf = handling_surface(P, [AY0], [L / RADIUS])
    assert surf.valid.all()
    assert wa == pytest.approx(surf.w[0, 0, 0], rel=0.10)
    assert ws == pytest.approx(surf.w[0, 0, 1], rel=0.10)
    # and the point itself: H of the simulation within 2 % of the steady state
    assert measured["H_radius"] == pytest.approx(surf.H[0, 0], rel=0.02)
