"""Run controllers on seeded episodes, as the lanes of one native vector env.

:func:`run_episodes` is what the tuning script, the tests and the benchmark share: every
controller plays the same seeded scenarios, all in one ``gym.make_vec(...,
vectorization_mode="vector_entry_point")`` batch (lane ``g x len(seeds) + k`` is controller
g on ``seeds[k]``), and the result is each lane's final info with its benchmark score.

Every action is checked as it is played: a wrong shape, NaN, inf or a value outside the
action space [-1, 1] stops the run with a :class:`ControllerError` naming the controller,
the id and the episode's seed, as does an exception raised by a controller; the error
carries the episodes that had finished.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

import lsdiff_env
from agents.base import Controller
from lsdiff_env.envs.batch import FINAL_INFO_KEYS


class ControllerError(RuntimeError):
    """A controller raised, or returned an action the environment cannot take.

    :param controller: its name; :param env_id: the scenario id; :param seeds: the seeds
        of the episodes it was playing; :param finished: the final infos of the episodes
        that had ended, per controller (as :func:`run_episodes` returns them, without the
        unfinished ones).
    """

    def __init__(self, message: str, controller: str, env_id: str, seeds: list[int],
                 finished: list[list[dict[str, Any]]]) -> None:
        super().__init__(message)
        self.controller, self.env_id, self.seeds, self.finished = (controller, env_id, seeds,
                                                                   finished)


def _seed_text(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}..{seeds[-1]}"


def checked_actions(action: Any, n: int, name: str, env_id: str,
                    seeds: Sequence[int], live: np.ndarray) -> np.ndarray:
    """``action`` as float32 ``(n, 1)``, or a :class:`ValueError` naming the controller, the
    id and the seed of the first live lane whose action is not finite or not in [-1, 1]."""
    a = np.asarray(action, dtype=np.float32)
    if a.shape not in ((n, 1), (n,)):
        raise ValueError(f"controller {name!r} on {env_id}: predict returned actions of "
                         f"shape {a.shape} for {n} observations; expected ({n}, 1), the "
                         f"action space Box(-1, 1, (1,)) per observation")
    a = a.reshape(n, 1)
    bad = live & ~(np.abs(a[:, 0]) <= 1.0)  # NaN fails the comparison too
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"controller {name!r} on {env_id}, {_seed_text([seeds[i]])}: action "
                         f"{float(a[i, 0])!r} is not a finite value in [-1, 1] (the action "
                         f"space); clip the policy's output, e.g. np.clip(action, -1, 1)")
    return a


def run_episodes(controllers: Controller | Sequence[Controller], env_id: str,
                 seeds: Sequence[int], options: Mapping[str, Any] | None = None,
                 progress: Any = None,
                 names: Sequence[str] | None = None) -> list[list[dict[str, Any]]]:
    """Play one episode per (controller, seed) and return the final infos.

    Parameters
    ----------
    controllers : one controller, or several that all play the same ``seeds``.
    env_id : a registered id (``agents.bench.suite.SUITE_IDS``).
    seeds : the episodes' seeds (the lane playing ``seeds[k]`` is reset with it).
    options : scenario options for ``gym.make_vec``.
    progress : an object with ``update(n)`` (a tqdm bar), told of every finished episode.
    names : the controllers' names, for errors (default: their class names).

    Returns
    -------
    ``infos[g][k]``: the final info of controller g on ``seeds[k]`` (the keys of
    ``FINAL_INFO_KEYS``) plus ``score`` (:func:`lsdiff_env.episode_score`), ``seed`` and
    ``return`` (the sum of the episode's rewards).

    ``predict`` gets each controller's lanes with its state and ``episode_start`` (True on
    a lane's first observation: at the reset and, with the ``NEXT_STEP`` autoreset, on the
    step after its episode ended). A controller with an ``attach(batch, lanes, playing)``
    method (a model-based one, :class:`agents.mpc.MPCController`) is first given the
    environment's lane batch, its lanes and a bool view of those still playing their
    recorded episode.

    Raises
    ------
    ControllerError : a controller raised or returned a bad action (see the module
        docstring); the run stops at that step.
    """
    ctrls = [controllers] if isinstance(controllers, Controller) else list(controllers)
    names = [type(c).__name__ for c in ctrls] if names is None else list(names)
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
        playing = np.ones(n, dtype=bool)  # ~done, for the model-based controllers
        for g, ctrl in enumerate(ctrls):  # a model-based controller reads the car's state
            if callable(getattr(ctrl, "attach", None)):
                lanes = slice(g * n_seeds, (g + 1) * n_seeds)
                ctrl.attach(venv.unwrapped.batch, np.arange(n)[lanes], playing[lanes])
        final: list[dict[str, Any] | None] = [None] * n
        action = np.empty((n, 1), dtype=np.float32)
        while not done.all():
            for g, ctrl in enumerate(ctrls):
                lanes = slice(g * n_seeds, (g + 1) * n_seeds)
                live = ~done[lanes]
                try:
                    act, states[g] = ctrl.predict(obs[lanes], states[g], start[lanes])
                    action[lanes] = checked_actions(act, n_seeds, names[g], env_id, seeds,
                                                    live)
                except Exception as err:  # whatever a user's controller raises
                    playing = [s for s, alive in zip(seeds, live, strict=True) if alive]
                    message = str(err) if isinstance(err, ValueError) and names[g] in str(err) \
                        else (f"controller {names[g]!r} raised on {env_id} "
                              f"({_seed_text(playing)}): {type(err).__name__}: {err}")
                    finished = [[fi for fi in final[h * n_seeds:(h + 1) * n_seeds]
                                 if fi is not None] for h in range(len(ctrls))]
                    raise ControllerError(message, names[g], env_id, playing,
                                          finished) from err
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
            playing[:] = ~done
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
