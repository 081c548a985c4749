"""A stable-baselines3 ``VecEnv`` over the native vector environment.

It lives in ``agents``, not in ``lsdiff_env``: the environment knows nothing of
stable-baselines3, which is imported only here::

    from agents.vec_env import make_sb3_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(make_sb3_vec_env("LSDiffCorner-v0", n_envs=16, seed=0))
    PPO("MlpPolicy", venv).learn(100_000)

The lanes reset in the step that ends them (SB3's convention): that step returns the new
episode's first observation, ``dones[i]`` is True, and ``infos[i]`` carries
``terminal_observation`` (the last observation of the finished episode),
``TimeLimit.truncated`` and the final keys (``outcome``, ``exit_speed``, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - optional dependency
    raise ImportError("the stable-baselines3 adapter needs stable-baselines3: "
                      "pip install 'lsdiff-env[rl]'") from exc

from gymnasium.vector import AutoresetMode

from lsdiff_env.envs.vector import FINAL_INFO_KEYS, LSDiffCornerVectorEnv


class LSDiffSB3VecEnv(VecEnv):
    """stable-baselines3 view of a :class:`LSDiffCornerVectorEnv` (same-step autoreset).

    :param venv: the native vector env; it is switched to ``AutoresetMode.SAME_STEP``.
    """

    def __init__(self, venv: LSDiffCornerVectorEnv) -> None:
        if not isinstance(venv, LSDiffCornerVectorEnv):
            raise ValueError(f"venv must be a LSDiffCornerVectorEnv, got {type(venv).__name__}")
        venv.autoreset_mode = AutoresetMode.SAME_STEP
        venv.metadata = {**venv.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space,
                         venv.single_action_space)

    def reset(self) -> np.ndarray:
        seeds = self._seeds
        options = self._options[0] if self._options and self._options[0] else None
        if any(s is not None for s in seeds):
            obs, _ = self.venv.reset(seed=list(seeds), options=options)
        else:
            obs, _ = self.venv.reset(options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None, "step_async must come before step_wait"
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        dones = term | trunc
        terms = info["reward_terms"]
        infos: list[dict[str, Any]] = [
            {"reward_terms": {k: float(v[i]) for k, v in terms.items()}}
            for i in range(self.num_envs)]
        if dones.any():
            final_obs, final = info["final_obs"], info["final_info"]
            for i in np.flatnonzero(dones):
                d = infos[i]
                d["terminal_observation"] = final_obs[i]
                d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                for k in FINAL_INFO_KEYS:
                    v = final[k][i]
                    d[k] = v if isinstance(v, str) else float(v)
        return obs, rew.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: Any = None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        image = self.venv.render()
        return [image] + [None] * (self.num_envs - 1)


def make_sb3_vec_env(env_id: str = "LSDiffCorner-v0", n_envs: int = 8, seed: int | None = None,
                     **kwargs: Any) -> LSDiffSB3VecEnv:
    """A stable-baselines3 ``VecEnv`` of ``n_envs`` lanes of ``env_id`` (native batch).

    :param env_id: a registered LSDiff id.
    :param n_envs: number of lanes.
    :param seed: lane i is seeded with ``seed + i`` at the first reset.
    :param kwargs: scenario options (as for ``gym.make``).
    """
    import lsdiff_env  # noqa: F401 - registers the ids

    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point",
                        **kwargs)
    sb3 = LSDiffSB3VecEnv(venv.unwrapped if hasattr(venv, "unwrapped") else venv)
    if seed is not None:
        sb3.seed(seed)
    return sb3


__all__ = ["LSDiffSB3VecEnv", "make_sb3_vec_env"]
