"""The vehicle model of thesis chapter 4: parameters, compiled batched core, simulation."""

from enum import IntEnum

from .core import VehicleBatch
from .io import load_params, save_params
from .params import Aero, Brakes, Chassis, Differential, Driveline, TyreParams, Tyres, VehicleParams
from .presets import PRESETS, get_preset
from .simulator import Inputs, Telemetry, kinetic_energy, simulate


class DiffMode(IntEnum):
    """Differential state [Fig. 4.8]."""

    LOCKED = 0
    SLIP_21 = 1  # W21 > W22
    SLIP_22 = 2  # W22 > W21


__all__ = [
    "Aero", "Brakes", "Chassis", "DiffMode", "Differential", "Driveline", "Inputs", "PRESETS",
    "Telemetry", "TyreParams", "Tyres", "VehicleBatch", "VehicleParams", "get_preset",
    "kinetic_energy", "load_params", "save_params", "simulate",
]
