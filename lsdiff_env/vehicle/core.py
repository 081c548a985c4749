"""The batched vehicle core: N cars as arrays, advanced by compiled kernels.

:class:`VehicleBatch` owns the arrays (layouts in :mod:`layout`) and calls
:func:`advance` (one thread) or :func:`advance_parallel` (several, for large N), whichever
is faster on the machine's load right now (:mod:`.threads`).
The single environment is the N = 1 case of the same code, so the two can never disagree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..validation import Bounds, check_in_range, is_integer
from ._jit import jit, jit_parallel, prange
from .dynamics import LOCKED, substep
from .layout import INPUT, INPUT_ROW, NT, PARAM_ROW, STATE, STATE_ROW, pack_params
from .params import VehicleParams
from .threads import KernelChooser

PARALLEL_MIN_CARS = 32  # below this many cars, thread start-up costs more than it saves


@jit
def advance(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray, gear: np.ndarray,
            n_sub: int, dt: float, tel: np.ndarray, record: bool) -> None:
    """Advance every car ``n_sub`` physics steps of ``dt`` s with inputs ``C`` held."""
    for i in range(P.shape[0]):
        for k in range(n_sub):
            substep(P[i], S[i], C[i], mode, gear, i, dt, tel, k, record)


@jit_parallel
def advance_parallel(P: np.ndarray, S: np.ndarray, C: np.ndarray, mode: np.ndarray,
                     gear: np.ndarray, n_sub: int, dt: float, tel: np.ndarray,
                     record: bool) -> None:
    """:func:`advance` with the cars spread over the available cores."""
    for i in prange(P.shape[0]):
        for k in range(n_sub):
            substep(P[i], S[i], C[i], mode, gear, i, dt, tel, k, record)


_NO_TELEMETRY = np.zeros((1, 1, NT))

#: the speed a car may be set down at (negative: rolling backwards); wider than
#: ``simulate``'s start speeds, since an environment may start a fast custom car above
#: 150 m/s
ROLLING_RANGE = Bounds(-1000.0, 1000.0, "m/s", "speed in m/s, negative rolling backwards")
#: the clutch normal force
CLUTCH_RANGE = Bounds(0.0, math.inf, "N", "clutch normal force in N")


class VehicleBatch:
    """State, parameters and inputs of N cars.

    Parameters
    ----------
    params : one :class:`VehicleParams` for all cars or a sequence of N.
    n : number of cars.
    dt : physics step, s.
    actuator : apply the hydraulic actuator lag to the commanded clutch force.
    """

    def __init__(self, params: VehicleParams | Sequence[VehicleParams], n: int = 1,
                 dt: float = 1e-3, actuator: bool = False) -> None:
        if not (isinstance(dt, float | int) and 0.0 < dt <= 0.01):
            raise ValueError(f"dt = {dt!r} is invalid: expected a physics step in (0, 0.01] s")
        if int(n) < 1:
            raise ValueError(f"n = {n!r} is invalid: expected at least one car")
        self.n = int(n)
        self.dt = float(dt)
        self.actuator = actuator
        self._advance = KernelChooser(advance, advance_parallel, self.n, PARALLEL_MIN_CARS)
        self.P = np.zeros((self.n, PARAM_ROW.size))
        self.S = np.zeros((self.n, STATE_ROW.size))
        self.C = np.zeros((self.n, INPUT_ROW.size))
        self.C[:, INPUT.mu11:INPUT.mu22 + 1] = 1.0
        self.mode = np.full(self.n, LOCKED, dtype=np.int64)
        self.gear = np.ones(self.n, dtype=np.int64)
        single = isinstance(params, VehicleParams)
        self.params: list[VehicleParams] = [params] * self.n if single else list(params)
        if len(self.params) != self.n:
            raise ValueError(f"got {len(self.params)} parameter sets for n = {self.n} cars")
        for i, prm in enumerate(self.params):
            self.set_params(i, prm)

    def set_params(self, i: int, params: VehicleParams) -> None:
        """Give car ``i`` the parameters ``params``."""
        self.params[i] = params
        self.P[i] = pack_params(params, self.actuator)

    def reset_car(self, i: int, speed: float, gear: int, p: float = 0.0) -> None:
        """Car ``i`` driving straight at ``speed`` m/s (negative: backwards), wheels rolling, in
        ``gear``; ``p`` is the clutch force in N.

        The differential starts LOCKED (equal wheel speeds, consistent with any p: the
        locked clutch torque is zero on a straight line) and the actuator at ``p``.
        """
        prm = self.params[i]
        check_in_range("reset_car", "speed", speed, ROLLING_RANGE)
        check_in_range("reset_car", "p", p, CLUTCH_RANGE)
        if not (is_integer(gear) and 1 <= gear <= prm.driveline.n_gears):
            raise ValueError(f"reset_car.gear = {gear!r} is invalid: expected an integer gear "
                             f"1..{prm.driveline.n_gears}")
        self.S[i] = 0.0
        self.S[i, STATE.u] = speed
        self.S[i, STATE.w11] = self.S[i, STATE.w12] = speed / prm.tyres.front.radius
        self.S[i, STATE.w21] = self.S[i, STATE.w22] = speed / prm.tyres.rear.radius
        self.S[i, STATE.p_act] = p
        self.S[i, STATE.gear_prev] = gear
        self.gear[i] = gear
        self.mode[i] = LOCKED
        self.C[i] = 0.0
        self.C[i, INPUT.mu11:INPUT.mu22 + 1] = 1.0

    def advance(self, n_sub: int, telemetry: np.ndarray | None = None) -> None:
        """Advance all cars ``n_sub`` physics steps with the current inputs ``C``.

        ``telemetry``, if given, is a C-contiguous float64 array of shape (N, n_sub, NT)
        and receives one row per step (the compiled kernel does not check bounds, so any
        other array is refused here).
        """
        # an exact type test first: this runs on every call (a bool's type is bool: refused)
        if (type(n_sub) is not int and not isinstance(n_sub, np.integer)) or n_sub < 1:
            raise ValueError(f"advance: n_sub = {n_sub!r} is invalid: expected an integer "
                             f"number of physics steps >= 1")
        record = telemetry is not None
        if record and not (isinstance(telemetry, np.ndarray)
                           and telemetry.shape == (self.n, n_sub, NT)
                           and telemetry.dtype == np.float64
                           and telemetry.flags.c_contiguous and telemetry.flags.writeable):
            got = (f"{telemetry.dtype} {telemetry.shape}" if isinstance(telemetry, np.ndarray)
                   else type(telemetry).__name__)
            raise ValueError(f"advance: telemetry is {got}: expected a writeable C-contiguous "
                             f"float64 array of shape ({self.n}, {n_sub}, {NT}), e.g. "
                             f"np.zeros((n, n_sub, NT))")
        tel = telemetry if record else _NO_TELEMETRY
        self._advance(self.P, self.S, self.C, self.mode, self.gear, int(n_sub), self.dt, tel,
                      record)

    def state_is_finite(self) -> np.ndarray:
        """Boolean (N,) mask of cars whose state holds no NaN or inf."""
        return np.isfinite(self.S).all(axis=1)
