"""Rendering speed: ``render()`` of ``gym.make(..., render_mode="rgb_array")`` beside ``step()``.

Steps one episode of the flagship with a constant clutch command and renders a frame after
every step; prints the median time of a frame and of a step (ms), their ratio measured in
this one run (these machines are noisy), frames/s, and one JSON line
(``{"render_speed": {...}}``). Needs pygame (``pip install -e ".[render]"``).

    python benchmarks/render_speed.py [--steps 300]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

import lsdiff_env  # noqa: F401 - registers the ids


def render_speed(steps: int = 300, seed: int = 0) -> dict[str, float]:
    """Median milliseconds per ``step()`` and per ``render()`` over ``steps`` steps
    (resetting when an episode ends), and the frame's height and width in pixels."""
    env = gym.make("LSDiffCorner-v0", render_mode="rgb_array")
    env.reset(seed=seed)
    action = np.zeros(1, np.float32)
    env.render()  # the first frame draws the static road
    step_s, render_s = [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(action)
        t1 = time.perf_counter()
        frame = env.render()
        t2 = time.perf_counter()
        step_s.append(t1 - t0)
        render_s.append(t2 - t1)
        if term or trunc:
            env.reset()
    env.close()
    return {"step_ms": 1e3 * statistics.median(step_s),
            "render_ms": 1e3 * statistics.median(render_s),
            "height": float(frame.shape[0]), "width": float(frame.shape[1])}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="steps (and frames) to time")
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error(f"--steps {args.steps}: expected at least 1")
    try:
        res = render_speed(args.steps)
    except (ImportError, gym.error.DependencyNotInstalled) as exc:  # pygame missing
        print(f"render_speed.py: {exc}", file=sys.stderr)
        return 1
    ratio = res["render_ms"] / res["step_ms"]
    print(f"| {res['width']:.0f} x {res['height']:.0f} px | median ms | per second |\n"
          f"|---|---|---|\n"
          f"| step() | {res['step_ms']:.3f} | {1e3 / res['step_ms']:.0f} |\n"
          f"| render() | {res['render_ms']:.3f} | {1e3 / res['render_ms']:.0f} |\n"
          f"render / step: {ratio:.1f}x")
    print(json.dumps({"render_speed": {**{k: round(v, 4) for k, v in res.items()},
                                       "render_over_step": round(ratio, 2),
                                       "steps": args.steps}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
