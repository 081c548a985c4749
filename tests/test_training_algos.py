"""train.py --algo {a2c,sac,td3}: the YAML per algorithm, a short run of each that the
``ppo`` controller loads and plays, and a killed SAC run resumed with its replay buffer.

Tiny networks, buffers and warm-ups keep each run to a few hundred steps; the killed run
runs train.py in a subprocess (as tests/test_training.py's do).
"""

from __future__ import annotations

import inspect
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from train_script import train_cli  # noqa: E402

from agents import make_controller  # noqa: E402
from agents import ppo as ppo_module  # noqa: E402
from agents.bench.suite import SUITE_IDS  # noqa: E402
from agents.ppo import ModelDirError, check_model_dir  # noqa: E402
from agents.residual import augment, combine  # noqa: E402
from agents.run_files import REPLAY_BUFFER_FILE, load_checkpoint_replay_buffer  # noqa: E402
from agents.training import TrainConfig, publish, train  # noqa: E402
from agents.vec_env import make_sb3_vec_env  # noqa: E402
from agents.zoo_config import (  # noqa: E402
    ALGOS,
    ZOO_KEYS,
    algo_class,
    hyperparams_file,
    load_hyperparams,
    split_hyperparams,
)

ROOT = Path(__file__).resolve().parents[1]
N_ENVS = 4
# a 16-unit network; off-policy: a 2,000-transition buffer, updates from step 64 on
TINY = ["--n-envs", str(N_ENVS), "--seed", "5", "-H", "policy_kwargs={net_arch: [16]}",
        "--env-threads", "1", "--no-progress", "--no-tensorboard"]
OFF_POLICY = ["-H", "learning_starts=64", "-H", "buffer_size=2000", "-H", "batch_size=32"]
TINY_ARGS = {"a2c": ["-H", "n_steps=8"], "sac": OFF_POLICY, "td3": OFF_POLICY}
# the TD3 run is a residual policy: --residual works with any algorithm
RESIDUAL = {"td3": "state_machine"}


def _real_observations(n: int = 3, steps: int = 40) -> np.ndarray:
    """Observations of a running episode on LSDiffCorner-v0 (n lanes, after ``steps``)."""
    venv = make_sb3_vec_env("LSDiffCorner-v0", n_envs=n, seed=11)
    obs = venv.reset()
    for _ in range(steps):
        obs, *_ = venv.step(np.zeros((n, 1), np.float32))
    venv.close()
    return obs


@pytest.fixture(scope="module", params=["a2c", "sac", "td3"])
def algo_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory,
             thread_settings_kept: Callable[[], AbstractContextManager[None]]
             ) -> tuple[str, Path]:
    """A finished 512-step run of train.py --algo ALGO (in process), evaluated twice."""
    algo = request.param
    out = tmp_path_factory.mktemp(algo) / "run"
    residual = ["--residual", RESIDUAL[algo]] if algo in RESIDUAL else []
    with thread_settings_kept():
        rc = train_cli.main(["--algo", algo, "--timesteps", "512", "--out", str(out),
                             "--checkpoint-freq", "256", "--eval-freq", "256",
                             "--eval-episodes", "2", "--n-eval-envs", "2", *residual,
                             *TINY, *TINY_ARGS[algo]])
    assert rc == 0
    return algo, out


def test_each_algorithm_trains_and_the_ppo_controller_plays_it(algo_run: tuple[str, Path]
                                                                ) -> None:
    algo, run = algo_run
    info = json.loads((run / "training.json").read_text())
    assert info["algo"] == info["config"]["algo"] == algo and info["status"] == "finished"
    assert 512 <= info["num_timesteps"] < 512 + 64
    assert info["residual"] == RESIDUAL.get(algo)
    evals = [json.loads(line) for line in (run / "evaluations.jsonl").read_text().splitlines()]
    assert [e["timesteps"] for e in evals] == [256, 512]
    assert all(e["episodes"] == 2 and np.isfinite(e["mean_reward"]) for e in evals)
    assert (run / "learning_curve.png").stat().st_size > 1000
    for d in (run, run / "best", *sorted((run / "checkpoints").glob("step_*"))):
        check_model_dir(d, require_manifest=True)
        assert json.loads((d / "manifest.json").read_text())["algo"] == algo
    # off-policy checkpoints carry the replay buffer, holding every step they count
    for ckpt in sorted((run / "checkpoints").glob("step_*")):
        state = json.loads((ckpt / "state.json").read_text())
        if algo == "a2c":
            assert "replay_buffer" not in state and not (ckpt / REPLAY_BUFFER_FILE).exists()
        else:
            assert state["replay_buffer"]["transitions"] == state["num_timesteps"]
    assert not (run / REPLAY_BUFFER_FILE).exists()  # acting needs none

    ctrl = make_controller("ppo", path=run, env_id="LSDiffCorner-v0")
    assert isinstance(ctrl.model, algo_class(algo)) and ctrl.algo == algo
    obs = _real_observations()
    action, _ = ctrl.predict(obs)
    assert action.shape == (3, 1) and action.dtype == np.float32
    assert np.all(np.abs(action) <= 1.0)
    np.testing.assert_array_equal(ctrl.predict(obs)[0], action)  # deterministic
    # the numbers of the training stack: VecNormalize of float32 obs, then the policy
    if ctrl.base is None:
        expected, _ = ctrl.model.predict(ctrl.normalize(obs), deterministic=True)
    else:
        base, _ = ctrl.base.act(obs.astype(np.float64), ctrl.base.initial_state(3))
        residual, _ = ctrl.model.predict(ctrl.normalize(augment(obs, base)),
                                         deterministic=True)
        expected = combine(base, residual)
    np.testing.assert_allclose(action, expected, rtol=1e-6)
    # and it drives whole episodes, closed loop
    venv = make_sb3_vec_env("LSDiffCorner-v0", n_envs=2, seed=123)
    obs, state, start, ended = venv.reset(), None, np.ones(2, bool), []
    for _ in range(2000):
        action, state = ctrl.predict(obs, state, start)
        obs, _, start, infos = venv.step(action)
        ended += [info["outcome"] for info, done in zip(infos, start, strict=True) if done]
        if len(ended) >= 2:
            break
    venv.close()
    assert len(ended) >= 2 and all(isinstance(o, str) and o for o in ended)


def test_a_published_run_keeps_its_algorithm(algo_run: tuple[str, Path], tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    algo, run = algo_run
    dest = publish(run, dest=tmp_path / "pretrained")
    assert json.loads((dest / "manifest.json").read_text())["algo"] == algo
    assert f"| algorithm | {algo.upper()} " in (dest / "README.md").read_text()
    monkeypatch.setattr(ppo_module, "PRETRAINED_DIR", dest)
    assert make_controller("ppo").algo == algo


def test_a_manifest_without_algo_is_ppo(tmp_path: Path) -> None:
    # agents/pretrained/ppo_residual/: its manifest predates "algo"
    shipped = make_controller("ppo_residual")
    assert shipped.algo == "ppo"
    residual_dir = ppo_module.PRETRAINED_RESIDUAL_DIR
    assert "algo" not in json.loads((residual_dir / "manifest.json").read_text())
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("model.zip", "vecnormalize.pkl"):
        (bad / name).write_bytes((residual_dir / name).read_bytes())
    ppo_module.write_manifest(bad, algo="dqn")
    with pytest.raises(ModelDirError, match="algo = 'dqn'.*ppo, a2c, sac, td3"):
        make_controller("ppo", path=bad)


def test_killed_sac_run_resumes_with_its_replay_buffer(tmp_path: Path) -> None:
    """SIGKILL mid-run, then --resume: the replay buffer of the last checkpoint comes back
    whole (the same size), and the run's buffer goes on growing from it."""
    out, freq = tmp_path / "run", 128
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "train.py"), "--algo", "sac", "--timesteps", "1000000",
         "--out", str(out), "--checkpoint-freq", str(freq), "--eval-freq", "0",
         *TINY, *OFF_POLICY],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True)
    latest = out / "checkpoints" / "latest.json"
    deadline = time.monotonic() + 120
    while not latest.is_file():  # the first checkpoint, at 128 steps
        if proc.poll() is not None:
            pytest.fail(f"train.py ended early ({proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("no checkpoint within 120 s")
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stderr.close()
    saved = json.loads(latest.read_text())
    ckpt = out / "checkpoints" / saved["checkpoint"]
    buffer = json.loads((ckpt / "state.json").read_text())["replay_buffer"]
    start = saved["num_timesteps"]
    assert buffer["transitions"] == start == buffer["size"] * N_ENVS  # nothing lost
    assert train_cli.main(["--resume", str(out), "--timesteps", str(start + 64),
                           "--no-progress", "--no-tensorboard"]) == 0
    info = json.loads((out / "training.json").read_text())
    assert info["resumed_from"] == start and info["status"] == "finished"
    assert info["resumed_replay_buffer"] == {"size": buffer["size"],
                                             "transitions": buffer["transitions"]}
    # the resumed run's buffer is the saved one plus the steps it took since
    final = json.loads((out / "checkpoints" / "latest.json").read_text())
    grown = json.loads((out / "checkpoints" / final["checkpoint"] / "state.json").read_text())
    assert grown["replay_buffer"]["transitions"] == final["num_timesteps"] >= start + 64
    # restoring checks the size and the SHA-256 before it unpickles
    model = algo_class("sac").load(ckpt / "model.zip", custom_objects={"buffer_size": 1})
    assert load_checkpoint_replay_buffer(model, ckpt)["size"] == model.replay_buffer.size()
    with open(ckpt / REPLAY_BUFFER_FILE, "ab") as f:
        f.write(b"\0")
    with pytest.raises(ModelDirError, match="SHA-256"):
        load_checkpoint_replay_buffer(model, ckpt)
    assert make_controller("ppo", path=out).algo == "sac"


@pytest.mark.parametrize("algo", list(ALGOS))
def test_yaml_entry_of_each_algorithm(algo: str) -> None:
    path = hyperparams_file(algo)
    assert path.name == f"{algo}.yml"
    entries = yaml.safe_load(path.read_text())
    assert set(entries) == set(SUITE_IDS)  # one entry per registered id (the anchor)
    signature = set(inspect.signature(algo_class(algo).__init__).parameters)
    for env_id in SUITE_IDS:
        hp = load_hyperparams(path, env_id)
        assert hp == entries["LSDiffCorner-v0"]
        assert set(hp) <= ZOO_KEYS | (signature - {"self", "policy", "env"}), env_id
        zoo, kwargs = split_hyperparams(hp, algo)
        assert zoo["n_envs"] >= 1 and zoo["n_timesteps"] > 0 and zoo["policy"] == "MlpPolicy"
        assert isinstance(kwargs["policy_kwargs"], dict)
        assert set(kwargs) <= signature
    if algo == "td3":
        noise = kwargs["action_noise"]
        assert (hp["noise_type"], hp["noise_std"]) == ("normal", 0.1)
        np.testing.assert_array_equal(noise._sigma, [0.1])
        assert split_hyperparams(hp, algo, n_actions=3)[1]["action_noise"]._mu.shape == (3,)
    if algo in ("sac", "td3"):
        assert (hp["train_freq"], hp["gradient_steps"], hp["gamma"]) == (1, 1, 0.99)
        assert kwargs["learning_starts"] < kwargs["buffer_size"]
    if algo in ("ppo", "a2c"):  # on-policy: the LSDiff horizon, linear learning rate
        assert callable(kwargs["learning_rate"])


def test_keys_are_checked_against_the_algorithm_not_ppo() -> None:
    ppo = load_hyperparams(hyperparams_file("ppo"), "LSDiffCorner-v0")
    sac = load_hyperparams(hyperparams_file("sac"), "LSDiffCorner-v0")
    with pytest.raises(ValueError, match=r"unknown hyperparameter\(s\) batch_size, clip_range, "
                                         r"n_epochs: .*A2C arguments"):
        split_hyperparams(ppo, "a2c")
    with pytest.raises(ValueError, match="unknown hyperparameter.*gae_lambda.*SAC arguments"):
        split_hyperparams(ppo, "sac")
    with pytest.raises(ValueError, match="unknown hyperparameter.*buffer_size.*PPO"):
        split_hyperparams(sac, "ppo")
    with pytest.raises(ValueError, match="takes no action noise"):
        split_hyperparams({**ppo, "noise_type": "normal", "noise_std": 0.1}, "ppo")
    with pytest.raises(ValueError, match="noise_type = 'pink'"):
        split_hyperparams({**sac, "noise_type": "pink", "noise_std": 0.1}, "sac")
    with pytest.raises(ValueError, match="noise_std"):
        split_hyperparams({**sac, "noise_type": "normal"}, "sac")
    # rl-zoo3's train_freq list, and its OU noise
    _, kw = split_hyperparams({**sac, "train_freq": [1, "episode"], "noise_type":
                               "ornstein-uhlenbeck", "noise_std": 0.2}, "sac")
    assert kw["train_freq"] == (1, "episode") and type(kw["action_noise"]).__name__ == \
        "OrnsteinUhlenbeckActionNoise"


def test_bad_algo_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        train_cli.main(["--algo", "dqn", "--out", str(tmp_path / "x")])
    assert exc.value.code == 2
    assert "invalid choice: 'dqn'" in capsys.readouterr().err
    with pytest.raises(ValueError, match="algo = 'dqn': expected one of ppo, a2c, sac, td3"):
        TrainConfig(out=tmp_path / "x", algo="dqn").validate()
    parser = train_cli.build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    assert "--algo {ppo,a2c,sac,td3}" in capsys.readouterr().out
    # the wrong YAML for the algorithm: refused before anything is written
    assert train_cli.main(["--algo", "sac", "--config", str(hyperparams_file("ppo")),
                           "--out", str(tmp_path / "y"), "--timesteps", "8"]) == 2
    assert "SAC arguments" in capsys.readouterr().err and not (tmp_path / "y").exists()
    # a resumed run keeps its algorithm
    with pytest.raises(ValueError, match=r"algo \(--algo\)"):
        train(TrainConfig(resume=tmp_path, algo="sac"))
