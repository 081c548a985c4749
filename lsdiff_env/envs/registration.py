"""Gymnasium ids of the cornering environments, registered when ``lsdiff_env`` is imported.

Gymnasium 1.x has no plugin entry points, so ``lsdiff_env/__init__.py`` calls
:func:`register_envs`; ``gym.make("lsdiff_env:LSDiffCorner-v0")`` imports the package first
and so works in fresh (spawn-started) processes too.
"""

from __future__ import annotations

import math
from typing import Any

from gymnasium.envs.registration import register, registry

ENTRY_POINT = "lsdiff_env.envs.corner:LSDiffCornerEnv"
VECTOR_ENTRY_POINT = "lsdiff_env.envs.vector:LSDiffCornerVectorEnv"
MAX_EPISODE_SECONDS = 30.0  # simulated time before a timeout: every scenario ends well before


def episode_steps(control_hz: float) -> int:
    """The episode limit :data:`MAX_EPISODE_SECONDS` in control steps at ``control_hz`` Hz
    (1500 at the default 50 Hz)."""
    return max(1, round(MAX_EPISODE_SECONDS * control_hz))

#: id -> keyword arguments that make the variant (on top of the defaults)
VARIANTS: dict[str, dict[str, Any]] = {
    # the default scenario: sports car, 90 deg, R 30-70 m, mu 0.7-1.0, random direction
    "LSDiffCorner-v0": {},
    # a tight 180 deg hairpin: low speed, high yaw rate, the inner rear wheel unloads
    "LSDiffHairpin-v0": {"radius": (12.0, 20.0), "turn_angle": math.pi,
                         "entry_speed_factor": (1.4, 1.8)},
    # chapter 4's F1-like car in a fast corner with downforce
    "LSDiffF1Corner-v0": {"vehicle": "f1", "radius": (50.0, 90.0), "mu": (0.85, 1.0),
                          "turn_angle": (math.pi / 3, math.pi / 2), "track_width": 14.0,
                          # the driver's grip estimate ignores lateral load transfer, which
                          # flatters the F1 car most: at the default 0.92-0.98 one car in
                          # seven ran off whatever the differential; 0.88-0.94 finishes ~97 %
                          "aggressiveness": (0.88, 0.94),
                          # its slicks work at larger sideslip: the default counter-steer
                          # (from 0.03 rad) steers it out of the corner
                          "driver": {"countersteer": 0.0}},
    # a wet road
    "LSDiffWetCorner-v0": {"mu": (0.45, 0.65)},
    # a split-friction exit: the inner half of the road after the apex at half the friction
    "LSDiffSplitExit-v0": {"mu": (0.8, 1.0), "split_mu": 0.5},
}


def register_envs() -> None:
    """Register every id of :data:`VARIANTS` (idempotent) with the native
    ``vector_entry_point``.

    No ``max_episode_steps`` is registered: a step count would mean a different time at
    each ``control_hz``.  The environments truncate themselves after
    :data:`MAX_EPISODE_SECONDS` of simulated time (:func:`episode_steps`); a
    ``max_episode_steps`` given to ``gym.make`` adds Gymnasium's ``TimeLimit`` on top.
    """
    for env_id, kwargs in VARIANTS.items():
        if env_id in registry:
            continue
        register(id=env_id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                 kwargs=dict(kwargs))
