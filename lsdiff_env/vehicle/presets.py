"""Named vehicle presets: ``compact``, ``sports``, ``gt`` and ``f1``.

Each builder documents where its numbers come from.  Clutch capacities (``docs/model.md``,
section 8): a static capacity about 10 % above the kinetic one (``ks = 1.1 kc``), the
physical fix for the one-step stick-slip dwells that ``ks = kc`` (the thesis' choice) gives
when |Tf| hovers at the capacity limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from .params import Aero, Brakes, Chassis, Differential, Driveline, TyreParams, Tyres, VehicleParams

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


def compact() -> VehicleParams:
    """The thesis' chapter 1 compact rear-wheel-drive passenger car.

    The thesis gives only its linear handling coefficients K0 = 0.00333 s^2/m (1.87 deg/g),
    G = -0.0163 s^2/m and F = 0.519 m (1.53, 1.54).  The chassis is a plausible C-segment
    car (1250 kg, 2.60 m wheelbase, 53 % front weight, tracks 1.52/1.50 m, 60 % front roll
    stiffness); the tyres' friction (q1, q2), shape C and front q4 are typical values, and
    the front q3 and rear q3, q4 were solved so that
    :func:`lsdiff_env.analysis.linear_coefficients` gives K0, G, F (then rounded to 10 N):
    ``examples/calibrate_compact.py`` re-derives them.  Result: per-tyre cornering stiffness
    about 11 Fz (front) and 18 Fz (rear) per rad, the rear tyres the stiffer (wider) ones.
    Engine: a 2-litre petrol engine, 190 N m.
    """
    return VehicleParams(
        name="compact",
        chassis=Chassis(m=1250.0, J=2000.0, a1=1.22, a2=1.38, t1=1.52, t2=1.50, h=0.55,
                        d1=0.05, d2=0.10, k_phi1=48000.0, k_phi2=32000.0),
        tyres=Tyres(
            front=TyreParams(radius=0.30, q1=-2.5e-5, q2=1.10, q3=40100.0, q4=5000.0, C=1.5),
            rear=TyreParams(radius=0.30, q1=-2.5e-5, q2=1.10, q3=54590.0, q4=4110.0, C=1.5),
        ),
        aero=Aero(S=2.0, cx=0.32),
        driveline=Driveline(
            engine_speed=tuple(x * RPM for x in (1000, 2000, 3000, 4000, 5000, 6000, 6800)),
            engine_torque=(120.0, 165.0, 185.0, 190.0, 182.0, 165.0, 140.0),
            drag_torque0=10.0, drag_coeff=0.05, idle_speed=850 * RPM, rev_limit=6800 * RPM,
            gear_ratios=(3.6, 2.1, 1.4, 1.0, 0.8), final_drive=3.9,
            Je=0.15, Jc=0.05, Ja=1.0, Jw=0.9,
        ),
        differential=Differential(ld=0.08, hd=0.04, ks=0.033, kc=0.03, p_max=15000.0),
        brakes=Brakes(max_torque=5000.0, front_bias=0.7),
    )


def sports() -> VehicleParams:
    """A road-going rear-wheel-drive sports car with an eLSD (BMW M3 / Porsche class).

    Sources: manufacturer-style figures for a 1500 kg, 2.7 m wheelbase, 50:50 coupe with a
    420 N m, 8000 rpm engine and a 6-speed gearbox (ratios typical of ZF/Getrag units),
    mild aero (cx 0.32, slight downforce), road performance tyres with peak friction about
    1.1 and cornering stiffness about 18 Fz per rad, rear tyres wider than the front.
    The clutch pack (8 surfaces, mean radius 0.05 m, friction 0.1 => kc about 0.04 m) at
    p_max = 20 kN carries a 1800 N m wheel-torque difference (ld/hd = 2).
    """
    return VehicleParams(
        name="sports",
        chassis=Chassis(m=1500.0, J=2400.0, a1=1.35, a2=1.35, t1=1.56, t2=1.58, h=0.48,
                        d1=0.05, d2=0.10, k_phi1=70000.0, k_phi2=50000.0),
        tyres=Tyres(
            front=TyreParams(radius=0.33, q1=-2.0e-5, q2=1.15, q3=70000.0, q4=5000.0, C=1.5),
            rear=TyreParams(radius=0.33, q1=-2.0e-5, q2=1.15, q3=80000.0, q4=5500.0, C=1.5),
        ),
        aero=Aero(S=2.0, cx=0.32, cz=0.10, balance=0.45),
        driveline=Driveline(
            engine_speed=tuple(x * RPM for x in (1000, 2000, 3000, 4000, 5000, 6000, 7000, 8000)),
            engine_torque=(220.0, 320.0, 380.0, 420.0, 420.0, 405.0, 380.0, 330.0),
            drag_torque0=15.0, drag_coeff=0.06, idle_speed=900 * RPM, rev_limit=8000 * RPM,
            gear_ratios=(4.06, 2.40, 1.58, 1.19, 1.00, 0.87), final_drive=3.15,
            Je=0.25, Jc=0.08, Ja=1.3, Jw=1.2,
        ),
        differential=Differential(ld=0.08, hd=0.04, ks=0.044, kc=0.04, p_max=20000.0),
        brakes=Brakes(max_torque=8000.0, front_bias=0.65),
    )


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
    """Chapter 4's F1-like car with downforce.

    Chassis and aero from Perantoni and Limebeer, "Optimal control for a Formula One car
    with variable parameters", Vehicle System Dynamics 52 (2014): m = 660 kg,
    Iz = 450 kg m^2, a = 1.8 m, b = 1.6 m, h = 0.30 m, track 1.46 m, A = 1.5 m^2, cd = 0.9,
    cl = 3.0 (aero balance 0.45 front).  Engine: a 2.4 l V8 of the thesis' era,
    about 290 N m, up to 19000 rpm (537 kW there, its peak power); 7 gears.  Tyres: slicks
    with peak friction about 1.7 and high slip stiffness.  Inertias: wheels 0.7-0.9 kg m^2,
    small flywheel.
    """
    return VehicleParams(
        name="f1",
        chassis=Chassis(m=660.0, J=450.0, a1=1.8, a2=1.6, t1=1.46, t2=1.46, h=0.30,
                        d1=0.03, d2=0.05, k_phi1=150000.0, k_phi2=110000.0),
        tyres=Tyres(
            front=TyreParams(radius=0.33, q1=-6.0e-5, q2=1.85, q3=60000.0, q4=4000.0, C=1.5),
            rear=TyreParams(radius=0.33, q1=-6.0e-5, q2=1.85, q3=75000.0, q4=4500.0, C=1.5),
        ),
        aero=Aero(S=1.5, cx=0.9, cz=3.0, balance=0.45),
        driveline=Driveline(
            engine_speed=tuple(x * RPM for x in (5000, 8000, 11000, 14000, 17000, 19000)),
            engine_torque=(180.0, 230.0, 270.0, 290.0, 285.0, 270.0),
            drag_torque0=20.0, drag_coeff=0.02, idle_speed=4000 * RPM, rev_limit=19000 * RPM,
            gear_ratios=(3.2, 2.55, 2.15, 1.85, 1.62, 1.45, 1.32), final_drive=6.0,
            Je=0.04, Jc=0.05, Ja=0.9, Jw=0.7,
        ),
        differential=Differential(ld=0.08, hd=0.04, ks=0.044, kc=0.04, p_max=15000.0),
        brakes=Brakes(max_torque=10000.0, front_bias=0.58),
    )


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
