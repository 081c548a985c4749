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

With ``--executor ray`` (:mod:`agents.bench.executors`, docs/cluster.md) the episodes run
as Ray tasks, by (env id, chunk of ``--chunk`` tuning seeds): a task builds the candidates
of one grid (both threshold rules' grids fan out together) or of one CMA-ES population
inside its worker and plays them all on its seeds. Each generation of CMA-ES fans out its
population's tasks and gathers them before the next is asked for; with ``--per-id`` the
searches of all the ids step together, a generation of every id in one fan-out (each
search keeps its own random state, so each is the search it would be alone). The per-seed
scores are put back in seed order before any mean is taken, so the tuned parameters and
the JSON files are byte for byte the local run's (the executor flags are not part of the
recorded ``command``).

Usage::

    python benchmarks/tune_controllers.py --budget 400 --seeds 40
    python benchmarks/tune_controllers.py --controller state_machine --budget 24 --seeds 6
    python benchmarks/tune_controllers.py --controller state_machine --per-id --seeds 40
    python benchmarks/tune_controllers.py --executor ray --address HEAD:6379 --chunk 10
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import Controller
from agents.baselines import THRESHOLD_FILES, THROTTLE_GRID, PhaseRule, SlipFeedback
from agents.bench.executors import (
    ExecutorError,
    LocalExecutor,
    RayExecutor,
    Task,
    add_executor_flags,
    chunks,
    executor_from_flags,
    seed_text,
    strip_executor_flags,
    task_values,
)
from agents.bench.rollout import run_episodes
from agents.bench.suite import SUITE_IDS, TUNE_SEEDS, vehicle_of
from agents.state_machine import PER_ID_FILE, TUNED_FILE, StateMachine, StateMachineParams

#: seeds per task with ``--executor ray`` (a task plays a whole grid or CMA-ES population on
#: them: 10 seeds x a population of 8 are 80 episodes, seconds of work)
DEFAULT_CHUNK = 10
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


#: the rules with a per-id throttle threshold: name -> class
THRESHOLD_RULES = {"phase_rule": PhaseRule, "slip_feedback": SlipFeedback}
#: the controller kinds a candidate can be: the threshold rules and the state machine
KINDS = (*THRESHOLD_RULES, "state_machine")


def build_candidate(kind: str, env_id: str, fields: Mapping[str, float],
                    base: StateMachineParams | None = None) -> Controller:
    """The controller of one candidate: a threshold rule of :data:`THRESHOLD_RULES` with
    ``fields`` (``throttle_on``), or the state machine for ``env_id``'s vehicle with
    ``fields`` over ``base`` (default the dataclass defaults)."""
    if kind == "state_machine":
        params = StateMachineParams() if base is None else base
        return StateMachine(params=params, vehicle=vehicle_of(env_id), **fields)
    return THRESHOLD_RULES[kind](**fields)


def candidates_task(kind: str, env_id: str, candidates: Sequence[Mapping[str, float]],
                    seeds: Sequence[int], base: StateMachineParams | None = None,
                    progress: Any = None) -> list[list[float]]:
    """One (env id, seed chunk) task, in this process or a worker: builds every candidate
    (:func:`build_candidate`) and plays them all on ``seeds`` of ``env_id`` as the lanes of
    one vector env; the score of each seed, one list per candidate."""
    ctrls = [build_candidate(kind, env_id, c, base) for c in candidates]
    infos = run_episodes(ctrls, env_id, seeds, progress=progress)
    return [[fi["score"] for fi in group] for group in infos]


@dataclass(frozen=True)
class Batch:
    """Candidates of one kind to score on some env ids (:func:`score_batches`).

    :param kind: one of :data:`KINDS`.
    :param env_ids: the ids each candidate plays.
    :param candidates: each candidate's fields (:func:`build_candidate`).
    :param base: the state machine's parameters under the fields (None: the defaults).
    :param label: what a task's label and errors call the batch.
    """

    kind: str
    env_ids: tuple[str, ...]
    candidates: tuple[Mapping[str, float], ...]
    base: StateMachineParams | None = None
    label: str = ""


#: where the candidates play (:mod:`agents.bench.executors`)
Executor = LocalExecutor | RayExecutor


def score_batches(executor: Executor, batches: Sequence[Batch], seeds: Sequence[int],
                  bar: Any, chunk: int | None = None) -> list[np.ndarray]:
    """The mean score (m/s) on ``seeds`` of every candidate of every batch on each of its
    env ids, ``out[b][i, c]``: batch b, env id i, candidate c.

    One fan-out of ``executor``: a :func:`candidates_task` per (batch, env id, seed chunk)
    of ``chunk`` seeds (None: the executor's, else :data:`DEFAULT_CHUNK`; the local
    executor plays all of an id's seeds in one task). The per-seed scores are joined in
    seed order before the mean, so the result is the same whatever the chunking and the
    order the tasks finish in."""
    size = None if executor.name == "local" else (chunk or executor.chunk or DEFAULT_CHUNK)
    parts = chunks(seeds, size)
    tasks = [Task((b, i, k), candidates_task,
                  (batch.kind, env_id, list(batch.candidates), part, batch.base),
                  " ".join(filter(None, (batch.kind, batch.label, env_id, seed_text(part)))),
                  env_id, tuple(part), len(batch.candidates) * len(part))
             for b, batch in enumerate(batches) for i, env_id in enumerate(batch.env_ids)
             for k, part in enumerate(parts)]
    values = task_values(executor.run(tasks, bar), "tune_controllers")
    out = []
    for b, batch in enumerate(batches):
        per_id = []
        for i in range(len(batch.env_ids)):
            per_chunk = [values[b, i, k] for k in range(len(parts))]
            per_id.append([np.mean([x for scores in per_chunk for x in scores[c]])
                           for c in range(len(batch.candidates))])
        out.append(np.array(per_id))
    return out


def tune_thresholds(rules: Sequence[str], env_ids: Sequence[str], seeds: list[int],
                    grid: Sequence[float], bar: Any, executor: Executor | None = None,
                    chunk: int | None = None) -> dict[str, dict[str, Any]]:
    """:func:`tune_threshold` of every rule of ``rules``, all of their (rule, env id, seed
    chunk) tasks in one fan-out of ``executor`` (default: this process)."""
    if not rules:
        return {}
    executor = LocalExecutor() if executor is None else executor
    grid = sorted(float(x) for x in grid)
    batches = [Batch(rule, tuple(env_ids), tuple({"throttle_on": x} for x in grid))
               for rule in rules]
    with executor:
        scored = score_batches(executor, batches, seeds, bar, chunk)
    out = {}
    for rule, per_id in zip(rules, scored, strict=True):
        table, scores = {}, {}
        for env_id, s in zip(env_ids, per_id, strict=True):
            best = int(np.argmax(s))
            table[env_id] = grid[best]
            scores[env_id] = {"best": float(s[best]), "all": s.tolist()}
        out[rule] = {"throttle_on": table, "score": scores, "grid": grid}
    return out


def tune_threshold(rule: str, env_ids: Sequence[str], seeds: list[int],
                   grid: Sequence[float], bar: Any, executor: Executor | None = None,
                   chunk: int | None = None) -> dict[str, Any]:
    """Best ``throttle_on`` of ``grid`` for ``rule`` per env id (ties: the lowest)."""
    return tune_thresholds([rule], env_ids, seeds, grid, bar, executor, chunk)[rule]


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


def suite_mean(per_id: np.ndarray) -> np.ndarray:
    """Each candidate's mean over the env ids of its per-id scores (``per_id[i, c]``),
    summed id after id."""
    total = np.zeros(per_id.shape[1])
    for row in per_id:
        total += row
    return total / len(per_id)


def suite_score(candidates: list[dict[str, float]], env_ids: Sequence[str], seeds: list[int],
                bar: Any, base: StateMachineParams | None = None,
                executor: Executor | None = None, chunk: int | None = None) -> np.ndarray:
    """Mean score over the suite of each candidate parameter set (fields over ``base``,
    default the dataclass defaults)."""
    executor = LocalExecutor() if executor is None else executor
    batch = Batch("state_machine", tuple(env_ids), tuple(candidates), base)
    with executor:
        return suite_mean(score_batches(executor, [batch], seeds, bar, chunk)[0])


class Search:
    """One CMA-ES search over :data:`SM_SPACE` on ``env_ids`` from ``start``, asked for a
    population and told its scores (:func:`tune_state_machines` steps several together).

    ``cma`` draws from numpy's global random state, which it seeds with ``cma_seed``: every
    call into it runs with the search's own state swapped in (and the caller's put back),
    so that searches stepped in turn draw what each would draw alone."""

    def __init__(self, env_ids: Sequence[str], start: StateMachineParams | None,
                 popsize: int, cma_seed: int) -> None:
        import cma

        self.env_ids = tuple(env_ids)
        self.start = StateMachineParams() if start is None else start
        self.x0 = np.clip(sm_point(self.start), 0.0, 1.0)
        self.popsize, self.cma_seed = popsize, cma_seed
        self._state: Any = None
        with self._own_random_state():
            self.es = cma.CMAEvolutionStrategy(self.x0, 0.25, {
                "bounds": [0.0, 1.0], "popsize": popsize, "seed": cma_seed, "verbose": -9})
        self.best_x, self.best_score = self.x0, -np.inf
        self.default_score = -np.inf
        self.history: list[dict[str, Any]] = []
        self._xs: list[np.ndarray] = []

    @contextmanager
    def _own_random_state(self) -> Iterator[None]:
        outer = np.random.get_state()
        if self._state is not None:
            np.random.set_state(self._state)
        try:
            yield
        finally:
            self._state = np.random.get_state()
            np.random.set_state(outer)

    def batch(self, xs: Sequence[np.ndarray], label: str) -> Batch:
        """The unit-box points ``xs`` as a :class:`Batch` of state-machine candidates."""
        return Batch("state_machine", self.env_ids,
                     tuple(sm_params(np.asarray(x)) for x in xs), self.start, label)

    def begin(self, default_score: float) -> None:
        """Record the start's score: the best so far."""
        self.default_score = self.best_score = float(default_score)

    def ask(self) -> Batch:
        """The next population, as a :class:`Batch`."""
        with self._own_random_state():
            self._xs = self.es.ask()
        return self.batch(self._xs, f"generation {len(self.history) + 1}")

    def tell(self, s: np.ndarray) -> None:
        """The suite scores of the population of the last :meth:`ask`."""
        with self._own_random_state():
            self.es.tell(self._xs, (-s).tolist())  # cma minimises
        k = int(np.argmax(s))
        if s[k] > self.best_score:
            self.best_x, self.best_score = np.asarray(self._xs[k]), float(s[k])
        self.history.append({"evaluations": self.es.countevals,
                             "best_of_generation": float(s[k]),
                             "mean_of_generation": float(s.mean())})

    def result(self) -> dict[str, Any]:
        """The best candidate seen (the start itself if nothing beat it), as
        :func:`tune_state_machine` returns it."""
        params = StateMachineParams(**{**self.start.to_dict(), **sm_params(self.best_x)})
        return {"params": params.to_dict(), "tuned": list(SM_SPACE), "tied": SM_TIED,
                "score": self.best_score, "default_score": self.default_score,
                "evaluations": int(self.es.countevals), "popsize": self.popsize,
                "cma_seed": self.cma_seed, "history": self.history}


def tune_state_machines(problems: Sequence[tuple[Sequence[str], StateMachineParams | None]],
                        seeds: list[int], budget: int, popsize: int, cma_seed: int, bar: Any,
                        executor: Executor | None = None,
                        chunk: int | None = None) -> list[dict[str, Any]]:
    """:func:`tune_state_machine` of every ``(env_ids, start)`` of ``problems``, the
    searches stepped together: the starts in one fan-out of ``executor`` (default: this
    process), then each generation of every search in one fan-out, gathered before the
    next is asked for. Each result is the one its search gives alone."""
    executor = LocalExecutor() if executor is None else executor
    searches = [Search(env_ids, start, popsize, cma_seed) for env_ids, start in problems]
    with executor:
        starts = score_batches(executor, [s.batch([s.x0], "start") for s in searches],
                               seeds, bar, chunk)
        for search, per_id in zip(searches, starts, strict=True):
            search.begin(suite_mean(per_id)[0])
        for _ in range(budget // popsize):
            scored = score_batches(executor, [s.ask() for s in searches], seeds, bar, chunk)
            for search, per_id in zip(searches, scored, strict=True):
                search.tell(suite_mean(per_id))
    return [s.result() for s in searches]


def tune_state_machine(env_ids: Sequence[str], seeds: list[int], budget: int, popsize: int,
                       cma_seed: int, bar: Any, start: StateMachineParams | None = None,
                       executor: Executor | None = None,
                       chunk: int | None = None) -> dict[str, Any]:
    """CMA-ES over :data:`SM_SPACE` from ``start`` (default: the dataclass defaults); the
    best candidate seen (``start`` itself if nothing beats it)."""
    return tune_state_machines([(env_ids, start)], seeds, budget, popsize, cma_seed, bar,
                               executor, chunk)[0]


def main(argv: list[str] | None = None) -> int:
    """The command line (``benchmarks/tune_controllers.py``); the exit status."""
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
    add_executor_flags(ap, f"default {DEFAULT_CHUNK}: a task plays a whole grid or CMA-ES "
                           f"population on N tuning seeds of one id")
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
    executor = executor_from_flags(ap, args)
    try:
        executor.check()  # Ray installed, its address answering: before any work
    except (ExecutorError, ImportError) as err:
        ap.error(f"--executor {args.executor}: {err}")

    n_sm = (args.budget // args.popsize * args.popsize + 1) * len(env_ids) * len(seeds)
    rules = [r for r in THRESHOLD_RULES if args.controller in ("all", r)]
    total = (len(rules) * len(grid) * len(env_ids) * len(seeds)
             + (n_sm if args.controller in ("all", "state_machine") else 0))
    from tqdm import tqdm
    bar = tqdm(total=total, unit="ep", file=sys.stderr, disable=args.no_progress)
    # where the work ran is not part of the result: the files are the local run's
    command = "python benchmarks/tune_controllers.py " + " ".join(strip_executor_flags(
        argv if argv is not None else sys.argv[1:]))
    meta = {"command": command.strip(), "envs": env_ids,
            "seeds": [seeds[0], seeds[-1]], "episodes_per_env": len(seeds)}
    args.out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    try:
        with executor:
            _tune_and_write(args, env_ids, seeds, grid, rules, meta, bar, executor)
    except ExecutorError as err:
        print(f"tune_controllers.py: error: {err}", file=sys.stderr)
        return 1
    finally:
        bar.close()
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return 0


def _tune_and_write(args: argparse.Namespace, env_ids: list[str], seeds: list[int],
                    grid: list[float], rules: list[str], meta: dict[str, Any], bar: Any,
                    executor: Executor) -> None:
    """:func:`main`'s searches, run by ``executor``, each file written (and its table
    printed) as its search ends."""
    from tqdm import tqdm

    thresholds = tune_thresholds(rules, env_ids, seeds, grid, bar, executor, args.chunk)
    for rule in rules:
        res = thresholds[rule]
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
        per_id = tune_state_machines([([e], start) for e in env_ids], seeds, args.budget,
                                     args.popsize, args.cma_seed, bar, executor, args.chunk)
        for env_id, res in zip(env_ids, per_id, strict=True):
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
        res = tune_state_machine(env_ids, seeds, args.budget, args.popsize, args.cma_seed, bar,
                                 executor=executor, chunk=args.chunk)
        path = args.out_dir / TUNED_FILE.name
        path.write_text(json.dumps({**meta, **res}, indent=1) + "\n")
        tqdm.write(f"state machine -> {path}", file=sys.stderr)
        print(f"\nstate machine: suite score {res['score']:.3f} m/s (defaults "
              f"{res['default_score']:.3f}) after {res['evaluations']} evaluations")
        print("\n| parameter | tuned value |\n|---|---|")
        for name in (*SM_SPACE, *SM_TIED):
            print(f"| {name} | {res['params'][name]:.4g} |")


if __name__ == "__main__":
    raise SystemExit(main())
