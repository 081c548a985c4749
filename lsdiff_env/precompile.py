"""Compile every kernel ahead of use and cache it: ``python -m lsdiff_env.precompile``.

For container images and CI: run once after installing (and after any edit of the
package), so that the first ``simulate``, ``steady_state`` or environment step of a later
process loads cached machine code instead of compiling (see README's Speed section).
Builds the native module too (:mod:`lsdiff_env.native`, retrying a build that failed
before).  Prints the cache folder and the time taken.

Each compile stage logs a start line (what, and about how long) and a done line (logger
``lsdiff_env``, see :mod:`lsdiff_env.vehicle._jit`); the command line shows them on stderr
unless the process has configured logging itself.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

log = logging.getLogger("lsdiff_env.precompile")  # also when run as __main__


def precompile() -> float:
    """Compile (or load from the cache) every kernel the package calls and build the
    native module; return seconds."""
    t0 = time.perf_counter()
    from . import native
    from .vehicle._jit import COMPILE_SECONDS

    log.info("compiling (or loading from the cache) every kernel: simulate, steady_state, the "
             "vehicle batch's and the environment's serial and parallel steps, the native "
             "module; %s with an empty cache, a few seconds with a full one", COMPILE_SECONDS)
    from .analysis.steady_state import steady_state
    from .envs.batch import CornerBatch
    from .envs.config import CornerConfig
    from .vehicle import Inputs, get_preset, simulate
    from .vehicle.core import PARALLEL_MIN_CARS, VehicleBatch
    from .vehicle.threads import ENV_VAR

    params = get_preset("sports")
    simulate(params, lambda t: Inputs(throttle=0.2), t_end=0.01, actuator=True)
    steady_state(params, ay=3.0, u=20.0)
    saved = os.environ.get(ENV_VAR)
    try:
        for threads in ("1", "2"):  # the serial and the parallel kernels
            os.environ[ENV_VAR] = threads
            cars = VehicleBatch(params, PARALLEL_MIN_CARS)
            for i in range(cars.n):
                cars.reset_car(i, 20.0, 2)
            cars.advance(2)
            lanes = CornerBatch(PARALLEL_MIN_CARS, CornerConfig())
            for i in range(lanes.n):
                lanes.reset_lane(i, np.random.default_rng(i))
            lanes.step()
    finally:
        if saved is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = saved
    native.ensure()
    seconds = time.perf_counter() - t0
    log.info("every kernel ready in %.1f s", seconds)
    return seconds


@contextmanager
def _stage_lines_shown() -> Iterator[None]:
    """Show the package's INFO lines on stderr during the block when the process has not
    configured logging (no handler on the root logger); the root logger is left alone."""
    package = logging.getLogger("lsdiff_env")
    if logging.getLogger().handlers or package.handlers:
        yield
        return
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    level = package.level
    package.addHandler(handler)
    package.setLevel(logging.INFO)
    try:
        yield
    finally:
        package.removeHandler(handler)
        package.setLevel(level)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    from . import native
    from .vehicle._jit import CACHE_DIR

    with _stage_lines_shown():
        seconds = precompile()
    where = CACHE_DIR if CACHE_DIR else "memory only (no writable cache folder)"
    print(f"lsdiff_env kernels ready in {seconds:.1f} s; cache: {where}")
    print(f"native module: {native.module_path() if native.module() else 'off'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
