#!/usr/bin/env python
"""Train PPO, A2C, SAC or TD3 on an LSDiff environment (a thin wrapper of
:func:`agents.training.train`).

    python train.py --timesteps 2000000 --n-envs 16 --seed 0 --out runs/ppo
    python train.py --algo sac --out runs/sac      # hyperparameters: agents/hyperparams/sac.yml
    python train.py --resume runs/ppo              # after a crash, a kill or Ctrl-C
    python train.py --publish runs/ppo             # ship it in agents/pretrained/
    python train.py --sweep agents/hyperparams/ppo_sweep.yml --samples 16 --out runs/sweep
                                                   # Ray Tune sweep (agents/sweep.py)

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

    def run_flag(key: str, text: str, metavar: str | None = None) -> None:
        """Add the integer flag of ``RUN_DEFAULTS[key]`` (``--`` and ``key`` with dashes),
        None unless given; ``text`` is its help, ``{default}`` and ``{kept}`` in it standing
        for the default and for what ``--resume`` does with it."""
        p.add_argument("--" + key.replace("_", "-"), type=int, metavar=metavar,
                       help=text.format(default=RUN_DEFAULTS[key],
                                        kept="; --resume keeps the run's own unless given"))

    run_flag("checkpoint_freq", "steps between checkpoints; a killed run loses at most this "
             "many (default: {default}{kept})", "STEPS")
    run_flag("eval_freq", "steps between evaluations, 0 = none (default: {default}{kept})",
             "STEPS")
    run_flag("eval_episodes", "episodes per evaluation, a multiple of the evaluation lanes "
             "(--n-eval-envs x ids; default: {default}, rounded up to one{kept})")
    run_flag("n_eval_envs", "lanes of the evaluation env per id (default: {default}{kept})")
    p.add_argument("--resume", type=Path, metavar="DIR", help="continue the run in DIR from "
                   "its last checkpoint (model, VecNormalize statistics, step count)")
    p.add_argument("--device", default=d.device, help="torch device: cpu, cuda, cuda:N or "
                   "auto (default: %(default)s; the small MLP is usually fastest on cpu)")
    run_flag("torch_threads", "torch.set_num_threads; 0 = torch's default of one per core "
             "(default: {default}, which leaves the cores to the env{kept})")
    run_flag("env_threads", "threads of the env's numba kernels (LSDIFF_NUM_THREADS); 0 = "
             "the env's own choice, which measures the fastest (default: {default}{kept}; see "
             "agents/training.py on threads)")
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
    sweep = p.add_argument_group(
        "sweeps", "a Ray Tune hyperparameter sweep instead of one run (agents/sweep.py; needs "
                  "the tune extra): trials of train.py runs, ASHA on the evaluation score, "
                  "failed trials resumed from their checkpoints, the best trial copied to "
                  "DIR/best_trial")
    sweep.add_argument("--sweep", type=Path, metavar="FILE",
                       help="the sweep file (YAML: the run, and the search space by rl-zoo3 "
                            "names; example: agents/hyperparams/ppo_sweep.yml); with --out "
                            "DIR, or --resume DIR to continue a stopped sweep. --timesteps, "
                            "--eval-freq, --eval-episodes, --n-eval-envs and "
                            "--checkpoint-freq override the file's; the other run flags go "
                            "in the file")
    sweep.add_argument("--samples", type=int, default=8, metavar="N",
                       help="with --sweep: trials sampled from the search space (default: "
                            "%(default)s)")
    sweep.add_argument("--address", metavar="ADDR",
                       help="with --sweep: the Ray cluster (HOST:PORT of the head node, "
                            "ray://HOST:10001, auto; default: RAY_ADDRESS, else a local Ray "
                            "started for the sweep)")
    return p


#: train.py's flags that a sweep takes from its file instead (the file's key)
_SWEEP_FILE_KEYS = {"algo": ("--algo", "algo"), "env": ("--env", "env_id"),
                    "envs": ("--envs", "envs"), "residual": ("--residual", "residual"),
                    "config": ("--config", "config"), "hyperparam": ("-H", "hyperparams"),
                    "n_envs": ("--n-envs", "hyperparams: {n_envs: N}"),
                    "seed": ("--seed", "seed"), "device": ("--device", "-"),
                    "torch_threads": ("--torch-threads", "cpus_per_trial"),
                    "env_threads": ("--env-threads", "cpus_per_trial"),
                    "publish": ("--publish", "-")}


def run_sweep_cli(args: argparse.Namespace, parser: argparse.ArgumentParser,
                  argv: list[str]) -> int:
    """``--sweep FILE``: run (or ``--resume``) a Ray Tune sweep; print its trials."""
    given = [flag for key, (flag, _) in _SWEEP_FILE_KEYS.items()
             if getattr(args, key) != parser.get_default(key)]
    if given:
        keys = ", ".join(_SWEEP_FILE_KEYS[k][1] for k, (f, _) in _SWEEP_FILE_KEYS.items()
                         if f in given and _SWEEP_FILE_KEYS[k][1] != "-")
        raise ValueError(f"{', '.join(given)} with --sweep: a sweep takes its run from the "
                         f"sweep file{' (' + keys + ')' if keys else ''}")
    if (args.out is None) == (args.resume is None):
        raise ValueError("--sweep needs --out DIR (a new sweep) or --resume DIR (continue "
                         "one), not both")
    from agents.sweep import load_sweep, run_sweep, trial_table

    spec = load_sweep(args.sweep, timesteps=args.timesteps, eval_freq=args.eval_freq,
                      eval_episodes=args.eval_episodes, n_eval_envs=args.n_eval_envs,
                      checkpoint_freq=args.checkpoint_freq,
                      tensorboard=False if args.no_tensorboard else None)
    result = run_sweep(spec, args.samples, args.out or args.resume, address=args.address,
                       resume=args.resume is not None, verbose=max(1, args.verbose),
                       command=["python", "train.py", *argv])
    print(trial_table(result.trials))
    print(f"best trial {result.best['trial_id']} (score {result.best['mean_score']:.3f}): "
          f"{result.best_trial}; all trials: {result.out / 'sweep.json'}")
    if result.interrupted:
        print(f"\ninterrupted: the trials are saved; continue with python train.py --sweep "
              f"{args.sweep} --resume {result.out}", file=sys.stderr)
        return 130
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit status (130 after Ctrl-C, with the model saved)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from agents.training import TrainConfig, publish, train

    if args.sweep is None and (args.address is not None
                               or args.samples != parser.get_default("samples")):
        parser.error("--samples and --address are for --sweep")
    try:
        if args.sweep is not None:
            from agents.sweep import SweepError

            try:
                return run_sweep_cli(args, parser, sys.argv[1:] if argv is None else argv)
            except ImportError as exc:  # no Ray Tune: the message names the extra
                print(f"train.py: error: {exc}", file=sys.stderr)
                return 2
            except SweepError as exc:  # no trial gave a result
                print(f"train.py: sweep failed: {exc}", file=sys.stderr)
                return 1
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
