"""One physics step of one car: loads, tyres, driveline, differential FSM, chassis.

Implements the thesis' chapter 4 model (``docs/model.md``, sections 3-10):

* loads [4.11-4.15] from the *true* accelerations of G, ax = du/dt - v r and
  ay = dv/dt + u r, taken from the previous step (this breaks the algebraic loop forces ->
  du/dt -> loads; u r alone overstates ay in a slide).  Aero downforce is split by the aero
  balance; drag can act at a height (pitching load transfer).  Loads never go negative: a
  lifted tyre carries zero load and no force, and the four loads then sum to more than
  m g + downforce (the transfer the lifted wheel cannot take is not redistributed).
* contact-point velocities and slips [4.4, 4.5] (small steer angle), tyre forces
  [4.6-4.10] (:mod:`tyre`);
* chassis [4.1-4.3] including the (Fy11 - Fy12) t1 delta / 2 yaw term, which makes the
  force transformation the exact transpose of the velocity one (the power balance closes);
* front wheels [4.16]; rear axle slipping [4.28] or locked [4.34, 4.35];
* the differential FSM [4.31-4.36, Fig. 4.8] with zero-crossing locking.

Integration is explicit Euler for the chassis and linearly implicit Euler for the wheel
spins: the wheel-spin mode is stiff at low speed (its eigenvalue grows like
C R^2 / (J u)), so its update divides by ``J + dt R k`` with k the tyre's secant
stiffness d(Fx)/d(W).  That keeps a 1 ms step stable down to standstill.

Brakes are friction: a brake torque opposes the wheel's rotation, holds a stopped wheel
when it can, and a wheel that would cross zero under braking stops at zero instead.

Differential locking: a slipping axle locks when W21 - W22 crosses zero inside the step,
or when it is within ``eps`` and still closing.  Locking sets both wheels to the mean of
their speeds at the end of the step: the clutch torque does not act on the mean (it is
internal to the axle), so this is exactly the momentum-conserving merge at the crossing.
(The merge dissipates Ja (W21 - W22)^2 / 4, at most about 1e-3 J at ``eps``: not booked.)
The locked guard |Tf| <= ks p [4.35] is checked from the forces at the start of every
locked step, i.e. at once after locking.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .driveline import engine_torque, overall_ratio
from .layout import (
    C_MB11,
    C_MB12,
    C_MB21,
    C_MB22,
    C_MU11,
    C_MU12,
    C_MU21,
    C_MU22,
    C_PCMD,
    C_STEER,
    C_THROTTLE,
    P_A1,
    P_A2,
    P_ACT_ON,
    P_ACT_RATE,
    P_ACT_TAU,
    P_B1,
    P_B2,
    P_BAL,
    P_CF,
    P_CR,
    P_CX,
    P_CZ,
    P_EF,
    P_EPS,
    P_ER,
    P_FZ1_STATIC,
    P_FZ2_STATIC,
    P_H,
    P_HALF_RHO_S,
    P_HD,
    P_HDRAG,
    P_J,
    P_JA,
    P_JC,
    P_JE,
    P_JW,
    P_KC,
    P_KS,
    P_L,
    P_LD,
    P_M,
    P_MODEL_F,
    P_MODEL_R,
    P_PMAX,
    P_Q1F,
    P_Q1R,
    P_Q2F,
    P_Q2R,
    P_Q3F,
    P_Q3R,
    P_Q4F,
    P_Q4R,
    P_R1,
    P_R2,
    P_T1,
    P_T2,
    P_V0,
    S_AX,
    S_AY,
    S_EAERO,
    S_EBRAKE,
    S_ECLUTCH,
    S_EENGINE,
    S_ESHIFT,
    S_ETYRE,
    S_GEARPREV,
    S_NSWITCH,
    S_PACT,
    S_PSI,
    S_R,
    S_T,
    S_TF,
    S_U,
    S_V,
    S_W11,
    S_W12,
    S_W21,
    S_W22,
    S_X,
    S_Y,
    T_AX,
    T_AY,
    T_FX11,
    T_FX12,
    T_FX21,
    T_FX22,
    T_FY11,
    T_FY12,
    T_FY21,
    T_FY22,
    T_FZ11,
    T_FZ12,
    T_FZ21,
    T_FZ22,
    T_GEAR,
    T_MB11,
    T_MB12,
    T_MB21,
    T_MB22,
    T_MODE,
    T_P,
    T_PSI,
    T_R,
    T_STEER,
    T_SX11,
    T_SX12,
    T_SX21,
    T_SX22,
    T_SY11,
    T_SY12,
    T_SY21,
    T_SY22,
    T_T,
    T_TE,
    T_TF,
    T_TFMAX,
    T_THROTTLE,
    T_U,
    T_V,
    T_W11,
    T_W12,
    T_W21,
    T_W22,
    T_WE,
    T_X,
    T_Y,
)
from .modes import DiffMode
from .tyre import theoretical_slips, tyre_forces

LOCKED, SLIP_21, SLIP_22 = int(DiffMode.LOCKED), int(DiffMode.SLIP_21), int(DiffMode.SLIP_22)
W_STOP = 1e-9  # rad/s: a wheel slower than this counts as stopped for the brake's hold logic


@jit
def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


@jit
def _brake_torque(mb: float, w: float, drive: float) -> float:
    """Signed brake torque (N m, positive opposes forward spin) on a wheel spinning at ``w``.

    A stopped wheel is held up to ``mb``: the brake cancels the other torque ``drive``.
    """
    if w > W_STOP:
        return mb
    if w < -W_STOP:
        return -mb
    return _clip(drive, -mb, mb)


@jit
def _stop_at_zero(w_old: float, w_new: float, mb: float, drive: float) -> float:
    """A braked wheel that would reverse its spin within the step stops at zero instead,
    and a stopped one stays stopped while the brake can hold the torque ``drive``."""
    if mb > 0.0 and (w_old * w_new < 0.0 or (w_old == 0.0 and abs(drive) <= mb)):
        return 0.0
    return w_new


@jit
def _record(tel: np.ndarray, i: int, k: int, S: np.ndarray, mode: int, tf: float,
            tf_max: float, fx11: float, fx12: float, fx21: float, fx22: float, fy11: float,
            fy12: float, fy21: float, fy22: float, fz11: float, fz12: float, fz21: float,
            fz22: float, sx11: float, sx12: float, sx21: float, sx22: float, sy11: float,
            sy12: float, sy21: float, sy22: float, p: float, throttle: float, steer: float,
            gear: int, te: float, we: float, mb11: float, mb12: float, mb21: float,
            mb22: float) -> None:
    row = tel[i, k]
    row[T_T] = S[S_T]
    row[T_U] = S[S_U]
    row[T_V] = S[S_V]
    row[T_R] = S[S_R]
    row[T_W11] = S[S_W11]
    row[T_W12] = S[S_W12]
    row[T_W21] = S[S_W21]
    row[T_W22] = S[S_W22]
    row[T_MODE] = mode
    row[T_TF] = tf
    row[T_TFMAX] = tf_max
    row[T_FX11] = fx11
    row[T_FX12] = fx12
    row[T_FX21] = fx21
    row[T_FX22] = fx22
    row[T_FY11] = fy11
    row[T_FY12] = fy12
    row[T_FY21] = fy21
    row[T_FY22] = fy22
    row[T_FZ11] = fz11
    row[T_FZ12] = fz12
    row[T_FZ21] = fz21
    row[T_FZ22] = fz22
    row[T_SX11] = sx11
    row[T_SX12] = sx12
    row[T_SX21] = sx21
    row[T_SX22] = sx22
    row[T_SY11] = sy11
    row[T_SY12] = sy12
    row[T_SY21] = sy21
    row[T_SY22] = sy22
    row[T_P] = p
    row[T_THROTTLE] = throttle
    row[T_STEER] = steer
    row[T_GEAR] = gear
    row[T_X] = S[S_X]
    row[T_Y] = S[S_Y]
    row[T_PSI] = S[S_PSI]
    row[T_AX] = S[S_AX]
    row[T_AY] = S[S_AY]
    row[T_TE] = te
    row[T_WE] = we
    row[T_MB11] = mb11
    row[T_MB12] = mb12
    row[T_MB21] = mb21
    row[T_MB22] = mb22


@jit
def contact_velocities(P: np.ndarray, u: float, v: float, r: float,
                       steer: float) -> tuple[float, float, float, float, float, float, float]:
    """Contact-point velocities in the wheel frames [4.4, 4.5] (small steer angle), m/s:
    ``(vx11, vy11, vx12, vy12, vx21, vx22, vy2)`` (both rear wheels share vy2)."""
    a1, a2, t1, t2 = P[P_A1], P[P_A2], P[P_T1], P[P_T2]
    vf = v + r * a1
    ul1, ur1 = u - r * t1 / 2.0, u + r * t1 / 2.0
    return (ul1 + vf * steer, -ul1 * steer + vf, ur1 + vf * steer, -ur1 * steer + vf,
            u - r * t2 / 2.0, u + r * t2 / 2.0, v - r * a2)


@jit
def combined_slips(P: np.ndarray, S: np.ndarray, steer: float, out: np.ndarray) -> None:
    """Write the combined slip magnitudes |s| of wheels 11, 12, 21, 22 of one car into
    ``out`` (4,), the same slips the tyre forces use [4.4, 4.5]."""
    vx11, vy11, vx12, vy12, vx21, vx22, vy2 = contact_velocities(
        P, S[S_U], S[S_V], S[S_R], steer)
    r1, r2, v0 = P[P_R1], P[P_R2], P[P_V0]
    for j, (vx, vy, w, radius) in enumerate(((vx11, vy11, S[S_W11], r1),
                                             (vx12, vy12, S[S_W12], r1),
                                             (vx21, vy2, S[S_W21], r2),
                                             (vx22, vy2, S[S_W22], r2))):
        sx, sy = theoretical_slips(vx, vy, w, radius, v0)
        out[j] = math.sqrt(sx * sx + sy * sy)


@jit
def substep(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode_arr: np.ndarray,
            gear_arr: np.ndarray, i: int, dt: float, tel: np.ndarray, k: int,
            record: bool) -> None:
    """Advance car ``i`` (rows ``P``, ``S``, ``C`` of the batch) by ``dt`` seconds."""
    u, v, r = S[S_U], S[S_V], S[S_R]
    w11, w12, w21, w22 = S[S_W11], S[S_W12], S[S_W21], S[S_W22]
    steer = C[C_STEER]
    throttle = _clip(C[C_THROTTLE], 0.0, 1.0)
    mb11, mb12 = max(C[C_MB11], 0.0), max(C[C_MB12], 0.0)
    mb21, mb22 = max(C[C_MB21], 0.0), max(C[C_MB22], 0.0)

    # hydraulic actuator: first-order lag with a rate limit (or p applied directly).  The
    # lag is integrated exactly over the step with the command held (p moves the share
    # 1 - exp(-dt / tau) of the way to p_cmd), so any dt gives a p between the old p and
    # p_cmd, inside [0, p_max]; the rate limit only shortens that move.
    p_cmd = _clip(C[C_PCMD], 0.0, P[P_PMAX])
    if P[P_ACT_ON] > 0.5:
        lim = P[P_ACT_RATE] * dt
        share = -math.expm1(-dt / P[P_ACT_TAU])
        p = _clip(S[S_PACT] + _clip((p_cmd - S[S_PACT]) * share, -lim, lim), 0.0, P[P_PMAX])
    else:
        p = p_cmd
    S[S_PACT] = p

    # gearbox: a shift keeps the wheel speeds; the flywheel energy change is booked
    gear = gear_arr[i]
    tau = overall_ratio(P, gear)
    je = P[P_JE]
    wc = 0.5 * (w21 + w22)
    gear_prev = int(S[S_GEARPREV])
    if gear_prev != gear:
        if gear_prev > 0:
            tau_old = overall_ratio(P, gear_prev)
            S[S_ESHIFT] += 0.5 * je * wc * wc * (1.0 / tau_old**2 - 1.0 / tau**2)
        S[S_GEARPREV] = gear
    jt = P[P_JC] + je / (tau * tau)
    we = wc / tau
    te = engine_torque(P, we, throttle)

    # vertical loads [4.11-4.15] with the true accelerations of G
    m, l, h = P[P_M], P[P_L], P[P_H]
    a1, a2, t1, t2 = P[P_A1], P[P_A2], P[P_T1], P[P_T2]
    qa = P[P_HALF_RHO_S]
    fa = qa * P[P_CX] * u * abs(u)
    down = qa * P[P_CZ] * u * u
    pitch = (m * h * S[S_AX] + fa * P[P_HDRAG]) / (2.0 * l)
    fz_f = P[P_FZ1_STATIC] - pitch + 0.5 * P[P_BAL] * down
    fz_r = P[P_FZ2_STATIC] + pitch + 0.5 * (1.0 - P[P_BAL]) * down
    dfz1 = m * P[P_B1] * S[S_AY]
    dfz2 = m * P[P_B2] * S[S_AY]
    fz11, fz12 = max(fz_f - dfz1, 0.0), max(fz_f + dfz1, 0.0)
    fz21, fz22 = max(fz_r - dfz2, 0.0), max(fz_r + dfz2, 0.0)

    vx11, vy11, vx12, vy12, vx21, vx22, vy2 = contact_velocities(P, u, v, r, steer)

    r1, r2, v0 = P[P_R1], P[P_R2], P[P_V0]
    qf1, qf2, qf3, qf4, cf, ef = P[P_Q1F], P[P_Q2F], P[P_Q3F], P[P_Q4F], P[P_CF], P[P_EF]
    qr1, qr2, qr3, qr4, cr, er = P[P_Q1R], P[P_Q2R], P[P_Q3R], P[P_Q4R], P[P_CR], P[P_ER]
    mf, mr = int(P[P_MODEL_F]), int(P[P_MODEL_R])
    fx11, fy11, sx11, sy11, k11 = tyre_forces(vx11, vy11, w11, r1, fz11, C[C_MU11],
                                              qf1, qf2, qf3, qf4, cf, ef, v0, mf)
    fx12, fy12, sx12, sy12, k12 = tyre_forces(vx12, vy12, w12, r1, fz12, C[C_MU12],
                                              qf1, qf2, qf3, qf4, cf, ef, v0, mf)
    fx21, fy21, sx21, sy21, k21 = tyre_forces(vx21, vy2, w21, r2, fz21, C[C_MU21],
                                              qr1, qr2, qr3, qr4, cr, er, v0, mr)
    fx22, fy22, sx22, sy22, k22 = tyre_forces(vx22, vy2, w22, r2, fz22, C[C_MU22],
                                              qr1, qr2, qr3, qr4, cr, er, v0, mr)

    # front wheels [4.16], linearly implicit in the spin
    jw = P[P_JW]
    b11 = _brake_torque(mb11, w11, -fx11 * r1)
    b12 = _brake_torque(mb12, w12, -fx12 * r1)
    w11n = _stop_at_zero(w11, w11 + dt * (-fx11 * r1 - b11) / (jw + dt * r1 * k11), mb11,
                         -fx11 * r1)
    w12n = _stop_at_zero(w12, w12 + dt * (-fx12 * r1 - b12) / (jw + dt * r1 * k12), mb12,
                         -fx12 * r1)

    # rear axle and differential FSM [4.28-4.36, Fig. 4.8]
    ja, ld, hd = P[P_JA], P[P_LD], P[P_HD]
    mode = mode_arr[i]
    drive = b_axle = b21 = b22 = tf = 0.0
    if mode == LOCKED:
        drive = te / tau - (fx21 + fx22) * r2
        b_axle = _brake_torque(mb21 + mb22, w21, drive)
        share = mb21 / (mb21 + mb22) if mb21 + mb22 > 0.0 else 0.5
        b21, b22 = b_axle * share, b_axle * (1.0 - share)
        tf = (fx22 - fx21 + (b22 - b21) / r2) * r2 * hd / ld
        if abs(tf) > P[P_KS] * p:
            mode = SLIP_21 if tf > 0.0 else SLIP_22
            S[S_NSWITCH] += 1.0
    step_mode = mode  # the mode that governs this step (telemetry records it)
    if mode == LOCKED:
        tf_max = P[P_KS] * p
        jl = 2.0 * ja + jt
        wl = w21 + dt * (drive - b_axle) / (jl + dt * r2 * (k21 + k22))
        w21n = _stop_at_zero(w21, wl, mb21 + mb22, drive)
        w22n = w21n
    else:
        tf_max = P[P_KC] * p
        sgn = 1.0 if mode == SLIP_21 else -1.0
        tf = sgn * tf_max
        # torques on each half-axle but for its brake (inertial coupling left out)
        drive21 = te / (2.0 * tau) - tf * ld / (2.0 * hd) - fx21 * r2
        drive22 = te / (2.0 * tau) + tf * ld / (2.0 * hd) - fx22 * r2
        b21 = _brake_torque(mb21, w21, drive21)
        b22 = _brake_torque(mb22, w22, drive22)
        den = 2.0 * ja * jt + 4.0 * ja * ja
        ad = 1.0 / (tau * (jt + 2.0 * ja))
        bd = ld / (2.0 * hd * ja)
        cd = r2 * (jt + 4.0 * ja) / den
        dd = r2 * jt / den
        acc21 = te * ad - tf * bd - fx21 * cd + fx22 * dd - b21 * cd / r2 + b22 * dd / r2
        acc22 = te * ad + tf * bd + fx21 * dd - fx22 * cd + b21 * dd / r2 - b22 * cd / r2
        # (I + dt M^-1 K) dW = dt acc, M^-1 = [[cd, -dd], [-dd, cd]] / r2, K = r2 diag(k)
        m11 = 1.0 + dt * cd * k21
        m12 = -dt * dd * k22
        m21 = -dt * dd * k21
        m22 = 1.0 + dt * cd * k22
        det = m11 * m22 - m12 * m21
        dw21 = dt * (m22 * acc21 - m12 * acc22) / det
        dw22 = dt * (m11 * acc22 - m21 * acc21) / det
        w21n = _stop_at_zero(w21, w21 + dw21, mb21, drive21)
        w22n = _stop_at_zero(w22, w22 + dw22, mb22, drive22)
        d_old = w21 - w22
        d_new = w21n - w22n
        if d_new * sgn <= 0.0 or (abs(d_new) < P[P_EPS] and (d_new - d_old) * sgn < 0.0):
            w21n = w22n = 0.5 * (w21n + w22n)
            mode = LOCKED
            S[S_NSWITCH] += 1.0
    mode_arr[i] = mode
    S[S_TF] = tf

    # chassis [4.1-4.3]
    fx1, fy1 = fx11 + fx12, fy11 + fy12
    fx_body = fx1 - fy1 * steer + fx21 + fx22 - fa
    fy_body = fx1 * steer + fy1 + fy21 + fy22
    mz = ((fx1 * steer + fy1) * a1 - (fy21 + fy22) * a2 + (fx12 - fx11) * t1 / 2.0
          + (fx22 - fx21) * t2 / 2.0 + (fy11 - fy12) * t1 * steer / 2.0)
    ax = fx_body / m
    ay = fy_body / m
    du = ax + v * r
    dv = ay - u * r
    dr = mz / P[P_J]

    if record:
        _record(tel, i, k, S, step_mode, tf, tf_max, fx11, fx12, fx21, fx22, fy11, fy12, fy21,
                fy22, fz11, fz12, fz21, fz22, sx11, sx12, sx21, sx22, sy11, sy12, sy21, sy22,
                p, throttle, steer, gear, te, we, b11, b12, b21, b22)

    # energy bookkeeping (powers at the start of the step)
    S[S_EENGINE] += dt * te * we
    S[S_ETYRE] -= dt * (fx11 * (vx11 - w11 * r1) + fy11 * vy11 + fx12 * (vx12 - w12 * r1)
                        + fy12 * vy12 + fx21 * (vx21 - w21 * r2) + fy21 * vy2
                        + fx22 * (vx22 - w22 * r2) + fy22 * vy2)
    S[S_ECLUTCH] += dt * abs(tf) * ld / (2.0 * hd) * abs(w21 - w22)
    S[S_EBRAKE] += dt * (b11 * w11 + b12 * w12 + b21 * w21 + b22 * w22)
    S[S_EAERO] += dt * fa * u

    # state update
    cpsi, spsi = math.cos(S[S_PSI]), math.sin(S[S_PSI])
    S[S_X] += dt * (u * cpsi - v * spsi)
    S[S_Y] += dt * (u * spsi + v * cpsi)
    S[S_PSI] += dt * r
    S[S_U] = u + dt * du
    S[S_V] = v + dt * dv
    S[S_R] = r + dt * dr
    S[S_W11], S[S_W12], S[S_W21], S[S_W22] = w11n, w12n, w21n, w22n
    S[S_AX], S[S_AY] = ax, ay
    S[S_T] += dt
