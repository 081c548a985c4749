"""RLlib's PPO on an LSDiff environment (RLlib's current API stack: RLModule, Learner,
EnvRunner), exported so that ``lsdiff-bench`` plays it.

    python examples/rllib_ppo.py --iterations 50 --export policy.pt
    lsdiff-bench --controllers state_machine,rllib=torchscript:policy.pt --episodes 20 \\
        --envs LSDiffCorner-v0 --out runs/bench-rllib

The environment is registered with ``ray.tune.registry.register_env`` under
``lsdiff:<id>`` with a creator that imports ``lsdiff_env`` (which registers the ids with
Gymnasium) inside whichever worker builds it, so every EnvRunner, on any node, makes its
own ``gym.make(id)``; ``--num-env-runners`` workers of ``--num-envs-per-env-runner``
environments each sample, and observations are normalised by RLlib's ``MeanStdFilter``
connector (running mean and std, clipped to +-10, merged across the runners).

``--export PATH`` writes the deterministic policy (the action distribution's mean) of the
trained RLModule with the filter's final statistics built in: ``.pt`` as TorchScript,
``.onnx`` as ONNX (needs the ``onnx`` package). It takes the raw float32 observation
batch ``(n, n_obs)`` and returns the action ``(n, 1)`` clipped to [-1, 1]: the contract of
:func:`agents.loaders.load_torchscript` and :func:`agents.loaders.load_onnx`. The export
is checked against the RLModule and the filter on observations of a rollout before the
script ends.

RLlib needs its own environment: ``ray[rllib]`` 2.61 pins ``gymnasium==1.2.2``; the package
runs unchanged on it (``ci/rllib.sh`` builds that environment and runs
``tests_rllib/test_rllib.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.export import export_path, export_policy

DEFAULT_ENV = "LSDiffCorner-v0"


def make_env(env_config: Any) -> Any:
    """The env creator RLlib calls in each EnvRunner: registers the LSDiff ids in that
    process (``import lsdiff_env``), then makes the id of ``env_config["env_id"]``."""
    import gymnasium as gym

    import lsdiff_env  # noqa: F401 - registers the LSDiff ids in this worker

    return gym.make(env_config.get("env_id", DEFAULT_ENV))


def register(env_id: str) -> str:
    """Register ``lsdiff:<env_id>`` with RLlib (``ray.tune.registry.register_env``, stored
    in the cluster, so that every worker finds it) with :func:`make_env` as its creator;
    return the name."""
    from ray import cloudpickle
    from ray.tune.registry import register_env

    if __name__ != "__main__":  # imported (a test): the workers cannot import this file,
        cloudpickle.register_pickle_by_value(sys.modules[__name__])  # so send it by value
    name = f"lsdiff:{env_id}"
    register_env(name, make_env)
    return name


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--env-id", default=DEFAULT_ENV, help="a registered LSDiff id")
    p.add_argument("--iterations", type=int, default=20, help="PPO training iterations")
    p.add_argument("--num-env-runners", type=int, default=1,
                   help="EnvRunner workers (0: sample in the driver)")
    p.add_argument("--num-envs-per-env-runner", type=int, default=4,
                   help="environments per EnvRunner (gymnasium's SyncVectorEnv)")
    p.add_argument("--train-batch-size", type=int, default=4000,
                   help="env steps per iteration (train_batch_size_per_learner)")
    p.add_argument("--minibatch-size", type=int, default=256, help="SGD minibatch size")
    p.add_argument("--num-epochs", type=int, default=10, help="epochs per iteration")
    p.add_argument("--lr", type=float, default=3e-4, help="learning rate")
    p.add_argument("--gamma", type=float, default=0.995, help="discount factor")
    p.add_argument("--lambda", dest="lambda_", type=float, default=0.95, help="GAE lambda")
    p.add_argument("--hidden", default="64,64", help="hidden layer sizes of the MLPs")
    p.add_argument("--seed", type=int, default=0, help="RLlib's seed")
    p.add_argument("--num-cpus", type=int, default=None,
                   help="CPUs of the local Ray started for the run (default: every core)")
    p.add_argument("--address", default=None,
                   help="a running Ray cluster (HOST:PORT, auto; default: a local Ray)")
    p.add_argument("--export", type=export_path, action="append", default=[],
                   metavar="PATH", help="write the deterministic policy (raw observations "
                   "in, action out): .pt TorchScript, .onnx ONNX; repeatable")
    p.add_argument("--save", type=Path, default=None, metavar="DIR",
                   help="also save the RLlib checkpoint (algo.save_to_path) in DIR")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="write the per-iteration metrics and the export check as JSON")
    args = p.parse_args(argv)
    for name in ("iterations", "num_envs_per_env_runner", "train_batch_size",
                 "minibatch_size", "num_epochs"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.num_env_runners < 0:
        p.error("--num-env-runners must be >= 0")
    try:
        args.hidden = [int(h) for h in args.hidden.split(",") if h.strip()]
    except ValueError:
        p.error(f"--hidden {args.hidden!r}: expected sizes like 64,64")
    return args


def build_config(args: argparse.Namespace) -> Any:
    """The ``PPOConfig`` of the run (RLlib's new API stack, the default in Ray 2.61)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.connectors.env_to_module import MeanStdFilter
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    return (
        PPOConfig()
        .environment(register(args.env_id), env_config={"env_id": args.env_id})
        .env_runners(num_env_runners=args.num_env_runners,
                     num_envs_per_env_runner=args.num_envs_per_env_runner,
                     env_to_module_connector=lambda env, spaces, device: MeanStdFilter())
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=args.train_batch_size,
                  minibatch_size=args.minibatch_size, num_epochs=args.num_epochs,
                  lr=args.lr, gamma=args.gamma, lambda_=args.lambda_)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=args.hidden,
                                                   fcnet_activation="tanh",
                                                   vf_share_layers=False))
        .debugging(seed=args.seed)
    )


# ---------------------------------------------------------------- export

def observation_filter(algo: Any) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(mean, std, clip) of the ``MeanStdFilter`` in the algorithm's local EnvRunner (the
    statistics merged from every runner after each iteration)."""
    from ray.rllib.connectors.env_to_module import MeanStdFilter

    pipeline = algo.env_runner._env_to_module
    found = [c for c in pipeline.connectors if isinstance(c, MeanStdFilter)]
    if not found:
        raise RuntimeError("no MeanStdFilter in the env-to-module pipeline")
    f = found[0]
    state = f.get_state()
    stats = next(iter(state.values()))
    from ray.rllib.utils.filter import RunningStat

    rs = RunningStat.from_state(stats["running_stats"][0])
    return (np.asarray(rs.mean, np.float32), np.asarray(rs.std, np.float32),
            stats["clip_by_value"])


def exported_policy(algo: Any) -> Any:
    """A torch module: raw observations -> the RLModule's deterministic action in
    [-1, 1] (the filter's statistics frozen in it)."""
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.utils.filter import SMALL_NUMBER  # the filter's epsilon

    module = algo.get_module()
    mean, std, clip = observation_filter(algo)
    space = module.action_space
    low = torch.as_tensor(np.asarray(space.low, np.float32))
    high = torch.as_tensor(np.asarray(space.high, np.float32))
    normalize_actions = bool(algo.config.normalize_actions)

    class Policy(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.module = module
            self.register_buffer("obs_mean", torch.as_tensor(mean))
            self.register_buffer("obs_std", torch.as_tensor(std + SMALL_NUMBER))
            self.register_buffer("low", low)
            self.register_buffer("high", high)
            self.clip = float(clip) if clip else 0.0
            self.n_act = int(low.numel())

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            x = (obs - self.obs_mean) / self.obs_std
            if self.clip:
                x = torch.clamp(x, -self.clip, self.clip)
            out = self.module.forward_inference({Columns.OBS: x})
            a = out[Columns.ACTION_DIST_INPUTS][:, : self.n_act]  # the Gaussian's mean
            if normalize_actions:  # RLlib's unsquash_action: [-1, 1] -> the space's bounds
                a = self.low + (a + 1.0) * (self.high - self.low) / 2.0
            return torch.clamp(a, -1.0, 1.0)

    return Policy().eval()


def check_export(algo: Any, path: Path, env_id: str, n: int = 256) -> dict[str, Any]:
    """Run the exported file and the RLModule (after the filter, as RLlib does) on ``n``
    observations of a rollout; return the largest difference of their actions."""
    import gymnasium as gym
    import torch
    from ray.rllib.core.columns import Columns

    import lsdiff_env  # noqa: F401

    env = gym.make(env_id)
    obs, _ = env.reset(seed=12345)
    rows = []
    rng = np.random.default_rng(0)
    while len(rows) < n:
        rows.append(obs)
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, size=(1,)).astype(np.float32))
        if term or trunc:
            obs, _ = env.reset()
    batch = np.asarray(rows, np.float32)
    mean, std, clip = observation_filter(algo)
    from ray.rllib.utils.filter import SMALL_NUMBER

    x = (batch - mean) / (std + SMALL_NUMBER)
    if clip:
        x = np.clip(x, -clip, clip)
    module = algo.get_module()
    with torch.no_grad():
        dist_inputs = module.forward_inference({Columns.OBS: torch.as_tensor(x)})[
            Columns.ACTION_DIST_INPUTS]
        dist = module.get_inference_action_dist_cls().from_logits(dist_inputs)
        expected = np.clip(dist.to_deterministic().sample().numpy(), -1, 1)
    if path.suffix == ".pt":
        loaded = torch.jit.load(str(path))
        with torch.no_grad():
            got = loaded(torch.as_tensor(batch)).numpy()
    else:
        import onnxruntime as ort

        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        got = sess.run(None, {sess.get_inputs()[0].name: batch})[0]
    diff = float(np.max(np.abs(got.reshape(n, -1) - expected.reshape(n, -1))))
    return {"path": str(path), "shape": list(got.shape), "max_abs_diff": diff,
            "actions_range": [float(got.min()), float(got.max())]}


# ---------------------------------------------------------------- main

def _package_root() -> Path | None:
    root = Path(__file__).resolve().parents[1]
    return root if (root / "pyproject.toml").is_file() and (root / "lsdiff_env").is_dir() \
        else None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
        import ray.rllib  # noqa: F401
    except ImportError as err:
        raise SystemExit(f"{err}: RLlib is not installed: pip install \"ray[rllib]\" torch "
                         f"(ray[rllib] 2.61 pins gymnasium 1.2.2: use a virtual environment "
                         f"of its own, see ci/rllib.sh)") from err
    if not ray.is_initialized():
        env_vars = {"NUMBA_NUM_THREADS": "1", "LSDIFF_NUM_THREADS": "1",
                    "OMP_NUM_THREADS": "1"}
        root = _package_root()
        if root is not None and args.address is None:
            env_vars["PYTHONPATH"] = os.pathsep.join(
                p for p in (str(root), os.environ.get("PYTHONPATH", "")) if p)
        ray.init(address=args.address, num_cpus=None if args.address else args.num_cpus,
                 include_dashboard=False, runtime_env={"env_vars": env_vars})
    algo = build_config(args).build_algo()
    history = []
    t0 = time.perf_counter()
    try:
        for it in range(1, args.iterations + 1):
            result = algo.train()
            runners = result.get("env_runners", {})
            row = {"iteration": it,
                   "env_steps": int(result.get("num_env_steps_sampled_lifetime",
                                               runners.get("num_env_steps_sampled_lifetime",
                                                           0))),
                   "episode_return_mean": runners.get("episode_return_mean"),
                   "episode_len_mean": runners.get("episode_len_mean"),
                   "episodes": runners.get("num_episodes_lifetime"),
                   "time_s": round(time.perf_counter() - t0, 1)}
            history.append(row)
            ret = row["episode_return_mean"]
            print(f"iteration {it}: {row['env_steps']} env steps, episode return "
                  f"{'n/a' if ret is None else f'{ret:.3f}'}, {row['time_s']:.1f} s",
                  flush=True)
        if args.save is not None:
            algo.save_to_path(str(args.save.resolve()))
            print(f"saved the RLlib checkpoint in {args.save}")
        n_obs = int(np.prod(algo.get_module().observation_space.shape))
        checks = []
        if args.export:
            policy = exported_policy(algo)
            for path in args.export:
                export_policy(policy, path, n_obs)
                check = check_export(algo, path, args.env_id)
                checks.append(check)
                print(f"exported the deterministic policy to {path}: (n, {n_obs}) float32 "
                      f"in, {tuple(check['shape'])} out; largest difference from the "
                      f"RLModule {check['max_abs_diff']:.2e}", flush=True)
                if check["max_abs_diff"] > 1e-4:
                    print(f"{path}: the export differs from the RLModule by "
                          f"{check['max_abs_diff']}", file=sys.stderr)
                    return 1
        if args.json is not None:
            args.json.write_text(json.dumps({"env_id": args.env_id, "iterations": history,
                                             "wall_time_s": round(time.perf_counter() - t0,
                                                                  1),
                                             "exports": checks}, indent=2))
    finally:
        algo.stop()
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
