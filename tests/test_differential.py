"""The differential finite-state machine [4.31-4.36, Fig. 4.8] and the batched core."""

import dataclasses

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env import DiffMode, Inputs, simulate
from lsdiff_env.vehicle.core import PARALLEL_MIN_CARS, VehicleBatch
from lsdiff_env.vehicle.layout import INPUT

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


def fsm_events(tel, params):
    """The FSM's transitions read back from the telemetry (docs/model.md, section 8).

    Each row holds the state at the start of its step and the mode that governed it. A step
    starts locked exactly when W21 == W22 at its start: a locked step and a merge both leave
    the two spins equal, and a slipping step that does not lock leaves (W21 - W22) sgn > 0.
    Returns ``trips`` (slipping steps that started locked: the guard |Tf| > ks p opened the
    axle), ``merges`` (slipping steps that ended locked: the next row starts with equal
    spins), ``gap`` = W21 - W22 at the start of each step and ``tf_lock``, the torque the
    clutch must carry to keep the axle locked, from the step's forces [4.33, 4.35] (no brakes
    here)."""
    d = params.differential
    w21, w22 = tel.omega[:, 2], tel.omega[:, 3]
    starts_locked = w21 == w22
    slipping = tel.mode != DiffMode.LOCKED
    trips = np.flatnonzero(slipping & starts_locked)
    merges = np.flatnonzero(slipping[:-1] & starts_locked[1:])
    tf_lock = (tel.Fx[:, 3] - tel.Fx[:, 2]) * params.tyres.rear.radius * d.hd / d.ld
    return trips, merges, w21 - w22, tf_lock


def check_fsm(tel, params):
    """Every step obeys the FSM of [4.31-4.36, Fig. 4.8] (docs/model.md, section 8); returns
    ``fsm_events``. No brakes and no actuator here, so the telemetry's p is the command."""
    d = params.differential
    trips, merges, gap, tf_lock = fsm_events(tel, params)
    locked = tel.mode == DiffMode.LOCKED
    # LOCKED: Tf is the torque that keeps the axle locked [4.35], within the static
    # capacity ks p; the two spins stay equal [4.36, 4.37]
    np.testing.assert_array_equal(tel.Tf[locked], tf_lock[locked])
    assert np.all(np.abs(tel.Tf[locked]) <= d.ks * tel.p[locked])
    np.testing.assert_array_equal(tel.omega[locked, 2], tel.omega[locked, 3])
    # LOCKED -> SLIP: the guard |Tf| > ks p, Tf > 0 -> SLIP_21, Tf < 0 -> SLIP_22
    assert np.all(np.abs(tf_lock[trips]) > d.ks * tel.p[trips])
    np.testing.assert_array_equal(
        tel.mode[trips], np.where(tf_lock[trips] > 0, DiffMode.SLIP_21, DiffMode.SLIP_22))
    # SLIP: Tf = +-kc p, the sign of W21 - W22 [4.31]
    slip = ~locked
    sgn = np.where(tel.mode == DiffMode.SLIP_21, 1.0, -1.0)
    np.testing.assert_array_equal(tel.Tf[slip], sgn[slip] * d.kc * tel.p[slip])
    # a slipping step that did not lock ends with the spins still apart the same way, and
    # not within eps while closing: otherwise the FSM must have locked
    stay = np.flatnonzero(slip[:-1] & ~np.isin(np.arange(len(slip) - 1), merges))
    after, before = gap[stay + 1], gap[stay]
    assert np.all(after * sgn[stay] > 0.0)
    assert not np.any((np.abs(after) < d.eps) & ((after - before) * sgn[stay] < 0.0))
    # the counter counts exactly the transitions of the sequence: one per guard trip and
    # one per lock at a crossing
    assert tel.mode_switches == len(trips) + len(merges)
    return trips, merges, gap, tf_lock


def chatter(tel, trips, merges):
    """Guard trips that undo, on the very next step and the same way, a lock made at the
    end of the step before: a zero-step dwell in LOCKED."""
    j = np.intersect1d(trips, merges + 1)
    return j[tel.mode[j] == tel.mode[j - 1]]


@pytest.mark.parametrize("share", [0.98, 1.0, 1.02])
def test_static_capacity_above_kinetic_removes_stick_slip_chatter(locked_torque, share):
    """Fig. 4.8 with the static/kinetic capacities of docs/model.md section 8 ("Static above
    kinetic"): |Tf| hovering at the capacity ks p. Right after a lock the locked torque
    [4.35] sits near the kinetic capacity kc p the slipping clutch was carrying: with
    ks = kc (the thesis' choice) the slightest excess reopens it at once, step after step;
    with ks = 1.1 kc it needs a 10 % excess, so the chatter stops and only a handful of real
    stick-slip cycles are left."""
    switches, chat = {}, {}
    for ratio in (1.0, 1.1):
        params = with_ks(F1, ratio)
        tel = steady_turn(params, share * locked_torque / params.differential.ks)
        trips, merges, _, _ = check_fsm(tel, params)
        switches[ratio], chat[ratio] = tel.mode_switches, chatter(tel, trips, merges)
    # ks = kc: nearly every switch is half of a lock-and-reopen pair, and those come on
    # consecutive steps (the FSM dwells one step at a time)
    assert 2 * len(chat[1.0]) >= 0.9 * switches[1.0]
    assert np.any(np.diff(chat[1.0]) == 1)
    # ks = 1.1 kc: never two such reopenings on consecutive steps, and "hundreds" of
    # switches become "a handful" (docs/model.md, section 8): at least ten times fewer
    assert not np.any(np.diff(chat[1.1]) == 1)
    assert 10 * switches[1.1] < switches[1.0]


def test_unlocked_axle_does_not_relock_while_the_speeds_part():
    """Fig. 4.8 / docs/model.md section 8 ("No chatter"): the steer step opens a weak clutch
    when the locked torque [4.35] first exceeds ks p; after a lock at the crossing the guard
    opens it the other way, and for the next steps |W21 - W22| < eps but growing: the FSM
    locks only a closing gap, so it must not lock again."""
    tel = steady_turn(F1, 30.0)
    d = F1.differential
    trips, merges, gap, tf_lock = check_fsm(tel, F1)
    # the first slipping step is the first at which the locked torque exceeds ks p
    first = np.argmax(tel.mode != DiffMode.LOCKED)
    assert first > 0 and first == np.argmax(np.abs(tf_lock) > d.ks * tel.p)
    assert trips[0] == first
    # the last opening: from then on the axle slips one way to the end, never relocking
    last = trips[-1]
    assert tel.t[last] > tel.t[first] and not np.any(merges >= last)
    # a left turn: the outer (right) wheel runs the longer path, W22 > W21
    assert np.all(tel.mode[last:] == DiffMode.SLIP_22)
    parting = -gap[last + 1:]
    assert np.all(parting > 0.0)
    # the steps that would chatter: within eps of locking, but the gap grows
    near = np.flatnonzero(parting < d.eps)
    assert len(near) >= 5 and np.all(near == np.arange(len(near)))  # the first steps after
    assert np.all(np.diff(parting[:len(near) + 1]) > 0.0)
    # the opening before it was the other way, and closed by a lock at the crossing
    assert len(trips) == 2 and len(merges) == 1 and trips[0] <= merges[0] < last
    assert tel.mode[trips[0]] != tel.mode[last]


def test_batched_lanes_equal_single_cars_bit_for_bit(parallel_kernels):
    n = PARALLEL_MIN_CARS + 8  # the parallel kernel, forced on 2 threads
    rng = np.random.default_rng(3)
    steer, throttle = rng.uniform(-0.05, 0.05, n), rng.uniform(0, 1, n)
    p = rng.uniform(0, F1.differential.p_max * 0.01, n)
    batch = VehicleBatch(F1, n)
    assert batch._advance.threads == parallel_kernels
    for i in range(n):
        batch.reset_car(i, 25.0, 3)
    batch.C[:, INPUT.steer], batch.C[:, INPUT.throttle] = steer, throttle
    batch.C[:, INPUT.p_cmd] = p
    for _ in range(50):
        batch.advance(10)
    for i in (0, 7, n - 1):
        single = VehicleBatch(F1)
        single.reset_car(0, 25.0, 3)
        single.C[0, INPUT.steer], single.C[0, INPUT.throttle], single.C[0, INPUT.p_cmd] = (
            steer[i], throttle[i], p[i])
        for _ in range(50):
            single.advance(10)
        np.testing.assert_array_equal(single.S[0], batch.S[i])
        assert single.mode[0] == batch.mode[i]


def test_hydraulic_actuator_lags_and_rate_limits_the_clutch_force():
    """The clutch actuator of docs/model.md section 9, p <- clip(p + clip((p_cmd - p)
    (1 - exp(-dt / tau)), -rate dt, +rate dt), 0, p_max): a large step moves p at the rate
    limit, a command beyond the range settles at p_max. (The exact first-order lag itself
    is checked to 1e-9 by tests/test_runtime.py.)"""
    from lsdiff_env.vehicle.layout import STATE

    diff = F1.differential
    car = VehicleBatch(F1, actuator=True)
    car.reset_car(0, 20.0, 2)
    car.C[0, INPUT.p_cmd] = 0.01 * diff.p_max  # small step: first-order lag, time constant tau
    car.advance(round(diff.actuator_tau / car.dt))
    start = car.S[0, STATE.p_act]
    assert 0.0 < start < 0.01 * diff.p_max  # on its way, never past the command
    car.C[0, INPUT.p_cmd] = 10 * diff.p_max  # beyond the range: clipped to p_max, rate-limited
    car.advance(10)
    assert car.S[0, STATE.p_act] - start == pytest.approx(10 * car.dt * diff.actuator_rate)
    car.advance(5000)
    assert car.S[0, STATE.p_act] == pytest.approx(diff.p_max)
