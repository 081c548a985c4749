"""What the renderer draws of one lane of a :class:`CornerBatch`: the road and a frame.

Shared by the single and the vector environment so that both draw the same picture.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..scenario.driver import DRIVER
from ..scenario.track import DS, ROAD
from ..vehicle.dynamics import combined_slips
from ..vehicle.layout import INPUT, PARAM, STATE
from ..vehicle.modes import DiffMode
from .batch import CornerBatch
from .render import TrackDrawing


def track_drawing(batch: CornerBatch, lane: int) -> TrackDrawing:
    """The road of ``lane``'s current episode: centreline, half width and exit line."""
    sc = batch.scenarios[lane]
    if sc is None:
        raise ValueError(f"lane {lane} has no episode yet: call reset() first")
    n = int(batch.NPTS[lane])
    tab = batch.TR[lane, :n]
    j = min(int(sc.geometry.stations()["s_exit"] / DS), n - 1)
    x, y, h = tab[j, ROAD.x], tab[j, ROAD.y], tab[j, ROAD.heading]
    hw = sc.geometry.half_width
    nx, ny = -math.sin(h) * hw, math.cos(h) * hw
    return TrackDrawing(centre_xy=tab[:, [ROAD.x, ROAD.y]].copy(), half_width=hw,
                        exit_line=((x - nx, y - ny), (x + nx, y + ny)))


def frame(batch: CornerBatch, lane: int, trace: Iterable[tuple[float, float]]) -> dict[str, Any]:
    """The renderer's frame dict (see :mod:`.render`) of ``lane`` now, with its ``trace``
    of past positions (m): pose, steer, wheel slips and the HUD."""
    vb = batch.vehicle
    st, c, p = vb.S[lane], vb.C[lane], vb.P[lane]
    ch = vb.params[lane].chassis
    mode = DiffMode(int(vb.mode[lane]))
    pact = st[STATE.p_act]
    tf_max = (p[PARAM.ks] if mode == DiffMode.LOCKED else p[PARAM.kc]) * pact
    tf_ratio = abs(st[STATE.tf]) / tf_max if tf_max > 1e-9 else 0.0
    slips = np.zeros(4)
    combined_slips(p, st, c[INPUT.steer], slips)
    hud = {
        "speed": f"{math.hypot(st[STATE.u], st[STATE.v]) * 3.6:5.1f} km/h",
        "gear": str(int(vb.gear[lane])), "p": f"{pact / 1000:5.2f} kN",
        "|Tf|/Tf_max": f"{tf_ratio:4.2f}", "diff": mode.name,
        "throttle/brake": f"{c[INPUT.throttle]:4.2f} / {batch.D[lane, DRIVER.pedal]:4.2f}",
        "steer": f"{math.degrees(c[INPUT.steer]):5.1f} deg", "phase": batch.phase_name(lane),
    }
    return {"x": st[STATE.x], "y": st[STATE.y], "psi": st[STATE.psi], "wheel_slip": slips.tolist(),
            "steer": c[INPUT.steer], "trace": np.array(list(trace), dtype=float).reshape(-1, 2),
            "hud": hud, "car_length": ch.l + 1.6, "car_width": max(ch.t1, ch.t2) + 0.2,
            "wheelbase": ch.l}
