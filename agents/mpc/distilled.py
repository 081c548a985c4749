"""``mpc_distilled``: a small network that imitates an MPC teacher from the observations.

The teacher (:func:`agents.mpc.privileged_mpc`) is told the episode's static hidden draws
(friction, the driver's aggressiveness, the car) and plans on forks of the real car; the
student sees only what a control unit sees, the observation, and so is given a memory from
which those draws can be inferred (the braking before turn-in tells the friction, the
apex speed the aggressiveness, cruise throttle and engine speed the car):

* the last ``frames`` observations, ``stride`` control steps apart (the current one first;
  at an episode's start the missing past is the first observation repeated);
* with ``memory``, the running minimum and maximum of every observation entry since the
  episode's start.

The network is an MLP (tanh hidden layers) on those features normalised by the training
data's mean and spread; its output ``z`` gives the clutch force share ``sigmoid(z)``, i.e.
the action ``tanh(z / 2)`` in [-1, 1]. A *residual* network (``residual`` = A > 0) corrects
the state machine instead: the state machine, calibrated for the id as the benchmark makes
it, gives its share ``b`` as one more feature (the last), and the network's share is
``clip(b + A tanh(z), 0, 1)``; with ``z = 0`` it is the state machine. Inference runs in
NumPy from the weights in ``weights.npz`` (no torch); the same network, normalisation
included, is exported to ``model.onnx`` (input ``features`` ``(n, n_features)``, output
``action`` ``(n, 1)``).
:mod:`agents.mpc.distill` trains it (behaviour cloning with DAgger).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.base import Controller
from lsdiff_env.envs import OBS_NAMES

#: the shipped network
DEFAULT_PATH = Path(__file__).resolve().parents[1] / "pretrained" / "mpc_distilled"
#: file names of a network's folder
WEIGHTS_FILE, ONNX_FILE, META_FILE = "weights.npz", "model.onnx", "meta.json"


@dataclass(frozen=True)
class HistorySpec:
    """What the student remembers.

    Attributes
    ----------
    frames : observations in the history (>= 1, the current one included).
    stride : control steps between two of them (>= 1; at 50 Hz one step is 0.02 s).
    memory : add the running minimum and maximum of every entry since the episode's start.
    """

    frames: int = 6
    stride: int = 5
    memory: bool = True

    def __post_init__(self) -> None:
        for name in ("frames", "stride"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"HistorySpec.{name} = {value!r} is invalid: expected an "
                                 f"integer >= 1")

    @property
    def span(self) -> int:
        """Control steps from the oldest observation of the history to the current one."""
        return (self.frames - 1) * self.stride

    def n_features(self, n_obs: int = len(OBS_NAMES)) -> int:
        """Width of the network's input for observations of ``n_obs`` entries."""
        return n_obs * (self.frames + (2 if self.memory else 0))


class ObsHistory:
    """Per-lane memory of the observations (see :class:`HistorySpec`).

    :meth:`push` takes each step's observation batch and returns the network's features
    ``(n, spec.n_features())`` (float64); :meth:`reset_lanes` marks lanes whose episode has
    begun, so that their next :meth:`push` starts their memory afresh.
    """

    def __init__(self, n: int, spec: HistorySpec, n_obs: int = len(OBS_NAMES)) -> None:
        self.spec = spec
        self.buffer = np.zeros((n, spec.span + 1, n_obs))  # oldest first
        self.low = np.zeros((n, n_obs))
        self.high = np.zeros((n, n_obs))
        self.fresh = np.ones(n, dtype=bool)

    def reset_lanes(self, lanes: np.ndarray) -> None:
        """Start the memory of the lanes in the bool mask ``lanes`` at their next push."""
        self.fresh |= np.asarray(lanes, dtype=bool)

    def push(self, obs: np.ndarray) -> np.ndarray:
        """Remember the observation batch ``obs`` ``(n, n_obs)`` and return the features."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.shape != self.low.shape:
            raise ValueError(f"ObsHistory of {self.low.shape[0]} lanes of {self.low.shape[1]} "
                             f"entries got observations of shape {obs.shape}")
        fresh = self.fresh
        if fresh.any():
            self.buffer[fresh] = obs[fresh, None, :]
            self.low[fresh] = self.high[fresh] = obs[fresh]
            self.fresh = np.zeros_like(fresh)
        self.buffer[:, :-1] = self.buffer[:, 1:].copy()
        self.buffer[:, -1] = obs
        np.minimum(self.low, obs, out=self.low)
        np.maximum(self.high, obs, out=self.high)
        frames = self.buffer[:, ::-1][:, ::self.spec.stride]  # current first
        parts = [frames.reshape(obs.shape[0], -1)]
        if self.spec.memory:
            parts += [self.low, self.high]
        return np.concatenate(parts, axis=1)


@dataclass
class MLPNetwork:
    """The student network: normalisation, tanh hidden layers, a linear output ``z``.

    Attributes
    ----------
    spec : its input's :class:`HistorySpec`.
    mean, scale : the features' normalisation ``(x - mean) / scale`` (``(n_features,)``).
    weights, biases : per layer, ``(n_in, n_out)`` and ``(n_out,)``; the last layer has one
        output, the logit of the clutch force share.
    residual : 0: the output is the share's logit; A in (0, 1]: the output ``z`` corrects
        the state machine's share ``b`` (the last feature) to ``clip(b + A tanh(z), 0, 1)``.
    """

    spec: HistorySpec
    mean: np.ndarray
    scale: np.ndarray
    weights: list[np.ndarray]
    biases: list[np.ndarray]
    residual: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.residual <= 1.0:
            raise ValueError(f"MLPNetwork.residual = {self.residual!r}: expected a share "
                             f"amplitude in [0, 1] (0: no base controller)")
        width = self.spec.n_features() + (1 if self.residual else 0)
        shapes = [w.shape for w in self.weights]
        if (self.mean.shape != (width,) or self.scale.shape != (width,) or not shapes
                or shapes[0][0] != width or shapes[-1][1] != 1
                or any(a[1] != b[0] for a, b in zip(shapes, shapes[1:], strict=False))
                or [b.shape for b in self.biases] != [(s[1],) for s in shapes]):
            raise ValueError(f"MLPNetwork: layer shapes {shapes} (biases "
                             f"{[b.shape for b in self.biases]}) and normalisation "
                             f"{self.mean.shape} do not make a network from {width} features "
                             f"({self.spec}) to one output")

    @property
    def n_features(self) -> int:
        """Width of the input."""
        return int(self.mean.shape[0])

    def logit(self, features: np.ndarray) -> np.ndarray:
        """The output ``z`` ``(n,)`` for the feature batch ``(n, n_features)``."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.scale
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = np.tanh(x @ w + b)
        return (x @ self.weights[-1] + self.biases[-1])[:, 0]

    def share(self, features: np.ndarray) -> np.ndarray:
        """Clutch force share p / p_max in [0, 1], shape ``(n,)``."""
        if self.residual:
            base = np.asarray(features, dtype=np.float64)[:, -1]
            return np.clip(base + self.residual * np.tanh(self.logit(features)), 0.0, 1.0)
        return 0.5 * (1.0 + np.tanh(0.5 * self.logit(features)))

    def action(self, features: np.ndarray) -> np.ndarray:
        """Action ``(n, 1)`` in [-1, 1] (float32): ``tanh(z / 2) = 2 sigmoid(z) - 1``, or
        ``2 share - 1`` for a residual network."""
        action = (2.0 * self.share(features) - 1.0 if self.residual
                  else np.tanh(0.5 * self.logit(features)))
        return action.astype(np.float32).reshape(-1, 1)

    # ------------------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """The network as named arrays (what :meth:`save` writes)."""
        out: dict[str, np.ndarray] = {
            "frames": np.array(self.spec.frames), "stride": np.array(self.spec.stride),
            "memory": np.array(self.spec.memory), "mean": self.mean, "scale": self.scale,
            "residual": np.array(self.residual)}
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"w{i}"], out[f"b{i}"] = w, b
        return out

    @classmethod
    def from_arrays(cls, arrays: Any) -> MLPNetwork:
        """The network from the named arrays of :meth:`arrays` (a dict or an ``NpzFile``)."""
        spec = HistorySpec(frames=int(arrays["frames"]), stride=int(arrays["stride"]),
                           memory=bool(arrays["memory"]))
        layers = sum(1 for key in arrays if key.startswith("w"))
        return cls(spec=spec, mean=np.asarray(arrays["mean"], np.float64),
                   scale=np.asarray(arrays["scale"], np.float64),
                   weights=[np.asarray(arrays[f"w{i}"], np.float64) for i in range(layers)],
                   biases=[np.asarray(arrays[f"b{i}"], np.float64) for i in range(layers)],
                   residual=float(arrays["residual"]) if "residual" in arrays else 0.0)

    def save(self, folder: str | Path) -> Path:
        """Write ``weights.npz`` into ``folder`` (created); return its path."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / WEIGHTS_FILE
        np.savez(path, **self.arrays())
        return path

    @classmethod
    def load(cls, folder: str | Path) -> MLPNetwork:
        """Read ``weights.npz`` from ``folder`` (or the ``.npz`` file itself)."""
        path = Path(folder)
        path = path / WEIGHTS_FILE if path.is_dir() else path
        if not path.is_file():
            raise FileNotFoundError(f"mpc_distilled: no network at {path} (train one with "
                                    f"python -m agents.mpc.distill --out DIR)")
        with np.load(path, allow_pickle=False) as arrays:
            return cls.from_arrays(arrays)

    def export_onnx(self, path: str | Path) -> Path:
        """Write the network, normalisation included, as ONNX: ``features`` ``(n,
        n_features)`` float32 in, ``action`` ``(n, 1)`` out (needs torch and onnx)."""
        from agents.export import export_policy

        path = Path(path)
        export_policy(self.torch_module(), path, self.n_features)
        return path

    def torch_module(self) -> Any:
        """The network as a ``torch.nn.Module`` (features in, action out; float32)."""
        import torch

        net = self

        class _Module(torch.nn.Module):
            def __init__(self) -> None:
                super().__init__()
                self.register_buffer("mean", torch.tensor(net.mean, dtype=torch.float32))
                self.register_buffer("scale", torch.tensor(net.scale, dtype=torch.float32))
                self.layers = torch.nn.ModuleList()
                for w, b in zip(net.weights, net.biases, strict=True):
                    layer = torch.nn.Linear(*w.shape)
                    with torch.no_grad():
                        layer.weight.copy_(torch.tensor(w.T, dtype=torch.float32))
                        layer.bias.copy_(torch.tensor(b, dtype=torch.float32))
                    self.layers.append(layer)

            def forward(self, features: torch.Tensor) -> torch.Tensor:
                x = (features - self.mean) / self.scale
                for layer in self.layers[:-1]:
                    x = torch.tanh(layer(x))
                z = self.layers[-1](x)
                if not net.residual:
                    return torch.tanh(0.5 * z)
                share = features[:, -1:] + net.residual * torch.tanh(z)
                return 2.0 * torch.clamp(share, 0.0, 1.0) - 1.0

        return _Module().eval()


def read_meta(folder: str | Path) -> dict[str, Any]:
    """The ``meta.json`` of a network's folder (``{}`` where there is none)."""
    path = Path(folder) / META_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


@dataclass
class ResidualMemory:
    """A residual student's state: its observation memory and its base state machine's."""

    history: ObsHistory
    base: Any


class DistilledController(Controller):
    """``mpc_distilled``: the student network of an MPC teacher (see the module docstring).

    Parameters
    ----------
    env_id : the id whose calibration a residual network's state machine takes (as the
        benchmark makes it; None: the flagship's); a direct network ignores it: one
        network plays every id and sees only the observations.
    path : a folder with ``weights.npz`` (default: the shipped
        ``agents/pretrained/mpc_distilled/``) or the ``.npz`` file.
    network : a network to play instead of reading ``path`` (training uses it).
    """

    name = "mpc_distilled"

    def __init__(self, env_id: str | None = None, path: str | Path | None = None,
                 network: MLPNetwork | None = None) -> None:
        self.env_id = env_id
        self.path = Path(DEFAULT_PATH if path is None else path)
        self.network = MLPNetwork.load(self.path) if network is None else network
        self.base = base_state_machine(env_id) if self.network.residual else None

    def __repr__(self) -> str:
        return f"DistilledController({self.path}, {asdict(self.network.spec)})"

    def initial_state(self, n: int) -> ObsHistory | ResidualMemory:
        """Empty memories of ``n`` lanes (and the base state machine's initial state)."""
        history = ObsHistory(n, self.network.spec)
        return history if self.base is None else ResidualMemory(history,
                                                                self.base.initial_state(n))

    def reset_lanes(self, state: ObsHistory | ResidualMemory,
                    lanes: np.ndarray) -> ObsHistory | ResidualMemory:
        """Forget the past of the lanes in the bool mask ``lanes``."""
        if isinstance(state, ResidualMemory):
            state.history.reset_lanes(lanes)
            state.base = self.base.reset_lanes(state.base, lanes)
        else:
            state.reset_lanes(lanes)
        return state

    def act(self, obs: np.ndarray, state: ObsHistory | ResidualMemory
            ) -> tuple[np.ndarray, ObsHistory | ResidualMemory]:
        """Actions ``(n, 1)`` in [-1, 1] from the network on the lanes' memories."""
        history = state.history if isinstance(state, ResidualMemory) else state
        if obs.shape[0] != history.low.shape[0]:
            raise ValueError(f"mpc_distilled: the state holds {history.low.shape[0]} lanes, "
                             f"predict got {obs.shape[0]} observations (pass state=None to "
                             f"start afresh)")
        features = history.push(obs)
        if isinstance(state, ResidualMemory):
            base_action, state.base = self.base.act(obs, state.base)
            features = with_base_share(features, base_action)
        return self.network.action(features), state


def base_state_machine(env_id: str | None) -> Controller:
    """The state machine a residual student corrects: its calibration for ``env_id`` (the
    flagship's if None), as the benchmark makes it."""
    from agents.bench.suite import calibration
    from agents.registry import make_controller

    return make_controller("state_machine",
                           **calibration("state_machine", env_id or "LSDiffCorner-v0"))


def with_base_share(features: np.ndarray, base_action: np.ndarray) -> np.ndarray:
    """``features`` with the base controller's share ``(action + 1) / 2`` as the last
    column (a residual network's input)."""
    share = 0.5 * (np.asarray(base_action, dtype=np.float64).reshape(-1, 1) + 1.0)
    return np.concatenate([features, share], axis=1)
