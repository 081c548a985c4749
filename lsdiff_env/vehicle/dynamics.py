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
from .layout import INPUT, PARAM, STATE, TEL, TEL_FROM_STATE, wheel_block
from .modes import DiffMode
from .tyre import theoretical_slips, tyre_forces

LOCKED, SLIP_21, SLIP_22 = int(DiffMode.LOCKED), int(DiffMode.SLIP_21), int(DiffMode.SLIP_22)
#: four values, one per wheel in WHEELS order
Wheels = tuple[float, float, float, float]
#: the telemetry column of wheel 11 of each per-wheel quantity (the other three follow it)
_TEL_FX, _TEL_FY, _TEL_FZ, _TEL_SX, _TEL_SY, _TEL_MB = (
    wheel_block(TEL, quantity) for quantity in ("fx", "fy", "fz", "sx", "sy", "mb"))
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
            tf_max: float, fx: Wheels, fy: Wheels, fz: Wheels, sx: Wheels, sy: Wheels,
            mb: Wheels, p: float, throttle: float, steer: float, gear: int, te: float,
            we: float) -> None:
    """Write car ``i``'s telemetry row ``k``: the state's entries by name, the per-wheel
    quantities (each in :data:`WHEELS` order) and the step's other values."""
    row = tel[i, k]
    for col, state_col in TEL_FROM_STATE:
        row[col] = S[state_col]
    for j in range(4):
        row[_TEL_FX + j] = fx[j]
        row[_TEL_FY + j] = fy[j]
        row[_TEL_FZ + j] = fz[j]
        row[_TEL_SX + j] = sx[j]
        row[_TEL_SY + j] = sy[j]
        row[_TEL_MB + j] = mb[j]
    row[TEL.mode] = mode
    row[TEL.Tf] = tf
    row[TEL.Tf_max] = tf_max
    row[TEL.p] = p
    row[TEL.throttle] = throttle
    row[TEL.steer] = steer
    row[TEL.gear] = gear
    row[TEL.Te] = te
    row[TEL.We] = we


@jit
def contact_velocities(P: np.ndarray, u: float, v: float, r: float,
                       steer: float) -> tuple[float, float, float, float, float, float, float]:
    """Contact-point velocities in the wheel frames [4.4, 4.5] (small steer angle), m/s:
    ``(vx11, vy11, vx12, vy12, vx21, vx22, vy2)`` (both rear wheels share vy2)."""
    a1, a2, t1, t2 = P[PARAM.a1], P[PARAM.a2], P[PARAM.t1], P[PARAM.t2]
    vf = v + r * a1
    ul1, ur1 = u - r * t1 / 2.0, u + r * t1 / 2.0
    return (ul1 + vf * steer, -ul1 * steer + vf, ur1 + vf * steer, -ur1 * steer + vf,
            u - r * t2 / 2.0, u + r * t2 / 2.0, v - r * a2)


@jit
def combined_slips(P: np.ndarray, S: np.ndarray, steer: float, out: np.ndarray) -> None:
    """Write the combined slip magnitudes |s| of wheels 11, 12, 21, 22 of one car into
    ``out`` (4,), the same slips the tyre forces use [4.4, 4.5]."""
    vx11, vy11, vx12, vy12, vx21, vx22, vy2 = contact_velocities(
        P, S[STATE.u], S[STATE.v], S[STATE.r], steer)
    r1, r2, v0 = P[PARAM.r1], P[PARAM.r2], P[PARAM.v0]
    for j, (vx, vy, w, radius) in enumerate(((vx11, vy11, S[STATE.w11], r1),
                                             (vx12, vy12, S[STATE.w12], r1),
                                             (vx21, vy2, S[STATE.w21], r2),
                                             (vx22, vy2, S[STATE.w22], r2))):
        sx, sy = theoretical_slips(vx, vy, w, radius, v0)
        out[j] = math.sqrt(sx * sx + sy * sy)


@jit
def substep(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode_arr: np.ndarray,
            gear_arr: np.ndarray, i: int, dt: float, tel: np.ndarray, k: int,
            record: bool) -> None:
    """Advance car ``i`` (rows ``P``, ``S``, ``C`` of the batch) by ``dt`` seconds."""
    u, v, r = S[STATE.u], S[STATE.v], S[STATE.r]
    w11, w12, w21, w22 = S[STATE.w11], S[STATE.w12], S[STATE.w21], S[STATE.w22]
    steer = C[INPUT.steer]
    throttle = _clip(C[INPUT.throttle], 0.0, 1.0)
    mb11, mb12 = max(C[INPUT.mb11], 0.0), max(C[INPUT.mb12], 0.0)
    mb21, mb22 = max(C[INPUT.mb21], 0.0), max(C[INPUT.mb22], 0.0)

    # hydraulic actuator: first-order lag with a rate limit (or p applied directly).  The
    # lag is integrated exactly over the step with the command held (p moves the share
    # 1 - exp(-dt / tau) of the way to p_cmd), so any dt gives a p between the old p and
    # p_cmd, inside [0, p_max]; the rate limit only shortens that move.
    p_cmd = _clip(C[INPUT.p_cmd], 0.0, P[PARAM.pmax])
    if P[PARAM.act_on] > 0.5:
        lim = P[PARAM.act_rate] * dt
        share = -math.expm1(-dt / P[PARAM.act_tau])
        p = _clip(S[STATE.p_act] + _clip((p_cmd - S[STATE.p_act]) * share, -lim, lim), 0.0,
                  P[PARAM.pmax])
    else:
        p = p_cmd
    S[STATE.p_act] = p

    # gearbox: a shift keeps the wheel speeds; the flywheel energy change is booked
    gear = gear_arr[i]
    tau = overall_ratio(P, gear)
    je = P[PARAM.je]
    wc = 0.5 * (w21 + w22)
    gear_prev = int(S[STATE.gear_prev])
    if gear_prev != gear:
        if gear_prev > 0:
            tau_old = overall_ratio(P, gear_prev)
            S[STATE.e_shift] += 0.5 * je * wc * wc * (1.0 / tau_old**2 - 1.0 / tau**2)
        S[STATE.gear_prev] = gear
    jt = P[PARAM.jc] + je / (tau * tau)
    we = wc / tau
    te = engine_torque(P, we, throttle)

    # vertical loads [4.11-4.15] with the true accelerations of G
    m, l, h = P[PARAM.m], P[PARAM.l], P[PARAM.h]
    a1, a2, t1, t2 = P[PARAM.a1], P[PARAM.a2], P[PARAM.t1], P[PARAM.t2]
    qa = P[PARAM.half_rho_s]
    fa = qa * P[PARAM.cx] * u * abs(u)
    down = qa * P[PARAM.cz] * u * u
    pitch = (m * h * S[STATE.ax] + fa * P[PARAM.hdrag]) / (2.0 * l)
    fz_f = P[PARAM.fz1_static] - pitch + 0.5 * P[PARAM.bal] * down
    fz_r = P[PARAM.fz2_static] + pitch + 0.5 * (1.0 - P[PARAM.bal]) * down
    dfz1 = m * P[PARAM.b1] * S[STATE.ay]
    dfz2 = m * P[PARAM.b2] * S[STATE.ay]
    fz11, fz12 = max(fz_f - dfz1, 0.0), max(fz_f + dfz1, 0.0)
    fz21, fz22 = max(fz_r - dfz2, 0.0), max(fz_r + dfz2, 0.0)

    vx11, vy11, vx12, vy12, vx21, vx22, vy2 = contact_velocities(P, u, v, r, steer)

    r1, r2, v0 = P[PARAM.r1], P[PARAM.r2], P[PARAM.v0]
    qf1, qf2, qf3, qf4, cf, ef = (P[PARAM.q1f], P[PARAM.q2f], P[PARAM.q3f], P[PARAM.q4f],
                                  P[PARAM.cf], P[PARAM.ef])
    qr1, qr2, qr3, qr4, cr, er = (P[PARAM.q1r], P[PARAM.q2r], P[PARAM.q3r], P[PARAM.q4r],
                                  P[PARAM.cr], P[PARAM.er])
    mf, mr = int(P[PARAM.model_f]), int(P[PARAM.model_r])
    fx11, fy11, sx11, sy11, k11 = tyre_forces(vx11, vy11, w11, r1, fz11, C[INPUT.mu11],
                                              qf1, qf2, qf3, qf4, cf, ef, v0, mf)
    fx12, fy12, sx12, sy12, k12 = tyre_forces(vx12, vy12, w12, r1, fz12, C[INPUT.mu12],
                                              qf1, qf2, qf3, qf4, cf, ef, v0, mf)
    fx21, fy21, sx21, sy21, k21 = tyre_forces(vx21, vy2, w21, r2, fz21, C[INPUT.mu21],
                                              qr1, qr2, qr3, qr4, cr, er, v0, mr)
    fx22, fy22, sx22, sy22, k22 = tyre_forces(vx22, vy2, w22, r2, fz22, C[INPUT.mu22],
                                              qr1, qr2, qr3, qr4, cr, er, v0, mr)

    # front wheels [4.16], linearly implicit in the spin
    jw = P[PARAM.jw]
    b11 = _brake_torque(mb11, w11, -fx11 * r1)
    b12 = _brake_torque(mb12, w12, -fx12 * r1)
    w11n = _stop_at_zero(w11, w11 + dt * (-fx11 * r1 - b11) / (jw + dt * r1 * k11), mb11,
                         -fx11 * r1)
    w12n = _stop_at_zero(w12, w12 + dt * (-fx12 * r1 - b12) / (jw + dt * r1 * k12), mb12,
                         -fx12 * r1)

    # rear axle and differential FSM [4.28-4.36, Fig. 4.8]
    ja, ld, hd = P[PARAM.ja], P[PARAM.ld], P[PARAM.hd]
    mode = mode_arr[i]
    drive = b_axle = b21 = b22 = tf = 0.0
    if mode == LOCKED:
        drive = te / tau - (fx21 + fx22) * r2
        b_axle = _brake_torque(mb21 + mb22, w21, drive)
        share = mb21 / (mb21 + mb22) if mb21 + mb22 > 0.0 else 0.5
        b21, b22 = b_axle * share, b_axle * (1.0 - share)
        tf = (fx22 - fx21 + (b22 - b21) / r2) * r2 * hd / ld
        if abs(tf) > P[PARAM.ks] * p:
            mode = SLIP_21 if tf > 0.0 else SLIP_22
            S[STATE.n_switch] += 1.0
    step_mode = mode  # the mode that governs this step (telemetry records it)
    if mode == LOCKED:
        tf_max = P[PARAM.ks] * p
        jl = 2.0 * ja + jt
        wl = w21 + dt * (drive - b_axle) / (jl + dt * r2 * (k21 + k22))
        w21n = _stop_at_zero(w21, wl, mb21 + mb22, drive)
        w22n = w21n
    else:
        tf_max = P[PARAM.kc] * p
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
        if d_new * sgn <= 0.0 or (abs(d_new) < P[PARAM.eps] and (d_new - d_old) * sgn < 0.0):
            w21n = w22n = 0.5 * (w21n + w22n)
            mode = LOCKED
            S[STATE.n_switch] += 1.0
    mode_arr[i] = mode
    S[STATE.tf] = tf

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
    dr = mz / P[PARAM.J]

    if record:
        _record(tel, i, k, S, step_mode, tf, tf_max, (fx11, fx12, fx21, fx22),
                (fy11, fy12, fy21, fy22), (fz11, fz12, fz21, fz22), (sx11, sx12, sx21, sx22),
                (sy11, sy12, sy21, sy22), (b11, b12, b21, b22), p, throttle, steer, gear, te,
                we)

    # energy bookkeeping (powers at the start of the step)
    S[STATE.e_engine] += dt * te * we
    S[STATE.e_tyre] -= dt * (fx11 * (vx11 - w11 * r1) + fy11 * vy11 + fx12 * (vx12 - w12 * r1)
                             + fy12 * vy12 + fx21 * (vx21 - w21 * r2) + fy21 * vy2
                             + fx22 * (vx22 - w22 * r2) + fy22 * vy2)
    S[STATE.e_clutch] += dt * abs(tf) * ld / (2.0 * hd) * abs(w21 - w22)
    S[STATE.e_brake] += dt * (b11 * w11 + b12 * w12 + b21 * w21 + b22 * w22)
    S[STATE.e_aero] += dt * fa * u

    # state update
    cpsi, spsi = math.cos(S[STATE.psi]), math.sin(S[STATE.psi])
    S[STATE.x] += dt * (u * cpsi - v * spsi)
    S[STATE.y] += dt * (u * spsi + v * cpsi)
    S[STATE.psi] += dt * r
    S[STATE.u] = u + dt * du
    S[STATE.v] = v + dt * dv
    S[STATE.r] = r + dt * dr
    S[STATE.w11], S[STATE.w12], S[STATE.w21], S[STATE.w22] = w11n, w12n, w21n, w22n
    S[STATE.ax], S[STATE.ay] = ax, ay
    S[STATE.t] += dt
