"""Whole-car behaviour of the chapter 4 model: symmetry, limits, braking, energy."""

import dataclasses

import numpy as np
import pytest

import lsdiff_env
from lsdiff_env import DiffMode, Inputs, simulate

SPORTS = lsdiff_env.get_preset("sports")


def turn(steer, throttle=0.4, p=0.0):
    return lambda t: Inputs(steer=steer if t >= 0.5 else 0.0, throttle=throttle, p=p)


def test_straight_line_gives_no_lateral_motion_and_no_mode_switch():
    """Qualitative: left-right symmetry. With no steer the symmetric car has equal left and
    right forces, so v = r = 0 exactly [4.1-4.3] and the locked torque
    Tf = (Fx22 - Fx21) R2 hd / ld [4.35] is zero, below any ks p: the axle never leaves
    LOCKED (docs/model.md section 8, "at a reset ... on a straight line Tf = 0"); the
    automatic gearbox shifts up (section 6.3)."""
    tel = simulate(SPORTS, lambda t: Inputs(throttle=1.0, p=5000.0), 6.0, initial_speed=10.0)
    assert np.all(tel.v == 0.0) and np.all(tel.r == 0.0)
    assert tel.mode_switches == 0 and np.all(tel.mode == DiffMode.LOCKED)
    assert tel.u[-1] > 25.0  # it did accelerate (and shift: gears went up)
    assert tel.gear[-1] > tel.gear[0]


def test_mirrored_steer_mirrors_v_r_and_swaps_left_and_right():
    """Qualitative: mirror symmetry about the car's x-z plane (docs/model.md section 1):
    steer -delta gives the same u, opposite v and r, wheels 11 <-> 12 and 21 <-> 22
    swapped, and SLIP_21 <-> SLIP_22."""
    left = simulate(SPORTS, turn(0.03, p=3000.0), 4.0)
    right = simulate(SPORTS, turn(-0.03, p=3000.0), 4.0)
    np.testing.assert_allclose(right.u, left.u, rtol=1e-12)
    np.testing.assert_allclose(right.v, -left.v, atol=1e-9)
    np.testing.assert_allclose(right.r, -left.r, atol=1e-9)
    np.testing.assert_allclose(right.omega, left.omega[:, [1, 0, 3, 2]], rtol=1e-12)
    np.testing.assert_allclose(right.Fz, left.Fz[:, [1, 0, 3, 2]], rtol=1e-9)
    np.testing.assert_array_equal(right.mode, np.where(left.mode == 0, 0, 3 - left.mode))
    assert np.abs(left.r).max() > 0.2


def test_open_differential_sends_equal_torques():
    # p = 0: Tf = 0, so in steady cornering each rear wheel gets Te/(2 tau) [4.30] and, with
    # equal wheel accelerations, Fx21 = Fx22 even though the inner wheel is less loaded
    tel = simulate(SPORTS, turn(0.04, throttle=0.25), 6.0, initial_speed=15.0)
    assert np.all(tel.Tf == 0.0)
    late = tel.t > 5.0
    assert np.all(tel.Fz[late, 2] < 0.8 * tel.Fz[late, 3])
    np.testing.assert_allclose(tel.Fx[late, 2], tel.Fx[late, 3], rtol=0.01)
    assert np.all(tel.omega[late, 3] > tel.omega[late, 2])  # outer wheel faster


def test_huge_clutch_force_keeps_the_axle_locked():
    """The locked limit of the FSM (docs/model.md section 8, "Limits"): with a huge p the
    guard |Tf| > ks p never trips, so the axle stays on the rigid-axle equation [4.34] with
    W21 = W22 [4.36, 4.37] while the clutch carries the locked torque of [4.35]."""
    strong = dataclasses.replace(SPORTS.differential, p_max=1e9)
    params = dataclasses.replace(SPORTS, differential=strong)
    tel = simulate(params, turn(0.08, throttle=1.0, p=1e9), 5.0, initial_speed=12.0)
    assert np.all(tel.mode == DiffMode.LOCKED) and tel.mode_switches == 0
    np.testing.assert_array_equal(tel.omega[:, 2], tel.omega[:, 3])
    assert np.abs(tel.Tf).max() > 100.0  # it had real torque to carry


def test_locked_axle_in_a_left_turn_favours_the_inner_wheel():
    """Qualitative sign of the locked axle's yaw moment (docs/model.md section 5; thesis
    sections 1.2, 4.6): equal speeds, shorter inner path, so more drive slip on the inner
    wheel, Fx21 > Fx22, an understeering Mz2 = (Fx22 - Fx21) t2/2 < 0, and a negative locked
    torque Tf = (Fx22 - Fx21) R2 hd / ld [4.35]."""
    tel = simulate(SPORTS, turn(0.02, throttle=0.3, p=SPORTS.differential.p_max), 5.0,
                   initial_speed=20.0)
    late = tel.t > 3.0
    assert np.all(tel.Fx[late, 2] > tel.Fx[late, 3])
    assert np.all(tel.Tf[late] < 0)


def test_full_braking_from_30_m_s_stops_without_nan_or_reverse_spin():
    """Locked-wheel braking: the Magic Formula (docs/model.md section 3.2, [1.25-1.29]) as
    s -> inf gives Ft -> D sin(C pi/2), D = mu Fz [1.26], so the car decelerates at about
    mu g sin(C pi/2); brakes never spin a wheel backwards (section 7)."""
    mu_g = SPORTS.tyres.front.friction(SPORTS.static_loads()[0]) * 9.81
    tel = simulate(SPORTS, lambda t: Inputs(brake=SPORTS.brakes.wheel_torques(1.0)), 6.0,
                   initial_speed=30.0, auto_shift=False, initial_gear=3)
    assert np.isfinite(tel.u).all() and np.isfinite(tel.Fx).all()
    assert tel.omega.min() >= 0.0  # brakes are friction: they never reverse a wheel
    stop = np.argmax(tel.u < 0.05)
    assert stop > 0 and np.all(tel.u[stop:] < 0.05) and tel.u[-1] >= 0.0
    decel = 30.0 / tel.t[stop]
    # full pedal locks the wheels: they slide at Ft(inf) = D sin(C pi / 2) [1.26]
    sliding = mu_g * np.sin(SPORTS.tyres.front.C * np.pi / 2)
    assert decel == pytest.approx(sliding, rel=0.12)


def test_best_braking_reaches_about_mu_g():
    """The peak of the Magic Formula is D = mu Fz [1.26] (docs/model.md section 3.2): the best
    pedal decelerates at about mu g (mu at the static front load; load transfer and the
    load-dependent mu keep it approximate)."""
    mu_g = SPORTS.tyres.front.friction(SPORTS.static_loads()[0]) * 9.81
    best = 0.0
    for pedal in (0.45, 0.5, 0.55, 0.6, 0.65):
        tel = simulate(SPORTS, lambda t, pedal=pedal: Inputs(brake=SPORTS.brakes.wheel_torques(
            pedal)), 1.0, initial_speed=30.0, auto_shift=False, initial_gear=3)
        best = max(best, -np.mean(tel.ax[tel.t > 0.3]))
    assert 0.85 * mu_g < best < 1.05 * mu_g


def test_standstill_stays_at_rest_and_launches_forward():
    """The low-speed slips of docs/model.md section 3.1, den = max(|W R|, V_reg): finite
    forces at rest (a car at rest with no inputs stays there) and a launch from W = 0."""
    rest = simulate(SPORTS, lambda t: Inputs(), 2.0, initial_speed=0.0, initial_gear=1)
    assert np.isfinite(rest.u).all() and np.abs(rest.u).max() < 1e-6
    launch = simulate(SPORTS, lambda t: Inputs(throttle=0.5), 2.0, initial_speed=0.0,
                      initial_gear=1)
    assert np.isfinite(launch.u).all() and launch.u[-1] > 3.0


def test_load_transfer_follows_the_true_lateral_acceleration():
    """Vertical loads [4.11-4.15] with the true accelerations (docs/model.md section 4):
    lateral transfers m B1 ay and m B2 ay per side [1.37, 4.12] with ay = dv/dt + u r, not
    u r, and the front axle load m g a2/l - m h ax/l + bal Fz_aero [1.39, 4.13, 4.15]."""
    # spin the car: in a slide u r overstates ay; loads follow ay = dv/dt + u r
    # (docs/model.md, section 4)
    tel = simulate(SPORTS, turn(0.15, throttle=1.0, p=SPORTS.differential.p_max), 4.0,
                   initial_speed=25.0, mu=0.6)
    b1, b2 = SPORTS.chassis.load_transfer
    m = SPORTS.chassis.m
    inside = (tel.Fz > 0).all(axis=1)
    dfz = 0.5 * (tel.Fz[inside, 3] - tel.Fz[inside, 2])
    np.testing.assert_allclose(dfz, m * b2 * tel.ay[inside], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(0.5 * (tel.Fz[inside, 1] - tel.Fz[inside, 0]),
                               m * b1 * tel.ay[inside], rtol=1e-9, atol=1e-6)
    # longitudinal transfer [4.13], with the true ax: the front axle loses m h ax / l
    # (and gets its aero share)
    c, a = SPORTS.chassis, SPORTS.aero
    down = 0.5 * a.rho * a.S * a.cz * tel.u**2
    front = m * 9.81 * c.a2 / c.l - m * c.h * tel.ax / c.l + a.balance * down
    np.testing.assert_allclose((tel.Fz[:, 0] + tel.Fz[:, 1])[inside], front[inside], rtol=1e-9)
    ur = tel.u * tel.r
    assert np.max(np.abs(ur - tel.ay)) > 3.0  # it did slide: u r and ay parted
    assert np.all(np.abs(tel.ay) < 1.3 * 9.81 * 1.15)


def test_inputs_are_called_once_per_control_interval():
    """Zero-order hold of the inputs over a control interval (docs/model.md section 10,
    "Control rate"); input validation (section 2) is in test_bad_input.py."""
    calls = []

    def inputs(t):
        calls.append(t)
        return Inputs(throttle=0.2)

    tel = simulate(SPORTS, inputs, 1.0, dt=1e-3, control_dt=0.02)
    assert len(calls) == 50 and len(tel.t) == 1000


def energy_residual(tel):
    e = tel.energy
    stored = e["kinetic_end"] - e["kinetic_start"]
    losses = e["tyre"] + e["clutch"] + e["brake"] + e["aero"] + e["shift"]
    return e["engine"] - stored - losses


def test_energy_balance_with_clutch_slip():
    """The energy accounts of docs/model.md section 10 (shift losses: section 6.3)."""
    # engine work = kinetic energy change + tyre, clutch (|Tf| ld/(2 hd) |W21 - W22|),
    # brake, aero and shift losses; checks the driveline signs of [4.28] and [4.35].
    # The residual is the O(dt) error of the Euler step: it must halve with dt, which a
    # missing or wrong term of any size would break.
    def inputs(t):  # a power slide on a wet road, weak clutch (inner wheel spins), then brakes
        return Inputs(steer=0.08 if t > 0.5 else 0.0, throttle=1.0 if t < 3.0 else 0.0,
                      p=1000.0,
                      brake=SPORTS.brakes.wheel_torques(0.3) if t > 4.0 else (0, 0, 0, 0))

    residual = {}
    for dt in (1e-3, 5e-4):
        tel = simulate(SPORTS, inputs, 5.0, dt=dt, initial_speed=10.0, auto_shift=False,
                       initial_gear=2, mu=0.6)
        assert tel.energy["clutch"] > 1000.0 and tel.energy["brake"] > 1000.0
        assert abs(energy_residual(tel)) < 0.002 * tel.energy["engine"]
        residual[dt] = energy_residual(tel)
    assert 1.6 < residual[1e-3] / residual[5e-4] < 2.4


def test_frictionless_road_gives_no_tyre_force():
    """Road friction scale mu_road = 0 (docs/model.md section 3.2): D = 0, no tyre force, so
    only the aero drag Fa = 0.5 rho S cx u |u| (section 4) slows the car."""
    tel = simulate(SPORTS, lambda t: Inputs(brake=SPORTS.brakes.wheel_torques(1.0)), 0.5,
                   initial_speed=20.0, mu=0.0)
    assert np.all(tel.Fx == 0.0) and np.all(tel.Fy == 0.0)
    assert tel.u[-1] > 19.5  # only drag slows it


def test_rolling_backwards_stays_finite_and_brakes_stop_it():
    """Reverse rotation: the slips of docs/model.md section 3.1 use |W R|, so W < 0 stays
    finite; a brake opposes the rotation and stops a wheel at zero, never spinning it the
    other way (section 7)."""
    from lsdiff_env.vehicle.core import VehicleBatch
    from lsdiff_env.vehicle.layout import INPUT, STATE

    car = VehicleBatch(SPORTS)
    car.reset_car(0, -4.0, 1)  # reverse rotation: every W < 0
    car.advance(500)
    assert car.state_is_finite()[0] and -4.0 < car.S[0, STATE.u] < 0.0
    car.C[0, INPUT.mb11:INPUT.mb22 + 1] = SPORTS.brakes.wheel_torques(0.5)
    car.advance(3000)
    assert car.state_is_finite()[0]
    assert abs(car.S[0, STATE.u]) < 0.05
    # stopped from below, never pushed forward
    assert np.all(car.S[0, STATE.w11:STATE.w22 + 1] <= 0.0)


def test_t_end_between_control_instants_stops_at_t_end():
    """``t_end`` is the simulated time even when it falls inside a control interval: 15
    physics steps for 15 ms (it ran to the next control instant, 20 ms), the same rows as
    the first 15 of a longer run."""
    tel = simulate(SPORTS, turn(0.02), 0.015)
    longer = simulate(SPORTS, turn(0.02), 0.02)
    assert len(tel.t) == 15 and len(longer.t) == 20
    np.testing.assert_array_equal(tel.omega, longer.omega[:15])
