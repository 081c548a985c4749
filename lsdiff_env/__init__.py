"""lsdiff-env: a rear-wheel-drive car with an electronically controlled limited-slip
differential, as a Gymnasium benchmark and a handling-analysis toolkit (Greco, 2007).

``import lsdiff_env`` registers the Gymnasium ids and nothing more; the vehicle model (and
numba, its compiler) is imported on first use of one of its names, so a process that only
makes environments, or only reads presets, pays for what it uses.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .envs.registration import register_envs
from .score import FAILURE_SCORE, episode_score

__version__ = "0.2.0"

_VEHICLE = ("Aero", "Brakes", "Chassis", "Differential", "DiffMode", "Driveline", "Inputs",
            "PRESETS", "Telemetry", "TyreParams", "Tyres", "VehicleParams", "get_preset",
            "load_params", "save_params", "simulate")


def __getattr__(name: str) -> Any:
    if name in _VEHICLE:
        value = getattr(import_module(".vehicle", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_VEHICLE))


register_envs()

__all__ = [
    "Aero", "Brakes", "Chassis", "DiffMode", "Differential", "Driveline", "FAILURE_SCORE", "Inputs",
    "PRESETS",
    "Telemetry", "TyreParams", "Tyres", "VehicleParams", "get_preset", "load_params",
    "save_params", "simulate", "episode_score",
]
