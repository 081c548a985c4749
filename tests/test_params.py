"""Vehicle parameters: validation, presets, TOML round trip."""

import dataclasses

import pytest

import lsdiff_env
from lsdiff_env.vehicle.io import load_params, params_from_dict, params_to_dict, save_params


@pytest.mark.parametrize("name", lsdiff_env.PRESETS)
def test_presets_build_and_round_trip_through_toml(name, tmp_path):
    params = lsdiff_env.get_preset(name)
    assert params.name == name
    path = tmp_path / f"{name}.toml"
    save_params(params, path)
    assert load_params(path) == params


def test_presets_use_a_static_capacity_above_the_kinetic_one():
    for name in lsdiff_env.PRESETS:
        diff = lsdiff_env.get_preset(name).differential
        assert diff.ks == pytest.approx(1.1 * diff.kc)


def test_f1_preset_has_the_published_figures():
    # Perantoni and Limebeer (2014), quoted by the simulator issue
    p = lsdiff_env.get_preset("f1")
    c, a = p.chassis, p.aero
    assert (c.m, c.J, c.a1, c.a2, c.h, c.t1, c.t2) == (660.0, 450.0, 1.8, 1.6, 0.30, 1.46, 1.46)
    assert (a.S, a.cx, a.cz) == (1.5, 0.9, 3.0)


def test_unknown_preset_lists_the_names():
    with pytest.raises(ValueError, match="compact, sports, gt, f1"):
        lsdiff_env.get_preset("tractor")


@pytest.mark.parametrize(
    ("group", "field", "value", "message"),
    [
        ("chassis", "m", -1.0, "Chassis.m = -1.0"),
        ("chassis", "d1", 0.9, "Chassis.d1"),
        ("chassis", "J", float("nan"), "Chassis.J"),
        ("differential", "ks", 0.01, "Differential.ks"),
        ("differential", "p_max", 0.0, "Differential.p_max"),
        ("brakes", "front_bias", 1.5, "Brakes.front_bias"),
        ("aero", "balance", -0.1, "Aero.balance"),
    ],
)
def test_bad_values_name_the_field_value_and_range(group, field, value, message):
    params = lsdiff_env.get_preset("sports")
    with pytest.raises(ValueError, match=message) as info:
        dataclasses.replace(getattr(params, group), **{field: value})
    assert "expected" in str(info.value)


@pytest.mark.parametrize(("field", "value"), [("q1", 0.0), ("q1", 1e-5), ("q3", -1.0),
                                               ("E", 1.2), ("C", 2.5), ("radius", 0.0)])
def test_bad_tyre_coefficients_are_rejected(field, value):
    tyre = lsdiff_env.get_preset("sports").tyres.rear
    with pytest.raises(ValueError, match=f"TyreParams.{field}"):
        dataclasses.replace(tyre, **{field: value})


def test_gearbox_validation():
    d = lsdiff_env.get_preset("sports").driveline
    with pytest.raises(ValueError, match="gear_ratios"):
        dataclasses.replace(d, gear_ratios=(1.0, 2.0))
    with pytest.raises(ValueError, match="engine_torque"):
        dataclasses.replace(d, engine_torque=(1.0, 2.0))
    with pytest.raises(ValueError, match="gear = 9"):
        d.tau(9)
    assert d.tau(1) == pytest.approx(1.0 / (d.gear_ratios[0] * d.final_drive))
    assert d.tau(1) < 1.0  # tau = Wc/We is below one (MODEL.md, "Frames, indices, signs")


def test_tyre_load_range_is_checked_against_the_static_load():
    params = lsdiff_env.get_preset("sports")
    heavy = dataclasses.replace(params.chassis, m=30000.0)
    with pytest.raises(ValueError, match="q1 Fz \\+ q2 reaches zero"):
        dataclasses.replace(params, chassis=heavy)


def test_toml_errors_name_the_problem():
    data = params_to_dict(lsdiff_env.get_preset("sports"))
    data["chassis"]["mass"] = 1.0
    with pytest.raises(ValueError, match="unknown keys \\['mass'\\]"):
        params_from_dict(data)
    del data["chassis"]["mass"]
    del data["brakes"]
    with pytest.raises(ValueError, match="brakes"):
        params_from_dict(data)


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
    with pytest.raises(ValueError, match="pedal = 1.5"):
        b.wheel_torques(1.5)
