"""``lsdiff-leaderboard``: merge comparable ``lsdiff-bench`` runs into one ranked table.

Usage::

    lsdiff-leaderboard results/leaderboard/reference.json.gz runs/mine/results.json \\
        --oracle benchmarks/results/headroom_suite_120.json --out leaderboard.md

Runs are comparable when they have the same results schema, the same suite version
(:data:`agents.bench.suite.SUITE_VERSION`), the same ids and the same seeds, and each is
complete: then every controller played exactly the same episodes, and the merged table
pairs them per episode as one run would. Anything else is refused with the reason. A
controller (by display name) found in two runs must have the same episodes in both;
give one of them another name (``DISPLAY=SPEC``) to compare two variants.

The table ranks the controllers by mean score over the suite: score and success rate with
their 95 % intervals, the paired score difference to the reference (``--reference``,
default ``state_machine``) and, with ``--oracle``, the share of the oracle's headroom over
the best simple rule (:mod:`agents.bench.stats`). Files may be gzip-compressed
(``.json.gz``).
"""

from __future__ import annotations

import argparse
import gzip
import json
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from agents.bench.oracle_file import read_oracle
from agents.bench.results import (
    SCHEMA_VERSION,
    build_results,
    fmt_diff,
    fmt_share,
    fmt_stat,
)
from agents.bench.suite import SUITE_VERSION

#: the run fields that must agree for runs to be merged
COMPARABLE = ("schema_version", "suite_version")
COMPARABLE_CONFIG = ("env_ids", "seeds")


class NotComparableError(ValueError):
    """Runs that cannot be merged; the message names the files and what differs."""


def load_run(path: str | Path) -> dict[str, Any]:
    """A ``results.json`` (or ``.json.gz``) of a complete run of this schema version."""
    path = Path(path)
    try:
        raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
        run = json.loads(raw)
    except OSError as err:
        raise NotComparableError(f"{path}: cannot read it ({err.strerror or err})") from None
    except (json.JSONDecodeError, UnicodeDecodeError, gzip.BadGzipFile) as err:
        raise NotComparableError(f"{path}: not a results.json ({err})") from None
    if not isinstance(run, dict) or "episodes" not in run or "config" not in run:
        raise NotComparableError(f"{path}: not an lsdiff-bench results.json (no 'episodes' "
                                 f"or 'config')")
    if run.get("schema_version") != SCHEMA_VERSION:
        raise NotComparableError(f"{path}: results schema {run.get('schema_version')!r}, this "
                                 f"lsdiff-leaderboard reads {SCHEMA_VERSION}; rerun it with "
                                 f"this version's lsdiff-bench")
    if not run.get("complete", False):
        raise NotComparableError(f"{path}: an incomplete run (stopped by "
                                 f"{(run.get('error') or {}).get('message', 'an error')}); "
                                 f"only complete runs are ranked")
    return run


def merge_runs(runs: Mapping[str, Mapping[str, Any]], reference: str,
               oracle: str | Path | None = None, command: str = "") -> dict[str, Any]:
    """One results object from comparable runs (``{file name: run}``), as if one run had
    played every controller; see the module docstring for what is refused."""
    if not runs:
        raise NotComparableError("no results files given")
    (first_name, first), *rest = runs.items()
    for name, run in rest:
        for key in COMPARABLE:
            if run[key] != first[key]:
                raise NotComparableError(f"{name} has {key} {run[key]!r}, {first_name} "
                                         f"{first[key]!r}: runs of different {key}s are "
                                         f"never merged")
        for key in COMPARABLE_CONFIG:
            if run["config"][key] != first["config"][key]:
                raise NotComparableError(
                    f"{name} and {first_name} differ in {key} ({_brief(run['config'][key])} "
                    f"against {_brief(first['config'][key])}): rerun lsdiff-bench with the "
                    f"same --envs, --seed and --episodes")
    if first["suite_version"] != SUITE_VERSION:
        raise NotComparableError(f"{first_name}: suite version {first['suite_version']!r}, "
                                 f"this package's is {SUITE_VERSION!r}: rerun it")
    episodes: dict[str, list[dict[str, Any]]] = {}
    origin: dict[str, str] = {}
    for name, run in runs.items():
        for controller in run["config"]["names"]:
            mine = [e for e in run["episodes"] if e["controller"] == controller]
            if controller in episodes:
                if episodes[controller] != mine:
                    raise NotComparableError(
                        f"controller {controller!r} is in {origin[controller]} and {name} "
                        f"with different episodes: rerun one with a display name of its own "
                        f"(--controllers other={controller})")
                continue
            episodes[controller], origin[controller] = mine, name
    names = list(episodes)
    if reference not in names:
        raise NotComparableError(f"reference {reference!r} is in none of the runs "
                                 f"({', '.join(names)}); add its run or pass --reference")
    env_ids, seeds = first["config"]["env_ids"], first["config"]["seeds"]
    oracle_rows = None if oracle is None else read_oracle(oracle, env_ids, seeds)
    config = {**first["config"], "names": names, "reference": reference,
              "oracle": None if oracle is None else str(oracle),
              "controllers": [c for run in runs.values() for c in run["config"]["controllers"]],
              "sources": {c: {"file": origin[c],
                              "git_commit": runs[origin[c]]["provenance"]["git_commit"],
                              "command": runs[origin[c]]["provenance"]["command"]}
                          for c in names}}
    from agents.bench.provenance import provenance

    return build_results([e for c in names for e in episodes[c]], names, env_ids, reference,
                         oracle_rows, config, provenance(command))


def _brief(values: Sequence[Any]) -> str:
    values = list(values)
    return str(values) if len(values) <= 3 else f"[{values[0]}, ..., {values[-1]}] ({len(values)})"


def leaderboard_markdown(merged: Mapping[str, Any]) -> str:
    """The ranked table, with what it was measured on and how to add a row."""
    summary, paired = merged["summary"], merged["paired"]
    ref, config = paired["reference"], merged["config"]
    head = merged.get("headroom")
    ranked = sorted(summary, key=lambda c: -(summary[c]["score"]["mean"] or float("-inf")))
    seeds = config["seeds"]
    lines = [f"Suite version {merged['suite_version']}: {len(config['env_ids'])} scenario ids "
             f"x {len(seeds)} episodes (seeds {seeds[0]}..{seeds[-1]}), the same episodes for "
             f"every controller. Mean [95 % CI]; d score: paired per episode against "
             f"`{ref}`" + ("; headroom share: of the oracle's headroom over the best simple "
                           "rule (Fieller's interval)" if head else "") + ".", "",
             "| rank | controller | score (m/s) | success rate | d score (m/s) | better / worse |"
             + (" headroom share |" if head else ""),
             "|---|---|---|---|---|---|" + ("---|" if head else "")]
    for rank, c in enumerate(ranked, start=1):
        s, p = summary[c], paired["suite"].get(c)
        diff = "(reference)" if p is None else fmt_diff(p["score"])
        bw = "" if p is None else f"{p['score']['better']:.2f} / {p['score']['worse']:.2f}"
        row = (f"| {rank} | `{c}` | {fmt_stat(s['score'])} | {s['success_rate']:.3f} | {diff} | "
               f"{bw} |")
        if head:
            row += f" {fmt_share(head['controllers'][c]['suite'])} |"
        lines.append(row)
    lines += ["", "| run | controllers | commit | command |", "|---|---|---|---|"]
    runs: dict[str, list[str]] = {}
    for c in config["names"]:
        runs.setdefault(config["sources"][c]["file"], []).append(c)
    for file, controllers in runs.items():
        src = config["sources"][controllers[0]]
        lines.append(f"| {Path(file).name} | {', '.join(f'`{c}`' for c in controllers)} | "
                     f"{src['git_commit'][:12]} | `{src['command']}` |")
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lsdiff-leaderboard``."""
    ap = argparse.ArgumentParser(
        prog="lsdiff-leaderboard", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Merge lsdiff-bench results.json files of the same suite version, ids "
                    "and seeds into one ranked markdown table.",
        epilog="Refused: files of another schema or suite version, other ids or seeds, "
               "incomplete runs, and one display name with two different sets of episodes.")
    ap.add_argument("results", nargs="+", type=Path, metavar="RESULTS.json",
                    help="lsdiff-bench results.json files (or .json.gz)")
    ap.add_argument("--out", type=Path, required=True, metavar="FILE.md",
                    help="the markdown file to write (overwritten)")
    ap.add_argument("--reference", default="state_machine", metavar="NAME",
                    help="controller the others are paired against (default %(default)s)")
    ap.add_argument("--oracle", type=Path, default=None, metavar="FILE",
                    help="headroom.py's JSON on the same seeds: add each controller's share "
                         "of the oracle's headroom")
    ap.add_argument("--title", default="Leaderboard", help="the page's title")
    return ap


def main(argv: list[str] | None = None) -> int:
    """Run ``lsdiff-leaderboard``; returns the exit status (2: files not comparable)."""
    ap = build_parser()
    args = ap.parse_args(argv)
    command = shlex.join(["lsdiff-leaderboard", *(sys.argv[1:] if argv is None else argv)])
    try:
        runs = {str(p): load_run(p) for p in args.results}
        merged = merge_runs(runs, args.reference, args.oracle, command)
    except (NotComparableError, ValueError) as err:
        ap.error(str(err))
    table = leaderboard_markdown(merged)
    page = (f"# {args.title}\n\n{table}\nMade with `{command}`.\n\n" + ADD_A_ROW)
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(page)
    except OSError as err:
        ap.error(f"--out {args.out}: cannot write it ({err.strerror})")
    print(table, end="")
    return 0


ADD_A_ROW = """## Adding a row

1. Run your controller on the same episodes, with the reference beside it:
   `lsdiff-bench --controllers state_machine,mine=my_pkg.policies:policy --episodes 120
   --seed 0 --out runs/mine` (any spec: `sb3:PATH`, `onnx:PATH`, `torchscript:PATH`,
   `module:attr`, a plugin's name).
2. Merge it with the shipped run: `lsdiff-leaderboard results/leaderboard/reference.json.gz
   runs/mine/results.json --out leaderboard.md`. Runs of another suite version, other ids
   or seeds, or incomplete runs are refused.
"""

if __name__ == "__main__":
    sys.exit(main())
