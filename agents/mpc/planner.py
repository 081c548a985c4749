"""The sampling-based planner: candidate clutch plans rolled to the exit line on model lanes.

A plan is the clutch force share p / p_max in [0, 1] over ``horizon`` seconds in segments of
``segment`` seconds (piecewise constant), its last value held beyond. Every decision rolls
``candidates`` plans on forks of the real car (:meth:`CornerBatch.fork`) through the rest
of the episode, to the exit line or a failure, and scores each by the episode score: the
exit speed for a finish (m/s) and, below every finish, the share of the road covered minus
one for a failure (:func:`agents.bench.oracle.search_fitness`'s ranking), so that a
candidate that gets further ranks higher among failures.

The candidates of the first iteration: the last plan shifted by the time since it was made
(the warm start), the constant plans :data:`CONSTANT_SHARES`, and the rest the warm start
perturbed by Gaussian noise of ``noise`` (share) per segment. Each further iteration (the
cross-entropy method) samples around the mean and spread of the best eighth, keeping the
best plan so far. All real lanes that decide at the same step are planned in one batch:
lane ``j``'s candidates are the model lanes ``j * candidates ...``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from lsdiff_env.envs.batch import CornerBatch
from lsdiff_env.envs.config import CornerConfig
from lsdiff_env.envs.kernel import EPISODE, EXIT, RUNNING
from lsdiff_env.scenario.draw import Scenario
from lsdiff_env.scenario.driver import DRIVER, PHASES, SCENARIO
from lsdiff_env.validation import bounded, check_bounded_fields, check_field, is_integer

#: constant shares among the first iteration's candidates (0 open, 1 the largest force)
CONSTANT_SHARES: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)


@dataclass(frozen=True)
class MPCSettings:
    """Settings of the model-predictive controller (units in brackets).

    Attributes
    ----------
    candidates : plans rolled per decision and lane (>= len(CONSTANT_SHARES) + 2).
    iterations : sampling rounds per decision (1: random shooting; more: cross-entropy).
    horizon : time the plan spans, s (its last value holds to the exit line).
    segment : the plan's resolution, s (a multiple of the control period).
    replan_interval : time between decisions, s (a multiple of the control period).
    noise : standard deviation of the perturbations, clutch share (-).
    plan_from : the driver's phase (an index into ``PHASES``) from which the controller
        plans: 1 (default) from the end of braking, the corner's entry; 0 from the start.
    hold : the clutch share held before the first decision (-).
    seed : seed of the perturbations (each episode restarts the stream, so an episode's
        plans do not depend on the episodes before it).
    """

    candidates: int = 32
    iterations: int = 1
    horizon: float = bounded(0.0, 30.0, "s", "the time a plan spans", default=2.0, open_lo=True)
    segment: float = bounded(0.0, 5.0, "s", "a plan's resolution", default=0.2, open_lo=True)
    replan_interval: float = bounded(0.0, 5.0, "s", "the time between decisions", default=0.2,
                                     open_lo=True)
    noise: float = bounded(0.0, 1.0, "", "a share of p_max", default=0.3, open_lo=True)
    plan_from: int = 1
    hold: float = bounded(0.0, 1.0, "", "a share of p_max", default=0.0)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, minimum in (("candidates", len(CONSTANT_SHARES) + 2), ("iterations", 1)):
            check_field(self, name, is_integer(getattr(self, name))
                        and getattr(self, name) >= minimum, f"an integer >= {minimum}")
        check_bounded_fields(self)
        check_field(self, "plan_from", is_integer(self.plan_from)
                    and self.plan_from in range(len(PHASES)),
                    f"a phase index 0..{len(PHASES) - 1} ({', '.join(PHASES)})")
        check_field(self, "segment", self.segment <= self.horizon,
                    f"at most the horizon {self.horizon} s")

    def steps(self, name: str, control_dt: float) -> int:
        """The setting ``name`` (``segment`` or ``replan_interval``) in control steps of
        ``control_dt`` s (:func:`control_steps`)."""
        return control_steps(f"MPCSettings.{name}", getattr(self, name), control_dt)


def control_steps(label: str, value: float, control_dt: float) -> int:
    """The time ``value`` (s; named ``label`` in the error) in control steps of
    ``control_dt`` s; a ``ValueError`` unless a whole number of them, at least one."""
    k = round(value / control_dt) if np.isfinite(value) else 0
    if k < 1 or abs(k * control_dt - value) > 1e-9 * max(1.0, value):
        raise ValueError(f"{label} = {value} s is not a whole number of control periods "
                         f"({control_dt} s): use a positive multiple of the control period")
    return k


class Planner:
    """Plans for up to ``n`` real lanes at once on ``n * settings.candidates`` model lanes."""

    def __init__(self, settings: MPCSettings, n: int, config: CornerConfig) -> None:
        self.settings = settings
        self.k = settings.candidates
        self.model = CornerBatch(int(n) * self.k, config)
        self.segment_steps = settings.steps("segment", self.model.control_dt)
        self.n_seg = max(1, math.ceil(settings.horizon / settings.segment - 1e-9))

    def _rows(self, j: int) -> np.ndarray:
        return np.arange(j * self.k, (j + 1) * self.k)

    def prepare(self, j: int, real: CornerBatch, lane: int, sc: Scenario) -> None:
        """Lane ``j``'s model lanes simulate ``sc`` (a model of ``real``'s lane ``lane``):
        done at the episode's first decision and whenever the model changes."""
        rows = self._rows(j)
        self.model.fork(lane, int(rows[0]), source=real)
        self.model.load_scenario(int(rows[0]), sc)
        self.model.fork(int(rows[0]), rows[1:])

    def candidates(self, warm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The first iteration's plans ``(candidates, n_seg)`` around the warm start."""
        plans = np.empty((self.k, self.n_seg))
        plans[0] = warm
        n_const = len(CONSTANT_SHARES)
        plans[1:1 + n_const] = np.asarray(CONSTANT_SHARES)[:, None]
        rest = plans[1 + n_const:]
        rest[:] = warm + rng.normal(0.0, self.settings.noise, rest.shape)
        return np.clip(plans, 0.0, 1.0)

    def plan(self, real: CornerBatch, lanes: np.ndarray, js: np.ndarray, warm: np.ndarray,
             rngs: list[np.random.Generator]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Best plans ``(len(js), n_seg)``, their fitness and the stakes of each decision
        for the real lanes ``lanes`` (planner slots ``js``, already :meth:`prepare`-d), from
        the warm starts ``warm``. The stakes are the fitness of the best plan over the
        median of the first iteration's candidates (m/s of episode score, >= 0): how much
        the choice of the clutch plan matters in this state, 0 where every candidate ends
        the episode alike."""
        plans = np.stack([self.candidates(warm[i], rngs[i]) for i in range(len(js))])
        best = np.zeros((len(js), self.n_seg))
        best_fit = np.full(len(js), -np.inf)
        median = np.zeros(len(js))
        n_elite = max(2, self.k // 8)
        for it in range(self.settings.iterations):
            fit = self.rollout(real, lanes, js, plans)
            if it == 0:
                median = np.median(fit, axis=1)
            for i in range(len(js)):
                order = np.argsort(-fit[i], kind="stable")
                if fit[i, order[0]] > best_fit[i]:
                    best_fit[i], best[i] = fit[i, order[0]], plans[i, order[0]]
                if it + 1 < self.settings.iterations:
                    elite = plans[i, order[:n_elite]]
                    spread = np.maximum(elite.std(axis=0), 0.05)
                    plans[i] = np.clip(elite.mean(axis=0) + spread * rngs[i].standard_normal(
                        (self.k, self.n_seg)), 0.0, 1.0)
                    plans[i, 0] = best[i]
        return best, best_fit, best_fit - median

    def rollout(self, real: CornerBatch, lanes: np.ndarray, js: np.ndarray,
                plans: np.ndarray) -> np.ndarray:
        """Fitness ``(len(js), candidates)`` of each lane's plans, every candidate forked from
        its real lane's state now and stepped to the end of its episode."""
        m = self.model
        rows = np.concatenate([self._rows(j) for j in js])
        for lane, j in zip(lanes, js, strict=True):
            m.fork(int(lane), self._rows(j), source=real, scenario=False)
        shares = plans.reshape(-1, self.n_seg)
        exited, speed, covered = roll_to_end(
            m, rows, lambda step: shares[:, min(step // self.segment_steps, self.n_seg - 1)])
        fitness = np.where(exited, speed, covered - 1.0)
        return fitness.reshape(len(js), self.k)


def roll_to_end(model: CornerBatch, rows: np.ndarray, share_at: Callable[[int], np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step ``model``'s lanes ``rows`` (running episodes; every other lane is made inactive)
    with the clutch shares ``share_at(step)`` ``(len(rows),)`` (step 0 the first) until
    each episode ends; return per row whether it ended at the exit line, its exit speed
    (m/s) and the share of the road it covered (in [0, 1]), read at its end."""
    model.active[:] = 0
    model.active[rows] = 1
    live = np.ones(rows.size, dtype=bool)
    exited = np.zeros(rows.size, dtype=bool)
    speed = np.zeros(rows.size)
    covered = np.zeros(rows.size)
    step = 0
    while live.any():
        model.act[rows] = 2.0 * share_at(step) - 1.0
        model.step()
        step += 1
        ended = live & (model.outcome[rows] != RUNNING)
        if ended.any():
            done = rows[ended]
            exited[ended] = model.outcome[done] == EXIT
            speed[ended] = model.A[done, EPISODE.exit_speed]
            covered[ended] = np.clip(model.D[done, DRIVER.s]
                                     / np.maximum(model.Q[done, SCENARIO.s_exit], 1e-9), 0.0, 1.0)
            model.active[done] = 0
            live &= ~ended
    return exited, speed, covered
