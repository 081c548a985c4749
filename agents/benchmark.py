"""``lsdiff-bench``: controllers on the benchmark suite, with confidence intervals.

Usage::

    lsdiff-bench --controllers open,locked,phase_rule,state_machine,ppo \\
        --episodes 60 --seed 0 --out results/bench

(or ``python -m agents.benchmark ...``). Every controller plays exactly the same episodes:
episode k of each scenario id (default :data:`agents.suite.SUITE_IDS`) starts from seed
``eval_seeds(S, N)[k]`` (:func:`agents.suite.eval_seeds`). The episodes of one id, every
controller on every seed, are the lanes of one native vector env, each lane reset once with
its seed and its first episode recorded (:func:`agents.rollout.run_episodes`).

Per episode (SI units): ``outcome``, ``score`` (:func:`lsdiff_env.episode_score`),
and the environment's final info: ``exit_speed`` (m/s), ``corner_time`` (s; NaN, written
``null``, when the episode ended before the corner), ``max_abs_beta`` (rad),
``yaw_rate_rms_error`` (rad/s), ``mean_p`` (applied clutch force / p_max over the control
steps), ``clutch_heat`` (J, the clutch's slip energy); and ``return``.

Statistics (all deterministic, :mod:`agents.bench_stats`):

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
  rule episodes (see :func:`agents.bench_stats.headroom`). Its interval is Fieller's for a
  ratio (:func:`agents.bench_stats.headroom_share`): paired per episode where the file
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
scenario driven by every controller, see :mod:`agents.bench_plots`).
"""

from __future__ import annotations

import argparse
import ast
import json
import logging
import math
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import Controller
from agents.bench_stats import (
    CONFIDENCE,
    METRICS,
    compare,
    headroom,
    select,
    summarise,
)
from agents.rollout import run_episodes
from agents.suite import SUITE_IDS, calibration, eval_seeds

log = logging.getLogger(__name__)

DEFAULT_REFERENCE = "state_machine"


# ----------------------------------------------------------------------------------------
# running episodes
def run_suite(controllers: Mapping[str, Mapping[str, Controller]], env_ids: Sequence[str],
              seeds: Sequence[int], progress: bool = True) -> list[dict[str, Any]]:
    """Every controller on every id's episodes (:func:`agents.rollout.run_episodes`: the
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
# the oracle's headroom
def read_oracle(path: str | Path, env_ids: Sequence[str],
                seeds: Sequence[int]) -> dict[str, dict[str, float]]:
    """Read the oracle's result: the JSON line of ``benchmarks/headroom.py``.

    The file's last non-empty line (so its whole stdout log works too) is the JSON object
    that ``headroom.py`` prints and writes with ``--json``; per env id this reads::

        {"envs": {env_id: {"seeds": [int, ...],                  # its evaluation seeds
                           "oracle_mean_score": float,          # m/s
                           "best_simple_rule_mean_score": float,  # m/s
                           "best_simple_rule": str, ...}}}      # e.g. "phase rule"

    Every id of ``env_ids`` must be present with exactly ``seeds`` (the headroom must be
    measured on the same episodes). Returns ``{env_id: {"oracle_score",
    "best_rule_score", "best_rule", "headroom_half", "oracle_scores", "seeds"}}``
    (``headroom_half``: half the width of the entry's ``headroom.ci95_mps``, m/s, and
    ``oracle_scores`` the oracle's per-seed scores, each None where the file has none;
    ``best_rule`` with underscores, so "phase rule"
    names the ``phase_rule`` controller); anything else raises ``ValueError`` naming the
    problem.
    """
    path = Path(path)
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip()]
    except OSError as err:
        raise ValueError(f"--oracle {path}: cannot read it ({err.strerror})") from None
    if not lines:
        raise ValueError(f"--oracle {path}: the file is empty; expected the JSON line of "
                         f"benchmarks/headroom.py")
    try:
        data = json.loads(lines[-1])
    except json.JSONDecodeError as err:
        raise ValueError(f"--oracle {path}: the last line is not JSON ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("envs"), dict):
        raise ValueError(f"--oracle {path}: expected a JSON object with the key 'envs' "
                         f"(benchmarks/headroom.py's JSON line)")
    out: dict[str, dict[str, Any]] = {}
    for env_id in env_ids:
        entry = data["envs"].get(env_id)
        if not isinstance(entry, dict):
            raise ValueError(f"--oracle {path}: no entry for {env_id!r} in 'envs'; run "
                             f"headroom.py with --env {env_id} (or --env suite)")
        file_seeds = _parse_seeds(entry.get("seeds"), path)
        if file_seeds != [int(s) for s in seeds]:
            raise ValueError(f"--oracle {path}: {env_id}'s seeds {_seed_range(file_seeds)} "
                             f"are not this run's {_seed_range(seeds)}; run headroom.py and "
                             f"lsdiff-bench on the same seeds (same --seed and --episodes)")
        row: dict[str, Any] = {
            "best_rule": str(entry.get("best_simple_rule", "best rule")).replace(" ", "_")}
        for key, field in (("oracle_score", "oracle_mean_score"),
                           ("best_rule_score", "best_simple_rule_mean_score")):
            value = entry.get(field)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ValueError(f"--oracle {path}: envs[{env_id!r}][{field!r}] = {value!r}: "
                                 f"expected a finite number (mean score, m/s)")
            row[key] = float(value)
        row["headroom_half"] = _headroom_half(entry.get("headroom"), env_id, path)
        row["oracle_scores"] = _oracle_scores(entry.get("oracle_scores"), len(file_seeds),
                                              env_id, path)
        row["seeds"] = file_seeds
        out[env_id] = row
    return out


def _finite_numbers(value: Any, n: int) -> bool:
    """Whether ``value`` is a list of ``n`` finite real numbers (JSON numbers, no bools)."""
    return isinstance(value, list) and len(value) == n and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        for v in value)


def _headroom_half(headroom: Any, env_id: str, path: Path) -> float | None:
    """Half-width (m/s) of the headroom's 95 % interval in a headroom.py entry
    (``{"ci95_mps": [lo, hi], ...}``); None where the file has none (the share's interval
    then takes the headroom as fixed)."""
    if headroom is None:
        return None
    ci = headroom.get("ci95_mps") if isinstance(headroom, dict) else None
    if not (_finite_numbers(ci, 2) and ci[0] <= ci[1]):
        raise ValueError(f"--oracle {path}: envs[{env_id!r}]['headroom'] = {headroom!r}: "
                         f"expected {{'ci95_mps': [low, high], ...}} (m/s), as headroom.py "
                         f"writes it")
    return 0.5 * (float(ci[1]) - float(ci[0]))


def _oracle_scores(value: Any, n: int, env_id: str, path: Path) -> list[float] | None:
    """The oracle's per-seed scores of a headroom.py entry (m/s, in its seeds' order);
    None where the file predates them."""
    if value is None:
        return None
    if not _finite_numbers(value, n):
        raise ValueError(f"--oracle {path}: envs[{env_id!r}]['oracle_scores'] must be {n} "
                         f"finite scores (m/s), one per seed, as headroom.py writes them")
    return [float(v) for v in value]


def _parse_seeds(value: Any, path: Path) -> list[int]:
    if isinstance(value, str) and value.count(":") == 1:
        a, b = value.split(":")
        if a.strip().isdigit() and b.strip().isdigit():
            return list(range(int(a), int(b)))
    if isinstance(value, list) and all(isinstance(s, int) and not isinstance(s, bool)
                                       for s in value):
        return list(value)
    raise ValueError(f"--oracle {path}: 'seeds' = {value!r}: expected a list of ints or 'A:B'")


def _seed_range(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}:{seeds[-1] + 1}"
    return str(seeds)


# ----------------------------------------------------------------------------------------
# results
def build_results(episodes: list[dict[str, Any]], controllers: Sequence[str],
                  env_ids: Sequence[str], reference: str,
                  oracle: Mapping[str, Mapping[str, float]] | None,
                  config: dict[str, Any]) -> dict[str, Any]:
    """The ``results.json`` object (see the module docstring)."""
    results: dict[str, Any] = {
        "summary": {c: summarise(select(episodes, c)) for c in controllers},
        "by_env": {e: {c: summarise(select(episodes, c, e)) for c in controllers}
                   for e in env_ids},
        "paired": {"reference": reference,
                   "suite": {c: compare(episodes, c, reference) for c in controllers
                             if c != reference},
                   "by_env": {e: {c: compare(episodes, c, reference, e) for c in controllers
                                  if c != reference} for e in env_ids}},
    }
    if oracle is not None:
        results["headroom"] = {"oracle": {e: dict(oracle[e]) for e in env_ids},
                               "controllers": headroom(episodes, controllers, env_ids, oracle)}
    results["episodes"] = episodes
    results["config"] = config
    return _json_ready(results)


def _json_ready(value: Any) -> Any:
    """NaN and inf -> None, NumPy scalars -> Python, recursively."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _num(x: float) -> str:
    return f"{x:.0f}" if abs(x) >= 1000.0 else f"{x:.3g}"


def _fmt(stat: Mapping[str, Any] | None) -> str:
    if stat is None or stat["mean"] is None:
        return "-"
    text = _num(stat["mean"])
    if stat["ci95"] is not None:
        text += f" [{_num(stat['ci95'][0])}, {_num(stat['ci95'][1])}]"
    return text


def _fmt_share(share: Mapping[str, Any]) -> str:
    """A headroom share with its interval ("unbounded" where the headroom's reaches 0)."""
    text = _fmt({"mean": share["share"], "ci95": share["ci95"]})
    room_ci = share.get("headroom_ci95")
    if share["share"] is not None and share["ci95"] is None and room_ci is not None:
        text += " [unbounded]"
    return text


def _fmt_diff(stat: Mapping[str, Any]) -> str:
    return _fmt({"mean": stat["mean_diff"], "ci95": stat["ci95"]})


def markdown_tables(results: Mapping[str, Any]) -> str:
    """The summary as markdown: metrics, paired comparison (and headroom), score per id."""
    summary, paired = results["summary"], results["paired"]
    ref = paired["reference"]
    names = list(summary)
    lines = ["Mean [95 % CI] over the suite's episodes (SI units: m/s, s, rad, rad/s, J).", "",
             "| controller | success | " + " | ".join(METRICS) + " |",
             "|---" * (len(METRICS) + 2) + "|"]
    for c in names:
        s = summary[c]
        lines.append(f"| {c} | {s['success_rate']:.3f} | "
                     + " | ".join(_fmt(s[m]) for m in METRICS) + " |")
    head = results.get("headroom")
    lines += ["", f"Paired against `{ref}` (same episodes): mean difference [95 % CI]; "
              "better / worse: share of episodes.", "",
              "| controller | d score | better / worse | d success | d exit_speed |"
              + (" headroom share [95 % CI] |" if head else ""),
              "|---|---|---|---|---|" + ("---|" if head else "")]
    for c in names:
        row = f"| {c} | "
        if c == ref:
            row += "(reference) | | | |"
        else:
            p = paired["suite"][c]
            bw = (f"{p['score']['better']:.2f} / {p['score']['worse']:.2f}"
                  if p["score"]["better"] is not None else "-")
            row += (f"{_fmt_diff(p['score'])} | {bw} | {_fmt_diff(p['success'])} | "
                    f"{_fmt_diff(p['exit_speed'])} |")
        if head:
            h = head["controllers"][c]["suite"]
            row += f" {_fmt_share(h)} |"
        lines.append(row)
    env_ids = list(results["by_env"])
    lines += ["", "Mean score (m/s) [95 % CI] per scenario id.", "",
              "| controller | " + " | ".join(env_ids) + " |", "|---" * (len(env_ids) + 1) + "|"]
    for c in names:
        lines.append(f"| {c} | " + " | ".join(_fmt(results["by_env"][e][c]["score"])
                                              for e in env_ids) + " |")
    if head:
        lines += ["", "Share of the oracle's headroom over the best simple rule captured, "
                  "(controller - rule) / (oracle - rule) on the mean score [95 % CI; paired "
                  "per episode where the best rule was run; Fieller's interval with the "
                  "headroom's own uncertainty, unbounded where that reaches 0].", "",
                  "| controller | " + " | ".join(env_ids) + " |",
                  "|---" * (len(env_ids) + 1) + "|",
                  "| (oracle - rule, m/s) | " + " | ".join(
                      _num(head["controllers"][names[0]]["by_env"][e]["headroom"])
                      for e in env_ids) + " |"]
        for c in names:
            shares = head["controllers"][c]["by_env"]
            lines.append(f"| {c} | " + " | ".join(
                _fmt_share(shares[e]) for e in env_ids)
                + " |")
    lines += ["", "Intervals: Student t over episodes (paired: over per-episode differences)."]
    return "\n".join(lines) + "\n"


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
        epilog="Seeds: episode k of each id uses agents.suite.eval_seeds(S, N)[k] = "
               "EVAL_SEED_BASE + S + k, apart from every tuning and training seed. "
               "The --oracle file's fields are documented in agents.benchmark.read_oracle; "
               "the statistics in the agents.benchmark module docstring.")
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
        from agents import bench_plots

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
