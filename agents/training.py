"""Training: :func:`train` (a :class:`TrainConfig` in, a model directory out).

``TrainConfig.algo`` (``train.py --algo``) picks the stable-baselines3 algorithm: ``ppo``
(the default), ``a2c``, ``sac`` or ``td3`` (:data:`agents.zoo_config.ALGOS`). It runs on
the native vector env through :mod:`agents.vec_env`, wrapped in ``VecMonitor`` and
``VecNormalize`` (observations, and rewards if the YAML's ``normalize`` says so; SAC and
TD3 keep raw observations in their replay buffer and normalise each batch with the current
statistics). ``TrainConfig.envs`` trains on several scenario ids at once (``n_envs`` lanes
of each, one batch: :func:`agents.vec_env.make_suite_vec_env`), and
``TrainConfig.residual`` trains a residual policy over a rule-based controller, with any of
the algorithms (:mod:`agents.residual`: the env wrapper and the controller do the residual
arithmetic, the algorithm only sees a longer observation; the model directory's manifest
records the base, which :class:`agents.ppo.PPOController` then runs underneath).
Hyperparameters come from a YAML file per algorithm in rl-zoo3's format
(:mod:`agents.zoo_config`: ``agents/hyperparams/<algo>.yml``, keyed by env id, every key an
rl-zoo3 key or an argument of that algorithm's class), which ``python -m rl_zoo3.train
--algo ALGO --env ID --gym-packages lsdiff_env --conf-file agents/hyperparams/ALGO.yml``
reads too. The run directory's files are written by :mod:`agents.run_files`, each
atomically; every manifest records the algorithm (``"algo"``), so that
:class:`agents.ppo.PPOController` (``make_controller("ppo", path=DIR)``) loads a run of
any of them; :func:`agents.publish.publish` ships a finished run as the pretrained model.

The output directory ``DIR``::

    model.zip, vecnormalize.pkl, manifest.json   final (or Ctrl-C) model: PPOController(DIR)
    best/                                        best evaluation so far (by score)
    checkpoints/step_<N>/, checkpoints/latest.json   the last checkpoints (resume); SAC and
                                                 TD3's hold the replay buffer too
    evaluations.jsonl                            one line per evaluation
    learning_curve.png                           eval return and score vs timesteps
    training.json                                command, seed, timesteps, wall time, versions
    tb/                                          TensorBoard logs

Seeds: training lane i starts from ``seed + i``, the evaluation env's lane i from
:data:`agents.bench.suite.PPO_EVAL_SEED_BASE` ``+ i`` and is reseeded before every evaluation, so
every evaluation sees the same episodes and none of them is a training or reported episode.

Checkpoints are written every ``checkpoint_freq`` steps into a fresh directory that is
renamed into place, then ``latest.json`` is replaced (``os.replace``): a run killed at any
moment (even SIGKILL) leaves a complete checkpoint and loses at most one interval.
``resume`` continues from it (model, VecNormalize statistics, step count, accumulated wall
time, and an off-policy algorithm's replay buffer: ``checkpoints/step_<N>/replay_buffer.pkl``,
checked against the size and SHA-256 in its ``state.json`` and recorded in
``training.json`` as ``resumed_replay_buffer``, so a resumed SAC run learns on from the
data it had, without a second ``learning_starts`` warm-up); the training env is reseeded,
so a resumed run is not bit-identical to an uninterrupted one. On Ctrl-C
(``KeyboardInterrupt``) the model is saved (final files and a checkpoint) before the
exception propagates.

Threads: the rollout (the env's numba kernels) and the update (torch) alternate in one
process. torch's default of one thread per core is the "other work" that slows the env's
parallel kernels (and PPO's MLP is far too small to gain from threads), so ``torch_threads``
defaults to 1; ``env_threads`` (``LSDIFF_NUM_THREADS``) defaults to the env's own choice,
which measures the fastest thread count while it runs (:mod:`lsdiff_env.vehicle.threads`).
``python benchmarks/ppo_threads.py`` times each setting: on a 2-core machine shared with
other jobs (load 10-12, the env's earlier ``workqueue`` threads) torch's default took 25-51 s
for 4,096 steps against 8.8-12.2 s with one torch thread; on an idle one (OpenMP threads,
65,536 steps, 64 lanes) every setting took 5.4-5.8 s, the default 5.43 s.
For more throughput run more processes (seeds) rather than more threads. The settings are
recorded in ``training.json``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import logging
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from lsdiff_env.score import episode_score

from .bench.suite import PPO_EVAL_SEED_BASE, SUITE_IDS
from .ppo import MODEL_FILE, VECNORM_FILE
from .publish import publish
from .run_files import (
    CHECKPOINTS,
    EVALUATIONS_FILE,
    LATEST,
    TRAINING_JSON,
    ctrl_c_held,
    latest_checkpoint,
    load_checkpoint_replay_buffer,
    plot_learning_curve,
    read_evaluations,
    read_json,
    replace_json,
    save_checkpoint,
    save_model_files,
)
from .vec_env import make_suite_vec_env
from .zoo_config import (
    ALGOS,
    DEFAULT_HYPERPARAMS,
    algo_class,
    check_algo,
    hyperparams_file,
    is_off_policy,
    load_hyperparams,
    split_hyperparams,
)

logger = logging.getLogger(__name__)

#: checkpoint, evaluation and thread settings of a new run that does not set them (a
#: thread count of 0 is the library's own default: torch's one per core, the env's ``auto``)
RUN_DEFAULTS: dict[str, int] = {"checkpoint_freq": 50_000, "eval_freq": 25_000,
                                "eval_episodes": 20, "n_eval_envs": 4,
                                "torch_threads": 1, "env_threads": 0}


@dataclasses.dataclass
class TrainConfig:
    """Everything a training run needs (``train.py`` flags map one to one).

    Attributes
    ----------
    out : output (model) directory; created if absent.
    algo : the stable-baselines3 algorithm, one of :data:`agents.zoo_config.ALGOS`
        (``ppo``, ``a2c``, ``sac``, ``td3``).
    env_id : registered LSDiff id: the YAML's key, and the id trained on unless ``envs``.
    envs : ids to train on together, ``n_envs`` lanes each (``None``: ``env_id`` alone);
        the evaluation env has ``n_eval_envs`` lanes of each.
    residual : a base controller's registry name (e.g. ``"state_machine"``): train a
        residual policy over it (:mod:`agents.residual`), each id's lanes with that id's
        calibration; ``None``: a plain policy.
    timesteps : total environment steps (``None``: the YAML's ``n_timesteps``; on resume:
        the resumed run's total).
    n_envs : vector env lanes per id (``None``: the YAML's ``n_envs``).
    seed : training seed (lane i of the batch starts from ``seed + i``; below the eval
        seeds).
    config_file : rl-zoo3-format YAML with the hyperparameters (``None``: the algorithm's
        own, ``agents/hyperparams/<algo>.yml``).
    hyperparams : overrides of the YAML entry (e.g. ``{"n_steps": 64}``).
    checkpoint_freq : steps between checkpoints (at most this many are lost on a kill).
    eval_freq : steps between evaluations (0: none).
    eval_episodes : episodes per evaluation: a whole multiple of the evaluation env's
        lanes (``n_eval_envs`` x ids), so every lane (and id) weighs the same.
    n_eval_envs : lanes of the evaluation env per id.

    The evaluation, checkpoint and thread settings left ``None`` take :data:`RUN_DEFAULTS`
    in a new run (``eval_episodes`` rounded up to a multiple of the lanes), and the run's
    own settings (its ``training.json``) in a resumed one, so ``--resume DIR`` alone
    continues the run on its own schedule and threads.
    resume : a run directory to continue (then ``out`` must be it or ``None``).
    device : torch device: ``"cpu"``, ``"cuda"`` or ``"auto"``.
    torch_threads : ``torch.set_num_threads`` (0: torch's default, one per core).
    env_threads : threads of the env's kernels (``LSDIFF_NUM_THREADS``; 0: the env's own
        choice, which measures the fastest count).
    progress_bar : show a progress bar (tqdm/rich).
    tensorboard : write TensorBoard logs to ``out/tb``.
    verbose : stable-baselines3 verbosity (0, 1, 2).
    command : the command line to record (``train.py`` passes ``sys.argv``).
    on_evaluation : called after every evaluation as ``on_evaluation(row, run_dir)``, with
        the row just appended to ``evaluations.jsonl``, once a checkpoint at that step is
        on disk (so ``run_dir`` is then a run that ``resume`` continues from that step):
        the hook of a Ray Tune trial (:mod:`agents.sweep`), which reports the row and a
        copy of the run directory; ``None`` (``train.py``): nothing more. Not recorded, not
        kept on resume.
    """

    out: Path | None = None
    algo: str = "ppo"
    env_id: str = "LSDiffCorner-v0"
    envs: list[str] | None = None
    residual: str | None = None
    timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    config_file: Path | None = None
    hyperparams: dict[str, Any] = dataclasses.field(default_factory=dict)
    checkpoint_freq: int | None = None
    eval_freq: int | None = None
    eval_episodes: int | None = None
    n_eval_envs: int | None = None
    resume: Path | None = None
    device: str = "cpu"
    torch_threads: int | None = None
    env_threads: int | None = None
    progress_bar: bool = True
    tensorboard: bool = True
    verbose: int = 0
    command: list[str] | None = None
    on_evaluation: Callable[[dict[str, Any], Path], None] | None = dataclasses.field(
        default=None, compare=False, repr=False)

    def validate(self) -> None:
        """Raise ``ValueError`` naming a bad field and its allowed range."""
        if self.algo not in ALGOS:
            raise ValueError(f"algo = {self.algo!r}: expected one of {', '.join(ALGOS)}")
        positive = {}
        for key in ("checkpoint_freq", "eval_episodes", "n_eval_envs", "timesteps", "n_envs"):
            if getattr(self, key) is not None:
                positive[key] = getattr(self, key)
        for key, value in positive.items():
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{key} = {value!r}: expected an integer >= 1")
        for key in ("torch_threads", "env_threads"):
            value = getattr(self, key)
            if value is not None and (not isinstance(value, int) or value < 0):
                raise ValueError(f"{key} = {value!r}: expected an integer >= 0 (0: the "
                                 f"library's default)")
        if self.eval_freq is not None and (not isinstance(self.eval_freq, int)
                                           or self.eval_freq < 0):
            raise ValueError(f"eval_freq = {self.eval_freq!r}: expected an integer >= 0 "
                             f"(0 disables evaluation)")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed = {self.seed!r}: expected an integer >= 0")
        if self.device not in ("cpu", "cuda", "auto") and not self.device.startswith("cuda:"):
            raise ValueError(f"device = {self.device!r}: expected cpu, cuda, cuda:N or auto")
        bad = [e for e in (self.envs or []) if e not in SUITE_IDS]
        if bad or (self.envs is not None and (not self.envs
                                              or len(set(self.envs)) != len(self.envs))):
            raise ValueError(f"envs = {self.envs!r}: expected distinct registered ids among "
                             f"{', '.join(SUITE_IDS)}")
        if self.residual is not None:
            from .registry import list_controllers

            rules = [c for c in list_controllers() if c != "ppo"]
            if self.residual not in rules:
                raise ValueError(f"residual = {self.residual!r}: expected a rule-based "
                                 f"controller, one of {', '.join(rules)}")
        if self.out is None and self.resume is None:
            raise ValueError("out is None: give an output directory (--out DIR)")
        if (self.resume is not None and self.out is not None
                and Path(self.out).resolve() != Path(self.resume).resolve()):
            raise ValueError(f"out = {self.out} and resume = {self.resume}: a resumed run "
                             f"continues in its own directory; omit out or make it the same")


# ---------------------------------------------------------------- threads, versions

def configure_threads(torch_threads: int | None, env_threads: int | None) -> dict[str, Any]:
    """Set torch's thread count and the env kernels' (``LSDIFF_NUM_THREADS``) together.

    ``env_threads`` ``None`` leaves the env's own choice (``LSDIFF_NUM_THREADS`` as set, or
    ``auto``: it measures which thread count is fastest, see
    :mod:`lsdiff_env.vehicle.threads`); ``1`` runs its serial kernels. It must be set
    before the envs are built. Returns the settings for ``training.json``.
    """
    import torch

    from lsdiff_env.vehicle.threads import ENV_VAR

    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    if env_threads is not None:
        os.environ[ENV_VAR] = str(env_threads)
    return {"torch_threads": torch.get_num_threads(),
            "env_threads": os.environ.get(ENV_VAR, "auto"),
            "numba_threading_layer": os.environ.get("NUMBA_THREADING_LAYER", "default"),
            "cpu_count": os.cpu_count()}


def versions() -> dict[str, str]:
    """Versions of Python and the packages a run depends on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for package in ("lsdiff-env", "stable-baselines3", "torch", "gymnasium", "numpy", "numba"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "not installed"
    return out


# ---------------------------------------------------------------- callbacks

class CheckpointEveryCallback(BaseCallback):
    """Save a checkpoint whenever the step count crosses a multiple of ``freq``.

    An on-policy model is saved in the step that crosses it. An off-policy one (SAC, TD3)
    is saved at the end of its rollout (``train_freq`` steps; one step with the shipped
    YAMLs) instead: stable-baselines3 calls ``on_step`` before it stores the step's
    transitions, so a checkpoint written there would count a step its replay buffer lacks.
    """

    def __init__(self, run_dir: Path, freq: int, vec_normalize: VecNormalize,
                 clock: _WallClock, base: str | None = None) -> None:
        super().__init__()
        self.run_dir, self.freq = run_dir, freq
        self.vec_normalize, self.clock, self.base = vec_normalize, clock, base
        self._next = 0
        self._after_rollout = False

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.freq + 1) * self.freq
        self._after_rollout = isinstance(self.model, OffPolicyAlgorithm)

    def _save_if_due(self) -> None:
        if self.model.num_timesteps >= self._next:
            save_checkpoint(self.run_dir, self.model, self.vec_normalize, self.clock(),
                            self.base)
            self._next = (self.model.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if not self._after_rollout:
            self._save_if_due()
        return True

    def _on_rollout_end(self) -> None:
        if self._after_rollout:
            self._save_if_due()


class ScoredEvalCallback(EvalCallback):
    """EvalCallback that reseeds the eval env before each evaluation and also records the
    benchmark score (:func:`lsdiff_env.episode_score`), the success rate and the run's
    wall time so far (s, ``clock``); every evaluation is appended to ``evaluations.jsonl``.

    The model (with its VecNormalize statistics) is saved into ``best_dir`` when an
    evaluation beats the best so far on the benchmark score, ties broken by the return:
    model selection ranks by what the benchmark reports.
    """

    def __init__(self, eval_env: VecNormalize, log_file: Path, eval_seed: int,
                 best_dir: Path, train_stats: VecNormalize, clock: _WallClock,
                 base: str | None = None,
                 on_evaluation: Callable[[dict[str, Any]], None] | None = None,
                 **kwargs: Any) -> None:
        super().__init__(eval_env, **kwargs)
        self.clock, self.base = clock, base
        self.on_evaluation = on_evaluation
        self._pending: dict[str, Any] | None = None  # an off-policy model's, see _on_step
        self.log_file, self.eval_seed = log_file, eval_seed
        self.best_dir, self.train_stats = best_dir, train_stats
        self.best_key = (-np.inf, -np.inf)  # (mean score, mean return)
        self._scores: list[float] = []
        self._returns: list[float] = []

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        if locals_["done"]:
            info = locals_["info"]
            self._scores.append(episode_score(info))
            self._returns.append(float(info["episode"]["r"]))  # from VecMonitor

    def _on_step(self) -> bool:
        due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if due:
            self.eval_env.seed(self.eval_seed)
            self._scores, self._returns = [], []
        keep_going = super()._on_step()
        if due:
            scores = np.asarray(self._scores)
            self.logger.record("eval/mean_score", float(scores.mean()))
            self.logger.record("eval/success_rate", float((scores > 0).mean()))
            row = {"timesteps": int(self.num_timesteps), "wall_time_s": round(self.clock(), 1),
                   "mean_reward": float(np.mean(self._returns)),
                   "std_reward": float(np.std(self._returns)),
                   "mean_score": float(scores.mean()),
                   "success_rate": float((scores > 0).mean()), "episodes": int(scores.size)}
            with open(self.log_file, "a") as f:
                f.write(json.dumps(row) + "\n")
            if (row["mean_score"], row["mean_reward"]) > self.best_key:
                self.best_key = (row["mean_score"], row["mean_reward"])
                with ctrl_c_held():
                    save_model_files(self.model, self.train_stats, self.best_dir, self.base)
            logger.info("eval at %d steps: return %.2f, score %.2f m/s, success %.0f %% (the "
                        "same %d seeded episodes at every evaluation, from seed %d)",
                        row["timesteps"], row["mean_reward"], row["mean_score"],
                        100 * row["success_rate"], row["episodes"], self.eval_seed)
            if self.on_evaluation is not None:
                # an off-policy model stores this step's transitions after on_step: its hook
                # (which checkpoints) waits for the end of the rollout, as checkpoints do
                if isinstance(self.model, OffPolicyAlgorithm):
                    self._pending = row
                else:
                    self.on_evaluation(row)
        return keep_going

    def _on_rollout_end(self) -> None:
        if self._pending is not None and self.on_evaluation is not None:
            row, self._pending = self._pending, None
            self.on_evaluation(row)


class _WallClock:
    """Wall time of a run accumulated over resumes (s)."""

    def __init__(self, before: float) -> None:
        self.before, self.start = before, time.perf_counter()

    def __call__(self) -> float:
        return self.before + time.perf_counter() - self.start


# ---------------------------------------------------------------- train

def _make_envs(env_ids: list[str], n_envs: int, seed: int, n_eval_envs: int,
               zoo: dict[str, Any], residual: str | None) -> tuple[VecNormalize, VecNormalize]:
    norm = zoo["normalize_kwargs"]
    train_env = VecMonitor(make_suite_vec_env(env_ids, n_envs=n_envs, seed=seed,
                                              residual=residual, **zoo["env_kwargs"]))
    eval_env = VecMonitor(make_suite_vec_env(env_ids, n_envs=n_eval_envs,
                                             seed=PPO_EVAL_SEED_BASE, residual=residual,
                                             **zoo["env_kwargs"]))
    # without normalisation a pass-through VecNormalize keeps one code path
    kwargs = dict(norm) if norm is not None else {"norm_obs": False, "norm_reward": False}
    train_env = VecNormalize(train_env, **kwargs)
    eval_env = VecNormalize(eval_env, **{**kwargs, "training": False, "norm_reward": False})
    return train_env, eval_env


def _run_settings(config: TrainConfig, stored: dict[str, Any] | None,
                  n_ids: int) -> dict[str, int]:
    """The run's checkpoint, evaluation and thread settings (the keys of
    :data:`RUN_DEFAULTS`):
    ``config``'s where set, else the resumed run's ``stored`` config, else the defaults,
    a default ``eval_episodes`` rounded up to a multiple of the evaluation lanes.
    ValueError for a count that would weigh the ids unequally."""
    given = {k: getattr(config, k) for k in RUN_DEFAULTS if getattr(config, k) is not None}
    out = {**RUN_DEFAULTS, **(stored or {}), **given}
    out = {k: out[k] for k in RUN_DEFAULTS}
    lanes = out["n_eval_envs"] * n_ids
    whole = -(-out["eval_episodes"] // lanes) * lanes  # the next multiple of the lanes
    if stored is None and "eval_episodes" not in given:
        out["eval_episodes"] = whole
    if out["eval_freq"] > 0 and out["eval_episodes"] != whole:
        raise ValueError(
            f"eval_episodes = {out['eval_episodes']}: the evaluation env has {lanes} lanes "
            f"({out['n_eval_envs']} per id x {n_ids} ids), and stable-baselines3's "
            f"evaluate_policy counts the episodes of each lane, so the lanes (and ids) "
            f"would not weigh the same; use a multiple of {lanes} (e.g. --eval-episodes "
            f"{whole})")
    return out


#: what a run is (its algorithm, env, policy and hyperparameters), fixed when it starts: the
#: fields and their train.py flags
_FIXED_ON_RESUME = {"algo": "--algo", "env_id": "--env", "envs": "--envs", "residual": "--residual",
                    "n_envs": "--n-envs", "seed": "--seed", "config_file": "--config",
                    "hyperparams": "-H"}


def _refuse_changes_on_resume(config: TrainConfig) -> None:
    """ValueError where a resumed ``config`` sets a field of :data:`_FIXED_ON_RESUME` (a
    resumed run keeps its own, so the value would be silently ignored)."""
    default = TrainConfig()
    changed = [f"{k} ({flag})" for k, flag in _FIXED_ON_RESUME.items()
               if getattr(config, k) != getattr(default, k)]
    if changed:
        raise ValueError(f"{', '.join(changed)} set with resume = {config.resume}: a resumed "
                         f"run keeps its own algorithm, env, policy and hyperparameters (its "
                         f"training.json); drop them, or start a new run with another out "
                         f"directory")


def train(config: TrainConfig) -> Path:
    """Train (or resume) ``config.algo`` as ``config`` says; return the model directory.

    The returned directory holds ``model.zip``, ``vecnormalize.pkl`` and ``manifest.json``
    (:class:`agents.ppo.PPOController` loads it, whatever the algorithm),
    ``training.json`` and the learning curve.

    Raises
    ------
    ValueError
        for a bad config (naming the field) or a resume directory without checkpoint.
    KeyboardInterrupt
        re-raised after the model has been saved (resume with ``resume=DIR``).
    """
    config.validate()
    import torch

    if config.device.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device = {config.device!r}, but torch {torch.__version__} sees no "
                         f"CUDA device: use --device cpu (or auto)")

    resumed_from: int | None = None
    stored: dict[str, Any] | None = None  # a resumed run's own config
    if config.resume is not None:
        _refuse_changes_on_resume(config)
        run_dir = Path(config.resume).resolve()
        stored = read_json(run_dir / TRAINING_JSON).get("config")
        if not stored:
            raise ValueError(f"{run_dir / TRAINING_JSON} missing: {run_dir} is not a train.py "
                             f"run directory")
        ckpt, state = latest_checkpoint(run_dir)
        algo = check_algo(stored.get("algo", "ppo"))  # runs from before --algo are PPO
        env_id, n_envs, seed = stored["env_id"], stored["n_envs"], stored["seed"]
        env_ids, residual = stored.get("envs") or [env_id], stored.get("residual")
        hp = stored["hyperparams"]
        timesteps = config.timesteps or stored["timesteps"]
        resumed_from = int(state["num_timesteps"])
        wall_before = float(state["wall_time_s"])
        # evaluations logged after the checkpoint belong to the lost interval
        rows = [r for r in read_evaluations(run_dir) if r["timesteps"] <= resumed_from]
        (run_dir / EVALUATIONS_FILE).write_text("".join(json.dumps(r) + "\n" for r in rows))
    else:
        run_dir = Path(config.out).resolve()
        if (run_dir / CHECKPOINTS / LATEST).exists() or (run_dir / MODEL_FILE).exists():
            raise ValueError(f"{run_dir} already holds a run: continue it with --resume "
                             f"{run_dir} or choose another --out")
        algo, env_id, seed = config.algo, config.env_id, config.seed
        env_ids, residual = config.envs or [env_id], config.residual
        config_file = config.config_file or hyperparams_file(algo)
        hp = {**load_hyperparams(config_file, env_id), **config.hyperparams}
        n_envs = config.n_envs or int(hp.get("n_envs", 1))
        hp["n_envs"] = n_envs
        timesteps = config.timesteps or int(float(hp.get("n_timesteps", 0)))
        hp["n_timesteps"] = timesteps
        wall_before = 0.0
        if timesteps < 1:
            raise ValueError(f"timesteps = {timesteps}: pass --timesteps or set n_timesteps in "
                             f"{config_file}")
    lanes = n_envs * len(env_ids)
    settings = _run_settings(config, stored, len(env_ids))
    if seed + lanes > PPO_EVAL_SEED_BASE:
        raise ValueError(f"seed = {seed} with {lanes} lanes reaches the evaluation seeds "
                         f"({PPO_EVAL_SEED_BASE}+): use seed < {PPO_EVAL_SEED_BASE - lanes}")
    zoo, _ = split_hyperparams(hp, algo)  # checked before anything is written
    run_dir.mkdir(parents=True, exist_ok=True)
    threads = configure_threads(settings["torch_threads"] or None,
                                settings["env_threads"] or None)

    record: dict[str, Any] = {
        "command": config.command or ["python", "-c", "agents.training.train(...)"],
        "algo": algo, "env_id": env_id, "envs": env_ids, "residual": residual, "seed": seed,
        "timesteps": timesteps, "n_envs": n_envs, "status": "running",
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "resumed_from": resumed_from, "device": config.device, "threads": threads,
        "versions": versions(),
        "config": {"algo": algo, "env_id": env_id, "envs": env_ids, "residual": residual,
                   "n_envs": n_envs, "seed": seed, "timesteps": timesteps,
                   "hyperparams": hp, **settings,
                   "eval_seed_base": PPO_EVAL_SEED_BASE}}
    previous = read_json(run_dir / TRAINING_JSON)
    record["history"] = previous.get("history", []) + ([{
        k: previous.get(k) for k in ("command", "status", "started", "num_timesteps",
                                     "wall_time_s")}] if previous else [])
    replace_json(run_dir / TRAINING_JSON, record)
    clock = _WallClock(wall_before)

    train_env, eval_env = _make_envs(env_ids, n_envs, seed, settings["n_eval_envs"], zoo,
                                     residual)
    tb_log = str(run_dir / "tb") if config.tensorboard else None
    cls = algo_class(algo)
    if resumed_from is not None:
        train_env = VecNormalize.load(str(ckpt / VECNORM_FILE), train_env.venv)
        model = cls.load(ckpt / MODEL_FILE, env=train_env, device=config.device,
                         tensorboard_log=tb_log, verbose=config.verbose)
        if is_off_policy(algo):  # the data it learns from, or it would start from nothing
            buffer = load_checkpoint_replay_buffer(model, ckpt)
            record["resumed_replay_buffer"] = {k: buffer[k] for k in ("size", "transitions")}
            logger.info("replay buffer restored: %d transitions", buffer["transitions"])
        logger.info("resuming %s (%s) at %d of %d steps", run_dir, algo, resumed_from,
                    timesteps)
    else:
        # action noise has the env's action dimensions (rl-zoo3 builds it from the env too)
        _, algo_kwargs = split_hyperparams(hp, algo,
                                           n_actions=int(np.prod(train_env.action_space.shape)))
        model = cls(zoo["policy"], train_env, seed=seed, device=config.device,
                    tensorboard_log=tb_log, verbose=config.verbose, **algo_kwargs)
    record["device"] = str(model.device)
    callbacks: list[BaseCallback] = [
        CheckpointEveryCallback(run_dir, settings["checkpoint_freq"], train_env, clock,
                                residual)]
    on_evaluation = None
    if config.on_evaluation is not None:
        hook = config.on_evaluation

        def on_evaluation(row: dict[str, Any]) -> None:
            # a checkpoint at the evaluated step first (unless the checkpoint callback, which
            # runs before the evaluation, has just written it): the hook sees a resumable run
            latest = read_json(run_dir / CHECKPOINTS / LATEST)
            if latest.get("num_timesteps") != int(model.num_timesteps):
                save_checkpoint(run_dir, model, train_env, clock(), residual)
            hook(row, run_dir)

    if settings["eval_freq"] > 0:
        best_dir = run_dir / "best"
        best_dir.mkdir(exist_ok=True)
        evaluate = ScoredEvalCallback(
            eval_env, run_dir / EVALUATIONS_FILE, PPO_EVAL_SEED_BASE, best_dir, train_env,
            clock, residual, on_evaluation=on_evaluation,
            n_eval_episodes=settings["eval_episodes"],
            eval_freq=max(1, settings["eval_freq"] // lanes), deterministic=True,
            verbose=config.verbose)
        # a resumed run keeps its best model unless it beats it
        evaluate.best_key = max([(r["mean_score"], r["mean_reward"])
                                 for r in read_evaluations(run_dir)], default=evaluate.best_key)
        callbacks.append(evaluate)

    status = "failed"
    try:
        model.learn(total_timesteps=max(0, timesteps - model.num_timesteps),
                    callback=CallbackList(callbacks), progress_bar=config.progress_bar,
                    reset_num_timesteps=resumed_from is None, tb_log_name=algo)
        status = "finished"
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        # reached on success, Ctrl-C and errors alike: leave a loadable model behind
        with ctrl_c_held():
            save_model_files(model, train_env, run_dir, residual)
        save_checkpoint(run_dir, model, train_env, clock(), residual)
        record.update(status=status, num_timesteps=int(model.num_timesteps),
                      wall_time_s=round(clock(), 2),
                      steps_per_s=round((model.num_timesteps - (resumed_from or 0))
                                        / max(clock() - wall_before, 1e-9), 1),
                      evaluations=read_evaluations(run_dir)[-1:])
        replace_json(run_dir / TRAINING_JSON, record)
        plot_learning_curve(run_dir)
        train_env.close()
        eval_env.close()
        logger.info("%s %s model (%d steps) saved in %s", status, algo, model.num_timesteps,
                    run_dir)
    return run_dir


__all__ = ["ALGOS", "DEFAULT_HYPERPARAMS", "RUN_DEFAULTS", "TrainConfig", "configure_threads",
           "hyperparams_file", "latest_checkpoint", "load_hyperparams", "plot_learning_curve",
           "publish", "save_checkpoint", "split_hyperparams", "train"]
