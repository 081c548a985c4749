"""``lsdiff-handling``: steady-state handling analysis from the command line.

Examples::

    lsdiff-handling coefficients --preset compact
    lsdiff-handling surface --preset compact --out surface.png --json surface.json
    lsdiff-handling curves --preset compact --manoeuvre speed --values 10,20,30,40 \\
        --out curves.png --csv curves.csv
    lsdiff-handling uv --preset compact --out uv.png

Angles on the command line are in degrees, accelerations in g, speeds in m/s, radii in m.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..validation import check_min_max
from ..vehicle.params import G_ACC, VehicleParams
from ..vehicle.presets import PRESETS, get_preset
from .handling import handling_curve, handling_surface, handling_surfaces_uv, progress_bar
from .steady_state import REASONS, linear_coefficients


def _floats(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers (e.g. 10,20,30)") from None
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected finite numbers")
    return values


def _positive_int(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if n < 2:
        raise argparse.ArgumentTypeError(f"{n}: expected at least 2 grid points")
    return n


def _load_params(args: argparse.Namespace) -> VehicleParams:
    if args.params is not None:
        from ..vehicle.io import load_params

        return load_params(args.params)
    return get_preset(args.preset)


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="compact", choices=PRESETS, help="vehicle preset")
    p.add_argument("--params", type=Path, default=None,
                   help="vehicle TOML file (overrides --preset)")
    p.add_argument("--diff", default="locked", choices=("locked", "open"),
                   help="rear differential (default: locked)")
    p.add_argument("--tyres", default="nonlinear", choices=("nonlinear", "linear"),
                   help="nonlinear: each tyre's own force law (the Magic Formula [1.27] "
                        "unless the parameter file says otherwise), or linear [1.30] tyres")
    p.add_argument("--slips", default=None, choices=("exact", "linearised"),
                   help="tyre slips [1.20, 1.21] or [1.24]; default: linearised with linear "
                        "tyres, exact with the Magic Formula")
    p.add_argument("--mu", type=float, default=1.0, help="road friction scale")
    p.add_argument("--out", type=Path, default=None, help="write a PNG figure here")
    p.add_argument("--csv", type=Path, default=None, help="write the numbers as CSV")
    p.add_argument("--json", type=Path, default=None, help="write the numbers as JSON")
    p.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``lsdiff-handling``."""
    parser = argparse.ArgumentParser(
        prog="lsdiff-handling",
        description="Steady-state handling of a car with a locked or open differential "
                    "(Greco 2007, chapters 1-3): handling diagrams, handling surfaces, "
                    "understeer gradients.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("coefficients", help="linear handling coefficients K0, G, F [1.53]")
    p.add_argument("--preset", default="compact", choices=PRESETS)
    p.add_argument("--params", type=Path, default=None)
    p.add_argument("--json", type=Path, default=None)

    p = sub.add_parser("curves", help="handling diagrams of one manoeuvre family [Ch. 1]")
    _add_common(p)
    p.add_argument("--manoeuvre", required=True, choices=("speed", "steer", "radius"),
                   help="constant speed (m/s), steer (deg) or radius (m)")
    p.add_argument("--values", type=_floats, required=True,
                   help="comma-separated manoeuvre constants, e.g. 10,20,30,40")
    p.add_argument("--ay-max", type=float, default=0.9, help="largest ay, g (default 0.9)")
    p.add_argument("--n", type=_positive_int, default=60, help="points per curve")
    p.add_argument("--compare-linear", action="store_true",
                   help="also draw linear-tyre curves, dashed (Figs. 1.13-1.15)")

    p = sub.add_parser("surface", help="handling surface H(ay, s) and its gradient w [Ch. 2]")
    _add_common(p)
    p.add_argument("--ay-max", type=float, default=0.9, help="largest ay, g")
    p.add_argument("--s-max", type=float, default=0.25, help="largest s = l/R")
    p.add_argument("--n-ay", type=_positive_int, default=40, help="grid points along ay")
    p.add_argument("--n-s", type=_positive_int, default=40, help="grid points along s")

    p = sub.add_parser("uv", help="handling surfaces A(u, delta), Y(u, delta) [Ch. 3]")
    _add_common(p)
    p.add_argument("--u", type=_floats, default=[8.0, 40.0], help="speed range min,max m/s")
    p.add_argument("--delta", type=_floats, default=[0.2, 6.0],
                   help="steer range min,max, deg")
    p.add_argument("--n-u", type=_positive_int, default=40)
    p.add_argument("--n-delta", type=_positive_int, default=40)
    return parser



def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    print(f"wrote {path}")


def _write_json(path: Path, data: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    print(f"wrote {path}")


def _cmd_coefficients(args: argparse.Namespace) -> int:
    coef = linear_coefficients(_load_params(args))
    print(f"K0 = {coef['K0']:.5f} s^2/m ({coef['K0_deg_per_g']:.3f} deg/g)")
    print(f"G  = {coef['G']:.5f} s^2/m")
    print(f"F  = {coef['F']:.4f} m")
    print(f"C1 = {coef['C1']:.0f} N/rad, C2 = {coef['C2']:.0f} N/rad per tyre, "
          f"k2 = {coef['k2']:.3f} /rad")
    if args.json:
        _write_json(args.json, coef)
    return 0


def _cmd_curves(args: argparse.Namespace) -> int:
    params = _load_params(args)
    if not 0 < args.ay_max < 3:
        raise ValueError(f"--ay-max {args.ay_max}: expected (0, 3) g")
    ay = np.linspace(args.ay_max / args.n, args.ay_max, args.n) * G_ACC
    scale = math.pi / 180.0 if args.manoeuvre == "steer" else 1.0
    curves, refs = [], []
    for v in progress_bar(args.values, len(args.values), not args.no_progress, "curves",
                          unit="curve"):
        curves.append(handling_curve(params, args.manoeuvre, v * scale, ay,
                                     differential=args.diff, tyres=args.tyres,
                                     slips=args.slips, mu=args.mu))
        if args.compare_linear:
            refs.append(handling_curve(params, args.manoeuvre, v * scale, ay,
                                       differential=args.diff, tyres="linear",
                                       slips=args.slips, mu=args.mu))
    unit = {"speed": "m/s", "steer": "deg", "radius": "m"}[args.manoeuvre]
    print(f"constant {args.manoeuvre}, {args.diff} differential, {args.tyres} tyres, "
          f"{curves[0].slips} slips")
    print(f"{'value':>8s} {unit:>4s} {'solved':>7s} {'ay_max/g':>9s} {'H(0.3g) deg':>12s} "
          f"{'Km(0.3g) deg/g':>15s}")
    rows = []
    for v, c in zip(args.values, curves, strict=True):
        ok = c.valid
        g03 = 0.3 * G_ACC
        h03 = np.interp(g03, c.ay[ok], c.H[ok]) if ok.sum() > 1 else math.nan
        km = np.gradient(c.H[ok], c.ay[ok]) if ok.sum() > 2 else np.array([math.nan])
        km03 = np.interp(g03, c.ay[ok], km) if ok.sum() > 2 else math.nan
        top = c.ay[ok].max() / G_ACC if ok.any() else math.nan
        print(f"{v:8g}      {int(ok.sum()):4d}/{c.ay.size:<3d} {top:9.3f} "
              f"{math.degrees(h03):12.4f} {math.degrees(km03) * G_ACC:15.4f}")
        for k in range(c.ay.size):
            rows.append([args.manoeuvre, v, c.ay[k], c.H[k], c.delta[k], c.u[k], c.chi[k],
                         c.Mz2[k], c.s[k], bool(c.valid[k]), REASONS[int(c.reason[k])]])
    if args.csv:
        _write_csv(args.csv, ["manoeuvre", f"value_{unit.replace('/', '_per_')}", "ay_m_s2",
                              "H_rad", "delta_rad", "u_m_s", "chi", "Mz2_Nm", "s", "valid",
                              "reason"], rows)
    if args.json:
        _write_json(args.json, [c.to_dict() for c in curves])
    if args.out:
        from .plots import plot_handling_diagram, save_figure

        fig = plot_handling_diagram(curves, reference=refs or None)
        print(f"wrote {save_figure(fig, args.out)}")
    return 0


def _cmd_surface(args: argparse.Namespace) -> int:
    params = _load_params(args)
    if not (0 < args.ay_max < 3 and 0 < args.s_max < 2):
        raise ValueError(f"--ay-max {args.ay_max} g / --s-max "
                         f"{args.s_max}: expected 0 < ay-max < 3 and 0 < s-max < 2")
    ay = np.linspace(args.ay_max / args.n_ay, args.ay_max, args.n_ay) * G_ACC
    s = np.linspace(args.s_max / args.n_s, args.s_max, args.n_s)
    t0 = time.perf_counter()
    surf = handling_surface(params, ay, s, differential=args.diff, tyres=args.tyres,
                            slips=args.slips, mu=args.mu, progress=not args.no_progress)
    dt = time.perf_counter() - t0
    print(f"handling surface {args.n_ay} x {args.n_s}: {int(surf.valid.sum())} of "
          f"{surf.valid.size} points with a steady state, {dt:.2f} s")
    codes, counts = np.unique(surf.reason, return_counts=True)
    for c, n in zip(codes, counts, strict=True):
        print(f"  {n:5d}  {REASONS[int(c)]}")
    if args.csv:
        rows = []
        for i in range(ay.size):
            for j in range(s.size):
                rows.append([ay[i], s[j], surf.H[i, j], surf.w[i, j, 0], surf.w[i, j, 1],
                             surf.delta[i, j], surf.u[i, j], surf.chi[i, j], surf.Mz2[i, j],
                             bool(surf.valid[i, j]), REASONS[int(surf.reason[i, j])]])
        _write_csv(args.csv, ["ay_m_s2", "s", "H_rad", "w_ay_s2_m", "w_s", "delta_rad",
                              "u_m_s", "chi", "Mz2_Nm", "valid", "reason"], rows)
    if args.json:
        _write_json(args.json, surf.to_dict())
    if args.out:
        from .plots import plot_handling_surface, save_figure

        print(f"wrote {save_figure(plot_handling_surface(surf), args.out)}")
    return 0


def _cmd_uv(args: argparse.Namespace) -> int:
    params = _load_params(args)
    u0, u1 = check_min_max("--u", args.u, 0.0)
    d0, d1 = check_min_max("--delta", args.delta, 0.0)
    u = np.linspace(u0, u1, args.n_u)
    delta = np.radians(np.linspace(d0, d1, args.n_delta))
    uv = handling_surfaces_uv(params, u, delta, differential=args.diff, tyres=args.tyres,
                              slips=args.slips, mu=args.mu, progress=not args.no_progress)
    print(f"surfaces A, Y {args.n_u} x {args.n_delta}: {int(uv.valid.sum())} of "
          f"{uv.valid.size} points with a steady state")
    par = uv.parallelism()
    if np.isfinite(par).any():
        print(f"  |sin(e, f)|: median {np.nanmedian(par):.2e}, max {np.nanmax(par):.2e} "
              "(0 = manoeuvre-independent Km [3.21])")
    if args.csv:
        rows = []
        for i in range(u.size):
            for j in range(delta.size):
                rows.append([u[i], delta[j], uv.A[i, j], uv.Y[i, j], *uv.e[i, j],
                             *uv.f[i, j], bool(uv.valid[i, j]), REASONS[int(uv.reason[i, j])]])
        _write_csv(args.csv, ["u_m_s", "delta_rad", "A_rad", "Y_m_s2", "e_u", "e_delta",
                              "f_u", "f_delta", "valid", "reason"], rows)
    if args.json:
        _write_json(args.json, uv.to_dict())
    if args.out:
        from .plots import plot_uv_surfaces, save_figure

        print(f"wrote {save_figure(plot_uv_surfaces(uv), args.out)}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``lsdiff-handling``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "out", None) is not None:
        import matplotlib

        matplotlib.use("Agg")  # files only: no display needed
    commands = {"coefficients": _cmd_coefficients, "curves": _cmd_curves,
                "surface": _cmd_surface, "uv": _cmd_uv}
    try:
        return commands[args.command](args)
    except (ValueError, OSError) as exc:  # bad values or files: a usage error, no traceback
        parser.error(str(exc))


if __name__ == "__main__":
    sys.exit(main())
