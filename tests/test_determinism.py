"""The same seed gives the same episode bit for bit: across processes (spawn), between the
single env and the lanes of the vector env (serial and parallel kernel), and after
``copy.deepcopy`` mid-episode."""

from __future__ import annotations

import copy
import hashlib
import multiprocessing as mp

import gymnasium as gym
import numpy as np
import pytest
from lane_checks import assert_lanes_equal_single_envs

import lsdiff_env  # noqa: F401 - registers the ids
from lsdiff_env.vehicle import threads
from lsdiff_env.vehicle.core import PARALLEL_MIN_CARS

OPTIONS = {"sensor_noise": 0.02}  # noise draws from the env's generator: it must match too


def _actions(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.1, 1.1, size=(n, 1)).astype(np.float32)


def episode_digest(seed: int, steps: int = 400) -> str:
    """SHA-256 of every observation, reward and flag of ``steps`` steps (resets included)."""
    env = gym.make("LSDiffCorner-v0", **OPTIONS)
    h = hashlib.sha256()
    h.update(env.reset(seed=seed)[0].tobytes())
    for a in _actions(steps, seed):
        obs, r, term, trunc, _ = env.step(a)
        h.update(obs.tobytes() + np.float64(r).tobytes() + bytes([term, trunc]))
        if term or trunc:
            h.update(env.reset()[0].tobytes())
    return h.hexdigest()


def _child(seed: int, queue: mp.Queue) -> None:
    queue.put(episode_digest(seed))


def test_same_seed_same_episode_in_a_spawned_process():
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(7, queue))
    proc.start()
    here = episode_digest(7)
    there = queue.get(timeout=300)
    proc.join(60)
    assert proc.exitcode == 0 and there == here
    assert episode_digest(8) != here


@pytest.mark.parametrize("n_threads", ["1", "2", "auto"])
def test_parallel_vector_lanes_equal_single_envs(n_threads, monkeypatch):
    """N >= PARALLEL_MIN_CARS lanes (serial, parallel forced on 2 threads, and the
    measured choice) against single envs, for a few lanes, across autoresets."""
    if n_threads == "2" and threads.available_threads() < 2:
        pytest.skip("the parallel kernel needs 2 cores")
    monkeypatch.setenv(threads.ENV_VAR, n_threads)
    # long enough for every compared lane to end an episode and autoreset
    n, steps, seed = PARALLEL_MIN_CARS, 700, 40
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=n, vectorization_mode="vector_entry_point",
                        **OPTIONS)
    if n_threads != "auto":
        assert venv.unwrapped.batch._kernel.threads == int(n_threads)
    lanes = (0, n // 2, n - 1)
    singles = {i: gym.make("LSDiffCorner-v0", **OPTIONS) for i in lanes}
    acts = np.random.default_rng(1).uniform(-1.1, 1.1, size=(steps, n, 1)).astype(np.float32)
    run = assert_lanes_equal_single_envs(venv, singles, acts, seed)
    assert all(run.resets[i] >= 1 for i in lanes), run


def test_deepcopy_mid_episode_continues_identically():
    env = gym.make("LSDiffCorner-v0", **OPTIONS)
    env.reset(seed=5)
    acts = _actions(900, 5)
    for a in acts[:120]:
        env.step(a)
    twin = copy.deepcopy(env)
    for a in acts[120:]:
        out, twin_out = env.step(a), twin.step(a)
        assert np.array_equal(out[0], twin_out[0]) and out[1:4] == twin_out[1:4]
        assert out[4] == twin_out[4]
        if out[2] or out[3]:  # the next episode (unseeded reset) is the same too
            assert np.array_equal(env.reset()[0], twin.reset()[0])
    assert twin.unwrapped.batch.vehicle.S is not env.unwrapped.batch.vehicle.S
