"""PPO training (train.py, agents.training), the PPO controller and rl-zoo3 on our YAML.

Tiny networks and rollouts keep every run to a few seconds of training; the processes that
are killed (SIGKILL, SIGINT) run train.py in a subprocess.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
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
pytest.importorskip("yaml")

from train_script import train_cli  # noqa: E402

from agents import ppo as ppo_module  # noqa: E402
from agents.ppo import ModelDirError, PPOController, check_model_dir  # noqa: E402
from agents.training import (  # noqa: E402
    DEFAULT_HYPERPARAMS,
    TrainConfig,
    load_hyperparams,
    publish,
    split_hyperparams,
    train,
)
from lsdiff_env.envs.kernel import NOBS as N_OBS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
# 4 lanes x 32 steps = 128 steps per rollout, one epoch, a 16-unit network
TINY = ["--n-envs", "4", "--seed", "3", "-H", "n_steps=32", "-H", "batch_size=64",
        "-H", "n_epochs=1", "-H", "policy_kwargs={net_arch: [16]}", "--no-progress",
        "--no-tensorboard"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory,
            thread_settings_kept: Callable[[], AbstractContextManager[None]]) -> Path:
    """One finished run of train.py (in process): 1024 steps, evaluated twice."""
    out = tmp_path_factory.mktemp("ppo") / "run"
    with thread_settings_kept():
        rc = train_cli.main(["--timesteps", "1024", "--out", str(out), "--checkpoint-freq",
                             "256", "--eval-freq", "512", "--eval-episodes", "2",
                             "--n-eval-envs", "2", *[a for a in TINY if a != "--no-tensorboard"]])
    assert rc == 0
    return out


def test_train_end_to_end(run_dir: Path) -> None:
    info = json.loads((run_dir / "training.json").read_text())
    assert info["status"] == "finished"
    assert 1024 <= info["num_timesteps"] < 1024 + 128
    assert info["seed"] == 3 and info["n_envs"] == 4 and info["env_id"] == "LSDiffCorner-v0"
    assert info["command"][:4] == ["python", "train.py", "--timesteps", "1024"]
    assert info["threads"]["torch_threads"] == 1
    assert {"torch", "stable-baselines3", "numba"} <= set(info["versions"])
    assert info["wall_time_s"] > 0
    assert info["config"]["hyperparams"]["n_steps"] == 32
    evals = [json.loads(line) for line in (run_dir / "evaluations.jsonl").read_text().splitlines()]
    assert [e["timesteps"] for e in evals] == [512, 1024]
    for e in evals:
        assert e["episodes"] == 2 and 0.0 <= e["success_rate"] <= 1.0
        assert np.isfinite(e["mean_reward"]) and e["mean_score"] >= 0.0
    assert (run_dir / "learning_curve.png").stat().st_size > 1000
    assert any((run_dir / "tb").rglob("events.out.tfevents.*"))
    for d in (run_dir, run_dir / "best"):
        check_model_dir(d, require_manifest=True)
    kept = sorted((run_dir / "checkpoints").glob("step_*"))
    assert len(kept) == 2 and kept[-1].name == f"step_{info['num_timesteps']:012d}"


def test_controller_normalises_as_in_training(run_dir: Path) -> None:
    ctrl = PPOController(run_dir)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(5, N_OBS))
    batch, state = ctrl.predict(obs)
    assert batch.shape == (5, 1) and batch.dtype == np.float32 and state is None
    assert np.all(np.abs(batch) <= 1.0)
    single, _ = ctrl.predict(obs[0])
    assert single.shape == (1,)
    np.testing.assert_allclose(single, batch[0], rtol=1e-5)  # BLAS: batch size changes rounding
    # the same numbers as the training stack: VecNormalize of float32 obs, deterministic
    with open(run_dir / "vecnormalize.pkl", "rb") as f:
        stats = pickle.load(f)
    norm = stats.normalize_obs(obs.astype(np.float32))
    expected, _ = ctrl.model.predict(norm, deterministic=True)
    np.testing.assert_array_equal(batch, expected)
    assert not np.allclose(norm, obs.astype(np.float32))  # statistics were applied
    # deterministic=False samples the policy (stable-baselines3's meaning), True again not
    sampled = np.stack([ctrl.predict(obs, deterministic=False)[0] for _ in range(3)])
    assert not np.allclose(sampled[0], sampled[1]) and not np.allclose(sampled[1], sampled[2])
    np.testing.assert_array_equal(ctrl.predict(obs)[0], batch)
    with pytest.raises(ValueError, match="shape"):
        ctrl.predict(np.zeros(N_OBS + 1))


def test_controller_runs_the_policy_on_its_own_thread_count(run_dir: Path) -> None:
    import torch

    obs = np.random.default_rng(1).normal(size=(5, N_OBS))
    torch.set_num_threads(2)  # as torch's default on 2 cores (conftest restores it)
    before = torch.get_num_threads()
    seen: list[int] = []
    ctrl = PPOController(run_dir)  # threads = 1 by default
    inner = ctrl.model.policy._predict  # what stable-baselines3's predict runs under no_grad
    ctrl.model.policy._predict = lambda *a, **k: (seen.append(torch.get_num_threads()),
                                                   inner(*a, **k))[1]
    action, _ = ctrl.predict(obs)
    assert seen == [1] and torch.get_num_threads() == before  # set for the call, restored
    untouched = PPOController(run_dir, threads=None)
    np.testing.assert_allclose(untouched.predict(obs)[0], action, rtol=1e-6)  # BLAS split
    assert PPOController(run_dir, threads=np.int64(2)).threads == 2
    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads"):
            PPOController(run_dir, threads=bad)


def test_controller_refuses_bad_directories(run_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ModelDirError, match="does not exist"):
        PPOController(tmp_path / "nowhere")
    with pytest.raises(ModelDirError, match="is a file"):
        PPOController(run_dir / "model.zip")
    partial = tmp_path / "partial"
    partial.mkdir()
    shutil.copy(run_dir / "model.zip", partial)
    with pytest.raises(ModelDirError, match="vecnormalize.pkl missing"):
        PPOController(partial)
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    (wrong / "model.zip").write_bytes(b"not a zip")
    (wrong / "vecnormalize.pkl").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(ModelDirError, match="cannot load"):
        PPOController(wrong)
    tampered = tmp_path / "tampered"
    shutil.copytree(run_dir, tampered, ignore=shutil.ignore_patterns("checkpoints", "tb"))
    with open(tampered / "vecnormalize.pkl", "ab") as f:
        f.write(b"\0")
    with pytest.raises(ModelDirError, match="SHA-256"):
        PPOController(tampered)


def test_publish_and_load_shipped(run_dir: Path, tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    dest = tmp_path / "pretrained"
    monkeypatch.setattr(ppo_module, "PRETRAINED_DIR", dest)
    with pytest.raises(ModelDirError, match="--publish"):
        PPOController()  # nothing published yet
    publish(run_dir, dest=dest)
    readme = (dest / "README.md").read_text()
    assert "train.py --timesteps 1024" in readme and "| seed | 3 |" in readme
    assert "learning_curve.png" in readme and (dest / "learning_curve.png").is_file()
    action, _ = PPOController().predict(np.zeros(N_OBS))
    assert action.shape == (1,)
    (dest / "manifest.json").unlink()
    with pytest.raises(ModelDirError, match="manifest.json missing"):
        PPOController()  # the shipped model must carry its SHA-256


def test_hyperparams_yaml_and_validation(tmp_path: Path) -> None:
    hp = load_hyperparams(DEFAULT_HYPERPARAMS, "LSDiffCorner-v0")
    zoo, kwargs = split_hyperparams(hp)
    assert zoo["n_envs"] >= 1 and zoo["n_timesteps"] > 0 and zoo["policy"] == "MlpPolicy"
    assert zoo["normalize_kwargs"]["gamma"] == hp["gamma"]
    assert callable(kwargs["learning_rate"]) and kwargs["learning_rate"](0.5) == pytest.approx(
        0.5 * float(hp["learning_rate"].split("_")[1]))
    assert (hp["n_steps"] * hp["n_envs"]) % hp["batch_size"] == 0
    with pytest.raises(ValueError, match="no entry for 'Nope-v0'"):
        load_hyperparams(DEFAULT_HYPERPARAMS, "Nope-v0")
    with pytest.raises(ValueError, match="unknown hyperparameter"):
        split_hyperparams({**hp, "n_stepz": 3})
    # YAML 1.1 reads 3e-5 (no dot) as a string: it is still the number
    assert split_hyperparams({**hp, "learning_rate": "3e-5"})[1]["learning_rate"] == 3e-5
    with pytest.raises(ValueError, match="space after each colon"):
        split_hyperparams({**hp, "policy_kwargs": yaml.safe_load(
            "{net_arch:[64,64],log_std_init:-2.0}")})
    out = tmp_path / "x"
    assert train_cli.main(["--out", str(out), "--timesteps", "0"]) == 2
    assert train_cli.main(["--out", str(out), "--seed", "499999", "--n-envs", "4",
                           "--timesteps", "8"]) == 2
    assert train_cli.main(["--resume", str(tmp_path)]) == 2  # no run there
    # what a run is stays fixed on --resume: a flag that would be ignored is refused
    with pytest.raises(ValueError, match=r"n_envs \(--n-envs\), hyperparams \(-H\) set"):
        train(TrainConfig(resume=tmp_path, hyperparams={"learning_rate": 1e-5}, n_envs=2))
    import torch

    if not torch.cuda.is_available():
        assert train_cli.main(["--out", str(out), "--device", "cuda"]) == 2


def test_help_documents_every_flag(capsys: pytest.CaptureFixture[str]) -> None:
    parser = train_cli.build_parser()
    for action in parser._actions:
        assert action.help, f"{action.option_strings} has no help"
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
    text = capsys.readouterr().out
    for flag in ("--timesteps", "--n-envs", "--seed", "--out", "--checkpoint-freq", "--config",
                 "--resume", "--env", "--device", "--publish"):
        assert flag in text


def _sigint_default() -> None:
    """In the child before exec: SIGINT back to its default, so that Python raises
    KeyboardInterrupt on it even when the tests run in a background job (which ignores it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)


def _wait_for_checkpoint(proc: subprocess.Popen, out: Path, steps: int,
                         timeout: float = 120.0) -> dict:
    latest = out / "checkpoints" / "latest.json"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if latest.is_file():
            state = json.loads(latest.read_text())
            if state["num_timesteps"] >= steps:
                return state
        if proc.poll() is not None:
            pytest.fail(f"train.py ended early ({proc.returncode}): {proc.stderr.read()}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail(f"no checkpoint at {steps} steps within {timeout} s")


def test_resume_after_sigkill(tmp_path: Path) -> None:
    """(The resume sets this process' thread settings: conftest.py puts them back.)"""
    out, freq = tmp_path / "run", 256
    proc = _start(["--timesteps", "1000000", "--out", str(out), "--checkpoint-freq", str(freq),
                   "--eval-freq", "0", "--env-threads", "1", *TINY])
    _wait_for_checkpoint(proc, out, 2 * freq)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    state = json.loads((out / "checkpoints" / "latest.json").read_text())
    kept = sorted((out / "checkpoints").glob("step_*"))
    # a kill between a checkpoint's rename and latest.json's update leaves it unnamed
    assert state["checkpoint"] in [p.name for p in kept[-2:]]
    steps = [int(p.name.split("_")[1]) for p in kept]
    assert all(0 < b - a <= freq for a, b in zip(steps, steps[1:], strict=False))
    for ckpt in kept:  # complete and valid, whatever moment the kill hit
        check_model_dir(ckpt, require_manifest=True)
        assert json.loads((ckpt / "state.json").read_text())["num_timesteps"] == int(
            ckpt.name.split("_")[1])
    start = state["num_timesteps"]
    assert train_cli.main(["--resume", str(out), "--timesteps", str(start + 256),
                           "--no-progress", "--no-tensorboard"]) == 0
    info = json.loads((out / "training.json").read_text())
    assert info["resumed_from"] == start and info["status"] == "finished"
    assert start + 256 <= info["num_timesteps"] < start + 256 + 128
    assert info["wall_time_s"] > state["wall_time_s"]
    assert info["history"][-1]["status"] == "running"  # the killed attempt
    # --resume alone keeps the run's own schedule (it used to fall back to the defaults:
    # a checkpoint every 50,000 steps and evaluations the run never asked for)
    assert (info["config"]["checkpoint_freq"], info["config"]["eval_freq"]) == (freq, 0)
    # ... and its threads (the resume ran with the env kernels' own choice instead)
    assert (info["config"]["env_threads"], info["threads"]["env_threads"]) == (1, "1")
    assert info["config"]["torch_threads"] == info["threads"]["torch_threads"] == 1
    PPOController(out)
    # a published resumed run names the run's first command and the resume, in order
    readme = (publish(out, dest=tmp_path / "published") / "README.md").read_text()
    first, resumed = readme.index(f"--out {out}"), readme.index(f"--resume {out}")
    assert first < resumed


def test_suite_evaluation_weighs_every_id_the_same(tmp_path: Path) -> None:
    """With several ids, SB3's evaluate_policy counts episodes per lane: a count that is not
    a multiple of the lanes would leave out ids (20 episodes on 13 x 4 lanes scored 5 ids)."""
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="use a multiple of 26"):
        train(TrainConfig(out=out, envs=["LSDiffCorner-v0", "LSDiffHairpin-v0"], n_envs=1,
                          timesteps=64, eval_episodes=20, n_eval_envs=13, tensorboard=False,
                          progress_bar=False))
    assert not (out / "checkpoints").exists()


def test_ctrl_c_saves_the_model(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _start(["--timesteps", "1000000", "--out", str(out), "--checkpoint-freq", "256",
                   "--eval-freq", "0", *TINY])
    reached = _wait_for_checkpoint(proc, out, 256)["num_timesteps"]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert f"--resume {out}" in err
    info = json.loads((out / "training.json").read_text())
    assert info["status"] == "interrupted" and info["num_timesteps"] >= reached
    ctrl = PPOController(out)
    assert ctrl.model.num_timesteps == info["num_timesteps"]


def test_rl_zoo3_trains_from_the_yaml(tmp_path: Path) -> None:
    pytest.importorskip("rl_zoo3")
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "LSDiffCorner-v0",
           "--gym-packages", "lsdiff_env", "--conf-file", str(DEFAULT_HYPERPARAMS),
           "-n", "256", "--eval-freq", "-1", "-f", str(tmp_path), "--seed", "0",
           "--device", "cpu", "--num-threads", "1", "--hyperparams", "n_envs:2", "n_steps:64",
           "batch_size:64", "n_epochs:1", "policy_kwargs:dict(net_arch=[8])"]
    result = subprocess.run(cmd, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stderr[-3000:]
    run = tmp_path / "ppo" / "LSDiffCorner-v0_1"
    assert (run / "LSDiffCorner-v0.zip").is_file()
    assert (run / "LSDiffCorner-v0" / "vecnormalize.pkl").is_file()  # normalize: from the YAML
    used = (run / "LSDiffCorner-v0" / "config.yml").read_text()
    assert "lin_3e-4" in used and "norm_obs" in used


def test_ctrl_c_during_a_checkpoint_write_waits_for_the_write() -> None:
    """An interrupt inside torch.save would leave a half-written zip and surface as a
    RuntimeError; held, it is raised once the checkpoint is whole."""
    import os

    from agents.run_files import ctrl_c_held

    written = []
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        with pytest.raises(KeyboardInterrupt):
            with ctrl_c_held():
                os.kill(os.getpid(), signal.SIGINT)
                written.append("model")  # still reached: the signal is held
                written.append("stats")
        assert written == ["model", "stats"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
        # a process that ignores SIGINT (nohup, a background job) goes on ignoring it
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            with ctrl_c_held():
                os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:  # would end the whole pytest session, not fail this test
            pytest.fail("an ignored SIGINT raised KeyboardInterrupt after the write")
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, outer)
