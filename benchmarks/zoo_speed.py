"""PPO training speed: ``train.py`` against rl-zoo3 on the same YAML entry.

Times, in interleaved rounds of fresh subprocesses, ``agents.training.train`` and
``python -m rl_zoo3.train`` on ``agents/hyperparams/ppo.yml``'s ``LSDiffCorner-v0`` entry
(16 lanes, n_steps 256, batch 512, 10 epochs, the same seed), each for ``--timesteps``
steps without evaluation, and prints a markdown table of steps/s and each rl-zoo3
variant's ratio to ``train.py``::

    python benchmarks/zoo_speed.py [--timesteps 20480] [--rounds 2] [--variants ...]

Steps/s is the steps of ``model.learn()`` over its wall time, measured inside the child
process (``PPO.learn`` is wrapped with a timer before the trainer runs), so Python's
start-up, the imports, building the envs and the model and the final save are left out
(they are in the ``process s`` column); ``steps per CPU-s`` divides by the CPU time of
all the child's threads during ``learn()`` instead, which a busy machine disturbs less
(spinning threads count, waiting for a core does not; the child process only, so not
``--vec-env subproc``'s workers), its ratio also the median of the rounds' ratios. The
ratio is taken per round (each round runs every variant once, in an order rotated from
round to round) and its median is reported, so that the load of a shared machine hits the
compared runs alike.

Variants (``--variants``, comma-separated; default ``train,zoo,zoo-t1,zoo-t1-native``):

* ``train``: ``agents.training.train`` (the native batched vector env, one torch thread,
  the env's own kernel-thread choice), ``eval_freq=0``, no TensorBoard, no progress bar.
* ``zoo``: the README's rl-zoo3 command (``-n N --eval-freq -1 --seed 0``).
* ``zoo-t1``: the same with ``--num-threads 1`` (torch.set_num_threads(1)).
* ``zoo-t1-env1``: ``zoo-t1`` with ``LSDIFF_NUM_THREADS=1`` (serial env kernels).
* ``zoo-t1-subproc``: ``zoo-t1`` with ``--vec-env subproc``.
* ``zoo-t1-eval``: ``zoo-t1`` with rl-zoo3's evaluation on (``--eval-freq N/2``, its
  default 5 episodes on 1 env), to show what evaluation costs.
* ``zoo-t1-native``: ``zoo-t1`` with a copy of the YAML whose entry adds
  ``vec_env_wrapper: zoo_speed.native_batch``: a prototype (:func:`native_batch`, in this
  file) that closes the ``DummyVecEnv`` of ``n_envs`` single ``gym.make`` envs rl-zoo3 has
  built and returns the package's native batched env (``agents.vec_env``) in a
  ``VecMonitor`` instead: what rl-zoo3 would reach with a vector-env entry point.

Ends with one JSON line (``{"zoo_speed": {...}}``).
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
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
YAML = ROOT / "agents" / "hyperparams" / "ppo.yml"
ENV_ID = "LSDiffCorner-v0"
MARK = "ZOO_SPEED_LEARN "  # the child's result line
CHILD = "_child"  # argv[1] of a child process (not a user option)

VARIANTS: dict[str, str] = {
    "train": "train.py (agents.training.train)",
    "zoo": "rl-zoo3, README command",
    "zoo-t1": "rl-zoo3 --num-threads 1",
    "zoo-t1-env1": "rl-zoo3 --num-threads 1, LSDIFF_NUM_THREADS=1",
    "zoo-t1-subproc": "rl-zoo3 --num-threads 1 --vec-env subproc",
    "zoo-t1-eval": "rl-zoo3 --num-threads 1, evaluation every N/2 steps",
    "zoo-t1-native": "rl-zoo3 --num-threads 1, vec_env_wrapper: native batch (prototype)",
}
DEFAULT_VARIANTS = "train,zoo,zoo-t1,zoo-t1-native"


# ---------------------------------------------------------------- the YAML prototype

def native_batch(venv: Any) -> Any:
    """rl-zoo3 ``vec_env_wrapper``: replace its ``DummyVecEnv`` of single envs with the
    native batched env of the same id, lanes, seeds and ``env_kwargs`` (a prototype).

    rl-zoo3 builds ``DummyVecEnv([Monitor(gym.make(id)) ...])`` and then applies the
    YAML's ``vec_env_wrapper`` to it; this one closes it and returns
    ``VecMonitor(agents.vec_env.make_sb3_vec_env(id, n_envs, seed))`` (lane i seeded with
    rl-zoo3's ``seed + i``, as train.py does), writing episodes to the first ``Monitor``'s
    file where rl-zoo3 asked for one.
    """
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecMonitor

    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    from agents.vec_env import make_sb3_vec_env

    spec = venv.get_attr("spec", [0])[0]
    registered = gym.spec(spec.id).kwargs
    missing = object()
    kwargs = {k: v for k, v in spec.kwargs.items() if registered.get(k, missing) != v}
    seeds = getattr(venv, "_seeds", [None])
    seed = seeds[0] if seeds else None
    monitor = getattr(getattr(venv, "envs", [None])[0], "results_writer", None)
    filename = monitor.file_handler.name if monitor is not None else None
    n_envs = venv.num_envs
    venv.close()
    return VecMonitor(make_sb3_vec_env(spec.id, n_envs=n_envs, seed=seed, **kwargs),
                      filename=filename)


# ---------------------------------------------------------------- child process

def _time_learn() -> None:
    """Wrap ``PPO.learn`` so that it prints its steps and wall time (:data:`MARK`)."""
    from stable_baselines3 import PPO

    original = PPO.learn

    def learn(self: Any, *args: Any, **kwargs: Any) -> Any:
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            return original(self, *args, **kwargs)
        finally:
            seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
            steps = int(self.num_timesteps - self._num_timesteps_at_start)
            print(MARK + json.dumps({"timesteps": steps, "learn_s": seconds,
                                     "learn_cpu_s": cpu}), flush=True)

    PPO.learn = learn  # type: ignore[method-assign]


def _child(kind: str, rest: list[str]) -> int:
    """Run one trainer with ``PPO.learn`` timed: ``train OUT N SEED`` or ``zoo ARGS...``."""
    os.chdir(ROOT)
    sys.path.insert(0, str(ROOT))
    _time_learn()
    if kind == "train":
        from agents.training import TrainConfig, train

        out, timesteps, seed = rest
        train(TrainConfig(out=Path(out), timesteps=int(timesteps), seed=int(seed),
                          config_file=YAML, eval_freq=0, checkpoint_freq=10 * int(timesteps),
                          progress_bar=False, tensorboard=False, verbose=0))
        return 0
    if kind == "zoo":
        import runpy

        sys.argv = ["rl_zoo3.train", *rest]
        runpy.run_module("rl_zoo3.train", run_name="__main__", alter_sys=True)
        return 0
    raise SystemExit(f"unknown child kind {kind!r}")


# ---------------------------------------------------------------- parent

def _native_yaml(folder: Path) -> Path:
    """A copy of the YAML whose ``ENV_ID`` entry adds the prototype ``vec_env_wrapper``."""
    import yaml

    entries = yaml.safe_load(YAML.read_text())
    entry = dict(entries[ENV_ID])
    entry["vec_env_wrapper"] = "zoo_speed.native_batch"
    path = folder / "ppo_native.yml"
    path.write_text(yaml.safe_dump({ENV_ID: entry}))
    return path


def command(variant: str, timesteps: int, seed: int, folder: Path,
            native_yaml: Path | None) -> tuple[list[str], dict[str, str]]:
    """The child's command line and extra environment variables of ``variant``."""
    me = [sys.executable, str(Path(__file__).resolve()), CHILD]
    if variant == "train":
        return [*me, "train", str(folder / "train"), str(timesteps), str(seed)], {}
    conf = native_yaml if variant == "zoo-t1-native" else YAML
    args = ["--algo", "ppo", "--env", ENV_ID, "--gym-packages", "lsdiff_env",
            "--conf-file", str(conf), "-n", str(timesteps), "--log-folder",
            str(folder / "zoo"), "--seed", str(seed)]
    args += ["--eval-freq", str(max(1, timesteps // 2))] if variant == "zoo-t1-eval" \
        else ["--eval-freq", "-1"]
    if variant != "zoo":
        args += ["--num-threads", "1"]
    if variant == "zoo-t1-subproc":
        args += ["--vec-env", "subproc"]
    env = {"LSDIFF_NUM_THREADS": "1"} if variant == "zoo-t1-env1" else {}
    return [*me, "zoo", *args], env


def run_one(variant: str, timesteps: int, seed: int,
            native_yaml: Path | None) -> dict[str, float]:
    """One fresh child run of ``variant``: steps, learn() seconds, process seconds."""
    with tempfile.TemporaryDirectory(prefix="zoo_speed_") as tmp:
        cmd, extra = command(variant, timesteps, seed, Path(tmp), native_yaml)
        env = {**os.environ, **extra}
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        process_s = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(MARK)]
    if proc.returncode != 0 or not lines:
        sys.stderr.write(proc.stdout[-3000:] + proc.stderr[-3000:])
        raise RuntimeError(f"{variant}: child failed (exit {proc.returncode}): "
                           f"{' '.join(cmd)}")
    row = json.loads(lines[-1][len(MARK):])
    return {"timesteps": row["timesteps"], "learn_s": row["learn_s"],
            "steps_per_s": row["timesteps"] / row["learn_s"],
            "steps_per_cpu_s": row["timesteps"] / max(row["learn_cpu_s"], 1e-9),
            "process_s": process_s}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == [CHILD]:
        return _child(argv[1], argv[2:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="variants:\n" + "\n".join(
                                     f"  {k:15s} {v}" for k, v in VARIANTS.items()))
    ap.add_argument("--timesteps", type=int, default=20480,
                    help="PPO steps per run (default: %(default)s, 5 rollouts of 16 x 256)")
    ap.add_argument("--rounds", type=int, default=2,
                    help="interleaved rounds over the variants (default: %(default)s)")
    ap.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    ap.add_argument("--variants", default=DEFAULT_VARIANTS,
                    help="comma-separated, 'train' first is the reference (default: "
                         "%(default)s)")
    ap.add_argument("--no-warmup", action="store_true",
                    help="skip the untimed 4096-step train.py run that fills the compile "
                         "cache")
    args = ap.parse_args(argv)
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or "train" not in variants:
        ap.error(f"--variants: unknown {bad} or no 'train'; choose from {', '.join(VARIANTS)}")
    if args.timesteps < 1 or args.rounds < 1:
        ap.error("--timesteps and --rounds must be >= 1")

    with tempfile.TemporaryDirectory(prefix="zoo_speed_yaml_") as tmp:
        native_yaml = _native_yaml(Path(tmp)) if "zoo-t1-native" in variants else None
        if not args.no_warmup:
            run_one("train", 4096, args.seed, native_yaml)
        runs: dict[str, list[dict[str, float]]] = {v: [] for v in variants}
        for r in range(args.rounds):
            order = variants[r % len(variants):] + variants[:r % len(variants)]
            for v in order:
                runs[v].append(run_one(v, args.timesteps, args.seed, native_yaml))
                x = runs[v][-1]
                print(f"round {r + 1}/{args.rounds} {v}: {x['steps_per_s']:.0f} steps/s "
                      f"(learn {x['learn_s']:.1f} s, process {x['process_s']:.1f} s)",
                      file=sys.stderr, flush=True)

    ref = [x["steps_per_s"] for x in runs["train"]]
    ref_cpu = [x["steps_per_cpu_s"] for x in runs["train"]]
    summary: dict[str, Any] = {}
    print(f"\nPPO on {ENV_ID}, {YAML.relative_to(ROOT)}, {runs['train'][0]['timesteps']} "
          f"steps per run, {args.rounds} interleaved rounds, "
          f"{len(os.sched_getaffinity(0))} cores, load {os.getloadavg()[0]:.1f}; steps/s = "
          f"steps / wall time of model.learn() (timed in the child process)\n")
    print("| variant | steps/s, median (per round) | / train.py, median of rounds "
          "(per round) | steps per CPU-s, median | / train.py (CPU) | process s, median |")
    print("|---|---|---|---|---|---|")
    for v in variants:
        sps = [x["steps_per_s"] for x in runs[v]]
        ratios = [a / b for a, b in zip(sps, ref, strict=True)]
        med, rmed = statistics.median(sps), statistics.median(ratios)
        proc = statistics.median(x["process_s"] for x in runs[v])
        cpus = [x["steps_per_cpu_s"] for x in runs[v]]
        cpu = statistics.median(cpus)
        cpu_ratio = statistics.median(a / b for a, b in zip(cpus, ref_cpu, strict=True))
        each = ", ".join(f"{s:.0f}" for s in sps)
        each_r = ", ".join(f"{q:.2f}" for q in ratios)
        print(f"| {VARIANTS[v]} | {med:.0f} ({each}) | {rmed:.2f} ({each_r}) | {cpu:.0f} "
              f"| {cpu_ratio:.2f} | {proc:.1f} |")
        summary[v] = {"steps_per_s": sps, "ratio_to_train": ratios,
                      "steps_per_cpu_s": [x["steps_per_cpu_s"] for x in runs[v]],
                      "process_s": [x["process_s"] for x in runs[v]]}
    print(json.dumps({"zoo_speed": {"timesteps": args.timesteps, "rounds": args.rounds,
                                    "variants": summary}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
