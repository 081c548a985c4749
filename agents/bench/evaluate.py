"""Benchmark any set of controllers on the suite: :func:`evaluate`, which ``lsdiff-bench``
runs and a notebook calls directly.

Every controller plays the same seeded episodes (:func:`agents.bench.suite.eval_seeds`),
the controllers of one id as the lanes of one native vector env
(:func:`agents.bench.rollout.run_episodes`). Before the first episode each controller is
checked on every id's first observation: its observation size (where it declares an
``observation_space``) and the shape and range of its action. A controller that raises or
returns a bad action mid-run stops the run with its name and seed; what was measured so
far is written, marked ``"complete": false``, and :class:`IncompleteRunError` is raised.
"""

from __future__ import annotations

import json
import logging
import shlex
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.bench.oracle_file import read_oracle
from agents.bench.provenance import provenance
from agents.bench.results import build_results, markdown_tables
from agents.bench.rollout import ControllerError, checked_actions, run_episodes
from agents.bench.specs import ControllerSpec, SpecError, build_controller, parse_spec
from agents.bench.stats import CONFIDENCE
from agents.bench.suite import SUITE_IDS, eval_seeds
from lsdiff_env.validation import is_integer

log = logging.getLogger(__name__)

#: the controller the others are paired against, when it is run
DEFAULT_REFERENCE = "state_machine"


class IncompleteRunError(RuntimeError):
    """A run stopped by a controller's error; its partial results are in ``results``
    (and written to ``out``), marked ``"complete": false``."""

    def __init__(self, message: str, results: dict[str, Any]) -> None:
        super().__init__(message)
        self.results = results


def resolve_specs(controllers: Mapping[str, Any] | Sequence[str]) -> list[ControllerSpec]:
    """The specs of :func:`evaluate`'s ``controllers``: spec strings, or a mapping of display
    names to spec strings or Python objects (a controller, a factory or a callable)."""
    from agents.registry import list_controllers

    builtins = list_controllers()
    if isinstance(controllers, str):
        raise SpecError("controllers: expected a list of specs or a mapping, not a string; "
                        "write ['state_machine', ...] (the CLI splits on commas)")
    if isinstance(controllers, Mapping):
        specs = []
        for name, value in controllers.items():
            if isinstance(value, str):
                spec = parse_spec(value, builtins)
                specs.append(ControllerSpec(str(name), spec.kind, spec.target))
            else:
                specs.append(ControllerSpec(str(name), "object", type(value).__name__, value))
    else:
        specs = [parse_spec(text, builtins) for text in controllers]
    if not specs:
        raise SpecError("controllers: none given")
    names = [s.display for s in specs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpecError(f"controllers: {', '.join(twice)} named twice; give each its own "
                        f"display name, e.g. a=SPEC,b=SPEC")
    return specs


def _observation_size(controller: Any) -> int | None:
    space = getattr(controller, "observation_space", None)
    shape = getattr(space, "shape", None)
    return int(np.prod(shape)) if shape else None


def check_controllers(controllers: Mapping[str, Mapping[str, Any]], env_ids: Sequence[str],
                      seed: int) -> None:
    """Check every controller on each id's first observation (episode seed ``seed``).

    Raises
    ------
    SpecError : a controller's declared observation size is not the environment's, it
        raises on the observation, or its action has the wrong shape or is not a finite
        value in [-1, 1]; the message names the controller, the id and the seed.
    """
    for env_id in env_ids:
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
        try:
            batch, _ = venv.reset(seed=[seed, seed])
            n_obs = venv.single_observation_space.shape[0]
            act_shape = venv.single_action_space.shape
            for name, ctrl in controllers[env_id].items():
                _check_first_action(name, ctrl, env_id, seed, venv, batch, n_obs, act_shape)
        finally:
            venv.close()


def _check_first_action(name: str, ctrl: Any, env_id: str, seed: int, venv: Any,
                        batch: np.ndarray, n_obs: int, act_shape: tuple[int, ...]) -> None:
    """:func:`check_controllers` for one controller on two lanes of the first observation
    (a model-based controller attached to them)."""
    size = _observation_size(ctrl)
    if size is not None and size != n_obs:
        raise SpecError(f"controller {name!r} expects observations of size {size}; "
                        f"{env_id}'s have {n_obs} (agents.OBS_INDEX names them): "
                        f"was it trained on another environment?")
    try:
        if callable(getattr(ctrl, "attach", None)):
            ctrl.attach(venv.unwrapped.batch, np.arange(2))
        action, _ = ctrl.predict(batch, None, np.ones(2, dtype=bool), True)
        checked_actions(action, 2, name, env_id, [seed, seed], np.ones(2, bool))
    except Exception as err:  # whatever a user's controller raises
        raise SpecError(f"controller {name!r} failed its check on {env_id}'s first "
                        f"observation (seed {seed}; action space Box(-1, 1, "
                        f"{act_shape})): {type(err).__name__}: {err}") from err


def run_suite(controllers: Mapping[str, Mapping[str, Any]], env_ids: Sequence[str],
              seeds: Sequence[int], progress: bool = True, executor: Any = None,
              specs: Sequence[ControllerSpec] | None = None,
              controller_args: Mapping[str, Mapping[str, Any]] | None = None
              ) -> tuple[list[dict[str, Any]], ControllerError | None]:
    """Every controller on every id's episodes; ``controllers[env_id]`` maps each name to
    the controller made for that id.

    Returns the episode records, ordered by id, controller and seed (``env_id``,
    ``controller``, ``seed``, ``outcome`` and the metrics of :data:`METRICS`), and the
    :class:`ControllerError` that stopped the run (None if it completed); a stopped run's
    records hold every episode that had finished.

    ``executor`` (:mod:`agents.bench.executors`; None or ``"local"``: this process) picks
    where the episodes run. With a :class:`~agents.bench.executors.RayExecutor` the work is
    cut into (id, seed chunk) tasks that build their controllers from ``specs`` and
    ``controller_args`` in the worker (``controllers`` is then only used for its names);
    the records are the same, in the same order. A task that fails for good (its worker
    died ``max_retries + 1`` times) stops the run as a controller's error does, naming its
    id and seeds.
    """
    from tqdm.auto import tqdm

    from agents.bench.executors import episode_records, make_executor, run_suite_tasks

    executor = make_executor(executor)
    episodes: list[dict[str, Any]] = []
    total = sum(len(controllers[e]) for e in env_ids) * len(seeds)
    with tqdm(total=total, unit="episode", desc="lsdiff-bench", disable=not progress) as bar:
        if executor.name != "local":
            if specs is None:
                raise ValueError(f"run_suite with executor {executor.name!r} needs the "
                                 f"controllers' specs (each worker builds its own)")
            bar.set_postfix_str(executor.name)
            with executor:
                run = run_suite_tasks(executor, specs, controller_args or {}, env_ids, seeds,
                                      bar)
            if run.error is None:
                return run.records, None
            message, controller, env_id, failed = run.error
            return run.records, ControllerError(message, controller, env_id, failed, [])
        for env_id in env_ids:
            bar.set_postfix_str(env_id)
            names = list(controllers[env_id])
            try:
                infos = run_episodes(list(controllers[env_id].values()), env_id, seeds,
                                     progress=bar, names=names)
            except ControllerError as err:
                return episodes + episode_records(env_id, names, err.finished), err
            episodes += episode_records(env_id, names, infos)
    return episodes, None


def _command(argv: Sequence[str] | None) -> str:
    return shlex.join(["lsdiff-bench", *(sys.argv[1:] if argv is None else argv)])


def evaluate(controllers: Mapping[str, Any] | Sequence[str], envs: Sequence[str] | None = None,
             episodes: int = 60, seed: int = 0, out: str | Path | None = None,
             reference: str | None = None, oracle: str | Path | None = None,
             controller_args: Mapping[str, Mapping[str, Any]] | None = None,
             plots: bool = True, progress: bool = True, telemetry: tuple[str, int] | None = None,
             command: str | None = None, executor: Any = "local",
             address: str | None = None) -> dict[str, Any]:
    """Benchmark ``controllers`` on the suite; returns the ``results.json`` object.

    :param controllers: controller specs (``["state_machine", "mine=pkg.mod:policy",
        "sb3:runs/sac/model.zip"]``, see :mod:`agents.bench.specs`), or a mapping of
        display names to specs or Python objects (an object with ``predict``, a factory, or
        a callable ``obs -> action``; an object given this way plays every id as it is).
    :param envs: scenario ids (default: the whole suite, :data:`SUITE_IDS`).
    :param episodes: episodes per id (>= 1; >= 2 for confidence intervals).
    :param seed: seed offset S >= 0: episode k of each id starts from ``eval_seeds(S, N)[k]``.
    :param out: folder for ``summary.md``, ``results.json`` and the plots (None: nothing
        is written).
    :param reference: the controller the others are paired against (default
        ``state_machine`` if run, else the first).
    :param oracle: the headroom file (:mod:`agents.bench.headroom`'s JSON, same seeds): adds
        each controller's share of the oracle's headroom.
    :param controller_args: keyword arguments per display name (built-ins: for
        ``make_controller``; factories: for the factory; files: for the loader).
    :param plots: write ``metrics.png`` and ``telemetry.png`` (needs matplotlib).
    :param progress: show a progress bar.
    :param telemetry: ``(env_id, k)``: the episode the telemetry plot draws (default: the
        first id's first episode).
    :param command: the command line recorded in the results (default: this call).
    :param executor: where the episodes run: ``"local"`` (this process, the default),
        ``"ray"`` (a Ray cluster, tasks of :func:`agents.bench.executors.suite_chunk`
        seeds), or an executor object (``RayExecutor(address=..., chunk=...)``); the
        results are the same with every executor (see :mod:`agents.bench.executors`).
    :param address: the Ray cluster for ``executor="ray"`` (default: ``RAY_ADDRESS``, else
        a local Ray started for the run).
    :raises SpecError: a bad spec, argument or controller (before any episode is played).
    :raises ValueError: a bad id, episode count, seed, reference or oracle file.
    :raises IncompleteRunError: a controller failed mid-run, or a Ray task failed for good
        (the partial results are written).
    :raises ImportError: ``executor="ray"`` without Ray installed (the message names the
        extra).
    :raises agents.bench.executors.ExecutorError: the Ray cluster is unreachable (within
        :data:`agents.bench.executors.CONNECT_TIMEOUT` s) or its nodes lack the package.
    """
    from agents.bench.executors import make_executor

    runner = make_executor(executor, address=address)
    runner.check()  # Ray installed, its address answering: before anything is built
    specs = resolve_specs(controllers)
    runner.check_specs(specs)  # a Python object must pickle to reach Ray's workers
    names = [s.display for s in specs]
    env_ids = list(SUITE_IDS) if envs is None else list(envs)
    bad = [e for e in env_ids if e not in SUITE_IDS]
    if not env_ids or bad or len(set(env_ids)) != len(env_ids):
        raise ValueError(f"envs {env_ids}: expected distinct ids among {', '.join(SUITE_IDS)}"
                         + (f" (unknown: {', '.join(bad)})" if bad else ""))
    if not (is_integer(episodes) and episodes >= 1):
        raise ValueError(f"episodes = {episodes!r}: expected an integer >= 1")
    if not (is_integer(seed) and seed >= 0):
        raise ValueError(f"seed = {seed!r}: expected an integer >= 0")
    reference = reference or (DEFAULT_REFERENCE if DEFAULT_REFERENCE in names else names[0])
    if reference not in names:
        raise ValueError(f"reference {reference!r} is not among the controllers "
                         f"({', '.join(names)})")
    kwargs = {n: dict((controller_args or {}).get(n, {})) for n in names}
    unknown = sorted(set(controller_args or {}) - set(names))
    if unknown:
        raise SpecError(f"controller_args: {', '.join(map(repr, unknown))} is not among the "
                        f"controllers ({', '.join(names)})")
    seeds = eval_seeds(int(seed), int(episodes))
    oracle_rows = None if oracle is None else read_oracle(oracle, env_ids, seeds)
    telemetry = telemetry or (env_ids[0], 0)
    if telemetry[0] not in env_ids or not 0 <= telemetry[1] < episodes:
        raise ValueError(f"telemetry {telemetry}: expected an id that is run and an episode "
                         f"index in 0..{episodes - 1}")

    built: dict[str, dict[str, Any]] = {}
    for env_id in env_ids:  # each id gets its own calibration (tuned threshold, the car)
        built[env_id] = {}
        for spec in specs:
            try:
                built[env_id][spec.display] = build_controller(spec, env_id,
                                                               kwargs[spec.display])
            except SpecError:
                raise
            except (TypeError, ValueError, OSError, ImportError) as err:
                raise SpecError(f"controller {spec.display!r} ({spec.text}) with "
                                f"{kwargs[spec.display]}: {err}") from err
    check_controllers(built, env_ids, seeds[0])
    out = None if out is None else Path(out)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    records, error = run_suite(built, env_ids, seeds, progress=progress, executor=runner,
                               specs=specs, controller_args=kwargs)
    done_ids = [e for e in env_ids if error is None or env_ids.index(e) < env_ids.index(
        error.env_id)]
    config = {"controllers": [s.text for s in specs], "names": names,
              "controller_args": kwargs, "env_ids": env_ids, "episodes": int(episodes),
              "seed": int(seed), "seeds": seeds, "reference": reference,
              "oracle": None if oracle is None else str(oracle), "confidence": CONFIDENCE,
              "interval": "student-t",
              "telemetry": {"env_id": telemetry[0], "seed": seeds[telemetry[1]]}}
    status = {"complete": error is None, "env_ids_completed": done_ids,
              "error": None if error is None else {
                  "controller": error.controller, "env_id": error.env_id,
                  "seeds": error.seeds, "message": str(error)}}
    if command is None:
        command = (f"agents.benchmark.evaluate(controllers={config['controllers']!r}, "
                   f"envs={env_ids!r}, episodes={episodes}, seed={seed})")
    results = build_results(records, names, done_ids, reference,
                            oracle_rows, config, provenance(command), status)
    if out is not None:
        write_results(results, out)
        if plots and error is None:
            _plot(results, built, out)
    if error is not None:
        raise IncompleteRunError(f"{error} -- the {len(records)} episodes that finished are "
                            f"kept" + (f" in {out / 'results.json'}" if out else "")
                            + ", marked incomplete", results)
    return results


def write_results(results: Mapping[str, Any], out: Path, wide: bool = True) -> None:
    """``out/summary.md`` (every table) and ``out/results.json`` (NaN written as null)."""
    command = results["provenance"]["command"]
    (out / "summary.md").write_text(f"# lsdiff-bench\n\n`{command}`\n\n"
                                    f"{markdown_tables(results, wide=wide)}")
    (out / "results.json").write_text(json.dumps(results, indent=1, allow_nan=False) + "\n")


def _plot(results: Mapping[str, Any], built: Mapping[str, Mapping[str, Any]],
          out: Path) -> None:
    from agents.bench import plots

    env_id, seed = results["config"]["telemetry"]["env_id"], results["config"]["telemetry"]["seed"]
    plots.plot_metrics(results, out / "metrics.png")
    traces = {name: plots.record_telemetry(env_id, c, seed)
              for name, c in built[env_id].items()}
    plots.plot_telemetry(traces, out / "telemetry.png", title=f"{env_id}, seed {seed}")
