"""Compiled step of the cornering environment: driver, physics, path frame, observation,
reward and termination of N lanes in one call.

The single environment is the N = 1 case of the same kernel, so single and vector
environments can never disagree.  The kernels take the lanes' arrays as one
:class:`LaneArrays` (a NamedTuple, which numba passes as one value and reads by field
name), declared once in ``lanes.toml`` beside this module with each array's shape,
type and meaning.  The columns of
each row are a :class:`~lsdiff_env.records.Record` declared in one place, the
``rows.toml`` of its layer, and named by :mod:`lsdiff_env.vehicle.layout` (``PARAM``,
``STATE``, ``INPUT``, ``TEL``), :mod:`lsdiff_env.scenario.track` (``ROAD``),
:mod:`lsdiff_env.scenario.driver` (``SCENARIO``, ``DRIVER``) and this module
(:data:`ENV_ROW`, the reward weights, the lane's constants and the options the kernel reads,
and :data:`EPISODE_ROW`, the episode accumulators); the kernels index the rows through
the records' indices, global namedtuples that numba reads as constants (``e[ENV.w + k]``,
``a_[EPISODE.s]``).  The observation comes from :data:`OBS` and the reward terms' names,
weights and indices from :mod:`.reward`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import native
from ..records import Record, load_records
from ..scenario.driver import DRIVER, SCENARIO, driver_update
from ..scenario.track import ROAD, path_frame, sample
from ..vehicle._jit import jit, jit_parallel, prange
from ..vehicle.driveline import overall_ratio
from ..vehicle.dynamics import SLIP_21, SLIP_22, substep
from ..vehicle.layout import INPUT, PARAM, STATE
from .config import kernel_option_columns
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


NO_ACTION = 2.0  # marks 'no previous action' in EPISODE.prev_action

# --- outcomes ---------------------------------------------------------------------------
OUTCOMES: tuple[str, ...] = ("running", "exit", "spin", "off_track", "stalled", "timeout",
                             "non_finite")
RUNNING, EXIT, SPIN, OFF_TRACK, STALLED, TIMEOUT, NON_FINITE = range(len(OUTCOMES))
#: Gymnasium's flags of each outcome, indexed by its code: terminated for exit, spin, off
#: track or stalled, truncated at the time limit (``TIMEOUT``); neither while running (a
#: non-finite state raises before any flag is read)
TERMINATES: tuple[bool, ...] = tuple(o in (EXIT, SPIN, OFF_TRACK, STALLED)
                                     for o in range(len(OUTCOMES)))
TRUNCATES: tuple[bool, ...] = tuple(o == TIMEOUT for o in range(len(OUTCOMES)))

# --- env parameter row E -----------------------------------------------------------------
#: the rows of this module, declared in ``rows.toml`` beside it
_ROWS = load_records(Path(__file__).with_name("rows.toml"), {"NTERM": NTERM})
#: the reward weights and the lane's constants from ``rows.toml`` (a term added to the
#: reward table needs no column there: it widens the block), then one column per option
#: the kernel reads (``Option.kernel`` of :class:`~lsdiff_env.envs.config.CornerConfig`)
ENV_ROW = Record(_ROWS["ENV"].title, _ROWS["ENV"].columns + kernel_option_columns())
ENV = ENV_ROW.index
#: E column of each reward term's weight, by term name
WEIGHT_COLUMNS: dict[str, int] = {name: ENV.w + k for k, name in enumerate(TERM_NAMES)}

# --- episode accumulators A -----------------------------------------------------------------
EPISODE_ROW = _ROWS["EPISODE"]
EPISODE = EPISODE_ROW.index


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


def load_lane_fields(path: Path) -> tuple[LaneField, ...]:
    """The :class:`LaneField` entries of the lane file ``path`` (``lanes.toml``).

    Raises ``ValueError`` naming the file and the entry where one is not four strings."""
    entries = tomllib.loads(path.read_text(encoding="utf-8")).get("fields")
    if not isinstance(entries, list):
        raise ValueError(f"{path}: expected a list 'fields' of [name, numba type, shape, "
                         "meaning] entries")
    for k, entry in enumerate(entries):
        if (not isinstance(entry, list) or len(entry) != 4
                or not all(isinstance(x, str) for x in entry)):
            raise ValueError(f"{path}: fields[{k}] = {entry!r} is invalid: expected "
                             "[name, numba type, shape, meaning], four strings")
    return tuple(LaneField(*entry) for entry in entries)


#: the arrays of N lanes that the compiled step reads and writes, declared once in
#: ``lanes.toml`` beside this module: the record's fields, their numba types (the native
#: module's signatures) and the table of :class:`LaneArrays`' docstring come from there
LANE_FIELDS: tuple[LaneField, ...] = load_lane_fields(Path(__file__).with_name("lanes.toml"))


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
    r1, r2 = p[PARAM.r1], p[PARAM.r2]
    g = lanes.gear[i]
    mode = lanes.mode[i]
    tau = overall_ratio(p, g)
    u = s_[STATE.u]
    beta = math.atan2(s_[STATE.v], max(abs(u), 1.0))
    table, n = lanes.TR[i], lanes.NPTS[i]
    s = d[DRIVER.s]
    vals = (
        s_[STATE.w11] * r1 / V_SCALE, s_[STATE.w12] * r1 / V_SCALE,
        s_[STATE.w21] * r2 / V_SCALE, s_[STATE.w22] * r2 / V_SCALE,
        s_[STATE.r] / R_SCALE, s_[STATE.ax] / p[PARAM.g], s_[STATE.ay] / p[PARAM.g],
        c[INPUT.steer] / STEER_SCALE, c[INPUT.throttle], d[DRIVER.pedal], g / p[PARAM.ngear],
        0.5 * (s_[STATE.w21] + s_[STATE.w22]) / tau / p[PARAM.revlim],
        s_[STATE.p_act] / p[PARAM.pmax],
        (s_[STATE.w22] - s_[STATE.w21]) * r2 / DW_SCALE,
        1.0 if mode == SLIP_21 else (-1.0 if mode == SLIP_22 else 0.0),
        beta / BETA_SCALE, d[DRIVER.e_y] / q[SCENARIO.half_width], d[DRIVER.e_psi] / EPSI_SCALE,
    )
    for k in range(len(vals)):
        o[k] = _clip(vals[k] + noise[k], -OBS_BOUND, OBS_BOUND)
    base = len(vals)
    for k in range(len(PREVIEW)):
        kap = sample(table, n, s + PREVIEW[k], ROAD.kappa) * KAP_SCALE
        o[base + k] = _clip(kap + noise[base + k], -OBS_BOUND, OBS_BOUND)
    k = base + len(PREVIEW)
    o[k] = _clip((q[SCENARIO.s_exit] - s) / DIST_SCALE + noise[k], -OBS_BOUND, OBS_BOUND)
    if not math.isfinite(u):
        for k in range(NOBS):
            o[k] = 0.0


@jit
def update_frame(i: int, lanes: LaneArrays) -> None:
    """Project lane ``i``'s car on its centreline; store row, s, e_y, e_psi and curvature."""
    s_, d = lanes.S[i], lanes.D[i]
    if not (math.isfinite(s_[STATE.x]) and math.isfinite(s_[STATE.y])):
        return
    table, n = lanes.TR[i], lanes.NPTS[i]
    j, s, e_y, e_psi = path_frame(table, n, s_[STATE.x], s_[STATE.y], s_[STATE.psi],
                                  int(d[DRIVER.track_index]))
    d[DRIVER.track_index] = j
    d[DRIVER.s], d[DRIVER.e_y], d[DRIVER.e_psi] = s, e_y, e_psi
    d[DRIVER.kappa] = sample(table, n, s, ROAD.kappa)


@jit
def _lane_step(i: int, lanes: LaneArrays, n_sub: int, dt: float) -> None:
    p, st, c, q, d = lanes.P[i], lanes.S[i], lanes.C[i], lanes.Q[i], lanes.D[i]
    e, a_ = lanes.E[i], lanes.A[i]
    a = _clip(lanes.act[i], -1.0, 1.0)
    c[INPUT.p_cmd] = 0.5 * (a + 1.0) * p[PARAM.pmax]
    table, n = lanes.TR[i], lanes.NPTS[i]
    n_drv = int(e[ENV.driver_steps])
    for _k in range(n_sub):
        if d[DRIVER.countdown] <= 0.0:
            driver_update(p, st, c, lanes.gear, i, table, n, q, d)
            d[DRIVER.countdown] = n_drv
        d[DRIVER.countdown] -= 1.0
        substep(p, st, c, lanes.mode, lanes.gear, i, dt, lanes.tel, 0, False)
    update_frame(i, lanes)

    u, v, r = st[STATE.u], st[STATE.v], st[STATE.r]
    s, e_y, e_psi, kap = d[DRIVER.s], d[DRIVER.e_y], d[DRIVER.e_psi], d[DRIVER.kappa]
    speed = math.sqrt(u * u + v * v)
    beta = math.atan2(v, max(abs(u), 1.0))
    t = st[STATE.t]
    ctrl_dt = e[ENV.control_dt]

    # episode statistics
    a_[EPISODE.max_abs_beta] = max(a_[EPISODE.max_abs_beta], abs(beta))
    yerr = r - u * kap
    a_[EPISODE.yaw_error_sq_sum] += yerr * yerr
    a_[EPISODE.control_steps] += 1.0
    a_[EPISODE.p_share_sum] += st[STATE.p_act] / p[PARAM.pmax]
    if a_[EPISODE.corner_start_time] < 0.0 and s >= q[SCENARIO.s0]:
        a_[EPISODE.corner_start_time] = t

    # termination
    out = RUNNING
    finite = math.isfinite(u) and math.isfinite(v) and math.isfinite(r) and math.isfinite(s)
    v_exit = speed
    if not finite:  # never passed off as an outcome: the Python side raises
        out = NON_FINITE
    elif s >= q[SCENARIO.s_exit]:
        out = EXIT
        w = (q[SCENARIO.s_exit] - a_[EPISODE.s]) / max(s - a_[EPISODE.s], 1e-9)
        v_exit = a_[EPISODE.speed] + w * (speed - a_[EPISODE.speed])
        a_[EPISODE.exit_speed] = v_exit
        a_[EPISODE.exit_time] = a_[EPISODE.t] + w * (t - a_[EPISODE.t])
    elif abs(beta) > e[ENV.spin_sideslip] or abs(e_psi) > e[ENV.spin_heading]:
        out = SPIN
    elif abs(e_y) + e[ENV.half_car_width] > q[SCENARIO.half_width]:
        out = OFF_TRACK
    elif u < e[ENV.stall_speed]:
        out = STALLED
    elif a_[EPISODE.control_steps] >= e[ENV.max_steps]:  # the time limit: truncation, no failure
        out = TIMEOUT
    failed = SPIN <= out <= STALLED
    if failed:
        a_[EPISODE.exit_speed] = speed
        a_[EPISODE.exit_time] = t

    # reward terms
    tm = lanes.terms[i]
    reward_terms(tm, e[ENV.w:ENV.w + NTERM], StepFacts(
        s=s, s_prev=a_[EPISODE.s], s_exit=q[SCENARIO.s_exit], speed=speed,
        speed_prev=a_[EPISODE.speed],
        exit_speed=v_exit, grip_speed=q[SCENARIO.grip_speed], yaw_error=yerr, beta=beta,
        sideslip_threshold=e[ENV.sideslip_threshold], dt=ctrl_dt,
        clutch_energy=st[STATE.e_clutch] - a_[EPISODE.e_clutch], action=a,
        prev_action=a_[EPISODE.prev_action],
        finite=finite, failed=failed))
    lanes.outcome[i] = out
    total = 0.0
    for k in range(NTERM):
        total += tm[k]
    lanes.rew[i] = total

    a_[EPISODE.prev_action] = a
    a_[EPISODE.s] = s
    a_[EPISODE.speed] = speed
    a_[EPISODE.t] = t
    a_[EPISODE.e_clutch] = st[STATE.e_clutch]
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
    d[DRIVER.countdown] = 0.0  # the driver's first update comes with the first physics step
    st = lanes.S[i]
    a_ = lanes.A[i]
    a_[EPISODE.prev_action] = NO_ACTION  # the first step has no previous command to compare with
    a_[EPISODE.s] = d[DRIVER.s]
    a_[EPISODE.speed] = math.sqrt(st[STATE.u] ** 2 + st[STATE.v] ** 2)
    a_[EPISODE.t] = st[STATE.t]
    a_[EPISODE.max_abs_beta] = 0.0
    a_[EPISODE.yaw_error_sq_sum] = 0.0
    a_[EPISODE.control_steps] = 0.0
    a_[EPISODE.corner_start_time] = -1.0
    a_[EPISODE.e_clutch] = st[STATE.e_clutch]
    a_[EPISODE.e_clutch_start] = st[STATE.e_clutch]
    a_[EPISODE.exit_speed] = 0.0
    a_[EPISODE.exit_time] = 0.0
    a_[EPISODE.p_share_sum] = 0.0
    observe(i, lanes)

