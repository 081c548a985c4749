"""The reward ranks policies the way the benchmark score does (``docs/model.md``,
section 13.5).

Over fixed policies (open, preloads, locked, the phase rule, the two feedback rules) and an
oracle schedule, on fixed seeds of the exit-traction corner and of the power-oversteer
scenario (where policies fail), the episode return must order the episodes of one seed
as :func:`lsdiff_env.episode_score` does, and the policies' mean return must order them as
their mean score does. The ``speed`` term pays the score as it is earned (it sums to
weight (score - entry speed) / grip speed), so only the small shaping terms can disturb
the order.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.stats import spearmanr

import agents
from agents.base import OBS_INDEX, Controller, share_to_action
from agents.bench.oracle import optimise_schedule
from agents.bench.rollout import run_episodes
from lsdiff_env.envs.kernel import DIST_SCALE

SEEDS = (0, 1, 2, 3)
POLICIES = (("open", {}), ("passive", {"share": 0.1}), ("passive", {"share": 0.3}),
            ("locked", {}), ("phase_rule", {}), ("slip_feedback", {}), ("yaw_feedback", {}))


class Schedule(Controller):
    """An oracle schedule p(s) as a controller (s: distance travelled, from the first
    observation's distance to the exit line)."""

    def __init__(self, stations: np.ndarray, knots: np.ndarray) -> None:
        self.stations, self.knots = stations, knots

    def initial_state(self, n: int) -> Any:
        return np.full(n, np.nan)

    def reset_lanes(self, state: Any, lanes: np.ndarray) -> Any:
        state = state.copy()
        state[lanes] = np.nan
        return state

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        dist = obs[:, OBS_INDEX["distance_to_exit"]] * DIST_SCALE
        state = np.where(np.isnan(state), dist, state)
        share = np.interp(state - dist, self.stations, self.knots)
        return share_to_action(share), state


@pytest.mark.parametrize("env_id", ["LSDiffCornerExit-v0", "LSDiffPowerOversteer-v0"])
def test_return_ranks_policies_like_the_score(env_id: str) -> None:
    controllers = [agents.make_controller(name, **kw) for name, kw in POLICIES]
    scores = np.zeros((len(controllers) + 1, len(SEEDS)))
    returns = np.zeros_like(scores)
    infos = run_episodes(controllers, env_id, SEEDS)
    for g, per_seed in enumerate(infos):
        scores[g] = [i["score"] for i in per_seed]
        returns[g] = [i["return"] for i in per_seed]
    for k, seed in enumerate(SEEDS):  # the oracle's best schedule of each seed
        best = optimise_schedule(env_id, seed, budget=43, knots=6, restarts=1)
        (info,) = run_episodes([Schedule(best.stations, best.knots)], env_id, [seed])[0]
        assert info["score"] == pytest.approx(best.score)
        scores[-1, k], returns[-1, k] = info["score"], info["return"]
    # every pair of episodes of one seed whose scores differ by more than 0.05 m/s
    pairs = discordant = 0
    for k in range(len(SEEDS)):
        ds = scores[:, k, None] - scores[None, :, k]
        dr = returns[:, k, None] - returns[None, :, k]
        differ = ds > 0.05
        pairs += int(differ.sum())
        discordant += int((differ & (dr <= 0.0)).sum())
    assert pairs >= 10, "the policies must differ for the ranking to mean anything"
    assert discordant <= 0.05 * pairs, (env_id, discordant, pairs, scores, returns)
    rho = spearmanr(scores.mean(axis=1), returns.mean(axis=1)).statistic
    assert rho > 0.9, (scores.mean(axis=1), returns.mean(axis=1))
