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

#: the road driver of the gt-car stability tests: floors it (asks 3x the drive its grip
#: estimate allows) and catches a slide late and little (reflex lag 0.2 s, a quarter of the
#: sideslip lift gain, a third of the counter-steer)
ROAD_DRIVER: dict[str, float] = {"overask": 3.0, "lift_gain_beta": 2.0, "lift_lag": 0.2,
                                 "countersteer": 0.3}

#: the friction range of the wet-road tests
WET_MU: tuple[float, float] = (0.45, 0.65)
#: the ISO 9816 power-off reaction of the lift-off tests: accelerating out of the corner,
#: the driver lifts off at once 0.8-1.6 s after the apex, for 0.4-0.8 s, then squeezes the
#: throttle again
LIFT_OFF: dict[str, tuple[float, float]] = {"liftoff_delay": (0.8, 1.6),
                                            "liftoff_time": (0.4, 0.8)}

#: id -> keyword arguments that make the variant (on top of the defaults)
VARIANTS: dict[str, dict[str, Any]] = {
    # exit traction: the sports car in a 90 deg corner, R 30-70 m, mu 0.7-1.0, random
    # direction (the options' defaults; LSDiffCorner-v0 before the scenario mix)
    "LSDiffCornerExit-v0": {},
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
    "LSDiffWetCorner-v0": {"mu": WET_MU},
    # a split-friction exit: the inner half of the road after the apex at half the friction
    "LSDiffSplitExit-v0": {"mu": (0.8, 1.0), "split_mu": 0.5},
    # an S-bend (a chicane taken fast): a left-right (or right-left) pair, the second
    # corner the wider one, so the driver accelerates out of the first through the change
    # of direction, where a locked axle's yaw moment resists the new turn (section 2.2)
    "LSDiffChicane-v0": {"radius": (25.0, 45.0), "turn_angle": (0.8, 1.2),
                         "second_radius": (40.0, 80.0), "second_turn_angle": (0.8, 1.2),
                         "link_length": (0.0, 15.0)},
    # the ISO 9816 power-off reaction in a turn (LIFT_OFF)
    "LSDiffLiftOff-v0": {"driver": dict(LIFT_OFF)},
    # a wet or oily patch across the road on the exit (friction x 0.5-0.75 over 5-15 m,
    # 25-60 m after the apex): not in the driver's plan, not in the observation
    "LSDiffLowGripPatch-v0": {"patch_mu": (0.5, 0.75), "patch_at": (25.0, 60.0),
                              "patch_length": (5.0, 15.0)},
    # power-on oversteer on a damp road: the gt car (more torque than its tyres carry) and
    # the road driver (ROAD_DRIVER): an open inner wheel that spins loses its side force
    # and the tail steps out; the differential is the stability aid
    "LSDiffPowerOversteer-v0": {"vehicle": "gt", "mu": (0.55, 0.8), "driver": dict(ROAD_DRIVER)},
    # mu-split traction out of a bend (the traction test of every locking differential,
    # here in a corner): the same gt car and road driver on a dry-to-damp road whose inner
    # half after the apex has half the friction; the inner wheel on the slippery half
    # spins open, and a locked axle's drive on the outer wheel yaws the car into the turn
    "LSDiffPowerSplit-v0": {"vehicle": "gt", "mu": (0.7, 0.9), "split_mu": 0.5,
                            "driver": dict(ROAD_DRIVER)},
    # an S-bend on a damp road taken on the power, the same gt car and road driver: the
    # change of direction under drive, where a locked axle first resists the new turn and
    # then, with the new inner wheel spinning, throws the tail out
    "LSDiffPowerChicane-v0": {"vehicle": "gt", "mu": (0.55, 0.8), "driver": dict(ROAD_DRIVER),
                              "radius": (25.0, 45.0), "turn_angle": (0.8, 1.2),
                              "second_radius": (40.0, 80.0),
                              "second_turn_angle": (0.8, 1.2), "link_length": (0.0, 15.0)},
    # the ISO 9816 power-off reaction on a wet road, the same gt car and road driver: the
    # lift-off mid-exit loads the front and lightens the rear (lift-off oversteer, where a
    # locked axle's yaw moment changes sign with the drive), then the driver floors it
    # again with the car still yawing, where an open inner wheel spins up and a locked
    # axle pushes the tail out
    "LSDiffPowerLiftOff-v0": {"vehicle": "gt", "mu": WET_MU,
                              "driver": {**ROAD_DRIVER, **LIFT_OFF}},
}
#: ids outside the flagship's mix: the F1 car keeps its own id, and the three gt-car
#: stability tests in which every fixed rule crashes one car in eight or more stay out, so
#: that the flagship remains a corner a credible driver finishes (open, locked and the phase
#: rule at least 90 % of episodes)
OUTSIDE_THE_MIX: tuple[str, ...] = ("LSDiffF1Corner-v0", "LSDiffPowerSplit-v0",
                                    "LSDiffPowerChicane-v0", "LSDiffPowerLiftOff-v0")
#: the slices of the flagship: every other scenario
FLAGSHIP_SLICES: tuple[str, ...] = tuple(k for k in VARIANTS if k not in OUTSIDE_THE_MIX)
#: the flagship draws one of its slices per episode, so a controller must handle them all
VARIANTS = {"LSDiffCorner-v0": {"mix": tuple(VARIANTS[k] for k in FLAGSHIP_SLICES)},
            **VARIANTS}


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
