"""Hyperparameters in rl-zoo3's YAML format: read one env id's entry and split it into
rl-zoo3's own keys and the keyword arguments of the stable-baselines3 algorithm (PPO, A2C,
SAC or TD3: :data:`ALGOS`).

Each algorithm has its own shipped file, :func:`hyperparams_file` (``agents/hyperparams/
<algo>.yml``, one entry per env id; :data:`DEFAULT_HYPERPARAMS` is PPO's), which rl-zoo3
itself reads too::

    python -m rl_zoo3.train --algo sac --env LSDiffCorner-v0 --gym-packages lsdiff_env \
        --conf-file agents/hyperparams/sac.yml

:func:`split_hyperparams` checks every key against the chosen algorithm's constructor (an
A2C entry with ``n_epochs`` or a SAC entry with ``n_steps: 256`` meant for PPO is refused
or caught), turns rl-zoo3's schedule strings (``lin_3e-4``) into schedules and its
``noise_type`` / ``noise_std`` into the off-policy algorithms' ``action_noise``.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3 import A2C, PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.noise import (
    ActionNoise,
    NormalActionNoise,
    OrnsteinUhlenbeckActionNoise,
)
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.utils import LinearSchedule

#: the algorithms train.py trains (``--algo``), by their rl-zoo3 names
ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "a2c": A2C, "sac": SAC, "td3": TD3}
#: where the shipped hyperparameter files live (``<algo>.yml``)
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: the PPO hyperparameter file shipped with the package (rl-zoo3 format)
DEFAULT_HYPERPARAMS = HYPERPARAMS_DIR / "ppo.yml"
#: rl-zoo3 keys that are not constructor arguments of the algorithm
ZOO_KEYS = frozenset({"n_envs", "n_timesteps", "policy", "normalize", "env_kwargs",
                      "noise_type", "noise_std"})
_ZOO_KEYS = ZOO_KEYS  # the earlier private name
#: rl-zoo3's schedule keys (a ``lin_<start>`` string decays linearly to 0)
_SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
#: rl-zoo3's noise types (``noise_type``) and their stable-baselines3 classes
NOISE_TYPES: dict[str, type[ActionNoise]] = {"normal": NormalActionNoise,
                                             "ornstein-uhlenbeck": OrnsteinUhlenbeckActionNoise}


def check_algo(algo: str) -> str:
    """``algo`` if it is one of :data:`ALGOS`, else ValueError listing them."""
    if algo not in ALGOS:
        raise ValueError(f"algo = {algo!r}: expected one of {', '.join(ALGOS)}")
    return algo


def algo_class(algo: str) -> type[BaseAlgorithm]:
    """The stable-baselines3 class of ``algo`` (``"sac"`` -> ``SAC``)."""
    return ALGOS[check_algo(algo)]


def is_off_policy(algo: str) -> bool:
    """Whether ``algo`` learns from a replay buffer (SAC, TD3)."""
    return issubclass(algo_class(algo), OffPolicyAlgorithm)


def hyperparams_file(algo: str = "ppo") -> Path:
    """The shipped rl-zoo3 file of ``algo``: ``agents/hyperparams/<algo>.yml``."""
    return HYPERPARAMS_DIR / f"{check_algo(algo)}.yml"


def algo_arguments(algo: str) -> set[str]:
    """The keyword arguments a YAML entry may give ``algo``'s constructor."""
    return (set(inspect.signature(algo_class(algo).__init__).parameters)
            - {"self", "policy", "env", "_init_setup_model"})


def read_yaml_mapping(path: Path, what: str, shipped: str, expected: str) -> Mapping[Any, Any]:
    """The mapping a YAML file ``path`` holds (an empty file: an empty one); ValueError if
    the file, a ``what`` (e.g. ``sweep file``), does not exist (``shipped`` names the ones
    that come with the package) or holds something else than a mapping of ``expected``."""
    if not path.is_file():
        raise ValueError(f"{what} {path} does not exist ({shipped})")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: expected a mapping of {expected}")
    return data


def load_hyperparams(config_file: Path, env_id: str) -> dict[str, Any]:
    """The entry for ``env_id`` of an rl-zoo3-format YAML file (or its ``default``)."""
    config_file = Path(config_file)
    entries = read_yaml_mapping(config_file, "hyperparameter file",
                                f"the shipped ones: {HYPERPARAMS_DIR}/<algo>.yml",
                                "env id -> hyperparameters")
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


def action_noise(noise_type: str, noise_std: float, n_actions: int = 1) -> ActionNoise:
    """rl-zoo3's ``noise_type`` / ``noise_std`` as stable-baselines3 action noise: zero mean,
    ``noise_std`` in every one of ``n_actions`` dimensions (the LSDiff action has one)."""
    kind = str(noise_type).strip()
    if kind not in NOISE_TYPES:
        raise ValueError(f"noise_type = {noise_type!r}: expected one of "
                         f"{', '.join(NOISE_TYPES)}")
    try:
        std = float(noise_std)
    except (TypeError, ValueError):
        std = -1.0
    if not np.isfinite(std) or std <= 0:
        raise ValueError(f"noise_std = {noise_std!r}: expected a number > 0 (with noise_type "
                         f"{kind})")
    return NOISE_TYPES[kind](mean=np.zeros(n_actions), sigma=std * np.ones(n_actions))


def split_hyperparams(hp: Mapping[str, Any], algo: str = "ppo",
                      n_actions: int = 1) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split an rl-zoo3 entry into ``(zoo, algo_kwargs)``.

    ``zoo`` holds ``n_envs``, ``n_timesteps``, ``policy``, ``env_kwargs`` and
    ``normalize_kwargs`` (``VecNormalize`` arguments, ``None`` if not normalised; as in
    rl-zoo3 its ``gamma`` is the algorithm's); ``algo_kwargs`` go to the constructor of
    ``algo``'s class (:data:`ALGOS`), every key checked against its signature. rl-zoo3's
    ``noise_type`` and ``noise_std`` become ``action_noise`` (of ``n_actions`` dimensions)
    for an algorithm that takes one (SAC, TD3); a list ``train_freq`` (``[1, episode]``)
    becomes the tuple stable-baselines3 expects.
    """
    cls = algo_class(algo)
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
    kwargs = {k: v for k, v in hp.items() if k not in ZOO_KEYS}
    allowed = algo_arguments(algo)
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ValueError(f"unknown hyperparameter(s) {', '.join(unknown)}: expected rl-zoo3 keys "
                         f"({', '.join(sorted(ZOO_KEYS))}) or {cls.__name__} arguments "
                         f"({', '.join(sorted(allowed))})")
    if isinstance(kwargs.get("policy_kwargs"), str):
        raise ValueError("policy_kwargs is a string: write it as a YAML mapping, e.g. "
                         "{net_arch: [64, 64]}")
    glued = [str(k) for k in kwargs.get("policy_kwargs") or {} if ":" in str(k)]
    if glued:
        raise ValueError(f"policy_kwargs has the key(s) {', '.join(map(repr, glued))}: YAML "
                         f"needs a space after each colon, e.g. {{net_arch: [64, 64], "
                         f"log_std_init: -2.0}}")
    for key in _SCHEDULE_KEYS:
        if key in kwargs:
            kwargs[key] = _schedule(key, kwargs[key])
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if hp.get("noise_type") is not None:
        if "action_noise" not in allowed:
            raise ValueError(f"noise_type = {hp['noise_type']!r}: {cls.__name__} takes no "
                             f"action noise (rl-zoo3's noise_type / noise_std are for the "
                             f"off-policy algorithms: "
                             f"{', '.join(a for a in ALGOS if is_off_policy(a))})")
        if "action_noise" in kwargs:
            raise ValueError("both noise_type and action_noise given: keep noise_type and "
                             "noise_std (rl-zoo3's keys)")
        kwargs["action_noise"] = action_noise(hp["noise_type"], hp.get("noise_std"), n_actions)
    elif hp.get("noise_std") is not None:
        raise ValueError(f"noise_std = {hp['noise_std']!r} without noise_type: add noise_type: "
                         f"{' or '.join(NOISE_TYPES)}")
    return zoo, kwargs


__all__ = ["ALGOS", "DEFAULT_HYPERPARAMS", "HYPERPARAMS_DIR", "NOISE_TYPES", "ZOO_KEYS",
           "action_noise", "algo_arguments", "algo_class", "check_algo", "hyperparams_file",
           "is_off_policy", "load_hyperparams", "split_hyperparams"]
