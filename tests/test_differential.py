"""The differential finite-state machine [4.31-4.36, Fig. 4.8] and the batched core."""

import dataclasses

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env import DiffMode, Inputs, simulate
from lsdiff_env.vehicle.core import PARALLEL_MIN_CARS, VehicleBatch
from lsdiff_env.vehicle.layout import C_PCMD, C_STEER, C_THROTTLE

F1 = lsdiff_env.get_preset("f1")


def with_ks(params, ratio):
    diff = dataclasses.replace(params.differential, ks=ratio * params.differential.kc)
    return dataclasses.replace(params, differential=diff)


def steady_turn(params, p):
    return simulate(params, lambda t: Inputs(steer=0.02 if t > 0.5 else 0.0, throttle=0.3, p=p),
                    6.0, initial_speed=30.0)


@pytest.fixture(scope="module")
def locked_torque():
    tel = steady_turn(F1, F1.differential.p_max)
    return float(np.mean(np.abs(tel.Tf[tel.t > 2.0])))


@pytest.mark.parametrize("share", [0.98, 1.0, 1.02])
def test_static_capacity_above_kinetic_removes_stick_slip_chatter(locked_torque, share):
    # |Tf| hovering at the capacity: with ks = kc (the thesis' choice) the FSM dwells one
    # step at a time; a 10 % higher static capacity gives a handful of real stick-slip cycles
    switches = {}
    for ratio in (1.0, 1.1):
        params = with_ks(F1, ratio)
        tel = steady_turn(params, share * locked_torque / params.differential.ks)
        switches[ratio] = tel.mode_switches
    assert switches[1.0] > 100
    assert switches[1.1] <= 15


def test_unlocked_axle_does_not_relock_while_the_speeds_part():
    # the steer step opens a weak clutch: after a brief opening the other way and a lock at
    # the crossing, the guard |Tf| > ks p opens it as SLIP_22 at 0.515 s; for the next
    # steps |W21 - W22| < eps but growing, and the FSM must not lock again (no chatter)
    tel = steady_turn(F1, 30.0)
    after = tel.t > 0.5155
    gap = np.abs(tel.omega[:, 2] - tel.omega[:, 3])
    assert (gap[after][:5] < F1.differential.eps).all()  # the steps that would chatter
    assert np.all(tel.mode[after] == DiffMode.SLIP_22)
    assert tel.mode_switches == 3


def test_batched_lanes_equal_single_cars_bit_for_bit(parallel_kernels):
    n = PARALLEL_MIN_CARS + 8  # the parallel kernel, forced on 2 threads
    rng = np.random.default_rng(3)
    steer, throttle = rng.uniform(-0.05, 0.05, n), rng.uniform(0, 1, n)
    p = rng.uniform(0, F1.differential.p_max * 0.01, n)
    batch = VehicleBatch(F1, n)
    assert batch._advance.threads == parallel_kernels
    for i in range(n):
        batch.reset_car(i, 25.0, 3)
    batch.C[:, C_STEER], batch.C[:, C_THROTTLE], batch.C[:, C_PCMD] = steer, throttle, p
    for _ in range(50):
        batch.advance(10)
    for i in (0, 7, n - 1):
        single = VehicleBatch(F1)
        single.reset_car(0, 25.0, 3)
        single.C[0, C_STEER], single.C[0, C_THROTTLE], single.C[0, C_PCMD] = (
            steer[i], throttle[i], p[i])
        for _ in range(50):
            single.advance(10)
        np.testing.assert_array_equal(single.S[0], batch.S[i])
        assert single.mode[0] == batch.mode[i]


def test_hydraulic_actuator_lags_and_rate_limits_the_clutch_force():
    from lsdiff_env.vehicle.layout import S_PACT

    diff = F1.differential
    car = VehicleBatch(F1, actuator=True)
    car.reset_car(0, 20.0, 2)
    car.C[0, C_PCMD] = 0.01 * diff.p_max  # small step: first-order lag, time constant tau
    car.advance(round(diff.actuator_tau / car.dt))
    assert car.S[0, S_PACT] == pytest.approx(0.01 * diff.p_max * (1 - np.exp(-1)), rel=0.02)
    start = car.S[0, S_PACT]
    car.C[0, C_PCMD] = 10 * diff.p_max  # beyond the range: clipped to p_max, rate-limited
    car.advance(10)
    assert car.S[0, S_PACT] - start == pytest.approx(10 * car.dt * diff.actuator_rate)
    car.advance(5000)
    assert car.S[0, S_PACT] == pytest.approx(diff.p_max)
