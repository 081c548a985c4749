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
  ``outcome`` (N,) int64.
"""

from __future__ import annotations

import math

import numpy as np

from ..scenario.driver import (
    D_CNT,
    D_EPSI,
    D_EY,
    D_IDX,
    D_KAP,
    D_PEDAL,
    D_S,
    Q_HALFW,
    Q_S0,
    Q_SEXIT,
    Q_VGRIP,
    driver_update,
)
from ..scenario.track import TR_KAP, path_frame, sample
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

# --- observation ----------------------------------------------------------------------------
OBS_NAMES: tuple[str, ...] = (
    "wheel_speed_11", "wheel_speed_12", "wheel_speed_21", "wheel_speed_22",
    "yaw_rate", "accel_x", "accel_y", "steer", "throttle", "brake", "gear", "engine_speed",
    "p", "rear_speed_difference", "diff_mode", "sideslip_estimate",
    "lateral_offset", "heading_error",
    "curvature_0m", "curvature_20m", "curvature_40m", "curvature_60m", "distance_to_exit",
)
NOBS = len(OBS_NAMES)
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

# --- reward terms -----------------------------------------------------------------------
TERM_NAMES: tuple[str, ...] = ("progress", "exit_speed", "yaw_rate", "sideslip",
                               "clutch_slip", "action_rate", "failure")
NTERM = len(TERM_NAMES)
NO_ACTION = 2.0  # marks 'no previous action' in A_PREV_ACT
CLUTCH_ENERGY_SCALE = 1.0e5  # J of clutch slip energy per unit of the clutch_slip term

# --- outcomes ---------------------------------------------------------------------------
OUTCOMES: tuple[str, ...] = ("running", "exit", "spin", "off_track", "stalled", "timeout",
                             "non_finite")
RUNNING, EXIT, SPIN, OFF_TRACK, STALLED, TIMEOUT, NON_FINITE = range(7)

# --- env parameter row E ------------------------------------------------------------------
(E_WPROG, E_WEXIT, E_WYAW, E_WBETA, E_WCLUTCH, E_WRATE, E_WFAIL, E_BETA_TH, E_BETA_SPIN,
 E_EPSI_SPIN, E_USTALL, E_HALFCAR, E_CTRL_DT, E_NDRV) = range(14)
NE = 14

# --- episode accumulators A ---------------------------------------------------------------
(A_PREV_ACT, A_S, A_SPEED, A_T, A_MAXBETA, A_YAWSQ, A_NYAW, A_TC0, A_ECL, A_EXIT_SPEED,
 A_EXIT_TIME) = range(11)
NA = 11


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
        beta / BETA_SCALE, D[i, D_EY] / Q[i, Q_HALFW], D[i, D_EPSI] / EPSI_SCALE,
    )
    for k in range(len(vals)):
        o[k] = _clip(vals[k] + noise[i, k], -OBS_BOUND, OBS_BOUND)
    base = len(vals)
    for k in range(len(PREVIEW)):
        kap = sample(table, n, s + PREVIEW[k], TR_KAP) * KAP_SCALE
        o[base + k] = _clip(kap + noise[i, base + k], -OBS_BOUND, OBS_BOUND)
    k = base + len(PREVIEW)
    o[k] = _clip((Q[i, Q_SEXIT] - s) / DIST_SCALE + noise[i, k], -OBS_BOUND, OBS_BOUND)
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
    j, s, e_y, e_psi = path_frame(TR[i], NPTS[i], s_[S_X], s_[S_Y], s_[S_PSI], int(D[i, D_IDX]))
    D[i, D_IDX] = j
    D[i, D_S], D[i, D_EY], D[i, D_EPSI] = s, e_y, e_psi
    D[i, D_KAP] = sample(TR[i], NPTS[i], s, TR_KAP)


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
    n_drv = int(E[i, E_NDRV])
    for _k in range(n_sub):
        if D[i, D_CNT] <= 0.0:
            driver_update(P[i], S[i], C[i], gear, i, table, n, Q[i], D[i])
            D[i, D_CNT] = n_drv
        D[i, D_CNT] -= 1.0
        substep(P[i], S[i], C[i], mode, gear, i, dt, tel, 0, False)
    update_frame(i, S, TR, NPTS, D)

    st = S[i]
    u, v, r = st[S_U], st[S_V], st[S_R]
    s, e_y, e_psi, kap = D[i, D_S], D[i, D_EY], D[i, D_EPSI], D[i, D_KAP]
    speed = math.sqrt(u * u + v * v)
    beta = math.atan2(v, max(abs(u), 1.0))
    t = st[S_T]
    ctrl_dt = e[E_CTRL_DT]

    # episode statistics
    a_[A_MAXBETA] = max(a_[A_MAXBETA], abs(beta))
    yerr = r - u * kap
    a_[A_YAWSQ] += yerr * yerr
    a_[A_NYAW] += 1.0
    if a_[A_TC0] < 0.0 and s >= Q[i, Q_S0]:
        a_[A_TC0] = t

    # reward terms
    tm = terms[i]
    tm[0] = e[E_WPROG] * (min(s, Q[i, Q_SEXIT]) - a_[A_S]) / Q[i, Q_SEXIT]
    tm[1] = 0.0
    tm[2] = -e[E_WYAW] * yerr * yerr * ctrl_dt
    tm[3] = -e[E_WBETA] * max(abs(beta) - e[E_BETA_TH], 0.0) * ctrl_dt
    tm[4] = -e[E_WCLUTCH] * (st[S_ECLUTCH] - a_[A_ECL]) / CLUTCH_ENERGY_SCALE
    tm[5] = -e[E_WRATE] * (a - a_[A_PREV_ACT]) ** 2 if a_[A_PREV_ACT] <= 1.0 else 0.0
    tm[6] = 0.0

    # termination
    out = RUNNING
    finite = math.isfinite(u) and math.isfinite(v) and math.isfinite(r) and math.isfinite(s)
    if not finite:  # never passed off as an outcome: the Python side raises
        out = NON_FINITE
        for k in range(NTERM):
            tm[k] = 0.0
    elif s >= Q[i, Q_SEXIT]:
        out = EXIT
        w = (Q[i, Q_SEXIT] - a_[A_S]) / max(s - a_[A_S], 1e-9)
        v_exit = a_[A_SPEED] + w * (speed - a_[A_SPEED])
        a_[A_EXIT_SPEED] = v_exit
        a_[A_EXIT_TIME] = a_[A_T] + w * (t - a_[A_T])
        tm[1] = e[E_WEXIT] * v_exit / Q[i, Q_VGRIP]
    elif abs(beta) > e[E_BETA_SPIN] or abs(e_psi) > e[E_EPSI_SPIN]:
        out = SPIN
    elif abs(e_y) + e[E_HALFCAR] > Q[i, Q_HALFW]:
        out = OFF_TRACK
    elif u < e[E_USTALL]:
        out = STALLED
    if SPIN <= out <= STALLED:
        tm[6] = -e[E_WFAIL]
        a_[A_EXIT_SPEED] = speed if finite else 0.0
        a_[A_EXIT_TIME] = t
    outcome[i] = out
    total = 0.0
    for k in range(NTERM):
        total += tm[k]
    rew[i] = total

    a_[A_PREV_ACT] = a
    a_[A_S] = s
    a_[A_SPEED] = speed
    a_[A_T] = t
    a_[A_ECL] = st[S_ECLUTCH]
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
    D[i, D_CNT] = 0.0  # the driver's first update comes with the first physics step
    st = S[i]
    a_ = A[i]
    a_[A_PREV_ACT] = NO_ACTION  # the first step has no previous command to compare with
    a_[A_S] = D[i, D_S]
    a_[A_SPEED] = math.sqrt(st[S_U] ** 2 + st[S_V] ** 2)
    a_[A_T] = st[S_T]
    a_[A_MAXBETA] = 0.0
    a_[A_YAWSQ] = 0.0
    a_[A_NYAW] = 0.0
    a_[A_TC0] = -1.0
    a_[A_ECL] = st[S_ECLUTCH]
    a_[A_EXIT_SPEED] = 0.0
    a_[A_EXIT_TIME] = 0.0
    observe(i, P, S, C, mode, gear, TR, NPTS, Q, D, noise, obs)

