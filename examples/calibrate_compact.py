"""Re-derive the ``compact`` preset's tyre coefficients from the thesis' handling numbers.

The thesis (Greco 2007, section 1.4, after eq. 1.54) gives, for its compact rear-wheel-drive
passenger car, only the linear-tyre handling coefficients

    K0 = 0.00333 s^2/m (1.87 deg/g),  G = -0.0163 s^2/m,  F = 0.519 m      [1.53, 1.54]

and no chassis or tyre data.  This script shows how the preset
(``lsdiff_env/vehicle/cars/compact.toml``) was built:

1. Chassis: plausible values for a current C-segment car (VW Golf / BMW 1-series class):
   1250 kg, wheelbase 2.60 m with 53 % of the weight on the front axle, tracks 1.52 m /
   1.50 m, G 0.55 m high, roll centres 0.05 m / 0.10 m, 60 % of the roll stiffness at the
   front, yaw inertia m k^2 with k about 1.27 m.
2. Tyres: the Magic Formula's friction q1, q2 (peak mu about 1.0), shape C = 1.5 and the
   front q4 are typical passenger-car values.  The remaining three coefficients, front q3
   and rear q3, q4, are solved so that the linear coefficients of
   :func:`lsdiff_env.analysis.linear_coefficients` hit the targets exactly:
   F fixes the stiffness ratio C2/C1 = 4 l F / t2^2 - 1, K0 then fixes C1, and G fixes the
   rear load sensitivity k2/C2 and so q4 of the rear tyre [1.30].
3. The solved values are rounded (q3 to 10 N, q4 to 10 N) for the preset.

Run ``python examples/calibrate_compact.py`` to print the solution, the rounded preset
values, the coefficients they give and the preset's own, and a plausibility table (per-tyre
cornering stiffness over load, per rad).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np
from scipy.optimize import root

from lsdiff_env.analysis import linear_coefficients
from lsdiff_env.vehicle.params import Chassis, TyreParams, Tyres
from lsdiff_env.vehicle.presets import compact

TARGETS = {"K0": 0.00333, "G": -0.0163, "F": 0.519}

CHASSIS = Chassis(m=1250.0, J=2000.0, a1=1.22, a2=1.38, t1=1.52, t2=1.50, h=0.55,
                  d1=0.05, d2=0.10, k_phi1=48000.0, k_phi2=32000.0)
FRONT_Q4 = 5000.0  # N, front load-stiffness knee (chosen)
FRIC = {"q1": -2.5e-5, "q2": 1.10, "C": 1.5}  # peak mu ~ 1.0 at 3-4 kN (chosen)
GUESS = (50000.0, 60000.0, 4000.0)  # front q3, rear q3, rear q4 (N)


def with_tyres(q3f: float, q3r: float, q4r: float):
    """The compact preset with this chassis and these free tyre coefficients."""
    base = compact()
    radius = base.tyres.front.radius
    tyres = Tyres(front=TyreParams(radius=radius, q3=q3f, q4=FRONT_Q4, **FRIC),
                  rear=TyreParams(radius=base.tyres.rear.radius, q3=q3r, q4=q4r, **FRIC))
    return dataclasses.replace(base, chassis=CHASSIS, tyres=tyres)


def solve() -> tuple[float, float, float]:
    """Front q3, rear q3, rear q4 (N) that give K0, G, F exactly."""

    def mismatch(z: np.ndarray) -> list[float]:
        coef = linear_coefficients(with_tyres(*np.exp(z)))
        return [coef[k] / TARGETS[k] - 1.0 for k in ("K0", "G", "F")]

    sol = root(mismatch, np.log(GUESS), method="hybr")
    if not sol.success:
        raise RuntimeError(f"calibration did not converge: {sol.message}")
    return tuple(float(v) for v in np.exp(sol.x))


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(
        description="Re-derive the compact preset's tyre coefficients from the thesis' "
                    "K0, G, F; prints the solution and a plausibility table (writes no "
                    "file).").parse_args(argv)
    exact = solve()
    rounded = tuple(round(v, -1) for v in exact)
    print("solved  q3f, q3r, q4r (N):", ", ".join(f"{v:.1f}" for v in exact))
    print("rounded q3f, q3r, q4r (N):", ", ".join(f"{v:.0f}" for v in rounded))
    coef_rounded = linear_coefficients(with_tyres(*rounded))
    coef_preset = linear_coefficients(compact())
    print(f"{'':10s}{'target':>12s}{'rounded':>12s}{'preset':>12s}")
    for k, target in TARGETS.items():
        print(f"{k:10s}{target:12.5g}{coef_rounded[k]:12.5g}{coef_preset[k]:12.5g}")
    print(f"K0 = {coef_preset['K0_deg_per_g']:.3f} deg/g")
    f01, f02 = coef_preset["F01"], coef_preset["F02"]
    print(f"static loads: front {f01:.0f} N, rear {f02:.0f} N per tyre "
          f"({100 * f01 / (f01 + f02):.1f} % front)")
    print(f"C1/Fz1 = {coef_preset['C1'] / f01:.1f} /rad, C2/Fz2 = {coef_preset['C2'] / f02:.1f}"
          f" /rad, k2 = {coef_preset['k2']:.2f} /rad, B1 = {coef_preset['B1']:.3f}, "
          f"B2 = {coef_preset['B2']:.3f}")
    mu_f = compact().tyres.front.friction(f01)
    mu_r = compact().tyres.rear.friction(f02)
    print(f"peak friction at static load: front {mu_f:.3f}, rear {mu_r:.3f}")
    print(json.dumps({"solved": dict(zip(("q3f", "q3r", "q4r"), exact, strict=True)),
                      "rounded": dict(zip(("q3f", "q3r", "q4r"), rounded, strict=True)),
                      "preset": {k: coef_preset[k] for k in TARGETS},
                      "deviation_percent": {k: 100 * (coef_preset[k] / TARGETS[k] - 1)
                                            for k in TARGETS},
                      "max_abs_deviation_percent": max(
                          abs(100 * (coef_preset[k] / TARGETS[k] - 1)) for k in TARGETS)}))
    if not math.isclose(coef_preset["K0"], TARGETS["K0"], rel_tol=0.02):
        print("note: the preset is not calibrated to these targets "
              "(edit lsdiff_env/vehicle/cars/compact.toml)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
