"""Array layouts shared by the compiled vehicle core and its callers.

The core works on plain float64 arrays so that numba can compile it and N cars can be
stepped in one call.  This module declares their columns:

* ``P`` (N, PARAM_ROW.size) parameters of each car, built by :func:`pack_params`;
* ``S`` (N, STATE_ROW.size) continuous state and energy accumulators;
* ``C`` (N, INPUT_ROW.size) inputs held over a control interval;
* telemetry rows (NT columns) written once per physics step.

Integer state (differential mode, gear) lives in separate int64 arrays.

Every compiled row of the package (these, the centreline table, the driver's Q and D
rows, the environment's E and A rows, the steady-state solver's I and O rows) is declared
once as a :class:`~lsdiff_env.records.Record` of named columns with units and meanings;
the compiled code indexes it through the record's index, a global namedtuple that numba
reads as constants: ``S[STATE.u]``, ``P[PARAM.map_w + k]``.  A column added to a record
moves the indices after it and the row's size with it; ``tests/test_rows.py`` checks every
record and ``docs/design.md`` shows their tables.
"""

from __future__ import annotations

import numpy as np

from ..records import Column, Record
from .params import G_ACC, Driveline, VehicleParams

V_REG = 1.0  # m/s, slip-denominator regularisation max(|W R|, V_REG), see tyre.py


def _wheels(prefix: str, unit: str, meaning: str) -> tuple[Column, ...]:
    """One column per wheel (11 front left, 12 front right, 21 rear left, 22 rear right)."""
    return tuple(Column(f"{prefix}{w}", unit, f"{meaning}, wheel {w}")
                 for w in ("11", "12", "21", "22"))


def _tyre(axle: str, i: str) -> tuple[Column, ...]:
    """The tyre columns of one axle (``i`` = 1 front, 2 rear; ``axle`` f or r)."""
    name = "front" if i == "1" else "rear"
    return (
        Column(f"r{i}", "m", f"{name} rolling radius"),
        Column(f"q1{axle}", "1/N", f"{name} friction slope, mu = q1 Fz + q2 [1.28]"),
        Column(f"q2{axle}", "", f"{name} friction at zero load [1.28]"),
        Column(f"q3{axle}", "N", f"{name} slip stiffness scale, BCD = q3 sin(2 atan(Fz/q4))"),
        Column(f"q4{axle}", "N", f"{name} slip stiffness load [1.29]"),
        Column(f"c{axle}", "", f"{name} Magic Formula shape factor C"),
        Column(f"e{axle}", "", f"{name} Magic Formula curvature factor E"),
        Column(f"model_{axle}", "", f"{name} force law (a TyreModel value)"),
    )


#: the car's parameters: scalars, then the engine map and the gear ratios as blocks
PARAM_ROW = Record("P: parameters of each car", (
    Column("m", "kg", "mass [4.1]"),
    Column("J", "kg m^2", "yaw inertia [4.3]"),
    Column("a1", "m", "front axle to the centre of gravity"),
    Column("a2", "m", "rear axle to the centre of gravity"),
    Column("t1", "m", "front track"),
    Column("t2", "m", "rear track"),
    Column("h", "m", "height of the centre of gravity"),
    Column("l", "m", "wheelbase a1 + a2"),
    Column("b1", "", "front lateral load-transfer coefficient B1 [1.37, 4.12]"),
    Column("b2", "", "rear lateral load-transfer coefficient B2 [1.37, 4.12]"),
    Column("fz1_static", "N", "static load of one front tyre [1.39, 4.15]"),
    Column("fz2_static", "N", "static load of one rear tyre [1.39, 4.15]"),
    *_tyre("f", "1"),
    *_tyre("r", "2"),
    Column("half_rho_s", "kg/m", "0.5 rho S, air density times frontal area over 2"),
    Column("cx", "", "drag coefficient"),
    Column("cz", "", "downforce coefficient"),
    Column("bal", "", "front share of the downforce"),
    Column("hdrag", "m", "height of the drag line"),
    Column("drag0", "N m", "closed-throttle engine drag T0 of T0 + c We"),
    Column("dragc", "N m s/rad", "closed-throttle engine drag per engine speed c"),
    Column("idle", "rad/s", "idle speed"),
    Column("revlim", "rad/s", "rev limit (fuel cut above)"),
    Column("nmap", "", "points of the engine map in use"),
    Column("ngear", "", "gears in use"),
    Column("final", "", "final drive ratio"),
    Column("je", "kg m^2", "flywheel inertia (engine, clutch, gearbox)"),
    Column("jc", "kg m^2", "differential case inertia"),
    Column("ja", "kg m^2", "one rear half-axle with wheel and side gear"),
    Column("jw", "kg m^2", "one front wheel"),
    Column("ld", "m", "differential pinion geometry ld [4.24]"),
    Column("hd", "m", "differential pinion geometry hd [4.24]"),
    Column("ks", "m", "static clutch capacity, Tf = ks p [4.21-4.35]"),
    Column("kc", "m", "kinetic clutch capacity, Tf = kc p [4.21-4.35]"),
    Column("pmax", "N", "largest clamp force"),
    Column("eps", "rad/s", "speed difference below which a slipping axle locks"),
    Column("act_tau", "s", "actuator time constant"),
    Column("act_rate", "N/s", "actuator rate limit"),
    Column("act_on", "", "1.0 when the actuator lag is simulated"),
    Column("bmax", "N m", "total brake torque"),
    Column("bfront", "", "front share of the brake torque"),
    Column("g", "m/s^2", "gravity"),
    Column("v0", "m/s", "slip regularisation speed V_REG"),
    Column("map_w", "rad/s", "engine map: engine speeds", Driveline.MAX_MAP_POINTS),
    Column("map_t", "N m", "engine map: full-throttle torques", Driveline.MAX_MAP_POINTS),
    Column("gear", "", "gear ratios", Driveline.MAX_GEARS),
))
PARAM = PARAM_ROW.index

#: continuous state and energy accumulators of each car
STATE_ROW = Record("S: continuous state of each car", (
    Column("u", "m/s", "longitudinal speed"),
    Column("v", "m/s", "lateral speed"),
    Column("r", "rad/s", "yaw rate"),
    Column("w11", "rad/s", "wheel speed, front left"),
    Column("w12", "rad/s", "wheel speed, front right"),
    Column("w21", "rad/s", "wheel speed, rear left"),
    Column("w22", "rad/s", "wheel speed, rear right"),
    Column("x", "m", "position, east"),
    Column("y", "m", "position, north"),
    Column("psi", "rad", "heading"),
    Column("ax", "m/s^2", "longitudinal acceleration of the last step"),
    Column("ay", "m/s^2", "lateral acceleration of the last step"),
    Column("p_act", "N", "applied clutch clamp force"),
    Column("tf", "N m", "clutch friction torque of the last step"),
    Column("e_engine", "J", "energy delivered by the engine"),
    Column("e_tyre", "J", "energy dissipated by tyre slip"),
    Column("e_clutch", "J", "energy dissipated by clutch slip"),
    Column("e_brake", "J", "energy dissipated by the brakes"),
    Column("e_aero", "J", "energy taken by aerodynamic drag"),
    Column("e_shift", "J", "kinetic energy change of the gear shifts"),
    Column("n_switch", "", "differential mode switches"),
    Column("gear_prev", "", "gear of the last step"),
    Column("t", "s", "time"),
))
STATE = STATE_ROW.index

#: inputs of each car held over a control interval
INPUT_ROW = Record("C: inputs of each car", (
    Column("steer", "rad", "road-wheel steer"),
    Column("throttle", "", "throttle in [0, 1]"),
    *_wheels("mb", "N m", "brake torque"),
    Column("p_cmd", "N", "commanded clutch clamp force"),
    *_wheels("mu", "", "road friction scale"),
))
INPUT = INPUT_ROW.index

#: telemetry: one row per physics step
TEL_ROW = Record("telemetry: one row per physics step", (
    Column("t", "s", "time"),
    Column("u", "m/s", "longitudinal speed"),
    Column("v", "m/s", "lateral speed"),
    Column("r", "rad/s", "yaw rate"),
    *_wheels("w", "rad/s", "wheel speed"),
    Column("mode", "", "differential mode (a DiffMode value)"),
    Column("Tf", "N m", "clutch friction torque"),
    Column("Tf_max", "N m", "clutch torque capacity"),
    *_wheels("fx", "N", "longitudinal tyre force"),
    *_wheels("fy", "N", "lateral tyre force"),
    *_wheels("fz", "N", "vertical tyre load"),
    *_wheels("sx", "", "longitudinal slip"),
    *_wheels("sy", "", "lateral slip"),
    Column("p", "N", "applied clutch clamp force"),
    Column("throttle", "", "throttle in [0, 1]"),
    Column("steer", "rad", "road-wheel steer"),
    Column("gear", "", "engaged gear"),
    Column("x", "m", "position, east"),
    Column("y", "m", "position, north"),
    Column("psi", "rad", "heading"),
    Column("ax", "m/s^2", "longitudinal acceleration"),
    Column("ay", "m/s^2", "lateral acceleration"),
    Column("Te", "N m", "engine torque"),
    Column("We", "rad/s", "engine speed"),
    *_wheels("mb", "N m", "brake torque"),
))
TEL = TEL_ROW.index
NT = TEL_ROW.size


def pack_params(params: VehicleParams, actuator: bool = False) -> np.ndarray:
    """Flatten ``params`` into the core's parameter row (shape (PARAM_ROW.size,)).

    Derived constants are computed here once, by the parameters' own properties: wheelbase
    l, the load-transfer coefficients B1, B2 [1.37, 4.11, 4.12], the static tyre loads
    [1.39, 4.15] and 0.5 rho S.  ``actuator`` switches on the hydraulic lag between
    the commanded and the applied clutch force.
    """
    c, tf, tr, a, d, df, b = (params.chassis, params.tyres.front, params.tyres.rear,
                              params.aero, params.driveline, params.differential, params.brakes)
    row = np.zeros(PARAM_ROW.size)
    l = c.l  # noqa: E741 - thesis symbol
    b1, b2 = c.load_transfer
    row[PARAM.m:PARAM.fz2_static + 1] = (c.m, c.J, c.a1, c.a2, c.t1, c.t2, c.h, l, b1, b2,
                                         *params.static_loads())
    row[PARAM.r1:PARAM.model_f + 1] = (tf.radius, tf.q1, tf.q2, tf.q3, tf.q4, tf.C, tf.E,
                                       tf.model)
    row[PARAM.r2:PARAM.model_r + 1] = (tr.radius, tr.q1, tr.q2, tr.q3, tr.q4, tr.C, tr.E,
                                       tr.model)
    row[PARAM.half_rho_s:PARAM.hdrag + 1] = (a.half_rho_s, a.cx, a.cz, a.balance,
                                             a.drag_height)
    row[PARAM.drag0:PARAM.final + 1] = (d.drag_torque0, d.drag_coeff, d.idle_speed,
                                        d.rev_limit, len(d.engine_speed), d.n_gears,
                                        d.final_drive)
    row[PARAM.je:PARAM.jw + 1] = (d.Je, d.Jc, d.Ja, d.Jw)
    row[PARAM.ld:PARAM.act_on + 1] = (df.ld, df.hd, df.ks, df.kc, df.p_max, df.eps,
                                      df.actuator_tau, df.actuator_rate, float(actuator))
    row[PARAM.bmax:PARAM.v0 + 1] = (b.max_torque, b.front_bias, G_ACC, V_REG)
    n = len(d.engine_speed)
    row[PARAM.map_w:PARAM.map_w + n] = d.engine_speed
    row[PARAM.map_t:PARAM.map_t + n] = d.engine_torque
    row[PARAM.gear:PARAM.gear + d.n_gears] = d.gear_ratios
    return row
