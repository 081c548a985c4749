"""Headroom: how much a controller that knows the scenario beats the best simple rule.

Per env id, on the evaluation seeds (``agents.bench.suite.eval_seeds``: seed
``EVAL_SEED_BASE + k`` for k in ``--seeds A:B``), every policy plays the same episodes:

* ``open`` (p = 0) and ``locked`` (p = p_max);
* ``best constant``: one constant share for all seeds, chosen on the tuning seeds;
* ``clairvoyant constant``: the best constant of the grid on each seed (knows the seed);
* ``phase rule`` (``agents`` ``phase_rule``) and ``slip feedback`` (``slip_feedback``,
  the simple state-feedback rule), each with ``throttle_on`` tuned per env id on the
  tuning seeds (``--tune-seeds C:D``, seeds of ``agents.bench.suite.TUNE_SEEDS``);
* ``oracle``: :func:`agents.bench.oracle.optimise_schedule` on each seed (``--budget``
  episodes a seed), a residual schedule on a closed-loop rule (``--oracle-base``): by
  default (``best``) the one of the tuned phase rule, the tuned slip-feedback rule and
  the state machine (calibrated for the id, as ``lsdiff-bench`` makes it) that scores
  best on the tuning seeds (``all``: one search on each of the three, the best kept per
  seed). The residual 0 is among the schedules it tries, so the oracle never scores below
  its base rule on a seed; a closed-loop base matters because a rule
  that reacts to a slide can beat any open-loop schedule on a rule that knows only the
  phase;
* ``state machine`` (``agents`` ``state_machine``, its calibration for the id), for
  reference; it is not a simple rule;
* ``best random`` (with ``--random N``): per seed, the best of N residual schedules drawn
  uniformly within +-``--random-amplitude`` (p / p_max) of the oracle's base rule, the
  zero residual (the rule itself) among them. No search, only selection: it measures how
  much of the oracle's gain a seed hands to whoever tries many nearby clutch schedules on
  it and keeps the best, which no controller that cannot replay the seed can collect.
* ``shared schedule`` (with ``--shared BUDGET``): ONE residual schedule on the oracle's
  base rule for every seed of the id (:func:`agents.bench.oracle.optimise_shared_schedule`:
  knots at fractions of each seed's road, the same search as the oracle over ``BUDGET``
  candidates, each scored on the first ``--shared-seeds`` tuning seeds), then played on
  the evaluation seeds: a seed-blind oracle, which knows the scenario's family but not the
  episode. Its gain over the base is what a schedule along the road can add without
  replaying the seed.

The best simple rule is the best of ``best constant``, ``phase rule`` and ``slip
feedback`` by mean score on the evaluation seeds. Headroom = oracle minus the best simple
rule, paired per seed: mean in m/s and in % of the rule's mean score, with a 95 % t
confidence interval over seeds; and the same on exit speed over the seeds both finish.
The same pair of figures compares slip feedback with the phase rule: whether state
feedback beats a rule that knows only the phase.
Score: :func:`lsdiff_env.episode_score` (exit speed, 0 for a failed episode).

Output: a markdown table per env id on stdout, then one JSON line (also written to
``--json FILE``)::

    {"benchmark": "headroom", "command": str, "envs": {env_id: {
        "seeds": [int, ...],                 # evaluation seeds
        "tune_seeds": [int, ...],            # tuning seeds
        "budget": int, "knots": int, "restarts": int, "popsize": int,   # oracle settings
        "oracle_base": "best" | "all" | "phase_rule" | "slip_feedback" | "state_machine" | "none",
        "oracle_base_rule": str | null,      # the policy (policies, " + "-joined) it sat on
        "oracle_base_scores": {name: float}, # tuning-seed scores "best" picked by
        "best_constant": float,              # share of the best constant (tuning seeds)
        "throttle_on": {"phase rule": float, "slip feedback": float},
        "policies": {name: {"mean_score": float, "exit_speed_finished": float | null,
                            "finished": int, "failures": int,
                            "outcomes": {outcome: int}}},
        "score_mean": {name: float},         # mean score of every policy (m/s)
        "best_simple_rule": str,             # its name among the policies
        "best_simple_rule_mean_score": float,
        "oracle_mean_score": float,
        "oracle_scores": [float, ...],       # per evaluation seed, in "seeds" order (m/s)
        "best_simple_rule_scores": [float, ...],   # the best simple rule's, the same way
        "headroom": {"n": int, "mps": float, "pct": float,
                     "ci95_mps": [lo, hi], "ci95_pct": [lo, hi]},
        "headroom_finished": {...same keys, over the seeds both finish...},
        "random": {"n": int, "amplitude": float},                       # with --random
        "random_headroom": {...},            # best random minus the best rule, paired
        "random_share_of_headroom": float,   # random_headroom / headroom (mean m/s)
        "shared": {"budget": int, "sigma": float, "fit_seeds": [int, ...], "base": str | null,
                   "fit_score": float, "knots": [float, ...]},                 # with --shared
        "shared_headroom": {...},            # shared schedule minus the best rule, paired
        "shared_share_of_headroom": float,   # shared_headroom / headroom (mean m/s)
        "shared_over_base": {...},           # shared schedule minus its base rule, paired
        "feedback_over_phase": {...},          # slip feedback minus the phase rule, paired
        "feedback_over_phase_finished": {...}}},
     "suite_mean": {"headroom": {"ids": int, "pct": float, "ci95_pct": [lo, hi]},
                    "headroom_finished": {...}}}   # mean of the per-id % over the ids

Usage::

    python benchmarks/headroom.py --env LSDiffCorner-v0 --seeds 0:60 --budget 600
    python benchmarks/headroom.py --env suite --executor ray --address HEAD:6379 --chunk 4

With ``--executor ray`` (:mod:`agents.bench.executors`, docs/cluster.md) the work runs as
Ray tasks: the tuning of each id by chunks of ``TUNE_CHUNK`` tuning seeds (or ``--chunk``
if larger), then each id's evaluation seeds by chunks of ``--chunk`` (every policy, the
oracle and ``--random`` on them), and the
shared schedule in one task per id; the JSON line is the local run's, byte for byte (the
executor flags are not part of its ``command``).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats
from tqdm import tqdm

from agents.base import Controller
from agents.baselines import THROTTLE_GRID
from agents.bench.executors import (
    ExecutorError,
    LocalExecutor,
    add_executor_flags,
    executor_from_flags,
    strip_executor_flags,
    task_values,
)
from agents.bench.oracle import (
    CONSTANT_GRID,
    SHARED_POPSIZE,
    LaneRunner,
    default_popsize,
    optimise_schedule,
    optimise_shared_schedule,
    schedule_policy,
)
from agents.bench.rollout import run_episodes
from agents.bench.suite import EVAL_SEED_BASE, SUITE_IDS, TUNE_SEEDS, calibration, eval_seeds
from agents.registry import make_controller

SIMPLE_RULES = ("best constant", "phase rule", "slip feedback")
#: ``--oracle-base`` choices naming one rule -> its policy name
BASES = {"phase_rule": "phase rule", "slip_feedback": "slip feedback",
         "state_machine": "state machine"}
#: evaluation seeds per task with ``--executor ray``: each costs the oracle's whole
#: ``--budget`` (216 episodes a seed at 200), and the oracle searches one seed at a time,
#: so small tasks cost no more CPU than one task of all the seeds (the suite oracle on 4
#: seeds an id: tasks of 2 spent 1 % more CPU than the local run), and end the run evenly
DEFAULT_CHUNK = 2
#: tuning seeds per task with ``--executor ray``: a tuning seed is ~31 short episodes, all
#: of a task's seeds and candidates batched as lanes of one vector env; 30 seeds weigh
#: about what 4 evaluation seeds do, where tasks of 2 tuning seeds cost 38 % more CPU
#: than one task of 8 (narrower batches; measured on LSDiffCorner-v0)
TUNE_CHUNK = 30


def parse_range(text: str, flag: str) -> tuple[int, int]:
    """``"A:B"`` -> (A, B) with 0 <= A < B (ValueError naming the flag otherwise)."""
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise ValueError(f"{flag} {text!r}: expected A:B, two integers") from None
    if not 0 <= a < b:
        raise ValueError(f"{flag} {text!r}: expected 0 <= A < B")
    return a, b


def scores(infos: Sequence[dict[str, Any]]) -> np.ndarray:
    return np.array([fi["score"] for fi in infos])


def summary(infos: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Mean score, exit speed over finished episodes, failure counts of one policy."""
    finished = [fi for fi in infos if fi["outcome"] == "exit"]
    return {"mean_score": float(scores(infos).mean()),
            "exit_speed_finished": (float(np.mean([fi["exit_speed"] for fi in finished]))
                                    if finished else None),
            "finished": len(finished), "failures": len(infos) - len(finished),
            "outcomes": dict(Counter(fi["outcome"] for fi in infos))}


def paired(diff: np.ndarray, reference: float) -> dict[str, Any]:
    """Mean of paired differences with a 95 % t interval, in m/s and % of ``reference``."""
    n = diff.size
    mean = float(diff.mean()) if n else math.nan
    half = (float(stats.t.ppf(0.975, n - 1) * diff.std(ddof=1) / math.sqrt(n))
            if n > 1 else math.nan)
    ci = [mean - half, mean + half]
    scale = 100.0 / reference if reference > 0.0 else math.nan  # nan: no reference speed
    return {"n": int(n), "mps": mean, "pct": mean * scale,
            "ci95_mps": ci, "ci95_pct": [c * scale for c in ci]}


class ShareRule:
    """A controller as the oracle's base rule: observation batch -> share p / p_max;
    ``start(n)`` (called by the oracle as its lanes reset) starts a stateful controller's
    state afresh."""

    def __init__(self, ctrl: Controller) -> None:
        self.ctrl = ctrl
        self.state: Any = None
        self.first = True

    def start(self, n: int) -> None:
        self.state, self.first = None, True

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        starts = np.full(obs.shape[0], self.first)
        action, self.state = self.ctrl.predict(obs, self.state, episode_start=starts)
        self.first = False
        return (action[:, 0].astype(np.float64) + 1.0) / 2.0


def _tune_controllers() -> list[Controller]:
    """The tuning candidates, in order: every constant of the grid, then each threshold
    rule (phase rule, slip feedback) at every ``throttle_on`` of the grid."""
    ctrls = [make_controller("passive", share=c) for c in CONSTANT_GRID]
    for name in ("phase_rule", "slip_feedback"):
        ctrls += [make_controller(name, throttle_on=x) for x in THROTTLE_GRID]
    return ctrls


def _state_machine(env_id: str) -> Controller:
    return make_controller("state_machine", **calibration("state_machine", env_id))


def tune_task(env_id: str, tune_seeds: list[int], state_machine: bool = False,
              progress: Any = None) -> dict[str, Any]:
    """The tuning episodes of ``env_id`` on ``tune_seeds`` (all of them, or a chunk): per
    seed, the score of every candidate of :func:`_tune_controllers` (``"scores"``, one list
    per candidate) and, with ``state_machine``, of the state machine (``"state
    machine"``, for ``--oracle-base best``; else None)."""
    runs = run_episodes(_tune_controllers(), env_id, tune_seeds, progress=progress)
    out: dict[str, Any] = {"scores": [[fi["score"] for fi in g] for g in runs],
                           "state machine": None}
    if state_machine:
        sm = run_episodes(_state_machine(env_id), env_id, tune_seeds, progress=progress)[0]
        out["state machine"] = [fi["score"] for fi in sm]
    return out


def tuned(per_seed: Sequence[Sequence[float]]
          ) -> tuple[float, dict[str, float], dict[str, float]]:
    """Best constant share, best ``throttle_on`` of each threshold rule, and each rule's
    mean score (m/s) at that threshold, from :func:`tune_task`'s per-seed scores."""
    means = [np.array(g, dtype=float).mean() for g in per_seed]
    n_c, n_t = len(CONSTANT_GRID), len(THROTTLE_GRID)
    best_constant = float(CONSTANT_GRID[int(np.argmax(means[:n_c]))])
    per_rule = {name: means[n_c + j * n_t:n_c + (j + 1) * n_t]
                for j, name in enumerate(("phase rule", "slip feedback"))}
    throttle_on = {name: float(THROTTLE_GRID[int(np.argmax(m))]) for name, m in per_rule.items()}
    tuned_score = {name: float(np.max(m)) for name, m in per_rule.items()}
    return best_constant, throttle_on, tuned_score


def tune(env_id: str, tune_seeds: list[int],
         bar: tqdm) -> tuple[float, dict[str, float], dict[str, float]]:
    """Best constant share, best ``throttle_on`` of each threshold rule, and each rule's
    mean score (m/s) at that threshold, all on the tuning seeds."""
    return tuned(tune_task(env_id, tune_seeds, progress=bar)["scores"])


def pick_bases(choice: str, tuned_score: dict[str, float],
               state_machine_scores: Sequence[float] | None
               ) -> tuple[list[str], dict[str, float]]:
    """The oracle's base rules for ``--oracle-base choice`` (see
    :func:`oracle_base_rules`) from the tuned rules' scores and, for ``best``, the state
    machine's per-seed scores on the tuning seeds."""
    if choice == "none":
        return [], {}
    if choice == "all":
        return list(BASES.values()), {}
    if choice != "best":
        return [BASES[choice]], {}
    candidates = {**tuned_score, "state machine": float(
        np.array(state_machine_scores, dtype=float).mean())}
    return [max(candidates, key=candidates.__getitem__)], candidates


def oracle_base_rules(choice: str, named: dict[str, Controller], env_id: str,
                      tune_seeds: list[int], tuned_score: dict[str, float],
                      bar: tqdm) -> tuple[list[str], dict[str, float]]:
    """The policies (keys of ``named``) the oracle's residual sits on for ``--oracle-base
    choice``, and the tuning-seed scores they were picked by: ``best``, the closed-loop
    rule (of the phase rule, slip feedback and the state machine) that scores highest on
    the tuning seeds, so the oracle is never below the best rule a user could deploy;
    ``all``, a search on each of the three, the best kept per seed; none for ``none``."""
    sm = None
    if choice == "best":
        sm = [fi["score"] for fi in run_episodes(named["state machine"], env_id, tune_seeds,
                                                 progress=bar)[0]]
    return pick_bases(choice, tuned_score, sm)


def best_schedule(env_id: str, seed: int, bases: list[str], named: dict[str, Controller],
                  bar: tqdm, **search: Any) -> dict[str, Any]:
    """The oracle on one seed: a schedule search on each base rule (a plain schedule when
    ``bases`` is empty), the best-scoring result kept (``base``: the rule it sat on)."""
    found = []
    for name in bases or [None]:
        r = optimise_schedule(env_id, seed, base=None if name is None else
                              ShareRule(named[name]), **search)
        bar.update(r.evaluations)
        found.append((name, r))
    name, r = max(found, key=lambda pair: pair[1].score)  # the first of equals
    return {"outcome": r.outcome, "exit_speed": r.exit_speed, "score": r.score, "seed": seed,
            "base": name}


def best_random(env_id: str, seed: int, bases: list[str], named: dict[str, Controller],
                n: int, amplitude: float, knots: int, bar: tqdm) -> dict[str, Any]:
    """Per seed, the best of ``n`` residual schedules drawn uniformly within
    +-``amplitude`` on each base rule (the first draw is the zero residual: the rule
    itself); the draws come from ``seed``, so the same seed gives the same result."""
    rng = np.random.default_rng(seed)
    found = []
    with LaneRunner(env_id) as runner:
        stations = np.linspace(0.0, runner.exit_distance(seed), knots)
        for name in bases:
            draws = rng.uniform(-amplitude, amplitude, size=(n, knots))
            draws[0] = 0.0
            eps = runner.run([seed] * n, schedule_policy(stations, draws,
                                                         ShareRule(named[name])))
            bar.update(n)
            k = int(np.argmax(eps.score))
            found.append({"outcome": str(eps.outcome[k]),
                          "exit_speed": float(eps.exit_speed[k]),
                          "score": float(eps.score[k]), "seed": seed, "base": name})
    return max(found, key=lambda r: r["score"])


def shared_schedule(env_id: str, seeds: list[int], fit_seeds: list[int], bases: list[str],
                    named: dict[str, Controller], budget: int, knots: int, bar: tqdm,
                    sigma: float = 0.3) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The seed-blind oracle: one residual schedule per base rule (a plain one without
    bases) fitted to ``fit_seeds``, the best by its fit score kept, played on ``seeds``.
    Returns its per-seed results and what it was fitted as."""
    fits = []
    for name in bases or [None]:
        base = None if name is None else ShareRule(named[name])
        fit = optimise_shared_schedule(env_id, fit_seeds, budget=budget, knots=knots,
                                       base=base, sigma=sigma)
        bar.update(fit.evaluations * len(fit_seeds))
        fits.append((name, base, fit))
    name, base, fit = max(fits, key=lambda f: f[2].score)  # the first of equals
    with LaneRunner(env_id) as runner:
        lengths = np.array([runner.exit_distance(seed) for seed in seeds])
        eps = runner.run(seeds, fit.policy(lengths, base))
    bar.update(len(seeds))
    played = [{"outcome": str(o), "exit_speed": float(v), "score": float(sc), "seed": seed,
               "base": name}
              for o, v, sc, seed in zip(eps.outcome, eps.exit_speed, eps.score, seeds,
                                        strict=True)]
    return played, {"budget": budget, "sigma": sigma, "fit_seeds": list(fit_seeds),
                    "base": name, "fit_score": fit.score,
                    "knots": [float(k) for k in fit.knots]}


def named_controllers(env_id: str, best_constant: float,
                      throttle_on: dict[str, float]) -> dict[str, Controller]:
    """The policies every evaluation seed plays, by name, tuned as :func:`tuned` says."""
    return {"open": make_controller("open"), "locked": make_controller("locked"),
            "best constant": make_controller("passive", share=best_constant),
            "phase rule": make_controller("phase_rule", throttle_on=throttle_on["phase rule"]),
            "slip feedback": make_controller("slip_feedback",
                                             throttle_on=throttle_on["slip feedback"]),
            "state machine": _state_machine(env_id)}


def seeds_task(env_id: str, seeds: list[int], best_constant: float,
               throttle_on: dict[str, float], bases: list[str], search: dict[str, Any],
               random: int = 0, amplitude: float = 0.1,
               progress: Any = None) -> dict[str, Any]:
    """The evaluation seeds ``seeds`` of ``env_id`` (all of them, or a chunk): the final
    infos of every named policy and grid constant (``"infos"``, one list per policy,
    :func:`named_controllers` then :data:`CONSTANT_GRID`), the oracle on each seed
    (``"oracle"``, :func:`best_schedule` with ``search``'s settings) and, with ``random``,
    the best random residual on each (``"random"``)."""
    named = named_controllers(env_id, best_constant, throttle_on)
    grid = [make_controller("passive", share=c) for c in CONSTANT_GRID]
    infos = run_episodes(list(named.values()) + grid, env_id, seeds, progress=progress)
    oracle = [best_schedule(env_id, seed, bases, named, progress, **search) for seed in seeds]
    rand = ([best_random(env_id, seed, bases, named, random, amplitude, search["knots"],
                         progress) for seed in seeds] if random > 0 else None)
    return {"infos": infos, "oracle": oracle, "random": rand}


def shared_task(env_id: str, seeds: list[int], fit_seeds: list[int], bases: list[str],
                best_constant: float, throttle_on: dict[str, float], budget: int, knots: int,
                sigma: float, progress: Any = None) -> tuple[list[dict[str, Any]],
                                                             dict[str, Any]]:
    """:func:`shared_schedule` of ``env_id`` (one task per id: a search over all of its
    fit seeds)."""
    named = named_controllers(env_id, best_constant, throttle_on)
    return shared_schedule(env_id, seeds, fit_seeds, bases, named, budget, knots, progress,
                           sigma)


def headroom_of(env_id: str, seeds: list[int], tune_seeds: list[int], budget: int,
                knots: int, restarts: int, popsize: int, oracle_base: str,
                bar: tqdm, random: int = 0, amplitude: float = 0.1, shared: int = 0,
                shared_seeds: int = 30, shared_sigma: float = 0.3) -> dict[str, Any]:
    """Every policy on ``seeds`` of ``env_id`` and the headroom (see the module docstring)."""
    return run_headroom(LocalExecutor(), [env_id], seeds, tune_seeds, budget, knots,
                        restarts, popsize, oracle_base, bar, random, amplitude, shared,
                        shared_seeds, shared_sigma)[env_id]


def run_headroom(executor: Any, env_ids: Sequence[str], seeds: list[int],
                 tune_seeds: list[int], budget: int, knots: int, restarts: int, popsize: int,
                 oracle_base: str, bar: Any, random: int = 0, amplitude: float = 0.1,
                 shared: int = 0, shared_seeds: int = 30, shared_sigma: float = 0.3,
                 chunk: int | None = None) -> dict[str, dict[str, Any]]:
    """:func:`headroom_of` of every id in ``env_ids``, its work run by ``executor``
    (:mod:`agents.bench.executors`): the tuning of every id, by chunks of tuning seeds,
    and, as soon as an id's tuning is done (its follow-up tasks), its evaluation seeds by
    (id, seed chunk), each chunk every policy and the oracle (and ``--random``) on its
    seeds, and the shared schedule in one task; an id's evaluation does not wait for the
    other ids' tuning. ``chunk``: seeds per task (None: the executor's, else all of an
    id's in one; the local executor runs one). The result is the same with every executor and
    chunk: each seed's episodes and search are the same, and the per-seed values are put
    back in seed order before any mean is taken."""
    from agents.bench.executors import Task, chunks, seed_text

    size = None if executor.name == "local" else (chunk or executor.chunk or DEFAULT_CHUNK)
    tune_size = None if size is None else max(size, TUNE_CHUNK)
    search = {"budget": budget, "knots": knots, "restarts": restarts, "popsize": popsize}
    tune_parts = {i: list(chunks(tune_seeds, tune_size)) for i in range(len(env_ids))}
    tuning: dict[int, dict[int, Any]] = {i: {} for i in tune_parts}
    setup: dict[str, tuple[float, dict[str, float], list[str], dict[str, float]]] = {}

    def evaluation(out: Any) -> list[Task]:
        """The evaluation tasks of an id, once the last of its tuning tasks is done."""
        kind, i, k = out.task.key
        if kind != "tune":
            return []
        tuning[i][k] = out.value
        if len(tuning[i]) < len(tune_parts[i]):
            return []
        env_id = env_ids[i]
        parts = [tuning[i][j] for j in sorted(tuning[i])]
        per_seed = [sum((p["scores"][g] for p in parts), [])
                    for g in range(len(parts[0]["scores"]))]
        best_constant, throttle_on, tuned_score = tuned(per_seed)
        sm = (sum((p["state machine"] for p in parts), []) if oracle_base == "best"
              else None)
        bases, base_scores = pick_bases(oracle_base, tuned_score, sm)
        setup[env_id] = (best_constant, throttle_on, bases, base_scores)
        tasks = [Task(("eval", i, k), seeds_task, (env_id, part, best_constant, throttle_on,
                                                    bases, search, random, amplitude),
                      f"{env_id} {seed_text(part)}", env_id, tuple(part))
                 for k, part in enumerate(chunks(seeds, size))]
        if shared > 0:
            tasks.append(Task(("eval", i, -1), shared_task, (
                env_id, seeds, tune_seeds[:shared_seeds], bases, best_constant,
                throttle_on, shared, knots, shared_sigma),
                f"{env_id} shared schedule", env_id, tuple(tune_seeds[:shared_seeds])))
        return tasks

    with executor:
        tasks = [Task(("tune", i, k), tune_task, (env_id, part, oracle_base == "best"),
                      f"{env_id} tuning {seed_text(part)}", env_id, tuple(part))
                 for i, env_id in enumerate(env_ids) for k, part in enumerate(tune_parts[i])]
        values = task_values(executor.run(tasks, bar, then=evaluation), "headroom")
    evaluated = {key[1:]: v for key, v in values.items() if key[0] == "eval"}
    out = {}
    for i, env_id in enumerate(env_ids):
        best_constant, throttle_on, bases, base_scores = setup[env_id]
        parts = [v for key, v in sorted(evaluated.items()) if key[0] == i and key[1] >= 0]
        out[env_id] = _headroom_result(
            parts, evaluated.get((i, -1)), seeds, tune_seeds, budget, knots, restarts,
            popsize, oracle_base, random, amplitude, shared, best_constant, throttle_on,
            bases, base_scores)
    return out


def _headroom_result(parts: list[dict[str, Any]], shared_part: Any, seeds: list[int],
                     tune_seeds: list[int], budget: int, knots: int, restarts: int,
                     popsize: int, oracle_base: str, random: int, amplitude: float,
                     shared: int, best_constant: float, throttle_on: dict[str, float],
                     bases: list[str], base_scores: dict[str, float]) -> dict[str, Any]:
    """One id's entry of the JSON line from its chunks' :func:`seeds_task` values (in seed
    order) and its :func:`shared_task` value."""
    infos = [sum((p["infos"][g] for p in parts), []) for g in range(len(parts[0]["infos"]))]
    n_named = len(infos) - len(CONSTANT_GRID)
    names = ["open", "locked", "best constant", "phase rule", "slip feedback", "state machine"]
    assert n_named == len(names)
    results = dict(zip(names, infos[:n_named], strict=True))
    # clairvoyant constant: per seed, the grid constant that scores best on it
    grid_scores = np.stack([scores(g) for g in infos[n_named:]])
    pick = np.argmax(grid_scores, axis=0)
    results["clairvoyant constant"] = [infos[n_named + int(j)][k]
                                       for k, j in enumerate(pick)]
    oracle = sum((p["oracle"] for p in parts), [])
    results["oracle"] = oracle
    if random > 0:
        results["best random"] = sum((p["random"] for p in parts), [])
    fitted: dict[str, Any] = {}
    if shared > 0:
        results["shared schedule"], fitted = shared_part

    policies = {name: summary(res) for name, res in results.items()}
    best_rule = max(SIMPLE_RULES, key=lambda name: policies[name]["mean_score"])
    headroom, headroom_finished = compare(oracle, results[best_rule])
    feedback, feedback_finished = compare(results["slip feedback"], results["phase rule"])
    references: dict[str, Any] = {}  # --random and --shared
    if random > 0:
        room, _ = compare(results["best random"], results[best_rule])
        references = {"random": {"n": random, "amplitude": amplitude},
                     "random_headroom": room,
                     "random_share_of_headroom": (room["mps"] / headroom["mps"]
                                                  if headroom["mps"] > 0 else math.nan)}
    if shared > 0:
        room, _ = compare(results["shared schedule"], results[best_rule])
        base_name = fitted["base"]
        over_base = (compare(results["shared schedule"], results[base_name])[0]
                     if base_name is not None else None)
        references.update({"shared": fitted, "shared_headroom": room,
                          "shared_share_of_headroom": (room["mps"] / headroom["mps"]
                                                       if headroom["mps"] > 0 else math.nan),
                          "shared_over_base": over_base})
    return {**references, "seeds": seeds, "tune_seeds": tune_seeds, "budget": budget,
            "knots": knots, "restarts": restarts, "popsize": popsize, "oracle_base": oracle_base,
            "oracle_base_rule": " + ".join(bases) or None, "oracle_base_scores": base_scores,
            "best_constant": best_constant, "throttle_on": throttle_on, "policies": policies,
            "score_mean": {name: p["mean_score"] for name, p in policies.items()},
            "best_simple_rule": best_rule,
            "best_simple_rule_mean_score": policies[best_rule]["mean_score"],
            "oracle_mean_score": policies["oracle"]["mean_score"],
            # per evaluation seed, in ``seeds`` order: what a paired interval of a share of
            # the headroom needs (lsdiff-bench --oracle)
            "oracle_scores": [float(v) for v in scores(oracle)],
            "best_simple_rule_scores": [float(v) for v in scores(results[best_rule])],
            "headroom": headroom, "headroom_finished": headroom_finished,
            "feedback_over_phase": feedback, "feedback_over_phase_finished": feedback_finished}


def compare(a: Sequence[dict[str, Any]],
            b: Sequence[dict[str, Any]]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``a`` minus ``b`` on the same seeds: the score over all of them (in % of ``b``'s
    mean), and the exit speed over the seeds both finish (in % of ``b``'s there)."""
    diff = scores(a) - scores(b)
    both = np.array([x["outcome"] == "exit" and y["outcome"] == "exit"
                     for x, y in zip(a, b, strict=True)])
    speed_diff = np.array([x["exit_speed"] - y["exit_speed"]
                           for x, y in zip(a, b, strict=True)])[both]
    b_speed = (float(np.mean([y["exit_speed"] for y, ok in zip(b, both, strict=True) if ok]))
               if both.any() else math.nan)
    return paired(diff, float(scores(b).mean())), paired(speed_diff, b_speed)


def suite_mean(out: dict[str, dict[str, Any]], key: str) -> dict[str, Any]:
    """Mean over env ids of the per-id headroom ``key`` in %, with a 95 % normal interval
    from the per-id standard errors (the ids' seeds are independent: the variance of the
    mean is the sum of the per-id variances over the number of ids squared)."""
    pct, se = [], []
    for res in out.values():
        h = res[key]
        if h["n"] < 2:
            return {"ids": len(out), "pct": math.nan, "ci95_pct": [math.nan, math.nan]}
        pct.append(h["pct"])
        se.append((h["ci95_pct"][1] - h["ci95_pct"][0]) / 2.0 / stats.t.ppf(0.975, h["n"] - 1))
    mean = float(np.mean(pct))
    half = 1.96 * math.sqrt(float(np.sum(np.square(se)))) / len(pct)
    return {"ids": len(pct), "pct": mean, "ci95_pct": [mean - half, mean + half]}


def finite_or_none(x: Any) -> Any:
    """``x`` with every NaN or infinity replaced by None (JSON has no NaN)."""
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite_or_none(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def fmt(x: float | None, spec: str = ".2f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def print_table(env_id: str, res: dict[str, Any]) -> None:
    seeds = res["seeds"]
    base = res["oracle_base_rule"] or "none"
    print(f"\n### Headroom on {env_id}: {len(seeds)} seeds ({seeds[0]}..{seeds[-1]}), oracle "
          f"budget {res['budget']} episodes a seed, {res['knots']} knots, base {base}"
          f"{' (best on the tuning seeds)' if res['oracle_base'] == 'best' else ''}\n")
    print("| policy | mean score (m/s) | exit speed, finished (m/s) | finished | failures |")
    print("|---|---|---|---|---|")
    for name, p in res["policies"].items():
        label = name
        if name == "best constant":
            label += f" (p = {res['best_constant']:g} p_max)"
        elif name in res["throttle_on"]:
            label += f" (throttle_on {res['throttle_on'][name]:g})"
        if name == res["best_simple_rule"]:
            label = f"**{label}**"
        fails = ", ".join(f"{k} {v}" for k, v in sorted(p["outcomes"].items()) if k != "exit")
        print(f"| {label} | {fmt(p['mean_score'], '.3f')} | {fmt(p['exit_speed_finished'], '.3f')}"
              f" | {p['finished']} | {p['failures']}{f' ({fails})' if fails else ''} |")
    rows = [(key, f"headroom, oracle minus {res['best_simple_rule']}", what)
            for key, what in (("headroom", "score, all seeds"),
                              ("headroom_finished", "exit speed, seeds both finish"))]
    if "random_headroom" in res:
        rows.append(("random_headroom", f"best of {res['random']['n']} random residuals "
                     f"(+-{res['random']['amplitude']:g}) minus {res['best_simple_rule']}",
                     f"score, all seeds; {fmt(100 * res['random_share_of_headroom'], '.0f')} "
                     f"% of the oracle's headroom"))
    if "shared_headroom" in res:
        rows.append(("shared_headroom", f"one shared schedule (fitted on "
                     f"{len(res['shared']['fit_seeds'])} tuning seeds) minus "
                     f"{res['best_simple_rule']}",
                     f"score, all seeds; {fmt(100 * res['shared_share_of_headroom'], '.0f')} "
                     f"% of the oracle's headroom"))
        if res["shared_over_base"] is not None:
            rows.append(("shared_over_base", f"the shared schedule minus its base "
                         f"({res['shared']['base']})", "score, all seeds"))
    rows += [(key, "slip feedback minus phase rule", what)
             for key, what in (("feedback_over_phase", "score, all seeds"),
                               ("feedback_over_phase_finished",
                                "exit speed, seeds both finish"))]
    for key, title, what in rows:
        h = res[key]
        print(f"\n{title} ({what}, n = {h['n']}): "
              f"{fmt(h['mps'], '+.3f')} m/s (95 % CI {fmt(h['ci95_mps'][0], '+.3f')} .. "
              f"{fmt(h['ci95_mps'][1], '+.3f')}), {fmt(h['pct'], '+.2f')} % "
              f"({fmt(h['ci95_pct'][0], '+.2f')} .. {fmt(h['ci95_pct'][1], '+.2f')} %)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="LSDiffCorner-v0",
                    help="env id(s), comma-separated, or 'suite' for every registered id")
    ap.add_argument("--seeds", default="0:60", metavar="A:B",
                    help=f"evaluation seeds EVAL_SEED_BASE + k, A <= k < B "
                         f"(EVAL_SEED_BASE = {EVAL_SEED_BASE}; default 0:60)")
    ap.add_argument("--tune-seeds", default="0:60", metavar="C:D",
                    help="tuning seeds C <= seed < D of agents.bench.suite.TUNE_SEEDS (best "
                         "constant, throttle thresholds; default 0:60)")
    ap.add_argument("--budget", type=int, default=600,
                    help="oracle episodes per evaluation seed (default 600)")
    ap.add_argument("--knots", type=int, default=16, help="oracle schedule knots (default 16)")
    ap.add_argument("--restarts", type=int, default=3, help="oracle CMA-ES runs (default 3)")
    ap.add_argument("--popsize", type=int, default=None,
                    help="oracle CMA-ES population, lanes per batch (default: "
                         "agents.bench.oracle.default_popsize)")
    ap.add_argument("--oracle-base", choices=("best", "all", *BASES, "none"), default="best",
                    help="the oracle's schedule: a residual on the closed-loop rule that "
                         "scores best on the tuning seeds (default: of the tuned phase "
                         "rule, slip feedback and the state machine), one search on each "
                         "of the three with the best kept per seed (all: three times the "
                         "budget), a residual on one of them, or a plain schedule")
    ap.add_argument("--random", type=int, default=0, metavar="N",
                    help="also play N residual schedules drawn within +-A of the oracle's "
                         "base rule on each seed and keep the best ('best random': how much "
                         "of the headroom is selection alone; default 0, off)")
    ap.add_argument("--random-amplitude", type=float, default=0.1, metavar="A",
                    help="half-width of the --random draws, in p / p_max (default 0.1)")
    ap.add_argument("--shared", type=int, default=0, metavar="BUDGET",
                    help="also fit ONE residual schedule on the oracle's base for all seeds "
                         "of an id (BUDGET candidates, each on --shared-seeds tuning "
                         "seeds) and play it on the evaluation seeds ('shared schedule': "
                         "a seed-blind oracle; default 0, off)")
    ap.add_argument("--shared-seeds", type=int, default=30, metavar="N",
                    help="tuning seeds (the first N of --tune-seeds) each --shared "
                         "candidate is scored on (default 30)")
    ap.add_argument("--shared-sigma", type=float, default=0.3, metavar="S",
                    help="CMA-ES's initial step of the --shared search, a share of the box's "
                         "width (default 0.3, the oracle's)")
    ap.add_argument("--json", type=Path, default=None, metavar="FILE",
                    help="also write the JSON line to FILE")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_executor_flags(ap, f"default {DEFAULT_CHUNK}: each evaluation seed costs --budget "
                           f"episodes")
    args = ap.parse_args(argv)
    env_ids = list(SUITE_IDS) if args.env == "suite" else args.env.split(",")
    bad = [e for e in env_ids if e not in SUITE_IDS]
    if bad:
        ap.error(f"--env {args.env!r}: unknown id(s) {', '.join(bad)}; choose from "
                 f"{', '.join(SUITE_IDS)} or 'suite'")
    try:
        a, b = parse_range(args.seeds, "--seeds")
        c, d = parse_range(args.tune_seeds, "--tune-seeds")
    except ValueError as err:
        ap.error(str(err))
    if d - 1 not in TUNE_SEEDS:
        ap.error(f"--tune-seeds {args.tune_seeds!r}: must lie in TUNE_SEEDS = {TUNE_SEEDS}")
    if args.knots < 2 or args.restarts < 1 or (args.popsize is not None and args.popsize < 2):
        ap.error(f"--knots {args.knots} --restarts {args.restarts} --popsize {args.popsize}: "
                 f"expected knots >= 2, restarts >= 1 and popsize >= 2")
    if args.random < 0 or not 0.0 < args.random_amplitude <= 1.0:
        ap.error(f"--random {args.random} --random-amplitude {args.random_amplitude}: "
                 f"expected N >= 0 and 0 < A <= 1")
    min_shared = len(CONSTANT_GRID) + SHARED_POPSIZE
    if args.shared and not (min_shared <= args.shared and 1 <= args.shared_seeds <= d - c):
        ap.error(f"--shared {args.shared} --shared-seeds {args.shared_seeds}: expected a "
                 f"budget of at least {min_shared} candidates (the constants and one "
                 f"population of {SHARED_POPSIZE}) and 1 <= N <= the {d - c} tuning seeds")
    if not 0.0 < args.shared_sigma <= 1.0:
        ap.error(f"--shared-sigma {args.shared_sigma}: expected 0 < S <= 1")
    if args.random and args.oracle_base == "none":
        ap.error("--random draws residuals on the oracle's base rule: it needs an "
                 "--oracle-base other than none")
    executor = executor_from_flags(ap, args)
    try:
        executor.check()  # Ray installed, its address answering: before any work
    except (ExecutorError, ImportError) as err:
        ap.error(f"--executor {args.executor}: {err}")
    popsize = default_popsize(args.knots) if args.popsize is None else args.popsize
    min_budget = len(CONSTANT_GRID) + popsize
    if args.budget < min_budget:
        ap.error(f"--budget {args.budget}: the oracle needs at least {min_budget} episodes a "
                 f"seed ({len(CONSTANT_GRID)} constants and one CMA population)")
    seeds, tune_seeds = eval_seeds(a, b - a), list(range(c, d))
    n_tune = (len(CONSTANT_GRID) + 2 * len(THROTTLE_GRID)
              + (args.oracle_base == "best")) * len(tune_seeds)
    n_eval = (5 + len(CONSTANT_GRID)) * len(seeds)
    searches = len(BASES) if args.oracle_base == "all" else 1
    n_shared = (searches * args.shared * min(args.shared_seeds, d - c) + len(seeds)
                if args.shared else 0)
    bar = tqdm(total=len(env_ids) * (n_tune + n_eval + n_shared
                                     + searches * (args.budget + args.random) * len(seeds)),
               unit="ep", file=sys.stderr, disable=args.no_progress)
    try:
        out = run_headroom(executor, env_ids, seeds, tune_seeds, args.budget, args.knots,
                           args.restarts, popsize, args.oracle_base, bar, args.random,
                           args.random_amplitude, args.shared, args.shared_seeds,
                           args.shared_sigma)
    except ExecutorError as err:
        print(f"headroom.py: error: {err}", file=sys.stderr)
        return 1
    finally:
        bar.close()
    for env_id, res in out.items():
        print_table(env_id, res)
    summary_of_suite = {key: suite_mean(out, key) for key in ("headroom", "headroom_finished")}
    if len(out) > 1:
        for key, what in (("headroom", "score, all seeds"),
                          ("headroom_finished", "exit speed, seeds both finish")):
            m = summary_of_suite[key]
            print(f"\nmean headroom over the {m['ids']} ids ({what}): {fmt(m['pct'], '+.2f')} % "
                  f"(95 % CI {fmt(m['ci95_pct'][0], '+.2f')} .. {fmt(m['ci95_pct'][1], '+.2f')} %)")
    # where the work ran is not part of the result: the line is the local run's
    command = shlex.join(["python", "benchmarks/headroom.py", *strip_executor_flags(
        sys.argv[1:] if argv is None else argv)])
    line = json.dumps(finite_or_none({"benchmark": "headroom", "command": command,
                                      "envs": out, "suite_mean": summary_of_suite}),
                      allow_nan=False)
    print(line)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(line + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
