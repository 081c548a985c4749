"""Gymnasium interface of LSDiffCorner-v0: checks, seeding, pickling, errors, variants."""

import math
import multiprocessing as mp
import pickle

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env
from lsdiff_env.envs import OBS_NAMES, TERM_NAMES, VARIANTS, LSDiffCornerEnv
from lsdiff_env.scenario.driver import DriverParams

FINAL_KEYS = {"outcome", "exit_speed", "corner_time", "max_abs_beta", "yaw_rate_rms_error"}


def _rollout(env, seed, action=0.0, n=None):
    obs, info = env.reset(seed=seed)
    out = [obs]
    k = 0
    while True:
        obs, r, term, trunc, info = env.step(np.array([action], dtype=np.float32))
        out.append(obs)
        k += 1
        if term or trunc or (n is not None and k >= n):
            return np.array(out), info


def test_gymnasium_and_sb3_check_env():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("LSDiffCorner-v0")
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)


def test_spaces_names_and_attributes():
    env = gym.make("LSDiffCorner-v0").unwrapped
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low))
    assert len(env.obs_names) == env.observation_space.shape[0] == len(set(OBS_NAMES))
    assert env.dt == pytest.approx(0.02) and env.physics_dt == pytest.approx(1e-3)
    assert env.metadata["render_fps"] == 50
    assert gym.make("LSDiffCorner-v0", control_hz=25).unwrapped.metadata["render_fps"] == 25


def test_episode_ends_with_final_info_and_reward_terms():
    env = gym.make("LSDiffCorner-v0")
    obs, info = env.reset(seed=3)
    assert "scenario" in info
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert env.observation_space.contains(obs)
        assert set(info["reward_terms"]) == set(TERM_NAMES)
        assert r == pytest.approx(sum(info["reward_terms"].values()))
        total += r
        if term or trunc:
            break
    assert FINAL_KEYS <= set(info)
    assert info["outcome"] in {"exit", "spin", "off_track", "stalled", "timeout"}
    assert info["exit_speed"] > 2.0 and info["corner_time"] > 0.0


def test_seeding_is_reproducible_and_leaves_global_rng_alone():
    env = gym.make("LSDiffCorner-v0", sensor_noise=0.01)
    state = np.random.get_state()[1].copy()
    a, _ = _rollout(env, 7, n=80)
    b, _ = _rollout(env, 7, n=80)
    c, _ = _rollout(env, 8, n=80)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], c[0])
    assert np.array_equal(state, np.random.get_state()[1])


def test_pickle_round_trip_gives_the_same_env():
    env = gym.make("LSDiffCorner-v0", radius=45.0, mu=0.8).unwrapped
    clone = pickle.loads(pickle.dumps(env))
    assert isinstance(clone, LSDiffCornerEnv) and clone.config == env.config
    assert np.array_equal(_rollout(env, 1, n=50)[0], _rollout(clone, 1, n=50)[0])


def _spawn_worker(q):
    import gymnasium as gym
    import numpy as np

    env = gym.make("lsdiff_env:LSDiffCorner-v0")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(1, np.float32))
    q.put(obs.shape)


def test_make_with_module_prefix_in_spawn_subprocess():
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_spawn_worker, args=(q,))
    p.start()
    p.join(120)
    assert p.exitcode == 0
    assert q.get(timeout=5) == (len(OBS_NAMES),)


@pytest.mark.parametrize("env_id", list(VARIANTS))
def test_every_variant_registered_and_runs(env_id):
    env = gym.make(env_id)
    assert env.spec.vector_entry_point
    _, info = env.reset(seed=0)
    for _ in range(20):
        obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(r)


def test_out_of_range_actions_are_clipped():
    env = gym.make("LSDiffCorner-v0").unwrapped
    a, _ = _rollout(env, 2, action=5.0, n=30)
    b, _ = _rollout(env, 2, action=1.0, n=30)
    assert np.array_equal(a, b)


def test_reset_options_applied_for_one_episode():
    env = gym.make("LSDiffCorner-v0").unwrapped
    _, info = env.reset(seed=0, options={"radius": 25.0, "direction": "right", "mu": 0.6})
    assert info["scenario"]["radius"] == 25.0 and info["scenario"]["direction"] == "right"
    _, info = env.reset()
    assert 30.0 <= info["scenario"]["radius"] <= 70.0


def test_timeout_reports_outcome():
    """An id registered with a short ``max_episode_steps``: the env knows its last step
    and reports "timeout" there.  The id is removed again: the registry is global."""
    assert "LSDiffCornerShort-v0" not in gym.registry
    gym.register("LSDiffCornerShort-v0", entry_point="lsdiff_env.envs.corner:LSDiffCornerEnv",
                 max_episode_steps=10)
    try:
        env = gym.make("LSDiffCornerShort-v0")
        env.reset(seed=0)
        for _ in range(10):
            *_, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert trunc and not term and info["outcome"] == "timeout"
    finally:
        del gym.registry["LSDiffCornerShort-v0"]
    assert "LSDiffCornerShort-v0" not in gym.registry


def test_rgb_array_render():
    pytest.importorskip("pygame")
    env = gym.make("LSDiffCorner-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(1, np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0
    env.close()


def test_package_import_registers_ids():
    assert "LSDiffCorner-v0" in gym.registry
    assert lsdiff_env.envs.LSDiffCornerEnv is LSDiffCornerEnv


def test_a_non_finite_state_raises_instead_of_ending_as_an_outcome():
    env = gym.make("LSDiffCorner-v0")
    env.reset(seed=0)
    env.unwrapped.batch.vehicle.S[0, 1] = float("nan")  # corrupt v: a stand-in for a bug
    with pytest.raises(FloatingPointError, match="non-finite"):
        env.step(np.zeros(1, np.float32))


def test_rgb_array_frames_record_with_gymnasium_record_video(tmp_path):
    pytest.importorskip("pygame")
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "videos"
    env = RecordVideo(gym.make("LSDiffCorner-v0", render_mode="rgb_array"), str(folder),
                      step_trigger=lambda step: step == 0, video_length=40,
                      disable_logger=True)
    assert env.metadata["render_fps"] == 50  # the control rate: the video runs in real time
    env.reset(seed=0)
    for _ in range(45):
        env.step(np.zeros(1, np.float32))
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_actuator_noise_and_driver_options_take_ranges_drawn_per_episode():
    from lsdiff_env.envs.config import CornerConfig
    from lsdiff_env.scenario.draw import draw_scenario

    cfg = CornerConfig(actuator_tau=(0.01, 0.08), actuator_rate=(1e5, 3e5),
                       sensor_noise=(0.0, 0.05), driver={"overask": (1.5, 2.5), "lift_lag": 0.1})
    a = [draw_scenario(np.random.default_rng(s), cfg) for s in range(20)]
    b = [draw_scenario(np.random.default_rng(s), cfg) for s in range(20)]
    taus = [sc.actuator_tau for sc in a]
    assert taus == [sc.actuator_tau for sc in b]  # reproducible from the seed
    assert 0.01 <= min(taus) < max(taus) <= 0.08
    asks = [sc.driver.overask for sc in a]
    assert 1.5 <= min(asks) < max(asks) <= 2.5 and all(sc.driver.lift_lag == 0.1 for sc in a)
    # fixed options draw nothing: the corner of a seed is the same with or without ranges
    plain = draw_scenario(np.random.default_rng(3), CornerConfig())
    assert plain.geometry == a[3].geometry and plain.mu == a[3].mu
    # the env draws them per episode from its seed, inside the ranges, and uses them
    env = gym.make("LSDiffCorner-v0", actuator_tau=(0.01, 0.08), sensor_noise=(0.0, 0.02))
    drawn = []
    for seed in (1, 2, 3):
        env.reset(seed=seed)
        env.step(np.zeros(1, np.float32))
        batch = env.unwrapped.batch
        sc = batch.scenarios[0]
        assert 0.01 <= sc.actuator_tau <= 0.08 and 0.0 <= sc.sensor_noise <= 0.02
        assert batch.noise_std[0] == sc.sensor_noise
        drawn.append((sc.actuator_tau, sc.sensor_noise))
    assert len({tau for tau, _ in drawn}) == len({noise for _, noise in drawn}) == 3
    env.reset(seed=2)
    sc = env.unwrapped.batch.scenarios[0]
    assert (sc.actuator_tau, sc.sensor_noise) == drawn[1]  # the same seed, the same draw


def test_an_episode_without_noise_has_none_after_one_with_noise():
    noisy = gym.make("LSDiffCorner-v0", sensor_noise=0.05)
    noisy.reset(seed=4)
    obs_noisy, _ = noisy.reset(seed=4, options={"sensor_noise": 0.0})
    obs_clean, _ = gym.make("LSDiffCorner-v0").reset(seed=4)
    np.testing.assert_array_equal(obs_noisy, obs_clean)


def test_reset_options_replace_ranged_driver_parameters():
    from lsdiff_env.envs.config import CornerConfig
    from lsdiff_env.scenario.draw import draw_scenario

    ranged = CornerConfig(driver={"overask": (1.5, 2.5)})
    for fixed in (None, DriverParams(overask=1.0), {"overask": 1.2}):
        cfg = ranged.with_options({"driver": fixed})
        drawn = draw_scenario(np.random.default_rng(0), cfg).driver.overask
        assert drawn == (2.0 if fixed is None else (1.0 if isinstance(fixed, DriverParams)
                                                     else 1.2))
