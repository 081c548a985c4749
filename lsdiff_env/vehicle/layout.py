"""Array layouts shared by the compiled vehicle core and its callers.

The core works on plain float64 arrays so that numba can compile it and N cars can be
stepped in one call.  This module names every column:

* ``P`` (N, NP) parameters of each car, built by :func:`pack_params`;
* ``S`` (N, NS) continuous state and energy accumulators;
* ``C`` (N, NC) inputs held over a control interval;
* telemetry rows (NT columns) written once per physics step.

Integer state (differential mode, gear) lives in separate int64 arrays.

Every compiled row of the package (these, the centreline table, the driver's Q and D
rows, the environment's E and A rows, the steady-state solver's I and O rows) is declared
once as a tuple of column names; its size is the tuple's length and its constants are
unpacked from ``range(len(names))``, so a name added without its constant fails at import.
The constant of column ``"x_y"`` is the row's prefix plus the name in capitals, underscores
optional (``"act_tau"`` is ``P_ACT_TAU``, ``"e_clutch"`` ``S_ECLUTCH``);
``tests/test_rows.py`` checks every constant against its name.
"""

from __future__ import annotations

import numpy as np

from .params import G_ACC, Driveline, VehicleParams

# --- parameters -------------------------------------------------------------------------
MAP_N = Driveline.MAX_MAP_POINTS  # engine map points
GEAR_N = Driveline.MAX_GEARS  # gears

#: scalar columns of P, in order; the engine map and the gear ratios follow as the blocks
#: of :data:`P_BLOCKS`
PARAM_NAMES = (
    # chassis [4.1-4.3]: mass, yaw inertia, axle distances, tracks, height of G, wheelbase,
    # lateral load-transfer coefficients B1, B2 [1.37, 4.12], static load of one front and
    # one rear tyre [1.39, 4.15]
    "m", "J", "a1", "a2", "t1", "t2", "h", "l", "b1", "b2", "fz1_static", "fz2_static",
    # front and rear tyres: rolling radius, Magic Formula coefficients [1.25-1.29] and the
    # force law (a TyreModel value)
    "r1", "q1f", "q2f", "q3f", "q4f", "cf", "ef", "model_f",
    "r2", "q1r", "q2r", "q3r", "q4r", "cr", "er", "model_r",
    # aero: 0.5 rho S, drag and downforce coefficients, front downforce share, drag-line
    # height
    "half_rho_s", "cx", "cz", "bal", "hdrag",
    # engine and gearbox: closed-throttle drag T0 + c We, idle and rev limit, map points,
    # gears, final drive; inertias
    "drag0", "dragc", "idle", "revlim", "nmap", "ngear", "final",
    "je", "jc", "ja", "jw",
    # differential [4.21-4.35] and its actuator (on = 1.0 when the lag is simulated)
    "ld", "hd", "ks", "kc", "pmax", "eps", "act_tau", "act_rate", "act_on",
    # brakes, gravity, slip regularisation speed
    "bmax", "bfront", "g", "v0",
)
(P_M, P_J, P_A1, P_A2, P_T1, P_T2, P_H, P_L, P_B1, P_B2, P_FZ1_STATIC, P_FZ2_STATIC,
 P_R1, P_Q1F, P_Q2F, P_Q3F, P_Q4F, P_CF, P_EF, P_MODEL_F,
 P_R2, P_Q1R, P_Q2R, P_Q3R, P_Q4R, P_CR, P_ER, P_MODEL_R,
 P_HALF_RHO_S, P_CX, P_CZ, P_BAL, P_HDRAG,
 P_DRAG0, P_DRAGC, P_IDLE, P_REVLIM, P_NMAP, P_NGEAR, P_FINAL,
 P_JE, P_JC, P_JA, P_JW,
 P_LD, P_HD, P_KS, P_KC, P_PMAX, P_EPS, P_ACT_TAU, P_ACT_RATE, P_ACT_ON,
 P_BMAX, P_BFRONT, P_G, P_V0) = range(len(PARAM_NAMES))
#: array blocks after the scalars: (name, length); engine speeds (rad/s), full-throttle
#: torques (N m) and gear ratios
P_BLOCKS = (("map_w", MAP_N), ("map_t", MAP_N), ("gear", GEAR_N))
P_MAP_W = len(PARAM_NAMES)
P_MAP_T = P_MAP_W + MAP_N
P_GEAR = P_MAP_T + MAP_N
NP = len(PARAM_NAMES) + sum(n for _, n in P_BLOCKS)

V_REG = 1.0  # m/s, slip-denominator regularisation max(|W R|, V_REG), see tyre.py

# --- continuous state --------------------------------------------------------------------
STATE_NAMES = (
    "u", "v", "r", "w11", "w12", "w21", "w22", "x", "y", "psi", "ax", "ay", "p_act", "tf",
    "e_engine", "e_tyre", "e_clutch", "e_brake", "e_aero", "e_shift", "n_switch", "gear_prev",
    "t",
)
(S_U, S_V, S_R, S_W11, S_W12, S_W21, S_W22, S_X, S_Y, S_PSI, S_AX, S_AY, S_PACT, S_TF,
 S_EENGINE, S_ETYRE, S_ECLUTCH, S_EBRAKE, S_EAERO, S_ESHIFT, S_NSWITCH, S_GEARPREV,
 S_T) = range(len(STATE_NAMES))
NS = len(STATE_NAMES)

# --- inputs held over a control interval ----------------------------------------------------
INPUT_NAMES = ("steer", "throttle", "mb11", "mb12", "mb21", "mb22", "p_cmd",
               "mu11", "mu12", "mu21", "mu22")
(C_STEER, C_THROTTLE, C_MB11, C_MB12, C_MB21, C_MB22, C_PCMD,
 C_MU11, C_MU12, C_MU21, C_MU22) = range(len(INPUT_NAMES))
NC = len(INPUT_NAMES)

# --- telemetry: one row per physics step ----------------------------------------------------
TEL_NAMES = (
    "t", "u", "v", "r", "w11", "w12", "w21", "w22", "mode", "Tf", "Tf_max",
    "fx11", "fx12", "fx21", "fx22", "fy11", "fy12", "fy21", "fy22",
    "fz11", "fz12", "fz21", "fz22", "sx11", "sx12", "sx21", "sx22", "sy11", "sy12", "sy21", "sy22",
    "p", "throttle", "steer", "gear", "x", "y", "psi", "ax", "ay", "Te", "We",
    "mb11", "mb12", "mb21", "mb22",
)
(T_T, T_U, T_V, T_R, T_W11, T_W12, T_W21, T_W22, T_MODE, T_TF, T_TFMAX,
 T_FX11, T_FX12, T_FX21, T_FX22, T_FY11, T_FY12, T_FY21, T_FY22,
 T_FZ11, T_FZ12, T_FZ21, T_FZ22, T_SX11, T_SX12, T_SX21, T_SX22, T_SY11, T_SY12, T_SY21, T_SY22,
 T_P, T_THROTTLE, T_STEER, T_GEAR, T_X, T_Y, T_PSI, T_AX, T_AY, T_TE, T_WE,
 T_MB11, T_MB12, T_MB21, T_MB22) = range(len(TEL_NAMES))
NT = len(TEL_NAMES)


def pack_params(params: VehicleParams, actuator: bool = False) -> np.ndarray:
    """Flatten ``params`` into the core's parameter row (shape (NP,)).

    Derived constants are computed here once, by the parameters' own properties: wheelbase
    l, the load-transfer coefficients B1, B2 [1.37, 4.11, 4.12], the static tyre loads
    [1.39, 4.15] and 0.5 rho S.  ``actuator`` switches on the hydraulic lag between
    the commanded and the applied clutch force.
    """
    c, tf, tr, a, d, df, b = (params.chassis, params.tyres.front, params.tyres.rear,
                              params.aero, params.driveline, params.differential, params.brakes)
    row = np.zeros(NP)
    l = c.l  # noqa: E741 - thesis symbol
    b1, b2 = c.load_transfer
    row[P_M:P_FZ2_STATIC + 1] = (c.m, c.J, c.a1, c.a2, c.t1, c.t2, c.h, l, b1, b2,
                                  *params.static_loads())
    row[P_R1:P_MODEL_F + 1] = (tf.radius, tf.q1, tf.q2, tf.q3, tf.q4, tf.C, tf.E, tf.model)
    row[P_R2:P_MODEL_R + 1] = (tr.radius, tr.q1, tr.q2, tr.q3, tr.q4, tr.C, tr.E, tr.model)
    row[P_HALF_RHO_S:P_HDRAG + 1] = (a.half_rho_s, a.cx, a.cz, a.balance, a.drag_height)
    row[P_DRAG0:P_FINAL + 1] = (d.drag_torque0, d.drag_coeff, d.idle_speed, d.rev_limit,
                                len(d.engine_speed), d.n_gears, d.final_drive)
    row[P_JE:P_JW + 1] = (d.Je, d.Jc, d.Ja, d.Jw)
    row[P_LD:P_ACT_ON + 1] = (df.ld, df.hd, df.ks, df.kc, df.p_max, df.eps,
                              df.actuator_tau, df.actuator_rate, float(actuator))
    row[P_BMAX:P_V0 + 1] = (b.max_torque, b.front_bias, G_ACC, V_REG)
    n = len(d.engine_speed)
    row[P_MAP_W:P_MAP_W + n] = d.engine_speed
    row[P_MAP_T:P_MAP_T + n] = d.engine_torque
    row[P_GEAR:P_GEAR + d.n_gears] = d.gear_ratios
    return row
