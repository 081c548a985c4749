"""Array layouts shared by the compiled vehicle core and its callers.

The core works on plain float64 arrays so that numba can compile it and N cars can be
stepped in one call.  This module names their records (the columns are declared in
``rows.toml`` beside it):

* ``P`` (N, PARAM_ROW.size) parameters of each car, built by :func:`pack_params`;
* ``S`` (N, STATE_ROW.size) continuous state and energy accumulators;
* ``C`` (N, INPUT_ROW.size) inputs held over a control interval;
* telemetry rows (NT columns) written once per physics step.

Integer state (differential mode, gear) lives in separate int64 arrays.

Every compiled row of the package (these, the centreline table, the driver's Q and D
rows, the environment's E and A rows, the steady-state solver's I and O rows) is declared
once, in its layer's ``rows.toml``, and read into a :class:`~lsdiff_env.records.Record` of
named columns with units and meanings;
the compiled code indexes it through the record's index, a global namedtuple that numba
reads as constants: ``S[STATE.u]``, ``P[PARAM.map_w + k]``.  A column added to a record
moves the indices after it and the row's size with it; ``tests/test_rows.py`` checks every
record and ``docs/design.md`` shows their tables.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..records import load_records
from .params import G_ACC, Driveline, VehicleParams

V_REG = 1.0  # m/s, slip-denominator regularisation max(|W R|, V_REG), see tyre.py


#: the rows of this module, declared in ``rows.toml`` beside it
_ROWS = load_records(Path(__file__).with_name("rows.toml"),
                     {"MAX_MAP_POINTS": Driveline.MAX_MAP_POINTS,
                      "MAX_GEARS": Driveline.MAX_GEARS})
#: the car's parameters: scalars, then the engine map and the gear ratios as blocks
PARAM_ROW = _ROWS["PARAM"]
PARAM = PARAM_ROW.index
#: continuous state and energy accumulators of each car
STATE_ROW = _ROWS["STATE"]
STATE = STATE_ROW.index
#: inputs of each car held over a control interval
INPUT_ROW = _ROWS["INPUT"]
INPUT = INPUT_ROW.index
#: telemetry: one row per physics step
TEL_ROW = _ROWS["TEL"]
TEL = TEL_ROW.index
NT = TEL_ROW.size
#: the wheels in the rows' order: front left, front right, rear left, rear right
WHEELS: tuple[str, ...] = ("11", "12", "21", "22")
#: (telemetry column, state column) of each telemetry entry that the state holds by name
TEL_FROM_STATE: tuple[tuple[int, int], ...] = tuple(
    (getattr(TEL, name), getattr(STATE, name)) for name in TEL_ROW.names
    if name in STATE_ROW.names)


def wheel_block(index: Any, quantity: str) -> int:
    """The column of ``<quantity>11`` in the row of ``index``, whose wheels 12, 21 and 22
    follow it in :data:`WHEELS` order (the compiled code writes the four by offset).

    Raises ``ValueError`` where the row file does not put the four columns together."""
    first = getattr(index, quantity + "11")
    if tuple(getattr(index, quantity + w) for w in WHEELS) != tuple(range(first, first + 4)):
        raise ValueError(f"the columns {quantity}11, {quantity}12, {quantity}21, {quantity}22 "
                         "must follow each other in rows.toml")
    return first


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
