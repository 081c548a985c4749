"""The driver model: a closed-loop, deterministic driver who takes the car through the corner.

The agent of the environment is the differential's control unit; the driver is part of the
scenario and never sees the clutch command.  The driver runs every ``update_dt`` (10 ms by
default, a fixed rate independent of the agent's control rate) and sets the road-wheel
steer, throttle, the four brake torques and the gear of the core's input row.

Steering (preview path tracking with yaw-rate damping)
    Aim at the centreline point ``L = max(preview_min, preview_time u)`` ahead; the arc
    through it (pure pursuit) has curvature ``k = 2 y_L / (x_L^2 + y_L^2)`` in the car's
    frame.  Command ``delta = l k + yaw_damping (u k - r) + countersteer (beta -
    clip(beta, +-countersteer_beta))`` (the last term: in a slide the driver turns the
    front wheels towards the direction of travel, as a real driver catches a power slide),
    clipped to ``max_steer`` (limited authority) and followed at most at ``steer_rate``: a
    car that understeers runs wide when the authority runs out, one that oversteers can
    spin.

Speed (braking point from mu, R and the car, downforce included)
    The grip-limit speed of the arc ``v_grip`` solves m v^2 / R = lateral capacity of the
    limiting axle (road friction times the tyre's q1 Fz + q2 at the static plus aero load,
    :func:`grip_limit`).  The target apex speed is ``aggressiveness * v_grip``.  The target
    speed profile (:func:`fill_speed_profile`) is the corner speed of the local curvature,
    reached by braking backwards at ``brake_share`` of the friction circle left over by the
    lateral acceleration: braking starts at the braking point this implies and goes on,
    lighter, into the entry clothoid (trail braking).

Phases (thesis chapter 4's names, by station)
    0 braking (entry straight, up to the corner), 1 end of braking (entry clothoid: trail
    braking), 2 mid-corner (arc up to the apex: the driver holds the apex speed with a light
    throttle), 3 traction (after the apex: throttle up towards full).

Traction and the slide reflex
    After the apex the driver asks for ``overask`` times an estimate of the drive force the
    rear axle can carry, ``sqrt((mu Fz2)^2 - (m a1/l u^2 kappa)^2)`` (static plus aero rear
    load; lateral demand from the larger of the path's curvature and the pure-pursuit
    curvature k the driver steers for, so a car that has run wide, or points into the
    corner less than the road, gets less throttle until it points out of the corner: the
    price of understeer), throttle rising at most at ``throttle_rate``.  The driver lifts
    in proportion to the sideslip beyond ``beta_lift`` and the yaw-rate excess over the
    path's yaw rate u kappa (kappa the road's curvature under the car) beyond ``yaw_lift``,
    through a first-order reflex lag ``lift_lag``.
    (Lessons of the prototype: a driver who never over-asks makes every differential equal,
    one who floors it with no reaction makes every one spin.)  With the defaults
    (``overask`` 2, ``throttle_rate`` 4/s) the request exceeds what an open differential
    can pass (twice the unloaded inner rear wheel's force): its inner wheel spins, a locked
    or preloaded one turns the excess into drive, and the counter-steer lets the driver
    hold the resulting power oversteer instead of spinning.

Gears
    Up above ``upshift`` of the rev limit; before the apex down whenever the lower gear
    would run below ``downshift`` (0.75) of it, so the car leaves the corner in the gear
    a driver picks for the exit (high torque, the rear axle can be overpowered); after
    the apex down only if the engine falls below 0.3 of the rev limit; never sooner than
    ``min_gear_time`` after the last shift: shifting on the engine speed of a spinning
    rear wheel would otherwise cascade up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..records import Column, Record, load_records
from ..validation import Bounds, bounded, check_bounded_fields, check_in_range
from ..vehicle._jit import jit
from ..vehicle.brakes import wheel_brake_torques
from ..vehicle.driveline import engine_torque, overall_ratio
from ..vehicle.layout import INPUT, PARAM, STATE
from ..vehicle.params import G_ACC, VehicleParams
from .road import road_friction
from .track import DS, ROAD, path_frame, sample

PHASES = ("braking", "end_of_braking", "mid_corner", "traction")


@dataclass(frozen=True)
class DriverParams:
    """Parameters of the driver model (units in brackets).

    Attributes
    ----------
    preview_time : preview distance over speed, s.
    preview_min : shortest preview distance, m.
    yaw_damping : steer per unit yaw-rate error, rad / (rad/s) = s.
    max_steer : largest road-wheel steer, rad.
    steer_rate : largest road-wheel steer rate, rad/s.
    countersteer : steer per rad of sideslip beyond countersteer_beta, towards the
        direction of travel (counter-steer in a slide), rad/rad.
    countersteer_beta : sideslip below which the driver does not counter-steer, rad.
    overask : exit drive-force request over the estimated rear-axle capacity, -.
    beta_lift : sideslip below which the slide reflex stays quiet, rad.
    lift_gain_beta : throttle lifted per rad of sideslip beyond beta_lift, 1/rad.
    yaw_lift : yaw-rate excess over u kappa (road curvature) below which the reflex stays
        quiet, rad/s.
    lift_gain_yaw : throttle lifted per rad/s of yaw-rate excess beyond yaw_lift, s/rad.
    lift_lag : time constant of the slide reflex, s.
    throttle_rate : largest throttle increase rate, 1/s (a lift is immediate).
    upshift : up when the engine passes this share of the rev limit, -.
    downshift : before the apex, down when the lower gear would run below this share of
        the rev limit (a driver braking down through the gears for the exit), -.
    min_gear_time : shortest time between shifts, s.
    speed_gain : speed-error gain of throttle and brake, 1/s.
    brake_share : share of the friction circle the driver brakes with, -.
    update_dt : driver update period, s.
    liftoff_delay : time after the apex at which the driver lifts off (closes the throttle
        at once, as in the ISO 9816 power-off test), s.
    liftoff_time : how long the lift-off lasts before the traction law takes over again,
        s (0: no lift-off).
    """

    # each range admits the default with a wide margin and refuses a value in a usual wrong
    # unit (degrees for radians, ms for s)
    preview_time: float = bounded(0.0, 5.0, "s", "look-ahead time in s", default=0.7, open_lo=True)
    preview_min: float = bounded(0.0, 100.0, "m", "shortest look-ahead distance in m", default=6.0)
    yaw_damping: float = bounded(0.0, 5.0, "s", "steer per yaw-rate error, rad/(rad/s)",
                                 default=0.15)
    # road-wheel steer: 1 rad (57 deg) is beyond any steering lock; degrees are refused
    max_steer: float = bounded(0.0, 1.0, "rad", "road-wheel steer in rad: is it in degrees?",
                               default=0.30, open_lo=True)
    steer_rate: float = bounded(0.0, 20.0, "rad/s", "road-wheel steer rate in rad/s: in deg/s?",
                                default=0.6, open_lo=True)
    countersteer: float = bounded(0.0, 10.0, "rad/rad", "counter-steer gain", default=1.0)
    countersteer_beta: float = bounded(0.0, 1.0, "rad", "sideslip in rad: is it in degrees?",
                                       default=0.03)
    overask: float = bounded(0.0, 10.0, "", "drive-force request over the rear axle's capacity",
                             default=2.0)
    beta_lift: float = bounded(0.0, 1.0, "rad", "sideslip in rad: is it in degrees?", default=0.05)
    lift_gain_beta: float = bounded(0.0, 1e3, "1/rad", "throttle lifted per rad of sideslip",
                                    default=8.0)
    yaw_lift: float = bounded(0.0, 10.0, "rad/s", "yaw-rate excess in rad/s: is it in deg/s?",
                              default=0.0)
    lift_gain_yaw: float = bounded(0.0, 1e3, "s/rad",
                                   "throttle lifted per rad/s of yaw-rate excess", default=3.0)
    lift_lag: float = bounded(0.0, 10.0, "s", "reflex time constant in s: is it in ms?",
                              default=0.08, open_lo=True)
    throttle_rate: float = bounded(0.0, 1e3, "1/s", "throttle rise rate", default=4.0, open_lo=True)
    upshift: float = bounded(0.0, 1.0, "", "share of the rev limit", default=0.95)
    downshift: float = bounded(0.0, 1.0, "", "share of the rev limit", default=0.75)
    min_gear_time: float = bounded(0.0, 60.0, "s", "time between shifts in s: is it in ms?",
                                   default=1.0)
    speed_gain: float = bounded(0.0, 1e3, "1/s", "speed-error gain", default=2.0, open_lo=True)
    brake_share: float = bounded(0.0, 1.0, "", "share of the friction circle", default=0.85,
                                 open_lo=True)
    update_dt: float = bounded(0.0, 1.0, "s", "driver update period in s: is it in ms?",
                               default=0.01, open_lo=True)
    liftoff_delay: float = bounded(0.0, 30.0, "s", "time after the apex in s: is it in ms?",
                                   default=0.0)
    liftoff_time: float = bounded(0.0, 30.0, "s", "lift-off duration in s: is it in ms?",
                                  default=0.0)

    def __post_init__(self) -> None:
        check_bounded_fields(self)
        if not self.downshift < self.upshift <= 1.0:
            raise ValueError(f"DriverParams.upshift = {self.upshift}, downshift = "
                             f"{self.downshift}: expected 0 <= downshift < upshift <= 1")


# --- scenario row Q: geometry, road and driver parameters of one lane -----------------------
#: the rows of this module, declared in ``rows.toml`` beside it (Q's scenario columns; the
#: driver's columns of Q follow from :class:`DriverParams` below)
_ROWS = load_records(Path(__file__).with_name("rows.toml"))
_SCENARIO_COLUMNS = _ROWS["SCENARIO"].columns
#: the scenario columns of Q (:func:`lsdiff_env.scenario.pack.scenario_columns` fills them)
SCENARIO_NAMES = tuple(c.name for c in _SCENARIO_COLUMNS)


def _attribute_docs(cls: type) -> dict[str, str]:
    """``name : text`` entries of the Attributes section of ``cls``'s docstring, by name."""
    docs: dict[str, str] = {}
    name = ""
    for line in (cls.__doc__ or "").split("Attributes", 1)[-1].splitlines():
        head, sep, text = line.strip().partition(" : ")
        if sep and head.isidentifier():
            name, docs[head] = head, text
        elif name and line.strip():
            docs[name] += " " + line.strip()
    return docs


_DRIVER_DOCS = _attribute_docs(DriverParams)
#: every column of Q: the scenario columns, then one per :class:`DriverParams` field
SCENARIO_ROW = Record(_ROWS["SCENARIO"].title, _SCENARIO_COLUMNS + tuple(
    Column(f.name, f.metadata["bounds"].unit, f"driver: {_DRIVER_DOCS[f.name]}")
    for f in fields(DriverParams)))
SCENARIO = SCENARIO_ROW.index

# --- driver state row D -----------------------------------------------------------------
DRIVER_ROW = _ROWS["DRIVER"]
DRIVER = DRIVER_ROW.index


def write_driver_row(q: np.ndarray, d: DriverParams) -> None:
    """Copy ``d`` into the driver columns of the scenario row ``q`` (one per field)."""
    for f in fields(DriverParams):
        q[getattr(SCENARIO, f.name)] = getattr(d, f.name)


_MU_RANGE = Bounds(0.0, math.inf, "", "road friction scale", open_lo=True)
_RADIUS_RANGE = Bounds(0.0, math.inf, "m", "turn radius in m", open_lo=True)


def grip_limit(params: VehicleParams, mu: float, radius: float) -> tuple[float, float]:
    """Grip-limit speed of a steady turn of ``radius`` m on road friction ``mu``.

    Each axle must carry its share of m v^2 / R (a2/l front, a1/l rear) with the lateral
    capacity ``mu * 2 (q1 Fz + q2) Fz`` of its tyres at the static plus aero load Fz
    (downforce 0.5 rho S cz v^2 split by the aero balance; lateral load transfer is
    ignored).  Solved by bisection on v.

    Returns
    -------
    v_grip : m/s (capped at 150 m/s where downforce outgrows the demand).
    mu_eff : the effective lateral friction v^2 / R / (g + qz v^2 / m) at v_grip, with
        qz = 0.5 rho S cz: the driver's grip estimate for any other curvature.
    """
    check_in_range("grip_limit", "mu", mu, _MU_RANGE)
    check_in_range("grip_limit", "radius", radius, _RADIUS_RANGE)
    c, a = params.chassis, params.aero
    qz = a.half_rho_s * a.cz
    f01, f02 = params.static_loads()

    def margin(v: float) -> float:
        need = c.m * v * v / radius
        worst = math.inf
        for tyre, f0, share_need, bal in (
                (params.tyres.front, f01, c.a2, a.balance),
                (params.tyres.rear, f02, c.a1, 1.0 - a.balance)):
            fz = 0.5 * (2.0 * f0 + bal * qz * v * v)
            worst = min(worst, mu * 2.0 * tyre.friction(fz) * fz - need * share_need / c.l)
        return worst

    lo, hi = 0.0, 150.0
    if margin(hi) > 0.0:
        v = hi
    else:
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if margin(mid) > 0.0:
                lo = mid
            else:
                hi = mid
        v = lo
    mu_eff = v * v / radius / (G_ACC + qz * v * v / c.m)
    return v, mu_eff


@jit
def corner_speed(kappa: float, mu_eff: float, qzm: float, g: float, v_cap: float) -> float:
    """Grip-limit speed (m/s) at curvature ``kappa`` (1/m): v^2 kappa = mu (g + qz/m v^2)."""
    k = abs(kappa)
    den = k - mu_eff * qzm
    if den <= 0.0:
        return v_cap
    return min(math.sqrt(mu_eff * g / den), v_cap)


@jit
def fill_speed_profile(table: np.ndarray, n: int, mu_eff: float, qzm: float, g: float,
                       aggressiveness: float, brake_share: float, v_entry: float,
                       s_apex: float) -> None:
    """The driver's target speed (column ROAD.v_ref, m/s) along the road.

    Before the apex (``s_apex``, m): ``aggressiveness * corner_speed(kappa)`` where the
    road curves, reached by braking backwards at ``brake_share`` of the friction circle
    left over by the lateral acceleration v^2 kappa (trail braking), never above
    ``v_entry`` (m/s).  From the apex on: the lowest of those corner speeds from there to
    the end of the table, which grows far above any real speed on the exit straight (the
    driver is on the throttle there and this column is only a cap).  ``mu_eff``: the
    effective friction, ``qzm`` (1/m): downforce coefficient over mass, ``g`` (m/s^2).
    """
    j_apex = min(int(s_apex / DS), n - 1)
    v_next = 1e9
    for j in range(n - 1, -1, -1):
        vc = aggressiveness * corner_speed(table[j, ROAD.kappa], mu_eff, qzm, g, 1e3)
        if j >= j_apex:
            v_next = min(v_next, vc)
            table[j, ROAD.v_ref] = v_next
            continue
        a_tot = mu_eff * (g + qzm * v_next * v_next)
        a_lat = v_next * v_next * abs(table[j, ROAD.kappa])
        a_lon = brake_share * math.sqrt(max(a_tot * a_tot - a_lat * a_lat, 0.0))
        v = min(math.sqrt(v_next * v_next + 2.0 * a_lon * DS), vc)
        v_next = v
        table[j, ROAD.v_ref] = min(v, v_entry)


@jit
def _drive_force_throttle(P: np.ndarray, we: float, tau: float, force: float) -> float:
    """Throttle (0..1) for the engine to give the drive force ``force`` (N) at the road."""
    full = engine_torque(P, we, 1.0)
    drag = -engine_torque(P, we, 0.0)
    te = force * P[PARAM.r2] * tau
    return min(max((te + drag) / max(full + drag, 1.0), 0.0), 1.0)


@jit
def driver_update(P: np.ndarray, S: np.ndarray, C: np.ndarray, gear_arr: np.ndarray, i: int,
                  table: np.ndarray, n: int, Q: np.ndarray, D: np.ndarray) -> None:
    """One driver update of car ``i``: write steer, throttle, brakes, road friction, gear.

    ``P``, ``S``, ``C`` are the car's rows of the core's arrays, ``table`` its centreline
    (``n`` rows), ``Q`` its scenario row and ``D`` its driver-state row.
    """
    ddt = Q[SCENARIO.update_dt]
    u, v, r = S[STATE.u], S[STATE.v], S[STATE.r]
    x, y, psi = S[STATE.x], S[STATE.y], S[STATE.psi]
    j, s, e_y, e_psi = path_frame(table, n, x, y, psi, int(D[DRIVER.track_index]))
    D[DRIVER.track_index] = j
    kap = sample(table, n, s, ROAD.kappa)
    D[DRIVER.s], D[DRIVER.e_y], D[DRIVER.e_psi], D[DRIVER.kappa] = s, e_y, e_psi, kap
    uu = max(u, 1.0)
    dirn = Q[SCENARIO.direction]
    m, l = P[PARAM.m], P[PARAM.l]

    # --- steering: preview point, pure pursuit, yaw-rate damping, authority and rate limits
    lp = max(Q[SCENARIO.preview_min], Q[SCENARIO.preview_time] * uu)
    dx = sample(table, n, s + lp, ROAD.x) - x
    dy = sample(table, n, s + lp, ROAD.y) - y
    c, sn = math.cos(psi), math.sin(psi)
    xv = c * dx + sn * dy
    yv = -sn * dx + c * dy
    k_cmd = 2.0 * yv / max(xv * xv + yv * yv, 1.0)
    beta = math.atan2(v, uu)
    delta = l * k_cmd + Q[SCENARIO.yaw_damping] * (uu * k_cmd - r)
    # counter-steer: front wheels turned towards the direction of travel in a slide
    b_cs = Q[SCENARIO.countersteer_beta]
    delta += Q[SCENARIO.countersteer] * (beta - min(max(beta, -b_cs), b_cs))
    delta = min(max(delta, -Q[SCENARIO.max_steer]), Q[SCENARIO.max_steer])
    step = Q[SCENARIO.steer_rate] * ddt
    delta = D[DRIVER.steer] + min(max(delta - D[DRIVER.steer], -step), step)
    D[DRIVER.steer] = delta

    # --- speed: braking / holding before the apex, traction after it
    gear = gear_arr[i]
    tau = overall_ratio(P, gear)
    we = 0.5 * (S[STATE.w21] + S[STATE.w22]) / tau
    drag_force = P[PARAM.half_rho_s] * P[PARAM.cx] * u * abs(u)
    thr_target = 0.0
    a_brake = 0.0
    if s < Q[SCENARIO.s_apex]:
        s_look = s + 0.3 * uu
        v_ref = sample(table, n, s_look, ROAD.v_ref)
        v_a = sample(table, n, s_look + DS, ROAD.v_ref)
        a_ff = max((v_ref * v_ref - v_a * v_a) / (2.0 * DS), 0.0)
        err = u - v_ref
        if err > 0.0 and (a_ff > 0.0 or err > 0.5):
            a_brake = a_ff + Q[SCENARIO.speed_gain] * err
        else:
            force = drag_force + m * Q[SCENARIO.speed_gain] * (v_ref - u)
            thr_target = _drive_force_throttle(P, we, tau, force)
        phase = 0.0 if s < Q[SCENARIO.s0] else (1.0 if s < Q[SCENARIO.s1] else 2.0)
    else:
        phase = 3.0
        fz2 = 2.0 * P[PARAM.fz2_static] + (1.0 - P[PARAM.bal]) * Q[SCENARIO.qz_per_mass] * m * u * u
        fy2 = m * P[PARAM.a1] / l * u * u * max(abs(kap), abs(k_cmd))
        cap = math.sqrt(max((Q[SCENARIO.mu_eff] * fz2) ** 2 - fy2 * fy2, 0.0))
        thr_target = _drive_force_throttle(P, we, tau, Q[SCENARIO.overask] * cap + drag_force)
    D[DRIVER.phase] = phase

    # --- slide reflex: lift on sideslip beyond beta_lift and on yaw-rate excess, with a lag
    b_ex = max(abs(beta) - Q[SCENARIO.beta_lift], 0.0)
    turn = dirn if kap == 0.0 else math.copysign(1.0, kap)  # the bend under the car
    r_ex = max(turn * (r - u * kap) - Q[SCENARIO.yaw_lift], 0.0)
    z = Q[SCENARIO.lift_gain_beta] * b_ex + Q[SCENARIO.lift_gain_yaw] * r_ex
    D[DRIVER.lift] += (z - D[DRIVER.lift]) * min(ddt / Q[SCENARIO.lift_lag], 1.0)
    thr_target *= max(1.0 - D[DRIVER.lift], 0.0)
    thr = D[DRIVER.throttle]
    thr = min(thr_target, thr + Q[SCENARIO.throttle_rate] * ddt)
    if phase == 3.0:
        D[DRIVER.time_after_apex] += ddt
        t_lift = D[DRIVER.time_after_apex] - Q[SCENARIO.liftoff_delay]
        if Q[SCENARIO.liftoff_time] > 0.0 and 0.0 <= t_lift < Q[SCENARIO.liftoff_time]:
            thr = 0.0  # lift-off (ISO 9816 power-off): the throttle closes at once
    D[DRIVER.throttle] = thr

    # --- brakes: a deceleration request turned into pedal and wheel torques
    pedal = 0.0
    if a_brake > 0.0:
        g = P[PARAM.g]
        a_cap = Q[SCENARIO.mu_eff] * (g + Q[SCENARIO.qz_per_mass] * u * u)
        a_brake = min(a_brake, a_cap)
        r_mean = 0.5 * (P[PARAM.r1] + P[PARAM.r2])
        pedal = min(max((m * a_brake - drag_force) * r_mean / P[PARAM.bmax], 0.0), 1.0)
    D[DRIVER.pedal] = pedal
    front, rear = wheel_brake_torques(pedal, P[PARAM.bmax], P[PARAM.bfront])

    C[INPUT.steer] = delta
    C[INPUT.throttle] = thr
    C[INPUT.mb11] = C[INPUT.mb12] = front
    C[INPUT.mb21] = C[INPUT.mb22] = rear

    # --- the road's friction under each wheel (the scenario's, not the driver's plan)
    road_friction(P, C, dirn, Q[SCENARIO.mu], Q[SCENARIO.split_mu], Q[SCENARIO.s_apex],
                  Q[SCENARIO.patch_mu],
                  Q[SCENARIO.patch_start], Q[SCENARIO.patch_end], s, e_y, e_psi)

    # --- gears on engine speed, with a minimum time in gear
    D[DRIVER.time_in_gear] += ddt
    if D[DRIVER.time_in_gear] >= Q[SCENARIO.min_gear_time]:
        rev = P[PARAM.revlim]
        if we > Q[SCENARIO.upshift] * rev and gear < int(P[PARAM.ngear]):
            gear_arr[i] = gear + 1
            D[DRIVER.time_in_gear] = 0.0
        elif gear > 1 and (we < 0.3 * rev or (phase < 3.0 and we * tau / overall_ratio(
                P, gear - 1) < Q[SCENARIO.downshift] * rev)):
            gear_arr[i] = gear - 1
            D[DRIVER.time_in_gear] = 0.0
