"""Time a 40 x 40 handling surface H(ay, s) with Magic Formula tyres (target: <= 1 s).

Usage: ``python benchmarks/handling_surface.py [--n 40] [--repeat 5] [--diff locked]``.
Prints the best and median wall time of ``repeat`` runs (after one warm-up run that loads
the numba cache), the time per point, and one JSON line.  The timed call includes the
gradient w at every point (implicit-function theorem).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

from lsdiff_env import get_preset
from lsdiff_env.analysis import handling_surface
from lsdiff_env.vehicle import PRESETS
from lsdiff_env.vehicle.params import G_ACC


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40,
                        help="grid points per axis, >= 2 (default: %(default)s)")
    parser.add_argument("--repeat", type=int, default=5,
                        help="timed runs after the warm-up, >= 1 (default: %(default)s)")
    parser.add_argument("--preset", default="compact", choices=PRESETS,
                        help="vehicle preset (default: %(default)s)")
    parser.add_argument("--diff", default="locked", choices=("locked", "open"),
                        help="differential (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.n < 2 or args.repeat < 1:
        parser.error(f"--n {args.n} --repeat {args.repeat}: expected n >= 2 and repeat >= 1")
    params = get_preset(args.preset)
    ay = np.linspace(0.02, 0.9, args.n) * G_ACC
    s = np.linspace(0.005, 0.25, args.n)
    t0 = time.perf_counter()
    handling_surface(params, ay, s, differential=args.diff)  # warm-up: JIT cache load
    warm = time.perf_counter() - t0
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        surf = handling_surface(params, ay, s, differential=args.diff)
        times.append(time.perf_counter() - t0)
    best, med = min(times), statistics.median(times)
    n_pts = args.n * args.n
    print(f"{args.n} x {args.n} Magic Formula handling surface ({args.diff}, {args.preset}): "
          f"best {best:.3f} s, median {med:.3f} s ({1e3 * med / n_pts:.3f} ms/point), "
          f"{int(surf.valid.sum())} of {n_pts} points solved; first call {warm:.2f} s")
    print(json.dumps({"benchmark": "handling_surface", "n": args.n, "preset": args.preset,
                      "differential": args.diff, "best_s": round(best, 4),
                      "median_s": round(med, 4), "ms_per_point": round(1e3 * med / n_pts, 4),
                      "solved": int(surf.valid.sum()), "points": n_pts,
                      "first_call_s": round(warm, 3), "cpus": os.cpu_count(),
                      "python": platform.python_version(), "target_s": 1.0,
                      "pass": med <= 1.0}))


if __name__ == "__main__":
    main()
