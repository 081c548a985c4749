"""The ``ppo`` controller: a trained stable-baselines3 policy behind the :class:`Controller`
API, of any algorithm ``train.py --algo`` trains (PPO, A2C, SAC, TD3).

A *model directory* (what :func:`agents.training.train` writes and
:func:`agents.publish.publish` copies into ``agents/pretrained/``) holds

* ``model.zip``: the stable-baselines3 model;
* ``vecnormalize.pkl``: the ``VecNormalize`` statistics the policy was trained with (the
  observation mean and variance, the clip range);
* ``manifest.json``: the SHA-256 of those two files (and where they came from), and the
  algorithm (``"algo": "sac"``; a manifest without one, such as the shipped model's, is
  PPO), which picks the class that loads ``model.zip``.

.. warning::
   Loading a model **runs pickled code**: ``model.zip`` holds cloudpickled objects and
   ``vecnormalize.pkl`` is a pickle. Load only files you trust. The model shipped in
   ``agents/pretrained/`` is checked against the SHA-256 recorded in its
   ``manifest.json`` (part of the package) before anything is unpickled; any other
   directory is checked against its own ``manifest.json`` when it has one, which guards
   against a truncated or swapped file, not against someone who rewrites the manifest too.

The controller normalises each observation exactly as training did (cast to the env's
float32, then ``VecNormalize.normalize_obs`` with the stored statistics) and returns the
policy's deterministic action.

A *residual* model (``train.py --residual state_machine``; its manifest records the
``base`` controller) acts on top of that rule-based controller (:mod:`agents.residual`):
the controller runs the base with the calibration of ``env_id`` (the benchmark passes each
scenario's), appends its action to the observation and adds the policy's action to it.
Its state is the base controller's.
"""

from __future__ import annotations

import hashlib
import json
import logging
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from lsdiff_env.validation import is_integer

from .base import Controller
from .residual import augment, combine, make_base

logger = logging.getLogger(__name__)

#: model directory shipped with the package
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained" / "ppo"
#: the shipped residual model over the state machine (the ``ppo_residual`` controller)
PRETRAINED_RESIDUAL_DIR = PRETRAINED_DIR.with_name("ppo_residual")
MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
MANIFEST_FILE = "manifest.json"
#: the files a model directory must hold (and the manifest hashes)
MODEL_FILES = (MODEL_FILE, VECNORM_FILE)

_PUBLISH_HINT = ("train one with `python train.py --out DIR` and publish it with "
                 "`python train.py --publish DIR`")


class ModelDirError(ValueError):
    """A model directory is missing, incomplete, or fails its SHA-256 check."""


def sha256_file(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def file_hashes(directory: Path) -> dict[str, str]:
    """``{file name: SHA-256}`` of the model files in ``directory``."""
    return {name: sha256_file(Path(directory) / name) for name in MODEL_FILES}


def check_model_dir(directory: Path, require_manifest: bool = False) -> Path:
    """Check that ``directory`` is a model directory whose files match their manifest.

    Parameters
    ----------
    directory : the directory to check.
    require_manifest : fail if ``manifest.json`` is absent (True for the shipped model).

    Returns
    -------
    The directory as a resolved path.

    Raises
    ------
    ModelDirError
        naming what is missing or which file's hash differs, and how to fix it.
    """
    directory = Path(directory).expanduser().resolve()
    if not directory.is_dir():
        if directory.is_file():
            raise ModelDirError(f"{directory} is a file: pass the model *directory* that holds "
                                f"{MODEL_FILE} and {VECNORM_FILE} (what train.py --out writes)")
        hint = _PUBLISH_HINT if directory == PRETRAINED_DIR else (
            "pass the --out directory of a train.py run")
        raise ModelDirError(f"model directory {directory} does not exist: {hint}")
    missing = [name for name in MODEL_FILES if not (directory / name).is_file()]
    if missing:
        hint = (_PUBLISH_HINT if directory == PRETRAINED_DIR else
                "pass the --out directory of a finished (or interrupted) train.py run, or "
                "its checkpoints/step_* directory")
        raise ModelDirError(f"{directory} is not a model directory: {', '.join(missing)} "
                            f"missing; {hint}")
    manifest_path = directory / MANIFEST_FILE
    if not manifest_path.is_file():
        if require_manifest:
            raise ModelDirError(f"{manifest_path} missing: the shipped model has no recorded "
                                f"SHA-256; publish it with `python train.py --publish DIR`")
        return directory
    try:
        recorded = json.loads(manifest_path.read_text())["sha256"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ModelDirError(f"{manifest_path} is not a model manifest (expected a JSON object "
                            f"with a 'sha256' mapping): {exc}") from exc
    for name in MODEL_FILES:
        actual = sha256_file(directory / name)
        if recorded.get(name) != actual:
            raise ModelDirError(
                f"{directory / name} has SHA-256 {actual}, but {MANIFEST_FILE} records "
                f"{recorded.get(name)}: the file was changed or truncated. Refusing to unpickle "
                f"it; restore the file (git checkout / re-copy) or re-publish the run")
    return directory


def write_manifest(directory: Path, **extra: Any) -> Path:
    """Write ``directory/manifest.json`` with the SHA-256 of the model files."""
    directory = Path(directory)
    manifest = {"sha256": file_hashes(directory), **extra}
    path = directory / MANIFEST_FILE
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=2) + "\n")
    tmp.replace(path)
    return path


def manifest_algo(directory: Path) -> str:
    """The algorithm of a model directory as its manifest records it (``"ppo"`` when the
    manifest, or its ``algo``, is absent: the runs of train.py before ``--algo``)."""
    manifest = Path(directory) / MANIFEST_FILE
    data = json.loads(manifest.read_text()) if manifest.is_file() else {}
    algo = data.get("algo", "ppo") if isinstance(data, dict) else "ppo"
    from .zoo_config import ALGOS

    if algo not in ALGOS:
        raise ModelDirError(f"{manifest} records algo = {algo!r}: expected one of "
                            f"{', '.join(ALGOS)} (the algorithms train.py --algo trains)")
    return algo


class PPOController(Controller):
    """A trained policy (deterministic actions) as a controller: PPO, or the A2C, SAC or
    TD3 model of a ``train.py --algo`` run (the manifest's ``algo`` says which).

    Parameters
    ----------
    path : model directory (``model.zip`` and ``vecnormalize.pkl``); ``None`` loads the
        model shipped in ``agents/pretrained/ppo/`` (checked against its recorded SHA-256;
        ``ppo_residual``: ``agents/pretrained/ppo_residual/``).
    device : torch device for the policy (``"cpu"``, ``"cuda"``, ``"auto"``).
    env_id : the scenario whose calibration a residual model's base controller gets (the
        benchmark passes each id's); a plain model ignores it.
    threads : torch threads for the policy's forward pass (``torch.set_num_threads``
        while it runs, restored after; ``None``: leave torch's setting alone). The MLP is
        far too small to gain from threads, and on a busy machine torch's default of one
        per core made each forward pass 15 times slower (0.59 against 0.039 ms).

    Raises
    ------
    ModelDirError
        if the directory is missing, is not a model directory, or fails its SHA-256 check.
    """

    name = "ppo"

    def __init__(self, path: str | Path | None = None, device: str = "cpu",
                 env_id: str | None = None, threads: int | None = 1) -> None:
        if threads is not None and not (is_integer(threads) and threads >= 1):
            raise ValueError(f"ppo: threads = {threads!r}: expected a thread count >= 1 or None "
                             f"(torch's own setting)")
        self.threads = None if threads is None else int(threads)

        shipped = path is None
        self.path = check_model_dir(self.shipped_dir() if shipped else Path(path),
                                    require_manifest=shipped)
        from .zoo_config import algo_class, is_off_policy

        self.algo = manifest_algo(self.path)
        # the stored schedules are not needed to act: avoid unpickling them
        custom: dict[str, Any] = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0,
                                  "clip_range": lambda _: 0.0}
        if is_off_policy(self.algo):
            custom["buffer_size"] = 1  # acting needs no replay buffer: allocate a tiny one
        try:
            self.model = algo_class(self.algo).load(self.path / MODEL_FILE, device=device,
                                                    custom_objects=custom)
            with open(self.path / VECNORM_FILE, "rb") as f:
                self.vec_normalize = pickle.load(f)
        except Exception as exc:  # a zip or pickle that is not ours
            raise ModelDirError(f"cannot load the model in {self.path}: {exc}; the files are not "
                                f"a stable-baselines3 {self.algo.upper()} model and its "
                                f"VecNormalize statistics (re-run train.py or re-publish the "
                                f"run)") from exc
        if not hasattr(self.vec_normalize, "normalize_obs"):
            raise ModelDirError(f"{self.path / VECNORM_FILE} holds a "
                                f"{type(self.vec_normalize).__name__}, not VecNormalize "
                                f"statistics (re-run train.py)")
        manifest = self.path / MANIFEST_FILE
        self.base_name = (json.loads(manifest.read_text()).get("base")
                          if manifest.is_file() else None)
        self.base = None if self.base_name is None else make_base(self.base_name, env_id)
        n_obs = self.model.observation_space.shape
        from lsdiff_env.envs import OBS_NAMES

        expected = (len(OBS_NAMES) + (self.base is not None),)
        if n_obs != expected:
            raise ModelDirError(f"the model in {self.path} takes observations of shape {n_obs}, "
                                f"the environment gives {expected} (with a residual model's "
                                f"base action): it was trained on another observation layout "
                                f"or its manifest's 'base' is wrong; retrain it")
        self._obs_dtype = self.model.observation_space.dtype
        self._deterministic = True  # predict's flag, for act

    @staticmethod
    def shipped_dir() -> Path:
        """The model loaded when no ``path`` is given: ``agents/pretrained/ppo/``, a policy
        trained from scratch on the whole suite."""
        return PRETRAINED_DIR

    def initial_state(self, n: int) -> Any:
        return None if self.base is None else self.base.initial_state(n)

    def reset_lanes(self, state: Any, lanes: np.ndarray) -> Any:
        return state if self.base is None else self.base.reset_lanes(state, lanes)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations ``(n, n_obs)`` as the policy saw them in training."""
        return self.vec_normalize.normalize_obs(np.asarray(obs, dtype=self._obs_dtype))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        self._deterministic = bool(deterministic)
        return super().predict(observation, state, episode_start, deterministic)

    def _policy(self, obs: np.ndarray) -> np.ndarray:
        """The policy's action for raw observations ``(n, n_obs)``, on ``threads`` torch
        threads."""
        if self.threads is None:
            return self._forward(obs)
        import torch

        before = torch.get_num_threads()
        torch.set_num_threads(self.threads)
        try:
            return self._forward(obs)
        finally:
            torch.set_num_threads(before)

    def _forward(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(self.normalize(obs), deterministic=self._deterministic)
        return np.asarray(action, dtype=np.float32)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        if self.base is None:
            return self._policy(obs), state
        base_action, state = self.base.act(obs, state)
        return combine(base_action, self._policy(augment(obs, base_action))), state


class ResidualPPOController(PPOController):
    """The ``ppo_residual`` controller: :class:`PPOController` whose default model is the
    shipped residual policy over the state machine (``agents/pretrained/ppo_residual/``,
    ``train.py --residual state_machine``); the same parameters."""

    name = "ppo_residual"

    @staticmethod
    def shipped_dir() -> Path:
        """``agents/pretrained/ppo_residual/``."""
        return PRETRAINED_RESIDUAL_DIR


__all__ = ["MANIFEST_FILE", "MODEL_FILE", "MODEL_FILES", "PRETRAINED_DIR",
           "PRETRAINED_RESIDUAL_DIR", "VECNORM_FILE", "ModelDirError", "PPOController",
           "ResidualPPOController", "check_model_dir", "file_hashes", "manifest_algo",
           "sha256_file", "write_manifest"]
