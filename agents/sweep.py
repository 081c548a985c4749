"""Hyperparameter sweeps with Ray Tune: ``train.py --sweep FILE --samples N --out DIR``.

A sweep file (YAML, :func:`load_sweep`; ``agents/hyperparams/ppo_sweep.yml`` is the shipped
example) names the run every trial makes (``algo``, ``env_id``, the rl-zoo3 file whose
entry it starts from, ``timesteps``, the evaluation schedule) and the search space, keyed
by rl-zoo3's hyperparameter names, one distribution each::

    search_space:
      learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
      n_steps: {choice: [128, 256, 512]}
      gamma: {choice: [0.99, 0.995, 0.999]}
      ent_coef: {uniform: [0.0, 0.01]}

Every trial is one :func:`agents.training.train` run (``train.py`` with the sampled
values as ``-H KEY=VALUE``) in the trial's working folder, under Ray Tune
(``tune.Tuner``, ``tune.RunConfig(storage_path=DIR/tune)``):

* **reports**: after every evaluation the trial writes a ``train.py`` checkpoint and
  calls ``tune.report`` with the evaluation's row of ``evaluations.jsonl`` (``timesteps``,
  ``mean_score``, ``mean_reward``, ``success_rate``, ...) and a copy of the run folder as
  the Tune checkpoint (:func:`snapshot_run`: everything but TensorBoard logs and the older
  ``train.py`` checkpoints);
* **early stopping**: ASHA on the evaluation score (``ASHAScheduler(metric="mean_score",
  mode="max", time_attr="timesteps")``, rungs in environment steps);
* **resources**: ``cpus_per_trial`` CPUs per trial (``tune.with_resources``); the trial
  runs the env's kernels and torch on that many threads (``NUMBA_NUM_THREADS``,
  ``LSDIFF_NUM_THREADS`` and ``OMP_NUM_THREADS`` in the job's ``runtime_env``, and
  ``TrainConfig.env_threads`` / ``torch_threads``), so a node's cores go to as many trials;
* **failures**: a trial that fails (its worker killed, its node lost, an error) is retried
  up to ``max_failures`` times (``tune.FailureConfig``); the retry finds its last Tune
  checkpoint (``tune.get_checkpoint()``), lays it out as the run folder and continues it
  as ``train.py --resume`` does (model, VecNormalize statistics, step count, wall time,
  evaluations up to the checkpoint), not from step 0;
* **the best trial**: when the sweep ends, the best finished trial (by its last
  evaluation's ``mean_score``, ties broken by the return) is copied, from its final Tune
  checkpoint, to ``DIR/best_trial``: a normal ``train.py`` run folder, which
  ``make_controller("ppo", path=DIR/best_trial)`` and ``lsdiff-bench --controllers
  sb3:DIR/best_trial`` load; ``DIR/sweep.json`` lists every trial (its values, status:
  ``finished``, ``stopped`` by ASHA, ``interrupted`` with the sweep, or ``error``; its
  evaluations, where it resumed).

Output ``DIR``::

    tune/sweep/              Ray Tune's experiment (trials, their checkpoints, results)
    best_trial/              the best trial's run folder (model.zip, vecnormalize.pkl, ...)
    sweep.json               the trials, their values and scores, the best one
    sweep_spec.json          the sweep as it started (--resume checks it is the same)
    asha_stopped.json        the trials ASHA stopped early

A sweep whose driver was stopped (Ctrl-C: ``train.py`` exits with 130, ``best_trial``
the best so far) continues with ``train.py --sweep FILE --resume DIR`` (``tune.Tuner.
restore``: finished trials stay finished, the others resume from their checkpoints; the
same file and flags, checked against ``sweep_spec.json``). ``--address`` names a running
cluster (``HOST:PORT``, ``ray://HOST:10001``, ``auto``, as ``lsdiff-bench --executor
ray``); without it, ``RAY_ADDRESS``, else a local Ray started for the sweep. On a cluster
of several machines ``DIR`` must be on storage that every node sees (Tune writes the
checkpoints there).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: how to install Ray Tune with the package
TUNE_EXTRA = ('pip install -e ".[tune]" in the lsdiff-env checkout (or pip install '
              '"lsdiff-env[tune]"; Ray Tune itself: pip install "ray[tune]")')
#: the distributions of a search space: name -> (Ray Tune function, number of arguments)
DISTRIBUTIONS: dict[str, tuple[str, int | None]] = {
    "uniform": ("uniform", 2), "quniform": ("quniform", 3),
    "loguniform": ("loguniform", 2), "qloguniform": ("qloguniform", 3),
    "randint": ("randint", 2), "qrandint": ("qrandint", 3), "lograndint": ("lograndint", 2),
    "choice": ("choice", None), "grid_search": ("grid_search", None),
    "grid": ("grid_search", None),
}
#: keys of a sweep file and what they are
SWEEP_KEYS = {
    "algo": "the stable-baselines3 algorithm (train.py --algo)",
    "env_id": "the registered id, and the base file's entry (--env)",
    "envs": "ids trained on together (--envs, a list)",
    "residual": "a rule-based base controller (--residual)",
    "config": "the rl-zoo3 file whose env_id entry every trial starts from (--config; "
              "relative to the sweep file; default agents/hyperparams/<algo>.yml)",
    "timesteps": "environment steps of every trial (--timesteps; ASHA's max_t)",
    "seed": "training seed (--seed; may also be in search_space)",
    "hyperparams": "fixed overrides of the base entry (-H KEY=VALUE), rl-zoo3 names",
    "search_space": "rl-zoo3 names -> one distribution each",
    "eval_freq": "steps between evaluations, each one a Tune report (--eval-freq)",
    "eval_episodes": "episodes per evaluation (--eval-episodes)",
    "n_eval_envs": "evaluation lanes per id (--n-eval-envs)",
    "checkpoint_freq": "steps between train.py's own checkpoints (--checkpoint-freq; "
                       "default eval_freq)",
    "cpus_per_trial": "CPUs (and threads) of a trial",
    "max_failures": "retries of a failed trial, each from its last checkpoint",
    "max_concurrent_trials": "trials at once (default: as the CPUs allow)",
    "tensorboard": "write train.py's TensorBoard logs in each trial",
    "scheduler": "ASHA: grace_period (steps), reduction_factor, brackets",
}
SCHEDULER_KEYS = ("grace_period", "reduction_factor", "brackets")
#: the Tune experiment's folder name under ``DIR/tune``
EXPERIMENT = "sweep"
BEST_TRIAL = "best_trial"
SWEEP_JSON = "sweep.json"
#: the sweep's spec as it started (``--resume`` checks that it is the same)
SPEC_JSON = "sweep_spec.json"
RUN_FOLDER = "run"


class SweepError(RuntimeError):
    """The sweep ran but gave no usable trial (every trial failed); the message says why."""


def import_tune() -> Any:
    """The ``ray.tune`` module, or an ImportError that names the extra to install."""
    from .bench.executors import import_optional

    return import_optional("ray.tune", "train.py --sweep (Ray Tune)", TUNE_EXTRA)


# ---------------------------------------------------------------- the sweep file

@dataclasses.dataclass
class SweepSpec:
    """A sweep file, checked (:func:`load_sweep`); the fields are :data:`SWEEP_KEYS`."""

    algo: str = "ppo"
    env_id: str = "LSDiffCorner-v0"
    envs: list[str] | None = None
    residual: str | None = None
    config: str | None = None
    timesteps: int = 0
    seed: int = 0
    hyperparams: dict[str, Any] = dataclasses.field(default_factory=dict)
    search_space: dict[str, Any] = dataclasses.field(default_factory=dict)
    eval_freq: int = 0
    eval_episodes: int = 0
    n_eval_envs: int = 0
    checkpoint_freq: int = 0
    cpus_per_trial: int = 1
    max_failures: int = 3
    max_concurrent_trials: int | None = None
    tensorboard: bool = False
    scheduler: dict[str, Any] = dataclasses.field(default_factory=dict)
    source: str | None = None  # the file it was read from

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _number(value: Any) -> Any:
    """YAML 1.1 reads ``1e-5`` (no dot) as a string: it is the number."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _check_distribution(key: str, dist: Any) -> None:
    if not isinstance(dist, Mapping):
        return  # a fixed value
    if len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ValueError(f"search_space.{key} = {dict(dist)!r}: expected one of "
                         f"{', '.join('{' + d + ': [...]}' for d in DISTRIBUTIONS)} or a "
                         f"fixed value")
    name, args = next(iter(dist.items()))
    _, n_args = DISTRIBUTIONS[name]
    if not isinstance(args, list) or not args:
        raise ValueError(f"search_space.{key}: {name} takes a list, e.g. {{{name}: "
                         f"{'[1.0e-5, 1.0e-3]' if n_args else '[128, 256]'}}}")
    if n_args is None:
        return
    args = [_number(a) for a in args]
    if len(args) != n_args or not all(isinstance(a, int | float) and not isinstance(a, bool)
                                      for a in args):
        raise ValueError(f"search_space.{key}: {name} takes {n_args} numbers "
                         f"([low, high{', q' if n_args == 3 else ''}]), got {args!r}")
    low, high = args[0], args[1]
    if not low < high:
        raise ValueError(f"search_space.{key}: {name} [{low}, {high}]: expected low < high")
    if name.startswith(("log", "qlog")) and low <= 0:
        raise ValueError(f"search_space.{key}: {name} [{low}, {high}]: a log scale needs "
                         f"low > 0 (use uniform for a range that starts at 0)")


def _representatives(dist: Any) -> list[Any]:
    """Values a distribution can give, for checks before the sweep: every choice, else its
    bounds."""
    if not isinstance(dist, Mapping):
        return [dist]
    name, args = next(iter(dist.items()))
    if DISTRIBUTIONS[name][1] is None:
        return list(args)
    low, high = _number(args[0]), _number(args[1])
    if name in ("randint", "qrandint", "lograndint"):
        return [int(low), int(high) - 1]
    return [low, high]


def load_sweep(path: str | Path, **overrides: Any) -> SweepSpec:
    """Read and check a sweep file (``overrides``: fields set on the command line, e.g.
    ``timesteps``); ValueError naming the key for anything a trial would fail on."""
    from .bench.suite import SUITE_IDS
    from .training import RUN_DEFAULTS, TrainConfig
    from .zoo_config import (
        ZOO_KEYS,
        algo_arguments,
        hyperparams_file,
        load_hyperparams,
        read_yaml_mapping,
    )
    from .zoo_config import split_hyperparams as split

    path = Path(path)
    data = read_yaml_mapping(path, "sweep file",
                             "the shipped example: agents/hyperparams/ppo_sweep.yml",
                             ", ".join(SWEEP_KEYS))
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(map(str, unknown))}; a sweep file "
                         f"has: " + "; ".join(f"{k}: {v}" for k, v in SWEEP_KEYS.items()))
    data = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    spec = SweepSpec(**{k: v for k, v in data.items() if v is not None}, source=str(path))
    where = f"{path}"
    spec.hyperparams = dict(spec.hyperparams or {})
    spec.search_space = dict(spec.search_space or {})
    spec.scheduler = dict(spec.scheduler or {})
    if not spec.search_space:
        raise ValueError(f"{where}: search_space is empty: give at least one rl-zoo3 "
                         f"hyperparameter and its distribution, e.g. learning_rate: "
                         f"{{loguniform: [1.0e-5, 1.0e-3]}}")
    allowed = set(ZOO_KEYS) | algo_arguments(spec.algo) | {"seed"}
    bad = sorted(set(spec.search_space) - allowed)
    if bad:
        raise ValueError(f"{where}: search_space has {', '.join(bad)}: expected rl-zoo3 names "
                         f"({', '.join(sorted(ZOO_KEYS))}), {spec.algo} arguments or seed")
    for key, dist in spec.search_space.items():
        _check_distribution(key, dist)
    if spec.config is None:
        spec.config = str(hyperparams_file(spec.algo))
    else:
        base = Path(spec.config)  # beside the sweep file, else as given; absolute, as
        beside = path.parent / base  # the trials run in folders of their own
        spec.config = str((beside if not base.is_absolute() and beside.is_file()
                           else base).resolve())
    entry = load_hyperparams(Path(spec.config), spec.env_id)
    for key, default in RUN_DEFAULTS.items():
        if key not in ("torch_threads", "env_threads") and data.get(key) is None:
            setattr(spec, key, default)
    if data.get("checkpoint_freq") is None:
        spec.checkpoint_freq = spec.eval_freq
    if data.get("timesteps") is None:
        spec.timesteps = int(float({**entry, **spec.hyperparams}.get("n_timesteps", 0)))
    for key in ("timesteps", "eval_freq", "eval_episodes", "n_eval_envs", "checkpoint_freq",
                "cpus_per_trial"):
        value = getattr(spec, key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{where}: {key} = {value!r}: expected an integer >= 1 (a sweep "
                             f"reports at every evaluation, so eval_freq > 0)")
    if spec.eval_freq > spec.timesteps:
        raise ValueError(f"{where}: eval_freq = {spec.eval_freq} > timesteps = "
                         f"{spec.timesteps}: a trial would never report")
    if not isinstance(spec.max_failures, int) or spec.max_failures < 0:
        raise ValueError(f"{where}: max_failures = {spec.max_failures!r}: expected an "
                         f"integer >= 0")
    lanes = spec.n_eval_envs * len(spec.envs or [spec.env_id])
    if spec.eval_episodes % lanes:
        raise ValueError(f"{where}: eval_episodes = {spec.eval_episodes}: use a multiple of "
                         f"the {lanes} evaluation lanes (n_eval_envs x ids), so that every "
                         f"lane weighs the same")
    bad_sched = sorted(set(spec.scheduler) - set(SCHEDULER_KEYS))
    if bad_sched:
        raise ValueError(f"{where}: scheduler has {', '.join(bad_sched)}: expected "
                         f"{', '.join(SCHEDULER_KEYS)}")
    grace = spec.scheduler.setdefault("grace_period",
                                      max(spec.eval_freq, spec.timesteps // 9))
    spec.scheduler.setdefault("reduction_factor", 3)
    spec.scheduler.setdefault("brackets", 1)
    if not (isinstance(grace, int) and 0 < grace <= spec.timesteps):
        raise ValueError(f"{where}: scheduler.grace_period = {grace!r}: expected steps in "
                         f"1..timesteps ({spec.timesteps})")
    if not spec.scheduler["reduction_factor"] > 1:
        raise ValueError(f"{where}: scheduler.reduction_factor must be > 1")
    # every trial's run is checked here, with each value a distribution can give, before
    # any Ray process starts: an unknown key or a bad value fails now, not in N trials
    combos = [dict(zip(spec.search_space, values, strict=True)) for values in
              itertools.product(*(_representatives(d) for d in spec.search_space.values()))]
    for combo in combos[:256]:
        params = {k: _number(v) for k, v in combo.items()}
        seed = params.pop("seed", spec.seed)
        hp = {**entry, **spec.hyperparams, **params}
        split(hp, spec.algo)
        TrainConfig(out=Path("."), algo=spec.algo, env_id=spec.env_id, envs=spec.envs,
                    residual=spec.residual, timesteps=spec.timesteps, seed=int(seed),
                    eval_freq=spec.eval_freq, eval_episodes=spec.eval_episodes,
                    n_eval_envs=spec.n_eval_envs, checkpoint_freq=spec.checkpoint_freq,
                    ).validate()
        rollout = int(hp.get("n_steps", 0)) * int(hp.get("n_envs", 1)) * len(
            spec.envs or [spec.env_id])
        batch = hp.get("batch_size")
        if spec.algo == "ppo" and rollout and batch and rollout % int(batch):
            raise ValueError(f"{where}: with {params or 'the fixed values'}, batch_size = "
                             f"{batch} does not divide n_steps x n_envs x ids = {rollout}: "
                             f"choose values that it divides")
    bad_ids = [e for e in spec.envs or [] if e not in SUITE_IDS]
    if bad_ids:
        raise ValueError(f"{where}: envs has unknown ids {', '.join(bad_ids)}")
    return spec


def param_space(spec: SweepSpec) -> dict[str, Any]:
    """The Ray Tune search space of ``spec``: each key's distribution (a fixed value as
    it is)."""
    tune = import_tune()
    space: dict[str, Any] = {}
    for key, dist in spec.search_space.items():
        if not isinstance(dist, Mapping):
            space[key] = _number(dist)
            continue
        name, args = next(iter(dist.items()))
        fn, n_args = DISTRIBUTIONS[name]
        if n_args is None:
            space[key] = getattr(tune, fn)([_number(a) for a in args])
        else:
            numbers = [_number(a) for a in args]
            if fn in ("randint", "qrandint", "lograndint"):
                numbers = [int(a) for a in numbers]
            space[key] = getattr(tune, fn)(*numbers)
    return space


def equivalent_command(spec: SweepSpec, params: Mapping[str, Any]) -> list[str]:
    """The ``train.py`` command that makes the same run as a trial with ``params``."""
    params = dict(params)
    seed = params.pop("seed", spec.seed)
    cmd = ["python", "train.py", "--algo", spec.algo, "--env", spec.env_id,
           "--timesteps", str(spec.timesteps), "--seed", str(seed),
           "--config", str(spec.config)]
    if spec.envs:
        cmd += ["--envs", ",".join(spec.envs)]
    if spec.residual:
        cmd += ["--residual", spec.residual]
    for key, value in {**spec.hyperparams, **params}.items():
        text = json.dumps(value) if not isinstance(value, str) else value
        cmd += ["-H", f"{key}={text}"]
    cmd += ["--eval-freq", str(spec.eval_freq), "--eval-episodes", str(spec.eval_episodes),
            "--n-eval-envs", str(spec.n_eval_envs), "--checkpoint-freq",
            str(spec.checkpoint_freq), "--torch-threads", str(spec.cpus_per_trial),
            "--env-threads", str(spec.cpus_per_trial)]
    return cmd


# ---------------------------------------------------------------- the trial

def snapshot_run(run_dir: Path, dest: Path) -> Path:
    """Copy a run folder into ``dest`` as a Tune checkpoint holds it: everything but the
    TensorBoard logs, temporary files and the ``train.py`` checkpoints older than the one
    ``checkpoints/latest.json`` names (a resume needs only that one)."""
    from .run_files import CHECKPOINTS, LATEST, read_json

    latest = read_json(run_dir / CHECKPOINTS / LATEST).get("checkpoint")

    def ignore(folder: str, names: list[str]) -> set[str]:
        here = Path(folder)
        out = {n for n in names if n.startswith(".")}
        if here == run_dir:
            out |= {"tb"} & set(names)
        if here == run_dir / CHECKPOINTS:
            out |= {n for n in names if n.startswith("step_") and n != latest}
        return out

    shutil.copytree(run_dir, dest, ignore=ignore)
    return dest


def _trial_folder() -> Path:
    """Where a trial's run folder lives: the trial's working folder (Tune changes into
    it), or its trial folder where that is switched off (``RAY_CHDIR_TO_TRIAL_DIR=0``)."""
    from ray import tune

    if os.environ.get("RAY_CHDIR_TO_TRIAL_DIR", "1") != "0":
        return Path.cwd() / RUN_FOLDER
    return Path(tune.get_context().get_trial_dir()) / RUN_FOLDER


def sweep_trial(params: dict[str, Any], spec: dict[str, Any],
                trial_hook: Callable[[dict[str, Any], Path], None] | None = None) -> None:
    """One trial (Ray Tune's function trainable): a :func:`agents.training.train` run with
    ``params`` (the sampled rl-zoo3 values), resumed from the trial's last Tune checkpoint
    if it has one; ``tune.report`` after every evaluation, with a copy of the run folder as
    the checkpoint, and once more at the end with the complete run folder (``final``).

    ``trial_hook(metrics, run_dir)`` runs after every report (the tests inject a failure
    with it)."""
    from ray import tune

    from .run_files import CHECKPOINTS, LATEST, TRAINING_JSON, read_evaluations, read_json
    from .training import TrainConfig, train

    sweep = SweepSpec(**spec)
    k = int(sweep.cpus_per_trial)
    for var in ("NUMBA_NUM_THREADS", "LSDIFF_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ.setdefault(var, str(k))  # (numba reads its own at import: runtime_env)
    run_dir = _trial_folder()
    if run_dir.exists():  # an earlier attempt's, newer than its last report: not Tune's state
        shutil.rmtree(run_dir)
    checkpoint = tune.get_checkpoint()
    started_at = 0
    if checkpoint is not None:
        with checkpoint.as_directory() as folder:
            shutil.copytree(folder, run_dir)
        started_at = int(read_json(run_dir / CHECKPOINTS / LATEST)["num_timesteps"])
        log.info("trial %s: resuming from its checkpoint at %d steps",
                 tune.get_context().get_trial_name(), started_at)

    def report(row: dict[str, Any], folder: Path, final: bool = False) -> None:
        metrics = {**row, "started_at": started_at, "final": final}
        with tempfile.TemporaryDirectory(prefix="lsdiff-ckpt-") as tmp:
            snap = snapshot_run(folder, Path(tmp) / RUN_FOLDER)
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(snap)))
        if trial_hook is not None:
            trial_hook(metrics, folder)

    values = {key: _number(v) for key, v in params.items()}
    seed = int(values.pop("seed", sweep.seed))
    common = {"timesteps": sweep.timesteps, "torch_threads": k, "env_threads": k,
              "progress_bar": False, "tensorboard": bool(sweep.tensorboard),
              "on_evaluation": report}
    if checkpoint is not None:
        config = TrainConfig(resume=run_dir, command=[
            "python", "train.py", "--resume", "DIR", "--timesteps", str(sweep.timesteps)],
            **common)
    else:
        config = TrainConfig(
            out=run_dir, algo=sweep.algo, env_id=sweep.env_id, envs=sweep.envs,
            residual=sweep.residual, seed=seed, config_file=Path(sweep.config),
            hyperparams={**sweep.hyperparams, **values}, checkpoint_freq=sweep.checkpoint_freq,
            eval_freq=sweep.eval_freq, eval_episodes=sweep.eval_episodes,
            n_eval_envs=sweep.n_eval_envs,
            command=equivalent_command(sweep, {**params, "seed": seed}) + ["--out", "DIR"],
            **common)
    train(config)
    info = read_json(run_dir / TRAINING_JSON)
    rows = read_evaluations(run_dir)
    last = dict(rows[-1]) if rows else {"mean_score": float("nan"),
                                        "mean_reward": float("nan")}
    last["eval_timesteps"] = last.get("timesteps")
    last["timesteps"] = int(info.get("num_timesteps", sweep.timesteps))
    report(last, run_dir, final=True)


def _trial_dirname(trial: Any) -> str:
    return f"trial_{trial.trial_id}"


#: the trials ASHA stopped early, as the scheduler records them in the output folder (a
#: trial that ends without its final report was either stopped by ASHA or interrupted)
STOPPED_FILE = "asha_stopped.json"
_CLASSES: dict[str, type] = {}


def _recording_asha() -> type:
    """``ASHAScheduler`` that also writes the trial ids it stops to ``record`` (a JSON
    list): the sweep tells an early stop from an interrupted sweep by it. Built on first
    use (Ray is imported then) and reached as ``agents.sweep.RecordingASHA`` (module
    ``__getattr__``), so that a pickled one (``Tuner.restore``) loads in a new process."""
    if "RecordingASHA" not in _CLASSES:
        from ray.tune.schedulers import ASHAScheduler, TrialScheduler

        class RecordingASHA(ASHAScheduler):
            def __init__(self, *args: Any, record: str, **kwargs: Any) -> None:
                super().__init__(*args, **kwargs)
                self.record = record

            def on_trial_result(self, tune_controller: Any, trial: Any, result: dict) -> str:
                action = super().on_trial_result(tune_controller, trial, result)
                if action == TrialScheduler.STOP:
                    path = Path(self.record)
                    stopped = json.loads(path.read_text()) if path.is_file() else []
                    path.write_text(json.dumps(sorted({*stopped, trial.trial_id})))
                return action

        RecordingASHA.__module__ = __name__
        RecordingASHA.__qualname__ = "RecordingASHA"
        _CLASSES["RecordingASHA"] = RecordingASHA
    return _CLASSES["RecordingASHA"]


def __getattr__(name: str) -> Any:
    if name == "RecordingASHA":
        return _recording_asha()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------- the driver

@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` returns: the output folder, the best trial's run folder,
    the trials (as ``sweep.json`` lists them) and Ray Tune's ``ResultGrid``."""

    out: Path
    best_trial: Path
    best: dict[str, Any]
    trials: list[dict[str, Any]]
    results: Any = None
    interrupted: bool = False


def _connect(address: str | None, k: int, init_kwargs: Mapping[str, Any]) -> bool:
    """``ray.init`` unless Ray is initialised; True if this call connected (and so shuts
    it down after)."""
    import ray

    from .bench.executors import init_ray, probe_address, worker_env_vars

    if ray.is_initialized():
        return False
    address = address or os.environ.get("RAY_ADDRESS") or "local"
    if address not in ("local", "auto"):
        probe_address(address)
    kwargs = {"include_dashboard": False, "log_to_driver": True, **init_kwargs}
    kwargs.setdefault("runtime_env", {"env_vars": worker_env_vars(k, address == "local")})
    init_ray(ray, address, kwargs)
    log.info("sweep: Ray at %s, %s CPUs", address, ray.cluster_resources().get("CPU", 0))
    return True


def _history(result: Any) -> list[dict[str, Any]]:
    frame = getattr(result, "metrics_dataframe", None)
    if frame is None or frame.empty:
        return []
    keep = [c for c in ("timesteps", "mean_score", "mean_reward", "success_rate",
                        "started_at", "final") if c in frame.columns]
    return json.loads(frame[keep].to_json(orient="records"))


def _trial_record(result: Any, stopped: set[str]) -> dict[str, Any]:
    """What ``sweep.json`` says of a trial (``stopped``: the trials ASHA stopped)."""
    from .run_files import TRAINING_JSON, read_json, resume_points

    metrics = dict(result.metrics or {})
    info: dict[str, Any] = {}
    if result.checkpoint is not None:
        with result.checkpoint.as_directory() as folder:
            info = read_json(Path(folder) / TRAINING_JSON)
    if result.error is not None:
        status = "error"
    elif metrics.get("final"):
        status = "finished"
    elif metrics.get("trial_id") in stopped:
        status = "stopped"  # by ASHA
    else:
        status = "interrupted"  # the sweep was stopped (Ctrl-C): --resume continues it
    return {"trial_id": metrics.get("trial_id") or Path(result.path).name,
            "path": str(result.path), "status": status,
            "checkpoint": None if result.checkpoint is None else str(result.checkpoint.path),
            "params": {k: v for k, v in (result.config or {}).items()},
            "timesteps": metrics.get("timesteps"), "mean_score": metrics.get("mean_score"),
            "mean_reward": metrics.get("mean_reward"),
            "success_rate": metrics.get("success_rate"),
            "resumed_from": resume_points(info) if info else [],
            "error": None if result.error is None else f"{type(result.error).__name__}: "
                                                      f"{result.error}"[:2000],
            "evaluations": _history(result)}


def _score_key(record: Mapping[str, Any]) -> tuple[float, float]:
    def finite(x: Any) -> float:
        return float(x) if isinstance(x, int | float) and math.isfinite(x) else -math.inf
    return finite(record.get("mean_score")), finite(record.get("mean_reward"))


def _write_best(result: Any, dest: Path) -> Path:
    """The trial's last Tune checkpoint as a run folder at ``dest``; a trial stopped before
    its end gets its last checkpoint's model files at the top (what train.py's end writes)."""
    from .ppo import MODEL_FILE
    from .run_files import latest_checkpoint

    tmp = dest.with_name(f".{dest.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    with result.checkpoint.as_directory() as folder:
        shutil.copytree(folder, tmp)
    if not (tmp / MODEL_FILE).is_file():
        ckpt, _ = latest_checkpoint(tmp)
        for f in ckpt.iterdir():
            if f.is_file() and f.name != "state.json":
                shutil.copy2(f, tmp / f.name)
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(tmp, dest)
    return dest


def run_sweep(spec: SweepSpec, samples: int, out: str | Path, address: str | None = None,
              resume: bool = False, *, name: str = EXPERIMENT, verbose: int = 1,
              ray_init_kwargs: Mapping[str, Any] | None = None,
              trial_hook: Callable[[dict[str, Any], Path], None] | None = None,
              command: Sequence[str] | None = None) -> SweepResult:
    """Run (or, with ``resume``, continue) the sweep ``spec`` of ``samples`` trials with
    Ray Tune; write ``out/best_trial`` and ``out/sweep.json``.

    Raises
    ------
    ImportError
        without Ray Tune (naming the extra).
    ValueError
        ``out`` already holds a sweep (without ``resume``), or holds none (with it).
    SweepError
        when no trial reported a result.
    """
    tune = import_tune()
    import ray

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples = {samples!r}: expected an integer >= 1")
    out = Path(out).resolve()
    storage = out / "tune"
    experiment = storage / name
    if resume and not tune.Tuner.can_restore(str(experiment)):
        raise ValueError(f"{out} holds no sweep to resume ({experiment} has no Tune "
                         f"experiment): start one with --sweep FILE --out {out}")
    if not resume and experiment.exists():
        raise ValueError(f"{out} already holds a sweep ({experiment}): continue it with "
                         f"train.py --sweep FILE --resume {out}, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    from .run_files import read_json, replace_json

    current = {k_: v for k_, v in spec.to_dict().items() if k_ != "source"}
    current = json.loads(json.dumps(current, default=str))  # as the file will hold it
    if resume:
        started = read_json(out / SPEC_JSON).get("spec")
        changed = sorted(k_ for k_ in set(current) | set(started or {})
                         if started is not None and current.get(k_) != started.get(k_))
        if changed:
            diffs = "; ".join(f"{k_}: {started.get(k_)!r} then, {current.get(k_)!r} now"
                              for k_ in changed)
            raise ValueError(f"{out} holds a sweep started with other settings ({diffs}): "
                             f"resume it with the same sweep file and flags "
                             f"({out / SPEC_JSON} records them)")
    else:
        replace_json(out / SPEC_JSON, {"spec": current, "samples": samples,
                                       "source": spec.source})
    k = int(spec.cpus_per_trial)
    owned = _connect(address, k, dict(ray_init_kwargs or {}))
    try:
        trainable = tune.with_resources(
            tune.with_parameters(sweep_trial, spec=spec.to_dict(), trial_hook=trial_hook),
            {"cpu": k})
        if resume:
            tuner = tune.Tuner.restore(str(experiment), trainable, resume_unfinished=True,
                                       resume_errored=True)
        else:
            scheduler = _recording_asha()(
                record=str(out / STOPPED_FILE), time_attr="timesteps", metric="mean_score",
                mode="max",
                max_t=spec.timesteps, grace_period=int(spec.scheduler["grace_period"]),
                reduction_factor=spec.scheduler["reduction_factor"],
                brackets=int(spec.scheduler["brackets"]),
                # a trial ends by itself at its timesteps: stopped there, it would miss its
                # final report (the complete run folder), as its last rollout can pass them
                stop_last_trials=False)
            tuner = tune.Tuner(
                trainable, param_space=param_space(spec),
                tune_config=tune.TuneConfig(num_samples=samples, scheduler=scheduler,
                                            trial_dirname_creator=_trial_dirname,
                                            max_concurrent_trials=spec.max_concurrent_trials),
                run_config=tune.RunConfig(
                    name=name, storage_path=str(storage), verbose=verbose,
                    failure_config=tune.FailureConfig(max_failures=spec.max_failures),
                    checkpoint_config=tune.CheckpointConfig(num_to_keep=2)))
        t0 = time.perf_counter()
        grid = tuner.fit()
        wall = time.perf_counter() - t0
        results = list(grid)
        record = out / STOPPED_FILE
        stopped = set(json.loads(record.read_text())) if record.is_file() else set()
        trials = [_trial_record(r, stopped) for r in results]
    finally:
        if owned:
            ray.shutdown()
    interrupted = any(t["status"] == "interrupted" for t in trials)
    usable = [(t, r) for t, r in zip(trials, results, strict=True)
              if r.checkpoint is not None and t["status"] != "error"]
    finished = [(t, r) for t, r in usable if t["status"] == "finished"]
    if not usable:
        errors = "; ".join(f"{t['trial_id']}: {t['error']}" for t in trials if t["error"])
        raise SweepError(f"no trial of the sweep in {experiment} reported an evaluation"
                         f"{': ' + errors if errors else ''}")
    best, best_result = max(finished or usable, key=lambda pair: _score_key(pair[0]))
    best_dir = _write_best(best_result, out / BEST_TRIAL)
    summary = {"sweep": spec.source, "command": list(command or []), "samples": samples,
               "interrupted": interrupted,
               "experiment": str(experiment), "wall_time_s": round(wall, 1),
               "best_trial": str(best_dir), "best": {k_: best[k_] for k_ in (
                   "trial_id", "params", "status", "timesteps", "mean_score", "mean_reward",
                   "success_rate")},
               "equivalent_command": equivalent_command(spec, best["params"]),
               "spec": spec.to_dict(), "trials": trials}
    replace_json(out / SWEEP_JSON, summary)
    log.info("sweep: %d trials in %.0f s; best %s (score %.3f) copied to %s", len(trials),
             wall, best["trial_id"], best["mean_score"], best_dir)
    if interrupted:
        log.warning("sweep: interrupted; best_trial is the best so far. Continue it with "
                    "train.py --sweep %s --resume %s", spec.source, out)
    return SweepResult(out=out, best_trial=best_dir, best=summary["best"], trials=trials,
                       results=grid, interrupted=interrupted)


def trial_table(trials: Sequence[Mapping[str, Any]]) -> str:
    """The trials as a text table (best score first)."""
    keys = sorted({k for t in trials for k in t["params"]})
    head = ["trial", "status", "steps", "score", "return", *keys, "resumed at"]
    rows = []
    for t in sorted(trials, key=_score_key, reverse=True):
        def fmt(v: Any) -> str:
            return f"{v:.4g}" if isinstance(v, float) else str(v)
        rows.append([t["trial_id"], t["status"], fmt(t["timesteps"]), fmt(t["mean_score"]),
                     fmt(t["mean_reward"]), *(fmt(t["params"].get(k)) for k in keys),
                     ",".join(map(str, t["resumed_from"])) or "-"])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows, strict=True)]
    return "\n".join("  ".join(str(x).ljust(w) for x, w in zip(r, widths, strict=True))
                     for r in [head, *rows])


__all__ = ["DISTRIBUTIONS", "SweepError", "SweepResult", "SweepSpec", "equivalent_command",
           "import_tune", "load_sweep", "param_space", "run_sweep", "snapshot_run",
           "sweep_trial", "trial_table"]
