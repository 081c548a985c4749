"""lsdiff-env: a rear-wheel-drive car with an electronically controlled limited-slip
differential, as a Gymnasium benchmark and a handling-analysis toolkit (Greco, 2007)."""

from .envs.registration import register_envs
from .score import FAILURE_SCORE, episode_score
from .vehicle import (
    PRESETS,
    Aero,
    Brakes,
    Chassis,
    Differential,
    DiffMode,
    Driveline,
    Inputs,
    Telemetry,
    TyreParams,
    Tyres,
    VehicleParams,
    get_preset,
    load_params,
    save_params,
    simulate,
)

__version__ = "0.1.0"

register_envs()

__all__ = [
    "Aero", "Brakes", "Chassis", "DiffMode", "Differential", "Driveline", "FAILURE_SCORE", "Inputs",
    "PRESETS",
    "Telemetry", "TyreParams", "Tyres", "VehicleParams", "get_preset", "load_params",
    "save_params", "simulate", "episode_score",
]
