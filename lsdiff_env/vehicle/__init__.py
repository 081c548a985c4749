"""The vehicle model of thesis chapter 4: parameters, compiled batched core, simulation."""

from .core import VehicleBatch
from .io import load_params, save_params
from .modes import DiffMode
from .params import Aero, Brakes, Chassis, Differential, Driveline, TyreParams, Tyres, VehicleParams
from .presets import PRESETS, get_preset
from .simulator import Inputs, Telemetry, kinetic_energy, simulate

__all__ = [
    "Aero", "Brakes", "Chassis", "DiffMode", "Differential", "Driveline", "Inputs", "PRESETS",
    "Telemetry", "TyreParams", "Tyres", "VehicleBatch", "VehicleParams", "get_preset",
    "kinetic_energy", "load_params", "save_params", "simulate",
]
