#!/usr/bin/env python
"""Train PPO, A2C, SAC or TD3 on an LSDiff environment (a thin wrapper of
:func:`agents.training.train`).

    python train.py --timesteps 2000000 --n-envs 16 --seed 0 --out runs/ppo
    python train.py --algo sac --out runs/sac      # hyperparameters: agents/hyperparams/sac.yml
    python train.py --resume runs/ppo              # after a crash, a kill or Ctrl-C
    python train.py --publish runs/ppo             # ship it in agents/pretrained/

See ``python train.py --help`` and the docstring of :mod:`agents.training`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import yaml


def _hyperparam(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, e.g. n_steps=128")
    return key, yaml.safe_load(value)


def _envs(text: str | None) -> list[str] | None:
    """``--envs``: None, ``suite`` (every registered id) or a comma-separated list."""
    if text is None:
        return None
    if text == "suite":
        from agents.bench.suite import SUITE_IDS

        return list(SUITE_IDS)
    return [e.strip() for e in text.split(",") if e.strip()]


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface (every flag documented in ``--help``)."""
    from agents.training import ALGOS, RUN_DEFAULTS, TrainConfig

    d = TrainConfig()
    p = argparse.ArgumentParser(
        description="Train a stable-baselines3 PPO, A2C, SAC or TD3 policy on the native "
                    "LSDiff vector env (VecNormalize, evaluation on its own seeds, atomic "
                    "checkpoints; SAC and TD3's hold the replay buffer).",
        epilog="Output: DIR/model.zip and DIR/vecnormalize.pkl (agents.make_controller('ppo', "
               "path=DIR) loads them), DIR/best/, DIR/checkpoints/, DIR/training.json, "
               "DIR/learning_curve.png, DIR/tb/ (tensorboard --logdir DIR/tb). "
               "Ctrl-C saves the model; --resume DIR continues a killed or interrupted run.")
    p.add_argument("--out", type=Path, help="output directory (required unless --resume or "
                   "--publish)")
    p.add_argument("--algo", default=d.algo, choices=tuple(ALGOS),
                   help="stable-baselines3 algorithm; its hyperparameters come from "
                        "agents/hyperparams/ALGO.yml unless --config (default: %(default)s; "
                        "--resume keeps the run's own)")
    p.add_argument("--timesteps", type=int, help="total environment steps (default: the "
                   "YAML's n_timesteps; with --resume: the run's total)")
    p.add_argument("--n-envs", type=int, help="vector env lanes (default: the YAML's n_envs)")
    p.add_argument("--seed", type=int, default=d.seed, help="training seed; lane i starts "
                   "from seed + i (default: %(default)s)")
    p.add_argument("--env", default=d.env_id, help="registered env id, the YAML's key "
                   "(default: %(default)s)")
    p.add_argument("--envs", help="train on several ids together, --n-envs lanes of each: "
                   "'suite' (every registered id) or ID,ID,... (default: --env alone; "
                   "--env still names the YAML entry)")
    p.add_argument("--residual", metavar="BASE", help="train a residual policy over the "
                   "rule-based controller BASE (e.g. state_machine): its action is added to "
                   "BASE's, calibrated per id (agents/residual.py; default: a plain policy)")
    p.add_argument("--config", type=Path, default=d.config_file,
                   help="hyperparameters, rl-zoo3 YAML format, keys checked against "
                        "--algo's class (default: the algorithm's own, "
                        "agents/hyperparams/ALGO.yml)")
    p.add_argument("--hyperparam", "-H", type=_hyperparam, action="append", default=[],
                   metavar="KEY=VALUE", help="override one YAML hyperparameter (YAML value, "
                   "e.g. -H n_steps=64 -H 'policy_kwargs={net_arch: [16]}'); repeatable")
    kept = "; --resume keeps the run's own unless given"
    p.add_argument("--checkpoint-freq", type=int, metavar="STEPS",
                   help="steps between checkpoints; a killed run loses at most this many "
                        f"(default: {RUN_DEFAULTS['checkpoint_freq']}{kept})")
    p.add_argument("--eval-freq", type=int, metavar="STEPS",
                   help=f"steps between evaluations, 0 = none (default: "
                        f"{RUN_DEFAULTS['eval_freq']}{kept})")
    p.add_argument("--eval-episodes", type=int,
                   help=f"episodes per evaluation, a multiple of the evaluation lanes "
                        f"(--n-eval-envs x ids; default: {RUN_DEFAULTS['eval_episodes']}, "
                        f"rounded up to one{kept})")
    p.add_argument("--n-eval-envs", type=int,
                   help=f"lanes of the evaluation env per id (default: "
                        f"{RUN_DEFAULTS['n_eval_envs']}{kept})")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from "
                   "its last checkpoint (model, VecNormalize statistics, step count)")
    p.add_argument("--device", default=d.device, help="torch device: cpu, cuda, cuda:N or "
                   "auto (default: %(default)s; the small MLP is usually fastest on cpu)")
    p.add_argument("--torch-threads", type=int,
                   help=f"torch.set_num_threads; 0 = torch's default of one per core "
                        f"(default: {RUN_DEFAULTS['torch_threads']}, which leaves the cores "
                        f"to the env{kept})")
    p.add_argument("--env-threads", type=int,
                   help=f"threads of the env's numba kernels (LSDIFF_NUM_THREADS); 0 = the "
                        f"env's own choice, which measures the fastest (default: "
                        f"{RUN_DEFAULTS['env_threads']}{kept}; see agents/training.py on "
                        f"threads)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    p.add_argument("--verbose", type=int, default=d.verbose, choices=(0, 1, 2),
                   help="stable-baselines3 verbosity (default: %(default)s)")
    p.add_argument("--publish", type=Path, metavar="DIR", help="instead of training: copy the "
                   "run in DIR into agents/pretrained/ (model, statistics, SHA-256 manifest, "
                   "README from DIR/training.json) and exit")
    p.add_argument("--publish-best", action="store_true",
                   help="with --publish: ship DIR/best (best evaluation) instead of the final "
                        "model")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (130 after Ctrl-C, with the model saved)."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from agents.training import TrainConfig, publish, train

    try:
        if args.publish is not None:
            dest = publish(args.publish, best=args.publish_best)
            print(f"published {args.publish} into {dest}")
            return 0
        config = TrainConfig(
            out=args.out, algo=args.algo, env_id=args.env, envs=_envs(args.envs),
            residual=args.residual, timesteps=args.timesteps, n_envs=args.n_envs,
            seed=args.seed, config_file=args.config, hyperparams=dict(args.hyperparam),
            checkpoint_freq=args.checkpoint_freq, eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes, n_eval_envs=args.n_eval_envs,
            resume=args.resume, device=args.device, torch_threads=args.torch_threads,
            env_threads=args.env_threads, progress_bar=not args.no_progress,
            tensorboard=not args.no_tensorboard, verbose=args.verbose,
            command=["python", "train.py", *(sys.argv[1:] if argv is None else argv)])
        out = train(config)
    except ValueError as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        where = args.resume or args.out
        print(f"\ninterrupted: model saved in {where}; continue with "
              f"python train.py --resume {where}", file=sys.stderr)
        return 130
    print(f"model saved in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
