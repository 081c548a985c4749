"""Open-loop simulation: :func:`simulate` drives the batched core with a function of time."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..validation import Bounds, check_in_range, check_number, is_integer
from .core import CLUTCH_RANGE, VehicleBatch
from .driveline import automatic_gear, gear_for_speed
from .layout import INPUT, NT, STATE, TEL
from .params import VehicleParams


class Inputs(NamedTuple):
    """Driver and controller inputs held over one control interval.

    steer : road-wheel steer angle delta, rad (+ = left), |steer| <= 1.
    throttle : 0..1.
    brake : brake torques on wheels 11, 12, 21, 22, N m (0..``brakes.max_torque``).
    p : clutch normal force, N (>= 0, finite).
    gear : gear to engage (1-based), or None to keep the gear / shift automatically.
    """

    steer: float = 0.0
    throttle: float = 0.0
    brake: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    p: float = 0.0
    gear: int | None = None


#: the energy accounts of the state row (columns ``e_<name>``, J), in ``Telemetry.energy``
ENERGY_ACCOUNTS = ("engine", "tyre", "clutch", "brake", "aero", "shift")


@dataclass
class Telemetry:
    """One row per physics step; wheel order 11, 12, 21, 22 (FL, FR, RL, RR).

    Each row holds the state at the start of its step and the forces and mode that governed
    the step.  Scalar channels (n,): ``t`` (s), ``u, v`` (m/s), ``r`` (rad/s), ``mode``
    (:class:`DiffMode`), ``Tf, Tf_max`` (N m at the pinion), ``p`` (N), ``throttle``,
    ``steer`` (rad), ``gear``, ``x, y`` (m), ``psi`` (rad), ``ax, ay`` (m/s^2, true
    accelerations of G), ``Te`` (N m), ``We`` (rad/s).  Wheel channels (n, 4): ``omega``
    (rad/s), ``Fx, Fy, Fz`` (N, wheel frames), ``sx, sy`` (theoretical slips), ``Mb``
    (signed brake torques, N m).  ``energy`` holds the run's energy account in J:
    ``engine`` work and the losses ``tyre, clutch, brake, aero, shift`` plus the
    ``kinetic`` energy at start and end (:func:`kinetic_energy`).  ``mode_switches``
    counts differential mode changes.
    """

    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    r: np.ndarray
    omega: np.ndarray
    mode: np.ndarray
    Tf: np.ndarray
    Tf_max: np.ndarray
    Fx: np.ndarray
    Fy: np.ndarray
    Fz: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    Mb: np.ndarray
    p: np.ndarray
    throttle: np.ndarray
    steer: np.ndarray
    gear: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    ax: np.ndarray
    ay: np.ndarray
    Te: np.ndarray
    We: np.ndarray
    energy: dict[str, float]
    mode_switches: int

    @classmethod
    def from_rows(cls, rows: np.ndarray, energy: dict[str, float], switches: int) -> Telemetry:
        """Telemetry from the kernel's rows ``(n_steps, NT)`` (columns :data:`TEL_ROW`),
        the energy balance (J) and the number of differential mode switches."""
        col = {name: rows[:, j] for name, j in TEL._asdict().items()}

        def wheels(prefix: str) -> np.ndarray:
            return np.stack([col[f"{prefix}{ij}"] for ij in ("11", "12", "21", "22")], axis=1)

        scalars = {n: col[n] for n in ("t", "u", "v", "r", "Tf", "Tf_max", "p", "throttle",
                                      "steer", "x", "y", "psi", "ax", "ay", "Te", "We")}
        return cls(**scalars, omega=wheels("w"), mode=col["mode"].astype(np.int64),
                   gear=col["gear"].astype(np.int64), Fx=wheels("fx"), Fy=wheels("fy"),
                   Fz=wheels("fz"), sx=wheels("sx"), sy=wheels("sy"), Mb=wheels("mb"),
                   energy=energy, mode_switches=switches)


def kinetic_energy(params: VehicleParams, state: np.ndarray, gear: int) -> float:
    """Kinetic energy (J) of chassis, wheels and driveline of one car's state row.

    0.5 m (u^2 + v^2) + 0.5 J r^2 + 0.5 Jw (W11^2 + W12^2) + 0.5 Ja (W21^2 + W22^2)
    + 0.5 Jt Wc^2 with Jt = Jc + Je / tau^2 and Wc = (W21 + W22) / 2 [4.19-4.27].
    """
    c, d = params.chassis, params.driveline
    u, v, r = state[STATE.u], state[STATE.v], state[STATE.r]
    w11, w12, w21, w22 = state[STATE.w11:STATE.w22 + 1]
    tau = d.tau(gear)
    jt = d.Jc + d.Je / tau**2
    wc = 0.5 * (w21 + w22)
    return (0.5 * c.m * (u * u + v * v) + 0.5 * c.J * r * r
            + 0.5 * d.Jw * (w11 * w11 + w12 * w12) + 0.5 * d.Ja * (w21 * w21 + w22 * w22)
            + 0.5 * jt * wc * wc)


# Physical ranges of the inputs and options (see :class:`Inputs` and :func:`simulate`).
STEER_RANGE = Bounds(-1.0, 1.0, "rad", "road-wheel steer in rad (57 deg): is it in degrees?")
THROTTLE_RANGE = Bounds(0.0, 1.0, "", "throttle position, 0 = closed, 1 = full")
DT_RANGE = Bounds(1e-4, 1e-2, "s", "physics step in s: the explicit step needs 0.1-10 ms")
CONTROL_DT_RANGE = Bounds(1e-4, 1.0, "s", "input hold interval in s: is it in ms?")
# 150 m/s is 540 km/h, beyond any road or racing car; a speed in km/h is often refused
SPEED_RANGE = Bounds(0.0, 150.0, "m/s", "start speed in m/s: is it in km/h?")
MAX_TELEMETRY_BYTES = 2**30  # 1 GiB of telemetry rows: about 30 min at dt = 1 ms


# Number types the per-interval fast path of :func:`_check_inputs` takes with plain float
# comparisons (bool, a subclass of int, is not among them: it goes to the full check).
_FAST_NUMBERS = frozenset({float, int, np.float64, np.float32})
_FAST_SEQUENCES = frozenset({tuple, list})
# Bounds of the (closed) ranges above as plain floats for the fast path; p < inf keeps p
# finite, the other bounds are finite (tests/test_guard_fast_path.py holds them to the ranges).
_STEER_LO, _STEER_HI = STEER_RANGE.lo, STEER_RANGE.hi
_THROTTLE_LO, _THROTTLE_HI = THROTTLE_RANGE.lo, THROTTLE_RANGE.hi
_P_LO, _P_HI = CLUTCH_RANGE.lo, CLUTCH_RANGE.hi


def _inputs_ok(inp: object, brake_max: float, n_gears: int) -> bool:
    """True when ``inp`` is plainly a valid :class:`Inputs` (the common case, checked with
    type tests and float comparisons only); False sends it to :func:`_check_inputs`'s full
    check, which accepts or refuses it with its message.  NaN fails every comparison and
    inf the finite bounds, so both go to the full check."""
    if type(inp) is not Inputs:
        return False
    steer, throttle, brake, p, gear = inp
    fast = _FAST_NUMBERS
    if not (type(steer) in fast and _STEER_LO <= steer <= _STEER_HI
            and type(throttle) in fast and _THROTTLE_LO <= throttle <= _THROTTLE_HI
            and type(p) in fast and _P_LO <= p <= _P_HI and p < math.inf):
        return False
    if type(brake) not in _FAST_SEQUENCES or len(brake) != 4:
        return False
    for b in brake:
        if not (type(b) in fast and 0.0 <= b <= brake_max):
            return False
    return gear is None or (type(gear) is int and 1 <= gear <= n_gears)


def _check_inputs(inp: object, t: float, params: VehicleParams,
                  brake_range: Bounds | None = None) -> None:
    """Check one :class:`Inputs` returned by ``inputs(t)``; errors name t, field and value.

    ``brake_range``: :func:`_brake_range` of ``params`` (built once per :func:`simulate`
    call; made here when not given)."""
    if brake_range is None:
        brake_range = _brake_range(params)
    if _inputs_ok(inp, brake_range.hi, params.driveline.n_gears):
        return
    if not isinstance(inp, Inputs):
        raise ValueError(f"inputs(t) at t = {t:.3f} s returned {inp!r}: expected an "
                         "Inputs(steer=..., throttle=..., brake=..., p=..., gear=...)")
    try:
        check_in_range("Inputs", "steer", inp.steer, STEER_RANGE)
        check_in_range("Inputs", "throttle", inp.throttle, THROTTLE_RANGE)
        check_in_range("Inputs", "p", inp.p, CLUTCH_RANGE)
        if not isinstance(inp.brake, tuple | list | np.ndarray) or len(inp.brake) != 4:
            raise ValueError(f"Inputs.brake = {inp.brake!r} is invalid: expected 4 wheel "
                             "torques in N m (wheels 11, 12, 21, 22)")
        for j, b in enumerate(inp.brake):
            check_in_range("Inputs", f"brake[{j}]", b, brake_range)
        n = params.driveline.n_gears
        if inp.gear is not None and (isinstance(inp.gear, bool)
                                     or not isinstance(inp.gear, int | np.integer)
                                     or not 1 <= inp.gear <= n):
            raise ValueError(f"Inputs.gear = {inp.gear!r} is invalid: expected None or an "
                             f"integer 1..{n}")
    except ValueError as exc:
        raise ValueError(f"inputs(t) at t = {t:.3f} s: {exc}") from None


def _brake_range(params: VehicleParams) -> Bounds:
    """The range of one wheel's brake torque in :class:`Inputs`."""
    return Bounds(0.0, params.brakes.max_torque, "N m",
                  "brake torque of one wheel, at most the car's full-pedal total "
                  "brakes.max_torque")


def _check_options(params: VehicleParams, t_end: float, dt: float, control_dt: float,
                   initial_speed: float, initial_gear: int | None) -> int:
    """Validate :func:`simulate`'s options; return the physics steps per control interval."""
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params = {params!r} is invalid: expected a VehicleParams "
                         "(e.g. lsdiff_env.get_preset('compact'))")
    check_in_range("simulate", "dt", dt, DT_RANGE)
    check_in_range("simulate", "control_dt", control_dt, CONTROL_DT_RANGE)
    n_sub = round(control_dt / dt)
    if n_sub < 1 or not math.isclose(n_sub * dt, control_dt, rel_tol=1e-9):
        raise ValueError(f"simulate.control_dt = {control_dt} s must be a whole multiple of "
                         f"dt = {dt} s (e.g. control_dt = {max(n_sub, 1) * dt:g} s)")
    t_end = check_number("simulate", "t_end", t_end, "s")
    if t_end <= 0:
        raise ValueError(f"simulate.t_end = {t_end!r} s is invalid: expected a positive time "
                         "in s")
    n_bytes = math.ceil(t_end / dt) * NT * 8
    if n_bytes > MAX_TELEMETRY_BYTES:
        raise ValueError(f"simulate.t_end = {t_end!r} s is invalid: at dt = {dt} s its telemetry "
                         f"would take {n_bytes / 2**30:.1f} GiB (cap "
                         f"{MAX_TELEMETRY_BYTES / 2**30:.0f} GiB): shorten t_end, raise dt, "
                         "or split the run")
    check_in_range("simulate", "initial_speed", initial_speed, SPEED_RANGE)
    n = params.driveline.n_gears
    if initial_gear is not None and not (is_integer(initial_gear) and 1 <= initial_gear <= n):
        raise ValueError(f"simulate.initial_gear = {initial_gear!r} is invalid: expected None "
                         f"or an integer 1..{n}")
    return n_sub


def simulate(params: VehicleParams, inputs: Callable[[float], Inputs], t_end: float,
             dt: float = 1e-3, control_dt: float = 1e-2, initial_speed: float = 20.0,
             initial_gear: int | None = None, mu: float | tuple[float, float, float, float] = 1.0,
             auto_shift: bool = True, actuator: bool = False) -> Telemetry:
    """Simulate one car open loop and return its :class:`Telemetry`.

    Parameters
    ----------
    params : the vehicle.
    inputs : ``inputs(t) -> Inputs``, called once per control interval (zero-order hold).
    t_end : simulated time, s, rounded up to whole physics steps (one telemetry row per
        step; it must fit in :data:`MAX_TELEMETRY_BYTES`).
    dt : physics step, s, 1e-4..1e-2.
    control_dt : input hold interval, s (a whole number of physics steps, at most 1 s).
    initial_speed : straight-line start speed, m/s, 0..150 (wheels rolling, differential
        locked).
    initial_gear : starting gear 1..n_gears; default the lowest gear below 70 % of the rev
        limit.
    mu : road friction scale, one value or one per wheel.
    auto_shift : when ``Inputs.gear`` is None, shift automatically
        (:func:`automatic_gear`); else keep the gear.
    actuator : pass p through the hydraulic actuator (first-order lag integrated exactly
        over each step and rate limit: p stays in [0, p_max] for any ``dt``; default: p
        acts directly, as in the thesis' simulations).

    Raises
    ------
    ValueError
        An option, or a field of the :class:`Inputs` that ``inputs(t)`` returns, is outside
        its physical range (|steer| <= 1 rad, 0 <= throttle <= 1, p >= 0, 0 <= brake torque
        <= ``brakes.max_torque``); the message names the field, its value, t and the range.
    """
    n_sub = _check_options(params, t_end, dt, control_dt, initial_speed, initial_gear)
    if not callable(inputs):
        raise ValueError(f"simulate.inputs = {inputs!r} is invalid: expected a function "
                         "inputs(t) -> Inputs, e.g. lambda t: Inputs(throttle=0.5)")
    try:
        mu_wheels = np.broadcast_to(np.asarray(mu, dtype=float), (4,))
    except (TypeError, ValueError):
        mu_wheels = np.full(4, np.nan)
    if not (np.isfinite(mu_wheels).all() and (mu_wheels >= 0).all()):
        raise ValueError(f"simulate.mu = {mu!r} is invalid: expected one finite road friction "
                         "scale >= 0 or one per wheel (4 values)")
    car = VehicleBatch(params, 1, dt=dt, actuator=actuator)
    gear = gear_for_speed(params, initial_speed) if initial_gear is None else initial_gear
    car.reset_car(0, initial_speed, gear)
    car.C[0, INPUT.mu11:INPUT.mu22 + 1] = mu_wheels
    ke0 = kinetic_energy(params, car.S[0], gear)
    n_steps = math.ceil(t_end / dt - 1e-9)  # the last control interval may be cut short
    n_ctrl = math.ceil(n_steps / n_sub)
    rows = np.zeros((1, n_steps, NT))
    brake_range = _brake_range(params)  # the same for every interval of this call
    for j in range(n_ctrl):
        t = j * control_dt
        inp = inputs(t)
        _check_inputs(inp, t, params, brake_range)
        if inp.gear is not None:
            car.gear[0] = inp.gear
        elif auto_shift and j > 0:
            car.gear[0] = automatic_gear(params, int(car.gear[0]), rows[0, j * n_sub - 1, TEL.We])
        car.C[0, INPUT.steer] = inp.steer
        car.C[0, INPUT.throttle] = inp.throttle
        car.C[0, INPUT.mb11:INPUT.mb22 + 1] = inp.brake
        car.C[0, INPUT.p_cmd] = inp.p
        block = rows[:, j * n_sub:(j + 1) * n_sub]
        car.advance(block.shape[1], block)
        if not car.state_is_finite()[0]:
            raise FloatingPointError(
                f"the simulation became non-finite at t = {t + control_dt:.3f} s; "
                "check the parameters (or report a bug with them)")
    s = car.S[0]
    energy = {k: float(s[getattr(STATE, f"e_{k}")]) for k in ENERGY_ACCOUNTS}
    energy["kinetic_start"] = float(ke0)
    energy["kinetic_end"] = float(kinetic_energy(params, s, int(car.gear[0])))
    return Telemetry.from_rows(rows[0], energy, int(s[STATE.n_switch]))
