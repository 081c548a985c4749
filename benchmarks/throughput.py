"""Throughput of the vehicle core (and, when present, of the environments).

Prints physics substeps per second for one car and for a batch of cars (all cores), the
time a fresh process needs to its first environment step (``gym.make`` + ``reset`` +
``step``) with a warm compile cache, next to a fresh process that imports gymnasium, numpy
and scipy and steps ``CartPole-v1`` (medians of alternating runs, and their ratio), and
one JSON line with every number.  Ratios measured in one run are what to compare; the
machines are noisy.  ``--cold`` also times a cold start (an empty compile cache): a fresh
process to its first environment step, which compiles what it needs and builds the native
module, and ``python -m lsdiff_env.precompile``, which compiles every kernel.

    python benchmarks/throughput.py            # N = 1 and N = 1024
    python benchmarks/throughput.py --batch 4096 --seconds 3 --cold
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import lsdiff_env
from lsdiff_env.vehicle.core import VehicleBatch
from lsdiff_env.vehicle.layout import INPUT

SUBSTEPS_PER_CALL = 20  # one 50 Hz control step of 1 ms physics steps

FIRST_STEP_SCRIPT = """
import time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import lsdiff_env
env = gym.make("LSDiffCorner-v0")
env.reset(seed=0)
env.step(np.zeros(1, np.float32))
print(time.perf_counter() - t0)
"""
CARTPOLE_SCRIPT = """
import time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import scipy
env = gym.make("CartPole-v1")
env.reset(seed=0)
env.step(0)
print(time.perf_counter() - t0)
"""


def substeps_per_second(n: int, seconds: float, preset: str) -> float:
    """Physics substeps per second (cars x steps) for a batch of ``n`` cars cornering."""
    params = lsdiff_env.get_preset(preset)
    cars = VehicleBatch(params, n)
    rng = np.random.default_rng(0)
    for i in range(n):
        cars.reset_car(i, 25.0, 3)
    cars.C[:, INPUT.steer] = rng.uniform(-0.03, 0.03, n)
    cars.C[:, INPUT.throttle] = rng.uniform(0.2, 0.8, n)
    cars.C[:, INPUT.p_cmd] = rng.uniform(0.0, 0.2, n) * params.differential.p_max
    for _ in range(8):  # compile / load from cache every kernel the thread choice tries
        cars.advance(SUBSTEPS_PER_CALL)
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for i in range(n):
            if cars.S[i, 0] > 45.0 or cars.S[i, 0] < 5.0:  # keep every car in a sane regime
                cars.reset_car(i, 25.0, 3)
        cars.advance(SUBSTEPS_PER_CALL)
        calls += 1
    return calls * n * SUBSTEPS_PER_CALL / elapsed


def _fresh_process_seconds(script: str, **env_vars: str) -> float:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), os.environ.get("PYTHONPATH", "")]),
        **env_vars}
    out = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True,
                         text=True, env=env)
    return float(out.stdout.strip().splitlines()[-1])


PRECOMPILE_SCRIPT = """
import time
t0 = time.perf_counter()
from lsdiff_env.precompile import precompile
precompile()
print(time.perf_counter() - t0)
"""


def cold_start_seconds() -> tuple[float, float]:
    """Seconds to the first env step, and for ``precompile``, each in a fresh process
    with an empty compile cache of its own."""
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        first = _fresh_process_seconds(FIRST_STEP_SCRIPT, NUMBA_CACHE_DIR=a)
        everything = _fresh_process_seconds(PRECOMPILE_SCRIPT, NUMBA_CACHE_DIR=b)
    return first, everything


def first_step_seconds(repeats: int = 5) -> tuple[float, float]:
    """Median seconds from a fresh interpreter's start to its first ``LSDiffCorner-v0``
    step (warm cache) and to its first ``CartPole-v1`` step, runs alternating."""
    _fresh_process_seconds(FIRST_STEP_SCRIPT)  # fills the compile cache if it is cold
    ours, cartpole = [], []
    for _ in range(repeats):
        ours.append(_fresh_process_seconds(FIRST_STEP_SCRIPT))
        cartpole.append(_fresh_process_seconds(CARTPOLE_SCRIPT))
    return statistics.median(ours), statistics.median(cartpole)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024, help="cars in the batched run")
    parser.add_argument("--seconds", type=float, default=2.0, help="time per measurement, s")
    parser.add_argument("--preset", default="sports", choices=lsdiff_env.PRESETS)
    parser.add_argument("--skip-env", action="store_true",
                        help="measure the vehicle core only, not the Gymnasium environments")
    parser.add_argument("--cold", action="store_true",
                        help="also time cold starts (empty compile cache; about a minute)")
    args = parser.parse_args()
    if args.batch < 1 or args.seconds <= 0:
        parser.error("--batch must be >= 1 and --seconds > 0")

    results: dict[str, float] = {}
    results["core_substeps_per_s_n1"] = substeps_per_second(1, args.seconds, args.preset)
    results[f"core_substeps_per_s_n{args.batch}"] = substeps_per_second(
        args.batch, args.seconds, args.preset)
    results["batch_over_single"] = (results[f"core_substeps_per_s_n{args.batch}"]
                                    / results["core_substeps_per_s_n1"])
    results["first_step_s_warm_cache"], results["cartpole_first_step_s"] = first_step_seconds()
    results["first_step_over_cartpole"] = (results["first_step_s_warm_cache"]
                                           / results["cartpole_first_step_s"])
    print(f"vehicle core, N = 1        : {results['core_substeps_per_s_n1']:12.3e} substeps/s")
    print(f"vehicle core, N = {args.batch:<8} : "
          f"{results[f'core_substeps_per_s_n{args.batch}']:12.3e} substeps/s "
          f"({results['batch_over_single']:.2f}x the single car)")
    print(f"fresh process to first env step: {results['first_step_s_warm_cache']:.2f} s "
          f"(warm cache; CartPole-v1 with gymnasium, numpy, scipy: "
          f"{results['cartpole_first_step_s']:.2f} s, ratio "
          f"{results['first_step_over_cartpole']:.1f})")
    if args.cold:
        results["cold_first_step_s"], results["cold_precompile_s"] = cold_start_seconds()
        print(f"cold cache: first env step after {results['cold_first_step_s']:.1f} s, "
              f"precompile of every kernel {results['cold_precompile_s']:.1f} s")

    env_benchmark = Path(__file__).with_name("env_throughput.py")
    if not args.skip_env and env_benchmark.exists():
        sys.path.insert(0, str(env_benchmark.parent))
        import env_throughput

        results.update(env_throughput.env_throughput())
        results["vector_1024_over_single_env"] = (results["vector_env_1024_steps_per_s"]
                                                / results["single_env_steps_per_s"])
    print(json.dumps({k: round(v, 4) for k, v in results.items()}))


if __name__ == "__main__":
    main()
