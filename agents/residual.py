"""Residual control: a learned correction on top of a rule-based controller's command.

Residual reinforcement learning (Johannink et al., "Residual Reinforcement Learning for
Robot Control", ICRA 2019; Silver et al., "Residual Policy Learning", 2018) trains a policy
that adds to the action of a fixed base controller instead of replacing it. Here the base
is a rule-based eLSD unit (``state_machine`` by default) and the policy sees what it
commands:

* observation: the env's observation with the base's action appended as one more column
  (:func:`augment`), so the policy knows what the rule would do;
* action: ``clip(a_base + a_residual, -1, 1)`` (:func:`combine`), both in the env's action
  units (``p = (a + 1) / 2 p_max``). A residual of 0 is the base controller; the full
  residual range can still command any clutch force.

A zero-mean initial policy starts at the base controller, so training explores around a
controller that already finishes the corner instead of around random clutch forces. The
base keeps its own state (hysteresis, timers) and gets each id's calibration
(:func:`agents.bench.suite.calibration`), as in the benchmark.

Training uses :class:`agents.vec_env.ResidualVecEnv`; :class:`agents.ppo.PPOController`
applies the same two functions when a model directory records a ``base`` controller.
"""

from __future__ import annotations

import numpy as np

from .base import Controller

#: the base controller a residual model is trained over unless told otherwise
DEFAULT_BASE = "state_machine"


def make_base(name: str, env_id: str | None) -> Controller:
    """The base controller ``name`` with the calibration the benchmark gives it on ``env_id``
    (its tuned parameters and car; the suite-wide ones for ``env_id=None``)."""
    from .bench.suite import calibration
    from .registry import make_controller

    return make_controller(name, **({} if env_id is None else calibration(name, env_id)))


def augment(obs: np.ndarray, base_action: np.ndarray) -> np.ndarray:
    """The residual policy's observation: ``obs`` ``(n, n_obs)`` with the base's action
    ``(n, 1)`` appended, ``(n, n_obs + 1)``, in ``obs``'s dtype."""
    obs = np.asarray(obs)
    return np.concatenate([obs, np.asarray(base_action, dtype=obs.dtype).reshape(-1, 1)],
                          axis=1)


def combine(base_action: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """The applied action ``clip(base + residual, -1, 1)`` (float32, ``(n, 1)``)."""
    total = (np.asarray(base_action, dtype=np.float64).reshape(-1, 1)
             + np.asarray(residual, dtype=np.float64).reshape(-1, 1))
    return np.clip(total, -1.0, 1.0).astype(np.float32)


__all__ = ["DEFAULT_BASE", "augment", "combine", "make_base"]
