"""Ray Tune sweeps (``train.py --sweep``, :mod:`agents.sweep`): the sweep file is checked
before Ray starts; a sweep of 2 tiny trials, one of them failed once after its first
checkpoint and resumed from it (not from step 0), ends with the best trial as a run folder
that ``make_controller("ppo", path=...)`` and ``lsdiff-bench --controllers sb3:...`` load.

One sweep, in one test function (so that ``pytest -n 2`` runs it once), on a local Ray of 2
CPUs, its temp folder short (Ray's socket paths must stay under 107 characters) and its
storage under the test's tmp folder; skipped without ``ray[tune]``.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from train_script import train_cli  # noqa: E402

from agents.sweep import (  # noqa: E402
    BEST_TRIAL,
    SWEEP_JSON,
    equivalent_command,
    import_tune,
    load_sweep,
)

ROOT = Path(__file__).resolve().parents[1]


def _have_tune() -> bool:
    try:
        import_tune()
    except ImportError:
        return False
    return True


needs_tune = pytest.mark.skipif(not _have_tune(), reason='needs Ray Tune: pip install -e ".[tune]"')

# 4 lanes x 64 steps = 256 steps per rollout, one epoch, a 16-unit network; 3 evaluations
TINY = {
    "algo": "ppo", "env_id": "LSDiffCorner-v0", "timesteps": 3072, "seed": 3,
    "hyperparams": {"n_envs": 4, "n_steps": 64, "batch_size": 64, "n_epochs": 1,
                    "policy_kwargs": {"net_arch": [16]}},
    "search_space": {"learning_rate": {"loguniform": [1.0e-4, 1.0e-3]},
                     "gamma": {"choice": [0.99, 0.995]}},
    "eval_freq": 1024, "eval_episodes": 2, "n_eval_envs": 2, "cpus_per_trial": 1,
    "max_failures": 1,
    # the rung at the end: ASHA stops neither trial, so both run their 3,072 steps
    "scheduler": {"grace_period": 3072, "reduction_factor": 2},
}


def _write(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


# ---------------------------------------------------------------- the sweep file

def test_shipped_sweep_file_loads() -> None:
    spec = load_sweep(ROOT / "agents" / "hyperparams" / "ppo_sweep.yml")
    assert spec.algo == "ppo" and Path(spec.config).name == "ppo.yml"
    assert {"learning_rate", "n_steps", "gamma", "ent_coef"} <= set(spec.search_space)
    assert spec.eval_freq > 0 and spec.scheduler["grace_period"] <= spec.timesteps
    cmd = equivalent_command(spec, {"learning_rate": 1e-4, "n_steps": 128})
    assert cmd[:2] == ["python", "train.py"] and "learning_rate=0.0001" in cmd
    # the equivalent command is a train.py command line
    args = train_cli.build_parser().parse_args([*cmd[2:], "--out", "x"])
    assert dict(args.hyperparam)["n_steps"] == 128


@pytest.mark.parametrize("change, match", [
    ({"search_space": {"n_stepz": {"choice": [64]}}}, "search_space has n_stepz"),
    ({"search_space": {"learning_rate": {"logunif": [1e-4, 1e-3]}}}, "expected one of"),
    ({"search_space": {"learning_rate": {"loguniform": [0.0, 1e-3]}}}, "low > 0"),
    ({"search_space": {"learning_rate": {"uniform": [1e-3, 1e-4]}}}, "low < high"),
    ({"search_space": {"n_steps": {"choice": [64, 40]}}}, "batch_size = 64 does not divide"),
    ({"search_space": {}}, "search_space is empty"),
    ({"evaluation": 3}, "unknown key"),
    ({"eval_episodes": 3}, "multiple of the 2 evaluation lanes"),
    ({"eval_freq": 0}, "eval_freq = 0"),
    ({"hyperparams": {"n_epochs": 1, "policy_kwargs": "dict(net_arch=[8])"}}, "string"),
    ({"scheduler": {"grace": 10}}, "scheduler has grace"),
])
def test_bad_sweep_files_are_refused_before_ray_starts(tmp_path: Path, change: dict,
                                                       match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_sweep(_write(tmp_path / "s.yml", {**TINY, **change}))


def test_missing_ray_tune_names_the_extra(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ImportError, match=r'pip install -e "\.\[tune\]"'):
        import_tune()
    sweep = _write(tmp_path / "s.yml", TINY)
    assert train_cli.main(["--sweep", str(sweep), "--out", str(tmp_path / "o")]) == 2
    assert '.[tune]' in capsys.readouterr().err


def test_cli_refuses_run_flags_with_sweep(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    sweep = _write(tmp_path / "s.yml", TINY)
    assert train_cli.main(["--sweep", str(sweep), "--out", str(tmp_path / "o"),
                           "--algo", "sac"]) == 2
    assert "from the sweep file (algo)" in capsys.readouterr().err
    assert train_cli.main(["--sweep", str(sweep)]) == 2  # neither --out nor --resume
    with pytest.raises(SystemExit):
        train_cli.main(["--out", str(tmp_path / "o"), "--samples", "3"])  # not a sweep


# ---------------------------------------------------------------- a sweep on Ray

def _fail_once(marker: str) -> Callable[[dict[str, Any], Path], None]:
    """A trial hook that fails the first trial to reach a report, once, right after that
    report's checkpoint (a nested function: Ray pickles it by value)."""

    def hook(metrics: dict[str, Any], run_dir: Path) -> None:
        import json as _json
        import os as _os

        from ray import tune as _tune

        if metrics["final"]:
            return
        try:
            _os.mkdir(marker)  # atomic: one trial wins
        except FileExistsError:
            return
        with open(_os.path.join(marker, "failed.json"), "w") as f:
            _json.dump({"trial_id": _tune.get_context().get_trial_id(),
                        "timesteps": metrics["timesteps"]}, f)
        raise RuntimeError("injected failure after the trial's first checkpoint")

    return hook


def _run_tiny_sweep(base: Path) -> dict[str, Any]:
    """The sweep: 2 trials of 3,072 steps, one of them failed after its first report."""
    from agents.sweep import run_sweep

    temp = Path(tempfile.mkdtemp(prefix="rt", dir="/tmp")) if len(str(base)) > 40 \
        else base / "ray"
    marker = str(base / "failed")
    spec = load_sweep(_write(base / "tiny.yml", TINY))
    try:
        result = run_sweep(spec, 2, base / "out", verbose=0, trial_hook=_fail_once(marker),
                           ray_init_kwargs={"num_cpus": 2, "_temp_dir": str(temp)})
    finally:
        shutil.rmtree(temp, ignore_errors=True)
    return {"result": result, "out": base / "out", "base": base,
            "failed": json.loads((Path(marker) / "failed.json").read_text())}


@needs_tune
def test_sweep_resumes_a_failed_trial_and_ships_the_best(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)  # a local Ray of its own
    sweep = _run_tiny_sweep(tmp_path)
    _check_failed_trial_resumed_from_its_checkpoint(sweep)
    _check_best_trial_is_a_run_folder_that_loads_and_plays(sweep)
    # a second sweep into the same folder is refused (it would mix two experiments)
    capsys.readouterr()
    assert train_cli.main(["--sweep", str(tmp_path / "tiny.yml"), "--out",
                           str(sweep["out"])]) == 2
    assert f"--resume {sweep['out']}" in capsys.readouterr().err


def _check_failed_trial_resumed_from_its_checkpoint(sweep: dict[str, Any]) -> None:
    out, failed = sweep["out"], sweep["failed"]
    assert failed["timesteps"] == 1024  # it failed right after its first checkpoint
    summary = json.loads((out / SWEEP_JSON).read_text())
    trials = {t["trial_id"]: t for t in summary["trials"]}
    assert len(trials) == 2 and all(t["status"] == "finished" for t in trials.values())
    again = trials[failed["trial_id"]]
    other = next(t for k, t in trials.items() if k != failed["trial_id"])
    # resumed at its checkpoint's 1,024 steps: the reports after the failure start there,
    # and the run took its 3,072 steps in all (from 0 it would have repeated 1,024)
    assert again["resumed_from"] == [1024] and other["resumed_from"] == []
    steps = [(e["timesteps"], e["started_at"]) for e in again["evaluations"] if not e["final"]]
    assert steps == [(1024, 0), (2048, 1024), (3072, 1024)], steps
    assert [e["timesteps"] for e in other["evaluations"] if not e["final"]] == [1024, 2048,
                                                                                 3072]
    assert again["timesteps"] == other["timesteps"] == 3072
    # the resumed trial's run folder says so too (train.py --resume's record)
    folder = Path(again["checkpoint"])
    info = json.loads((folder / "training.json").read_text())
    assert info["resumed_from"] == 1024 and info["num_timesteps"] == 3072
    assert info["history"][-1]["status"] == "running"  # the failed attempt's snapshot
    rows = [json.loads(line) for line in (folder / "evaluations.jsonl").read_text().splitlines()]
    assert [r["timesteps"] for r in rows] == [1024, 2048, 3072]
    # one CPU each: the env kernels and torch ran on one thread
    assert info["threads"]["torch_threads"] == 1 and info["threads"]["env_threads"] == "1"


def _check_best_trial_is_a_run_folder_that_loads_and_plays(sweep: dict[str, Any]) -> None:
    import gymnasium as gym

    from agents import make_controller
    from agents.bench.cli import main as bench_main
    from agents.ppo import check_model_dir

    out = sweep["out"]
    best = out / BEST_TRIAL
    summary = json.loads((out / SWEEP_JSON).read_text())
    assert summary["best_trial"] == str(best)
    scores = [t["mean_score"] for t in summary["trials"]]
    assert summary["best"]["mean_score"] == max(scores)
    check_model_dir(best, require_manifest=True)
    info = json.loads((best / "training.json").read_text())
    assert info["status"] == "finished" and info["num_timesteps"] == 3072
    for key, value in summary["best"]["params"].items():
        assert info["config"]["hyperparams"][key] == pytest.approx(value)
    first = (info["history"] or [info])[0]["command"]  # the run's first segment
    assert first[:2] == ["python", "train.py"] and "-H" in first and "--sweep" not in first
    assert not (best / "tb").exists()
    ctrl = make_controller("ppo", path=best)
    env = gym.make("LSDiffCorner-v0")
    obs, _ = env.reset(seed=0)
    done, steps, state = False, 0, None
    while not done:
        action, state = ctrl.predict(obs, state)
        obs, _, terminated, truncated, _ = env.step(np.asarray(action, np.float32))
        done, steps = terminated or truncated, steps + 1
    assert steps > 10
    bench = sweep["base"] / "bench"
    assert bench_main(["--controllers", f"open,best=sb3:{best}", "--episodes", "1",
                       "--envs", "LSDiffCorner-v0", "--out", str(bench), "--no-plots",
                       "--no-progress"]) == 0
    results = json.loads((bench / "results.json").read_text())
    assert results["complete"] and np.isfinite(results["summary"]["best"]["score"]["mean"])


@needs_tune
def test_asha_records_the_trials_it_stops(tmp_path: Path) -> None:
    """A trial without its final report was stopped by ASHA (recorded) or interrupted with
    the sweep; the scheduler pickles by reference, for Tuner.restore in a new process."""
    import pickle
    import subprocess
    from types import SimpleNamespace

    import agents.sweep as sweep_module

    record = tmp_path / "stopped.json"
    asha = sweep_module.RecordingASHA(record=str(record), time_attr="timesteps",
                                      metric="mean_score", mode="max", max_t=100,
                                      grace_period=10, reduction_factor=2)
    good, bad = SimpleNamespace(trial_id="good"), SimpleNamespace(trial_id="bad")
    for trial in (good, bad):
        asha.on_trial_add(None, trial)
    assert asha.on_trial_result(None, good, {"timesteps": 10, "mean_score": 5.0}) == "CONTINUE"
    assert asha.on_trial_result(None, bad, {"timesteps": 10, "mean_score": 1.0}) == "STOP"
    assert json.loads(record.read_text()) == ["bad"]
    (tmp_path / "asha.pkl").write_bytes(pickle.dumps(asha))
    code = ("import pickle, sys; a = pickle.loads(open(sys.argv[1], 'rb').read()); "
            "print(type(a).__module__, type(a).__name__, a.record)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "asha.pkl")], cwd=ROOT,
                         capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.split() == ["agents.sweep", "RecordingASHA", str(record)]
