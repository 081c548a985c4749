"""The road under the car: the friction scale under each wheel (compiled).

The road's friction is part of the scenario, not of the driver: the driver does not plan
for a split-friction exit or a low-grip patch, it only meets them.  :func:`road_friction`
writes the friction scale under each of the four wheels into the core's input row (columns
``INPUT.mu11`` .. ``INPUT.mu22``) from the road's columns of the scenario row
(``SCENARIO.mu``, ``SCENARIO.split_mu``, ``SCENARIO.patch_*``: :mod:`lsdiff_env.scenario.pack`
fills them, the driver's update passes them on) and the car's path frame (station s, lateral
offset e_y, heading error e_psi).
"""

from __future__ import annotations

import math

import numpy as np

from ..vehicle._jit import jit
from ..vehicle.layout import INPUT, PARAM


@jit
def road_friction(P: np.ndarray, C: np.ndarray, dirn: float, mu: float, split_mu: float,
                  s_apex: float, patch_mu: float, patch_start: float, patch_end: float,
                  s: float, e_y: float, e_psi: float) -> None:
    """Write the road friction scale under each wheel into the input row ``C``.

    Everywhere ``mu``; after the apex station ``s_apex`` (m) the inner half of the road
    (the side ``dirn``, +1 left / -1 right, the final corner turns to) at ``split_mu``
    times that (split friction: a wheel is on the inner half when its contact point is past
    the centreline); between the stations ``patch_start`` and ``patch_end`` (m) an axle
    whose contact points are on the patch gets ``patch_mu`` times that (1: no patch).
    ``P`` is the car's parameter row; ``s`` (m), ``e_y`` (m, + = left) and ``e_psi`` (rad)
    its path frame.
    """
    # --- split friction on the inner half of the road after the apex
    mu11 = mu12 = mu21 = mu22 = mu
    if split_mu < 1.0 and s > s_apex:
        ce, se = math.cos(e_psi), math.sin(e_psi)
        t1, t2, a1, a2 = P[PARAM.t1], P[PARAM.t2], P[PARAM.a1], P[PARAM.a2]
        low = mu * split_mu
        if dirn * (e_y + 0.5 * t1 * ce + a1 * se) > 0.0:
            mu11 = low
        if dirn * (e_y - 0.5 * t1 * ce + a1 * se) > 0.0:
            mu12 = low
        if dirn * (e_y + 0.5 * t2 * ce - a2 * se) > 0.0:
            mu21 = low
        if dirn * (e_y - 0.5 * t2 * ce - a2 * se) > 0.0:
            mu22 = low
    # --- a low-friction patch across the road between two stations (not in the driver's plan)
    if patch_mu < 1.0:
        if patch_start <= s + P[PARAM.a1] <= patch_end:
            mu11 *= patch_mu
            mu12 *= patch_mu
        if patch_start <= s - P[PARAM.a2] <= patch_end:
            mu21 *= patch_mu
            mu22 *= patch_mu
    C[INPUT.mu11], C[INPUT.mu12], C[INPUT.mu21], C[INPUT.mu22] = mu11, mu12, mu21, mu22
