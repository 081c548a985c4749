"""Engine map and gearbox of the rigid driveline [thesis 4.17-4.20, 4.29]."""

from __future__ import annotations

import numpy as np

from ..validation import check_number
from ._jit import jit
from .layout import PARAM
from .params import VehicleParams


@jit
def overall_ratio(P: np.ndarray, gear: int) -> float:
    """tau = Wc / We for ``gear`` (1-based, clipped to the gearbox) [4.17]."""
    n = int(P[PARAM.ngear])
    g = min(max(gear, 1), n)
    return 1.0 / (P[PARAM.gear + g - 1] * P[PARAM.final])


@jit
def engine_torque(P: np.ndarray, we: float, throttle: float) -> float:
    """Engine torque Te (N m) at engine speed ``we`` (rad/s) and throttle 0..1.

    ``throttle * T_full(We) - (1 - throttle) * T_drag(We)``: the full-throttle curve is
    interpolated linearly in the map (flat outside it); the closed-throttle drag
    ``drag_torque0 + drag_coeff We`` is friction, so it fades to zero as We -> 0 below idle
    (it never spins the engine backwards).  Above the rev limit the fuel is cut.
    """
    n = int(P[PARAM.nmap])
    if we <= P[PARAM.map_w]:
        full = P[PARAM.map_t]
    elif we >= P[PARAM.map_w + n - 1]:
        full = P[PARAM.map_t + n - 1]
    else:
        k = 1
        while P[PARAM.map_w + k] < we:
            k += 1
        w0 = P[PARAM.map_w + k - 1]
        t0 = P[PARAM.map_t + k - 1]
        full = t0 + (P[PARAM.map_t + k] - t0) * (we - w0) / (P[PARAM.map_w + k] - w0)
    drag = (P[PARAM.drag0] + P[PARAM.dragc] * abs(we)) * min(max(we, 0.0) / P[PARAM.idle], 1.0)
    if we > P[PARAM.revlim]:
        return -drag
    return throttle * full - (1.0 - throttle) * drag


def gear_for_speed(params: VehicleParams, speed: float, rev_share: float = 0.7) -> int:
    """Lowest gear whose engine speed at road ``speed`` (m/s) stays below
    ``rev_share`` of the rev limit (wheels rolling without slip): the starting gear."""
    check_number("gear_for_speed", "speed", speed, "m/s")
    d = params.driveline
    w_wheel = speed / params.tyres.rear.radius
    for gear in range(1, d.n_gears + 1):
        if w_wheel / d.tau(gear) <= rev_share * d.rev_limit:
            return gear
    return d.n_gears


_PLAIN_FLOATS = frozenset({float, np.float64})


def automatic_gear(params: VehicleParams, gear: int, we: float, up_share: float = 0.95,
                   down_share: float = 0.45) -> int:
    """Gear after a simple automatic shift rule: up above ``up_share`` of the rev limit,
    down when the engine would stay below ``up_share`` after the downshift and is now under
    ``down_share`` of it.  ``we`` is the engine speed in rad/s."""
    if type(we) not in _PLAIN_FLOATS or we - we != 0.0:  # else: a finite float, no more to check
        check_number("automatic_gear", "we", we, "rad/s")
    d = params.driveline
    if we > up_share * d.rev_limit and gear < d.n_gears:
        return gear + 1
    if gear > 1 and we < down_share * d.rev_limit:
        we_down = we * d.tau(gear) / d.tau(gear - 1)
        if we_down < up_share * d.rev_limit:
            return gear - 1
    return gear
