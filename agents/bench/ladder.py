"""The ladder: each controller against the state machine and its share of the oracle's
headroom, over the suite and over the five ids that hold most of the headroom.

``python benchmarks/ladder.py RUN [RUN ...] --oracle FILE`` (:func:`main`) reads
``lsdiff-bench`` runs of the same episodes (``results.json``, or the shipped ``.json.gz``;
:func:`join_runs`) and the oracle's headroom file, and
prints two Markdown tables, the suite's and the heavy ids' (:data:`HEAVY_IDS`): score,
success rate, the paired difference from the state machine and the share of the oracle's
headroom over the best simple rule, each with its 95 % interval
(:func:`agents.bench.stats.paired_difference`, :func:`agents.bench.stats.headroom`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from agents.bench.leaderboard import load_run
from agents.bench.oracle_file import read_oracle
from agents.bench.stats import DIRECTION, headroom, mean_ci, metric_values, paired_difference

#: the flagship and the four gt-car ids: most of the oracle's headroom
HEAVY_IDS: tuple[str, ...] = ("LSDiffCorner-v0", "LSDiffPowerOversteer-v0",
                              "LSDiffPowerSplit-v0", "LSDiffPowerChicane-v0",
                              "LSDiffPowerLiftOff-v0")
REFERENCE = "state_machine"


def _interval(ci: list[float] | None, spec: str = "+.2f") -> str:
    return "" if ci is None else f"[{ci[0]:{spec}}, {ci[1]:{spec}}]"


def ladder_table(run: dict, oracle: dict, env_ids: tuple[str, ...] | list[str]) -> str:
    """The ladder over ``env_ids`` as a Markdown table (rows in the run's order)."""
    names = list(run["config"]["names"])
    eps = [e for e in run["episodes"] if e["env_id"] in env_ids]
    shares = headroom(eps, names, list(env_ids), {e: oracle[e] for e in env_ids})

    def of(name: str) -> list[dict]:
        return sorted((e for e in eps if e["controller"] == name),
                      key=lambda e: (list(env_ids).index(e["env_id"]), e["seed"]))

    ref = metric_values(of(REFERENCE), "score")
    lines = ["| controller | score (m/s) | success rate | d score vs state machine (m/s) | "
             "share of the oracle's headroom |", "|---|---|---|---|---|"]
    for name in names:
        score = metric_values(of(name), "score")
        ci = mean_ci(score)
        d = paired_difference(score, ref, DIRECTION["score"])
        share = shares[name]["suite"]
        share_text = ("" if share["share"] is None else
                      f"{share['share']:.0%} {_interval(share['ci95'], '.0%')}")
        diff = ("(reference)" if name == REFERENCE else
                f"{d['mean_diff']:+.2f} {_interval(d['ci95'])}")
        lines.append(f"| `{name}` | {ci['mean']:.2f} {_interval(ci['ci95'], '.2f')} | "
                     f"{np.mean(score > 0):.3f} | {diff} | {share_text} |")
    return "\n".join(lines)


def join_runs(runs: Sequence[dict]) -> dict:
    """Runs of the same episodes (suite version, ids, seeds) as one: the first run, with the
    controllers of the later ones that it does not have; a ``ValueError`` for runs of other
    episodes."""
    first = runs[0]
    joined = {**first, "config": {**first["config"], "names": list(first["config"]["names"])},
              "episodes": list(first["episodes"])}
    for run in runs[1:]:
        for key in ("env_ids", "seeds"):
            if run["config"][key] != first["config"][key]:
                raise ValueError(f"the runs did not play the same episodes: their {key} "
                                 f"differ; run lsdiff-bench with the same --seed, --episodes "
                                 f"and --envs")
        if run["suite_version"] != first["suite_version"]:
            raise ValueError(f"the runs are of suite versions {first['suite_version']} and "
                             f"{run['suite_version']}: they are not comparable")
        new = [n for n in run["config"]["names"] if n not in joined["config"]["names"]]
        joined["config"]["names"] += new
        joined["episodes"] += [e for e in run["episodes"] if e["controller"] in new]
    return joined


def main(argv: list[str] | None = None) -> int:
    """Print the suite's and the heavy ids' ladder tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="lsdiff-bench results.json files (or .json.gz) "
                    "of the same episodes; a controller is taken from the first that has it")
    ap.add_argument("--oracle", required=True, help="the oracle's headroom file "
                    "(benchmarks/headroom.py --json)")
    args = ap.parse_args(argv)
    try:
        run = join_runs([load_run(path) for path in args.runs])
    except ValueError as err:
        ap.error(str(err))
    ids, seeds = run["config"]["env_ids"], run["config"]["seeds"]
    oracle = read_oracle(args.oracle, ids, seeds)
    n = run["config"]["episodes"]
    print(f"Suite: {len(ids)} ids x {n} episodes\n\n{ladder_table(run, oracle, ids)}\n")
    heavy = [e for e in HEAVY_IDS if e in ids]
    print(f"The {len(heavy)} heavy ids x {n} episodes\n\n{ladder_table(run, oracle, heavy)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
