"""Render one frame of LSDiffCorner-v0 on corner exit to a PNG (default out/frame.png).

    python examples/render_frame.py [--seed 3] [--p 1.0] [--out out/frame.png]

``--out docs/frame.png`` regenerates README's picture.

Drives one seeded episode at a constant clutch command until the driver is in the traction
phase (after the apex), then saves the top-down picture: road, trace, car with the wheels
coloured by slip, and the HUD.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import lsdiff_env  # noqa: F401 - registers the ids
from lsdiff_env.scenario import PHASES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=3, help="episode seed (default 3)")
    ap.add_argument("--p", type=float, default=0.0, help="clutch command p / p_max, 0..1")
    ap.add_argument("--after-apex", type=float, default=0.6,
                    help="seconds after the apex, >= 0 (default 0.6)")
    ap.add_argument("--out", type=Path, default=Path("out/frame.png"),
                    help="PNG to write (default out/frame.png, ignored by git)")
    args = ap.parse_args(argv)
    if not 0.0 <= args.p <= 1.0:
        ap.error(f"--p {args.p}: expected 0..1")
    if not 0.0 <= args.after_apex < 60.0:
        ap.error(f"--after-apex {args.after_apex}: expected 0 <= seconds < 60")
    if args.out.suffix.lower() != ".png":
        ap.error(f"--out {args.out}: expected a .png file name")
    env = gym.make("LSDiffCorner-v0", render_mode="rgb_array")
    env.reset(seed=args.seed)
    action = np.array([2.0 * args.p - 1.0], np.float32)
    t_traction = None
    dt = env.unwrapped.dt
    while True:
        _, _, term, trunc, info = env.step(action)
        if PHASES[info["phase"]] == "traction":
            t_traction = 0.0 if t_traction is None else t_traction + dt
        if term or trunc or (t_traction is not None and t_traction >= args.after_apex):
            break
    image = env.render()
    env.close()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    args.out.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(args.out, image)
    print(f"wrote {args.out} ({image.shape[1]} x {image.shape[0]} px)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
