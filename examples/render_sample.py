"""Draw a sample frame of the renderer and save it as a PNG.

A synthetic 90-degree left-hand corner (50 m straight, arc of radius 40 m, 50 m
straight, 8 m wide road) with the car mid-corner, drifting with the rear wheels sliding.

Usage::

    python examples/render_sample.py [OUTPUT.png]   # default out/render_sample.png

(``out/`` is ignored by git; ``docs/render_sample.png`` is the committed copy.)
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from lsdiff_env.envs.render import Renderer, TrackDrawing

RADIUS = 40.0  # corner radius [m]
STRAIGHT = 50.0  # length of each straight [m]
HALF_WIDTH = 4.0  # half road width [m]


def corner_centreline(step: float = 1.0) -> np.ndarray:
    """Centreline of the corner: +x straight, left arc, +y straight, shape (n, 2) [m]."""
    entry = np.stack([np.arange(0.0, STRAIGHT, step), np.zeros(int(STRAIGHT / step))], axis=1)
    a = np.linspace(-0.5 * math.pi, 0.0, int(0.5 * math.pi * RADIUS / step) + 1)
    arc = np.stack([STRAIGHT + RADIUS * np.cos(a), RADIUS + RADIUS * np.sin(a)], axis=1)
    y_exit = np.arange(RADIUS + step, RADIUS + STRAIGHT + 0.5 * step, step)
    exit_ = np.stack([np.full_like(y_exit, STRAIGHT + RADIUS), y_exit], axis=1)
    return np.vstack([entry, arc, exit_])


def sample_frame() -> dict:
    """A frame mid-corner: 45 degrees into the arc, 7 degrees of drift, rears sliding."""
    theta = -0.25 * math.pi  # position on the arc [rad]
    r = RADIUS + 1.2  # drifted slightly wide [m]
    x = STRAIGHT + r * math.cos(theta)
    y = RADIUS + r * math.sin(theta)
    psi = theta + 0.5 * math.pi + math.radians(7.0)  # tangent + drift angle [rad]
    # Trace: along the entry straight, then drifting out to r on the arc.
    xs = np.arange(0.0, STRAIGHT, 0.5)
    t1 = np.stack([xs, np.zeros_like(xs)], axis=1)
    a = np.linspace(-0.5 * math.pi, theta, 60)
    rr = RADIUS + 1.2 * np.sin(np.linspace(0.0, 0.5 * math.pi, 60))
    t2 = np.stack([STRAIGHT + rr * np.cos(a), RADIUS + rr * np.sin(a)], axis=1)
    return {
        "x": x,
        "y": y,
        "psi": psi,
        "steer": math.radians(-4.0),  # a little counter-steer [rad]
        "wheel_slip": [0.03, 0.08, 0.32, 0.17],  # FL, FR, RL, RR [-]
        "trace": np.vstack([t1, t2]),
        "hud": {
            "speed": "16.8 m/s (60 km/h)",
            "gear": "3",
            "p": "0.58",
            "|Tf|/Tf_max": "0.71",
            "diff": "active (locking)",
            "throttle/brake": "0.65 / 0.00",
            "steer": "-4.0 deg",
        },
        "car_length": 4.4,
        "car_width": 1.8,
        "wheelbase": 2.6,
    }


def render(out: str) -> None:
    """Render the sample frame, time draw() and save the PNG to ``out``."""
    centre = corner_centreline()
    top = (STRAIGHT + RADIUS, RADIUS + STRAIGHT)
    drawing = TrackDrawing(
        centre_xy=centre,
        half_width=HALF_WIDTH,
        exit_line=((top[0] - HALF_WIDTH, top[1]), (top[0] + HALF_WIDTH, top[1])),
    )
    renderer = Renderer(drawing, 600, 600)
    import pygame  # after Renderer(), which hides pygame's greeting

    frame = sample_frame()
    image = renderer.draw(frame)
    n = 200
    t0 = time.perf_counter()
    for _ in range(n):
        renderer.draw(frame)
    ms = (time.perf_counter() - t0) / n * 1e3
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    h, w, _ = image.shape
    pygame.image.save(pygame.image.frombuffer(image, (w, h), "RGB"), out)
    renderer.close()
    print(f"wrote {out} ({w} x {h} px); draw() {ms:.2f} ms per frame (mean of {n})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", nargs="?", default="out/render_sample.png",
                    help="PNG to write (default out/render_sample.png, ignored by git)")
    args = ap.parse_args(argv)
    if not args.out.lower().endswith(".png"):
        ap.error(f"OUTPUT {args.out!r}: expected a .png file name")
    render(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
