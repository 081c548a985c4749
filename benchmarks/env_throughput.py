"""Environment throughput: ``gym.make`` single-env steps/s and native vector-env steps/s.

``env_throughput()`` is the function ``benchmarks/throughput.py`` calls; run alone::

    python benchmarks/env_throughput.py [--steps 20000] [--sizes 64,1024]
    python benchmarks/env_throughput.py --contended [--load torch|python] [--rounds 9]

``--contended`` measures the single env and the N = 64 vector env idle, then again beside a
CPU-bound load process (a torch matmul loop using torch's default threads, as training
beside the env does; or a pure-Python loop per core), ``--rounds`` times in turn, and
prints the medians and their ratios, all from that one run: contended / idle and vector /
single env. In the same rounds the vector env is also run with its kernel fixed
(``LSDIFF_NUM_THREADS`` = 1: serial; = the cores: parallel), so that the measured choice
is compared with what either fixed kernel gets at that moment: beside the load, against
the serial kernel (the most one core gives), and idle, against the faster of the two.

Everything runs as in training: 50 Hz control, 20 physics substeps of 1 ms, the driver
model, observation, reward and termination inside the compiled kernel, autoreset on.
Prints a table and one JSON line (``{"env_throughput": {...}}``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

import lsdiff_env  # noqa: F401 - registers the ids
from lsdiff_env.vehicle.threads import ENV_VAR as THREADS_VAR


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
                           env_id: str = "LSDiffCorner-v0", threads: str | None = None) -> float:
    """Env-steps/s (lanes x steps / s) of ``gym.make_vec`` with the native vector env;
    ``threads``: its ``LSDIFF_NUM_THREADS`` (None: as this process has it; the variable is
    read when the batch is built)."""
    saved = os.environ.get(THREADS_VAR)
    if threads is not None:
        os.environ[THREADS_VAR] = threads
    try:
        venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point")
    finally:
        if saved is None:
            os.environ.pop(THREADS_VAR, None)
        else:
            os.environ[THREADS_VAR] = saved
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


LOADS = {
    "torch": "import torch\na = torch.randn(384, 384)\nwhile True:\n    a = torch.tanh(a @ a)",
    "python": "import multiprocessing as mp, os\n"
              "def spin():\n    while True:\n        pass\n"
              "if __name__ == '__main__':\n"
              "    ps = [mp.Process(target=spin) for _ in range(len(os.sched_getaffinity(0)))]\n"
              "    [p.start() for p in ps]; [p.join() for p in ps]",
}


def _start_load(load: str) -> subprocess.Popen[bytes]:
    """The CPU-bound ``load`` in its own session, with the environment a user's shell has."""
    from lsdiff_env.vehicle._jit import ENV_SET

    pristine = {k: v for k, v in os.environ.items() if k not in ENV_SET}  # as a user runs it
    proc = subprocess.Popen([sys.executable, "-c", LOADS[load]], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True, env=pristine)
    time.sleep(2.0)  # let the load start (torch's import) and take the cores
    if proc.poll() is not None:
        raise RuntimeError(f"the {load!r} load process exited with {proc.returncode}")
    return proc


def _measure(steps: int, num_envs: int) -> dict[str, float]:
    """The single env, the vector env as it chooses its kernel, and with it fixed serial
    and parallel (on every core this process may use)."""
    n = max(steps, 20 * num_envs)
    cores = str(len(os.sched_getaffinity(0)))
    return {"single": single_env_steps_per_s(steps),
            "vector": vector_env_steps_per_s(num_envs, n),
            "vector_serial": vector_env_steps_per_s(num_envs, n, threads="1"),
            "vector_parallel": vector_env_steps_per_s(num_envs, n, threads=cores)}


def contended(steps: int = 20_000, load: str = "torch", num_envs: int = 64,
              rounds: int = 9) -> dict[str, float]:
    """Single env and ``num_envs`` vector env, idle and beside the CPU-bound ``load``.

    ``rounds`` alternations of an idle and a contended measurement (the load started
    afresh each time), so that a slow spell of a noisy machine lands on both sides; the
    figures are the medians over the rounds and the ratios are those of the medians.
    """
    per_round: list[dict[str, float]] = []
    for _ in range(rounds):
        idle = _measure(steps, num_envs)
        proc = _start_load(load)
        try:
            busy = _measure(steps, num_envs)
        finally:
            os.killpg(proc.pid, 15)
            proc.wait()
        per_round.append({**{f"idle_{k}": v for k, v in idle.items()},
                          **{f"contended_{k}": v for k, v in busy.items()}})
    res = {k: float(np.median([r[k] for r in per_round])) for k in per_round[0]}
    res["vector_contended_over_idle"] = res["contended_vector"] / res["idle_vector"]
    res["vector_over_single_contended"] = res["contended_vector"] / res["contended_single"]
    res["vector_over_single_idle"] = res["idle_vector"] / res["idle_single"]
    # the restated targets: >= 0.9 each (medians of the per-round ratios: the same moment)
    res["contended_over_serial"] = float(np.median(
        [r["contended_vector"] / r["contended_vector_serial"] for r in per_round]))
    res["idle_over_best_fixed"] = float(np.median(
        [r["idle_vector"] / max(r["idle_vector_serial"], r["idle_vector_parallel"])
         for r in per_round]))
    res["rounds"] = rounds
    print(f"contended throughput: N = {num_envs} vector env and the single env, idle and "
          f"beside a {load!r} load ({len(os.sched_getaffinity(0))} cores; medians of "
          f"{rounds} rounds)")
    print("| environment | idle steps/s | contended steps/s | contended / idle |")
    print("|---|---|---|---|")
    for name, key in (("gym.make single env", "single"),
                      (f"native vector env, N = {num_envs}", "vector"),
                      ("the same, serial kernel fixed", "vector_serial"),
                      ("the same, parallel kernel fixed", "vector_parallel")):
        idle, busy = res[f"idle_{key}"], res[f"contended_{key}"]
        print(f"| {name} | {idle:.3g} | {busy:.3g} | {busy / idle:.2f} |")
    print(f"vector / single env: idle {res['vector_over_single_idle']:.1f}x, contended "
          f"{res['vector_over_single_contended']:.1f}x")
    ratios = ", ".join(f"{r['contended_vector'] / r['idle_vector']:.2f}" for r in per_round)
    print(f"vector contended / idle per round: {ratios}")
    print(f"vector env (its own choice) over the serial kernel, contended: "
          f"{res['contended_over_serial']:.2f}; over the faster fixed kernel, idle: "
          f"{res['idle_over_best_fixed']:.2f} (medians of the per-round ratios; target "
          f">= 0.9 each)")
    print(json.dumps({"env_contended": {k: round(v, 3) for k, v in res.items()}}))
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20_000, help="steps per measurement")
    ap.add_argument("--sizes", default="64,1024", help="vector sizes, comma-separated")
    ap.add_argument("--contended", action="store_true",
                    help="measure N = 64 idle and beside a CPU-bound load (see above)")
    ap.add_argument("--load", choices=sorted(LOADS), default="torch",
                    help="the CPU-bound load of --contended (default: torch matmul loop)")
    ap.add_argument("--rounds", type=int, default=9,
                    help="--contended: idle / contended alternations, medians reported "
                         "(default: %(default)s)")
    args = ap.parse_args(argv)
    try:
        sizes = [int(x) for x in args.sizes.split(",") if x]
    except ValueError:
        ap.error(f"--sizes {args.sizes!r}: expected comma-separated integers")
    if args.steps < 1 or args.rounds < 1 or any(n < 1 for n in sizes):
        ap.error("--steps, --rounds and --sizes must be positive")
    if args.contended:
        contended(args.steps, args.load, rounds=args.rounds)
    else:
        env_throughput(args.steps, sizes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
