"""Run controllers on seeded episodes, as the lanes of one native vector env.

:func:`run_episodes` is what the tuning script, the tests and the benchmark share: every
controller plays the same seeded scenarios, all in one ``gym.make_vec(...,
vectorization_mode="vector_entry_point")`` batch (lane ``g x len(seeds) + k`` is controller
g on ``seeds[k]``), and the result is each lane's final info with its benchmark score.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import lsdiff_env
from agents.base import Controller
from lsdiff_env.envs.batch import FINAL_INFO_KEYS


def run_episodes(controllers: Controller | Sequence[Controller], env_id: str,
                 seeds: Sequence[int], options: Mapping[str, Any] | None = None,
                 progress: Any = None) -> list[list[dict[str, Any]]]:
    """Play one episode per (controller, seed) and return the final infos.

    Parameters
    ----------
    controllers : one controller, or several that all play the same ``seeds``.
    env_id : a registered id (``agents.bench.suite.SUITE_IDS``).
    seeds : the episodes' seeds (the lane playing ``seeds[k]`` is reset with it).
    options : scenario options for ``gym.make_vec``.
    progress : an object with ``update(n)`` (a tqdm bar), told of every finished episode.

    Returns
    -------
    ``infos[g][k]``: the final info of controller g on ``seeds[k]`` (the keys of
    ``FINAL_INFO_KEYS``) plus ``score`` (:func:`lsdiff_env.episode_score`), ``seed`` and
    ``return`` (the sum of the episode's rewards).

    ``predict`` gets each controller's lanes with its state and ``episode_start`` (True on
    a lane's first observation: at the reset and, with the ``NEXT_STEP`` autoreset, on the
    step after its episode ended).
    """
    ctrls = [controllers] if isinstance(controllers, Controller) else list(controllers)
    seeds = [int(s) for s in seeds]
    if not ctrls or not seeds:
        raise ValueError(f"run_episodes needs at least one controller and one seed (got "
                         f"{len(ctrls)} controllers, {len(seeds)} seeds)")
    n_seeds = len(seeds)
    n = len(ctrls) * n_seeds
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        **dict(options or {}))
    try:
        obs, _ = venv.reset(seed=seeds * len(ctrls))
        states: list[Any] = [None] * len(ctrls)
        ret = np.zeros(n)
        start, just_ended = np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
        done = np.zeros(n, dtype=bool)
        final: list[dict[str, Any] | None] = [None] * n
        action = np.empty((n, 1), dtype=np.float32)
        while not done.all():
            for g, ctrl in enumerate(ctrls):
                lanes = slice(g * n_seeds, (g + 1) * n_seeds)
                action[lanes], states[g] = ctrl.predict(obs[lanes], states[g], start[lanes])
            action[done] = 0.0  # a finished lane's later episodes are not recorded
            obs, reward, term, trunc, info = venv.step(action)
            live = ~done
            ret[live] += reward[live]
            ended = (term | trunc) & live
            for i in np.flatnonzero(ended):
                fi = {key: (info[key][i].item() if hasattr(info[key][i], "item")
                            else info[key][i]) for key in FINAL_INFO_KEYS}
                fi["score"] = lsdiff_env.episode_score(fi)
                fi["seed"] = seeds[i % n_seeds]
                fi["return"] = float(ret[i])
                final[i] = fi
            done |= ended
            # NEXT_STEP autoreset: this step reset the lanes that ended at the previous one
            start, just_ended = just_ended, term | trunc
            if progress is not None and ended.any():
                progress.update(int(ended.sum()))
    finally:
        venv.close()
    return [final[g * n_seeds:(g + 1) * n_seeds] for g in range(len(ctrls))]  # type: ignore[misc]


def mean_score(infos: Sequence[Mapping[str, Any]]) -> float:
    """Mean benchmark score (m/s) of a list of final infos."""
    return float(np.mean([fi["score"] for fi in infos]))
