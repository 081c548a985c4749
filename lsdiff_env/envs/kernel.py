"""Compiled step of the cornering environment: driver, physics, path frame, observation,
reward and termination of N lanes in one call.

The single environment is the N = 1 case of the same kernel, so single and vector
environments can never disagree.  Array layouts (all float64 unless stated):

* the vehicle core's ``P``, ``S``, ``C``, ``mode``, ``gear`` (:mod:`lsdiff_env.vehicle.layout`);
* ``TR`` (N, M, NTR) centreline tables and ``NPTS`` (N,) int64 their lengths
  (:mod:`lsdiff_env.scenario.track`);
* ``Q`` (N, NQ) scenario rows and ``D`` (N, ND) driver states
  (:mod:`lsdiff_env.scenario.driver`);
* ``E`` (N, NE) reward weights and limits, ``A`` (N, NA) episode accumulators (below);
* ``act`` (N,) actions in [-1, 1], ``active`` (N,) uint8 lanes to step, ``noise``
  (N, NOBS) sensor noise, ``obs`` (N, NOBS) float32, ``rew`` (N,), ``terms`` (N, NTERM),
  ``outcome`` (N,) int64; the reward terms' names, weights and indices come from
  :mod:`.reward`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
from .reward import (
    CLUTCH_ENERGY_SCALE,
    NTERM,
    TERM_ACTION_RATE,
    TERM_CLUTCH_SLIP,
    TERM_FAILURE,
    TERM_NAMES,
    TERM_PROGRESS,
    TERM_SIDESLIP,
    TERM_SPEED,
    TERM_YAW_RATE,
)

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
E_NAMES = tuple(f"w_{name}" for name in TERM_NAMES) + (
    "sideslip_threshold", "spin_sideslip", "spin_heading", "stall_speed", "half_car_width",
    "control_dt", "driver_steps", "max_steps")
(E_W_PROGRESS, E_W_SPEED, E_W_YAW_RATE, E_W_SIDESLIP, E_W_CLUTCH_SLIP, E_W_ACTION_RATE,
 E_W_FAILURE, E_SIDESLIP_THRESHOLD, E_SPIN_SIDESLIP, E_SPIN_HEADING, E_STALL_SPEED,
 E_HALF_CAR_WIDTH, E_CONTROL_DT, E_DRIVER_STEPS, E_MAX_STEPS) = range(len(E_NAMES))
NE = len(E_NAMES)
#: E column of each reward term's weight, by term name
WEIGHT_COLUMNS: dict[str, int] = {name: E_NAMES.index(f"w_{name}") for name in TERM_NAMES}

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


@jit
def observe(i: int, P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
            gear: np.ndarray, TR: np.ndarray, NPTS: np.ndarray, Q: np.ndarray, D: np.ndarray,
            noise: np.ndarray, obs: np.ndarray) -> None:
    """Write lane ``i``'s observation (names in :data:`OBS_NAMES`) from its current state.

    The path frame is taken from the driver-state row (updated by :func:`update_frame`).
    """
    p, s_, c = P[i], S[i], C[i]
    o = obs[i]
    r1, r2 = p[P_R1], p[P_R2]
    g = gear[i]
    tau = overall_ratio(p, g)
    u = s_[S_U]
    beta = math.atan2(s_[S_V], max(abs(u), 1.0))
    table, n = TR[i], NPTS[i]
    s = D[i, D_S]
    vals = (
        s_[S_W11] * r1 / V_SCALE, s_[S_W12] * r1 / V_SCALE,
        s_[S_W21] * r2 / V_SCALE, s_[S_W22] * r2 / V_SCALE,
        s_[S_R] / R_SCALE, s_[S_AX] / p[P_G], s_[S_AY] / p[P_G],
        c[C_STEER] / STEER_SCALE, c[C_THROTTLE], D[i, D_PEDAL], g / p[P_NGEAR],
        0.5 * (s_[S_W21] + s_[S_W22]) / tau / p[P_REVLIM], s_[S_PACT] / p[P_PMAX],
        (s_[S_W22] - s_[S_W21]) * r2 / DW_SCALE,
        1.0 if mode[i] == SLIP_21 else (-1.0 if mode[i] == SLIP_22 else 0.0),
        beta / BETA_SCALE, D[i, D_EY] / Q[i, Q_HALF_WIDTH], D[i, D_EPSI] / EPSI_SCALE,
    )
    for k in range(len(vals)):
        o[k] = _clip(vals[k] + noise[i, k], -OBS_BOUND, OBS_BOUND)
    base = len(vals)
    for k in range(len(PREVIEW)):
        kap = sample(table, n, s + PREVIEW[k], TR_KAPPA) * KAP_SCALE
        o[base + k] = _clip(kap + noise[i, base + k], -OBS_BOUND, OBS_BOUND)
    k = base + len(PREVIEW)
    o[k] = _clip((Q[i, Q_S_EXIT] - s) / DIST_SCALE + noise[i, k], -OBS_BOUND, OBS_BOUND)
    if not math.isfinite(u):
        for k in range(NOBS):
            o[k] = 0.0


@jit
def update_frame(i: int, S: np.ndarray, TR: np.ndarray, NPTS: np.ndarray,
                 D: np.ndarray) -> None:
    """Project lane ``i``'s car on its centreline; store row, s, e_y, e_psi and curvature."""
    s_ = S[i]
    if not (math.isfinite(s_[S_X]) and math.isfinite(s_[S_Y])):
        return
    j, s, e_y, e_psi = path_frame(TR[i], NPTS[i], s_[S_X], s_[S_Y], s_[S_PSI],
                                  int(D[i, D_TRACK_INDEX]))
    D[i, D_TRACK_INDEX] = j
    D[i, D_S], D[i, D_EY], D[i, D_EPSI] = s, e_y, e_psi
    D[i, D_KAPPA] = sample(TR[i], NPTS[i], s, TR_KAPPA)


@jit
def _lane_step(i: int, P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
               gear: np.ndarray, TR: np.ndarray, NPTS: np.ndarray, Q: np.ndarray,
               D: np.ndarray, E: np.ndarray, A: np.ndarray, act: np.ndarray,
               noise: np.ndarray, obs: np.ndarray, rew: np.ndarray, terms: np.ndarray,
               outcome: np.ndarray, n_sub: int, dt: float, tel: np.ndarray) -> None:
    e, a_ = E[i], A[i]
    a = _clip(act[i], -1.0, 1.0)
    C[i, C_PCMD] = 0.5 * (a + 1.0) * P[i, P_PMAX]
    table, n = TR[i], NPTS[i]
    n_drv = int(E[i, E_DRIVER_STEPS])
    for _k in range(n_sub):
        if D[i, D_COUNTDOWN] <= 0.0:
            driver_update(P[i], S[i], C[i], gear, i, table, n, Q[i], D[i])
            D[i, D_COUNTDOWN] = n_drv
        D[i, D_COUNTDOWN] -= 1.0
        substep(P[i], S[i], C[i], mode, gear, i, dt, tel, 0, False)
    update_frame(i, S, TR, NPTS, D)

    st = S[i]
    u, v, r = st[S_U], st[S_V], st[S_R]
    s, e_y, e_psi, kap = D[i, D_S], D[i, D_EY], D[i, D_EPSI], D[i, D_KAPPA]
    speed = math.sqrt(u * u + v * v)
    beta = math.atan2(v, max(abs(u), 1.0))
    t = st[S_T]
    ctrl_dt = e[E_CONTROL_DT]

    # episode statistics
    a_[A_MAX_ABS_BETA] = max(a_[A_MAX_ABS_BETA], abs(beta))
    yerr = r - u * kap
    a_[A_YAW_ERROR_SQ_SUM] += yerr * yerr
    a_[A_CONTROL_STEPS] += 1.0
    a_[A_P_SHARE_SUM] += st[S_PACT] / P[i, P_PMAX]
    if a_[A_CORNER_START_TIME] < 0.0 and s >= Q[i, Q_S0]:
        a_[A_CORNER_START_TIME] = t

    # reward terms
    tm = terms[i]
    tm[TERM_PROGRESS] = (e[E_W_PROGRESS] * (min(s, Q[i, Q_S_EXIT]) - a_[A_S])
                         / Q[i, Q_S_EXIT])
    speed_scale = e[E_W_SPEED] / Q[i, Q_GRIP_SPEED]
    tm[TERM_SPEED] = speed_scale * (speed - a_[A_SPEED])
    tm[TERM_YAW_RATE] = -e[E_W_YAW_RATE] * yerr * yerr * ctrl_dt
    tm[TERM_SIDESLIP] = (-e[E_W_SIDESLIP] * max(abs(beta) - e[E_SIDESLIP_THRESHOLD], 0.0)
                         * ctrl_dt)
    tm[TERM_CLUTCH_SLIP] = (-e[E_W_CLUTCH_SLIP] * (st[S_ECLUTCH] - a_[A_E_CLUTCH])
                            / CLUTCH_ENERGY_SCALE)
    tm[TERM_ACTION_RATE] = (-e[E_W_ACTION_RATE] * (a - a_[A_PREV_ACTION]) ** 2
                            if a_[A_PREV_ACTION] <= 1.0 else 0.0)
    tm[TERM_FAILURE] = 0.0

    # termination
    out = RUNNING
    finite = math.isfinite(u) and math.isfinite(v) and math.isfinite(r) and math.isfinite(s)
    if not finite:  # never passed off as an outcome: the Python side raises
        out = NON_FINITE
        for k in range(NTERM):
            tm[k] = 0.0
    elif s >= Q[i, Q_S_EXIT]:
        out = EXIT
        w = (Q[i, Q_S_EXIT] - a_[A_S]) / max(s - a_[A_S], 1e-9)
        v_exit = a_[A_SPEED] + w * (speed - a_[A_SPEED])
        a_[A_EXIT_SPEED] = v_exit
        a_[A_EXIT_TIME] = a_[A_T] + w * (t - a_[A_T])
        tm[TERM_SPEED] = speed_scale * (v_exit - a_[A_SPEED])
    elif abs(beta) > e[E_SPIN_SIDESLIP] or abs(e_psi) > e[E_SPIN_HEADING]:
        out = SPIN
    elif abs(e_y) + e[E_HALF_CAR_WIDTH] > Q[i, Q_HALF_WIDTH]:
        out = OFF_TRACK
    elif u < e[E_STALL_SPEED]:
        out = STALLED
    elif a_[A_CONTROL_STEPS] >= e[E_MAX_STEPS]:  # the time limit: truncation, no failure
        out = TIMEOUT
    if SPIN <= out <= STALLED:
        tm[TERM_FAILURE] = -e[E_W_FAILURE]
        tm[TERM_SPEED] = -speed_scale * a_[A_SPEED]  # a failure earns no speed (score 0)
        a_[A_EXIT_SPEED] = speed if finite else 0.0
        a_[A_EXIT_TIME] = t
    outcome[i] = out
    total = 0.0
    for k in range(NTERM):
        total += tm[k]
    rew[i] = total

    a_[A_PREV_ACTION] = a
    a_[A_S] = s
    a_[A_SPEED] = speed
    a_[A_T] = t
    a_[A_E_CLUTCH] = st[S_ECLUTCH]
    observe(i, P, S, C, mode, gear, TR, NPTS, Q, D, noise, obs)


@jit
def step_serial(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
                gear: np.ndarray, TR: np.ndarray, NPTS: np.ndarray, Q: np.ndarray,
                D: np.ndarray, E: np.ndarray, A: np.ndarray, act: np.ndarray,
                active: np.ndarray, noise: np.ndarray, obs: np.ndarray, rew: np.ndarray,
                terms: np.ndarray, outcome: np.ndarray, n_sub: int, dt: float,
                tel: np.ndarray) -> None:
    """One control step of every active lane, one thread."""
    for i in range(P.shape[0]):
        if active[i]:
            _lane_step(i, P, S, C, mode, gear, TR, NPTS, Q, D, E, A, act, noise, obs, rew,
                       terms, outcome, n_sub, dt, tel)


@jit_parallel
def step_parallel(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
                  gear: np.ndarray, TR: np.ndarray, NPTS: np.ndarray, Q: np.ndarray,
                  D: np.ndarray, E: np.ndarray, A: np.ndarray, act: np.ndarray,
                  active: np.ndarray, noise: np.ndarray, obs: np.ndarray, rew: np.ndarray,
                  terms: np.ndarray, outcome: np.ndarray, n_sub: int, dt: float,
                  tel: np.ndarray) -> None:
    """:func:`step_serial` with the lanes spread over the available cores."""
    for i in prange(P.shape[0]):
        if active[i]:
            _lane_step(i, P, S, C, mode, gear, TR, NPTS, Q, D, E, A, act, noise, obs, rew,
                       terms, outcome, n_sub, dt, tel)


@jit
def reset_lane_kernel(i: int, P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
                      gear: np.ndarray, TR: np.ndarray, NPTS: np.ndarray, Q: np.ndarray,
                      D: np.ndarray, A: np.ndarray, noise: np.ndarray,
                      obs: np.ndarray) -> None:
    """After a car reset: path frame, accumulators, first observation."""
    update_frame(i, S, TR, NPTS, D)
    D[i, D_COUNTDOWN] = 0.0  # the driver's first update comes with the first physics step
    st = S[i]
    a_ = A[i]
    a_[A_PREV_ACTION] = NO_ACTION  # the first step has no previous command to compare with
    a_[A_S] = D[i, D_S]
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
    observe(i, P, S, C, mode, gear, TR, NPTS, Q, D, noise, obs)

