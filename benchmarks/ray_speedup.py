#!/usr/bin/env python
"""``--executor ray`` against the local path: the speed-up of a benchmark, and Ray's
overhead per task.

In one run: a ``--episodes``-episode benchmark (every controller of ``--controllers`` on
the ids of ``--envs``) in this process on one core (``LSDIFF_NUM_THREADS=1``), and the
same on a local Ray started for the run with ``--workers`` CPUs, one per task (tasks of
``--chunk`` seeds), the two alternating over ``--repeats`` rounds (local first in even
rounds, Ray first in odd ones) so that a change of the machine's load hits both alike;
the speed-up is the median over the rounds of each round's local / Ray time; each is
timed over ``evaluate`` (building the controllers, the checks and every episode), after
one untimed warm-up of each (the compile cache, Ray's worker processes). The Ray
session's start (``ray.init`` and the per-node warm-up) is timed apart: it is paid once
per run of ``lsdiff-bench``, not per task. Before all that, what the machine allows now:
the CPU ``--workers`` spinning processes get together over what one gets alone (another
job's load shows there); and in each round (``--side-by-side``, the default)
``--workers`` copies of the local run at once in as many processes, nothing split or
scheduled: the most that many processes gain on this work here, the cores' shared caches
and memory included (Ray's speed-up is reported as a share of it). Then the overhead of a
task: ``--tasks`` tasks that do nothing, one at a time (the round trip of one task) and
all at once (the throughput of the workers). Checks that both paths give the same
episodes, and ends with one JSON line
(``{"ray_speedup": {...}}``)::

    python benchmarks/ray_speedup.py [--episodes 60] [--workers 2] [--repeats 2]

With ``--oracle`` the timed work is the headroom oracle (:func:`agents.bench.headroom.
run_headroom`, what ``benchmarks/headroom.py`` runs) on the ids of ``--envs`` (``suite``:
all 13), its ``--oracle-seeds`` evaluation seeds and ``--tune-seeds`` tuning seeds at
``--budget`` episodes a seed, in tasks of ``--chunk`` seeds; the two paths must give the
same JSON::

    python benchmarks/ray_speedup.py --oracle --envs suite --oracle-seeds 4 --chunk 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from typing import Any

from agents.bench.evaluate import evaluate
from agents.bench.executors import LocalExecutor, RayExecutor, Task, noop_task
from agents.bench.headroom import run_headroom
from agents.bench.oracle import default_popsize
from agents.bench.suite import SUITE_IDS, eval_seeds

IDS = "LSDiffCorner-v0,LSDiffHairpin-v0,LSDiffCornerExit-v0,LSDiffWetCorner-v0"


def timed(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cpu_timed(fn: Any) -> tuple[float, float, Any]:
    """Wall seconds, CPU seconds of this process, and the result of ``fn()``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t0, time.process_time() - c0, out


def _spin(seconds: float) -> float:
    """Spin for ``seconds`` of wall time; return the CPU seconds this process got."""
    t0, c0 = time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        pass
    return time.process_time() - c0


def machine_ceiling(workers: int, seconds: float = 3.0) -> float:
    """The speed-up this machine allows now: the CPU that ``workers`` spinning processes
    get together over what one gets alone (other jobs' load included)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        pool.map(_spin, [0.1] * workers)  # the processes started
        alone = pool.apply(_spin, (seconds,))
        together = sum(pool.map(_spin, [seconds] * workers))
    return together / alone


def _local_run(spec: dict[str, Any]) -> float:
    """Wall seconds of the local run of the work ``spec`` names (in a worker process of
    :func:`side_by_side`)."""
    return timed(lambda: make_work(**spec)(LocalExecutor()))[0]


def side_by_side(spec: dict[str, Any], workers: int) -> tuple[float, float]:
    """The local run of ``spec`` alone in one process, and ``workers`` copies of it at
    once in as many processes: (seconds alone, seconds of the copies together).  The work
    itself, run twice on two cores with nothing to split or schedule, shows what this
    machine allows: ``workers * alone / together`` is the most any ``workers`` processes
    could gain on it, the cores' shared caches and memory (and a host's sharing of its
    cores) included, which spinning processes do not load."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        pool.map(_local_run, [{**spec, "warm": True}] * workers)  # started, caches loaded
        alone = pool.apply(_local_run, (spec,))
        together, _ = timed(lambda: pool.map(_local_run, [spec] * workers))
    return alone, together


def overhead(ex: RayExecutor, n: int) -> dict[str, float]:
    """Seconds per do-nothing task: one at a time (submit, wait: the round trip), and
    ``n`` at once over the workers (wall time / n)."""
    def batch(k: int) -> None:
        tasks = [Task((i,), noop_task, (), f"noop {i}", "", ()) for i in range(k)]
        outs = list(ex.run(tasks))
        assert all(o.error is None for o in outs), [o.error for o in outs if o.error]

    batch(ex.num_cpus or 2)  # warm: one worker per CPU
    serial, _ = timed(lambda: [batch(1) for _ in range(n)])
    fanned, _ = timed(lambda: batch(n))
    return {"round_trip_ms": 1e3 * serial / n, "per_task_ms_fanned": 1e3 * fanned / n}


def oracle_work(env_ids: list[str], seeds: int, tune_seeds: int, budget: int,
                chunk: int | None) -> Any:
    """``work(executor)``: the headroom oracle of ``env_ids`` on that many evaluation and
    tuning seeds (one CMA-ES run of ``budget`` episodes a seed), as ``headroom.py`` runs it;
    returns its result as JSON text, which must not depend on the executor."""
    def work(executor: Any) -> str:
        out = run_headroom(executor, env_ids, eval_seeds(0, seeds), list(range(tune_seeds)),
                           budget, 16, 1, default_popsize(16), "best", None, chunk=chunk)
        return json.dumps(out, sort_keys=True)
    return work


def benchmark_work(env_ids: list[str], controllers: list[str], episodes: int) -> Any:
    """``work(executor)``: an ``episodes``-episode ``lsdiff-bench`` run of ``controllers``
    on ``env_ids``; returns its episodes, which must not depend on the executor."""
    def work(executor: Any) -> Any:
        return evaluate(controllers, envs=env_ids, episodes=episodes, plots=False,
                        progress=False, executor=executor)["episodes"]
    return work


def make_work(oracle: bool, env_ids: list[str], controllers: list[str], episodes: int,
              seeds: int, tune_seeds: int, budget: int, chunk: int | None,
              warm: bool = False) -> Any:
    """The timed work (``warm``: its small warm-up) from the command line's settings: a
    picklable description, so that :func:`side_by_side`'s processes build the same."""
    if oracle:
        if warm:
            return oracle_work(env_ids[:1], 1, 1, budget, chunk)
        return oracle_work(env_ids, seeds, tune_seeds, budget, chunk)
    return benchmark_work(env_ids, controllers, min(episodes, 4) if warm else episodes)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=60, help="episodes per id (default 60)")
    ap.add_argument("--envs", default=IDS,
                    help=f"ids, or 'suite' for all 13 (default {IDS})")
    ap.add_argument("--controllers", default="open,locked,phase_rule,state_machine",
                    help="controllers (default open,locked,phase_rule,state_machine)")
    ap.add_argument("--workers", type=int, default=2, help="CPUs of the local Ray (default 2)")
    ap.add_argument("--chunk", type=int, default=None,
                    help="seeds per Ray task (default: lsdiff-bench's, suite_chunk; the "
                         "oracle's, 2)")
    ap.add_argument("--repeats", type=int, default=2, help="timed rounds (default 2)")
    ap.add_argument("--oracle", action="store_true",
                    help="time the headroom oracle instead of a benchmark")
    ap.add_argument("--oracle-seeds", type=int, default=4,
                    help="--oracle: evaluation seeds per id (default 4)")
    ap.add_argument("--tune-seeds", type=int, default=8,
                    help="--oracle: tuning seeds per id (default 8)")
    ap.add_argument("--budget", type=int, default=200,
                    help="--oracle: oracle episodes per evaluation seed (default 200, "
                         "the shipped headroom run's)")
    ap.add_argument("--side-by-side", action=argparse.BooleanOptionalAction, default=True,
                    help="also time --workers copies of the local run at once, in as many "
                         "processes: the most the machine allows for this work (default on; "
                         "a round then costs about three local runs)")
    ap.add_argument("--tasks", type=int, default=200,
                    help="do-nothing tasks for the overhead (default 200)")
    args = ap.parse_args(argv)
    if min(args.episodes, args.workers, args.chunk or 1, args.repeats, args.tasks,
           args.oracle_seeds, args.tune_seeds) < 1:
        ap.error("every count must be >= 1")
    env_ids = list(SUITE_IDS) if args.envs == "suite" else args.envs.split(",")
    bad = [e for e in env_ids if e not in SUITE_IDS]
    if bad:
        ap.error(f"--envs: unknown id(s) {', '.join(bad)}; choose from {', '.join(SUITE_IDS)}")
    controllers = args.controllers.split(",")
    os.environ["LSDIFF_NUM_THREADS"] = "1"  # the local path on one core
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    spec = {"oracle": args.oracle, "env_ids": env_ids, "controllers": controllers,
            "episodes": args.episodes, "seeds": args.oracle_seeds,
            "tune_seeds": args.tune_seeds, "budget": args.budget, "chunk": args.chunk}
    work, warm = make_work(**spec), make_work(**spec, warm=True)
    if args.oracle:
        what = (f"the oracle on {len(env_ids)} ids x {args.oracle_seeds} seeds "
                f"({args.tune_seeds} tuning seeds, budget {args.budget})")
        episodes = len(env_ids) * args.oracle_seeds * args.budget
    else:
        episodes = len(env_ids) * len(controllers) * args.episodes
        what = (f"{episodes} episodes ({len(env_ids)} ids x {len(controllers)} controllers x "
                f"{args.episodes})")

    ceiling = machine_ceiling(args.workers)
    benchmark_work(env_ids, controllers, 2)(LocalExecutor())  # warm-up: the compile cache
    ex = RayExecutor(address="local", num_cpus=args.workers, chunk=args.chunk)
    start, _ = timed(ex.__enter__)
    rounds: list[dict[str, Any]] = []
    try:
        warm(ex)  # warm-up: every worker started
        for k in range(args.repeats):
            # local then Ray in even rounds, Ray then local in odd ones: a drift of the
            # host's speed during a round favours neither
            r: dict[str, Any] = {}
            for path in (("local", "ray") if k % 2 == 0 else ("ray", "local")):
                if path == "local":
                    wall, cpu, local = cpu_timed(lambda: work(LocalExecutor()))
                    r.update(local_s=wall, local_cpu_s=cpu)
                else:
                    ex.task_log.clear()
                    wall, cpu, remote = cpu_timed(lambda: work(ex))
                    r.update(ray_s=wall, ray_driver_cpu_s=cpu)
            assert remote == local, "the Ray run's result differs from the local one"
            r["speedup"] = r["local_s"] / r["ray_s"]
            per_worker: dict[int, float] = {}
            for o in ex.task_log:
                per_worker[o.pid] = per_worker.get(o.pid, 0.0) + o.cpu_seconds
            r.update(ray_tasks_cpu_s=sum(o.cpu_seconds for o in ex.task_log),
                     ray_tasks_wall_s=sum(o.seconds for o in ex.task_log),
                     ray_busiest_worker_cpu_s=max(per_worker.values()))
            if args.side_by_side:
                alone, together = side_by_side(spec, args.workers)
                r.update(alone_s=alone, together_s=together,
                         work_ceiling=args.workers * alone / together)
            rounds.append(r)
        tasks = len(ex.task_log)
        cost = overhead(ex, args.tasks)
    finally:
        ex.__exit__(None, None, None)

    def med(key: str) -> float:
        return statistics.median(r[key] for r in rounds)

    lo, ra = med("local_s"), med("ray_s")
    ratios = sorted(r["speedup"] for r in rounds)
    # what the same work would take with a core to each process: the local run's CPU time
    # against the Ray driver's plus its busiest worker's (CPU time hardly depends on load)
    ideal = med("local_cpu_s") / (med("ray_driver_cpu_s") + med("ray_busiest_worker_cpu_s"))
    out = {"work": "oracle" if args.oracle else "benchmark", "episodes": episodes,
           "env_ids": env_ids, "controllers": None if args.oracle else controllers,
           "workers": args.workers, "chunk": args.chunk, "tasks": tasks, "rounds": rounds,
           "speedup": med("speedup"), "speedup_rounds": [r["speedup"] for r in rounds],
           "speedup_cpu_estimate": ideal, "machine_ceiling": ceiling,
           "work_ceiling": med("work_ceiling") if args.side_by_side else None,
           "ray_start_s": start, **cost,
           "cpu_count": os.cpu_count(), "load_average": os.getloadavg(),
           "python": platform.python_version()}
    print(f"{what}, median of {args.repeats} alternating rounds:")
    print(f"  local, one process, one core : {lo:7.2f} s wall ({episodes / lo:6.1f} "
          f"episodes/s), {med('local_cpu_s'):6.2f} s CPU")
    print(f"  Ray, {args.workers} workers, {tasks} tasks  : {ra:7.2f} s wall ({episodes / ra:6.1f} "
          f"episodes/s), tasks {med('ray_tasks_cpu_s'):6.2f} s CPU in "
          f"{med('ray_tasks_wall_s'):6.2f} s, driver {med('ray_driver_cpu_s'):5.2f} s CPU")
    print(f"  speed-up {med('speedup'):.2f}x measured (wall; median of the rounds' local / Ray, "
          f"rounds {ratios[0]:.2f} to {ratios[-1]:.2f}); {ideal:.2f}x from CPU times (a core "
          f"to each process: local CPU / (Ray driver + busiest worker CPU))")
    print(f"  this machine now: {args.workers} spinning processes get {ceiling:.2f}x the CPU "
          f"of one (the most any {args.workers} workers could gain here)")
    if args.side_by_side:
        wc = med("work_ceiling")
        print(f"  {args.workers} copies of the local run at once: {wc:.2f}x the work of one "
              f"alone ({med('alone_s'):.2f} s alone, {med('together_s'):.2f} s together): "
              f"the most {args.workers} processes gain on this work here; Ray takes "
              f"{med('speedup') / wc:.0%} of it")
    print(f"  Ray session start (ray.init + warm-up, once per run): {start:.1f} s")
    print(f"  per task: {cost['round_trip_ms']:.1f} ms round trip, "
          f"{cost['per_task_ms_fanned']:.1f} ms each over {args.workers} workers")
    print(f"  load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(json.dumps({"ray_speedup": out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
