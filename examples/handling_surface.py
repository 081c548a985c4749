"""Draw the chapter 1-3 figures for the ``compact`` car: handling diagrams of the three
manoeuvre families (linear tyres dashed, Figs. 1.13-1.15), the handling surface H(ay, s)
with its w arrows (Figs. 2.1, 2.2) and the A, Y maps (Fig. 3.2).

Usage: ``python examples/handling_surface.py [OUT_DIR]`` (default ``out/handling_figures``,
a folder git ignores).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from lsdiff_env import get_preset  # noqa: E402
from lsdiff_env.analysis import (  # noqa: E402
    handling_curve,
    handling_surface,
    handling_surfaces_uv,
    linear_coefficients,
)
from lsdiff_env.analysis.plots import (  # noqa: E402
    plot_handling_diagram,
    plot_handling_surface,
    plot_uv_surfaces,
    save_figure,
)
from lsdiff_env.vehicle.params import G_ACC  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", type=Path, default=Path("out/handling_figures"),
                    help="folder for the PNG figures (default: out/handling_figures)")
    out = ap.parse_args(argv).out
    if out.exists() and not out.is_dir():
        ap.error(f"OUT_DIR {str(out)!r} exists and is not a folder")
    params = get_preset("compact")
    coef = linear_coefficients(params)
    print(f"compact: K0 = {coef['K0']:.5f} s^2/m, G = {coef['G']:.4f} s^2/m, F = {coef['F']:.3f} m")
    ay = np.linspace(0.01, 0.9, 80) * G_ACC
    families = {"speed": (10.0, 20.0, 30.0, 40.0),
                "steer": tuple(np.radians((2.0, 4.0, 10.0, 15.0))),
                "radius": (15.0, 40.0, 60.0, 100.0)}
    for manoeuvre, values in families.items():
        nl = [handling_curve(params, manoeuvre, v, ay) for v in values]
        lin = [handling_curve(params, manoeuvre, v, ay, tyres="linear") for v in values]
        fig = plot_handling_diagram(nl, reference=lin)
        print(f"wrote {save_figure(fig, out / f'{manoeuvre}.png')}")
    surf = handling_surface(params, np.linspace(0.02, 0.9, 40) * G_ACC,
                            np.linspace(0.005, 0.25, 40))
    print(f"wrote {save_figure(plot_handling_surface(surf), out / 'surface.png')}")
    for diff in ("locked", "open"):
        uv = handling_surfaces_uv(params, np.linspace(8.0, 40.0, 40),
                                  np.radians(np.linspace(0.2, 6.0, 40)), differential=diff)
        print(f"wrote {save_figure(plot_uv_surfaces(uv), out / f'uv_{diff}.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
