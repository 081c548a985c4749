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

import numpy as np

from ..validation import Bounds, check_fields, check_in_range
from ..vehicle._jit import jit
from ..vehicle.brakes import wheel_brake_torques
from ..vehicle.driveline import engine_torque, overall_ratio
from ..vehicle.layout import (
    C_MB11,
    C_MB12,
    C_MB21,
    C_MB22,
    C_STEER,
    C_THROTTLE,
    P_A1,
    P_BAL,
    P_BFRONT,
    P_BMAX,
    P_CX,
    P_FZ2_STATIC,
    P_G,
    P_HALF_RHO_S,
    P_L,
    P_M,
    P_NGEAR,
    P_R1,
    P_R2,
    P_REVLIM,
    S_PSI,
    S_R,
    S_U,
    S_V,
    S_W21,
    S_W22,
    S_X,
    S_Y,
)
from ..vehicle.params import G_ACC, VehicleParams
from .road import road_friction
from .track import DS, TR_KAPPA, TR_V_REF, TR_X, TR_Y, path_frame, sample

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

    preview_time: float = 0.7
    preview_min: float = 6.0
    yaw_damping: float = 0.15
    max_steer: float = 0.30
    steer_rate: float = 0.6
    countersteer: float = 1.0
    countersteer_beta: float = 0.03
    overask: float = 2.0
    beta_lift: float = 0.05
    lift_gain_beta: float = 8.0
    yaw_lift: float = 0.0
    lift_gain_yaw: float = 3.0
    lift_lag: float = 0.08
    throttle_rate: float = 4.0
    upshift: float = 0.95
    downshift: float = 0.75
    min_gear_time: float = 1.0
    speed_gain: float = 2.0
    brake_share: float = 0.85
    update_dt: float = 0.01
    liftoff_delay: float = 0.0
    liftoff_time: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, _DRIVER_RANGES)
        if not self.downshift < self.upshift <= 1.0:
            raise ValueError(f"DriverParams.upshift = {self.upshift}, downshift = "
                             f"{self.downshift}: expected 0 <= downshift < upshift <= 1")


# Physical ranges of the driver's parameters: each admits the defaults with a wide margin
# and refuses a value in a usual wrong unit (degrees for radians, ms for s).
_DRIVER_RANGES: dict[str, Bounds] = {
    "preview_time": Bounds(0.0, 5.0, "s", "look-ahead time in s", open_lo=True),
    "preview_min": Bounds(0.0, 100.0, "m", "shortest look-ahead distance in m"),
    "yaw_damping": Bounds(0.0, 5.0, "s", "steer per yaw-rate error, rad/(rad/s)"),
    # road-wheel steer: 1 rad (57 deg) is beyond any steering lock; degrees are refused
    "max_steer": Bounds(0.0, 1.0, "rad", "road-wheel steer in rad: is it in degrees?",
                        open_lo=True),
    "steer_rate": Bounds(0.0, 20.0, "rad/s", "road-wheel steer rate in rad/s: in deg/s?",
                         open_lo=True),
    "countersteer": Bounds(0.0, 10.0, "rad/rad", "counter-steer gain"),
    "countersteer_beta": Bounds(0.0, 1.0, "rad", "sideslip in rad: is it in degrees?"),
    "overask": Bounds(0.0, 10.0, "", "drive-force request over the rear axle's capacity"),
    "beta_lift": Bounds(0.0, 1.0, "rad", "sideslip in rad: is it in degrees?"),
    "lift_gain_beta": Bounds(0.0, 1e3, "1/rad", "throttle lifted per rad of sideslip"),
    "yaw_lift": Bounds(0.0, 10.0, "rad/s", "yaw-rate excess in rad/s: is it in deg/s?"),
    "lift_gain_yaw": Bounds(0.0, 1e3, "s/rad", "throttle lifted per rad/s of yaw-rate excess"),
    "lift_lag": Bounds(0.0, 10.0, "s", "reflex time constant in s: is it in ms?",
                       open_lo=True),
    "throttle_rate": Bounds(0.0, 1e3, "1/s", "throttle rise rate", open_lo=True),
    "upshift": Bounds(0.0, 1.0, "", "share of the rev limit"),
    "downshift": Bounds(0.0, 1.0, "", "share of the rev limit"),
    "min_gear_time": Bounds(0.0, 60.0, "s", "time between shifts in s: is it in ms?"),
    "speed_gain": Bounds(0.0, 1e3, "1/s", "speed-error gain", open_lo=True),
    "brake_share": Bounds(0.0, 1.0, "", "share of the friction circle", open_lo=True),
    "liftoff_delay": Bounds(0.0, 30.0, "s", "time after the apex in s: is it in ms?"),
    "liftoff_time": Bounds(0.0, 30.0, "s", "lift-off duration in s: is it in ms?"),
    "update_dt": Bounds(0.0, 1.0, "s", "driver update period in s: is it in ms?",
                        open_lo=True),
}


# --- scenario row Q: geometry, road and driver parameters of one lane -----------------------
#: the scenario columns of Q (the constant of "x_y" is ``Q_X_Y``): turn direction (+1 left,
#: -1 right), stations (m) of the corner's start, the arc's start, the apex, the arc's end,
#: the corner's end and the exit line, half the road width (m), road friction scale, the
#: driver's effective lateral friction, downforce per unit mass and speed squared
#: 0.5 rho S cz / m (1/m), entry, apex-target and grip-limit speeds (m/s), split-friction
#: scale and arc radius (m)
SCENARIO_NAMES = (
    "direction", "s0", "s1", "s_apex", "s2", "s3", "s_exit", "half_width", "mu", "mu_eff",
    "qz_per_mass", "entry_speed", "apex_speed", "grip_speed", "split_mu", "radius",
    "patch_mu", "patch_start", "patch_end",
)
#: every column of Q: the scenario columns, then one per :class:`DriverParams` field
Q_NAMES = SCENARIO_NAMES + tuple(f.name for f in fields(DriverParams))
(Q_DIRECTION, Q_S0, Q_S1, Q_S_APEX, Q_S2, Q_S3, Q_S_EXIT, Q_HALF_WIDTH, Q_MU, Q_MU_EFF,
 Q_QZ_PER_MASS, Q_ENTRY_SPEED, Q_APEX_SPEED, Q_GRIP_SPEED, Q_SPLIT_MU, Q_RADIUS,
 Q_PATCH_MU, Q_PATCH_START, Q_PATCH_END,
 Q_PREVIEW_TIME, Q_PREVIEW_MIN, Q_YAW_DAMPING, Q_MAX_STEER, Q_STEER_RATE, Q_COUNTERSTEER,
 Q_COUNTERSTEER_BETA, Q_OVERASK, Q_BETA_LIFT, Q_LIFT_GAIN_BETA, Q_YAW_LIFT, Q_LIFT_GAIN_YAW,
 Q_LIFT_LAG, Q_THROTTLE_RATE, Q_UPSHIFT, Q_DOWNSHIFT, Q_MIN_GEAR_TIME, Q_SPEED_GAIN,
 Q_BRAKE_SHARE, Q_UPDATE_DT, Q_LIFTOFF_DELAY, Q_LIFTOFF_TIME) = range(len(Q_NAMES))
NQ = len(Q_NAMES)
FIRST_DRIVER_COLUMN = len(SCENARIO_NAMES)  # first driver column

# --- driver state row D -----------------------------------------------------------------
#: the driver's state: row of the centreline table it last projected on, road-wheel steer
#: (rad), throttle, brake pedal, slide-reflex lift, time in gear (s), phase (index into
#: :data:`PHASES`), physics steps to its next update, path frame (station s, lateral
#: offset e_y, heading error e_psi, road curvature under the car)
D_NAMES = ("track_index", "steer", "throttle", "pedal", "lift", "time_in_gear", "phase",
           "countdown", "s", "e_y", "e_psi", "kappa", "time_after_apex")
(D_TRACK_INDEX, D_STEER, D_THROTTLE, D_PEDAL, D_LIFT, D_TIME_IN_GEAR, D_PHASE, D_COUNTDOWN,
 D_S, D_EY, D_EPSI, D_KAPPA, D_TIME_AFTER_APEX) = range(len(D_NAMES))
ND = len(D_NAMES)


def write_driver_row(q: np.ndarray, d: DriverParams) -> None:
    """Copy ``d`` into the driver columns of the scenario row ``q`` (one per field)."""
    for k, f in enumerate(fields(DriverParams)):
        q[FIRST_DRIVER_COLUMN + k] = getattr(d, f.name)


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
    """The driver's target speed (column TR_V_REF, m/s) along the road.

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
        vc = aggressiveness * corner_speed(table[j, TR_KAPPA], mu_eff, qzm, g, 1e3)
        if j >= j_apex:
            v_next = min(v_next, vc)
            table[j, TR_V_REF] = v_next
            continue
        a_tot = mu_eff * (g + qzm * v_next * v_next)
        a_lat = v_next * v_next * abs(table[j, TR_KAPPA])
        a_lon = brake_share * math.sqrt(max(a_tot * a_tot - a_lat * a_lat, 0.0))
        v = min(math.sqrt(v_next * v_next + 2.0 * a_lon * DS), vc)
        v_next = v
        table[j, TR_V_REF] = min(v, v_entry)


@jit
def _drive_force_throttle(P: np.ndarray, we: float, tau: float, force: float) -> float:
    """Throttle (0..1) for the engine to give the drive force ``force`` (N) at the road."""
    full = engine_torque(P, we, 1.0)
    drag = -engine_torque(P, we, 0.0)
    te = force * P[P_R2] * tau
    return min(max((te + drag) / max(full + drag, 1.0), 0.0), 1.0)


@jit
def driver_update(P: np.ndarray, S: np.ndarray, C: np.ndarray, gear_arr: np.ndarray, i: int,
                  table: np.ndarray, n: int, Q: np.ndarray, D: np.ndarray) -> None:
    """One driver update of car ``i``: write steer, throttle, brakes, road friction, gear.

    ``P``, ``S``, ``C`` are the car's rows of the core's arrays, ``table`` its centreline
    (``n`` rows), ``Q`` its scenario row and ``D`` its driver-state row.
    """
    ddt = Q[Q_UPDATE_DT]
    u, v, r = S[S_U], S[S_V], S[S_R]
    x, y, psi = S[S_X], S[S_Y], S[S_PSI]
    j, s, e_y, e_psi = path_frame(table, n, x, y, psi, int(D[D_TRACK_INDEX]))
    D[D_TRACK_INDEX] = j
    kap = sample(table, n, s, TR_KAPPA)
    D[D_S], D[D_EY], D[D_EPSI], D[D_KAPPA] = s, e_y, e_psi, kap
    uu = max(u, 1.0)
    dirn = Q[Q_DIRECTION]
    m, l = P[P_M], P[P_L]

    # --- steering: preview point, pure pursuit, yaw-rate damping, authority and rate limits
    lp = max(Q[Q_PREVIEW_MIN], Q[Q_PREVIEW_TIME] * uu)
    dx = sample(table, n, s + lp, TR_X) - x
    dy = sample(table, n, s + lp, TR_Y) - y
    c, sn = math.cos(psi), math.sin(psi)
    xv = c * dx + sn * dy
    yv = -sn * dx + c * dy
    k_cmd = 2.0 * yv / max(xv * xv + yv * yv, 1.0)
    beta = math.atan2(v, uu)
    delta = l * k_cmd + Q[Q_YAW_DAMPING] * (uu * k_cmd - r)
    # counter-steer: front wheels turned towards the direction of travel in a slide
    b_cs = Q[Q_COUNTERSTEER_BETA]
    delta += Q[Q_COUNTERSTEER] * (beta - min(max(beta, -b_cs), b_cs))
    delta = min(max(delta, -Q[Q_MAX_STEER]), Q[Q_MAX_STEER])
    step = Q[Q_STEER_RATE] * ddt
    delta = D[D_STEER] + min(max(delta - D[D_STEER], -step), step)
    D[D_STEER] = delta

    # --- speed: braking / holding before the apex, traction after it
    gear = gear_arr[i]
    tau = overall_ratio(P, gear)
    we = 0.5 * (S[S_W21] + S[S_W22]) / tau
    drag_force = P[P_HALF_RHO_S] * P[P_CX] * u * abs(u)
    thr_target = 0.0
    a_brake = 0.0
    if s < Q[Q_S_APEX]:
        s_look = s + 0.3 * uu
        v_ref = sample(table, n, s_look, TR_V_REF)
        v_a = sample(table, n, s_look + DS, TR_V_REF)
        a_ff = max((v_ref * v_ref - v_a * v_a) / (2.0 * DS), 0.0)
        err = u - v_ref
        if err > 0.0 and (a_ff > 0.0 or err > 0.5):
            a_brake = a_ff + Q[Q_SPEED_GAIN] * err
        else:
            force = drag_force + m * Q[Q_SPEED_GAIN] * (v_ref - u)
            thr_target = _drive_force_throttle(P, we, tau, force)
        phase = 0.0 if s < Q[Q_S0] else (1.0 if s < Q[Q_S1] else 2.0)
    else:
        phase = 3.0
        fz2 = 2.0 * P[P_FZ2_STATIC] + (1.0 - P[P_BAL]) * Q[Q_QZ_PER_MASS] * m * u * u
        fy2 = m * P[P_A1] / l * u * u * max(abs(kap), abs(k_cmd))
        cap = math.sqrt(max((Q[Q_MU_EFF] * fz2) ** 2 - fy2 * fy2, 0.0))
        thr_target = _drive_force_throttle(P, we, tau, Q[Q_OVERASK] * cap + drag_force)
    D[D_PHASE] = phase

    # --- slide reflex: lift on sideslip beyond beta_lift and on yaw-rate excess, with a lag
    b_ex = max(abs(beta) - Q[Q_BETA_LIFT], 0.0)
    turn = dirn if kap == 0.0 else math.copysign(1.0, kap)  # the bend under the car
    r_ex = max(turn * (r - u * kap) - Q[Q_YAW_LIFT], 0.0)
    z = Q[Q_LIFT_GAIN_BETA] * b_ex + Q[Q_LIFT_GAIN_YAW] * r_ex
    D[D_LIFT] += (z - D[D_LIFT]) * min(ddt / Q[Q_LIFT_LAG], 1.0)
    thr_target *= max(1.0 - D[D_LIFT], 0.0)
    thr = D[D_THROTTLE]
    thr = min(thr_target, thr + Q[Q_THROTTLE_RATE] * ddt)
    if phase == 3.0:
        D[D_TIME_AFTER_APEX] += ddt
        t_lift = D[D_TIME_AFTER_APEX] - Q[Q_LIFTOFF_DELAY]
        if Q[Q_LIFTOFF_TIME] > 0.0 and 0.0 <= t_lift < Q[Q_LIFTOFF_TIME]:
            thr = 0.0  # lift-off (ISO 9816 power-off): the throttle closes at once
    D[D_THROTTLE] = thr

    # --- brakes: a deceleration request turned into pedal and wheel torques
    pedal = 0.0
    if a_brake > 0.0:
        g = P[P_G]
        a_cap = Q[Q_MU_EFF] * (g + Q[Q_QZ_PER_MASS] * u * u)
        a_brake = min(a_brake, a_cap)
        r_mean = 0.5 * (P[P_R1] + P[P_R2])
        pedal = min(max((m * a_brake - drag_force) * r_mean / P[P_BMAX], 0.0), 1.0)
    D[D_PEDAL] = pedal
    front, rear = wheel_brake_torques(pedal, P[P_BMAX], P[P_BFRONT])

    C[C_STEER] = delta
    C[C_THROTTLE] = thr
    C[C_MB11] = front
    C[C_MB12] = front
    C[C_MB21] = rear
    C[C_MB22] = rear

    # --- the road's friction under each wheel (the scenario's, not the driver's plan)
    road_friction(P, C, dirn, Q[Q_MU], Q[Q_SPLIT_MU], Q[Q_S_APEX], Q[Q_PATCH_MU],
                  Q[Q_PATCH_START], Q[Q_PATCH_END], s, e_y, e_psi)

    # --- gears on engine speed, with a minimum time in gear
    D[D_TIME_IN_GEAR] += ddt
    if D[D_TIME_IN_GEAR] >= Q[Q_MIN_GEAR_TIME]:
        rev = P[P_REVLIM]
        if we > Q[Q_UPSHIFT] * rev and gear < int(P[P_NGEAR]):
            gear_arr[i] = gear + 1
            D[D_TIME_IN_GEAR] = 0.0
        elif gear > 1 and (we < 0.3 * rev or (phase < 3.0 and we * tau / overall_ratio(
                P, gear - 1) < Q[Q_DOWNSHIFT] * rev)):
            gear_arr[i] = gear - 1
            D[D_TIME_IN_GEAR] = 0.0
