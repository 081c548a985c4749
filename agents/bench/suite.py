"""The benchmark suite and the seed policy every script follows.

The suite is every registered scenario id (:data:`lsdiff_env.envs.VARIANTS`), so a new
registered scenario joins the benchmark. Seeds are split so that nothing is ever tuned on
the episodes it is reported on (:data:`SUITE_VERSION` names the episodes themselves):

* :data:`TUNE_SEEDS`: rule tuning (phase-rule threshold, state-machine gains) and any
  other search; training of PPO draws its episodes from RNG streams seeded below
  :data:`EVAL_SEED_BASE` as well;
* :data:`PPO_EVAL_SEED_BASE`: the evaluation env of PPO training (model selection);
* :data:`EVAL_SEED_BASE`: reported results. ``lsdiff-bench --seed S --episodes N`` and
  ``benchmarks/headroom.py`` run episode k of each id with seed ``EVAL_SEED_BASE + S + k``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from lsdiff_env.envs import VARIANTS
from lsdiff_env.envs.config import CornerConfig

#: scenario ids of the benchmark suite
SUITE_IDS: tuple[str, ...] = tuple(VARIANTS)
#: version of the suite's episodes: bumped whenever any episode of the suite changes (the
#: dynamics, the driver, a scenario's draw, the reward or score, the ids or the seeds), so
#: that results of different versions are never compared. ``tests/test_episode_hashes.py``
#: guards it: its stored episode hashes are bound to this version.
SUITE_VERSION = "1"
#: the model-predictive controllers (:mod:`agents.mpc`), made for the id they play
MODEL_BASED: tuple[str, ...] = ("mpc", "mpc_privileged")
#: seeds for tuning rule-based controllers (and any other search)
TUNE_SEEDS = range(0, 100_000)
#: first seed of the evaluation env during PPO training (model selection, not reporting)
PPO_EVAL_SEED_BASE = 500_000
#: first seed of every reported result
EVAL_SEED_BASE = 1_000_000


def eval_seeds(seed: int, episodes: int) -> list[int]:
    """Seeds of the reported episodes: ``EVAL_SEED_BASE + seed + k``, k < ``episodes``."""
    if seed < 0 or episodes < 1:
        raise ValueError(f"seed = {seed}, episodes = {episodes}: expected seed >= 0 and "
                         f"episodes >= 1")
    return [EVAL_SEED_BASE + seed + k for k in range(episodes)]


def vehicle_of(env_id: str) -> str:
    """The vehicle preset a registered id drives: the calibration a rule-based control unit
    of that car is programmed with (``make_controller("state_machine", vehicle=...)``)."""
    if env_id not in VARIANTS:
        raise ValueError(f"env id {env_id!r} is not registered: choose one of "
                         f"{', '.join(VARIANTS)}")
    vehicle = VARIANTS[env_id].get("vehicle", CornerConfig.vehicle)
    if not isinstance(vehicle, str):
        raise ValueError(f"env id {env_id!r} drives a custom VehicleParams, not a preset")
    return vehicle


def calibration(controller: str, env_id: str,
                given: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The per-scenario calibration a controller is made with in the benchmark: the phase
    rule's and slip feedback's throttle thresholds tuned for ``env_id`` (unless ``given``
    sets ``throttle_on``),
    the state machine's parameters tuned for ``env_id`` (unless ``given`` sets ``params``
    or ``env_id``; fields that ``given`` sets apply on top of them), ``env_id`` itself to
    PPO and ``mpc_distilled`` (a residual model's base takes that id's calibration) and to
    the model-based controllers (:data:`MODEL_BASED`: the id's options are their model's
    nominal values),
    and the car
    (``vehicle_of(env_id)``) that the model-based units (state machine, yaw feedback) are
    programmed for (unless ``given`` sets ``vehicle``)."""
    given = {} if given is None else given
    out: dict[str, Any] = {}
    if controller in ("phase_rule", "slip_feedback") and "throttle_on" not in given:
        out["env_id"] = env_id
    if (controller == "state_machine" and not {"params", "env_id"} & set(given)) or (
            controller in ("ppo", "ppo_residual", "mpc_distilled", *MODEL_BASED)
            and "env_id" not in given):
        out["env_id"] = env_id
    if controller in ("state_machine", "yaw_feedback") and "vehicle" not in given:
        out["vehicle"] = vehicle_of(env_id)
    return out
