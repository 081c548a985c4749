"""The one interface every controller has: stable-baselines3's ``predict``.

A controller is the eLSD control unit: it sees the observation of ``LSDiffCorner-v0``
(one vector of :data:`lsdiff_env.envs.OBS_NAMES` entries, or a batch of them) and returns
the clutch command in [-1, 1] (``p = (a + 1) / 2 p_max``). It uses nothing but the
observation (and its own calibration, such as the vehicle's parameters a real control
unit is programmed with).

``predict(observation, state=None, episode_start=None, deterministic=True)`` works like
stable-baselines3's: ``observation`` of shape ``(n_obs,)`` gives an action of shape
``(1,)``, a batch ``(n, n_obs)`` gives ``(n, 1)``; a stateful controller (hysteresis,
timers) returns its state, which the caller passes back on the next call, and
``episode_start`` (bool, shape ``(n,)``) marks the lanes whose episode has just begun so
their state starts afresh. Stateless controllers return ``state`` unchanged (``None``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from lsdiff_env.envs import OBS_NAMES

#: observation entry name -> column index
OBS_INDEX: dict[str, int] = {name: i for i, name in enumerate(OBS_NAMES)}


def share_to_action(share: np.ndarray) -> np.ndarray:
    """Clutch force share p / p_max in [0, 1] -> action in [-1, 1] (float32, shape (n, 1))."""
    share = np.clip(np.asarray(share, dtype=np.float64), 0.0, 1.0)
    return (2.0 * share - 1.0).astype(np.float32).reshape(-1, 1)


def as_obs_batch(observation: Any) -> tuple[np.ndarray, bool]:
    """Validate an observation (or a batch) and return it as float64 ``(n, n_obs)``.

    Returns the batch and whether the input was a single observation.
    """
    obs = np.asarray(observation, dtype=np.float64)
    n_obs = len(OBS_NAMES)
    if obs.shape == (n_obs,):
        return obs.reshape(1, n_obs), True
    if obs.ndim == 2 and obs.shape[1] == n_obs:
        return obs, False
    raise ValueError(f"observation has shape {obs.shape}: expected ({n_obs},) or (n, {n_obs}) "
                     f"(the observation of LSDiffCorner-v0, entries named by OBS_NAMES)")


class Controller(ABC):
    """Base class: subclasses implement :meth:`act` (and :meth:`initial_state` if stateful)."""

    #: registry name (``agents.make_controller(name)``)
    name: str = ""

    def initial_state(self, n: int) -> Any:
        """State of ``n`` lanes at the start of an episode (``None``: stateless)."""
        return None

    def reset_lanes(self, state: Any, lanes: np.ndarray) -> Any:
        """Return ``state`` with the lanes in the bool mask ``lanes`` back at their start."""
        return state

    @abstractmethod
    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        """Actions ``(n, 1)`` in [-1, 1] for the float64 batch ``obs`` ``(n, n_obs)``."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """stable-baselines3's ``predict``: action(s) for one observation or a batch.

        :param observation: shape ``(n_obs,)`` or ``(n, n_obs)``.
        :param state: the state this method returned last time (``None`` at the start).
        :param episode_start: bool per lane, True where an episode has just begun.
        :param deterministic: the rule-based controllers are deterministic and ignore it;
            ``ppo`` samples its policy's action distribution when it is False.
        :return: ``(action, state)``: action of shape ``(1,)`` or ``(n, 1)``, float32.
        """
        obs, single = as_obs_batch(observation)
        if not np.isfinite(obs).all():
            raise ValueError(f"{type(self).__name__}.predict: the observation is not finite "
                             f"(NaN or inf in columns "
                             f"{sorted(set(np.argwhere(~np.isfinite(obs))[:, 1].tolist()))})")
        n = obs.shape[0]
        if state is None:
            state = self.initial_state(n)
        elif episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (n,):
                raise ValueError(f"episode_start has shape {starts.shape}: expected ({n},)")
            if starts.any():
                state = self.reset_lanes(state, starts)
        action, state = self.act(obs, state)
        action = np.asarray(action, dtype=np.float32).reshape(n, 1)
        return (action[0] if single else action), state
