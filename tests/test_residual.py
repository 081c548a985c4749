"""Residual PPO over a rule-based controller (agents.residual, agents.vec_env, train.py).

A residual policy's action is added to the base controller's, so a zero residual must
*be* the base controller, episode for episode; the suite env must seed its lanes as one
env would; and a trained residual model must load with the calibration of the scenario it
is run on.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from train_script import train_cli  # noqa: E402

from agents.bench.rollout import run_episodes  # noqa: E402
from agents.bench.suite import calibration  # noqa: E402
from agents.ppo import ModelDirError, PPOController  # noqa: E402
from agents.residual import augment, combine, make_base  # noqa: E402
from agents.state_machine import StateMachine, StateMachineParams  # noqa: E402
from agents.training import TrainConfig  # noqa: E402
from agents.vec_env import ConcatVecEnv, make_sb3_vec_env, make_suite_vec_env  # noqa: E402
from lsdiff_env import episode_score  # noqa: E402
from lsdiff_env.envs import OBS_NAMES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N_OBS = len(OBS_NAMES)
IDS = ["LSDiffHairpin-v0", "LSDiffPowerSplit-v0"]
TINY = ["--n-envs", "2", "--seed", "3", "-H", "n_steps=32", "-H", "batch_size=64",
        "-H", "n_epochs=1", "-H", "policy_kwargs={net_arch: [16]}", "--no-progress",
        "--no-tensorboard", "--envs", ",".join(IDS), "--residual", "state_machine"]


def test_augment_and_combine() -> None:
    obs = np.arange(6, dtype=np.float32).reshape(2, 3)
    out = augment(obs, np.array([[0.5], [-1.0]]))
    assert out.dtype == np.float32 and out.shape == (2, 4)
    np.testing.assert_array_equal(out[:, 3], [0.5, -1.0])
    np.testing.assert_array_equal(out[:, :3], obs)
    applied = combine(np.array([[0.8], [-0.5], [0.0]]), np.array([[0.5], [-0.9], [0.25]]))
    assert applied.dtype == np.float32 and applied.shape == (3, 1)
    np.testing.assert_allclose(applied[:, 0], [1.0, -1.0, 0.25])  # clipped to the action range


def test_zero_residual_drives_exactly_as_the_base_controller() -> None:
    venv = make_suite_vec_env(IDS, n_envs=2, seed=7, residual="state_machine")
    assert venv.num_envs == 4 and venv.observation_space.shape == (N_OBS + 1,)
    venv.reset()
    scores: dict[int, float] = {}
    while len(scores) < venv.num_envs:
        venv.step_async(np.zeros((venv.num_envs, 1), dtype=np.float32))
        obs, _, dones, infos = venv.step_wait()
        assert obs.shape == (4, N_OBS + 1) and np.all(np.abs(obs[:, -1]) <= 1.0)
        for i in np.flatnonzero(dones):
            last = infos[i]["terminal_observation"]
            assert last.shape == (N_OBS + 1,) and abs(last[-1]) <= 1.0  # augmented too
            scores.setdefault(int(i), episode_score(infos[i]))
    for j, env_id in enumerate(IDS):  # lane i of the batch is seeded 7 + i
        base = run_episodes(make_base("state_machine", env_id), env_id, [7 + 2 * j, 8 + 2 * j])
        assert [scores[2 * j], scores[2 * j + 1]] == [fi["score"] for fi in base[0]]


def test_concat_vec_env_seeds_its_lanes_as_one_env_would() -> None:
    one = make_sb3_vec_env("LSDiffCorner-v0", n_envs=5, seed=11)
    parts = ConcatVecEnv([make_sb3_vec_env("LSDiffCorner-v0", n_envs=2),
                          make_sb3_vec_env("LSDiffCorner-v0", n_envs=3)])
    parts.seed(11)
    plain = parts.reset()
    np.testing.assert_array_equal(plain, one.reset())
    assert parts.num_envs == 5 and len(parts.get_attr("render_mode")) == 5
    assert parts.env_is_wrapped(object, indices=[0, 4]) == [False, False]
    action = np.zeros((5, 1), dtype=np.float32)
    parts.step_async(action)
    one.step_async(action)
    for a, b in zip(parts.step_wait()[:3], one.step_wait()[:3], strict=True):
        np.testing.assert_array_equal(a, b)
    for venv in (parts, one):  # reset options reach every part
        venv.set_options({"entry_speed_factor": 1.5})
        venv.seed(11)
    first = parts.reset()
    np.testing.assert_array_equal(first, one.reset())
    assert not np.array_equal(first, plain)  # the option took effect
    with pytest.raises(ValueError, match="at least one"):
        ConcatVecEnv([])


def test_ppo_gets_the_scenario_and_bad_training_options_are_refused() -> None:
    assert calibration("ppo", "LSDiffHairpin-v0") == {"env_id": "LSDiffHairpin-v0"}
    assert calibration("ppo", "LSDiffHairpin-v0", {"env_id": "LSDiffCorner-v0"}) == {}
    for kwargs, words in (({"envs": ["Nope-v0"]}, "envs"), ({"envs": []}, "envs"),
                          ({"residual": "ppo"}, "rule-based"),
                          ({"residual": "magic"}, "rule-based")):
        with pytest.raises(ValueError, match=words):
            TrainConfig(out=Path("x"), **kwargs).validate()


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory: pytest.TempPathFactory,
                 thread_settings_kept: Callable[[], AbstractContextManager[None]]) -> Path:
    """A tiny residual run on two ids, then resumed for 128 more steps."""
    out = tmp_path_factory.mktemp("residual") / "run"
    with thread_settings_kept():
        assert train_cli.main(["--timesteps", "256", "--out", str(out), "--checkpoint-freq",
                               "128", "--eval-freq", "128", "--eval-episodes", "2",
                               "--n-eval-envs", "1", *TINY]) == 0
        assert train_cli.main(["--resume", str(out), "--timesteps", "384", "--no-progress",
                               "--no-tensorboard"]) == 0
    return out


def test_residual_training_records_its_base_and_resumes_with_it(residual_run: Path) -> None:
    info = json.loads((residual_run / "training.json").read_text())
    assert info["envs"] == IDS and info["residual"] == "state_machine"
    assert info["status"] == "finished" and info["resumed_from"] >= 256
    assert info["num_timesteps"] >= 384
    for d in (residual_run, residual_run / "best"):
        assert json.loads((d / "manifest.json").read_text())["base"] == "state_machine"


def test_residual_controller_runs_the_base_with_the_scenario_calibration(
        residual_run: Path, tmp_path: Path) -> None:
    ctrl = PPOController(residual_run, env_id="LSDiffPowerSplit-v0")
    assert isinstance(ctrl.base, StateMachine)
    assert ctrl.base.params == StateMachineParams.tuned_for("LSDiffPowerSplit-v0")
    obs = np.zeros((3, N_OBS))
    action, state = ctrl.predict(obs)
    assert action.shape == (3, 1) and np.all(np.abs(action) <= 1.0)
    assert np.asarray(state).shape == (3, 4)  # the base's phase state
    base_action, _ = ctrl.base.predict(obs)
    residual, _ = ctrl.model.predict(ctrl.normalize(augment(obs, base_action)),
                                     deterministic=True)
    np.testing.assert_array_equal(action, combine(base_action, residual))
    # a manifest that forgets the base: the observation layout no longer fits
    manifest = residual_run / "manifest.json"
    data = json.loads(manifest.read_text())
    del data["base"]
    broken = tmp_path / "broken"
    broken.mkdir()
    for name in ("model.zip", "vecnormalize.pkl"):
        (broken / name).write_bytes((residual_run / name).read_bytes())
    (broken / "manifest.json").write_text(json.dumps(data))
    with pytest.raises(ModelDirError, match="base"):
        PPOController(broken)
