"""The thesis' dynamic test (section 4.6, Figs. 4.9-4.12) on the ``f1`` preset.

A left steering-wheel step at t = 1.5 s in power-on conditions, with the clutch force p
scheduled so that the differential goes locked -> slipping -> open -> locked:

* p = p_max until 4 s (locked: W21 = W22, |Tf| <= ks p, Fx21 > Fx22);
* from 4 s p falls linearly from 8 % of p_max to zero at 8 s (slipping: W21 < W22,
  |Tf| = kc p);
* p = 0 from 8 s to 11 s (open: Fx21 ~ Fx22, W22 - W21 grows);
* p = p_max again from 11 s (locked again).

The thesis' figures carry no numbers, so the steering-wheel angle (0.2 rad, steering ratio
10), the throttle (0.3) and the start speed (30 m/s) are ours.

Run ``python examples/step_steer.py`` to write the four figures as PNG to ``out/step_steer``
(``--out docs/step_steer`` regenerates the committed copies).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import lsdiff_env
from lsdiff_env import Inputs, Telemetry, VehicleParams

STEP_TIME = 1.5  # s
STEERING_WHEEL_ANGLE = 0.2  # rad
STEERING_RATIO = 10.0
THROTTLE = 0.3
START_SPEED = 30.0  # m/s
T_END = 14.0  # s


def clutch_force(t: float, p_max: float) -> float:
    """The p schedule of the manoeuvre, N."""
    if t < 4.0:
        return p_max
    if t < 8.0:
        return 0.08 * p_max * (8.0 - t) / 4.0
    if t < 11.0:
        return 0.0
    return p_max


def run(params: VehicleParams | None = None) -> Telemetry:
    """Simulate the manoeuvre and return its telemetry (default vehicle: ``f1``)."""
    params = params or lsdiff_env.get_preset("f1")
    p_max = params.differential.p_max

    def inputs(t: float) -> Inputs:
        steer = STEERING_WHEEL_ANGLE / STEERING_RATIO if t >= STEP_TIME else 0.0
        return Inputs(steer=steer, throttle=THROTTLE, p=clutch_force(t, p_max))

    return lsdiff_env.simulate(params, inputs, T_END, initial_speed=START_SPEED)


def plot(tel: Telemetry, out: Path) -> list[Path]:
    """Draw Figs. 4.9-4.12 to ``out`` and return the file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    figures = [
        ("fig4_9_friction_torque.png", "Fig. 4.9: clutch torque |Tf| and its limit",
         [(abs(tel.Tf), "|Tf|"), (tel.Tf_max, "Tf_max")], "N m", None),
        ("fig4_10_drive_forces.png", "Fig. 4.10: rear longitudinal forces",
         [(tel.Fx[:, 2], "Fx21 (inner)"), (tel.Fx[:, 3], "Fx22 (outer)")], "N", None),
        ("fig4_11_wheel_speeds.png", "Fig. 4.11: rear wheel speeds",
         [(tel.omega[:, 2], "W21 (inner)"), (tel.omega[:, 3], "W22 (outer)")], "rad/s", None),
        ("fig4_12_wheel_speeds_zoom.png", "Fig. 4.12: rear wheel speeds, zoom on 4-12 s",
         [(tel.omega[:, 3] - tel.omega[:, 2], "W22 - W21")], "rad/s", (4.0, 12.0)),
    ]
    paths = []
    for name, title, curves, unit, xlim in figures:
        fig, ax = plt.subplots(figsize=(7, 3.5))
        for values, label in curves:
            ax.plot(tel.t, values, label=label)
        for t in (STEP_TIME, 4.0, 8.0, 11.0):
            ax.axvline(t, color="0.8", lw=0.8, zorder=0)
        ax.set(title=title, xlabel="t [s]", ylabel=unit)
        if xlim:
            ax.set_xlim(*xlim)
        ax.legend(loc="best")
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        paths.append(out / name)
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/step_steer"),
                        help="folder for the PNG figures (default: out/step_steer, ignored "
                             "by git)")
    parser.add_argument("--preset", default="f1", choices=lsdiff_env.PRESETS,
                        help="vehicle preset (default: f1, the thesis' car)")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {str(args.out)!r} exists and is not a folder")
    tel = run(lsdiff_env.get_preset(args.preset))
    for path in plot(tel, args.out):
        print(path)
    print(f"differential mode switches: {tel.mode_switches}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
