"""``mpc_distilled``: a small network on the observations, taught by a model-based teacher.

The teacher plans or rolls out on forks of the real car with the episode's hidden draws
(an MPC, ``mpc_privileged`` or ``mpc`` (:class:`agents.mpc.MPCController`), or the
rollout over the state machine, :mod:`agents.mpc.advantage`, which the shipped network
learnt from); the student sees only what a control unit sees, the observation, and so is
given a memory from which those draws can be inferred (the braking before turn-in tells
the friction, the apex speed the aggressiveness, cruise throttle and engine speed the
car):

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
included, is exported to ``model.onnx`` (input ``obs``, the features ``(n, n_features)``,
output ``action`` ``(n, 1)``).

An *option* network (``rule``, an :class:`OptionRule`) drives the state machine too but
chooses instead of correcting: its outputs are the predicted gains (m/s of episode score)
of holding each clutch level of ``rule.levels`` for ``rule.hold`` control steps, then
following the state machine, over following it now (the labels of
:mod:`agents.mpc.advantage`, a rollout teacher). Every ``rule.every`` control steps it
holds the level of the largest predicted gain where that gain exceeds ``rule.threshold``,
and plays the state machine otherwise; the ONNX file's output is then the gains
``(n, len(levels))``. :mod:`agents.mpc.distill` trains both kinds (behaviour cloning or
advantage regression, with DAgger).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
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


@dataclass(frozen=True)
class OptionRule:
    """How an option network drives (see the module docstring).

    Attributes
    ----------
    levels : the clutch shares p / p_max it may hold (one network output each), in [0, 1].
    hold : control steps a chosen level is held (then the state machine plays).
    every : control steps between two decisions, counted from the episode's start.
    threshold : the least predicted gain (m/s) for which it leaves the state machine.
    """

    levels: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    hold: int = 25
    every: int = 25
    threshold: float = 0.05

    def __post_init__(self) -> None:
        levels = np.asarray(self.levels, dtype=np.float64)
        object.__setattr__(self, "levels", tuple(float(v) for v in levels.ravel()))
        if levels.ndim != 1 or not levels.size or not np.all((levels >= 0) & (levels <= 1)):
            raise ValueError(f"OptionRule.levels = {self.levels!r}: expected one or more "
                             f"clutch shares in [0, 1]")
        for name in ("hold", "every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"OptionRule.{name} = {value!r} is invalid: expected a "
                                 f"number of control steps >= 1")
        if not (np.isfinite(self.threshold) and self.threshold >= 0.0):
            raise ValueError(f"OptionRule.threshold = {self.threshold!r}: expected a gain "
                             f">= 0 m/s")

    def choose(self, gains: np.ndarray) -> np.ndarray:
        """The level each row of ``gains`` ``(n, len(levels))`` holds, NaN where none gains
        more than the threshold (the state machine plays); a ``ValueError`` on a
        non-finite gain."""
        if not np.all(np.isfinite(gains)):
            raise ValueError("OptionRule.choose: a predicted gain is not finite: the "
                             "network's input holds a NaN or an infinity")
        best = np.argmax(gains, axis=1)
        top = gains[np.arange(gains.shape[0]), best]
        return np.where(top > self.threshold, np.asarray(self.levels)[best], np.nan)


@dataclass
class MLPNetwork:
    """The student network: normalisation, tanh hidden layers, a linear output ``z``.

    Attributes
    ----------
    spec : its input's :class:`HistorySpec`.
    mean, scale : the features' normalisation ``(x - mean) / scale`` (``(n_features,)``).
    weights, biases : per layer, ``(n_in, n_out)`` and ``(n_out,)``; the last layer has one
        output, the logit of the clutch force share (an option network's: one per level).
    residual : 0: the output is the share's logit; A in (0, 1]: the output ``z`` corrects
        the state machine's share ``b`` (the last feature) to ``clip(b + A tanh(z), 0, 1)``.
    rule : an :class:`OptionRule`: the outputs are the gains of its levels over the state
        machine, whose share is the last feature (``residual`` must be 0).
    """

    spec: HistorySpec
    mean: np.ndarray
    scale: np.ndarray
    weights: list[np.ndarray]
    biases: list[np.ndarray]
    residual: float = 0.0
    rule: OptionRule | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.residual <= 1.0:
            raise ValueError(f"MLPNetwork.residual = {self.residual!r}: expected a share "
                             f"amplitude in [0, 1] (0: no base controller)")
        if self.rule is not None and self.residual:
            raise ValueError("MLPNetwork: an option network (rule) chooses between the state "
                             "machine and its levels; it takes no residual")
        width = self.spec.n_features() + (1 if self.has_base else 0)
        outputs = 1 if self.rule is None else len(self.rule.levels)
        shapes = [w.shape for w in self.weights]
        if (self.mean.shape != (width,) or self.scale.shape != (width,) or not shapes
                or shapes[0][0] != width or shapes[-1][1] != outputs
                or any(a[1] != b[0] for a, b in zip(shapes, shapes[1:], strict=False))
                or [b.shape for b in self.biases] != [(s[1],) for s in shapes]):
            raise ValueError(f"MLPNetwork: layer shapes {shapes} (biases "
                             f"{[b.shape for b in self.biases]}) and normalisation "
                             f"{self.mean.shape} do not make a network from {width} features "
                             f"({self.spec}) to {outputs} output(s)")

    @property
    def has_base(self) -> bool:
        """Whether the state machine runs beside the network (its share the last feature)."""
        return bool(self.residual) or self.rule is not None

    @property
    def n_features(self) -> int:
        """Width of the input."""
        return int(self.mean.shape[0])

    def outputs(self, features: np.ndarray) -> np.ndarray:
        """The outputs ``(n, n_outputs)`` for the feature batch ``(n, n_features)``: the
        logit ``z``, or an option network's gains (m/s)."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / self.scale
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = np.tanh(x @ w + b)
        return x @ self.weights[-1] + self.biases[-1]

    def logit(self, features: np.ndarray) -> np.ndarray:
        """The output ``z`` ``(n,)`` of a share or residual network."""
        return self.outputs(features)[:, 0]

    @classmethod
    def ensemble(cls, members: Sequence[MLPNetwork]) -> MLPNetwork:
        """One network whose output is the mean of the ``members``' (same input, its
        normalisation and layer count): their hidden layers side by side, block-diagonal,
        and the output layer averaging them. It is the ensemble, exactly, in one pass."""
        if not members or len(members[0].weights) < 2:
            raise ValueError("MLPNetwork.ensemble: needs one or more members with a hidden "
                             "layer")
        first = members[0]
        if any(m.spec != first.spec or m.rule != first.rule or m.residual != first.residual
               or len(m.weights) != len(first.weights)
               or not (np.array_equal(m.mean, first.mean)
                       and np.array_equal(m.scale, first.scale)) for m in members):
            raise ValueError("MLPNetwork.ensemble: the members differ in their input, "
                             "normalisation, depth or kind")
        weights, biases = [], []
        for layer in range(len(first.weights)):
            ws = [m.weights[layer] for m in members]
            if layer == 0:
                w = np.concatenate(ws, axis=1)
            elif layer == len(first.weights) - 1:
                w = np.concatenate(ws, axis=0) / len(members)
            else:
                w = _block_diagonal(ws)
            weights.append(w)
            bs = [m.biases[layer] for m in members]
            biases.append(np.mean(bs, axis=0) if layer == len(first.weights) - 1
                          else np.concatenate(bs))
        return cls(spec=first.spec, mean=first.mean, scale=first.scale, weights=weights,
                   biases=biases, residual=first.residual, rule=first.rule)

    def share(self, features: np.ndarray) -> np.ndarray:
        """Clutch force share p / p_max in [0, 1], shape ``(n,)`` (not of an option network,
        whose choice depends on the time: :class:`DistilledController` plays it)."""
        if self.rule is not None:
            raise ValueError("MLPNetwork.share: an option network's share depends on its "
                             "decisions' times; play it with DistilledController")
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
        if self.rule is not None:
            out |= {"levels": np.asarray(self.rule.levels, dtype=np.float64),
                    "hold": np.array(self.rule.hold), "every": np.array(self.rule.every),
                    "threshold": np.array(self.rule.threshold)}
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            out[f"w{i}"], out[f"b{i}"] = w, b
        return out

    @classmethod
    def from_arrays(cls, arrays: Any) -> MLPNetwork:
        """The network from the named arrays of :meth:`arrays` (a dict or an ``NpzFile``)."""
        spec = HistorySpec(frames=int(arrays["frames"]), stride=int(arrays["stride"]),
                           memory=bool(arrays["memory"]))
        layers = sum(1 for key in arrays if key.startswith("w"))
        rule = None if "levels" not in arrays else OptionRule(
            levels=tuple(float(v) for v in arrays["levels"]), hold=int(arrays["hold"]),
            every=int(arrays["every"]), threshold=float(arrays["threshold"]))
        return cls(spec=spec, rule=rule, mean=np.asarray(arrays["mean"], np.float64),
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
        """Write the network, normalisation included, as ONNX: ``obs`` (the features,
        ``(n, n_features)`` float32) in, ``action`` ``(n, 1)`` out, or an option network's
        ``gain`` ``(n, len(levels))`` (needs torch and onnx)."""
        from agents.export import export_policy

        path = Path(path)
        export_policy(self.torch_module(), path, self.n_features,
                      output_name="action" if self.rule is None else "gain")
        return path

    def torch_module(self) -> Any:
        """The network as a ``torch.nn.Module`` (features in, action or an option network's
        gains out; float32)."""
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
                if net.rule is not None:
                    return z
                if not net.residual:
                    return torch.tanh(0.5 * z)
                share = features[:, -1:] + net.residual * torch.tanh(z)
                return 2.0 * torch.clamp(share, 0.0, 1.0) - 1.0

        return _Module().eval()


def _block_diagonal(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """The matrices ``blocks`` on the diagonal of one, zeros elsewhere."""
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


def read_meta(folder: str | Path) -> dict[str, Any]:
    """The ``meta.json`` of a network's folder (``{}`` where there is none)."""
    path = Path(folder) / META_FILE
    return json.loads(path.read_text()) if path.is_file() else {}


class StudentInput:
    """A student's input, step by step, for ``n`` lanes from their episodes' start: its
    :class:`ObsHistory` of the observations and, with a ``base`` (the state machine of a
    residual or option network), that controller's share as the last feature;
    :attr:`base_state` is its state."""

    def __init__(self, n: int, spec: HistorySpec, base: Controller | None = None) -> None:
        self.history = ObsHistory(n, spec)
        self.base = base
        self.base_state = None if base is None else base.initial_state(n)

    @property
    def n(self) -> int:
        """Number of lanes."""
        return int(self.history.low.shape[0])

    def reset_lanes(self, lanes: np.ndarray) -> None:
        """Start the memory (and the base's state) of the lanes in the bool mask ``lanes``
        afresh."""
        self.history.reset_lanes(lanes)
        if self.base is not None:
            self.base_state = self.base.reset_lanes(self.base_state, lanes)

    def push(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The features ``(n, n_features)`` of the observation batch ``obs`` and the base's
        action ``(n, 1)`` on it (None without a base)."""
        obs = np.asarray(obs, dtype=np.float64)  # as Controller.predict gives it
        features = self.history.push(obs)
        if self.base is None:
            return features, None
        action, self.base_state = self.base.act(obs, self.base_state)
        return with_base_share(features, action), action


@dataclass
class StudentMemory:
    """A :class:`DistilledController`'s state: its input's memory (:class:`StudentInput`)
    and, for an option network, each lane's clock (control steps since its episode's
    start), the level it holds (NaN: none) and the steps it still holds it."""

    inputs: StudentInput
    clock: np.ndarray
    held: np.ndarray
    left: np.ndarray

    @classmethod
    def start(cls, inputs: StudentInput) -> StudentMemory:
        n = inputs.n
        return cls(inputs, np.zeros(n, dtype=np.int64), np.full(n, np.nan),
                   np.zeros(n, dtype=np.int64))

    def reset_lanes(self, lanes: np.ndarray) -> None:
        """Start the lanes in the bool mask ``lanes`` afresh: their input's memory, clock
        and held level."""
        self.inputs.reset_lanes(lanes)
        self.clock[lanes], self.held[lanes], self.left[lanes] = 0, np.nan, 0


class DistilledController(Controller):
    """``mpc_distilled``: the student network of a model-based teacher (see the module
    docstring).

    Parameters
    ----------
    env_id : the id whose calibration the state machine of a residual or option network
        takes (as the benchmark makes it; None: the flagship's); a direct network ignores
        it: one network plays every id and sees only the observations.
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
        self.base = base_state_machine(env_id) if self.network.has_base else None

    def __repr__(self) -> str:
        return f"DistilledController({self.path}, {asdict(self.network.spec)})"

    def initial_state(self, n: int) -> StudentMemory:
        """Empty memories of ``n`` lanes (and the base state machine's initial state)."""
        return StudentMemory.start(StudentInput(n, self.network.spec, self.base))

    def reset_lanes(self, state: StudentMemory, lanes: np.ndarray) -> StudentMemory:
        """Forget the past of the lanes in the bool mask ``lanes``."""
        state.reset_lanes(lanes)
        return state

    def act(self, obs: np.ndarray, state: StudentMemory) -> tuple[np.ndarray, StudentMemory]:
        """Actions ``(n, 1)`` in [-1, 1] from the network on the lanes' memories."""
        if obs.shape[0] != state.inputs.n:
            raise ValueError(f"mpc_distilled: the state holds {state.inputs.n} lanes, "
                             f"predict got {obs.shape[0]} observations (pass state=None to "
                             f"start afresh)")
        features, base_action = state.inputs.push(obs)
        rule = self.network.rule
        if rule is None:
            return self.network.action(features), state
        deciding = state.clock % rule.every == 0
        if deciding.any():
            state.held[deciding] = rule.choose(self.network.outputs(features[deciding]))
            state.left[deciding] = rule.hold
        holding = (state.left > 0) & ~np.isnan(state.held)
        action = np.where(holding, 2.0 * state.held - 1.0,
                          np.asarray(base_action, dtype=np.float64).reshape(-1))
        state.left -= 1
        state.clock += 1
        return action.astype(np.float32).reshape(-1, 1), state


def base_state_machine(env_id: str | None) -> Controller:
    """The state machine a residual or option student drives with: its calibration for
    ``env_id`` (the flagship's if None), as the benchmark makes it."""
    from agents.bench.suite import calibration
    from agents.registry import make_controller

    return make_controller("state_machine",
                           **calibration("state_machine", env_id or "LSDiffCorner-v0"))


def with_base_share(features: np.ndarray, base_action: np.ndarray) -> np.ndarray:
    """``features`` with the base controller's share ``(action + 1) / 2`` as the last
    column (a residual network's input)."""
    share = 0.5 * (np.asarray(base_action, dtype=np.float64).reshape(-1, 1) + 1.0)
    return np.concatenate([features, share], axis=1)

