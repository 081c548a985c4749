"""Named vehicle presets: ``compact``, ``sports``, ``gt`` and ``f1``.

The ``compact``, ``sports`` and ``f1`` cars are data: ``lsdiff_env/vehicle/cars/<name>.toml``,
vehicle files as :func:`lsdiff_env.vehicle.io.load_params` reads them, each opening with
where its numbers come from.  ``gt`` is the sports car with a stronger engine.  Clutch
capacities (``docs/model.md``, section 8): a static capacity about 10 % above the kinetic
one (``ks = 1.1 kc``), the physical fix for the one-step stick-slip dwells that ``ks = kc``
(the thesis' choice) gives when |Tf| hovers at the capacity limit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from .io import RPM as RPM  # rad/s per rpm, where the builders' callers look for it
from .io import load_params
from .params import VehicleParams

#: the folder of the presets' vehicle files
CARS_DIR = Path(__file__).with_name("cars")


def compact() -> VehicleParams:
    """The thesis' chapter 1 compact rear-wheel-drive passenger car, a C-segment car
    (1250 kg, 2.60 m wheelbase) whose tyres are calibrated to the thesis' linear handling
    coefficients K0, G, F [1.53, 1.54]; ``cars/compact.toml`` opens with the sources of its
    numbers (``examples/calibrate_compact.py`` re-derives them)."""
    return load_params(CARS_DIR / "compact.toml")


def sports() -> VehicleParams:
    """A road-going rear-wheel-drive sports car with an eLSD, BMW M3 / Porsche class
    (1500 kg, 420 N m, 8000 rpm, 6 gears, road tyres of peak friction about 1.1);
    ``cars/sports.toml`` opens with the sources of its numbers."""
    return load_params(CARS_DIR / "sports.toml")


def gt() -> VehicleParams:
    """The sports car with a tuned twin-turbo engine: more torque than its road tyres can
    carry (a tuned M4 / AMG GT class coupe): the car of the power-on oversteer scenario.

    Chassis, tyres, gearbox and brakes are :func:`sports`'; the engine map is the sports
    car's scaled by 1.6 (about 670 N m from 4000 to 5000 rpm, 8000 rpm limit), so in the
    lower gears the engine can spin both rear tyres at road friction well below 1, as such
    cars do on a damp exit; the clutch pack is scaled to the torque (p_max 32 kN).
    """
    base = sports()
    d, dfl = base.driveline, base.differential
    return replace(base, name="gt",
                   driveline=replace(d, engine_torque=tuple(1.6 * t for t in d.engine_torque)),
                   differential=replace(dfl, p_max=32000.0))


def f1() -> VehicleParams:
    """Chapter 4's F1-like car with downforce: chassis and aero from Perantoni and
    Limebeer, Vehicle System Dynamics 52 (2014), a 2.4 l V8 of the thesis' era, slicks;
    ``cars/f1.toml`` opens with the sources of its numbers."""
    return load_params(CARS_DIR / "f1.toml")


_BUILDERS: dict[str, Callable[[], VehicleParams]] = {"compact": compact, "sports": sports,
                                                     "gt": gt, "f1": f1}
PRESETS: tuple[str, ...] = tuple(_BUILDERS)


def get_preset(name: str) -> VehicleParams:
    """Return the preset ``name`` (one of :data:`PRESETS`)."""
    try:
        return _BUILDERS[name]()
    except KeyError:
        raise ValueError(
            f"unknown vehicle preset {name!r}: choose one of {', '.join(PRESETS)}"
        ) from None
