"""The oracle: the best open-loop clutch schedule for one scenario, an upper bound per seed.

A controller sees only the observation; the oracle knows the scenario (env id, seed,
options) in advance and searches the clutch command as a function of where the car is,

    p(s) / p_max = interp(s, stations, knots),

with ``s`` the distance travelled along the road (metres, read from the observation's
``distance_to_exit`` entry: ``s = d0 - distance_to_exit``, ``d0`` its value at the start)
and ``knots`` the schedule's values at ``stations`` (linear interpolation, constant beyond
the end knots).  The objective is the benchmark score :func:`lsdiff_env.episode_score`
(exit speed if the car reaches the exit line, 0 otherwise).  Every failure scores the
same 0, which leaves the search nothing to climb on a seed where every schedule it has
tried fails: the search therefore ranks schedules by :func:`search_fitness`, the score for
a finish and, below every finish, the share of the road covered for a failure (a spin
at the second corner beats one at the first), so that CMA-ES climbs towards a schedule
that gets the car through.  The result still reports the benchmark score.

The search (:func:`optimise_schedule`):

1. a grid of constant schedules (:data:`CONSTANT_GRID`): the result is never worse than
   the best constant on that seed;
2. CMA-ES (the ``cma`` package) in the box of the knots, ``restarts`` independent runs:
   the first from the best constant of the grid, the others from uniform random means,
   each with an equal share of the remaining episode budget (a run that stops early
   leaves its share to the next).

Every CMA population is one batch of lanes of ONE native vector env
(``gym.make_vec(env_id, num_envs=popsize, vectorization_mode="vector_entry_point")``), all
lanes reset with the same seed (identical scenarios), each stepped until its first episode
ends: the physics runs in the compiled kernel; Python only interpolates the schedules
once per control step.

With ``base`` (a callable: observation batch -> share in [0, 1], for example a rule-based
controller) the schedule is a residual: ``p / p_max = clip(base(obs) + interp(...), 0,
1)``, knots in [-1, 1]; the constant grid is then one of constant residuals, which
includes 0 (the base rule itself), -1 (open) and +1 (locked).  A stateful base (a rule
with hysteresis or timers) has a ``start(n)`` method, called at the start of every batch
of ``n`` episodes, so that its state starts afresh with them.

:func:`run_episodes` (and :class:`LaneRunner`) run any policy on a list of seeds, one lane
per seed, and score the episodes the same way; ``benchmarks/headroom.py`` uses them.

:func:`optimise_shared_schedule` is the seed-blind counterpart: ONE schedule for every
seed of a scenario (knots at fractions of each seed's road), fitted by the same search to
the mean over many seeds. It knows the scenario's family, not the episode, so what it
gains over its base is what a per-scenario map could add without replaying the seed.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from lsdiff_env.envs.kernel import DIST_SCALE, OBS_BOUND, OBS_NAMES
from lsdiff_env.score import episode_score
from lsdiff_env.validation import check_int

log = logging.getLogger(__name__)

#: a policy for :class:`LaneRunner`: (observation batch (n, n_obs), distance travelled (n,)
#: in m) -> clutch share p / p_max in [0, 1], shape (n,)
SharePolicy = Callable[[np.ndarray, np.ndarray], np.ndarray]
#: the closed-loop rule under a residual schedule: observation batch -> share (n,); a
#: stateful one also has ``start(n)`` (see the module docstring)
BaseRule = Callable[[np.ndarray], np.ndarray]

#: constant schedules evaluated before the search (share, or residual share with ``base``)
CONSTANT_GRID: tuple[float, ...] = tuple(np.round(np.linspace(0.0, 1.0, 11), 10))
#: CMA population of the seed-blind oracle (each candidate is one lane per seed)
SHARED_POPSIZE = 16
I_DIST = OBS_NAMES.index("distance_to_exit")


@dataclass(frozen=True)
class Episodes:
    """Scored episodes, one per lane: ``score`` and ``exit_speed`` (m/s), ``outcome``, and
    ``travelled`` (m): the distance travelled at the last control step of the episode."""

    score: np.ndarray
    exit_speed: np.ndarray
    outcome: np.ndarray
    travelled: np.ndarray

    @property
    def finished(self) -> np.ndarray:
        """Bool per episode: the car reached the exit line."""
        return self.outcome == "exit"


@dataclass(frozen=True)
class OracleResult:
    """The best schedule :func:`optimise_schedule` found for one scenario.

    Attributes
    ----------
    env_id, seed : the scenario.
    stations : (k,) distance travelled (m) at the knots.
    knots : (k,) schedule values at the stations: share p / p_max in [0, 1], or the
        residual share in [-1, 1] on top of ``base`` when ``residual``.
    residual : whether the schedule is a residual on a closed-loop rule.
    score : its benchmark score (m/s; 0 if the episode failed).
    exit_speed : its exit speed (m/s; for a failure the speed when it ended).
    outcome : its outcome ("exit", "spin", "off_track", ...).
    evaluations : episodes used (constant grid included), never above the budget.
    best_constant, best_constant_score : the best constant of the grid and its score.
    history : (episodes used, best score so far) after the grid and after every generation.
    """

    env_id: str
    seed: int
    stations: np.ndarray
    knots: np.ndarray
    residual: bool
    score: float
    exit_speed: float
    outcome: str
    evaluations: int
    best_constant: float
    best_constant_score: float
    history: list[tuple[int, float]] = field(default_factory=list)


class LaneRunner:
    """Runs policies on lanes of the native vector env of one env id and options.

    One vector env per lane count is built on first use and reused (``close()`` frees
    them).  :meth:`run` resets lane i with ``seeds[i]`` and steps every lane until its
    first episode ends.
    """

    def __init__(self, env_id: str, options: Mapping[str, Any] | None = None) -> None:
        if not isinstance(env_id, str):
            raise ValueError(f"env_id = {env_id!r}: expected a registered id such as "
                             f"'LSDiffCorner-v0'")
        gym.spec(env_id)  # raises gymnasium's clear error for an unknown id
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options = {options!r}: expected a dict of scenario options "
                             f"(keyword arguments of gym.make) or None")
        self.env_id = env_id
        self.options = dict(options or {})
        self._venvs: dict[int, Any] = {}

    def _venv(self, n: int) -> Any:
        if n not in self._venvs:
            self._venvs[n] = gym.make_vec(self.env_id, num_envs=n,
                                          vectorization_mode="vector_entry_point",
                                          **self.options)
        return self._venvs[n]

    def _start_distance(self, obs: np.ndarray) -> np.ndarray:
        if (obs[:, I_DIST] >= OBS_BOUND).any():
            raise ValueError(f"{self.env_id}: the exit line is {OBS_BOUND * DIST_SCALE:.0f} m "
                             f"or more away at the start, beyond the observation's range: "
                             f"the distance travelled cannot be read from it")
        return obs[:, I_DIST].astype(np.float64) * DIST_SCALE

    def exit_distance(self, seed: int) -> float:
        """Distance (m) from the start to the exit line of the scenario of ``seed``."""
        obs, _ = self._venv(1).reset(seed=[int(seed)])
        return float(self._start_distance(obs)[0])

    def run(self, seeds: Sequence[int], policy: SharePolicy) -> Episodes:
        """One episode per seed under ``policy``; returns the scored episodes.

        ``policy(obs, travelled)`` gets the float32 observation batch and the distance
        travelled (m) of every lane and returns the share p / p_max (clipped to [0, 1]);
        a policy with a ``start(n)`` method has it called once the lanes are reset.
        """
        seeds = [int(s) for s in seeds]
        n = len(seeds)
        if n == 0:
            raise ValueError("seeds is empty: pass at least one seed")
        venv = self._venv(n)
        obs, _ = venv.reset(seed=seeds)
        start = getattr(policy, "start", None)
        if callable(start):  # a stateful policy: its episodes begin now
            start(n)
        d0 = self._start_distance(obs)
        done = np.zeros(n, dtype=bool)
        score = np.zeros(n)
        exit_speed = np.zeros(n)
        outcome = np.full(n, "", dtype=object)
        last_travelled = np.zeros(n)
        while not done.all():
            travelled = d0 - obs[:, I_DIST].astype(np.float64) * DIST_SCALE
            last_travelled = np.where(done, last_travelled, travelled)
            share = np.clip(np.asarray(policy(obs, travelled), dtype=np.float64).reshape(n),
                            0.0, 1.0)
            if not np.isfinite(share).all():
                raise ValueError(f"the policy returned a non-finite share in lanes "
                                 f"{np.flatnonzero(~np.isfinite(share)).tolist()}")
            obs, _, term, trunc, info = venv.step((2.0 * share - 1.0).astype(np.float32)
                                                  .reshape(n, 1))
            ended = (term | trunc) & ~done
            for i in np.flatnonzero(ended):
                final = {"outcome": info["outcome"][i], "exit_speed": info["exit_speed"][i]}
                score[i] = episode_score(final)
                exit_speed[i] = final["exit_speed"]
                outcome[i] = final["outcome"]
            done |= ended
        return Episodes(score=score, exit_speed=exit_speed, outcome=outcome.astype(str),
                        travelled=last_travelled)

    def close(self) -> None:
        """Close the vector envs."""
        for venv in self._venvs.values():
            venv.close()
        self._venvs.clear()

    def __enter__(self) -> LaneRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_episodes(env_id: str, seeds: Sequence[int], policy: SharePolicy,
                 options: Mapping[str, Any] | None = None) -> Episodes:
    """One episode per seed of ``env_id`` under ``policy`` (see :meth:`LaneRunner.run`)."""
    with LaneRunner(env_id, options) as runner:
        return runner.run(seeds, policy)


def search_fitness(eps: Episodes, exit_distance: float | np.ndarray) -> np.ndarray:
    """What the schedule search maximises, per episode: the benchmark score (m/s, > 0) for
    a finish; for a failure ``travelled / exit_distance - 1`` in [-1, 0), below every
    finish and higher the further the car got (see the module docstring).
    ``exit_distance`` (m) is one for every episode or one per episode."""
    covered = np.clip(eps.travelled / np.maximum(exit_distance, 1e-9), 0.0, 1.0)
    return np.where(eps.finished, eps.score, covered - 1.0)


def schedule_policy(stations: np.ndarray, knots: np.ndarray,
                    base: BaseRule | None = None) -> SharePolicy:
    """The policy of one schedule per lane: ``knots`` of shape (k,) (all lanes) or (n, k).

    Share ``interp(s, stations, knots)``, or ``base(obs) + interp(...)`` (unclipped here;
    :class:`LaneRunner` clips every share to [0, 1] before it reaches the clutch).
    """
    stations = np.asarray(stations, dtype=np.float64)
    if stations.ndim != 1 or stations.size < 2 or not (np.all(np.isfinite(stations))
                                                      and np.all(np.diff(stations) > 0)):
        raise ValueError(f"stations = {stations!r}: expected at least 2 finite distances "
                         f"(m), strictly increasing")
    knots = np.atleast_2d(np.asarray(knots, dtype=np.float64))
    if knots.shape[1] != stations.size:
        raise ValueError(f"knots have {knots.shape[1]} columns for {stations.size} stations")

    def policy(obs: np.ndarray, travelled: np.ndarray) -> np.ndarray:
        # piecewise-linear interpolation of every lane's own schedule at its own s
        s = np.clip(travelled, stations[0], stations[-1])
        j = np.clip(np.searchsorted(stations, s, side="right") - 1, 0, stations.size - 2)
        w = (s - stations[j]) / (stations[j + 1] - stations[j])
        rows = np.arange(s.size) % knots.shape[0]
        value = (1.0 - w) * knots[rows, j] + w * knots[rows, j + 1]
        if base is None:
            return value
        return np.asarray(base(obs), dtype=np.float64).reshape(s.size) + value

    start = getattr(base, "start", None)
    if callable(start):
        policy.start = start  # type: ignore[attr-defined]
    return policy


class _Search:
    """A constant grid, then CMA-ES with restarts, over knot vectors in [lo, hi]: the
    search both oracles share.

    ``fitness_of(x)`` scores a batch of candidates ``x`` (m, k) and returns their fitness
    (m,) (what is maximised: :func:`search_fitness`, or its mean over seeds) and a dict of
    per-candidate summaries (arrays (m,), ``score`` among them: the benchmark score), which
    ``best`` keeps for the best candidate with its ``x`` and ``fitness``. ``used`` counts
    candidates; ``history`` is (candidates used, best score so far).
    """

    def __init__(self, fitness_of: Callable[[np.ndarray],
                                            tuple[np.ndarray, dict[str, np.ndarray]]],
                 lo: float, hi: float, bar: Any = None) -> None:
        self.fitness_of, self.lo, self.hi, self.bar = fitness_of, lo, hi, bar
        self.used = 0
        self.best: dict[str, Any] = {"fitness": -math.inf, "score": 0.0, "x": None}
        self.history: list[tuple[int, float]] = []
        self.best_constant = math.nan
        self.best_constant_score = 0.0

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        x = np.clip(np.asarray(x, dtype=np.float64), self.lo, self.hi)
        fitness, summary = self.fitness_of(x)
        self.used += x.shape[0]
        k = int(np.argmax(fitness))
        if fitness[k] > self.best["fitness"]:  # strict: the earlier (the grid) wins a tie
            self.best = {"fitness": float(fitness[k]), "x": x[k].copy(),
                         **{key: value[k].item() for key, value in summary.items()}}
        self.history.append((self.used, self.best["score"]))
        if self.bar is not None:
            self.bar.update(x.shape[0])
        return fitness

    def run(self, knots: int, budget: int, popsize: int, restarts: int, rng_seed: int,
            label: str, sigma: float = 0.3) -> None:
        """The grid of :data:`CONSTANT_GRID` (scaled to [lo, hi]), then ``restarts``
        CMA-ES runs sharing what is left of ``budget`` candidates, each starting with a
        step of ``sigma`` times the box's width."""
        import cma  # the optimiser: an optional dependency (extra "oracle")

        lo, hi = self.lo, self.hi
        grid = np.asarray(CONSTANT_GRID) * (hi - lo) + lo
        grid_fitness = self.evaluate(np.repeat(grid[:, None], knots, axis=1))
        k_const = int(np.argmax(grid_fitness))
        # a finish's fitness is its score; a failure's is negative and scores 0
        self.best_constant = float(grid[k_const])
        self.best_constant_score = max(float(grid_fitness[k_const]), 0.0)
        log.info("%s: best constant %.2f scores %.3f m/s", label, self.best_constant,
                 self.best_constant_score)
        rng = np.random.default_rng(rng_seed)
        for r in range(restarts):
            share = (budget - self.used) // (restarts - r)
            if share < popsize:
                continue
            x0 = (np.full(knots, self.best_constant) if r == 0
                  else rng.uniform(lo, hi, knots))
            es = cma.CMAEvolutionStrategy(
                x0, sigma * (hi - lo),
                {"bounds": [lo, hi], "popsize": popsize, "verbose": -9,
                 "seed": int(rng.integers(1, 2**31 - 1))})
            stop_at = self.used + share
            while self.used + popsize <= stop_at and not es.stop():
                xs = es.ask()
                es.tell(xs, (-self.evaluate(np.array(xs))).tolist())
            log.info("%s: restart %d ends at %d candidates, best %.3f m/s (%s)", label, r,
                     self.used, self.best["score"], es.stop() or "budget")



def default_popsize(knots: int) -> int:
    """CMA population (lanes per batch) when none is given: at least 32, the batch size
    from which the env may step the lanes in parallel threads (it measures whether that
    pays, see :mod:`lsdiff_env.vehicle.threads`)."""
    return max(32, 4 + int(3 * math.log(knots)))


def _search_settings(knots: Any, restarts: Any, rng_seed: Any, popsize: Any, budget: Any,
                     base: BaseRule | None) -> tuple[int, int, int, int, int]:
    """The search's settings checked (ValueError naming a bad one): knots, restarts,
    rng_seed, popsize (None: :func:`default_popsize`) and a budget that holds the constant
    grid and one population."""
    knots = check_int("knots", knots, 2, "schedule knots from start to exit")
    restarts = check_int("restarts", restarts, 1, "independent CMA-ES runs")
    rng_seed = check_int("rng_seed", rng_seed, 0, "seed of the search")
    if popsize is None:
        popsize = default_popsize(knots)
    popsize = check_int("popsize", popsize, 2, "CMA-ES population, lanes per batch")
    n_grid = len(CONSTANT_GRID)
    budget = check_int("budget", budget, n_grid + popsize,
                       f"{n_grid} constants plus at least one population of {popsize}")
    if base is not None and not callable(base):
        raise ValueError(f"base = {base!r}: expected a callable (observation batch -> share "
                         f"in [0, 1]) or None")
    return knots, restarts, rng_seed, popsize, budget


@contextmanager
def _search_run(env_id: str, options: Mapping[str, Any] | None, budget: int, progress: bool,
                unit: str, desc: str) -> Iterator[tuple[LaneRunner, Any]]:
    """The lane runner of a search and its tqdm bar over ``budget`` (None without
    ``progress``), both closed on exit."""
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=budget, unit=unit, desc=desc, leave=False)
    runner = LaneRunner(env_id, options)
    try:
        yield runner, bar
    finally:
        runner.close()
        if bar is not None:
            bar.close()


def optimise_schedule(env_id: str, seed: int, options: Mapping[str, Any] | None = None,
                      budget: int = 2000, knots: int = 16, restarts: int = 3,
                      popsize: int | None = None, base: BaseRule | None = None,
                      rng_seed: int = 0, progress: bool = False) -> OracleResult:
    """Search the best clutch schedule p(s) for one scenario (CMA-ES with restarts).

    Parameters
    ----------
    env_id : registered id, e.g. ``"LSDiffCorner-v0"``.
    seed : the scenario's reset seed.
    options : scenario options (keyword arguments of ``gym.make``), or None.
    budget : episodes in all (the constant grid included); never exceeded.
    knots : schedule knots, evenly spaced from the start (s = 0) to the exit line.
    restarts : independent CMA-ES runs (the first from the best constant).
    popsize : CMA population = lanes of the vector env; None: :func:`default_popsize`.
    base : closed-loop rule (observation batch -> share in [0, 1]) under a residual
        schedule; None: a plain schedule.
    rng_seed : seed of the search (same seed, same result).
    progress : show a tqdm bar over the budget.

    Returns
    -------
    :class:`OracleResult` with the best schedule found and its score.
    """
    seed = check_int("seed", seed, 0, "the scenario's reset seed")
    knots, restarts, rng_seed, popsize, budget = _search_settings(
        knots, restarts, rng_seed, popsize, budget, base)
    lo, hi = (-1.0, 1.0) if base is not None else (0.0, 1.0)
    with _search_run(env_id, options, budget, progress, "ep",
                     f"oracle {env_id} seed {seed}") as (runner, bar):
        # the stations: evenly spaced distance travelled from the start to the exit line
        stations = np.linspace(0.0, runner.exit_distance(seed), knots)

        def fitness_of(x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
            eps = runner.run([seed] * x.shape[0], schedule_policy(stations, x, base))
            return search_fitness(eps, stations[-1]), {
                "score": eps.score, "exit_speed": eps.exit_speed, "outcome": eps.outcome}

        search = _Search(fitness_of, lo, hi, bar)
        search.run(knots, budget, popsize, restarts, rng_seed, f"{env_id} seed {seed}")
    best = search.best
    return OracleResult(env_id=env_id, seed=seed, stations=stations, knots=best["x"],
                        residual=base is not None, score=best["score"],
                        exit_speed=best["exit_speed"], outcome=best["outcome"],
                        evaluations=search.used, best_constant=search.best_constant,
                        best_constant_score=search.best_constant_score,
                        history=search.history)


@dataclass(frozen=True)
class SharedScheduleResult:
    """The schedule :func:`optimise_shared_schedule` found: one for every seed of a scenario.

    Attributes
    ----------
    env_id : the scenario.
    seeds : the seeds it was fitted on.
    fractions : (k,) share of each seed's road (start 0 to exit line 1) at the knots.
    knots : (k,) schedule values there (share, or residual share on ``base``).
    residual : whether the schedule is a residual on a closed-loop rule.
    score : its mean benchmark score over ``seeds`` (m/s; failures score 0).
    finished : the share of ``seeds`` it finishes.
    evaluations : candidate schedules tried, each on every seed (the grid included).
    best_constant, best_constant_score : the best constant of the grid and its mean score.
    history : (candidates used, best mean score so far).
    """

    env_id: str
    seeds: tuple[int, ...]
    fractions: np.ndarray
    knots: np.ndarray
    residual: bool
    score: float
    finished: float
    evaluations: int
    best_constant: float
    best_constant_score: float
    history: list[tuple[int, float]] = field(default_factory=list)

    def policy(self, exit_distances: np.ndarray, base: BaseRule | None = None) -> SharePolicy:
        """The schedule as a :class:`LaneRunner` policy for lanes whose roads are
        ``exit_distances`` (m) long: its knots at those fractions of each lane's road."""
        return shared_policy(self.fractions, exit_distances, self.knots, base)


def shared_policy(fractions: np.ndarray, exit_distances: np.ndarray, knots: np.ndarray,
                  base: BaseRule | None = None) -> SharePolicy:
    """:func:`schedule_policy` with its stations at ``fractions`` of each lane's own road
    (``exit_distances`` (n,), m): one schedule fits roads of different lengths."""
    inner = schedule_policy(fractions, knots, base)
    length = np.asarray(exit_distances, dtype=np.float64)

    def policy(obs: np.ndarray, travelled: np.ndarray) -> np.ndarray:
        return inner(obs, travelled / length)

    if hasattr(inner, "start"):
        policy.start = inner.start  # type: ignore[attr-defined]
    return policy


def optimise_shared_schedule(env_id: str, seeds: Sequence[int],
                             options: Mapping[str, Any] | None = None, budget: int = 200,
                             knots: int = 16, restarts: int = 1, popsize: int = SHARED_POPSIZE,
                             base: BaseRule | None = None, rng_seed: int = 0,
                             sigma: float = 0.3,
                             progress: bool = False) -> SharedScheduleResult:
    """The best single clutch schedule for every seed of a scenario: a seed-blind oracle.

    :func:`optimise_schedule` fits a schedule to one seed, so its score includes what
    replaying that very episode is worth. This fits one schedule p(s / s_exit) (knots at
    fractions of each seed's road, which differ in length) to the mean of
    :func:`search_fitness` over ``seeds``, with the same search (constant grid, then
    CMA-ES): it knows the scenario's family, not the episode. Fit it on tuning seeds and
    score it on others (:meth:`SharedScheduleResult.policy`).

    Parameters
    ----------
    env_id, options : the scenario.
    seeds : the seeds every candidate is scored on (its mean).
    budget : candidate schedules in all (the constant grid included), each one episode per
        seed: ``budget x len(seeds)`` episodes.
    knots, restarts, base, rng_seed, progress : as :func:`optimise_schedule`.
    popsize : CMA population (``popsize x len(seeds)`` lanes per batch).
    sigma : CMA-ES's initial step, a share of the box's width (0.3, as the oracle's; a
        small one searches near the best constant, which is the base rule itself for a
        residual when no constant beats it).
    """
    seeds = tuple(check_int("seed", s, 0, "a reset seed") for s in seeds)
    if not seeds:
        raise ValueError("seeds is empty: pass the seeds to fit the schedule on")
    popsize = check_int("popsize", popsize, 2, "CMA-ES population: candidates per batch, "
                        "each played on every seed")
    knots, restarts, rng_seed, popsize, budget = _search_settings(
        knots, restarts, rng_seed, popsize, budget, base)
    if not 0.0 < sigma <= 1.0:
        raise ValueError(f"sigma = {sigma!r}: expected CMA-ES's initial step as a share of "
                         f"the box's width, 0 < sigma <= 1")
    lo, hi = (-1.0, 1.0) if base is not None else (0.0, 1.0)
    fractions = np.linspace(0.0, 1.0, knots)
    with _search_run(env_id, options, budget, progress, "schedule",
                     f"shared schedule {env_id}") as (runner, bar):
        lengths = np.array([runner.exit_distance(s) for s in seeds])
        k = len(seeds)

        def fitness_of(x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
            m = x.shape[0]  # lane c k + j: candidate c on seeds[j]
            eps = runner.run(list(seeds) * m, shared_policy(
                fractions, np.tile(lengths, m), np.repeat(x, k, axis=0), base))

            def mean(a: np.ndarray) -> np.ndarray:
                return a.reshape(m, k).mean(axis=1)

            return mean(search_fitness(eps, np.tile(lengths, m))), {
                "score": mean(eps.score), "finished": mean(eps.finished.astype(float))}

        search = _Search(fitness_of, lo, hi, bar)
        search.run(knots, budget, popsize, restarts, rng_seed, f"{env_id} shared", sigma)
    best = search.best
    return SharedScheduleResult(env_id=env_id, seeds=seeds, fractions=fractions,
                                knots=best["x"], residual=base is not None,
                                score=best["score"], finished=best["finished"],
                                evaluations=search.used, best_constant=search.best_constant,
                                best_constant_score=search.best_constant_score,
                                history=search.history)


__all__ = ["CONSTANT_GRID", "SHARED_POPSIZE", "Episodes", "LaneRunner", "OracleResult",
           "SharedScheduleResult",
           "default_popsize", "optimise_schedule", "optimise_shared_schedule",
           "shared_policy",
           "run_episodes", "schedule_policy", "search_fitness"]
