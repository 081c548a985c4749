"""Facts the compiled core and the Python helpers share are computed in one place."""

from __future__ import annotations

import pytest

import lsdiff_env
from lsdiff_env.vehicle.layout import (
    P_FZ1_STATIC,
    P_FZ2_STATIC,
    P_HALF_RHO_S,
    pack_params,
)
from lsdiff_env.vehicle.tyre import MIN_FRICTION_SHARE, magic_formula


@pytest.mark.parametrize("preset", lsdiff_env.PRESETS)
def test_packed_row_holds_the_parameters_derived_values(preset: str) -> None:
    car = lsdiff_env.get_preset(preset)
    row = pack_params(car)
    assert (row[P_FZ1_STATIC], row[P_FZ2_STATIC]) == car.static_loads()
    assert row[P_HALF_RHO_S] == car.aero.half_rho_s
    c = car.chassis
    assert 2.0 * row[P_FZ2_STATIC] == c.m * lsdiff_env.vehicle.params.G_ACC * c.a1 / c.l


def test_friction_is_clipped_like_the_tyre_model_beyond_its_load_range() -> None:
    tyre = lsdiff_env.get_preset("sports").tyres.front
    fz = 1.5 * tyre.max_load
    assert tyre.friction(fz) == MIN_FRICTION_SHARE * tyre.q2
    # large-slip force of the Magic Formula (C = 1.5 -> sin(C pi/2)) at the clipped peak
    s = 1e3
    ft = magic_formula(s, fz, 1.0, tyre.q1, tyre.q2, tyre.q3, tyre.q4, tyre.C, 0.0) * s
    assert ft <= tyre.friction(fz) * fz * (1 + 1e-12)


def test_brake_split_matches_the_bias() -> None:
    b = lsdiff_env.get_preset("sports").brakes
    front, front2, rear, rear2 = b.wheel_torques(0.4)
    assert front == front2 and rear == rear2
    assert front + front2 + rear + rear2 == pytest.approx(0.4 * b.max_torque)
    assert (front + front2) == pytest.approx(0.4 * b.max_torque * b.front_bias)
