"""The tyre-model selector: TyreParams.model, packed into P, dispatched in tyre.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env.vehicle.io import load_params, save_params
from lsdiff_env.vehicle.layout import PARAM, V_REG, pack_params
from lsdiff_env.vehicle.params import Tyres
from lsdiff_env.vehicle.tyre import (
    TyreModel,
    magic_formula,
    saturating_linear,
    secant_stiffness,
    tyre_forces,
)

SPORTS = lsdiff_env.get_preset("sports")
TYRE = SPORTS.tyres.rear
COEF = (TYRE.q1, TYRE.q2, TYRE.q3, TYRE.q4)
FZ = 3500.0


def _with_tyres(model: TyreModel) -> lsdiff_env.VehicleParams:
    t = SPORTS.tyres
    return dataclasses.replace(SPORTS, tyres=Tyres(
        front=dataclasses.replace(t.front, model=model),
        rear=dataclasses.replace(t.rear, model=model)))


def test_saturating_linear_is_the_slip_stiffness_up_to_the_friction_limit() -> None:
    """The comparison law of docs/model.md section 3.3, Ft = min(BCD s, mu Fz) (secant Ft/s
    returned), with BCD = q3 sin(2 atan(Fz/q4)) [1.27] and mu = q1 Fz + q2 [1.26] of the
    Magic Formula (section 3.2); no force on a lifted tyre or a road with mu_road <= 0, and
    mu_road scales the limit, not the stiffness (section 3.2)."""
    bcd, peak = TYRE.slip_stiffness(FZ), TYRE.friction(FZ) * FZ
    s_sat = peak / bcd
    for s in (0.0, 0.3 * s_sat, 0.999 * s_sat):
        assert saturating_linear(s, FZ, 1.0, *COEF) == bcd
    for s in (1.001 * s_sat, 0.5, 3.0):
        assert s * saturating_linear(s, FZ, 1.0, *COEF) == pytest.approx(peak, rel=1e-12)
    assert saturating_linear(0.1, 0.0, 1.0, *COEF) == 0.0
    assert saturating_linear(0.1, FZ, 0.0, *COEF) == 0.0
    # the road friction scales the limit, not the stiffness
    assert 0.5 * saturating_linear(3.0, FZ, 1.0, *COEF) == pytest.approx(
        saturating_linear(3.0, FZ, 0.5, *COEF))


def test_dispatch_and_default() -> None:
    args = (0.2, FZ, 1.0, *COEF, TYRE.C, TYRE.E)
    assert secant_stiffness(int(TyreModel.MAGIC_FORMULA), *args) == magic_formula(*args)
    assert secant_stiffness(int(TyreModel.SATURATING_LINEAR), *args) == saturating_linear(
        *args[:-2])
    wheel = (20.0, 1.0, 19.0 / TYRE.radius, TYRE.radius, FZ, 1.0, *COEF, TYRE.C, TYRE.E, V_REG)
    assert tyre_forces(*wheel) == tyre_forces(*wheel, int(TyreModel.MAGIC_FORMULA))
    assert tyre_forces(*wheel) != tyre_forces(*wheel, int(TyreModel.SATURATING_LINEAR))
    assert TYRE.model is TyreModel.MAGIC_FORMULA


def test_model_field_validates_packs_and_round_trips(tmp_path) -> None:
    assert dataclasses.replace(TYRE, model="saturating_linear").model is (
        TyreModel.SATURATING_LINEAR)
    assert dataclasses.replace(TYRE, model=1).model is TyreModel.SATURATING_LINEAR
    with pytest.raises(ValueError, match="TyreParams.model = 7"):
        dataclasses.replace(TYRE, model=7)
    car = _with_tyres(TyreModel.SATURATING_LINEAR)
    row = pack_params(car)
    assert row[PARAM.model_f] == row[PARAM.model_r] == 1.0
    assert pack_params(SPORTS)[PARAM.model_r] == 0.0
    save_params(car, tmp_path / "car.toml")
    assert load_params(tmp_path / "car.toml") == car


def test_the_core_and_the_steady_state_solver_use_the_selected_model() -> None:
    def inputs(t: float) -> lsdiff_env.Inputs:
        return lsdiff_env.Inputs(steer=0.03 if t > 0.2 else 0.0, throttle=0.3)

    mf = lsdiff_env.simulate(SPORTS, inputs, t_end=1.5, initial_speed=25.0)
    lin = lsdiff_env.simulate(_with_tyres(TyreModel.SATURATING_LINEAR), inputs, t_end=1.5,
                              initial_speed=25.0)
    assert np.isfinite(lin.r).all() and lin.r[-1] > 0.0
    assert not np.array_equal(mf.Fy, lin.Fy)
    # at small slips both laws share the slip stiffness: nearly the same yaw response
    assert lin.r[-1] == pytest.approx(mf.r[-1], rel=0.05)

    from lsdiff_env.analysis import steady_state

    a = steady_state(SPORTS, ay=6.0, R=60.0)
    b = steady_state(_with_tyres(TyreModel.SATURATING_LINEAR), ay=6.0, R=60.0)
    assert a["valid"] and b["valid"]
    # stiffer than the Magic Formula's secant on both axles: smaller slip angles, so less
    # understeer steer on this understeering car
    assert b["delta"] < a["delta"]
