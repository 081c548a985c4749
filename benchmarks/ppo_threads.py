"""PPO training time under each thread setting: is ``train.py``'s default the fast one?

Runs ``train.py`` for a short budget in a fresh process per setting (no evaluation, no
TensorBoard, no progress bar, one checkpoint at the end), the settings alternating over
``--repeats`` rounds so that a change of machine load hits them all alike, and prints
the median training wall time of each (after one untimed warm-up run that fills the
compile cache) (``training.json``'s ``wall_time_s``: the PPO
loop, without Python's start-up or the imports) and the default's ratio to the best::

    python benchmarks/ppo_threads.py [--timesteps 65536] [--repeats 3] [--n-envs 64]

Settings: the default (one torch thread, the env's measured kernel choice), serial env
kernels (``--env-threads 1``), env kernels on every core (``--env-threads <cores>``) and
torch's own default of one thread per core (``--torch-threads 0``).  Ends with one JSON
line (``{"ppo_threads": {...}}``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def settings() -> dict[str, list[str]]:
    """Setting name -> extra ``train.py`` flags."""
    cores = len(os.sched_getaffinity(0))
    return {
        "default (torch 1, env measured)": [],
        "env serial": ["--env-threads", "1"],
        f"env {cores} threads": ["--env-threads", str(cores)],
        "torch default threads": ["--torch-threads", "0"],
    }


def train_seconds(flags: list[str], timesteps: int, n_envs: int | None) -> float:
    """Wall time of the PPO loop of one fresh ``train.py`` run with ``flags``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        cmd = [sys.executable, str(ROOT / "train.py"), "--out", str(out), "--timesteps",
               str(timesteps), "--eval-freq", "0", "--checkpoint-freq", str(10 * timesteps),
               "--no-progress", "--no-tensorboard", *flags]
        if n_envs is not None:
            cmd += ["--n-envs", str(n_envs)]
        subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        return float(json.loads((out / "training.json").read_text())["wall_time_s"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timesteps", type=int, default=65536, help="PPO steps per run")
    ap.add_argument("--n-envs", type=int, default=None,
                    help="vector env lanes (default: the YAML's; from 32 the env's kernels "
                         "can run parallel)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds over the settings")
    args = ap.parse_args(argv)
    if args.timesteps < 1 or args.repeats < 1:
        ap.error("--timesteps and --repeats must be >= 1")
    train_seconds([], 2048, args.n_envs)  # warm-up: fills the compile cache, not timed
    times: dict[str, list[float]] = {name: [] for name in settings()}
    for r in range(args.repeats):
        for name, flags in settings().items():
            times[name].append(train_seconds(flags, args.timesteps, args.n_envs))
            print(f"round {r + 1}/{args.repeats}: {name}: {times[name][-1]:.1f} s",
                  file=sys.stderr)
    med = {name: statistics.median(t) for name, t in times.items()}
    best = min(med.values())
    default = next(iter(med))
    print(f"PPO, {args.timesteps} steps, {args.n_envs or 'the YAML'} lanes, median of "
          f"{args.repeats} fresh processes "
          f"({len(os.sched_getaffinity(0))} cores)")
    print("| setting | training wall time, s | / best |\n|---|---|---|")
    for name, sec in med.items():
        print(f"| {name} | {sec:.1f} | {sec / best:.2f} |")
    print(json.dumps({"ppo_threads": {"timesteps": args.timesteps, "n_envs": args.n_envs,
                                      "median_seconds": med,
                                      "default_over_best": med[default] / best}}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
