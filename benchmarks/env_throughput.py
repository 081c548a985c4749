"""Environment throughput: ``gym.make`` single-env steps/s and native vector-env steps/s.

``env_throughput()`` is the function ``benchmarks/throughput.py`` calls; run alone::

    python benchmarks/env_throughput.py [--steps 20000] [--sizes 64,1024]

Everything runs as in training: 50 Hz control, 20 physics substeps of 1 ms, the driver
model, observation, reward and termination inside the compiled kernel, autoreset on.
Prints a table and one JSON line (``{"env_throughput": {...}}``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import lsdiff_env  # noqa: F401 - registers the ids


def single_env_steps_per_s(steps: int = 20_000, env_id: str = "LSDiffCorner-v0") -> float:
    """Steps/s of ``gym.make(env_id)`` (all default wrappers) with a constant action."""
    env = gym.make(env_id)
    env.reset(seed=0)
    action = np.zeros(1, np.float32)
    for _ in range(200):  # warm-up (compilation is cached, this fills caches)
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def vector_env_steps_per_s(num_envs: int, steps: int = 20_000,
                           env_id: str = "LSDiffCorner-v0") -> float:
    """Env-steps/s (lanes x steps / s) of ``gym.make_vec`` with the native vector env."""
    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    actions = np.zeros((num_envs, 1), np.float32)
    for _ in range(20):
        venv.step(actions)
    n_calls = max(steps // num_envs, 20)
    t0 = time.perf_counter()
    for _ in range(n_calls):
        venv.step(actions)
    return n_calls * num_envs / (time.perf_counter() - t0)


def env_throughput(steps: int = 20_000, sizes: Sequence[int] = (64, 1024)) -> dict[str, float]:
    """Measure and print the env figures; return them (steps/s)."""
    res = {"single_env_steps_per_s": single_env_steps_per_s(steps)}
    for n in sizes:
        res[f"vector_env_{n}_steps_per_s"] = vector_env_steps_per_s(n, max(steps, 20 * n))
    try:
        import numba

        threads = numba.get_num_threads()
    except ImportError:  # pragma: no cover
        threads = 1
    print(f"environment throughput (50 Hz control, 1 ms physics; {os.cpu_count()} CPUs, "
          f"{threads} numba threads)")
    print("| environment | steps/s |\n|---|---|")
    print(f"| gym.make single env | {res['single_env_steps_per_s']:.3g} |")
    for n in sizes:
        print(f"| native vector env, N = {n} | {res[f'vector_env_{n}_steps_per_s']:.3g} |")
    print(json.dumps({"env_throughput": {k: round(v, 1) for k, v in res.items()}}))
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20_000, help="steps per measurement")
    ap.add_argument("--sizes", default="64,1024", help="vector sizes, comma-separated")
    args = ap.parse_args(argv)
    try:
        sizes = [int(x) for x in args.sizes.split(",") if x]
    except ValueError:
        ap.error(f"--sizes {args.sizes!r}: expected comma-separated integers")
    if args.steps < 1 or any(n < 1 for n in sizes):
        ap.error("--steps and --sizes must be positive")
    env_throughput(args.steps, sizes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
