"""Policies exported from any library, as :class:`~agents.base.Controller` objects.

Three loaders, each returning a controller that plays ``LSDiffCorner-v0`` (and every id of
the suite) through the usual ``predict``:

* :func:`load_sb3`: a stable-baselines3 (or sb3-contrib) model zip, with the
  ``VecNormalize`` statistics found beside it: a bare zip, a ``train.py`` run folder or an
  rl-zoo3 log folder;
* :func:`load_onnx`: an ONNX graph, run by onnxruntime;
* :func:`load_torchscript`: a TorchScript module (``torch.jit.save``).

The ONNX and TorchScript contract is the one ``examples/cleanrl_ppo.py --export`` writes:
one input, the *raw* float32 observation batch ``(n, n_obs)`` with the columns of
:data:`lsdiff_env.envs.OBS_NAMES` in their units (rad/s, m/s^2, rad, m, 1/m: whatever the
environment returns, unnormalised), and the action as the first output, ``(n, 1)`` or
``(n,)``, in [-1, 1] (the clutch command, ``p = (a + 1) / 2 p_max``). Any normalisation the
policy needs lives inside the exported graph. The controllers clip actions to [-1, 1].

.. warning::
   Loading a stable-baselines3 zip or a ``vecnormalize.pkl`` **unpickles** them (the zip
   holds cloudpickled classes and spaces), and a TorchScript file holds code that runs when
   it is called: either can run arbitrary code on your machine. Load only files you trust.
   An ONNX file holds no Python code, but onnxruntime parses it natively, so the same
   caution applies to files from unknown sources.
"""

from __future__ import annotations

import json
import re
import warnings
import zipfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from lsdiff_env.envs import OBS_NAMES
from lsdiff_env.validation import check_threads

from .base import Controller

N_OBS = len(OBS_NAMES)

#: algorithm name -> (module, class) of every algorithm :func:`load_sb3` knows (each class
#: is named as its algorithm)
SB3_ALGORITHMS: dict[str, tuple[str, str]] = {
    name: (module, name) for module, names in (
        ("stable_baselines3", ("PPO", "A2C", "SAC", "TD3", "DDPG")),
        ("sb3_contrib", ("TQC", "TRPO", "RecurrentPPO", "CrossQ", "ARS")))
    for name in names}
#: algorithms whose actions are discrete: known, but they cannot drive this environment
_DISCRETE = ("DQN", "QRDQN", "MaskablePPO")
#: module of the saved policy class -> algorithm (where the module alone tells)
_POLICY_MODULES = {
    "stable_baselines3.sac.policies": "SAC",
    "stable_baselines3.td3.policies": "TD3",  # or DDPG: told apart by its data
    "sb3_contrib.tqc.policies": "TQC",
    "sb3_contrib.crossq.policies": "CrossQ",
    "sb3_contrib.ars.policies": "ARS",
    "sb3_contrib.common.recurrent.policies": "RecurrentPPO",
    "stable_baselines3.dqn.policies": "DQN",
    "sb3_contrib.qrdqn.policies": "QRDQN",
    "sb3_contrib.common.maskable.policies": "MaskablePPO",
}
_OFF_POLICY = ("SAC", "TD3", "DDPG", "TQC", "CrossQ")
_SB3_HINT = ('install stable-baselines3 and torch: pip install -e ".[rl]" (from a checkout) '
             'or pip install "lsdiff-env[rl]"')
_CONTRIB_HINT = "install sb3-contrib: pip install sb3-contrib"
_TORCH_HINT = ('install torch: pip install -e ".[rl]" (from a checkout); the CPU build: pip '
               'install torch --index-url https://download.pytorch.org/whl/cpu')
_ONNX_HINT = ('install onnxruntime: pip install -e ".[onnx]" (from a checkout) or pip install '
              'onnxruntime')
_EXPECTED_SB3 = ("a stable-baselines3 model zip (model.save(...)), a train.py run folder "
                 "(model.zip, vecnormalize.pkl) or an rl-zoo3 run folder "
                 "(logs/<algo>/<EnvId>_<n>/ with <EnvId>.zip or best_model.zip)")


# ----------------------------------------------------------------------------------------
# shared helpers

@contextmanager
def _torch_threads(threads: int | None) -> Iterator[None]:
    """``torch.set_num_threads(threads)`` inside the block, restored after (``None``: leave
    torch alone). A tiny MLP gains nothing from threads and loses much on a busy machine."""
    if threads is None:
        yield
        return
    import torch

    before = torch.get_num_threads()
    if before != threads:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


def _existing_file(path: str | Path, what: str) -> Path:
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file; expected {what}")
    if p.is_dir():
        raise ValueError(f"{p} is a folder; expected {what}")
    return p


def _as_actions(out: Any, n: int, source: Path) -> np.ndarray:
    """A model's output for a batch of ``n`` as float32 actions ``(n, 1)`` in [-1, 1]."""
    a = np.asarray(out, dtype=np.float32)
    if a.shape not in ((n,), (n, 1)):
        raise ValueError(f"{source}: the model's first output has shape {a.shape} for a batch "
                         f"of {n} observations: expected the action, ({n}, 1) or ({n},)")
    return np.clip(a.reshape(n, 1), -1.0, 1.0)


# ----------------------------------------------------------------------------------------
# stable-baselines3
def _import_attr(module: str, attr: str, algo: str) -> Any:
    from importlib import import_module

    try:
        return getattr(import_module(module), attr)
    except ImportError as exc:
        hint = _CONTRIB_HINT if module == "sb3_contrib" else _SB3_HINT
        raise ImportError(f"loading a {algo} model needs {module} ({exc}): {hint}") from exc


def _read_sb3_data(zip_path: Path) -> dict[str, Any]:
    """The ``data`` JSON of a stable-baselines3 zip (read as text: nothing is unpickled)."""
    if not zipfile.is_zipfile(zip_path):
        raise ValueError(f"{zip_path} is not a zip file: expected {_EXPECTED_SB3}")
    try:
        with zipfile.ZipFile(zip_path) as archive:
            names = archive.namelist()
            if "data" not in names:
                raise ValueError(f"{zip_path} is not a stable-baselines3 model zip: it has no "
                                 f"'data' entry (it holds {', '.join(names[:8]) or 'nothing'}"
                                 f"{', ...' if len(names) > 8 else ''}); expected a file "
                                 f"written by model.save(...)")
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{zip_path} is not a stable-baselines3 model zip: its 'data' entry "
                         f"is not the JSON model.save(...) writes ({exc})") from exc
    if not isinstance(data, dict) or "policy_class" not in data:
        raise ValueError(f"{zip_path} is not a stable-baselines3 model zip: its 'data' JSON "
                         f"has no 'policy_class'")
    return data


def detect_sb3_algorithm(data: dict[str, Any]) -> str | None:
    """The algorithm that wrote a model zip's ``data`` JSON (``None``: not recognised).

    The policy class's module names most algorithms; PPO, A2C and TRPO share theirs
    (``stable_baselines3.common.policies``), as does any custom policy subclass, and are
    told apart by their hyperparameters (``clip_range`` and ``n_epochs``: PPO;
    ``cg_max_steps``: TRPO). DDPG is TD3 with one policy delay and no target noise clip.
    """
    policy = data.get("policy_class")
    module = str(policy.get("__module__", "")) if isinstance(policy, dict) else ""
    keys = set(data)
    algo = _POLICY_MODULES.get(module)
    if algo is None:  # an on-policy algorithm, or a custom policy class: the data tells
        if "top_quantiles_to_drop_per_net" in keys:
            algo = "TQC"
        elif "n_delta" in keys:
            algo = "ARS"
        elif "cg_max_steps" in keys:
            algo = "TRPO"
        elif {"policy_delay", "target_entropy"} <= keys:
            algo = "CrossQ"
        elif {"policy_delay", "target_policy_noise"} <= keys:
            algo = "TD3"
        elif {"target_entropy", "ent_coef", "buffer_size"} <= keys:
            algo = "SAC"
        elif "exploration_fraction" in keys:
            algo = "DQN"
        elif {"clip_range", "n_epochs"} <= keys:
            kwargs = data.get("policy_kwargs")
            lstm = isinstance(kwargs, dict) and bool(
                {"lstm_hidden_size", "n_lstm_layers", "shared_lstm"} & set(kwargs))
            algo = "RecurrentPPO" if lstm or "recurrent" in module else "PPO"
        elif {"n_steps", "vf_coef", "gae_lambda"} <= keys:
            algo = "A2C"
    if algo == "TD3" and data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0:
        algo = "DDPG"
    return algo


_ZOO_RUN = re.compile(r"^(?P<env>.+?)_\d+(_[0-9a-fA-F-]{36})?$")


def _zoo_env_names(folder: Path) -> list[str]:
    """Candidate env names of an rl-zoo3 run folder ``<EnvId>_<n>[_<uuid>]``: the folder's
    name without its run number, then its sub-folders that hold rl-zoo3's record of the
    run (``args.yml``, ``config.yml``)."""
    names = []
    match = _ZOO_RUN.match(folder.name)
    if match:
        names.append(match.group("env"))
    for sub in sorted(folder.iterdir()):
        if sub.is_dir() and any((sub / f).is_file() for f in ("args.yml", "config.yml")):
            names.append(sub.name)
    return list(dict.fromkeys(names))


def _find_sb3_zip(folder: Path, best: bool) -> Path:
    """The model zip of a train.py run folder or an rl-zoo3 run folder."""
    if (folder / "model.zip").is_file():  # train.py: the final model, or best/model.zip
        if not best:
            return folder / "model.zip"
        if (folder / "best" / "model.zip").is_file():
            return folder / "best" / "model.zip"
    final = [folder / f"{name}.zip" for name in _zoo_env_names(folder)]
    order = [folder / "best_model.zip"] if best else [*final, folder / "best_model.zip"]
    for candidate in order:
        if candidate.is_file():
            return candidate
    zips = sorted(p.name for p in folder.glob("*.zip"))
    looked = ", ".join(["best/model.zip" if best else "model.zip",
                        *(p.name for p in order)])
    raise FileNotFoundError(f"{folder} holds no model to load (looked for {looked}"
                            f"{'; best=True asks for best_model.zip' if best else ''}; the "
                            f"folder's zips: {', '.join(zips) or 'none'}): expected "
                            f"{_EXPECTED_SB3}, or pass the zip itself")


def _find_vecnormalize(zip_path: Path) -> Path | None:
    """VecNormalize statistics that belong to ``zip_path``: ``vecnormalize.pkl`` beside it
    (train.py, a bare save), ``<EnvId>/vecnormalize.pkl`` (rl-zoo3) or rl-zoo3's
    checkpoint statistics ``rl_model_vecnormalize_<n>_steps.pkl``."""
    folder = zip_path.parent
    candidates = [folder / "vecnormalize.pkl", folder / zip_path.stem / "vecnormalize.pkl"]
    checkpoint = re.fullmatch(r"rl_model_(\d+)_steps", zip_path.stem)
    if checkpoint:
        candidates.insert(0, folder / f"rl_model_vecnormalize_{checkpoint.group(1)}_steps.pkl")
    if checkpoint or zip_path.name == "best_model.zip":  # of the run in an rl-zoo3 folder
        candidates += [folder / name / "vecnormalize.pkl" for name in _zoo_env_names(folder)]
    return next((c for c in candidates if c.is_file()), None)


def _load_vecnormalize(path: Path) -> Any:
    import pickle

    try:
        with open(path, "rb") as f:
            stats = pickle.load(f)
    except Exception as exc:  # a pickle that is not ours, or of classes not installed
        raise ValueError(f"{path} is not a VecNormalize pickle that loads here ({exc}); "
                         f"expected the file VecNormalize.save(...) writes") from exc
    if not hasattr(stats, "normalize_obs") or not hasattr(stats, "obs_rms"):
        raise ValueError(f"{path} holds a {type(stats).__name__}, not VecNormalize statistics "
                         f"(VecNormalize.save(...))")
    mean = getattr(stats.obs_rms, "mean", None)
    if getattr(stats, "norm_obs", False) and np.shape(mean) != (N_OBS,):
        raise ValueError(f"{path} normalises observations of shape {np.shape(mean)}: "
                         f"LSDiffCorner-v0's are ({N_OBS},) (OBS_NAMES)")
    return stats


class SB3Controller(Controller):
    """A stable-baselines3 model as a controller (build it with :func:`load_sb3`).

    Observations are cast to the model's observation dtype and normalised with the
    ``VecNormalize`` statistics (if any: mean, variance and clip, never updated), then
    ``model.predict`` acts: deterministically unless ``predict(..., deterministic=False)``.
    A recurrent policy's state is its LSTM's ``(h, c)``, each ``(n_layers, n, hidden)``,
    zeroed on the lanes whose episode starts.
    """

    name = "sb3"

    def __init__(self, model: Any, vec_normalize: Any, algorithm: str, path: Path,
                 threads: int | None = 1) -> None:
        self.model = model
        self.vec_normalize = vec_normalize
        self.algorithm = algorithm
        self.path = path
        self.threads = threads
        self.recurrent = hasattr(model.policy, "lstm_hidden_state_shape")
        self._obs_dtype = model.observation_space.dtype
        self._deterministic = True

    def __repr__(self) -> str:
        norm = "" if self.vec_normalize is None else ", VecNormalize"
        return f"SB3Controller({self.algorithm}, {self.path}{norm})"

    def initial_state(self, n: int) -> Any:
        if not self.recurrent:
            return None
        layers, _, hidden = self.model.policy.lstm_hidden_state_shape
        zeros = np.zeros((layers, n, hidden), dtype=np.float32)
        return zeros, zeros.copy()

    def reset_lanes(self, state: Any, lanes: np.ndarray) -> Any:
        if not self.recurrent or state is None:
            return state
        h, c = (np.array(s, dtype=np.float32, copy=True) for s in state)
        h[:, lanes] = 0.0
        c[:, lanes] = 0.0
        return h, c

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """Observations ``(n, n_obs)`` as the policy saw them in training."""
        obs = np.asarray(obs, dtype=self._obs_dtype)
        return obs if self.vec_normalize is None else self.vec_normalize.normalize_obs(obs)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        self._deterministic = bool(deterministic)
        return super().predict(observation, state, episode_start, deterministic)

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        n = obs.shape[0]
        x = self.normalize(obs)
        with _torch_threads(self.threads):
            if self.recurrent:  # lanes that start were zeroed by reset_lanes
                action, state = self.model.predict(x, state=state,
                                                   episode_start=np.zeros(n, dtype=bool),
                                                   deterministic=self._deterministic)
            else:
                action, _ = self.model.predict(x, deterministic=self._deterministic)
        return _as_actions(action, n, self.path), state


def load_sb3(path: str | Path, *, algorithm: str | None = None, best: bool = False,
             device: str = "cpu", threads: int | None = 1,
             env_id: str | None = None) -> Controller:
    """Load a stable-baselines3 (or sb3-contrib) model as a controller.

    Parameters
    ----------
    path : str or Path
        One of

        * a model zip (``model.save(path)``) of PPO, A2C, SAC, TD3 or DDPG, or with
          ``sb3_contrib`` installed TQC, TRPO, RecurrentPPO, CrossQ or ARS. The algorithm is
          read from the zip's ``data`` JSON (:func:`detect_sb3_algorithm`);
        * a ``train.py`` run folder (``model.zip``, ``vecnormalize.pkl``,
          ``manifest.json``; ``best/model.zip`` with ``best=True``; or one of its
          ``checkpoints/step_*``): its files are checked
          against the manifest's SHA-256 before anything is unpickled, and a *residual*
          model (the manifest names its ``base`` controller) is loaded as
          :class:`agents.ppo.PPOController`, which runs that base underneath;
        * an rl-zoo3 run folder ``logs/<algo>/<EnvId>_<n>/``: ``<EnvId>.zip`` (the final
          model; ``best_model.zip`` if there is none, or with ``best=True``) and the
          statistics in ``<EnvId>/vecnormalize.pkl``.

        ``VecNormalize`` statistics found with the zip (``vecnormalize.pkl`` beside it,
        ``<EnvId>/vecnormalize.pkl``, or ``rl_model_vecnormalize_<n>_steps.pkl`` beside an
        rl-zoo3 checkpoint ``rl_model_<n>_steps.zip``) normalise the observations: their
        mean, variance and ``clip_obs``, frozen. Reward statistics are not used.
    algorithm : str, optional
        Override the detection: one of :data:`SB3_ALGORITHMS` (for a zip whose custom
        policy class hides what wrote it).
    best : bool
        Folder paths: load the best evaluation's model, rl-zoo3's ``best_model.zip`` (its
        ``--load-best``) or train.py's ``best/model.zip``.
    device : str
        torch device of the policy (``"cpu"``, ``"cuda"``, ``"auto"``).
    threads : int or None
        torch threads while the policy acts (restored after each call); ``None`` leaves
        torch's setting alone. One is fastest for these small networks.
    env_id : str, optional
        Residual models only: the scenario whose calibration their base controller gets.

    Returns
    -------
    Controller
        Its ``predict`` takes raw observations (shape ``(n_obs,)`` or ``(n, n_obs)``, the
        columns of :data:`~lsdiff_env.envs.OBS_NAMES` in the environment's units) and gives
        float32 actions in [-1, 1]: deterministic by default,
        ``predict(..., deterministic=False)`` samples the policy's distribution (TD3, DDPG
        and ARS policies have none: their action is the same). A recurrent policy's LSTM
        state ``(h, c)`` is the controller state, reset where ``episode_start`` is True.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist, or a folder holds no model zip.
    ValueError
        not a zip, not a stable-baselines3 zip, an algorithm it does not know (the message
        lists the known ones), a discrete-action model, observations or actions of another
        shape than the environment's, a manifest that does not match the files.
    ImportError
        stable-baselines3, torch or (for its algorithms) sb3-contrib is not installed.

    Warnings
    --------
    The zip holds cloudpickled objects (the policy class, the spaces) and
    ``vecnormalize.pkl`` is a pickle: loading them **runs code from those files**. Load only
    files you trust.
    """
    threads = check_threads(threads, "load_sb3")
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file or folder; expected {_EXPECTED_SB3}")
    zip_path = _find_sb3_zip(p, best) if p.is_dir() else p
    data = _read_sb3_data(zip_path)

    manifest = zip_path.parent / "manifest.json"
    recorded = None  # the algorithm a train.py manifest records
    if zip_path.name == "model.zip" and manifest.is_file():  # a train.py run folder
        from .ppo import PPOController, check_model_dir

        check_model_dir(zip_path.parent)  # SHA-256 of both files, before unpickling
        info = json.loads(manifest.read_text())
        if info.get("base") is not None:
            return PPOController(zip_path.parent, device=device, env_id=env_id,
                                 threads=threads)
        recorded = {name.lower(): name for name in SB3_ALGORITHMS}.get(
            str(info.get("algo", "")).lower())

    known = ", ".join(SB3_ALGORITHMS)
    if algorithm is None:
        algorithm = detect_sb3_algorithm(data) or recorded
        if algorithm is None:
            policy = data.get("policy_class")
            module = policy.get("__module__") if isinstance(policy, dict) else None
            raise ValueError(f"{zip_path}: cannot tell which algorithm wrote this model (its "
                             f"policy class comes from {module!r}); the known ones are "
                             f"{known}: pass algorithm=... if it is one of them")
    if algorithm in _DISCRETE:
        raise ValueError(f"{zip_path} is a {algorithm} model, a discrete-action algorithm: "
                         f"the eLSD's action is continuous (a Box of shape (1,)); use one of "
                         f"{known}")
    if algorithm not in SB3_ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r} is not known: choose one of {known}")

    module, cls_name = SB3_ALGORITHMS[algorithm]
    _import_attr("stable_baselines3", "PPO", algorithm)
    cls = _import_attr(module, cls_name, algorithm)
    # the schedules are not needed to act: do not unpickle them (as rl-zoo3's enjoy.py)
    custom = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}
    extra = {"buffer_size": 1} if algorithm in _OFF_POLICY else {}  # no replay memory
    try:
        model = cls.load(zip_path, device=device, custom_objects=custom, **extra)
    except Exception as exc:
        raise ValueError(f"{zip_path}: stable-baselines3 cannot load it as a {algorithm} model "
                         f"({type(exc).__name__}: {exc}); expected {_EXPECTED_SB3}") from exc

    import gymnasium as gym

    obs_space, act_space = model.observation_space, model.action_space
    if not isinstance(obs_space, gym.spaces.Box) or obs_space.shape != (N_OBS,):
        residual = (" (a residual model's observation has the base action appended: load "
                    "its train.py run folder, whose manifest names the base)"
                    if getattr(obs_space, "shape", None) == (N_OBS + 1,) else "")
        raise ValueError(f"{zip_path}: the model takes observations {obs_space}, "
                         f"LSDiffCorner-v0 gives Box of shape ({N_OBS},) (OBS_NAMES){residual}")
    if not isinstance(act_space, gym.spaces.Box) or act_space.shape != (1,):
        raise ValueError(f"{zip_path}: the model's actions are {act_space}, the environment's "
                         f"a Box of shape (1,) in [-1, 1]")
    stats_path = _find_vecnormalize(zip_path)
    stats = None if stats_path is None else _load_vecnormalize(stats_path)
    return SB3Controller(model, stats, algorithm, zip_path, threads=threads)


# ----------------------------------------------------------------------------------------
# ONNX
_ORT_DTYPES = {"tensor(float)": np.float32, "tensor(double)": np.float64,
               "tensor(float16)": np.float16}


class OnnxController(Controller):
    """An ONNX policy run by onnxruntime (build it with :func:`load_onnx`).

    Deterministic: ``predict``'s ``deterministic`` flag is ignored. A graph with a fixed
    batch size ``b`` is run on chunks of ``b`` rows (the last one padded).
    """

    name = "onnx"

    def __init__(self, session: Any, path: Path) -> None:
        self.session = session
        self.path = path
        (inp,) = session.get_inputs()
        self._input = inp.name
        self._output = session.get_outputs()[0].name
        self._dtype = _ORT_DTYPES[inp.type]
        batch = inp.shape[0]
        self._batch = batch if isinstance(batch, int) and batch > 0 else None

    def __repr__(self) -> str:
        return f"OnnxController({self.path})"

    def _run(self, x: np.ndarray) -> np.ndarray:
        return self.session.run([self._output], {self._input: x})[0]

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        n = obs.shape[0]
        x = np.ascontiguousarray(obs, dtype=self._dtype)
        b = self._batch
        if b is None or b == n:
            out = self._run(x)
        else:
            pad = (-n) % b
            x = np.concatenate([x, np.zeros((pad, x.shape[1]), dtype=x.dtype)]) if pad else x
            out = np.concatenate([np.asarray(self._run(x[i:i + b])).reshape(b, -1)
                                  for i in range(0, n + pad, b)])[:n]
        return _as_actions(out, n, self.path), state


def load_onnx(path: str | Path, *, threads: int | None = 1,
              providers: Sequence[str] | None = None) -> Controller:
    """Load an ONNX policy (run by onnxruntime) as a controller.

    Parameters
    ----------
    path : str or Path
        An ``.onnx`` file with one input, the raw float32 observation batch ``(n, n_obs)``
        (``n`` symbolic, or fixed: the batch is then run in chunks of that size; the
        columns of :data:`~lsdiff_env.envs.OBS_NAMES` in the environment's units, any
        normalisation inside the graph), whose first output is the action ``(n, 1)`` or
        ``(n,)`` (clipped to [-1, 1] here). ``examples/cleanrl_ppo.py --export
        policy.onnx`` writes one.
    threads : int or None
        onnxruntime's intra-op threads (inter-op: one); ``None``: onnxruntime's default
        (one per core, slower for a small network on a busy machine).
    providers : sequence of str, optional
        onnxruntime execution providers (default: ``["CPUExecutionProvider"]``).

    Returns
    -------
    Controller
        Deterministic and stateless; ``predict`` takes ``(n_obs,)`` or ``(n, n_obs)``.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        not an ONNX model onnxruntime can load, not exactly one input, an input width other
        than ``len(OBS_NAMES)``, a non-float input, an output that is not one action per
        observation (checked at load time on a batch of zeros).
    ImportError
        onnxruntime is not installed.

    Warnings
    --------
    onnxruntime parses the file natively; load only files you trust.
    """
    threads = check_threads(threads, "load_onnx")
    p = _existing_file(path, "an ONNX model (.onnx) of the policy")
    try:
        import onnxruntime as ort
    except ImportError as exc:
        raise ImportError(f"load_onnx needs onnxruntime ({exc}): {_ONNX_HINT}") from exc
    options = ort.SessionOptions()
    if threads is not None:
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 3  # errors only
    try:
        session = ort.InferenceSession(str(p), sess_options=options,
                                       providers=list(providers or ["CPUExecutionProvider"]))
    except Exception as exc:  # onnxruntime's InvalidProtobuf, Fail, ...
        raise ValueError(f"{p} is not an ONNX model onnxruntime can load ({exc}): expected an "
                         f".onnx file (torch.onnx.export, examples/cleanrl_ppo.py "
                         f"--export policy.onnx)") from exc
    inputs = session.get_inputs()
    if len(inputs) != 1:
        raise ValueError(f"{p}: the model has {len(inputs)} inputs "
                         f"({', '.join(f'{i.name} {i.shape}' for i in inputs)}): expected one, "
                         f"the observation batch (n, {N_OBS})")
    inp = inputs[0]
    if len(inp.shape) != 2:
        raise ValueError(f"{p}: the model's input {inp.name!r} has shape {inp.shape}: expected "
                         f"the observation batch (n, {N_OBS})")
    width = inp.shape[1]
    if isinstance(width, int) and width != N_OBS:
        raise ValueError(f"{p}: the model's input {inp.name!r} has shape {inp.shape}, "
                         f"observations of width {width}: LSDiffCorner-v0's have {N_OBS} "
                         f"(OBS_NAMES); it was exported for another observation layout")
    if inp.type not in _ORT_DTYPES:
        raise ValueError(f"{p}: the model's input {inp.name!r} is a {inp.type}: expected "
                         f"tensor(float) (float32 observations)")
    controller = OnnxController(session, p)
    probe = np.zeros((controller._batch or 2, N_OBS))
    try:
        controller.act(probe, None)
    except ValueError:
        raise
    except Exception as exc:
        raise ValueError(f"{p}: the model fails on a batch of observations {probe.shape} "
                         f"({exc})") from exc
    return controller


# ----------------------------------------------------------------------------------------
# TorchScript
class TorchScriptController(Controller):
    """A TorchScript policy (build it with :func:`load_torchscript`).

    Deterministic: ``predict``'s ``deterministic`` flag is ignored.
    """

    name = "torchscript"

    def __init__(self, module: Any, path: Path, device: str = "cpu",
                 threads: int | None = 1) -> None:
        import torch

        self.module = module
        self.path = path
        self.device = torch.device(device)
        self.threads = threads
        floats = [t.dtype for t in [*module.parameters(), *module.buffers()]
                  if t.is_floating_point()]
        self._dtype = floats[0] if floats else torch.float32

    def __repr__(self) -> str:
        return f"TorchScriptController({self.path})"

    def act(self, obs: np.ndarray, state: Any) -> tuple[np.ndarray, Any]:
        import torch

        n = obs.shape[0]
        with _torch_threads(self.threads), torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
            out = self.module(x.to(self._dtype))
            if isinstance(out, tuple | list):
                out = out[0]
            action = out.detach().to("cpu", torch.float32).numpy()
        return _as_actions(action, n, self.path), state


def load_torchscript(path: str | Path, *, device: str = "cpu",
                     threads: int | None = 1) -> Controller:
    """Load a TorchScript policy as a controller.

    Parameters
    ----------
    path : str or Path
        A TorchScript file (``torch.jit.script(module).save(path)`` or
        ``torch.jit.trace(...).save(path)``; ``examples/cleanrl_ppo.py --export policy.pt``
        writes one) whose ``forward`` takes the raw float32 observation batch
        ``(n, n_obs)`` (the columns of :data:`~lsdiff_env.envs.OBS_NAMES` in the
        environment's units, any normalisation inside the module) and returns the action
        ``(n, 1)`` or ``(n,)`` (or a tuple whose first item is it); clipped to [-1, 1] here.
        A ``torch.save`` checkpoint or state dict is not TorchScript.
    device : str
        torch device the module is loaded onto and run on.
    threads : int or None
        torch threads during each call (``torch.set_num_threads``, restored after);
        ``None``: leave torch's setting alone.

    Returns
    -------
    Controller
        Deterministic and stateless; runs under ``torch.no_grad()``.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    ValueError
        not a TorchScript file, or a module that fails on a batch ``(2, n_obs)`` of zeros
        or does not return one action per observation (checked at load time).
    ImportError
        torch is not installed.

    Warnings
    --------
    A TorchScript file holds code, run when the module is called: **loading and playing it
    runs code from that file**. Load only files you trust.
    """
    threads = check_threads(threads, "load_torchscript")
    p = _existing_file(path, "a TorchScript file (torch.jit.save) of the policy")
    try:
        import torch
    except ImportError as exc:
        raise ImportError(f"load_torchscript needs torch ({exc}): {_TORCH_HINT}") from exc
    try:
        with warnings.catch_warnings():  # torch 2.13 deprecates TorchScript; asked for here
            warnings.filterwarnings("ignore", "`torch.jit.load` is deprecated",
                                    DeprecationWarning)
            module = torch.jit.load(str(p), map_location=device)
    except Exception as exc:  # RuntimeError of PytorchStreamReader, a torch.save file, ...
        raise ValueError(f"{p} is not a TorchScript module ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''}): expected a file "
                         f"written by torch.jit.script(module).save(path) (a torch.save "
                         f"checkpoint or state dict is not one)") from exc
    module.eval()
    controller = TorchScriptController(module, p, device=device, threads=threads)
    probe = np.zeros((2, N_OBS))
    try:
        controller.act(probe, None)
    except ValueError:
        raise
    except Exception as exc:  # torch.jit.Error, RuntimeError: wrong width, ...
        first = str(exc).strip().splitlines()
        raise ValueError(f"{p}: the module fails on an observation batch (2, {N_OBS}) "
                         f"(LSDiffCorner-v0's observation has {N_OBS} entries, OBS_NAMES): "
                         f"{first[-1] if first else type(exc).__name__}") from exc
    return controller


__all__ = ["SB3_ALGORITHMS", "OnnxController", "SB3Controller", "TorchScriptController",
           "detect_sb3_algorithm", "load_onnx", "load_sb3", "load_torchscript"]
