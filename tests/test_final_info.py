"""The episode-end keys clutch_heat and mean_p: what they measure, in both envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env  # noqa: F401 - registers the ids
from lsdiff_env.envs.batch import FINAL_INFO_KEYS
from lsdiff_env.envs.corner import LSDiffCornerEnv


def _episode(action: float, seed: int = 0) -> dict:
    env = gym.make("LSDiffCorner-v0", reward_weights={"clutch_slip": 1.0})
    env.reset(seed=seed)
    heat = 0.0
    while True:
        _, _, term, trunc, info = env.step(np.array([action], np.float32))
        heat += -info["reward_terms"]["clutch_slip"]  # weight 1: energy / 100 kJ
        if term or trunc:
            env.close()
            return {**info, "heat_from_terms": heat * 1e5}


def test_open_differential_has_no_clutch_heat_and_zero_p() -> None:
    info = _episode(-1.0)
    assert info["mean_p"] == 0.0
    assert info["clutch_heat"] == 0.0


def test_locked_clutch_has_no_heat_and_p_near_one() -> None:
    info = _episode(1.0)
    assert 0.9 < info["mean_p"] <= 1.0  # the actuator starts at 0 and lags
    assert info["clutch_heat"] == 0.0  # held locked all the way: no slip


def test_slipping_clutch_heat_is_the_sum_of_the_clutch_term() -> None:
    info = _episode(-0.9)  # p = 5 % of p_max: the clutch slips when the inner wheel spins
    assert info["mean_p"] == pytest.approx(0.05, abs=0.005)
    assert info["clutch_heat"] > 100.0
    assert info["clutch_heat"] == pytest.approx(info["heat_from_terms"], rel=1e-9)


def test_keys_documented_and_in_the_vector_env() -> None:
    for key in FINAL_INFO_KEYS:
        assert f"``{key}``" in LSDiffCornerEnv.__doc__
    single = _episode(0.2, seed=5)
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=1)
    venv.reset(seed=5)
    while True:
        _, _, term, trunc, info = venv.step(np.full((1, 1), 0.2, np.float32))
        if term[0] or trunc[0]:
            break
    venv.close()
    for key in ("clutch_heat", "mean_p"):
        assert info[key][0] == single[key]


def test_episode_info_after_a_wrappers_time_limit_is_the_car_now() -> None:
    """The docstring's advice for a shorter TimeLimit: ``episode_info()`` then gives the
    same keys as the vector env's own "timeout" (it gave exit speed 0 and a negative
    corner time)."""
    limit, action = 200, np.zeros(1, np.float32)
    env = gym.make("LSDiffCornerExit-v0", max_episode_steps=limit)
    env.reset(seed=0)
    for _ in range(limit):
        _, _, term, trunc, _ = env.step(action)
    assert trunc and not term
    info = env.unwrapped.episode_info()
    venv = gym.make_vec("LSDiffCornerExit-v0", num_envs=1, max_episode_steps=limit)
    venv.reset(seed=0)
    for _ in range(limit):
        _, _, vterm, vtrunc, vinfo = venv.step(action[None])
    assert vtrunc[0] and vinfo["outcome"][0] == "timeout"
    assert info["outcome"] == "running"
    for key in FINAL_INFO_KEYS[1:]:
        assert info[key] == vinfo[key][0], key
    assert info["exit_speed"] > 10.0 and info["corner_time"] >= 0.0
    env.close()
    venv.close()
