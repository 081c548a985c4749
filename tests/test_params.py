"""Vehicle parameters: presets, TOML round trip, derived quantities (their validation is in
test_bad_input.py)."""

import math

import pytest
import tomli_w

import lsdiff_env
from lsdiff_env import get_preset
from lsdiff_env.vehicle.io import load_params, params_to_dict, save_params


@pytest.mark.parametrize("name", lsdiff_env.PRESETS)
def test_presets_build_and_round_trip_through_toml(name, tmp_path):
    params = lsdiff_env.get_preset(name)
    assert params.name == name
    path = tmp_path / f"{name}.toml"
    save_params(params, path)
    assert load_params(path) == params


def test_engine_speeds_in_rpm_are_read_in_rad_per_s(tmp_path):
    """A vehicle file may give its engine speeds in rpm (as the presets' files do)."""
    data = params_to_dict(get_preset("sports"))
    speeds = data["driveline"].pop("engine_speed")
    data["driveline"]["engine_speed_rpm"] = [w * 60.0 / (2.0 * math.pi) for w in speeds]
    data["driveline"]["rev_limit_rpm"] = 8000
    del data["driveline"]["rev_limit"]
    path = tmp_path / "car.toml"
    path.write_text(tomli_w.dumps(data))
    d = load_params(path).driveline
    assert d.engine_speed == pytest.approx(speeds, rel=1e-15)
    assert d.rev_limit == pytest.approx(8000 * 2.0 * math.pi / 60.0, rel=1e-15)


def test_presets_use_a_static_capacity_above_the_kinetic_one():
    for name in lsdiff_env.PRESETS:
        diff = lsdiff_env.get_preset(name).differential
        assert diff.ks == pytest.approx(1.1 * diff.kc)


def test_f1_preset_has_the_published_figures():
    # Perantoni and Limebeer (2014), the source named in the f1 preset's docstring
    p = lsdiff_env.get_preset("f1")
    c, a = p.chassis, p.aero
    assert (c.m, c.J, c.a1, c.a2, c.h, c.t1, c.t2) == (660.0, 450.0, 1.8, 1.6, 0.30, 1.46, 1.46)
    assert (a.S, a.cx, a.cz) == (1.5, 0.9, 3.0)


def test_gearbox_tau_is_clutch_over_engine_speed():
    d = lsdiff_env.get_preset("sports").driveline
    assert d.tau(1) == pytest.approx(1.0 / (d.gear_ratios[0] * d.final_drive))
    assert d.tau(1) < 1.0  # tau = Wc/We is below one (docs/model.md, section 1)


def test_load_transfer_coefficients_match_4_12():
    c = lsdiff_env.get_preset("sports").chassis
    b1, b2 = c.load_transfer
    k = c.k_phi1 + c.k_phi2
    d = (c.a2 * c.d1 + c.a1 * c.d2) / c.l
    assert b1 == pytest.approx((c.a2 * c.d1 / c.l + c.k_phi1 / k * (c.h - d)) / c.t1)
    # total roll moment: B1 t1 + B2 t2 = h (the roll axis carries the rest) [4.11-4.13]
    assert b1 * c.t1 + b2 * c.t2 == pytest.approx(c.h)


def test_brake_pedal_maps_to_wheel_torques_with_the_bias():
    b = lsdiff_env.get_preset("sports").brakes
    front, _, rear, _ = b.wheel_torques(1.0)
    assert 2 * (front + rear) == pytest.approx(b.max_torque)
    assert front / (front + rear) == pytest.approx(b.front_bias)
