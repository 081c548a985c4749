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

Two more ``VecEnv`` pieces serve training across the suite and residual policies:
:class:`ConcatVecEnv` runs several of these (one per scenario id) as one batch, and
:class:`ResidualVecEnv` puts a rule-based base controller under the policy
(:mod:`agents.residual`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper
except ImportError as exc:  # pragma: no cover - optional dependency
    raise ImportError("the stable-baselines3 adapter needs stable-baselines3: "
                      'pip install -e ".[rl]" in the lsdiff-env checkout') from exc

from gymnasium.vector import AutoresetMode

from lsdiff_env.envs.vector import FINAL_INFO_KEYS, LSDiffCornerVectorEnv

from .base import Controller
from .residual import augment, combine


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


class ConcatVecEnv(VecEnv):
    """Several ``VecEnv`` with the same spaces stepped as one batch (lanes in order).

    ``seed(s)`` seeds lane i of the whole batch with ``s + i``, as one ``VecEnv`` would.

    :param venvs: the vector envs (for example one :class:`LSDiffSB3VecEnv` per scenario id).
    """

    def __init__(self, venvs: Sequence[VecEnv]) -> None:
        self.venvs = list(venvs)
        if not self.venvs:
            raise ValueError("ConcatVecEnv needs at least one VecEnv")
        first = self.venvs[0]
        for v in self.venvs[1:]:
            if v.observation_space != first.observation_space \
                    or v.action_space != first.action_space:
                raise ValueError(f"ConcatVecEnv: spaces differ ({v.observation_space}, "
                                 f"{v.action_space} against {first.observation_space}, "
                                 f"{first.action_space})")
        self._starts = np.cumsum([0] + [v.num_envs for v in self.venvs])
        super().__init__(int(self._starts[-1]), first.observation_space, first.action_space)

    def _lanes(self) -> list[slice]:
        return [slice(int(a), int(b)) for a, b in zip(self._starts[:-1], self._starts[1:],
                                                      strict=True)]

    def _where(self, indices: Any) -> list[tuple[VecEnv, int]]:
        """(sub env, its lane) of each global lane index."""
        out = []
        for i in self._get_indices(indices):
            j = int(np.searchsorted(self._starts, i, side="right")) - 1
            out.append((self.venvs[j], int(i - self._starts[j])))
        return out

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        return [s for v, start in zip(self.venvs, self._starts, strict=False)
                for s in v.seed(None if seed is None else seed + int(start))]

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        for v, lanes in zip(self.venvs, self._lanes(), strict=True):
            v.set_options(options[lanes] if isinstance(options, list) else options)

    def reset(self) -> np.ndarray:
        return np.concatenate([v.reset() for v in self.venvs])

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for v, lanes in zip(self.venvs, self._lanes(), strict=True):
            v.step_async(actions[lanes])

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        parts = [v.step_wait() for v in self.venvs]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                np.concatenate([p[2] for p in parts]), [d for p in parts for d in p[3]])

    def close(self) -> None:
        for v in self.venvs:
            v.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [v.get_attr(attr_name, [i])[0] for v, i in self._where(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        for v, i in self._where(indices):
            v.set_attr(attr_name, value, [i])

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None,
                   **method_kwargs: Any) -> list[Any]:
        return [v.env_method(method_name, *method_args, indices=[i], **method_kwargs)[0]
                for v, i in self._where(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: Any = None) -> list[bool]:
        return [v.env_is_wrapped(wrapper_class, [i])[0] for v, i in self._where(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [image for v in self.venvs for image in v.get_images()]


class ResidualVecEnv(VecEnvWrapper):
    """The env as a residual policy sees it: a base controller acts underneath.

    The observation gains one column, the base controller's action for it
    (:func:`agents.residual.augment`); the policy's action is added to the base's
    (:func:`agents.residual.combine`). The base keeps its state across steps and restarts
    it on the lanes whose episode has just begun; ``terminal_observation`` is augmented
    with the base's action for that last observation, for the value bootstrap on a
    time-out.

    :param venv: a ``VecEnv`` of one scenario (same-step autoreset, as SB3's are).
    :param base: the base controller, calibrated for that scenario.
    """

    def __init__(self, venv: VecEnv, base: Controller) -> None:
        space = venv.observation_space
        observation_space = gym.spaces.Box(
            np.append(space.low, -1.0).astype(space.dtype),
            np.append(space.high, 1.0).astype(space.dtype), dtype=space.dtype)
        super().__init__(venv, observation_space=observation_space)
        self.base = base
        self._state: Any = None
        self._base_action = np.zeros((venv.num_envs, 1), dtype=np.float32)

    def _observe(self, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
        if self._state is None:
            self._state = self.base.initial_state(self.num_envs)
        elif starts.any():
            self._state = self.base.reset_lanes(self._state, starts)
        self._base_action, self._state = self.base.act(np.asarray(obs, np.float64),
                                                       self._state)
        return augment(obs, self._base_action)

    def reset(self) -> np.ndarray:
        self._state = None
        return self._observe(self.venv.reset(), np.ones(self.num_envs, dtype=bool))

    def step_async(self, actions: np.ndarray) -> None:
        self.venv.step_async(combine(self._base_action, actions))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        ended = np.flatnonzero(dones)
        if ended.size:
            last = np.stack([infos[i]["terminal_observation"] for i in ended])
            state = self._state[ended] if isinstance(self._state, np.ndarray) else self._state
            last_action, _ = self.base.act(last.astype(np.float64), state)
            for i, row in zip(ended, augment(last, last_action), strict=True):
                infos[i]["terminal_observation"] = row
        return self._observe(obs, np.asarray(dones, dtype=bool)), rewards, dones, infos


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


def make_suite_vec_env(env_ids: Sequence[str], n_envs: int = 4, seed: int | None = None,
                       residual: str | None = None, **kwargs: Any) -> VecEnv:
    """One ``VecEnv`` over several scenario ids: ``n_envs`` lanes of each, in order.

    :param env_ids: registered LSDiff ids (one id gives a plain :func:`make_sb3_vec_env`).
    :param n_envs: lanes per id.
    :param seed: lane i of the whole batch is seeded with ``seed + i``.
    :param residual: a base controller's registry name: each id's lanes are wrapped in
        :class:`ResidualVecEnv` over that controller with the id's calibration.
    :param kwargs: scenario options for every id.
    """
    from .residual import make_base

    parts: list[VecEnv] = []
    for env_id in env_ids:
        part: VecEnv = make_sb3_vec_env(env_id, n_envs=n_envs, **kwargs)
        if residual is not None:
            part = ResidualVecEnv(part, make_base(residual, env_id))
        parts.append(part)
    venv = parts[0] if len(parts) == 1 else ConcatVecEnv(parts)
    if seed is not None:
        venv.seed(seed)
    return venv


__all__ = ["ConcatVecEnv", "LSDiffSB3VecEnv", "ResidualVecEnv", "make_sb3_vec_env",
           "make_suite_vec_env"]
