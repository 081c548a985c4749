"""Controllers and learning glue for the lsdiff-env environments.

``agents.make_controller(name, **kwargs)`` builds any controller of
``agents.list_controllers()``; each has stable-baselines3's ``predict`` (see
:mod:`agents.base`). This package is the only one that imports stable-baselines3
(``lsdiff_env`` never does): :mod:`agents.vec_env` adapts the native vector environment to
stable-baselines3's ``VecEnv``.
"""

from .base import OBS_INDEX, Controller
from .registry import list_controllers, make_controller

__all__ = ["OBS_INDEX", "Controller", "list_controllers", "make_controller"]
