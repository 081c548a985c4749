"""Tune the rule-based controllers on the tuning seeds: the threshold rules and the state
machine.

* ``phase_rule`` and ``slip_feedback``: the throttle threshold ``throttle_on``, per env
  id, by a grid search (every grid value plays the same seeded episodes) ->
  ``agents/tuned/phase_rule.json``, ``agents/tuned/slip_feedback.json``.
* ``state_machine``: a handful of :class:`agents.state_machine.StateMachineParams` fields
  (:data:`SM_SPACE`) by CMA-ES (the ``cma`` package) on the benchmark score averaged over
  the suite -> ``agents/tuned/state_machine.json``, which the state machine loads as its
  defaults. The search starts from the dataclass defaults, never from an earlier output,
  so the same command gives the same file.
* ``state_machine --per-id``: the same search for each env id alone, starting from
  ``state_machine.json`` -> ``agents/tuned/state_machine_per_id.json``, the calibration
  the benchmark gives the state machine on that id (as it gives the phase rule its
  threshold tuned for the id). An id where nothing beats the start keeps the start.
  The ids tuned (``--envs``, default all) replace their entries in an existing file and
  the other ids keep theirs, so a new scenario is calibrated without re-tuning the rest;
  every entry records the command that wrote it.

Every score is :func:`lsdiff_env.episode_score` averaged over ``--seeds`` episodes of
each env id, seeds taken from :data:`agents.bench.suite.TUNE_SEEDS` only (starting at
``--seed-offset``); every candidate of a population (or grid) is one group of lanes of one
native vector env per env id (``gym.make_vec(id, num_envs=n,
vectorization_mode="vector_entry_point")``, each lane reset with its own seed).

Usage::

    python benchmarks/tune_controllers.py --budget 400 --seeds 40
    python benchmarks/tune_controllers.py --controller state_machine --budget 24 --seeds 6
    python benchmarks/tune_controllers.py --controller state_machine --per-id --seeds 40
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import Controller
from agents.baselines import THRESHOLD_FILES, THROTTLE_GRID, PhaseRule, SlipFeedback
from agents.bench.rollout import run_episodes
from agents.bench.suite import SUITE_IDS, TUNE_SEEDS, vehicle_of
from agents.state_machine import PER_ID_FILE, TUNED_FILE, StateMachine, StateMachineParams

#: phase-rule throttle thresholds tried
#: state-machine fields CMA-ES tunes: name -> (low, high) in the field's unit
SM_SPACE: dict[str, tuple[float, float]] = {
    "throttle_on": (0.05, 0.7),
    "spin_target": (0.0, 2.0),
    "spin_target_throttle": (0.0, 3.0),
    "lock_margin": (0.3, 2.0),
    "lock_floor": (0.0, 0.6),
    "braking_share": (0.0, 1.0),
    "mid_corner_share": (0.0, 0.4),
    "yaw_excess_on": (0.03, 0.4),
}
#: fields tied to a tuned one: off threshold = ratio x on threshold (the hysteresis)
SM_TIED = {"throttle_off": ("throttle_on", 2.0 / 3.0), "yaw_excess_off": ("yaw_excess_on", 0.5)}


def tune_seeds(n: int, offset: int) -> list[int]:
    """``n`` seeds from :data:`TUNE_SEEDS` starting at ``offset`` (ValueError outside it)."""
    seeds = list(range(offset, offset + n))
    if n < 1 or seeds[0] not in TUNE_SEEDS or seeds[-1] not in TUNE_SEEDS:
        raise ValueError(f"--seeds {n} --seed-offset {offset}: the seeds must lie in "
                         f"TUNE_SEEDS = {TUNE_SEEDS}")
    return seeds


def scores_of(controllers: Sequence[Controller], env_id: str, seeds: list[int],
              bar: Any) -> np.ndarray:
    """Per-controller mean episode score (m/s) on ``seeds`` of ``env_id``."""
    infos = run_episodes(controllers, env_id, seeds, progress=bar)
    return np.array([np.mean([fi["score"] for fi in group]) for group in infos])


#: the rules with a per-id throttle threshold: name -> class
THRESHOLD_RULES = {"phase_rule": PhaseRule, "slip_feedback": SlipFeedback}


def tune_threshold(rule: str, env_ids: Sequence[str], seeds: list[int],
                   grid: Sequence[float], bar: Any) -> dict[str, Any]:
    """Best ``throttle_on`` of ``grid`` for ``rule`` per env id (ties: the lowest)."""
    grid = sorted(float(x) for x in grid)
    table, scores = {}, {}
    for env_id in env_ids:
        s = scores_of([THRESHOLD_RULES[rule](throttle_on=x) for x in grid], env_id, seeds, bar)
        best = int(np.argmax(s))
        table[env_id] = grid[best]
        scores[env_id] = {"best": float(s[best]), "all": s.tolist()}
    return {"throttle_on": table, "score": scores, "grid": grid}


def merge_thresholds(earlier: dict[str, Any], res: dict[str, Any],
                     meta: dict[str, Any]) -> dict[str, Any]:
    """The threshold file after tuning ``meta["envs"]``: ``res`` (:func:`tune_threshold`)
    for those ids, ``earlier``'s file for every other id, in the suite's order, with
    ``tuned_by`` giving each id's command, seeds and grid (an entry from before the file
    recorded them gets ``earlier``'s own)."""
    tuned_by = {e: earlier.get("tuned_by", {}).get(e) or {
        "command": earlier.get("command"), "seeds": earlier.get("seeds"),
        "grid": earlier.get("grid")} for e in earlier.get("throttle_on", {})}
    tuned_by.update({e: {"command": meta["command"], "seeds": meta["seeds"],
                         "grid": res["grid"]} for e in meta["envs"]})
    ids = [e for e in SUITE_IDS if e in tuned_by]

    def merged(key: str) -> dict[str, Any]:
        table = {**earlier.get(key, {}), **res[key]}
        return {e: table[e] for e in ids}

    return {**meta, "envs": ids, "throttle_on": merged("throttle_on"),
            "score": merged("score"), "grid": res["grid"], "tuned_by": tuned_by}


def sm_params(x: np.ndarray) -> dict[str, float]:
    """Unit-box point ``x`` -> the tuned (and tied) StateMachineParams fields."""
    out = {name: float(lo + (hi - lo) * np.clip(xi, 0.0, 1.0))
           for (name, (lo, hi)), xi in zip(SM_SPACE.items(), x, strict=True)}
    for tied, (source, ratio) in SM_TIED.items():
        out[tied] = out[source] * ratio
    return out


def sm_point(params: StateMachineParams) -> np.ndarray:
    """The unit-box point of the tuned fields of ``params``."""
    return np.array([(getattr(params, n) - lo) / (hi - lo) for n, (lo, hi) in SM_SPACE.items()])


def suite_score(candidates: list[dict[str, float]], env_ids: Sequence[str], seeds: list[int],
                bar: Any, base: StateMachineParams | None = None) -> np.ndarray:
    """Mean score over the suite of each candidate parameter set (fields over ``base``,
    default the dataclass defaults)."""
    base = StateMachineParams() if base is None else base
    total = np.zeros(len(candidates))
    for env_id in env_ids:
        vehicle = vehicle_of(env_id)
        ctrls = [StateMachine(params=base, vehicle=vehicle, **c) for c in candidates]
        total += scores_of(ctrls, env_id, seeds, bar)
    return total / len(env_ids)


def tune_state_machine(env_ids: Sequence[str], seeds: list[int], budget: int, popsize: int,
                       cma_seed: int, bar: Any,
                       start: StateMachineParams | None = None) -> dict[str, Any]:
    """CMA-ES over :data:`SM_SPACE` from ``start`` (default: the dataclass defaults); the
    best candidate seen (``start`` itself if nothing beats it)."""
    import cma

    start = StateMachineParams() if start is None else start
    x0 = np.clip(sm_point(start), 0.0, 1.0)
    default_score = float(suite_score([sm_params(x0)], env_ids, seeds, bar, start)[0])
    best_x, best_score = x0, default_score
    es = cma.CMAEvolutionStrategy(x0, 0.25, {"bounds": [0.0, 1.0], "popsize": popsize,
                                             "seed": cma_seed, "verbose": -9})
    history = []
    for _ in range(budget // popsize):
        xs = es.ask()
        s = suite_score([sm_params(np.asarray(x)) for x in xs], env_ids, seeds, bar, start)
        es.tell(xs, (-s).tolist())  # cma minimises
        k = int(np.argmax(s))
        if s[k] > best_score:
            best_x, best_score = np.asarray(xs[k]), float(s[k])
        history.append({"evaluations": es.countevals, "best_of_generation": float(s[k]),
                        "mean_of_generation": float(s.mean())})
    params = StateMachineParams(**{**start.to_dict(), **sm_params(best_x)})
    return {"params": params.to_dict(), "tuned": list(SM_SPACE), "tied": SM_TIED,
            "score": best_score, "default_score": default_score,
            "evaluations": int(es.countevals), "popsize": popsize, "cma_seed": cma_seed,
            "history": history}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="Outputs: agents/tuned/phase_rule.json, "
                                        "agents/tuned/slip_feedback.json and "
                                        "agents/tuned/state_machine.json (see --out-dir).")
    ap.add_argument("--controller",
                    choices=("all", *THRESHOLD_RULES, "state_machine"),
                    default="all", help="what to tune (default: all)")
    ap.add_argument("--envs", default=",".join(SUITE_IDS),
                    help="comma-separated env ids (default: the whole suite)")
    ap.add_argument("--seeds", type=int, default=40,
                    help="tuning episodes per env id and candidate (default 40)")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="first tuning seed (inside TUNE_SEEDS; default 0)")
    ap.add_argument("--budget", type=int, default=400,
                    help="CMA-ES candidate evaluations for the state machine, in whole "
                         "populations; each is one candidate on every env id and seed "
                         "(default 400)")
    ap.add_argument("--popsize", type=int, default=8, help="CMA-ES population (default 8)")
    ap.add_argument("--cma-seed", type=int, default=1, help="CMA-ES random seed (default 1)")
    ap.add_argument("--throttle-grid", default=",".join(f"{x:g}" for x in THROTTLE_GRID),
                    help="comma-separated phase-rule throttle thresholds to try "
                         "(default %(default)s)")
    ap.add_argument("--out-dir", type=Path, default=TUNED_FILE.parent,
                    help="where the JSON files go (default: agents/tuned/ of the package, which "
                         "the controllers load)")
    ap.add_argument("--per-id", action="store_true",
                    help="state machine: tune each env id alone, from state_machine.json, "
                         "into state_machine_per_id.json")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.per_id and args.controller != "state_machine":
        ap.error("--per-id goes with --controller state_machine")
    env_ids = [e.strip() for e in args.envs.split(",") if e.strip()]
    unknown = [e for e in env_ids if e not in SUITE_IDS]
    if unknown or not env_ids:
        ap.error(f"--envs {args.envs!r}: unknown ids {unknown}; choose from "
                 f"{', '.join(SUITE_IDS)}")
    if args.budget < args.popsize or args.popsize < 2:
        ap.error(f"--budget {args.budget} --popsize {args.popsize}: expected popsize >= 2 "
                 f"and budget >= popsize")
    try:
        seeds = tune_seeds(args.seeds, args.seed_offset)
        grid = [float(x) for x in args.throttle_grid.split(",")]
    except ValueError as err:
        ap.error(str(err))
    if not all(0.0 <= x <= 1.0 for x in grid):
        ap.error(f"--throttle-grid {args.throttle_grid!r}: thresholds must lie in [0, 1]")

    n_sm = (args.budget // args.popsize * args.popsize + 1) * len(env_ids) * len(seeds)
    rules = [r for r in THRESHOLD_RULES if args.controller in ("all", r)]
    total = (len(rules) * len(grid) * len(env_ids) * len(seeds)
             + (n_sm if args.controller in ("all", "state_machine") else 0))
    from tqdm import tqdm
    bar = tqdm(total=total, unit="ep", file=sys.stderr, disable=args.no_progress)
    command = "python benchmarks/tune_controllers.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    meta = {"command": command.strip(), "envs": env_ids,
            "seeds": [seeds[0], seeds[-1]], "episodes_per_env": len(seeds)}
    args.out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for rule in rules:
        res = tune_threshold(rule, env_ids, seeds, grid, bar)
        path = args.out_dir / THRESHOLD_FILES[rule].name
        earlier = json.loads(path.read_text()) if path.exists() else {}
        path.write_text(json.dumps(merge_thresholds(earlier, res, meta), indent=1) + "\n")
        tqdm.write(f"{rule} -> {path}", file=sys.stderr)
        print(f"\n{rule}:\n")
        print("| env id | tuned throttle_on | score (m/s) | worst on the grid (m/s) |")
        print("|---|---|---|---|")
        for env_id in env_ids:
            sc = res["score"][env_id]
            print(f"| {env_id} | {res['throttle_on'][env_id]:.2f} | {sc['best']:.3f} | "
                  f"{min(sc['all']):.3f} |")
    if args.per_id:
        start = StateMachineParams.tuned(args.out_dir / TUNED_FILE.name)
        path = args.out_dir / PER_ID_FILE.name
        earlier = json.loads(path.read_text()) if path.exists() else {}
        table = earlier.get("per_id", {})
        for entry in table.values():  # a file from before entries recorded their command
            for key in ("command", "seeds"):
                entry.setdefault(key, earlier.get(key))
        for env_id in env_ids:
            res = tune_state_machine([env_id], seeds, args.budget, args.popsize, args.cma_seed,
                                     bar, start)
            table[env_id] = {**{k: res[k] for k in ("params", "score", "default_score",
                                                    "evaluations")},
                             "command": meta["command"], "seeds": meta["seeds"]}
        table = {k: table[k] for k in SUITE_IDS if k in table}  # the suite's order
        path.write_text(json.dumps({"envs": list(table), "tuned": list(SM_SPACE),
                                    "tied": SM_TIED, "start": str(TUNED_FILE.name),
                                    "per_id": table}, indent=1) + "\n")
        tqdm.write(f"state machine per id -> {path}", file=sys.stderr)
        print("\n| env id | score, tuned for the id (m/s) | suite-wide parameters (m/s) |")
        print("|---|---|---|")
        for env_id in env_ids:
            r = table[env_id]
            print(f"| {env_id} | {r['score']:.3f} | {r['default_score']:.3f} |")
    elif args.controller in ("all", "state_machine"):
        res = tune_state_machine(env_ids, seeds, args.budget, args.popsize, args.cma_seed, bar)
        path = args.out_dir / TUNED_FILE.name
        path.write_text(json.dumps({**meta, **res}, indent=1) + "\n")
        tqdm.write(f"state machine -> {path}", file=sys.stderr)
        print(f"\nstate machine: suite score {res['score']:.3f} m/s (defaults "
              f"{res['default_score']:.3f}) after {res['evaluations']} evaluations")
        print("\n| parameter | tuned value |\n|---|---|")
        for name in (*SM_SPACE, *SM_TIED):
            print(f"| {name} | {res['params'][name]:.4g} |")
    bar.close()
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
