"""Gymnasium environments: ``LSDiffCorner-v0`` and variants (single and native vector).

The environment classes are imported on first use, so ``import lsdiff_env`` (which only
registers the ids) stays light.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .registration import VARIANTS, register_envs

_LAZY = {"LSDiffCornerEnv": ".corner", "OBS_NAMES": ".corner", "OUTCOMES": ".corner",
         "TERM_NAMES": ".corner", "LSDiffCornerVectorEnv": ".vector"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["LSDiffCornerEnv", "LSDiffCornerVectorEnv", "OBS_NAMES", "OUTCOMES", "TERM_NAMES",
           "VARIANTS", "register_envs"]
