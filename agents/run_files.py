"""The files of a training run's directory, each written atomically (a temporary file, then
``os.replace``), so that a run killed at any moment (even SIGKILL) leaves whole files::

    model.zip, vecnormalize.pkl, manifest.json   the model (agents.ppo loads it)
    checkpoints/step_<N>/, checkpoints/latest.json   the newest KEEP_CHECKPOINTS checkpoints
    checkpoints/step_<N>/replay_buffer.pkl       an off-policy model's replay buffer (SAC, TD3)
    evaluations.jsonl                            one line per evaluation
    learning_curve.png                           eval return and score vs timesteps
    training.json                                command, seed, timesteps, wall time, versions

A checkpoint is written into a fresh directory that is renamed into place, then
``latest.json`` is replaced: resuming (:func:`latest_checkpoint`) always finds a complete
one, and loses at most one checkpoint interval. A Ctrl-C during a write is held until the
file is whole (:func:`ctrl_c_held`).

Every manifest records the algorithm (``"algo"``, :data:`agents.zoo_config.ALGOS`). The
checkpoint of an off-policy model also holds its replay buffer (:data:`REPLAY_BUFFER_FILE`,
``model.save_replay_buffer``), its size and SHA-256 recorded in the checkpoint's
``state.json`` (:func:`load_checkpoint_replay_buffer` checks them before unpickling it), so
that a resumed SAC or TD3 run goes on learning from the data it had gathered. The final and
best model directories hold no buffer (acting does not need one).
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

from .ppo import (
    MODEL_FILE,
    VECNORM_FILE,
    ModelDirError,
    check_model_dir,
    sha256_file,
    write_manifest,
)

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

TRAINING_JSON = "training.json"
EVALUATIONS_FILE = "evaluations.jsonl"
CURVE_FILE = "learning_curve.png"
CHECKPOINTS = "checkpoints"
LATEST = "latest.json"
#: checkpoints kept on disk (the newest ones)
KEEP_CHECKPOINTS = 2
#: an off-policy model's replay buffer in a checkpoint (``model.save_replay_buffer``)
REPLAY_BUFFER_FILE = "replay_buffer.pkl"


def algo_name(model: BaseAlgorithm) -> str:
    """The :data:`agents.zoo_config.ALGOS` name of a model (``SAC`` -> ``"sac"``)."""
    from .zoo_config import ALGOS

    for name, cls in ALGOS.items():
        if type(model) is cls:
            return name
    raise ValueError(f"{type(model).__name__} is not one of the algorithms train.py trains "
                     f"({', '.join(ALGOS)})")


def replace_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=2, default=str)
        f.write("\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def save_model_files(model: BaseAlgorithm, vec_normalize: VecNormalize, directory: Path,
                     base: str | None = None) -> None:
    """Save the model and the statistics into ``directory``, each file atomically; the
    manifest records the algorithm, the step count and, for a residual policy, its ``base``
    controller."""
    for name, save in ((MODEL_FILE, model.save), (VECNORM_FILE, vec_normalize.save)):
        tmp = directory / f".{name}.tmp"
        save(str(tmp))
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, directory / name)
    write_manifest(directory, algo=algo_name(model), num_timesteps=int(model.num_timesteps),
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


def save_checkpoint(run_dir: Path, model: BaseAlgorithm, vec_normalize: VecNormalize,
                    wall_time_s: float, base: str | None = None) -> Path:
    """Write ``checkpoints/step_<N>`` (renamed into place whole) and point ``latest.json``
    at it; keep the newest :data:`KEEP_CHECKPOINTS`. An off-policy model's replay buffer
    goes into the checkpoint too (:data:`REPLAY_BUFFER_FILE`). A Ctrl-C during the write
    is held until the checkpoint is complete."""
    with ctrl_c_held():
        return _write_checkpoint(Path(run_dir), model, vec_normalize, wall_time_s, base)


def _write_checkpoint(run_dir: Path, model: BaseAlgorithm, vec_normalize: VecNormalize,
                      wall_time_s: float, base: str | None) -> Path:
    root = run_dir / CHECKPOINTS
    root.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    final = root / f"step_{steps:012d}"
    tmp = root / f".tmp_step_{steps:012d}"
    # a run killed while writing leaves its half checkpoint (with an off-policy model's
    # replay buffer, tens of MB): one process writes a run, so any left over is stale
    for stale in root.glob(".tmp_step_*"):
        shutil.rmtree(stale, ignore_errors=True)
    tmp.mkdir()
    save_model_files(model, vec_normalize, tmp, base)
    state: dict[str, Any] = {"num_timesteps": steps, "wall_time_s": wall_time_s}
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:  # off-policy: the data it learns from is part of its state
        model.save_replay_buffer(tmp / REPLAY_BUFFER_FILE)
        with open(tmp / REPLAY_BUFFER_FILE, "rb") as f:
            os.fsync(f.fileno())
        state["replay_buffer"] = {"file": REPLAY_BUFFER_FILE, "size": int(buffer.size()),
                                  "transitions": int(buffer.size()) * int(buffer.n_envs),
                                  "sha256": sha256_file(tmp / REPLAY_BUFFER_FILE)}
    replace_json(tmp / "state.json", state)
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


def load_checkpoint_replay_buffer(model: BaseAlgorithm, ckpt: Path) -> dict[str, Any]:
    """Restore the replay buffer a checkpoint holds into an off-policy ``model`` (after its
    SHA-256 check against ``state.json``; a pickle runs code); return what ``state.json``
    records of it (``size``: rows of ``n_envs`` transitions, ``transitions``).

    Raises
    ------
    ModelDirError
        if the checkpoint has no buffer, it fails its check, or its size is not the one
        recorded.
    """
    ckpt = Path(ckpt)
    record = read_json(ckpt / "state.json").get("replay_buffer")
    path = ckpt / (record or {}).get("file", REPLAY_BUFFER_FILE)
    if not record or not path.is_file():
        raise ModelDirError(f"{ckpt} holds no replay buffer ({path.name}, recorded in "
                            f"state.json): it was not written by this train.py for an "
                            f"off-policy algorithm; start a new run")
    actual = sha256_file(path)
    if actual != record.get("sha256"):
        raise ModelDirError(f"{path} has SHA-256 {actual}, but {ckpt / 'state.json'} records "
                            f"{record.get('sha256')}: the file was changed or truncated; "
                            f"refusing to unpickle it")
    model.load_replay_buffer(path)
    size = int(model.replay_buffer.size())
    if size != record["size"]:
        raise ModelDirError(f"{path} holds {size} rows, {ckpt / 'state.json'} records "
                            f"{record['size']}")
    return record


def read_evaluations(run_dir: Path) -> list[dict[str, Any]]:
    """The rows of ``evaluations.jsonl`` (empty if the run never evaluated)."""
    path = Path(run_dir) / EVALUATIONS_FILE
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def resume_points(info: dict[str, Any]) -> list[int]:
    """The step counts where the resumed segments of a run started, from its
    ``training.json``: the current segment's ``resumed_from``, and for each earlier resume
    the step count its predecessor ended at (``history``; a run ends with a checkpoint, so a
    resume starts there), unknown (left out) after a killed segment."""
    history = list(info.get("history") or [])
    points: list[int] = []
    for k in range(1, len(history)):  # segment k of history resumed from segment k - 1
        end = history[k - 1].get("num_timesteps")
        if end is not None:
            points.append(int(end))
    if info.get("resumed_from") is not None:
        points.append(int(info["resumed_from"]))
    return sorted(set(points))


def _evaluation_note(info: dict[str, Any], rows: list[dict[str, Any]]) -> str:
    """Which episodes every evaluation plays: their number and seeds."""
    config = info.get("config") or {}
    episodes = int(rows[-1].get("episodes") or config.get("eval_episodes") or 0)
    envs = config.get("envs") or info.get("envs") or [config.get("env_id")]
    lanes = int(config.get("n_eval_envs") or 0) * len([e for e in envs if e])
    base = config.get("eval_seed_base")
    if base is None:
        from .bench.suite import PPO_EVAL_SEED_BASE

        base = PPO_EVAL_SEED_BASE
    if lanes:
        per = f", {episodes // lanes} each" if episodes % lanes == 0 else ""
        return (f"every point: the same {episodes} evaluation episodes, {lanes} lanes seeded "
                f"{base}-{int(base) + lanes - 1}{per}, reseeded before each evaluation")
    return f"every point: the same {episodes} evaluation episodes (seeds from {base})"


def _mean_interval(mean: np.ndarray, std: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The 95 % t-interval of a mean over ``n`` episodes from their std (numpy's, ddof 0)."""
    if n < 2:
        return mean, mean
    from scipy.stats import t

    half = float(t.ppf(0.975, n - 1)) * std * np.sqrt(n / (n - 1)) / np.sqrt(n)
    return mean - half, mean + half


#: the least y span of the score panel (m/s): about what separates the benchmark's rules, so
#: that evaluation noise of a few tenths does not fill the axis as if it were a trend
SCORE_SPAN = 2.0


def plot_learning_curve(run_dir: Path) -> Path | None:
    """Draw ``learning_curve.png`` (eval return and score vs timesteps); None if no evals.

    The return panel shows the mean with its 95 % interval (t over the episodes, shaded)
    and the episodes' spread (+- 1 std, dotted); the score panel spans at least
    :data:`SCORE_SPAN` m/s and marks success rates below 100 %; dashed vertical lines mark
    where resumed segments started (:func:`resume_points`), a star the best evaluation (the
    model in ``best/``); a note says which episodes every evaluation plays."""
    rows = read_evaluations(run_dir)
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    info = read_json(Path(run_dir) / TRAINING_JSON)
    steps = np.array([r["timesteps"] for r in rows], dtype=float)
    mean = np.array([r["mean_reward"] for r in rows])
    std = np.array([r["std_reward"] for r in rows])
    score = np.array([r["mean_score"] for r in rows])
    n = int(rows[-1].get("episodes") or 0)
    fig, (ax_r, ax_s) = plt.subplots(2, 1, sharex=True, figsize=(7.6, 6.4),
                                     layout="constrained")
    low, high = _mean_interval(mean, std, n)
    ax_r.fill_between(steps, low, high, color="C0", alpha=0.25, lw=0,
                      label="95 % interval of the mean")
    for sign in (-1.0, 1.0):
        ax_r.plot(steps, mean + sign * std, color="C0", lw=0.8, ls=":",
                  label=f"± 1 std of the {n} episodes" if sign > 0 else None)
    ax_r.plot(steps, mean, marker="o", ms=3, color="C0", label="mean")
    ax_r.set_ylabel("evaluation return (-)")
    ax_s.plot(steps, score, marker="o", ms=3, color="C1", label="mean score")
    centre = 0.5 * (score.max() + score.min())
    half = max(0.5 * (score.max() - score.min()) * 1.15, SCORE_SPAN / 2)
    ax_s.set_ylim(centre - half, centre + half)
    ax_s.set_ylabel("evaluation mean score (m/s)")
    ax_s.set_xlabel("environment steps")
    ax_s.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:,.0f}"))
    success = np.array([r.get("success_rate", np.nan) for r in rows], dtype=float)
    for x, y, rate in zip(steps, score, success, strict=True):
        if np.isfinite(rate) and rate < 1.0:
            ax_s.annotate(f"{100 * rate:.0f} %", (x, y), xytext=(0, -11),
                          textcoords="offset points", ha="center", fontsize=6.5, color="0.35")
    best = max(range(len(rows)), key=lambda j: (score[j], mean[j]))
    for ax, values in ((ax_r, mean), (ax_s, score)):
        ax.plot(steps[best], values[best], marker="*", ms=12, color="k", ls="none",
                label="best (saved in best/)", zorder=4)
    for k, at in enumerate(resume_points(info)):
        for ax in (ax_r, ax_s):
            ax.axvline(at, color="0.3", ls="--", lw=1.0,
                       label="resumed from a checkpoint" if k == 0 else None)
        ax_s.annotate(f"resumed at {at:,}", (at, 1.0), xycoords=("data", "axes fraction"),
                      xytext=(3, -3), textcoords="offset points", va="top", fontsize=7.5,
                      color="0.3")
    for ax in (ax_r, ax_s):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    envs = info.get("envs") or [info.get("env_id", "")]
    where = envs[0] if len(envs) == 1 else f"{len(envs)} scenarios"
    base = f", residual over {info['residual']}" if info.get("residual") else ""
    note = _evaluation_note(info, rows)
    if any(np.isfinite(success) & (success < 1.0)):
        note += "; % below a point: success rate"
    ax_r.set_title(f"{info.get('algo', 'ppo').upper()} on {where}{base}", fontsize=11)
    fig.text(0.01, 0.0, note, fontsize=7.5, color="0.25", ha="left", va="bottom",
             wrap=True)
    fig.get_layout_engine().set(rect=(0, 0.035, 1, 0.965))
    path = Path(run_dir) / CURVE_FILE
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def read_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.is_file() else {}


__all__ = ["CHECKPOINTS", "CURVE_FILE", "EVALUATIONS_FILE", "KEEP_CHECKPOINTS", "LATEST",
           "REPLAY_BUFFER_FILE", "TRAINING_JSON", "algo_name", "ctrl_c_held",
           "latest_checkpoint", "load_checkpoint_replay_buffer", "plot_learning_curve",
           "read_evaluations", "read_json", "replace_json", "resume_points", "save_checkpoint",
           "save_model_files"]
