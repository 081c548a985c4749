"""The files of a training run's directory, each written atomically (a temporary file, then
``os.replace``), so that a run killed at any moment (even SIGKILL) leaves whole files::

    model.zip, vecnormalize.pkl, manifest.json   the model (agents.ppo loads it)
    checkpoints/step_<N>/, checkpoints/latest.json   the newest KEEP_CHECKPOINTS checkpoints
    evaluations.jsonl                            one line per evaluation
    learning_curve.png                           eval return and score vs timesteps
    training.json                                command, seed, timesteps, wall time, versions

A checkpoint is written into a fresh directory that is renamed into place, then
``latest.json`` is replaced: resuming (:func:`latest_checkpoint`) always finds a complete
one, and loses at most one checkpoint interval. A Ctrl-C during a write is held until the
file is whole (:func:`ctrl_c_held`).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .ppo import MODEL_FILE, VECNORM_FILE, check_model_dir, write_manifest

if TYPE_CHECKING:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

TRAINING_JSON = "training.json"
EVALUATIONS_FILE = "evaluations.jsonl"
CURVE_FILE = "learning_curve.png"
CHECKPOINTS = "checkpoints"
LATEST = "latest.json"
#: checkpoints kept on disk (the newest ones)
KEEP_CHECKPOINTS = 2


def replace_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_model_files(model: PPO, vec_normalize: VecNormalize, directory: Path,
                base: str | None = None) -> None:
    """Save the model and the statistics into ``directory``, each file atomically; the
    manifest records the step count and, for a residual policy, its ``base`` controller."""
    for name, save in ((MODEL_FILE, model.save), (VECNORM_FILE, vec_normalize.save)):
        tmp = directory / f".{name}.tmp"
        save(str(tmp))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, directory / name)
    write_manifest(directory, num_timesteps=int(model.num_timesteps),
                   **({} if base is None else {"base": base}))


@contextmanager
def ctrl_c_held() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) while a checkpoint is written, then raise KeyboardInterrupt.

    An interrupt in the middle of ``torch.save`` leaves a half-written zip and surfaces as
    a RuntimeError from its writer, not as KeyboardInterrupt, so the run would end as a
    failure instead of saving; held, it lands between two whole files.
    """
    if (threading.current_thread() is not threading.main_thread()  # handlers: main only
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):  # nohup: no Ctrl-C to hold
        yield
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt


def save_checkpoint(run_dir: Path, model: PPO, vec_normalize: VecNormalize,
                    wall_time_s: float, base: str | None = None) -> Path:
    """Write ``checkpoints/step_<N>`` (renamed into place whole) and point ``latest.json``
    at it; keep the newest :data:`KEEP_CHECKPOINTS`. A Ctrl-C during the write is held
    until the checkpoint is complete."""
    with ctrl_c_held():
        return _write_checkpoint(Path(run_dir), model, vec_normalize, wall_time_s, base)


def _write_checkpoint(run_dir: Path, model: PPO, vec_normalize: VecNormalize,
                      wall_time_s: float, base: str | None) -> Path:
    root = run_dir / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    final = root / f"step_{steps:012d}"
    tmp = root / f".tmp_step_{steps:012d}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    save_model_files(model, vec_normalize, tmp, base)
    replace_json(tmp / "state.json", {"num_timesteps": steps, "wall_time_s": wall_time_s})
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    replace_json(root / LATEST, {"checkpoint": final.name, "num_timesteps": steps,
                                  "wall_time_s": wall_time_s})
    for old in sorted(root.glob("step_*"))[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def latest_checkpoint(run_dir: Path) -> tuple[Path, dict[str, Any]]:
    """The newest complete checkpoint of a run and its ``latest.json``."""
    latest = Path(run_dir) / CHECKPOINTS / LATEST
    if not latest.is_file():
        raise ValueError(f"{run_dir} has no checkpoint ({latest} missing): resume needs a run "
                         f"of train.py that got past its first --checkpoint-freq steps")
    state = json.loads(latest.read_text())
    return check_model_dir(latest.parent / state["checkpoint"]), state


def read_evaluations(run_dir: Path) -> list[dict[str, Any]]:
    """The rows of ``evaluations.jsonl`` (empty if the run never evaluated)."""
    path = Path(run_dir) / EVALUATIONS_FILE
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def plot_learning_curve(run_dir: Path) -> Path | None:
    """Draw ``learning_curve.png`` (eval return and score vs timesteps); None if no evals."""
    rows = read_evaluations(run_dir)
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["timesteps"] for r in rows])
    fig, (ax_r, ax_s) = plt.subplots(2, 1, sharex=True, figsize=(6.4, 5.6))
    mean = np.array([r["mean_reward"] for r in rows])
    std = np.array([r["std_reward"] for r in rows])
    ax_r.plot(steps, mean, marker="o", ms=3, label="mean")
    ax_r.fill_between(steps, mean - std, mean + std, alpha=0.25,
                      label=f"± 1 std over {rows[-1]['episodes']} episodes")
    ax_r.legend(loc="lower right")
    ax_r.set_ylabel("eval mean return")
    ax_s.plot(steps, [r["mean_score"] for r in rows], marker="o", ms=3, color="C1")
    ax_s.set_ylabel("eval mean score (m/s)")
    ax_s.set_xlabel("environment steps")
    for ax in (ax_r, ax_s):
        ax.grid(alpha=0.3)
    info = read_json(Path(run_dir) / TRAINING_JSON)
    envs = info.get("envs") or [info.get("env_id", "")]
    where = envs[0] if len(envs) == 1 else f"{len(envs)} scenarios"
    base = f", residual over {info['residual']}" if info.get("residual") else ""
    ax_r.set_title(f"PPO on {where}{base}")
    fig.tight_layout()
    path = Path(run_dir) / CURVE_FILE
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def read_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.is_file() else {}


__all__ = ["CHECKPOINTS", "CURVE_FILE", "EVALUATIONS_FILE", "KEEP_CHECKPOINTS", "LATEST",
           "TRAINING_JSON", "ctrl_c_held", "latest_checkpoint", "plot_learning_curve",
           "read_evaluations", "read_json", "replace_json", "save_checkpoint",
           "save_model_files"]
