"""Forking a lane's state (``CornerBatch.fork``, ``LSDiffCornerVectorEnv.fork``): a fork
stepped with its source's actions plays its source's episode, bit for bit."""

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env  # noqa: F401
from lsdiff_env.envs.batch import CornerBatch
from lsdiff_env.envs.config import config_from_kwargs


def _run_to_end(venv, lanes, actions):
    """Step ``venv`` with ``actions[k]`` (one per lane) until every lane in ``lanes`` has
    ended once; return each lane's observations, rewards and final info."""
    n = venv.num_envs
    trace = {i: [] for i in lanes}
    final = {}
    for act in actions:
        obs, rew, term, trunc, info = venv.step(np.repeat(act[None], n, 0).reshape(n, 1))
        for i in lanes:
            if i not in final:
                trace[i].append((obs[i].copy(), rew[i]))
                if term[i] or trunc[i]:
                    final[i] = {k: info[k][i] for k in ("outcome", "exit_speed", "corner_time",
                                                        "clutch_heat", "mean_p")}
        if len(final) == len(lanes):
            return trace, final
    raise AssertionError("an episode did not end")


@pytest.mark.parametrize("env_id", ["LSDiffCorner-v0", "LSDiffPowerLiftOff-v0"])
def test_a_fork_plays_its_source_episode_bit_for_bit(env_id):
    venv = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point",
                        sensor_noise=0.01)
    venv.reset(seed=[11, 12, 13, 14])
    rng = np.random.default_rng(0)
    for _ in range(60):  # mid-braking: the driver, the actuator and the noise under way
        venv.step(rng.uniform(-1, 1, (4, 1)).astype(np.float32))
    venv.unwrapped.fork(1, [0, 3])
    actions = rng.uniform(-1, 1, (1500, 1)).astype(np.float32)
    trace, final = _run_to_end(venv, [0, 1, 3], actions)
    for i in (0, 3):
        assert final[i] == final[1]
        assert len(trace[i]) == len(trace[1])
        for (o, r), (o1, r1) in zip(trace[i], trace[1], strict=True):
            assert np.array_equal(o, o1) and r == r1
    assert final[1]["outcome"] in ("exit", "spin", "off_track", "stalled")


def test_forking_into_another_batch_and_state_only_forks():
    """A fork into another batch is the same episode; ``scenario=False`` keeps the
    destination's scenario (what a planner's model lanes do with their own hypothesis)."""
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=[5, 6])
    real = venv.unwrapped.batch
    model = CornerBatch(3, venv.unwrapped.config)
    model.fork(0, [0, 1, 2], source=real)
    model.fork(1, [2], source=real, scenario=False)  # lane 1's car on lane 0's road
    assert model.scenarios[2] is real.scenarios[0]
    assert np.array_equal(model.vehicle.S[2], real.vehicle.S[1])
    assert np.array_equal(model.Q[2], real.Q[0])
    for _ in range(200):
        real.act[:] = model.act[:] = 0.3
        real.active[:], model.active[:] = 1, 1
        real.step()
        model.step()
    assert np.array_equal(model.vehicle.S[0], real.vehicle.S[0])
    assert np.array_equal(model.obs[1], real.obs[0])
    assert np.array_equal(model.A[0], real.A[0])


def test_fork_refuses_bad_lanes_and_ended_episodes():
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=3)
    fresh = CornerBatch(2, venv.unwrapped.config)
    with pytest.raises(ValueError, match="lane 0's episode was never reset"):
        fresh.fork(0, 1)
    venv.reset(seed=0)
    env = venv.unwrapped
    with pytest.raises(ValueError, match="source lane 2 is out of range: the batch has 2"):
        env.fork(2, 0)
    with pytest.raises(ValueError, match=r"destination lanes \[0, 5\] are out of range"):
        env.fork(1, [0, 5])
    with pytest.raises(ValueError, match="dst = 'a' is invalid"):
        env.batch.fork(0, "a")
    for _ in range(3):  # the time limit ends both episodes
        venv.step(np.zeros((2, 1), np.float32))
    with pytest.raises(ValueError, match="lane 0's episode has ended"):
        env.fork(0, 1)
    with pytest.raises(ValueError, match=r"lane 0's episode has ended \(timeout\)"):
        env.batch.fork(0, 1)
    other = CornerBatch(1, config_from_kwargs({"control_hz": 100}))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="build both from the same control_hz"):
        other.fork(0, 0, source=env.batch)
