"""The ladder: each controller against the state machine and its share of the oracle's
headroom, over the suite and over the five ids that hold most of the headroom.

``python benchmarks/ladder.py RUN [RUN ...] --oracle FILE [--oracle FILE]`` (:func:`main`)
reads ``lsdiff-bench`` runs (``results.json``, or the shipped ``.json.gz``): runs of the same
episodes are joined controller by controller (:func:`join_runs`), and runs of the same
controllers on further seeds are stacked (:func:`stack_runs`), so that a ladder grows by
runs of 30 episodes, and the heavy ids by runs of their own. With the oracle's headroom
files (each id read from the first that holds its seeds, :func:`oracle_of`) it prints two
Markdown tables: the suite's, on the seeds every id has, and the heavy ids'
(:data:`HEAVY_IDS`), on every seed they have: score,
success rate, the paired difference from the state machine and the share of the oracle's
headroom over the best simple rule, each with its 95 % interval
(:func:`agents.bench.stats.paired_difference`, :func:`agents.bench.stats.headroom`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from agents.bench.executors import seed_text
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


def stack_runs(runs: Sequence[dict]) -> dict:
    """Runs of the same controllers on other seeds (or other ids) as one: their names and
    every episode, and ``config["seeds_by_env"]``, each id's seeds in order. Runs on the
    same episodes are joined first (:func:`join_runs`); a ``ValueError`` where two blocks
    share an episode or one lacks a controller of the others."""
    blocks: dict[tuple, list[dict]] = {}
    for run in runs:
        key = (tuple(run["config"]["env_ids"]), tuple(run["config"]["seeds"]))
        blocks.setdefault(key, []).append(run)
    joined = [join_runs(group) for group in blocks.values()]
    names = list(joined[0]["config"]["names"])
    seeds_by_env: dict[str, list[int]] = {}
    episodes: list[dict] = []
    for block in joined:
        missing = [n for n in names if n not in block["config"]["names"]]
        if missing:
            raise ValueError(f"the runs on {seed_text(block['config']['seeds'])} lack "
                             f"{', '.join(missing)}: stack runs of the same controllers")
        for env_id in block["config"]["env_ids"]:
            have = seeds_by_env.setdefault(env_id, [])
            twice = sorted(set(have) & set(block["config"]["seeds"]))
            if twice:
                raise ValueError(f"two runs played {env_id} on {seed_text(twice)}: "
                                 f"stack runs of other seeds")
            have += block["config"]["seeds"]
        episodes += [e for e in block["episodes"] if e["controller"] in names]
    return {"config": {"names": names, "seeds_by_env": seeds_by_env}, "episodes": episodes}


def restrict(run: dict, env_ids: Sequence[str], seeds: Sequence[int] | None = None) -> dict:
    """``run`` (of :func:`stack_runs`) on ``env_ids`` only, and on ``seeds`` (None: the
    seeds every one of them has), in the order of each id's seeds."""
    have = [set(run["config"]["seeds_by_env"][e]) for e in env_ids]
    keep = sorted(set.intersection(*have)) if seeds is None else list(seeds)
    if not keep:
        raise ValueError(f"no seed that every one of {', '.join(env_ids)} has been played on")
    episodes = sorted((e for e in run["episodes"] if e["env_id"] in env_ids
                       and e["seed"] in keep), key=lambda e: e["seed"])
    return {"config": {"names": run["config"]["names"],
                       "seeds_by_env": {e: keep for e in env_ids}}, "episodes": episodes}


def oracle_of(paths: Sequence[str], run: dict, env_ids: Sequence[str]) -> dict:
    """The oracle's entry of every id of ``env_ids`` on the run's seeds of that id, read
    from the first of ``paths`` that holds them (:func:`read_oracle`); a ``ValueError``
    naming the id where none does."""
    out = {}
    for env_id in env_ids:
        seeds = run["config"]["seeds_by_env"][env_id]
        errors = []
        for path in paths:
            try:
                out[env_id] = read_oracle(path, [env_id], seeds)[env_id]
                break
            except ValueError as err:
                errors.append(str(err))
        else:
            raise ValueError(f"no --oracle file holds {env_id} on {seed_text(seeds)}: "
                             + "; ".join(errors))
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the suite's and the heavy ids' ladder tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="lsdiff-bench results.json files (or .json.gz): "
                    "runs of the same episodes are joined (a controller is taken from the "
                    "first that has it), runs of the same controllers on further seeds "
                    "stacked")
    ap.add_argument("--oracle", required=True, action="append", help="the oracle's headroom "
                    "file (benchmarks/headroom.py --json); repeat it for files of other ids "
                    "or seeds")
    args = ap.parse_args(argv)
    try:
        run = stack_runs([load_run(path) for path in args.runs])
        ids = list(run["config"]["seeds_by_env"])
        heavy = [e for e in HEAVY_IDS if e in ids]
        tables = []
        for title, part in ((f"Suite: {len(ids)} ids", restrict(run, ids)),
                            (f"The {len(heavy)} heavy ids", restrict(run, heavy))):
            part_ids = list(part["config"]["seeds_by_env"])
            n = len(part["config"]["seeds_by_env"][part_ids[0]])
            tables.append(f"{title} x {n} episodes\n\n"
                          f"{ladder_table(part, oracle_of(args.oracle, part, part_ids), part_ids)}")
    except ValueError as err:
        ap.error(str(err))
    print("\n\n".join(tables))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
