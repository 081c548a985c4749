"""``make_controller(name, **kwargs)``: every controller by its registry name.

The registry maps a name to a factory given as ``"module:attribute"`` and imported on
first use, so ``import agents`` stays light and ``ppo`` (which needs torch and
stable-baselines3) costs nothing until it is asked for.
"""

from __future__ import annotations

import inspect
from importlib import import_module
from typing import Any

from .base import Controller

#: name -> "module:factory" (a Controller subclass or a function returning one)
_FACTORIES: dict[str, str] = {
    "open": "agents.baselines:open_differential",
    "locked": "agents.baselines:locked_differential",
    "passive": "agents.baselines:ConstantController",
    "phase_rule": "agents.baselines:PhaseRule",
    "slip_feedback": "agents.baselines:SlipFeedback",
    "yaw_feedback": "agents.baselines:YawFeedback",
    "state_machine": "agents.state_machine:StateMachine",
    "ppo": "agents.ppo:PPOController",
    "ppo_residual": "agents.ppo:ResidualPPOController",
    "mpc": "agents.mpc:MPCController",
    "mpc_privileged": "agents.mpc:privileged_mpc",
    "mpc_distilled": "agents.mpc.distilled:DistilledController",
}


def list_controllers() -> list[str]:
    """Registry names of every controller, in a fixed order."""
    return list(_FACTORIES)


def _factory(name: str) -> Any:
    module, attr = _FACTORIES[name].split(":")
    try:
        return getattr(import_module(module), attr)
    except ImportError as exc:
        raise ImportError(f"controller {name!r} needs {module} ({exc}); is it installed "
                          f"(the 'ppo' controller needs torch and stable-baselines3: "
                          f"pip install -e \".[rl]\" in the lsdiff-env checkout)?") from exc


def make_controller(name: str, **kwargs: Any) -> Controller:
    """Build the controller registered as ``name`` with keyword arguments ``kwargs``.

    Raises
    ------
    ValueError : ``name`` is not registered, or a keyword argument is not one the
        controller takes (both messages list the valid choices), or a value is invalid.
    """
    if name not in _FACTORIES:
        raise ValueError(f"unknown controller {name!r}: choose one of "
                         f"{', '.join(_FACTORIES)}")
    factory = _factory(name)
    valid = [p for p in inspect.signature(factory).parameters.values()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    accepts_any = any(p.kind == p.VAR_KEYWORD
                      for p in inspect.signature(factory).parameters.values())
    names = [p.name for p in valid]
    bad = sorted(set(kwargs) - set(names))
    if bad and not accepts_any:
        raise ValueError(f"controller {name!r} takes no argument {', '.join(map(repr, bad))}: "
                         f"valid keyword arguments are "
                         f"{', '.join(names) if names else '(none)'}")
    return factory(**kwargs)
