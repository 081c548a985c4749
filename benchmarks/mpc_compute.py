"""Compute of the model-predictive controllers: wall time per decision and per episode.

::

    python benchmarks/mpc_compute.py [--envs ID,ID] [--episodes 4] [--controllers mpc,...]

For each id, each controller plays ``--episodes`` episodes (seeds from the tuning range,
never reported) as the lanes of one vector env, as ``lsdiff-bench`` runs it, and the
script prints a Markdown table: per decision, the wall time of planning one lane
(milliseconds, the batch's time shared equally among the lanes deciding at that step;
median and 90th percentile), and per episode, the run's wall time over its episodes
(seconds: decisions, estimates and the environment), with the state machine's for scale.
Batched lanes share the compiled kernel's calls, so more lanes per call cost less each:
compare runs with the same ``--episodes``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents import make_controller
from agents.bench.rollout import run_episodes
from agents.bench.suite import SUITE_IDS, TUNE_SEEDS, calibration

#: first seed of the episodes timed here (in the tuning range)
FIRST_SEED = 90_000


def main(argv: list[str] | None = None) -> int:
    """Print the compute table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", default=",".join(SUITE_IDS), help="ids, comma-separated "
                    "(default: the suite)")
    ap.add_argument("--episodes", type=int, default=4, help="episodes per id (default 4)")
    ap.add_argument("--controllers", default="mpc,mpc_privileged",
                    help="model-based controllers, comma-separated")
    args = ap.parse_args(argv)
    if args.episodes < 1 or FIRST_SEED + args.episodes > TUNE_SEEDS.stop:
        ap.error(f"--episodes {args.episodes}: expected 1..{TUNE_SEEDS.stop - FIRST_SEED}")
    seeds = list(range(FIRST_SEED, FIRST_SEED + args.episodes))
    print("| id | controller | ms per decision (median, p90) | s per episode | "
          "state machine, s per episode |")
    print("|---|---|---|---|---|")
    for env_id in args.envs.split(","):
        sm = make_controller("state_machine", **calibration("state_machine", env_id))
        t0 = time.perf_counter()
        run_episodes([sm], env_id, seeds)
        sm_s = (time.perf_counter() - t0) / len(seeds)
        for name in args.controllers.split(","):
            ctrl = make_controller(name, **calibration(name, env_id))
            t0 = time.perf_counter()
            run_episodes([ctrl], env_id, seeds)
            per_episode = (time.perf_counter() - t0) / len(seeds)
            ms = np.array(ctrl.timing.decision_ms)
            print(f"| {env_id} | {name} | {np.median(ms):.0f}, {np.percentile(ms, 90):.0f} | "
                  f"{per_episode:.2f} | {sm_s:.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
