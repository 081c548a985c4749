"""Compiled step of the cornering environment: driver, physics, path frame, observation,
reward and termination of N lanes in one call.

The single environment is the N = 1 case of the same kernel, so single and vector
environments can never disagree.  The kernels take the lanes' arrays as one
:class:`LaneArrays` (a NamedTuple, which numba passes as one value and reads by field
name), declared once below with each array's shape, type and meaning; the column names of
each row come from :mod:`lsdiff_env.vehicle.layout`, :mod:`lsdiff_env.scenario.track`,
:mod:`lsdiff_env.scenario.driver`, this module (``E``, ``A``, the observation) and
:mod:`.reward` (the reward terms' names, weights and indices).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import native
from ..scenario.driver import (
    D_COUNTDOWN,
    D_EPSI,
    D_EY,
    D_KAPPA,
    D_PEDAL,
    D_S,
    D_TRACK_INDEX,
    Q_GRIP_SPEED,
    Q_HALF_WIDTH,
    Q_S0,
    Q_S_EXIT,
    driver_update,
)
from ..scenario.track import TR_KAPPA, path_frame, sample
from ..vehicle._jit import jit, jit_parallel, prange
from ..vehicle.driveline import overall_ratio
from ..vehicle.dynamics import SLIP_21, SLIP_22, substep
from ..vehicle.layout import (
    C_PCMD,
    C_STEER,
    C_THROTTLE,
    P_G,
    P_NGEAR,
    P_PMAX,
    P_R1,
    P_R2,
    P_REVLIM,
    S_AX,
    S_AY,
    S_ECLUTCH,
    S_PACT,
    S_PSI,
    S_R,
    S_T,
    S_U,
    S_V,
    S_W11,
    S_W12,
    S_W21,
    S_W22,
    S_X,
    S_Y,
)
from .doc_tables import markdown_table
from .reward import NTERM, TERM_NAMES, StepFacts, reward_terms

native.install()  # the single environment's kernels run ahead-of-time compiled where built

# --- observation ----------------------------------------------------------------------------
OBS_BOUND = 10.0  # every entry is clipped to [-OBS_BOUND, OBS_BOUND]
V_SCALE = 50.0  # m/s: wheel rim speeds W R are divided by this
R_SCALE = 1.0  # rad/s: yaw rate scale
DW_SCALE = 2.0  # m/s: rear rim-speed difference scale
BETA_SCALE = 0.3  # rad
EPSI_SCALE = 0.5  # rad
STEER_SCALE = 0.3  # rad
KAP_SCALE = 20.0  # m: curvature times this
DIST_SCALE = 200.0  # m
PREVIEW = (0.0, 20.0, 40.0, 60.0)  # m, curvature preview distances


@dataclass(frozen=True)
class ObsEntry:
    """One observation entry: its name, how it is normalised and what it measures."""

    name: str
    scale: str
    meaning: str


#: the observation, in order (:func:`observe` writes the entries in this order)
OBS: tuple[ObsEntry, ...] = (
    *(ObsEntry(f"wheel_speed_{w}", f"W R / {V_SCALE:g} m/s", f"rim speed of wheel {w} ({n})")
      for w, n in (("11", "front left"), ("12", "front right"), ("21", "rear left"),
                   ("22", "rear right"))),
    ObsEntry("yaw_rate", f"/ {R_SCALE:g} rad/s", "yaw rate r (+ = left)"),
    ObsEntry("accel_x", "/ g", "longitudinal acceleration of G"),
    ObsEntry("accel_y", "/ g", "lateral acceleration of G (+ = left)"),
    ObsEntry("steer", f"/ {STEER_SCALE:g} rad", "road-wheel steer"),
    ObsEntry("throttle", "0..1", "throttle"),
    ObsEntry("brake", "0..1", "brake pedal"),
    ObsEntry("gear", "/ number of gears", "gear"),
    ObsEntry("engine_speed", "/ rev limit", "engine speed We"),
    ObsEntry("p", "/ p_max", "applied clutch force"),
    ObsEntry("rear_speed_difference", f"/ {DW_SCALE:g} m/s", "(W22 - W21) R2"),
    ObsEntry("diff_mode", "-1, 0, +1", "0 LOCKED, +1 SLIP_21 (W21 > W22), -1 SLIP_22"),
    ObsEntry("sideslip_estimate", f"/ {BETA_SCALE:g} rad", "atan(v / max(abs(u), 1 m/s))"),
    ObsEntry("lateral_offset", "/ half road width", "offset from the centreline (+ = left)"),
    ObsEntry("heading_error", f"/ {EPSI_SCALE:g} rad", "car heading minus road heading"),
    *(ObsEntry(f"curvature_{d:g}m", f"x {KAP_SCALE:g} m", f"road curvature {d:g} m ahead "
               "(+ = left)") for d in PREVIEW),
    ObsEntry("distance_to_exit", f"/ {DIST_SCALE:g} m",
             "distance to the exit line along the road"),
)
OBS_NAMES: tuple[str, ...] = tuple(o.name for o in OBS)
NOBS = len(OBS)


def observations_doc() -> str:
    """The Markdown table of the observation (index, name, scale, meaning) from :data:`OBS`."""
    rows = [(str(k), o.name, o.scale, o.meaning) for k, o in enumerate(OBS)]
    return markdown_table(("idx", "name", "scale", "meaning"), rows)


NO_ACTION = 2.0  # marks 'no previous action' in A_PREV_ACTION

# --- outcomes ---------------------------------------------------------------------------
OUTCOMES: tuple[str, ...] = ("running", "exit", "spin", "off_track", "stalled", "timeout",
                             "non_finite")
RUNNING, EXIT, SPIN, OFF_TRACK, STALLED, TIMEOUT, NON_FINITE = range(len(OUTCOMES))

# --- env parameter row E (the constant of "x_y" is ``E_X_Y``) ------------------------------
#: reward weights (one per term, in :data:`TERM_NAMES` order), then the limits: sideslip
#: where the sideslip term starts, sideslip and heading error that end an episode as a spin
#: (rad), stall speed (m/s), half the car's width (m), control period (s), the driver's
#: period in physics steps and the episode's time limit in control steps (the one place the
#: limit is decided: a lane still running after that many steps ends as ``TIMEOUT``)
#: (the weights are the block ``E[E_W:E_W + NTERM]``, so a term added to the reward table
#: needs no constant here)
E_W = 0
E_NAMES = tuple(f"w_{name}" for name in TERM_NAMES) + (
    "sideslip_threshold", "spin_sideslip", "spin_heading", "stall_speed", "half_car_width",
    "control_dt", "driver_steps", "max_steps")
(E_SIDESLIP_THRESHOLD, E_SPIN_SIDESLIP, E_SPIN_HEADING, E_STALL_SPEED, E_HALF_CAR_WIDTH,
 E_CONTROL_DT, E_DRIVER_STEPS, E_MAX_STEPS) = range(E_W + NTERM, len(E_NAMES))
NE = len(E_NAMES)
#: E column of each reward term's weight, by term name
WEIGHT_COLUMNS: dict[str, int] = {name: E_W + k for k, name in enumerate(TERM_NAMES)}

# --- episode accumulators A (the constant of "x_y" is ``A_X_Y``) ---------------------------
#: previous action (:data:`NO_ACTION` before the first step), station (m), speed (m/s) and
#: time (s) at the last control step, largest |sideslip| (rad), sum of squared yaw-rate
#: errors ((rad/s)^2), control steps taken, time the corner started (s, -1 before), clutch
#: slip energy at the last control step and at the start (J), exit speed (m/s) and time
#: (s), sum of the applied p / p_max after each control step
A_NAMES = ("prev_action", "s", "speed", "t", "max_abs_beta", "yaw_error_sq_sum",
           "control_steps", "corner_start_time", "e_clutch", "e_clutch_start", "exit_speed",
           "exit_time", "p_share_sum")
(A_PREV_ACTION, A_S, A_SPEED, A_T, A_MAX_ABS_BETA, A_YAW_ERROR_SQ_SUM, A_CONTROL_STEPS,
 A_CORNER_START_TIME, A_E_CLUTCH, A_E_CLUTCH_START, A_EXIT_SPEED, A_EXIT_TIME,
 A_P_SHARE_SUM) = range(len(A_NAMES))
NA = len(A_NAMES)


@jit
def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


@dataclass(frozen=True)
class LaneField:
    """One array of :class:`LaneArrays`: its name, numba type, shape (N lanes) and meaning
    (float64 unless the type says otherwise; units where it has them)."""

    name: str
    numba_type: str
    shape: str
    meaning: str


#: the arrays of N lanes that the compiled step reads and writes, declared once: the
#: record's fields, their numba types (the native module's signatures) and the table of
#: :class:`LaneArrays`' docstring come from here
LANE_FIELDS: tuple[LaneField, ...] = (
    LaneField("P", "f8[:, :]", "(N, NP)", "each car's parameters (`vehicle/layout.py`)"),
    LaneField("S", "f8[:, :]", "(N, NS)", "each car's continuous state and energy accounts"),
    LaneField("C", "f8[:, :]", "(N, NC)", "each car's inputs held over a control interval"),
    LaneField("mode", "i8[:]", "(N,)", "differential mode (`DiffMode`)"),
    LaneField("gear", "i8[:]", "(N,)", "engaged gear"),
    LaneField("TR", "f8[:, :, :]", "(N, M, NTR)", "centreline tables (`scenario/track.py`)"),
    LaneField("NPTS", "i8[:]", "(N,)", "the tables' lengths"),
    LaneField("Q", "f8[:, :]", "(N, NQ)", "scenario rows (`scenario/driver.py`)"),
    LaneField("D", "f8[:, :]", "(N, ND)", "driver states"),
    LaneField("E", "f8[:, :]", "(N, NE)", "reward weights and limits (`E_NAMES`)"),
    LaneField("A", "f8[:, :]", "(N, NA)", "episode accumulators (`A_NAMES`)"),
    LaneField("act", "f8[:]", "(N,)", "actions in [-1, 1]"),
    LaneField("active", "u1[:]", "(N,)", "1 for the lanes to step"),
    LaneField("noise", "f8[:, :]", "(N, NOBS)", "sensor noise added to the observation "
              "(normalised units)"),
    LaneField("obs", "f4[:, :]", "(N, NOBS)", "observations (`OBS_NAMES`)"),
    LaneField("rew", "f8[:]", "(N,)", "this step's rewards"),
    LaneField("terms", "f8[:, :]", "(N, NTERM)", "this step's reward terms (`TERM_NAMES`)"),
    LaneField("outcome", "i8[:]", "(N,)", "outcomes (`OUTCOMES`)"),
    LaneField("tel", "f8[:, :, :]", "(1, 1, NT)", "the physics step's telemetry buffer (not "
              "recorded by the env)"),
)


def lane_arrays_doc() -> str:
    """The Markdown table of :class:`LaneArrays` (field, numba type, shape, meaning) from
    :data:`LANE_FIELDS`."""
    rows = [(f"``{f.name}``", f.numba_type, f.shape, f.meaning) for f in LANE_FIELDS]
    return markdown_table(("field", "type", "shape", "meaning"), rows)


LaneArrays = NamedTuple(  # type: ignore[misc]
    "LaneArrays", [(f.name, np.ndarray) for f in LANE_FIELDS])
LaneArrays.__doc__ = ("The arrays of N lanes that the compiled step reads and writes, one "
                      "field each (numba passes the record as one value and reads its fields "
                      "by name; :data:`LANE_FIELDS` declares them):\n\n" + lane_arrays_doc())
#: each field's numba type, in field order, for the ahead-of-time signatures
#: (:data:`lsdiff_env.native.ENTRY_POINTS`)
LaneArrays.NUMBA_TYPES = tuple(f.numba_type for f in LANE_FIELDS)


@jit
def observe(i: int, lanes: LaneArrays) -> None:
    """Write lane ``i``'s observation (names in :data:`OBS_NAMES`) from its current state.

    The path frame is taken from the driver-state row (updated by :func:`update_frame`).
    """
    p, s_, c, d, q = lanes.P[i], lanes.S[i], lanes.C[i], lanes.D[i], lanes.Q[i]
    o, noise = lanes.obs[i], lanes.noise[i]
    r1, r2 = p[P_R1], p[P_R2]
    g = lanes.gear[i]
    mode = lanes.mode[i]
    tau = overall_ratio(p, g)
    u = s_[S_U]
    beta = math.atan2(s_[S_V], max(abs(u), 1.0))
    table, n = lanes.TR[i], lanes.NPTS[i]
    s = d[D_S]
    vals = (
        s_[S_W11] * r1 / V_SCALE, s_[S_W12] * r1 / V_SCALE,
        s_[S_W21] * r2 / V_SCALE, s_[S_W22] * r2 / V_SCALE,
        s_[S_R] / R_SCALE, s_[S_AX] / p[P_G], s_[S_AY] / p[P_G],
        c[C_STEER] / STEER_SCALE, c[C_THROTTLE], d[D_PEDAL], g / p[P_NGEAR],
        0.5 * (s_[S_W21] + s_[S_W22]) / tau / p[P_REVLIM], s_[S_PACT] / p[P_PMAX],
        (s_[S_W22] - s_[S_W21]) * r2 / DW_SCALE,
        1.0 if mode == SLIP_21 else (-1.0 if mode == SLIP_22 else 0.0),
        beta / BETA_SCALE, d[D_EY] / q[Q_HALF_WIDTH], d[D_EPSI] / EPSI_SCALE,
    )
    for k in range(len(vals)):
        o[k] = _clip(vals[k] + noise[k], -OBS_BOUND, OBS_BOUND)
    base = len(vals)
    for k in range(len(PREVIEW)):
        kap = sample(table, n, s + PREVIEW[k], TR_KAPPA) * KAP_SCALE
        o[base + k] = _clip(kap + noise[base + k], -OBS_BOUND, OBS_BOUND)
    k = base + len(PREVIEW)
    o[k] = _clip((q[Q_S_EXIT] - s) / DIST_SCALE + noise[k], -OBS_BOUND, OBS_BOUND)
    if not math.isfinite(u):
        for k in range(NOBS):
            o[k] = 0.0


@jit
def update_frame(i: int, lanes: LaneArrays) -> None:
    """Project lane ``i``'s car on its centreline; store row, s, e_y, e_psi and curvature."""
    s_, d = lanes.S[i], lanes.D[i]
    if not (math.isfinite(s_[S_X]) and math.isfinite(s_[S_Y])):
        return
    table, n = lanes.TR[i], lanes.NPTS[i]
    j, s, e_y, e_psi = path_frame(table, n, s_[S_X], s_[S_Y], s_[S_PSI],
                                  int(d[D_TRACK_INDEX]))
    d[D_TRACK_INDEX] = j
    d[D_S], d[D_EY], d[D_EPSI] = s, e_y, e_psi
    d[D_KAPPA] = sample(table, n, s, TR_KAPPA)


@jit
def _lane_step(i: int, lanes: LaneArrays, n_sub: int, dt: float) -> None:
    p, st, c, q, d = lanes.P[i], lanes.S[i], lanes.C[i], lanes.Q[i], lanes.D[i]
    e, a_ = lanes.E[i], lanes.A[i]
    a = _clip(lanes.act[i], -1.0, 1.0)
    c[C_PCMD] = 0.5 * (a + 1.0) * p[P_PMAX]
    table, n = lanes.TR[i], lanes.NPTS[i]
    n_drv = int(e[E_DRIVER_STEPS])
    for _k in range(n_sub):
        if d[D_COUNTDOWN] <= 0.0:
            driver_update(p, st, c, lanes.gear, i, table, n, q, d)
            d[D_COUNTDOWN] = n_drv
        d[D_COUNTDOWN] -= 1.0
        substep(p, st, c, lanes.mode, lanes.gear, i, dt, lanes.tel, 0, False)
    update_frame(i, lanes)

    u, v, r = st[S_U], st[S_V], st[S_R]
    s, e_y, e_psi, kap = d[D_S], d[D_EY], d[D_EPSI], d[D_KAPPA]
    speed = math.sqrt(u * u + v * v)
    beta = math.atan2(v, max(abs(u), 1.0))
    t = st[S_T]
    ctrl_dt = e[E_CONTROL_DT]

    # episode statistics
    a_[A_MAX_ABS_BETA] = max(a_[A_MAX_ABS_BETA], abs(beta))
    yerr = r - u * kap
    a_[A_YAW_ERROR_SQ_SUM] += yerr * yerr
    a_[A_CONTROL_STEPS] += 1.0
    a_[A_P_SHARE_SUM] += st[S_PACT] / p[P_PMAX]
    if a_[A_CORNER_START_TIME] < 0.0 and s >= q[Q_S0]:
        a_[A_CORNER_START_TIME] = t

    # termination
    out = RUNNING
    finite = math.isfinite(u) and math.isfinite(v) and math.isfinite(r) and math.isfinite(s)
    v_exit = speed
    if not finite:  # never passed off as an outcome: the Python side raises
        out = NON_FINITE
    elif s >= q[Q_S_EXIT]:
        out = EXIT
        w = (q[Q_S_EXIT] - a_[A_S]) / max(s - a_[A_S], 1e-9)
        v_exit = a_[A_SPEED] + w * (speed - a_[A_SPEED])
        a_[A_EXIT_SPEED] = v_exit
        a_[A_EXIT_TIME] = a_[A_T] + w * (t - a_[A_T])
    elif abs(beta) > e[E_SPIN_SIDESLIP] or abs(e_psi) > e[E_SPIN_HEADING]:
        out = SPIN
    elif abs(e_y) + e[E_HALF_CAR_WIDTH] > q[Q_HALF_WIDTH]:
        out = OFF_TRACK
    elif u < e[E_STALL_SPEED]:
        out = STALLED
    elif a_[A_CONTROL_STEPS] >= e[E_MAX_STEPS]:  # the time limit: truncation, no failure
        out = TIMEOUT
    failed = SPIN <= out <= STALLED
    if failed:
        a_[A_EXIT_SPEED] = speed
        a_[A_EXIT_TIME] = t

    # reward terms
    tm = lanes.terms[i]
    reward_terms(tm, e[E_W:E_W + NTERM], StepFacts(
        s=s, s_prev=a_[A_S], s_exit=q[Q_S_EXIT], speed=speed, speed_prev=a_[A_SPEED],
        exit_speed=v_exit, grip_speed=q[Q_GRIP_SPEED], yaw_error=yerr, beta=beta,
        sideslip_threshold=e[E_SIDESLIP_THRESHOLD], dt=ctrl_dt,
        clutch_energy=st[S_ECLUTCH] - a_[A_E_CLUTCH], action=a, prev_action=a_[A_PREV_ACTION],
        finite=finite, failed=failed))
    lanes.outcome[i] = out
    total = 0.0
    for k in range(NTERM):
        total += tm[k]
    lanes.rew[i] = total

    a_[A_PREV_ACTION] = a
    a_[A_S] = s
    a_[A_SPEED] = speed
    a_[A_T] = t
    a_[A_E_CLUTCH] = st[S_ECLUTCH]
    observe(i, lanes)


@jit
def step_serial(lanes: LaneArrays, n_sub: int, dt: float) -> None:
    """One control step of every active lane (``n_sub`` physics steps of ``dt`` s), one
    thread."""
    for i in range(lanes.P.shape[0]):
        if lanes.active[i]:
            _lane_step(i, lanes, n_sub, dt)


@jit_parallel
def step_parallel(lanes: LaneArrays, n_sub: int, dt: float) -> None:
    """:func:`step_serial` with the lanes spread over the available cores."""
    for i in prange(lanes.P.shape[0]):
        if lanes.active[i]:
            _lane_step(i, lanes, n_sub, dt)


@jit
def reset_lane_kernel(i: int, lanes: LaneArrays) -> None:
    """After lane ``i``'s car reset: path frame, accumulators, first observation."""
    update_frame(i, lanes)
    d = lanes.D[i]
    d[D_COUNTDOWN] = 0.0  # the driver's first update comes with the first physics step
    st = lanes.S[i]
    a_ = lanes.A[i]
    a_[A_PREV_ACTION] = NO_ACTION  # the first step has no previous command to compare with
    a_[A_S] = d[D_S]
    a_[A_SPEED] = math.sqrt(st[S_U] ** 2 + st[S_V] ** 2)
    a_[A_T] = st[S_T]
    a_[A_MAX_ABS_BETA] = 0.0
    a_[A_YAW_ERROR_SQ_SUM] = 0.0
    a_[A_CONTROL_STEPS] = 0.0
    a_[A_CORNER_START_TIME] = -1.0
    a_[A_E_CLUTCH] = st[S_ECLUTCH]
    a_[A_E_CLUTCH_START] = st[S_ECLUTCH]
    a_[A_EXIT_SPEED] = 0.0
    a_[A_EXIT_TIME] = 0.0
    a_[A_P_SHARE_SUM] = 0.0
    observe(i, lanes)

