"""Property-based fuzzing (hypothesis): valid vehicles near each preset, scenario options
inside their documented ranges and adversarial action sequences never give a non-finite
or out-of-space observation, a non-finite reward or an exception."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lsdiff_env
from lsdiff_env.envs.corner import LSDiffCornerEnv

STEPS = 150  # control steps per example: past the braking point of most scenarios (3 s)
FUZZ = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])
SCALE = st.floats(0.9, 1.1)


def _policy(kind: str, rng: np.random.Generator, k: int, level: float) -> float:
    if kind == "random":
        return float(rng.uniform(-1.2, 1.2))
    if kind == "bang_bang":
        return 1.0 if (k // 7) % 2 else -1.0
    if kind == "chatter":  # the largest change the action space allows, every step
        return 1.0 if k % 2 else -1.0
    return level


def _check_episode(env: gym.Env, seed: int, kind: str = "random", level: float = 0.0,
                   steps: int = STEPS) -> None:
    space = env.observation_space
    obs, _ = env.reset(seed=seed)
    assert space.contains(obs)
    rng = np.random.default_rng(seed)
    for k in range(steps):
        obs, r, term, trunc, info = env.step(np.array([_policy(kind, rng, k, level)],
                                                      np.float32))
        assert obs.dtype == np.float32 and np.isfinite(obs).all() and space.contains(obs), k
        assert math.isfinite(r), k
        assert all(math.isfinite(v) for v in info["reward_terms"].values()), k
        if term or trunc:
            assert info["outcome"] in ("exit", "spin", "off_track", "stalled", "timeout")
            assert math.isfinite(info["exit_speed"])
            obs, _ = env.reset()


@st.composite
def vehicles(draw: st.DrawFn) -> lsdiff_env.VehicleParams:
    """A preset with its mass, inertia, centre of gravity, roll stiffness split, tyre grip,
    drag, engine torque, final drive and clutch (both capacities together) scaled by
    0.9-1.1."""
    p = lsdiff_env.get_preset(draw(st.sampled_from(sorted(lsdiff_env.PRESETS))))
    c, d, dl = p.chassis, p.differential, p.driveline
    torque, clutch = draw(SCALE), draw(SCALE)
    tyres = dataclasses.replace(
        p.tyres, front=dataclasses.replace(p.tyres.front, q2=p.tyres.front.q2 * draw(SCALE)),
        rear=dataclasses.replace(p.tyres.rear, q2=p.tyres.rear.q2 * draw(SCALE)))
    return dataclasses.replace(
        p, tyres=tyres,
        chassis=dataclasses.replace(c, m=c.m * draw(SCALE), a1=c.a1 * draw(SCALE),
                                    a2=c.a2 * draw(SCALE), h=c.h * draw(SCALE),
                                    k_phi1=c.k_phi1 * draw(SCALE)),
        aero=dataclasses.replace(p.aero, cx=p.aero.cx * draw(SCALE)),
        driveline=dataclasses.replace(
            dl, engine_torque=tuple(t * torque for t in dl.engine_torque),
            final_drive=dl.final_drive * draw(SCALE)),
        # both clutch capacities scaled together: the static one stays above the kinetic
        differential=dataclasses.replace(d, p_max=d.p_max * draw(SCALE),
                                         kc=d.kc * clutch, ks=d.ks * clutch,
                                         actuator_tau=d.actuator_tau * draw(SCALE)))


@FUZZ
@given(vehicle=vehicles(), seed=st.integers(0, 2**31 - 1))
def test_vehicles_near_each_preset(vehicle, seed):
    _check_episode(LSDiffCornerEnv(vehicle=vehicle), seed)


def _range(lo: float, hi: float) -> st.SearchStrategy:
    """A fixed value or a (low, high) pair inside [lo, hi]."""
    fixed = st.floats(lo, hi)
    pair = st.tuples(fixed, fixed).map(lambda t: (min(t), max(t)))
    return st.one_of(fixed, pair)


@st.composite
def scenario_options(draw: st.DrawFn) -> dict:
    radius = draw(st.floats(12.0, 300.0))
    opts = {
        "vehicle": draw(st.sampled_from(sorted(lsdiff_env.PRESETS))),
        "radius": radius,
        "turn_angle": draw(_range(0.05, math.pi)),
        "direction": draw(st.sampled_from(["left", "right", "random"])),
        "mu": draw(_range(0.3, 1.5)),
        "entry_speed_factor": draw(_range(1.0, 2.0)),
        "aggressiveness": draw(_range(0.7, 1.0)),
        "track_width": draw(st.floats(4.0, min(40.0, 1.5 * radius))),
        "clothoid_share": draw(st.floats(0.0, 0.9)),
        "split_mu": draw(st.floats(0.3, 1.0)),
        "actuator_tau": draw(_range(1e-3, 0.5)),
        "actuator_rate": draw(_range(1e3, 1e7)),
        "sensor_noise": draw(_range(0.0, 0.3)),
    }
    opts["control_hz"], opts["physics_dt"] = draw(st.sampled_from(
        [(50.0, 1e-3), (100.0, 1e-3), (20.0, 2e-3), (10.0, 5e-3)]))
    return opts


@FUZZ
@given(opts=scenario_options(), seed=st.integers(0, 2**31 - 1))
def test_scenario_options_inside_their_ranges(opts, seed):
    _check_episode(LSDiffCornerEnv(**opts), seed)


@FUZZ
@given(env_id=st.sampled_from(["LSDiffCorner-v0", "LSDiffHairpin-v0", "LSDiffF1Corner-v0",
                               "LSDiffWetCorner-v0", "LSDiffSplitExit-v0"]),
       kind=st.sampled_from(["random", "bang_bang", "chatter", "constant"]),
       level=st.floats(-5.0, 5.0), seed=st.integers(0, 2**31 - 1))
def test_action_sequences(env_id, kind, level, seed):
    _check_episode(gym.make(env_id), seed, kind, level, steps=400)
