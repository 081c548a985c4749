"""Every public entry point refuses bad input with a message that names it.

One table per entry point: (input, words the message must hold).  The words are the
field or option name and its unit or range, so a generic error (a ``TypeError`` from deep
inside, Python's "missing 1 required positional argument", a traceback) fails the test.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import tomli_w

import lsdiff_env
from agents.bench.oracle import schedule_policy
from lsdiff_env import Inputs, simulate
from lsdiff_env.analysis import (
    SteadyStateSolver,
    handling_curve,
    handling_surface,
    handling_surfaces_uv,
    linear_coefficients,
    steady_state,
    understeer_gradient,
)
from lsdiff_env.analysis.cli import main as handling_main
from lsdiff_env.analysis.handling import w_from_manoeuvres
from lsdiff_env.envs import LSDiffCornerVectorEnv
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.envs.corner import check_action
from lsdiff_env.scenario.driver import DriverParams, grip_limit
from lsdiff_env.scenario.track import CornerGeometry
from lsdiff_env.vehicle.core import VehicleBatch
from lsdiff_env.vehicle.driveline import automatic_gear, gear_for_speed
from lsdiff_env.vehicle.io import load_params, params_from_dict, params_to_dict, save_params
from lsdiff_env.vehicle.layout import NT

SPORTS = lsdiff_env.get_preset("sports")
NAN, INF = math.nan, math.inf
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def expect(thunk: Callable[[], Any], words: tuple[str, ...],
           error: type[BaseException] = ValueError) -> None:
    with pytest.raises(error) as info:
        thunk()
    message = str(info.value)
    missing = [w for w in words if w not in message]
    assert not missing, f"message {message!r} lacks {missing}"


# --- vehicle parameters ------------------------------------------------------------------
# (group, field, value, words): dataclasses.replace on the sports preset's group
PARAMS = [
    ("chassis", "m", 1.5, ("Chassis.m = 1.5", "kg", "expected 50 <= m <= 50000", "tonnes")),
    ("chassis", "m", 1.5e6, ("Chassis.m", "kg", "50000")),
    ("chassis", "m", True, ("Chassis.m = True", "number in kg", "bool")),
    ("chassis", "m", "heavy", ("Chassis.m = 'heavy'", "number in kg", "str")),
    ("chassis", "m", None, ("Chassis.m = None", "number in kg")),
    ("chassis", "m", NAN, ("Chassis.m = nan", "finite")),
    ("chassis", "J", -1.0, ("Chassis.J = -1.0", "kg m^2")),
    ("chassis", "J", NAN, ("Chassis.J = nan", "expected a finite number in kg m^2")),
    ("chassis", "a1", 1350.0, ("Chassis.a1 = 1350.0", " m ", "mm")),
    ("chassis", "a2", 0.0, ("Chassis.a2", "0.1 <= a2 <= 10 m")),
    ("chassis", "t1", 1560.0, ("Chassis.t1 = 1560.0", "0.3 <= t1 <= 3.5 m", "mm")),
    ("chassis", "t2", 158.0, ("Chassis.t2", "0.3 <= t2 <= 3.5 m")),
    ("chassis", "h", 480.0, ("Chassis.h", "0.05 <= h <= 3 m")),
    ("chassis", "d1", 0.9, ("Chassis.d1", "expected 0 <= d1 < h")),
    ("chassis", "d2", "low", ("Chassis.d2", "number in m")),
    ("chassis", "k_phi1", 70.0, ("Chassis.k_phi1", "N m/rad", "kN")),
    ("chassis", "k_phi2", INF, ("Chassis.k_phi2", "finite")),
    ("aero", "S", 20000.0, ("Aero.S", "m^2", "cm^2")),
    ("aero", "cx", -0.3, ("Aero.cx", "0 <= cx <= 3")),
    ("aero", "cz", 30.0, ("Aero.cz", "0 <= cz <= 6")),
    ("aero", "balance", 1.2, ("Aero.balance", "0 <= balance <= 1")),
    ("aero", "balance", -0.1, ("Aero.balance = -0.1", "expected 0 <= balance <= 1")),
    ("aero", "rho", 1200.0, ("Aero.rho", "kg/m^3")),
    ("aero", "drag_height", -1.0, ("Aero.drag_height", " m ")),
    ("driveline", "rev_limit", 8000.0, ("Driveline.rev_limit = 8000.0", "rad/s", "rpm")),
    ("driveline", "idle_speed", 900.0, ("Driveline.idle_speed", "rad/s", "rpm")),
    ("driveline", "engine_speed", tuple(1000.0 * k for k in range(1, 9)),  # the map in rpm
     ("Driveline.engine_speed[3] = 4000.0", "rad/s", "rpm")),
    ("driveline", "engine_speed", 500.0, ("Driveline.engine_speed", "list of numbers")),
    ("driveline", "engine_speed", (100.0, "x"), ("engine_speed[1]", "number in rad/s")),
    ("driveline", "engine_torque", (1.0, 2.0), ("engine_torque", "as many points")),
    ("driveline", "engine_torque", (-1.0,) + SPORTS.driveline.engine_torque[1:],
     ("Driveline.engine_torque[0]", "N m")),
    ("driveline", "gear_ratios", (4.0, True), ("Driveline.gear_ratios[1] = True", "bool")),
    ("driveline", "gear_ratios", (1.0, 2.0), ("gear_ratios", "falling")),
    ("driveline", "gear_ratios", (40.0, 2.0), ("Driveline.gear_ratios[0]", "0.2 <=")),
    ("driveline", "final_drive", 0.0, ("Driveline.final_drive", "1 <= final_drive <= 15")),
    ("driveline", "drag_coeff", 50.0, ("Driveline.drag_coeff", "N m s/rad")),
    ("driveline", "drag_torque0", -5.0, ("Driveline.drag_torque0", "N m")),
    ("driveline", "Je", 250.0, ("Driveline.Je", "kg m^2")),
    ("driveline", "Jc", 0.0, ("Driveline.Jc", "kg m^2")),
    ("driveline", "Ja", 1300.0, ("Driveline.Ja", "kg m^2")),
    ("driveline", "Jw", -1.2, ("Driveline.Jw", "kg m^2")),
    ("differential", "ld", 80.0, ("Differential.ld", " m ", "mm")),
    ("differential", "hd", 0.0, ("Differential.hd", "0.005 <= hd <= 0.5 m")),
    ("differential", "kc", 0.0, ("Differential.kc", "0 < kc <= 1 m")),
    ("differential", "ks", 0.01, ("Differential.ks", "expected 0.04 <= ks", "kinetic kc")),
    ("differential", "p_max", 20.0, ("Differential.p_max = 20.0", " N ", "expected 100 <= p_max",
                                      "kN")),
    ("differential", "eps", 0.0, ("Differential.eps", "rad/s")),
    ("differential", "actuator_tau", 30.0, ("Differential.actuator_tau", " s ", "ms")),
    ("differential", "actuator_rate", 0.0, ("Differential.actuator_rate", "N/s")),
    ("brakes", "max_torque", 8.0, ("Brakes.max_torque = 8.0", "N m", "kN m")),
    ("brakes", "front_bias", 1.5, ("Brakes.front_bias", "expected 0 <= front_bias <= 1")),
]

TYRES = [
    ("radius", 330.0, ("TyreParams.radius = 330.0", " m ", "mm")),
    ("radius", 0.0, ("TyreParams.radius", "0.1 <= radius <= 1.5 m")),
    ("q1", 0.0, ("TyreParams.q1", "q1 < 0", "1/N")),
    ("q1", -0.02, ("TyreParams.q1", "per kN")),
    ("q2", 0.0, ("TyreParams.q2", "0 < q2 <= 4")),
    ("q3", 70.0, ("TyreParams.q3", " N ", "kN")),
    ("q4", 5.0, ("TyreParams.q4", " N ", "kN")),
    ("C", 2.5, ("TyreParams.C", "0 < C < 2")),
    ("E", 1.2, ("TyreParams.E", "E <= 1")),
    ("E", "flat", ("TyreParams.E = 'flat'", "number")),
    ("model", True, ("TyreParams.model = True", "magic_formula")),  # was model 1
    ("model", "pacejka", ("TyreParams.model = 'pacejka'", "magic_formula")),
]


@pytest.mark.parametrize(("group", "name", "value", "words"), PARAMS)
def test_vehicle_parameters(group: str, name: str, value: Any, words: tuple[str, ...]) -> None:
    expect(lambda: dataclasses.replace(getattr(SPORTS, group), **{name: value}), words)


@pytest.mark.parametrize(("name", "value", "words"), TYRES)
def test_tyre_parameters(name: str, value: Any, words: tuple[str, ...]) -> None:
    expect(lambda: dataclasses.replace(SPORTS.tyres.rear, **{name: value}), words)


@pytest.mark.parametrize(("change", "words"), [
    ({"chassis": SPORTS.aero}, ("VehicleParams.chassis", "expected a Chassis")),
    ({"name": 3}, ("VehicleParams.name", "string")),
    ({"tyres": SPORTS.tyres.front}, ("VehicleParams.tyres", "expected a Tyres")),
    ({"chassis": dataclasses.replace(SPORTS.chassis, m=30000.0)},
     ("tyres.front: static load 73575 N", "q1 Fz + q2 reaches zero", "make q1 closer to 0")),
])
def test_vehicle_groups(change: dict[str, Any], words: tuple[str, ...]) -> None:
    expect(lambda: dataclasses.replace(SPORTS, **change), words)


def test_numpy_numbers_are_numbers() -> None:
    chassis = dataclasses.replace(SPORTS.chassis, m=np.float32(1500.0), J=np.int64(2400))
    assert chassis.m == 1500.0
    tel = simulate(SPORTS, lambda t: Inputs(steer=np.float32(0.01), throttle=np.float64(0.2),
                                            gear=np.int64(2)), 0.02, initial_gear=np.int32(2))
    assert tel.gear[-1] == 2
    expect(lambda: dataclasses.replace(SPORTS.chassis, m=np.bool_(True)), ("Chassis.m", "bool"))


def test_presets_validate_and_wrong_axle_type_is_named() -> None:
    for name in lsdiff_env.PRESETS:
        assert lsdiff_env.get_preset(name).name == name
    expect(lambda: lsdiff_env.get_preset("tractor"),
           ("unknown vehicle preset 'tractor'", "compact, sports, gt, f1"))
    expect(lambda: dataclasses.replace(SPORTS.tyres, rear=1.0), ("Tyres.rear", "TyreParams"))


DRIVER = [
    ("max_steer", 17.0, ("DriverParams.max_steer = 17.0", "rad", "degrees")),
    ("max_steer", 0.0, ("DriverParams.max_steer", "0 < max_steer <= 1 rad")),
    ("preview_time", 1e300, ("DriverParams.preview_time = 1e+300", " s ")),
    ("lift_lag", 80.0, ("DriverParams.lift_lag", " s ", "ms")),
    ("steer_rate", -0.6, ("DriverParams.steer_rate", "rad/s")),
    ("overask", NAN, ("DriverParams.overask", "finite")),
    ("brake_share", 1.5, ("DriverParams.brake_share", "0 < brake_share <= 1")),
    ("update_dt", 10.0, ("DriverParams.update_dt", " s ", "ms")),
    ("speed_gain", True, ("DriverParams.speed_gain = True", "bool")),
    ("beta_lift", 5.0, ("DriverParams.beta_lift", "rad", "degrees")),
    ("min_gear_time", 1000.0, ("DriverParams.min_gear_time", " s ")),
    ("upshift", 0.5, ("DriverParams.upshift", "downshift < upshift")),
]


@pytest.mark.parametrize(("name", "value", "words"), DRIVER)
def test_driver_parameters(name: str, value: Any, words: tuple[str, ...]) -> None:
    expect(lambda: DriverParams(**{name: value}), words)


# --- TOML --------------------------------------------------------------------------------
def _edit(change: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    data = params_to_dict(SPORTS)
    change(data)
    return data


def _set(table: str, key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def change(data: dict[str, Any]) -> None:
        node = data
        for part in table.split("."):
            node = node[part]
        node[key] = value
    return change


def _drop(table: str, key: str | None = None) -> Callable[[dict[str, Any]], None]:
    def change(data: dict[str, Any]) -> None:
        if key is None:
            del data[table]
        else:
            del data[table][key]
    return change


TOML = [
    (_set("chassis", "m", True), ("car.toml", "[chassis]", "Chassis.m = True", "number in kg")),
    (_set("chassis", "m", "heavy"), ("car.toml", "[chassis]", "Chassis.m = 'heavy'", "kg")),
    (_set("chassis", "m", 1.5), ("car.toml", "[chassis]", "tonnes")),
    (_set("chassis", "mass", 1500.0), ("car.toml", "[chassis]", "unknown keys ['mass']",
                                       "spelling")),
    (_drop("chassis", "m"), ("car.toml", "[chassis]", "lacks the keys ['m']", "save_params")),
    (_drop("brakes"), ("car.toml", "lacks the tables ['brakes']")),
    (_set("tyres.front", "radius", 330.0), ("car.toml", "[tyres.front]", "TyreParams.radius",
                                            "mm")),
    (_drop("tyres", "rear"), ("car.toml", "[tyres]", "[tyres.rear]")),
    (_set("driveline", "rev_limit", 8000.0), ("car.toml", "[driveline]", "rpm")),
    (_set("driveline", "rev_limit_rpm", 8000), ("car.toml", "[driveline]", "both rev_limit",
                                                "rev_limit_rpm", "keep one")),
    (lambda d: d["driveline"].update(idle_speed_rpm="900", idle_speed=None) or
     d["driveline"].pop("idle_speed"), ("car.toml", "idle_speed_rpm = '900'", "rpm")),
    (lambda d: d["driveline"].update(rev_limit_rpm=80000) or d["driveline"].pop("rev_limit"),
     ("car.toml", "Driveline.rev_limit", "the file gives rev_limit_rpm = 80000 rpm")),
    (lambda d: d["driveline"].update(rev_limt_rpm=8000) or d["driveline"].pop("rev_limit"),
     ("car.toml", "unknown keys ['rev_limt_rpm']", "'rev_limit_rpm'")),
    (_drop("driveline", "idle_speed"), ("car.toml", "lacks the keys", "idle_speed (or "
                                        "idle_speed_rpm)")),
    (_set("driveline", "gear_ratios", 3.0), ("car.toml", "[driveline]", "gear_ratios",
                                             "list of numbers")),
    (_set("differential", "p_max", [1.0, 2.0]), ("car.toml", "[differential]", "p_max",
                                                 "number in N")),
    (lambda d: d.update(engine={"power": 300.0}),
     ("car.toml", "unknown tables or keys ['engine']")),
    (lambda d: d.update(name=7), ("car.toml", "name = 7", "string")),
    (lambda d: d.update(chassis=5), ("car.toml", "[chassis] must be a TOML table")),
]


@pytest.mark.parametrize(("change", "words"), TOML)
def test_toml_values(change: Callable[[dict[str, Any]], None], words: tuple[str, ...],
                     tmp_path: Path) -> None:
    path = tmp_path / "car.toml"
    path.write_text(tomli_w.dumps(_edit(change)))
    expect(lambda: load_params(path), words)


def test_toml_files(tmp_path: Path) -> None:
    expect(lambda: load_params(tmp_path / "nofile.toml"),
           ("nofile.toml", "does not exist", "preset"), FileNotFoundError)
    expect(lambda: load_params(tmp_path), ("is a folder",), FileNotFoundError)
    bad = tmp_path / "bad.toml"
    bad.write_text("[chassis\nm = 1")
    expect(lambda: load_params(bad), ("bad.toml", "not valid TOML"))
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00m")
    expect(lambda: load_params(binary), ("binary.toml", "UTF-8"))
    good = tmp_path / "good.toml"
    save_params(SPORTS, good)
    assert load_params(good) == SPORTS  # the guards refuse nothing valid
    expect(lambda: params_from_dict([1, 2]), ("expected a table of parameter groups",))
    expect(lambda: params_from_dict(_edit(_set("chassis", "mass", 1.0))),
           ("[chassis] has unknown keys ['mass']", "check the spelling"))
    expect(lambda: params_from_dict(_edit(_drop("brakes"))),
           ("lacks the tables ['brakes']", "save_params"))


# --- simulate and Inputs -----------------------------------------------------------------
SIM = [
    ({"dt": 0.1}, ("simulate.dt = 0.1", "0.0001 <= dt <= 0.01 s")),
    ({"dt": 0.0}, ("simulate.dt", " s ")),
    ({"dt": "1ms"}, ("simulate.dt = '1ms'", "number in s")),
    ({"control_dt": 0.0155}, ("control_dt = 0.0155", "whole multiple of dt")),
    ({"control_dt": 5.0}, ("simulate.control_dt", "<= 1 s")),
    ({"t_end": -1.0}, ("simulate.t_end = -1.0", "positive time in s")),
    ({"t_end": NAN}, ("simulate.t_end", "finite")),
    ({"t_end": 1e7}, ("simulate.t_end", "GiB", "shorten t_end")),
    ({"initial_speed": 1e6}, ("simulate.initial_speed = 1000000.0", "m/s", "150")),
    ({"initial_speed": -3.0}, ("simulate.initial_speed", "0 <= initial_speed")),
    ({"initial_speed": None}, ("simulate.initial_speed = None", "number in m/s")),
    ({"initial_gear": 9}, ("simulate.initial_gear = 9", "1..6")),
    ({"initial_gear": 2.0}, ("simulate.initial_gear = 2.0", "integer")),
    ({"initial_gear": True}, ("simulate.initial_gear = True", "integer")),
    ({"mu": -0.5}, ("simulate.mu", "friction scale")),
    ({"mu": (1.0, 1.0)}, ("simulate.mu", "4 values")),
    ({"mu": NAN}, ("simulate.mu = nan", "finite road friction scale >= 0")),
    ({"params": "sports"}, ("params = 'sports'", "VehicleParams")),
]


@pytest.mark.parametrize(("options", "words"), SIM)
def test_simulate_options(options: dict[str, Any], words: tuple[str, ...]) -> None:
    kwargs = {"params": SPORTS, "inputs": lambda t: Inputs(), "t_end": 0.05, **options}
    expect(lambda: simulate(**kwargs), words)


INPUTS = [
    ({"steer": 10.0}, ("t = 0.000 s", "Inputs.steer = 10.0", "-1 <= steer <= 1 rad")),
    ({"steer": NAN}, ("Inputs.steer = nan", "finite")),
    ({"steer": "left"}, ("Inputs.steer = 'left'", "number in rad")),
    ({"throttle": 1.5}, ("Inputs.throttle = 1.5", "0 <= throttle <= 1")),
    ({"throttle": -0.1}, ("Inputs.throttle", "0 <= throttle <= 1")),
    ({"throttle": None}, ("Inputs.throttle = None", "number")),
    ({"p": -1.0}, ("Inputs.p = -1.0", "p >= 0 N")),
    ({"p": INF}, ("Inputs.p = inf", "finite")),
    ({"brake": (-1.0, 0.0, 0.0, 0.0)}, ("Inputs.brake[0] = -1.0", "N m")),
    ({"brake": (0.0, 0.0, 0.0, 1e9)}, ("Inputs.brake[3]", "brakes.max_torque")),
    ({"brake": (0.0, 0.0)}, ("Inputs.brake", "4 wheel torques")),
    ({"brake": 100.0}, ("Inputs.brake = 100.0", "4 wheel torques")),
    ({"gear": 0}, ("Inputs.gear = 0", "1..6")),
    ({"gear": 1.5}, ("Inputs.gear = 1.5", "integer")),
]


@pytest.mark.parametrize(("fields", "words"), INPUTS)
def test_simulate_inputs(fields: dict[str, Any], words: tuple[str, ...]) -> None:
    expect(lambda: simulate(SPORTS, lambda t: Inputs(**fields), 0.05), words)


def test_inputs_are_checked_at_the_time_they_go_bad() -> None:
    expect(lambda: simulate(SPORTS, lambda t: Inputs(steer=2.0 if t > 0.02 else 0.0), 0.05),
           ("t = 0.030 s", "Inputs.steer = 2.0"))
    expect(lambda: simulate(SPORTS, lambda t: (0.0, 0.5), 0.05),
           ("t = 0.000 s", "expected an Inputs"))


# --- analysis functions ------------------------------------------------------------------
AY = np.linspace(1.0, 6.0, 4)
ANALYSIS = [
    (lambda: handling_curve(SPORTS, "drift", 10.0, AY), ("manoeuvre = 'drift'", "speed")),
    (lambda: handling_curve(SPORTS, "speed", -5.0, AY), ("speed value = -5.0", "m/s")),
    (lambda: handling_curve(SPORTS, "radius", 0.0, AY), ("radius value = 0.0", " m")),
    (lambda: handling_curve(SPORTS, "steer", 2.0, AY), ("steer value = 2.0",)),
    (lambda: handling_curve(SPORTS, "speed", 20.0, [NAN]), ("ay", "non-finite")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, []), ("ay", "non-empty")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, AY, differential="welded"),
     ("differential = 'welded'", "'locked' or 'open'")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, AY, tyres="slick"),
     ("tyres = 'slick'", "'linear' or 'nonlinear'")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, AY, slips="rough"),
     ("slips = 'rough'", "'exact' or 'linearised'")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, AY, mu=-1.0),
     ("mu = -1.0", "road friction scale")),
    (lambda: handling_surface(SPORTS, AY, [[0.1, 0.2]]), ("s", "1-D")),
    (lambda: handling_surfaces_uv(SPORTS, [INF], [0.01]), ("u", "non-finite")),
    (lambda: steady_state(SPORTS, ay=3.0), ("exactly two of ay, s, u, delta, R",)),
    (lambda: steady_state(SPORTS, ay=3.0, R=-5.0), ("R = -5.0", "turning radius > 0 m")),
    (lambda: handling_curve("sports", "speed", 20.0, AY), ("params = 'sports'", "VehicleParams")),
    (lambda: handling_curve(SPORTS, "speed", "fast", AY), ("speed value = 'fast'", "number")),
    (lambda: handling_curve(SPORTS, "speed", True, AY), ("speed value = True", "bool")),
    (lambda: handling_curve(SPORTS, "speed", 20.0, "x"), ("ay = 'x'", "sequence of numbers")),
    (lambda: handling_surface(SPORTS, AY, [0.1], mu="wet"), ("mu = 'wet'", "number")),
    (lambda: linear_coefficients("compact"), ("params = 'compact'", "get_preset")),
    (lambda: steady_state(SPORTS, ay=3.0, u="x"), ("steady_state.u = 'x'", "number")),
    (lambda: simulate(SPORTS, 5, 0.1), ("simulate.inputs = 5", "inputs(t) -> Inputs")),
    (lambda: understeer_gradient(np.zeros(3), "radius"), ("w", "length 2")),
    (lambda: understeer_gradient(np.zeros(2), "drift"), ("manoeuvre = 'drift'",)),
    (lambda: steady_state(SPORTS, ay=3.0, u=-20.0), ("steady_state.u = -20.0", "> 0 m/s")),
    (lambda: steady_state(SPORTS, ay=3.0, u=0.0), ("steady_state.u = 0.0", "> 0 m/s")),
    (lambda: SteadyStateSolver(SPORTS, tol=NAN), ("tol = nan", "finite")),
    (lambda: SteadyStateSolver(SPORTS, tol=0.0), ("tol = 0.0", "> 0")),
    (lambda: SteadyStateSolver(SPORTS, mz2_loads="x"), ("mz2_loads = 'x'", "True or False")),
]


@pytest.mark.parametrize(("call", "words"), ANALYSIS)
def test_analysis_functions(call: Callable[[], Any], words: tuple[str, ...]) -> None:
    expect(call, words)


# --- building blocks under simulate and the env: the car batch, geometry, grip limit ------
_CORNER = {"radius": 30.0, "turn_angle": 1.5, "direction": 1, "clothoid_share": 0.3,
           "entry_length": 50.0, "exit_distance": 40.0, "half_width": 4.0}


def _batch() -> VehicleBatch:
    cars = VehicleBatch(SPORTS, 2)
    cars.reset_car(0, 20.0, 2)
    return cars


BLOCKS = [
    (lambda: _batch().advance(50, np.zeros((1, 2, NT))), ("telemetry is float64 (1, 2,",
                                                          "shape (2, 50,")),
    (lambda: _batch().advance(4, np.zeros((2, 4, NT), np.float32)), ("float32", "float64")),
    (lambda: _batch().advance(0), ("n_sub = 0", ">= 1")),
    (lambda: _batch().advance(2.5), ("n_sub = 2.5", "integer")),
    (lambda: _batch().reset_car(1, NAN, 2), ("reset_car.speed = nan", "m/s")),
    (lambda: _batch().reset_car(1, 2000.0, 2), ("reset_car.speed = 2000.0", "1000 m/s")),
    (lambda: _batch().reset_car(1, 20.0, 2.5), ("reset_car.gear = 2.5", "integer gear")),
    (lambda: _batch().reset_car(1, 20.0, 2, p=-5.0), ("reset_car.p = -5.0", "N")),
    (lambda: CornerGeometry(**{**_CORNER, "radius": -30.0}), ("CornerGeometry.radius = -30.0",
                                                             "> 0 m")),
    (lambda: CornerGeometry(**{**_CORNER, "turn_angle": 90.0}),
     ("CornerGeometry.turn_angle = 90.0", "degrees")),
    (lambda: CornerGeometry(**{**_CORNER, "clothoid_share": 1.5}),
     ("clothoid_share = 1.5", "0 <= clothoid_share <= 1")),
    (lambda: CornerGeometry(**{**_CORNER, "direction": 0}), ("direction = 0", "+1", "-1")),
    (lambda: CornerGeometry(**{**_CORNER, "second_radius": 40.0}),
     ("second_turn_angle = 0.0", "second corner")),
    (lambda: grip_limit(SPORTS, NAN, 30.0), ("grip_limit.mu = nan", "finite")),
    (lambda: grip_limit(SPORTS, 1.0, 0.0), ("grip_limit.radius = 0.0", "> 0 m")),
    (lambda: gear_for_speed(SPORTS, NAN), ("gear_for_speed.speed = nan", "m/s")),
    (lambda: automatic_gear(SPORTS, 2, NAN), ("automatic_gear.we = nan", "rad/s")),
    (lambda: w_from_manoeuvres(NAN, 0.1, 20.0, 2.5), ("w_from_manoeuvres.k_radius = nan",)),
    (lambda: schedule_policy([0.0], [0.1]), ("stations", "at least 2")),
    (lambda: schedule_policy([0.0, 0.0], [0.1, 0.2]), ("stations", "strictly increasing")),
    (lambda: SPORTS.driveline.tau(9), ("gear = 9", "expected 1..6")),
    (lambda: SPORTS.brakes.wheel_torques(1.5), ("brake pedal = 1.5", "0 <= pedal <= 1")),
    (lambda: CornerConfig(driver={"overask": (2.0, 1.0)}),
     ("option driver['overask'] = (2.0, 1.0)", "low <= high")),
    (lambda: CornerConfig(actuator_tau=(0.0, 0.1)),
     ("option actuator_tau = (0.0, 0.1)", "0.001 <= low <= high <= 2.0 s")),
]


@pytest.mark.parametrize(("call", "words"), BLOCKS)
def test_building_blocks(call: Callable[[], Any], words: tuple[str, ...]) -> None:
    expect(call, words)


# --- gym.make keywords, reset options, actions, vector env arguments -----------------------
MAKE = [
    ({"vehicle": "tractor"}, ("option vehicle = 'tractor'", "compact, sports, gt, f1")),
    ({"radius": 2.0}, ("option radius = 2.0", "5.0 <= low <= high <= 1000.0 m")),
    ({"radius": (70.0, 30.0)}, ("option radius", "low <= high")),
    ({"mu": "dry"}, ("option mu = 'dry'", "1.5")),
    ({"direction": "up"}, ("option direction = 'up'", "'left', 'right' or 'random'")),
    ({"control_hz": 0.0}, ("control_hz", "Hz")),
    ({"control_hz": 30.0}, ("control_hz = 30.0", "whole number of physics steps")),
    ({"physics_dt": 0.1}, ("physics_dt", " s")),
    ({"entry_speed": 300.0}, ("option entry_speed = 300.0", "m/s")),
    ({"actuator_tau": 30.0}, ("option actuator_tau = 30.0", " s")),
    ({"sensor_noise": -0.1}, ("option sensor_noise", "0.0 <= low")),
    ({"driver": {"gain": 1.0}}, ("driver", "gain")),
    ({"driver": {"max_steer": 17.0}}, ("DriverParams.max_steer = 17.0", "rad")),
    ({"stall_speed": 100.0}, ("stall_speed", "m/s")),
    ({"vehicle": None}, ("option vehicle = None", "VehicleParams")),
    ({"driver": 5}, ("option driver = 5", "DriverParams")),
    ({"control_hz": "50"}, ("option control_hz = '50'", "Hz")),
    ({"split_mu": 0.0}, ("option split_mu = 0.0", "0.0 < value <= 1.0")),
    ({"reward_weights": {"speed": "big"}}, ("reward_weights['speed'] = 'big'", "number")),
    ({"reward_weights": {"exit_speed": 1.0}}, ("reward_weights", "unknown keys ['exit_speed']")),
    ({"driver": {"overask": (1.0, 1e300)}}, ("driver['overask']", "out of range")),
    ({"wheels": 4}, ("unknown option(s) ['wheels']",)),
    ({"stall_speed": 15.0, "entry_speed": 10.0}, ("stall_speed", "entry_speed")),
    ({"second_radius": 5.0, "track_width": 9.0}, ("second_radius = 5.0", "track_width = 9.0",
                                                  "0.8 of each corner's radius")),
    ({"radius": (8.0, 20.0), "track_width": 14.0},
     ("radius = (8.0, 20.0)", "track_width = 14.0", "0.8 of each corner's radius")),
    ({"mu": NAN}, ("option mu = nan", "0.1 <= low <= high <= 1.5")),
    ({"spin_sideslip": 0.2}, ("option spin_sideslip = 0.2",
                              "0.4363323129985824 <= value <= 1.5707963267948966 rad")),
    ({"spin_heading": math.pi}, ("option spin_heading = 3.14159",
                                 "<= value <= 2.9670597283903604 rad")),
    ({"sideslip_threshold": 0.6, "spin_sideslip": 0.5},
     ("option sideslip_threshold = 0.6", "0.0 <= value <= 0.5 rad")),
    ({"driver": {"upshift": (0.8, 0.95), "downshift": (0.75, 0.9)}},
     ("DriverParams.upshift = 0.8", "downshift = 0.9", "downshift < upshift")),
    ({"driver": {"update_dt": 0.0015}}, ("option driver['update_dt'] = 0.0015",
                                         "whole number of physics steps", "physics_dt = 0.001 s")),
    ({"driver": {"update_dt": (0.01, 0.02)}}, ("option driver['update_dt']",
                                               "fixed whole number of physics steps")),
]


@pytest.mark.parametrize(("kwargs", "words"), MAKE)
def test_gym_make_keywords(kwargs: dict[str, Any], words: tuple[str, ...]) -> None:
    expect(lambda: gym.make("LSDiffCorner-v0", **kwargs), words)


@pytest.fixture(scope="module")
def env() -> gym.Env:
    env = gym.make("LSDiffCorner-v0")
    env.reset(seed=0)
    yield env
    env.close()


RESET = [
    ({"radius": -1.0}, ("option radius = -1.0", "m")),
    ({"mu": (0.2, 5.0)}, ("option mu", "1.5")),
    ({"control_hz": 100.0}, ("control_hz", "gym.make")),
    ({"speed": 3.0}, ("unknown option(s) ['speed']",)),
    ({"turn_angle": 90.0}, ("option turn_angle = 90.0", "rad")),
    ({"aggressiveness": NAN}, ("option aggressiveness", "out of range")),
]


@pytest.mark.parametrize(("options", "words"), RESET)
def test_reset_options(env: gym.Env, options: dict[str, Any], words: tuple[str, ...]) -> None:
    expect(lambda: env.reset(options=options), words)


ACTIONS = [
    (np.array([NAN], np.float32), ("not finite", "[-1, 1]")),
    (np.array([INF], np.float32), ("not finite", "NaN and inf")),
    (np.zeros(2, np.float32), ("shape (2,)", "expected shape (1,)")),
    (np.zeros((1, 1), np.float32), ("shape (1, 1)", "expected shape (1,)")),
    ("full", ("action 'full'", "float array")),
    (None, ("action None", "float array")),
]


@pytest.mark.parametrize(("action", "words"), ACTIONS)
def test_actions(env: gym.Env, action: Any, words: tuple[str, ...]) -> None:
    expect(lambda: env.step(action), words)


@pytest.mark.parametrize(("action", "words"), [
    (np.zeros((3, 1)), ("shape (3, 1)", "expected (4, 1)")),
    (np.zeros((4, 2)), ("shape (4, 2)", "expected (4, 1)")),
    (np.full((4, 1), NAN), ("not finite", "[-1, 1]")),
    (None, ("action None", "shape (4, 1)")),
])
def test_vector_actions(action: Any, words: tuple[str, ...]) -> None:
    expect(lambda: check_action(action, 4), words)


VECTOR = [
    ({"num_envs": 0}, ("num_envs = 0", "integer >= 1")),
    ({"num_envs": 2.5}, ("num_envs = 2.5", "integer >= 1")),
    ({"num_envs": True}, ("num_envs = True", "integer >= 1")),
    ({"num_envs": "4"}, ("num_envs = '4'", "integer >= 1")),
    ({"num_envs": 2, "autoreset_mode": "sometimes"}, ("autoreset_mode = 'sometimes'",
                                                      "NEXT_STEP")),
    ({"num_envs": 2, "max_episode_steps": 0}, ("max_episode_steps = 0", "integer >= 1")),
    ({"num_envs": 2, "render_mode": "human"}, ("render_mode = 'human'", "'rgb_array'")),
    ({"num_envs": 2, "wheels": 4}, ("unknown option(s) ['wheels']",)),
    ({"num_envs": 2, "radius": 0.5}, ("option radius = 0.5", "m")),
]


@pytest.mark.parametrize(("kwargs", "words"), VECTOR)
def test_vector_env_arguments(kwargs: dict[str, Any], words: tuple[str, ...]) -> None:
    expect(lambda: gym.make_vec("LSDiffCorner-v0", vectorization_mode="vector_entry_point",
                                **kwargs), words)


@pytest.fixture(scope="module")
def vec_env() -> LSDiffCornerVectorEnv:
    vec = LSDiffCornerVectorEnv(num_envs=2)
    vec.reset(seed=0)
    yield vec
    vec.close()


VECTOR_STEP = [
    (np.zeros((3, 1)), ("actions have shape (3, 1)", "expected (2, 1)")),
    (np.array([[0.0], [NAN]]), ("action [0.0, nan] is not finite", "[-1, 1]")),
]


@pytest.mark.parametrize(("action", "words"), VECTOR_STEP)
def test_vector_step_actions(vec_env: LSDiffCornerVectorEnv, action: Any,
                             words: tuple[str, ...]) -> None:
    expect(lambda: vec_env.step(action), words)


def test_vector_reset_seeds() -> None:
    vec = gym.make_vec("LSDiffCorner-v0", num_envs=2, vectorization_mode="vector_entry_point")
    expect(lambda: vec.reset(seed=[1, 2, 3]), ("3 seeds", "num_envs = 2"))
    expect(lambda: vec.reset(seed=0, options={"reset_mask": np.ones(3, bool)}),
           ("reset_mask", "(2,)"))
    vec.close()


# --- command lines -----------------------------------------------------------------------
def _example(name: str) -> Any:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # a dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


CLI = [
    (["coefficients", "--params", "nofile.toml"], ("nofile.toml", "does not exist")),
    (["curves", "--manoeuvre", "speed", "--values", "ten"], ("--values", "comma-separated")),
    (["curves", "--manoeuvre", "drift", "--values", "10"], ("--manoeuvre", "invalid choice")),
    (["curves", "--manoeuvre", "speed", "--values", "-5"], ("speed value = -5.0", "m/s")),
    (["curves", "--manoeuvre", "speed", "--values", "10", "--ay-max", "5"],
     ("--ay-max 5.0", "g")),
    (["curves", "--manoeuvre", "speed", "--values", "nan"], ("expected finite numbers",)),
    (["surface", "--preset", "bus"], ("--preset", "invalid choice")),
    (["surface", "--n-ay", "1"], ("--n-ay", "at least 2")),
    (["surface", "--mu", "-1", "--no-progress"], ("mu = -1.0", "road friction scale")),
    (["surface", "--s-max", "5"], ("--s-max", "0 < s-max < 2")),
    (["uv", "--u", "30,10"], ("--u", "min < max")),
    (["uv", "--delta", "1"], ("--delta", "min,max")),
    (["surface", "--tyres", "slick"], ("--tyres", "invalid choice")),
    (["fly"], ("invalid choice", "coefficients")),
    ([], ("required", "command")),
]


@pytest.mark.parametrize(("argv", "words"), CLI)
def test_lsdiff_handling_cli(argv: list[str], words: tuple[str, ...],
                             capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        handling_main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "usage: lsdiff-handling" in err and "Traceback" not in err
    missing = [w for w in words if w not in err]
    assert not missing, f"stderr {err!r} lacks {missing}"


def test_cli_bad_toml_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "car.toml"
    path.write_text(tomli_w.dumps(_edit(_set("chassis", "m", "heavy"))))
    with pytest.raises(SystemExit) as info:
        handling_main(["coefficients", "--params", str(path)])
    assert info.value.code == 2
    assert "[chassis] Chassis.m = 'heavy'" in capsys.readouterr().err


EXAMPLE_FLAGS = [
    ("render_frame", ["--p", "2"], ("--p 2.0", "0..1")),
    ("render_frame", ["--out", "frame.jpg"], ("--out", ".png")),
    ("render_frame", ["--after-apex", "-1"], ("--after-apex", "seconds")),
    ("render_frame", ["--seed", "x"], ("--seed", "invalid int")),
    ("render_sample", ["frame.txt"], ("OUTPUT", ".png")),
    ("step_steer", ["--preset", "bus"], ("--preset", "invalid choice")),
    ("calibrate_compact", ["--fast"], ("unrecognized arguments: --fast",)),
    ("handling_surface", ["a", "b"], ("unrecognized arguments: b",)),
]


@pytest.mark.parametrize(("name", "argv", "words"), EXAMPLE_FLAGS)
def test_example_bad_flags(name: str, argv: list[str], words: tuple[str, ...], tmp_path: Path,
                           monkeypatch: pytest.MonkeyPatch,
                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)  # a regression that writes before failing writes here
    with pytest.raises(SystemExit) as info:
        _example(name).main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err, err
    message = err.split("error:", 1)[1]  # the usage line before it names every flag
    missing = [w for w in words if w not in message]
    assert not missing, f"stderr {err!r} lacks {missing} after 'error:'"
    assert list(tmp_path.iterdir()) == []  # a bad flag writes nothing


@pytest.mark.parametrize("name", sorted(p.stem for p in EXAMPLES.glob("*.py")))
def test_example_help_writes_nothing(name: str, tmp_path: Path,
                                     monkeypatch: pytest.MonkeyPatch,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    module = _example(name)
    if hasattr(module, "Renderer"):  # --help must not start pygame
        monkeypatch.setattr(module, "Renderer", lambda *a, **k: pytest.fail("Renderer built"))
    with pytest.raises(SystemExit) as info:
        module.main(["--help"])
    assert info.value.code == 0
    assert "usage:" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []  # no "--help" folder, no figure


BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize("name", sorted(p.name for p in BENCHMARKS.glob("*.py")))
def test_benchmark_help_runs_nothing(name: str, tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, str(BENCHMARKS / name), "--help"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(BENCHMARKS.parent)})
    assert out.returncode == 0, out.stderr
    assert "usage:" in out.stdout
    assert list(tmp_path.iterdir()) == []


BENCHMARK_FLAGS = [
    ("fixed_policies.py", ["--env", "Foo-v0"], ("--env 'Foo-v0'", "doesn't exist")),
    ("fixed_policies.py", ["--option", "mu=7"], ("mu = 7", "out of range")),
    ("handling_surface.py", ["--preset", "nope"], ("--preset", "invalid choice")),
    ("handling_surface.py", ["--n", "0"], ("--n 0", "n >= 2")),
]


@pytest.mark.parametrize(("name", "argv", "words"), BENCHMARK_FLAGS)
def test_benchmark_bad_flags(name: str, argv: list[str], words: tuple[str, ...],
                             tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, str(BENCHMARKS / name), *argv], cwd=tmp_path,
                         capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(BENCHMARKS.parent)})
    assert out.returncode == 2, out.stderr
    missing = [w for w in words if w not in out.stderr]
    assert not missing and "Traceback" not in out.stderr, out.stderr
