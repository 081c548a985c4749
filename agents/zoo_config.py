"""PPO hyperparameters in rl-zoo3's YAML format: read one env id's entry and split it into
rl-zoo3's own keys and the arguments of stable-baselines3's ``PPO``.

The shipped file is :data:`DEFAULT_HYPERPARAMS` (``agents/hyperparams/ppo.yml``, one entry
per env id), which rl-zoo3 itself reads too::

    python -m rl_zoo3.train --algo ppo --env LSDiffCorner-v0 --gym-packages lsdiff_env \
        --conf-file agents/hyperparams/ppo.yml
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from stable_baselines3 import PPO
from stable_baselines3.common.utils import LinearSchedule

#: the hyperparameter file shipped with the package (rl-zoo3 format)
DEFAULT_HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams" / "ppo.yml"
#: rl-zoo3 keys that are not PPO constructor arguments
_ZOO_KEYS = {"n_envs", "n_timesteps", "policy", "normalize", "env_kwargs"}


def load_hyperparams(config_file: Path, env_id: str) -> dict[str, Any]:
    """The entry for ``env_id`` of an rl-zoo3-format YAML file (or its ``default``)."""
    config_file = Path(config_file)
    if not config_file.is_file():
        raise ValueError(f"hyperparameter file {config_file} does not exist (default: "
                         f"{DEFAULT_HYPERPARAMS})")
    entries = yaml.safe_load(config_file.read_text()) or {}
    if not isinstance(entries, Mapping):
        raise ValueError(f"{config_file}: expected a mapping of env id -> hyperparameters")
    if env_id in entries:
        return dict(entries[env_id])
    if "default" in entries:
        return dict(entries["default"])
    raise ValueError(f"{config_file} has no entry for {env_id!r} (entries: "
                     f"{', '.join(map(str, entries))}); add one or pass another --env")


def _schedule(key: str, value: Any) -> Any:
    """rl-zoo3's schedule strings: ``"lin_3e-4"`` decays linearly from 3e-4 to 0; a number
    YAML 1.1 reads as a string (``3e-5``, which has no dot) is that number."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
        kind, _, start = value.partition("_")
        if kind != "lin":
            raise ValueError(f"{key} = {value!r}: expected a number or 'lin_<start>'")
        return LinearSchedule(float(start), 0.0, 1.0)
    return value


def split_hyperparams(hp: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split an rl-zoo3 entry into ``(zoo, ppo_kwargs)``.

    ``zoo`` holds ``n_envs``, ``n_timesteps``, ``policy``, ``env_kwargs`` and
    ``normalize_kwargs`` (``VecNormalize`` arguments, ``None`` if not normalised; as in
    rl-zoo3 its ``gamma`` is the algorithm's); ``ppo_kwargs`` go to ``PPO(...)``.
    """
    hp = dict(hp)
    normalize = hp.get("normalize", False)
    if isinstance(normalize, bool):
        normalize_kwargs = {} if normalize else None
    elif isinstance(normalize, Mapping):
        normalize_kwargs = dict(normalize)
    else:
        raise ValueError(f"normalize = {normalize!r}: write it as true/false or a YAML mapping "
                         f"such as {{norm_obs: true, norm_reward: false}}")
    if normalize_kwargs is not None and "gamma" in hp:
        normalize_kwargs["gamma"] = hp["gamma"]
    env_kwargs = hp.get("env_kwargs") or {}
    if not isinstance(env_kwargs, Mapping):
        raise ValueError(f"env_kwargs = {env_kwargs!r}: expected a YAML mapping")
    zoo = {"n_envs": int(hp.get("n_envs", 1)), "n_timesteps": int(float(hp.get("n_timesteps", 0))),
           "policy": hp.get("policy", "MlpPolicy"), "env_kwargs": dict(env_kwargs),
           "normalize_kwargs": normalize_kwargs}
    ppo_kwargs = {k: v for k, v in hp.items() if k not in _ZOO_KEYS}
    allowed = set(inspect.signature(PPO.__init__).parameters) - {"self", "policy", "env"}
    unknown = sorted(set(ppo_kwargs) - allowed)
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {', '.join(unknown)}: expected rl-zoo3 keys "
                         f"({', '.join(sorted(_ZOO_KEYS))}) or PPO arguments")
    if isinstance(ppo_kwargs.get("policy_kwargs"), str):
        raise ValueError("policy_kwargs is a string: write it as a YAML mapping, e.g. "
                         "{net_arch: [64, 64]}")
    glued = [str(k) for k in ppo_kwargs.get("policy_kwargs") or {} if ":" in str(k)]
    if glued:
        raise ValueError(f"policy_kwargs has the key(s) {', '.join(map(repr, glued))}: YAML "
                         f"needs a space after each colon, e.g. {{net_arch: [64, 64], "
                         f"log_std_init: -2.0}}")
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if key in ppo_kwargs:
            ppo_kwargs[key] = _schedule(key, ppo_kwargs[key])
    return zoo, ppo_kwargs


__all__ = ["DEFAULT_HYPERPARAMS", "load_hyperparams", "split_hyperparams"]
