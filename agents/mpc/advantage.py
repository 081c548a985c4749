"""The rollout teacher: what holding each clutch level gains over the state machine.

At a decision the real car's lane is forked, its scenario with it (:meth:`CornerBatch.fork`:
every hidden draw and future event true), into one model lane per clutch level and one
more. The extra lane plays the state machine (calibrated for the id, as the benchmark makes
it); lane k holds the share ``levels[k]`` for ``hold`` control steps and then plays the
state machine; each runs to the end of its episode. A label is each level's episode score
(:func:`lsdiff_env.episode_score`, m/s; a failure scores 0) minus the state machine's: the
*gain* of the option in that state. Choosing at every decision the option of the largest
gain, where it gains, is one step of policy improvement over the state machine (the
rollout algorithm of approximate dynamic programming): on the true model it never scores
below the state machine.

A student (:class:`agents.mpc.distilled.MLPNetwork` with an
:class:`~agents.mpc.distilled.OptionRule`) regresses the gains on what it sees, the
observation history. It learns their expectation given that history, the hidden draws
and the future events averaged over what the history does not tell: the quantity a
controller that sees only the sensors should act on. Imitating a clairvoyant teacher's
action instead would ask it to copy choices made on information it cannot have.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import lsdiff_env
from agents.base import Controller
from agents.bench.rollout import run_episodes
from lsdiff_env.envs.batch import CornerBatch
from lsdiff_env.score import FAILURE_SCORE

from .distilled import (
    DistilledController,
    HistorySpec,
    MLPNetwork,
    OptionRule,
    StudentInput,
    base_state_machine,
)
from .planner import roll_to_end


def option_scores(real: CornerBatch, lanes: np.ndarray, model: CornerBatch,
                  base: Controller, base_state: np.ndarray, levels: np.ndarray,
                  hold: int) -> np.ndarray:
    """Episode scores ``(len(lanes), 1 + len(levels))`` (m/s) of the options from the real
    lanes ``lanes`` now: column 0 the state machine ``base`` from its state ``base_state``
    (rows of ``lanes``), column 1 + k the level ``levels[k]`` held ``hold`` control steps,
    then the state machine; ``model`` has at least ``len(lanes) x (1 + len(levels))``
    lanes."""
    k = 1 + len(levels)
    rows = np.arange(len(lanes) * k)
    for j, lane in enumerate(lanes):
        model.fork(int(lane), rows[j * k:(j + 1) * k], source=real)
    forced = np.tile(np.concatenate([[np.nan], levels]), len(lanes))
    state = np.repeat(base_state, k, axis=0)

    def share_at(step: int) -> np.ndarray:
        nonlocal state
        # float64, as Controller.predict gives the state machine its observations
        action, state = base.act(model.obs[rows].astype(np.float64), state)
        share = 0.5 * (np.asarray(action, dtype=np.float64)[:, 0] + 1.0)
        return np.where(np.isnan(forced), share, forced) if step < hold else share

    exited, speed, _ = roll_to_end(model, rows, share_at)
    scores = np.where(exited, speed, FAILURE_SCORE)
    return scores.reshape(len(lanes), k)


def step_playing(venv: Any, action: np.ndarray, playing: np.ndarray,
                 scores: np.ndarray) -> np.ndarray:
    """Step the vector environment ``venv`` with ``action`` ``(n, 1)``; the lanes of the
    mask ``playing`` whose episode ends get its score (:func:`lsdiff_env.episode_score`)
    in ``scores`` and leave ``playing`` (both in place: a lane's later, autoreset,
    episodes are not played). Returns the observations."""
    obs, _, term, trunc, info = venv.step(action.reshape(-1, 1))
    for i in np.flatnonzero((term | trunc) & playing):
        scores[i] = lsdiff_env.episode_score(
            {"outcome": str(info["outcome"][i]), "exit_speed": info["exit_speed"][i]})
    playing &= ~(term | trunc)
    return obs


def collect_gains(env_id: str, seeds: Sequence[int], spec: HistorySpec,
                  student: dict[str, np.ndarray] | None, rule: OptionRule,
                  label_every: int) -> dict[str, Any]:
    """Play one episode per seed of ``env_id`` and label a step every ``label_every``
    control steps with the gains of ``rule``'s levels (held ``rule.hold`` steps) over the
    state machine (:func:`option_scores`).

    ``student`` (an option network's arrays, :meth:`MLPNetwork.arrays`) drives if given,
    else the state machine; the features are the student's input (history and the state
    machine's share). Returns what :func:`agents.mpc.distill.collect` returns, the labels
    ``target`` being the gains ``(m, len(levels))`` (m/s, float32) and each label's stakes
    the spread of its options' scores (m/s).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    n = len(seeds)
    levels = np.asarray(rule.levels, dtype=np.float64)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    features: list[np.ndarray] = []
    gains: list[np.ndarray] = []
    stakes: list[np.ndarray] = []
    decisions: list[float] = []
    try:
        obs, _ = venv.reset(seed=[int(s) for s in seeds])
        real = venv.unwrapped.batch
        model = CornerBatch(n * (1 + len(levels)), real.config)
        inputs = StudentInput(n, spec, base_state_machine(env_id))
        driver = None if student is None else DistilledController(
            env_id, network=MLPNetwork.from_arrays(student))
        driver_state = None if driver is None else driver.initial_state(n)
        playing = np.ones(n, dtype=bool)
        scores, step = np.zeros(n), 0
        while playing.any():
            before = inputs.base_state.copy()
            x, base_action = inputs.push(obs)
            if step % label_every == 0:
                lanes = np.flatnonzero(playing)
                t1 = time.perf_counter()
                s = option_scores(real, lanes, model, inputs.base, before[lanes], levels,
                                  rule.hold)
                decisions.append((time.perf_counter() - t1) * 1e3 / lanes.size)
                features.append(x[lanes].astype(np.float32))
                gains.append((s[:, 1:] - s[:, :1]).astype(np.float32))
                stakes.append((s.max(axis=1) - s.min(axis=1)).astype(np.float32))
            if driver is None:
                action = base_action
            else:
                action, driver_state = driver.act(obs.astype(np.float64), driver_state)
            action = np.where(playing[:, None], action, 0.0).astype(np.float32)
            obs = step_playing(venv, action, playing, scores)
            step += 1
    finally:
        venv.close()
    (paired,) = run_episodes(inputs.base, env_id, seeds, names=["state_machine"])
    target = np.concatenate(gains)
    return {"features": np.concatenate(features), "target": target,
            "stakes": np.concatenate(stakes), "episodes": n, "labels": int(target.shape[0]),
            "scores": scores.tolist(), "state_machine_scores": [fi["score"] for fi in paired],
            "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "decision_ms": float(np.mean(decisions)) if decisions else 0.0}


__all__ = ["collect_gains", "option_scores", "step_playing"]
