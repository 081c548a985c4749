"""Publish a training run as a shipped model: copy its files into ``agents/pretrained/ppo/``
(a residual run: ``agents/pretrained/ppo_residual/``) with a SHA-256 manifest and a README
written from its ``training.json`` (``python train.py --publish DIR``). A run of any
algorithm (``train.py --algo``) publishes the same way; the manifest records it
(``"algo"``), and ``make_controller("ppo")`` (``"ppo_residual"``) loads it."""

from __future__ import annotations

import datetime as _dt
import logging
import shlex
import shutil
from pathlib import Path
from typing import Any

import yaml

from .ppo import (
    MANIFEST_FILE,
    MODEL_FILE,
    PRETRAINED_DIR,
    PRETRAINED_RESIDUAL_DIR,
    VECNORM_FILE,
    check_model_dir,
    manifest_algo,
    write_manifest,
)
from .run_files import CURVE_FILE, TRAINING_JSON, read_evaluations, read_json

logger = logging.getLogger(__name__)

_README = """# The shipped {algo_title} model

`agents.make_controller("{controller}")` loads `model.zip` and `vecnormalize.pkl` from this
directory after checking them against the SHA-256 in `manifest.json`. Loading a model runs
pickled code: load only files you trust.

| | |
|---|---|
| algorithm | {algo_title} (stable-baselines3) |
| environments | {envs} |
| policy | {policy} |
| command | {command} |
| seed | {seed} |
| timesteps | {num_timesteps:,} |
| lanes (n_envs) | {n_envs} |
| wall time | {wall_time} ({steps_per_s} steps/s) |
| threads | {cpu_count} CPUs; torch {torch_threads}, env kernels {env_threads} |
| device | {device} |
| {eval_label} | {last_eval} |
| versions | {versions} |
| published from | `{source}` ({which} model) |

![learning curve](learning_curve.png)

Hyperparameters (rl-zoo3 format, as trained):

```yaml
{hyperparams}```

Publish another run with `python train.py --publish DIR` (this file, the manifest and the
model files are rewritten from `DIR/training.json`).
"""


def _commands(info: dict[str, Any]) -> str:
    """The command lines of a run, first to last (a resumed run's history holds the
    earlier attempts), as markdown code joined by "then"."""
    lines = [h["command"] for h in info.get("history", []) if h.get("command")]
    lines.append(info.get("command", []))
    return ", then ".join(f"`{shlex.join(c)}`" for c in lines)


def _shown_path(path: Path) -> str:
    """``path`` as the published README shows it: relative to the working directory when it
    lies under it (a run directory inside the repository), else as given."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def publish(run_dir: Path, dest: Path | None = None, best: bool = False) -> Path:
    """Copy a finished run into ``dest`` and record it: by default the model the ``ppo``
    controller loads (``agents/pretrained/ppo/``), or for a residual run the one
    ``ppo_residual`` loads (``agents/pretrained/ppo_residual/``).

    Copies the model files (of ``run_dir``, or of ``run_dir/best`` with ``best=True``),
    ``training.json`` and the learning curve, writes ``manifest.json`` (SHA-256 of the
    model files) and ``README.md`` from ``training.json``.
    """
    run_dir = Path(run_dir).resolve()
    source = check_model_dir(run_dir / "best" if best else run_dir)
    info = read_json(run_dir / TRAINING_JSON)
    if not info:
        raise ValueError(f"{run_dir / TRAINING_JSON} missing: publish the --out directory of a "
                         f"train.py run")
    base = info["config"].get("residual")
    if dest is None:
        dest = PRETRAINED_DIR if base is None else PRETRAINED_RESIDUAL_DIR
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for name in (MODEL_FILE, VECNORM_FILE):
        shutil.copyfile(source / name, dest / name)
    shutil.copyfile(run_dir / TRAINING_JSON, dest / TRAINING_JSON)
    if (run_dir / CURVE_FILE).is_file():
        shutil.copyfile(run_dir / CURVE_FILE, dest / CURVE_FILE)
    steps = read_json(source / MANIFEST_FILE).get("num_timesteps", info.get("num_timesteps"))
    # the model's own manifest names its algorithm (a run from before --algo: PPO)
    algo = manifest_algo(source)
    write_manifest(dest, algo=algo, num_timesteps=steps, env_id=info["env_id"],
                   seed=info["seed"], **({} if base is None else {"base": base}))
    evals = read_evaluations(run_dir) or info.get("evaluations") or [{}]
    # the shipped model's own evaluation: the best one for --publish-best
    last = (max(evals, key=lambda r: (r["mean_score"], r["mean_reward"]))
            if best and evals[0] else evals[-1])
    wall = float(info.get("wall_time_s", 0.0))
    threads = info.get("threads", {})
    (dest / "README.md").write_text(_README.format(
        algo_title=algo.upper(), controller="ppo" if base is None else "ppo_residual",
        envs=", ".join(f"`{e}`" for e in info.get("envs") or [info["env_id"]]),
        policy=("plain" if base is None else f"residual over `{base}` (its action plus the "
                f"policy's; agents/residual.py)"),
        command=_commands(info), seed=info["seed"],
        num_timesteps=int(steps or 0), n_envs=info.get("n_envs"),
        wall_time=str(_dt.timedelta(seconds=round(wall))), steps_per_s=info.get("steps_per_s"),
        cpu_count=threads.get("cpu_count"), torch_threads=threads.get("torch_threads"),
        env_threads=threads.get("env_threads"), device=info.get("device"),
        last_eval=(f"return {last['mean_reward']:.2f}, score {last['mean_score']:.2f} m/s, "
                   f"success {100 * last['success_rate']:.0f} % over {last['episodes']} "
                   f"episodes at {last['timesteps']:,} steps"
                   + (f", {_dt.timedelta(seconds=round(last['wall_time_s']))} into the run"
                      if "wall_time_s" in last else "")) if last else "none",
        eval_label="best evaluation" if best else "last evaluation",
        versions=", ".join(f"{k} {v}" for k, v in info.get("versions", {}).items()
                           if k != "platform"),
        source=_shown_path(run_dir), which="best-evaluation" if best else "final",
        hyperparams=yaml.safe_dump(info["config"]["hyperparams"], sort_keys=True)))
    logger.info("published %s into %s", source, dest)
    return dest


__all__ = ["publish"]
