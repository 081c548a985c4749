"""``lsdiff-bench``: controllers on the benchmark suite, with confidence intervals.

Usage::

    lsdiff-bench --controllers open,locked,phase_rule,state_machine,ppo \\
        --episodes 60 --seed 0 --out results/bench

(or ``python -m agents.benchmark ...``). Every controller plays exactly the same episodes:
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

Output: a markdown table on stdout and in ``OUT/summary.md``; ``OUT/results.json``,
identical for the same arguments (NaN written as ``null``)::

    {"summary": {controller: {"success_rate": float,
                              METRIC: {"mean": float, "ci95": [low, high]}, ...}},
     "by_env": {env_id: {controller: (as in summary)}},
     "paired": {"reference": name,
                "suite": {controller: {METRIC or "success": {"mean_diff": float,
                          "ci95": [low, high], "better": float, "worse": float, "n": int}}},
                "by_env": {env_id: {controller: (as in suite)}}},
     "headroom": {"oracle": {env_id: (read_oracle's entry)},          # with --oracle only
                  "controllers": {controller: {"suite": SHARE, "by_env": {env_id: SHARE}}}},
     "episodes": [{"env_id", "controller", "seed", "outcome", METRIC: float, ...}, ...],
     "config": {"controllers", "controller_args", "env_ids", "episodes", "seed", "seeds",
                "reference", "oracle", "confidence", "interval", "telemetry"}}

with SHARE ``{"share": float, "ci95": [low, high] | null, "headroom": m/s,
"headroom_ci95": [low, high] | null, "interval": "paired" | "unpaired", "interval_kind":
"fieller paired" | "fieller independent" | "fixed headroom"}``; and, unless
``--no-plots``, ``OUT/metrics.png`` (bars with intervals) and ``OUT/telemetry.png`` (one
scenario driven by every controller, see :mod:`agents.bench.plots`).
"""

from __future__ import annotations

import argparse
import ast
import json
import logging
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from agents.base import Controller
from agents.bench.oracle_file import read_oracle
from agents.bench.results import build_results, markdown_tables
from agents.bench.rollout import run_episodes
from agents.bench.stats import CONFIDENCE, METRICS
from agents.bench.suite import SUITE_IDS, calibration, eval_seeds

log = logging.getLogger(__name__)

DEFAULT_REFERENCE = "state_machine"


# ----------------------------------------------------------------------------------------
# running episodes
def run_suite(controllers: Mapping[str, Mapping[str, Controller]], env_ids: Sequence[str],
              seeds: Sequence[int], progress: bool = True) -> list[dict[str, Any]]:
    """Every controller on every id's episodes (:func:`agents.bench.rollout.run_episodes`: the
    controllers of one id are lanes of one native vector env). ``controllers[env_id]``
    maps each name to the controller calibrated for that id.

    Returns one record per episode, ordered by id, controller and seed: ``env_id``,
    ``controller``, ``seed``, ``outcome`` and the metrics of :data:`METRICS`.
    """
    from tqdm.auto import tqdm

    episodes: list[dict[str, Any]] = []
    total = sum(len(controllers[e]) for e in env_ids) * len(seeds)
    with tqdm(total=total, unit="episode", desc="lsdiff-bench", disable=not progress) as bar:
        for env_id in env_ids:
            bar.set_postfix_str(env_id)
            infos = run_episodes(list(controllers[env_id].values()), env_id, seeds,
                                 progress=bar)
            for name, runs in zip(controllers[env_id], infos, strict=True):
                episodes += [{"env_id": env_id, "controller": name, "seed": fi["seed"],
                              "outcome": str(fi["outcome"]),
                              **{m: float(fi[m]) for m in METRICS}} for fi in runs]
    return episodes


# ----------------------------------------------------------------------------------------
# command line
def _registry() -> tuple[Callable[[], Sequence[str]], Callable[..., Controller]]:
    from agents.registry import list_controllers, make_controller

    return list_controllers, make_controller


def build_parser(known: Sequence[str] = ()) -> argparse.ArgumentParser:
    """The argument parser; ``known`` (the registry's names) is listed in ``--help``."""
    ap = argparse.ArgumentParser(
        prog="lsdiff-bench", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Benchmark eLSD controllers on the lsdiff-env suite: every controller "
                    "plays the same seeded episodes; table on stdout, summary.md, "
                    "results.json and plots in --out.",
        epilog="Seeds: episode k of each id uses agents.bench.suite.eval_seeds(S, N)[k] = "
               "EVAL_SEED_BASE + S + k, apart from every tuning and training seed. "
               "The --oracle file's fields are documented in agents.bench.oracle_file.read_oracle; "
               "the statistics in the agents.bench.cli module docstring.")
    ap.add_argument("--controllers", required=True, metavar="NAME,NAME",
                    help="comma-separated controller names: "
                         + (", ".join(known) or "agents.list_controllers()"))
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
                    help=f"controller the others are paired against (default "
                         f"{DEFAULT_REFERENCE} if listed, else the first listed)")
    ap.add_argument("--oracle", type=Path, default=None, metavar="FILE",
                    help="headroom.py's JSON line on the same seeds: report the share of "
                         "the oracle's headroom over the best simple rule each controller "
                         "captures")
    ap.add_argument("--controller-arg", action="append", default=[],
                    metavar="NAME:KEY=VALUE",
                    help="keyword argument for make_controller(NAME) (VALUE a Python "
                         "literal or a string), repeatable; e.g. passive:share=0.3 or "
                         "ppo:path=runs/ppo/best (a train.py run directory)")
    ap.add_argument("--telemetry", default=None, metavar="ID[:K]",
                    help="scenario of the telemetry plot: id and episode index K (default: "
                         "the first id, episode 0)")
    ap.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def _split(text: str) -> list[str]:
    return [item.strip() for item in text.split(",") if item.strip()]


def _controller_kwargs(ap: argparse.ArgumentParser, items: Sequence[str],
                       names: Sequence[str]) -> dict[str, dict[str, Any]]:
    kwargs: dict[str, dict[str, Any]] = {n: {} for n in names}
    for item in items:
        name, sep, rest = item.partition(":")
        key, eq, raw = rest.partition("=")
        if not (sep and eq and key.strip().isidentifier()):
            ap.error(f"--controller-arg {item!r}: expected NAME:KEY=VALUE")
        if name not in kwargs:
            ap.error(f"--controller-arg {item!r}: {name!r} is not in --controllers")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        kwargs[name][key.strip()] = value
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
    """Run the benchmark CLI (see ``lsdiff-bench --help``); returns the exit status."""
    list_controllers, make_controller = _registry()
    known = list(list_controllers())
    ap = build_parser(known)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    names = _split(args.controllers)
    bad = [n for n in names if n not in known]
    if not names or bad:
        ap.error(f"--controllers {args.controllers!r}: unknown {', '.join(map(repr, bad))}; "
                 f"choose from {', '.join(known)}" if bad else "--controllers: none given")
    if len(set(names)) != len(names):
        ap.error(f"--controllers {args.controllers!r}: a controller is listed twice")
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
    reference = args.reference or (DEFAULT_REFERENCE if DEFAULT_REFERENCE in names
                                   else names[0])
    if reference not in names:
        ap.error(f"--reference {reference!r} is not in --controllers ({', '.join(names)})")
    seeds = eval_seeds(args.seed, args.episodes)
    oracle = None
    if args.oracle is not None:
        try:
            oracle = read_oracle(args.oracle, env_ids, seeds)
        except ValueError as err:
            ap.error(str(err))
    telemetry = _telemetry_choice(ap, args.telemetry, env_ids, args.episodes)
    kwargs = _controller_kwargs(ap, args.controller_arg, names)
    controllers: dict[str, dict[str, Controller]] = {}
    for env_id in env_ids:  # each id gets its own calibration (tuned threshold, the car)
        controllers[env_id] = {}
        for name in names:
            kw = {**calibration(name, env_id, kwargs[name]), **kwargs[name]}
            try:
                controllers[env_id][name] = make_controller(name, **kw)
            except (TypeError, ValueError, OSError, ImportError) as err:
                ap.error(f"controller {name!r} with {kw}: {err}")

    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        ap.error(f"--out {args.out}: cannot create the folder ({err.strerror})")

    t0 = time.perf_counter()
    episodes = run_suite(controllers, env_ids, seeds, progress=not args.no_progress)
    config = {"controllers": names, "controller_args": kwargs, "env_ids": env_ids,
              "episodes": args.episodes, "seed": args.seed, "seeds": seeds,
              "reference": reference, "oracle": None if args.oracle is None else str(args.oracle),
              "confidence": CONFIDENCE, "interval": "student-t",
              "telemetry": {"env_id": telemetry[0], "seed": seeds[telemetry[1]]}}
    results = build_results(episodes, names, env_ids, reference, oracle, config)
    table = markdown_tables(results)
    command = shlex.join(["lsdiff-bench", *(sys.argv[1:] if argv is None else argv)])
    (args.out / "summary.md").write_text(f"# lsdiff-bench\n\n`{command}`\n\n{table}")
    (args.out / "results.json").write_text(
        json.dumps(results, indent=1, allow_nan=False) + "\n")
    if not args.no_plots:
        from agents.bench import plots as bench_plots

        bench_plots.plot_metrics(results, args.out / "metrics.png")
        traces = {name: bench_plots.record_telemetry(telemetry[0], c, seeds[telemetry[1]])
                  for name, c in controllers[telemetry[0]].items()}
        bench_plots.plot_telemetry(traces, args.out / "telemetry.png",
                                   title=f"{telemetry[0]}, seed {seeds[telemetry[1]]}")
    print(table, end="")
    log.info("%d episodes in %.1f s; wrote %s", len(episodes), time.perf_counter() - t0,
             args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
