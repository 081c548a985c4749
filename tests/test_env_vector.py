"""Native vector env and the stable-baselines3 adapter."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from lane_checks import assert_lanes_equal_single_envs

from lsdiff_env.envs import LSDiffCornerVectorEnv
from lsdiff_env.envs.registration import VARIANTS  # noqa: F401

N = 3
STEPS = 700  # long enough for every lane to finish an episode and autoreset


def _actions(steps, n, seed=0):
    return np.random.default_rng(seed).uniform(-1.2, 1.2, size=(steps, n, 1)).astype(np.float32)


def test_make_vec_uses_the_native_vector_env():
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=2)
    assert isinstance(venv.unwrapped, LSDiffCornerVectorEnv)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.unwrapped.max_episode_steps == 1500


def test_vector_lanes_equal_single_envs_bit_for_bit():
    """Lane i seeded seed + i == a single env seeded seed + i, across autoresets."""
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=N, sensor_noise=0.02)
    singles = {i: gym.make("LSDiffCorner-v0", sensor_noise=0.02) for i in range(N)}
    run = assert_lanes_equal_single_envs(venv, singles, _actions(STEPS, N), seed=10)
    # every lane went through at least one autoreset
    assert {i for i, n in run.resets.items() if n > 0} == set(range(N)), run


def test_lanes_equal_single_envs_with_reset_options_and_a_time_limit():
    """reset(options) applies to the episode it starts only (an autoreset, like a plain
    reset(), starts from the constructor's options); truncation as gymnasium's TimeLimit;
    every reward term equal."""
    limit, steps = 120, 400
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=N, max_episode_steps=limit)
    singles = {i: gym.make("LSDiffCorner-v0", max_episode_steps=limit) for i in range(N)}
    run = assert_lanes_equal_single_envs(venv, singles, _actions(steps, N, seed=1), seed=20,
                                         options={"radius": 25.0})
    radii = [sc.geometry.radius for sc in venv.unwrapped.batch.scenarios]
    assert all(run.truncations[i] >= 1 for i in range(N)), run  # every lane hit the limit
    assert all(r != 25.0 for r in radii)  # later episodes: 30-70 m


def test_vector_render_gives_every_lane_and_follows_it_into_its_next_episode():
    pytest.importorskip("pygame")
    venv = LSDiffCornerVectorEnv(num_envs=2, render_mode="rgb_array", max_episode_steps=60)
    venv.reset(seed=0)
    first = venv.render()
    # Gymnasium's vector contract: one frame per lane (it was lane 0's frame alone)
    assert isinstance(first, tuple) and len(first) == 2
    assert first[0].dtype == np.uint8 and first[0].ndim == 3 and first[0].shape[2] == 3
    assert not np.array_equal(first[0], first[1])  # two roads, two cars
    for _ in range(62):  # the lanes truncate at 60 and autoreset on the next step
        venv.step(np.zeros((2, 1), np.float32))
    second = venv.render()
    assert [f.shape for f in second] == [f.shape for f in first]
    assert all(d is s for d, s in zip(venv._drawn, venv.batch.scenarios, strict=True))
    assert [len(t) for t in venv._traces] == [2, 2]  # restarted with the episode
    venv.close()
    with pytest.raises(gym.error.ResetNeeded):
        LSDiffCornerVectorEnv(num_envs=2).step(np.zeros((2, 1), np.float32))


def test_first_reset_must_start_every_lane():
    venv = LSDiffCornerVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match="first reset"):
        venv.reset(seed=0, options={"reset_mask": [True, False]})
    venv.reset(seed=0)
    obs, _ = venv.reset(seed=1, options={"reset_mask": [True, False]})  # later: fine
    assert np.isfinite(obs).all()


def test_same_step_autoreset_reports_final_obs():
    venv = LSDiffCornerVectorEnv(num_envs=2, autoreset_mode="SameStep")
    venv.reset(seed=0)
    for _ in range(STEPS):
        obs, r, term, trunc, info = venv.step(np.zeros((2, 1), np.float32))
        if (term | trunc).any():
            i = int(np.flatnonzero(term | trunc)[0])
            assert info["_final_obs"][i] and info["final_obs"][i].shape == obs[i].shape
            assert not np.array_equal(info["final_obs"][i], obs[i])
            assert info["final_info"]["outcome"][i] in {"exit", "spin", "off_track", "stalled"}
            return
    pytest.fail("no episode ended")


def test_sb3_adapter_terminal_observation_and_ppo():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.vec_env import make_sb3_vec_env

    venv = make_sb3_vec_env("LSDiffCorner-v0", n_envs=2, seed=0)
    obs = venv.reset()
    assert obs.shape == (2, 23)
    seen = False
    for _ in range(STEPS):
        obs, rew, dones, infos = venv.step(np.zeros((2, 1), np.float32))
        if dones.any():
            i = int(np.flatnonzero(dones)[0])
            assert infos[i]["terminal_observation"].shape == (23,)
            assert "TimeLimit.truncated" in infos[i] and "outcome" in infos[i]
            seen = True
            break
    assert seen
    model = PPO("MlpPolicy", VecMonitor(venv), n_steps=32, batch_size=32, n_epochs=1,
                seed=0, device="cpu")
    model.learn(64)


def test_parallel_kernel_lanes_equal_single_envs(parallel_kernels):
    """N >= 32 runs the prange kernel (forced on 2 threads): still bit for bit equal to
    single envs."""
    n, steps = 32, 120
    venv = LSDiffCornerVectorEnv(num_envs=n, **VARIANTS["LSDiffCorner-v0"])  # the mix
    assert venv.batch._kernel.threads == parallel_kernels
    singles = {i: gym.make("LSDiffCorner-v0") for i in range(n)}
    assert_lanes_equal_single_envs(venv, singles, _actions(steps, n, seed=1), seed=0)


def _kind(value: object) -> str:
    """The numpy kind of a value: "f" float, "i" int, "U" str, "b" bool, "dict"."""
    if isinstance(value, dict):
        return "dict"
    if isinstance(value, str):
        return "U"
    return np.asarray(value).dtype.kind


def test_single_and_vector_info_have_the_same_keys_and_types():
    """Every ``info`` of a vector lane has the single env's keys (besides the ``_key``
    masks), each lane's entry of the single env's type (``phase`` an int index into
    ``PHASES``) and value, at reset, every step and the last one (a timeout)."""
    from lsdiff_env.scenario import PHASES

    limit = 40
    env = gym.make("LSDiffCornerExit-v0").unwrapped
    venv = LSDiffCornerVectorEnv(num_envs=1, max_episode_steps=limit)
    _, info = env.reset(seed=3)
    env.batch.set_time_limit(0, limit)  # the same time limit, decided by the kernel in both
    _, vinfo = venv.reset(seed=3)
    assert set(info) == {k for k in vinfo if not k.startswith("_")} == {"scenario"}
    assert vinfo["scenario"][0] == info["scenario"]
    action = np.zeros(1, np.float32)
    for k in range(limit):
        _, _, term, trunc, info = env.step(action)
        _, _, vterm, vtrunc, vinfo = venv.step(action[None])
        assert (term, trunc) == (vterm[0], vtrunc[0]), k
        assert set(info) == {key for key in vinfo if not key.startswith("_")}, k
        assert all(vinfo["_" + key][0] for key in info), k
        assert isinstance(info["phase"], int) and vinfo["phase"].dtype == np.int64
        assert 0 <= info["phase"] < len(PHASES)
        for key, value in info.items():
            lane = vinfo[key][0] if key != "reward_terms" else {
                name: v[0] for name, v in vinfo[key].items()}
            assert _kind(value) == _kind(lane), (k, key)
            if key == "reward_terms":
                assert value.keys() == lane.keys()
                assert all(_kind(v) == "f" for v in value.values())
            assert value == lane or (value != value and lane != lane), (k, key)
        if term or trunc:
            break
    assert trunc and info["outcome"] == "timeout" and k == limit - 1
    env.close()
    venv.close()
