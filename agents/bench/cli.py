"""``lsdiff-bench``: controllers on the benchmark suite, with confidence intervals.

Usage::

    lsdiff-bench --controllers open,locked,phase_rule,state_machine,ppo \\
        --episodes 60 --seed 0 --out runs/bench
    lsdiff-bench --controllers state_machine,mine=my_pkg.policies:policy,sb3:runs/sac \\
        --episodes 120 --seed 0 --out runs/mine

(or ``python -m agents.benchmark ...``; :func:`agents.benchmark.evaluate` from Python).
``--executor ray [--address HOST:PORT] [--chunk N]`` runs the episodes as tasks on a Ray
cluster, with the same ``results.json`` (:mod:`agents.bench.executors`, docs/cluster.md).
A controller is a built-in name, ``module.path:attr``, a plugin's entry-point name,
``sb3:PATH``, ``onnx:PATH`` or ``torchscript:PATH``, each optionally ``DISPLAY=``-prefixed
(:mod:`agents.bench.specs`). Every controller plays exactly the same episodes:
episode k of each scenario id (default :data:`agents.bench.suite.SUITE_IDS`) starts from seed
``eval_seeds(S, N)[k]`` (:func:`agents.bench.suite.eval_seeds`). The episodes of one id, every
controller on every seed, are the lanes of one native vector env, each lane reset once with
its seed and its first episode recorded (:func:`agents.bench.rollout.run_episodes`).

Per episode (SI units): ``outcome``, ``score`` (:func:`lsdiff_env.episode_score`),
and the environment's final info: ``exit_speed`` (m/s), ``corner_time`` (s; NaN, written
``null``, when the episode ended before the corner), ``max_abs_beta`` (rad),
``yaw_rate_rms_error`` (rad/s), ``mean_p`` (applied clutch force / p_max over the control
steps), ``clutch_heat`` (J, the clutch's slip energy); and ``return``.

Statistics (all deterministic, :mod:`agents.bench.stats`):

* mean and 95 % confidence interval of every metric: Student t-interval
  ``mean +- t(0.975, n - 1) s / sqrt(n)`` over the episodes where the metric is defined
  (``null`` when fewer than two are);
* ``success_rate``: share of episodes with ``outcome == "exit"``;
* paired difference against the reference controller (``--reference``, default
  ``state_machine``): per episode ``d = controller - reference`` on the same seed, its mean
  and t-interval, and the shares of episodes where the controller is better and worse
  (by the metric's direction: higher score, exit speed, return and success, lower corner
  time, sideslip, yaw-rate error and clutch heat; ``mean_p`` has no direction);
* with ``--oracle FILE`` (see :func:`read_oracle`), the share of the oracle's headroom a
  controller captures, ``(controller - best rule) / (oracle - best rule)`` on the mean
  score, per id and over the suite (a ratio of the means over all the ids' episodes, not
  a mean of the ids' shares); the gain ``controller - best rule`` is paired per episode
  when the best rule is one of the controllers run, the headroom then taken over the same
  rule episodes (see :func:`agents.bench.stats.headroom`). Its interval is Fieller's for a
  ratio (:func:`agents.bench.stats.headroom_share`): paired per episode where the file
  holds the oracle's per-seed scores (``oracle_scores``) and the best rule was run; else
  from the gain's interval and the headroom's own (``ci95_mps``) as independent, which
  widens it; ``null`` where the headroom's interval reaches 0. A file with neither gives
  the gain's interval over a fixed headroom. SHARE's ``interval_kind`` says which.

Output: a markdown table on stdout (100 columns; ``--wide``: every metric and id), every
table in ``OUT/summary.md``; ``OUT/results.json``, identical for the same arguments on
the same installation (NaN written as ``null``; the JSON Schema ships as
``agents/bench/results.schema.json``)::

    {"schema_version": 2, "suite_version": str,   # agents.bench.suite.SUITE_VERSION
     "complete": bool, "env_ids_completed": [env_id, ...],
     "error": null | {"controller", "env_id", "seeds", "message"},   # what stopped a run
     "provenance": {"package", "version", "git_commit", "python", "numpy", "numba",
                    "scipy", "gymnasium", "torch", "stable-baselines3", "command"},
     "units": {METRIC or "success_rate": unit},
     "summary": {controller: {"success_rate": float,
                              METRIC: {"mean": float, "ci95": [low, high]}, ...}},
     "by_env": {env_id: {controller: (as in summary)}},
     "paired": {"reference": name,
                "suite": {controller: {METRIC or "success_rate": {"mean_diff": float,
                          "ci95": [low, high], "better": float, "worse": float, "n": int}}},
                "by_env": {env_id: {controller: (as in suite)}}},
     "headroom": {"oracle": {env_id: (read_oracle's entry)},          # with --oracle only
                  "controllers": {controller: {"suite": SHARE, "by_env": {env_id: SHARE}}}},
     "episodes": [{"env_id", "controller", "seed", "outcome", METRIC: float, ...}, ...],
     "config": {"controllers" (the specs), "names", "controller_args", "env_ids",
                "episodes", "seed", "seeds", "reference", "oracle", "confidence",
                "interval", "telemetry"}}

with SHARE ``{"share": float, "ci95": [low, high] | null, "headroom": m/s,
"headroom_ci95": [low, high] | null, "interval": "paired" | "unpaired", "interval_kind":
"fieller paired" | "fieller independent" | "fixed headroom"}``; and, unless
``--no-plots``, ``OUT/metrics.png`` (bars with intervals) and ``OUT/telemetry.png`` (one
scenario driven by every controller, see :mod:`agents.bench.plots`).
"""

from __future__ import annotations

import argparse
import ast
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from agents.bench.evaluate import IncompleteRunError, _command, evaluate
from agents.bench.executors import (
    TASKS_PER_SLOT,
    ExecutorError,
    add_executor_flags,
    executor_from_flags,
    strip_executor_flags,
)
from agents.bench.results import markdown_tables
from agents.bench.specs import ENTRY_POINT_GROUP, SpecError
from agents.bench.suite import SUITE_IDS

log = logging.getLogger(__name__)


def build_parser(known: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The argument parser; ``known`` (the registry's names) is listed in ``--help``."""
    ap = argparse.ArgumentParser(
        prog="lsdiff-bench", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Benchmark eLSD controllers on the lsdiff-env suite: every controller "
                    "plays the same seeded episodes; table on stdout, summary.md, "
                    "results.json and plots in --out.",
        epilog="Seeds: episode k of each id uses agents.bench.suite.eval_seeds(S, N)[k] = "
               "EVAL_SEED_BASE + S + k, apart from every tuning and training seed. "
               "The --oracle file's fields are documented in "
               "agents.bench.oracle_file.read_oracle; the statistics in the "
               "agents.bench.cli module docstring. Loading a controller from a module, a "
               "plugin, an sb3 zip or a TorchScript file runs its code: use files you "
               "trust.")
    ap.add_argument("--controllers", required=True, metavar="SPEC,SPEC",
                    help="comma-separated controllers, each [DISPLAY=]SPEC with SPEC a "
                         "built-in (" + (", ".join(known) or "agents.list_controllers()")
                         + f"), module.path:attr, a plugin registered under the entry-point "
                         f"group {ENTRY_POINT_GROUP}, sb3:PATH, onnx:PATH or "
                         f"torchscript:PATH")
    ap.add_argument("--episodes", type=int, required=True, metavar="N",
                    help="episodes per scenario id (>= 1; >= 2 for confidence intervals)")
    ap.add_argument("--seed", type=int, default=0, metavar="S",
                    help="seed offset S >= 0 of the evaluation seeds (default 0)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR",
                    help="output folder (created; summary.md, results.json, *.png "
                         "overwritten)")
    ap.add_argument("--envs", default=None, metavar="ID,ID",
                    help="scenario ids to run (default: the whole suite, "
                         + ", ".join(SUITE_IDS) + ")")
    ap.add_argument("--reference", default=None, metavar="NAME",
                    help="controller the others are paired against (default "
                         "state_machine if listed, else the first listed)")
    ap.add_argument("--oracle", type=Path, default=None, metavar="FILE",
                    help="headroom.py's JSON line on the same seeds: report the share of "
                         "the oracle's headroom over the best simple rule each controller "
                         "captures")
    ap.add_argument("--controller-arg", action="append", default=[],
                    metavar="NAME:KEY=VALUE",
                    help="keyword argument for the controller shown as NAME (VALUE a Python "
                         "literal or a string), repeatable; e.g. passive:share=0.3 or "
                         "ppo:path=runs/ppo/best (a train.py run directory)")
    ap.add_argument("--telemetry", default=None, metavar="ID[:K]",
                    help="scenario of the telemetry plot: id and episode index K (default: "
                         "the first id, episode 0)")
    ap.add_argument("--wide", action="store_true",
                    help="print every metric and the per-id tables (always in summary.md)")
    ap.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_flags(ap, "every controller on them; default: an id's seeds in as few "
                           f"tasks as give every CPU {TASKS_PER_SLOT}")
    return ap


def _split(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def _controller_kwargs(ap: argparse.ArgumentParser,
                       items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--controller-arg NAME:KEY=VALUE`` items by display name (NAME may hold ':')."""
    kwargs: dict[str, dict[str, Any]] = {}
    for item in items:
        left, eq, raw = item.partition("=")
        name, sep, key = left.rpartition(":")
        if not (sep and eq and name and key.strip().isidentifier()):
            ap.error(f"--controller-arg {item!r}: expected NAME:KEY=VALUE")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        kwargs.setdefault(name, {})[key.strip()] = value
    return kwargs


def _telemetry_choice(ap: argparse.ArgumentParser, text: str | None, env_ids: Sequence[str],
                      episodes: int) -> tuple[str, int]:
    if text is None:
        return env_ids[0], 0
    env_id, _, k = text.partition(":")
    if env_id not in env_ids:
        ap.error(f"--telemetry {text!r}: {env_id!r} is not among the ids run "
                 f"({', '.join(env_ids)})")
    if k and not (k.isdigit() and int(k) < episodes):
        ap.error(f"--telemetry {text!r}: episode index {k!r} must be an integer in "
                 f"0..{episodes - 1}")
    return env_id, int(k or 0)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark CLI (see ``lsdiff-bench --help``); returns the exit status: 0, 2 for
    a usage error, 1 for a run a controller stopped (its partial results written)."""
    from agents.registry import list_controllers

    ap = build_parser(list_controllers())
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    specs = _split(args.controllers)
    if not specs:
        ap.error("--controllers: none given")
    env_ids = list(SUITE_IDS) if args.envs is None else _split(args.envs)
    bad = [e for e in env_ids if e not in SUITE_IDS]
    if not env_ids or bad or len(set(env_ids)) != len(env_ids):
        ap.error(f"--envs {args.envs!r}: expected distinct ids among {', '.join(SUITE_IDS)}"
                 + (f" (unknown: {', '.join(bad)})" if bad else ""))
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes}: expected an integer >= 1")
    if args.seed < 0:
        ap.error(f"--seed {args.seed}: expected an integer >= 0")
    if args.out.exists() and not args.out.is_dir():
        ap.error(f"--out {args.out}: exists and is not a folder")
    telemetry = _telemetry_choice(ap, args.telemetry, env_ids, args.episodes)
    executor = executor_from_flags(ap, args)
    # where the episodes ran is not part of the result: the record is the local run's
    command = _command(strip_executor_flags(sys.argv[1:] if argv is None else argv))
    t0 = time.perf_counter()
    kwargs = _controller_kwargs(ap, args.controller_arg)
    try:
        from tqdm.contrib.logging import logging_redirect_tqdm

        with logging_redirect_tqdm():  # compile-stage lines above the bar, not inside it
            results = evaluate(specs, envs=env_ids, episodes=args.episodes, seed=args.seed,
                               out=args.out, reference=args.reference, oracle=args.oracle,
                               controller_args=kwargs, plots=not args.no_plots,
                               progress=not args.no_progress, telemetry=telemetry,
                               command=command, executor=executor)
    except IncompleteRunError as err:
        print(markdown_tables(err.results, wide=args.wide), end="")
        print(f"lsdiff-bench: error: {err}", file=sys.stderr)
        return 1
    except (ExecutorError, ImportError) as err:  # before OSError: not about --out
        ap.error(f"--executor {args.executor}: {err}")
    except OSError as err:
        ap.error(f"--out {args.out}: cannot create the folder or write in it ({err.strerror})")
    except (SpecError, ValueError) as err:
        ap.error(str(err))
    print(markdown_tables(results, wide=args.wide), end="")
    if not args.wide:
        print("(every metric and every id: --wide, or summary.md in the --out folder)")
    log.info("%d episodes in %.1f s; wrote %s", len(results["episodes"]),
             time.perf_counter() - t0, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
