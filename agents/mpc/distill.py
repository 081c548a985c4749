"""Train ``mpc_distilled``: behaviour cloning of an MPC teacher with DAgger.

Each iteration plays ``episodes_per_id`` episodes of every id with the teacher
(``mpc_privileged``, :func:`agents.mpc.privileged_mpc`, told the static hidden draws, or
``mpc``, which estimates them from the sensors as the student must) attached to the same
lanes, so that it labels every state the car visits with its clutch share there:

* iteration 0: the teacher drives;
* iteration i >= 1: the car plays the convex mixture ``beta_i x teacher + (1 - beta_i) x
  student`` of the two shares, ``beta_i = beta x beta_decay^(i - 1)`` (``beta = 0``: the
  student alone, plain DAgger).

With the ``rollout`` teacher (:mod:`agents.mpc.advantage`) the labels are instead the
gains of holding each clutch level over the state machine, from rollouts on forks of the
real car, and the student an option network (:class:`agents.mpc.distilled.OptionRule`)
fitted to them by the Huber loss, an ensemble of ``ensemble`` networks averaged into one;
the state machine drives at iteration 0 and the student at the later ones.

The labelled states aggregate over the iterations, and after each one a fresh MLP (tanh
hidden layers, :class:`agents.mpc.distilled.MLPNetwork`) is fitted with torch by the mean
squared error of the share (a residual student, ``residual`` = A > 0: of its correction
of the state machine's share, the teacher's correction clipped to [-A, A]). With
``stakes`` = S > 0 the error is cost-sensitive: each label weighs min(stakes / S, 1), its
stakes being what the teacher's best plan gained over its median candidate at that
decision (:meth:`agents.mpc.planner.Planner.plan`), so that states where the clutch
does not change the episode teach nothing; ``shrink`` adds its weight times the mean
square of a residual student's correction, pulling it to the state machine wherever the
teacher's choice does not matter. The network is then played
against the state machine on held-out episodes
(paired, the same seeds). Every seed comes from :data:`agents.bench.suite.TUNE_SEEDS`:
training seeds from ``[0, 90 000)``, validation from ``90 000 + ...`` (see
:func:`validation_seeds`), never a reported seed.

After every iteration the output folder holds the network of the best validation score so
far (``weights.npz``, ``model.onnx``), ``meta.json`` (the command, the seeds, the data's
cost, the validation curve), each iteration's network (``iteration_<i>.npz``) and the
aggregated data (``dataset.npz``: each label's features, target (the teacher's share or the
options' gains), stakes, iteration and id), so that a crash loses nothing already saved.

``python -m agents.mpc.distill --out DIR --iterations N --episodes-per-id K --epochs E
--seed S`` (``--help`` for the rest).
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import os
import shutil
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.bench.rollout import run_episodes
from agents.bench.suite import SUITE_IDS, TUNE_SEEDS, calibration
from agents.registry import make_controller

from .advantage import collect_gains, step_playing
from .distilled import (
    META_FILE,
    ONNX_FILE,
    WEIGHTS_FILE,
    DistilledController,
    HistorySpec,
    MLPNetwork,
    OptionRule,
    StudentInput,
    base_state_machine,
)
from .planner import control_steps

log = logging.getLogger(__name__)

#: training seeds are drawn from [0, TRAIN_SEED_END); validation seeds lie above it
TRAIN_SEED_END = 90_000
#: the suite's control period (s): every id runs its controller at 50 Hz
CONTROL_DT = 0.02
#: the settings of the rollout teacher and its option student alone
ROLLOUT_ONLY = ("hold", "decide_every", "threshold", "label_every", "ensemble", "huber")
#: first validation seed of the ids (id j's are VALIDATION_SEED_BASE + 100 j + k)
VALIDATION_SEED_BASE = 90_000
#: first seed of the held-out evaluation (id j's are EVALUATION_SEED_BASE + 200 j + k)
EVALUATION_SEED_BASE = 95_000
#: the teachers a student can learn from (``rollout``: the gains of clutch options over the
#: state machine, :mod:`agents.mpc.advantage`)
TEACHERS = ("mpc_privileged", "mpc", "rollout")


@dataclass
class DistillSettings:
    """Settings of :func:`distill` (units in brackets).

    Attributes
    ----------
    iterations : DAgger iterations (iteration 0: the teacher drives).
    episodes_per_id : training episodes per id and iteration.
    epochs : passes over the aggregated data per fit.
    seed : seeds the training seeds' draw, the network's initialisation and the batches.
    ids : scenario ids (default: the suite).
    frames, stride, memory : the student's :class:`HistorySpec`.
    hidden, layers : width and number of the tanh hidden layers.
    beta, beta_decay : the teacher's weight in the played share at iteration 1, and its
        factor per further iteration.
    lr, batch_size, weight_decay : Adam's step, mini-batch (samples) and L2 weight.
    val_episodes : held-out episodes per id for each iteration's validation (0: none).
    teacher : keyword arguments of the teacher (planner settings).
    teacher_name : the teacher, ``"mpc_privileged"``, ``"mpc"`` or ``"rollout"``.
    residual : 0: the student gives the share; A in (0, 1]: a correction in [-A, A] of the
        share of the state machine (calibrated per id), whose share is its last feature.
    stakes : 0: every label weighs 1; S > 0 (m/s): a label weighs min(stakes / S, 1).
    shrink : weight of the mean square of a residual student's correction in the loss
        (0: none; needs ``residual``).
    hold, decide_every, threshold : with the ``rollout`` teacher, the student's
        :class:`OptionRule`: the time a level is held (s; the labels' too), between two of
        its decisions (s) and the least predicted gain it acts on (m/s).
    label_every : with ``rollout``, the time between two labelled steps (s).
    ensemble : with ``rollout``, networks fitted (other seeds) and averaged into one.
    huber : with ``rollout``, the Huber loss's threshold (m/s of gain).
    workers : processes that play the ids in parallel.
    """

    iterations: int = 3
    episodes_per_id: int = 8
    epochs: int = 30
    seed: int = 0
    ids: tuple[str, ...] = SUITE_IDS
    frames: int = 6
    stride: int = 5
    memory: bool = True
    hidden: int = 64
    layers: int = 2
    beta: float = 0.5
    beta_decay: float = 0.5
    lr: float = 3e-3
    batch_size: int = 512
    weight_decay: float = 0.0
    val_episodes: int = 4
    teacher: dict[str, Any] = field(default_factory=dict)
    teacher_name: str = "mpc_privileged"
    residual: float = 0.0
    stakes: float = 0.0
    shrink: float = 0.0
    hold: float = 0.5
    decide_every: float = 0.5
    threshold: float = 0.05
    label_every: float = 0.2
    ensemble: int = 1
    huber: float = 1.0
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("iterations", "episodes_per_id", "epochs", "hidden", "layers",
                     "batch_size", "ensemble", "workers"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"DistillSettings.{name} = {getattr(self, name)!r}: "
                                 f"expected an integer >= 1")
        if self.val_episodes < 0 or self.val_episodes > 100:
            raise ValueError(f"val_episodes = {self.val_episodes}: expected 0..100")
        if not 0.0 <= self.beta <= 1.0 or not 0.0 <= self.beta_decay <= 1.0:
            raise ValueError(f"beta = {self.beta}, beta_decay = {self.beta_decay}: expected "
                             f"values in [0, 1]")
        if self.teacher_name not in TEACHERS:
            raise ValueError(f"teacher_name = {self.teacher_name!r}: choose among "
                             f"{', '.join(TEACHERS)}")
        if not 0.0 <= self.residual <= 1.0:
            raise ValueError(f"residual = {self.residual}: expected a share amplitude in "
                             f"[0, 1] (0: no base controller)")
        if not (np.isfinite(self.stakes) and self.stakes >= 0.0):
            raise ValueError(f"stakes = {self.stakes}: expected a score scale >= 0 m/s (0: "
                             f"every label weighs 1)")
        if not (np.isfinite(self.shrink) and self.shrink >= 0.0):
            raise ValueError(f"shrink = {self.shrink}: expected a weight >= 0")
        if self.shrink and not self.residual:
            raise ValueError(f"shrink = {self.shrink} pulls a residual student's correction "
                             f"to 0: it needs residual > 0")
        if self.rollout:
            if self.residual or self.stakes:
                raise ValueError("the rollout teacher's student is an option network: it "
                                 "takes no residual and no stakes weights")
            if not (np.isfinite(self.huber) and self.huber > 0.0):
                raise ValueError(f"huber = {self.huber}: expected a threshold > 0 m/s")
            self.steps("label_every")
            try:
                self.rule  # noqa: B018  (validates hold, decide_every and threshold)
            except ValueError as err:
                raise ValueError(f"{err} (--hold, --decide-every, --threshold)") from None
        else:
            defaults = {f.name: f.default for f in fields(self) if f.name in ROLLOUT_ONLY}
            changed = sorted(n for n in ROLLOUT_ONLY if getattr(self, n) != defaults[n])
            if changed:
                raise ValueError(f"{', '.join(changed)} apply to the rollout teacher only: "
                                 f"pass --teacher-controller rollout, or leave them at their "
                                 f"defaults")
        unknown = sorted(set(self.ids) - set(SUITE_IDS))
        if unknown or not self.ids:
            raise ValueError(f"ids {list(self.ids)}: choose among {', '.join(SUITE_IDS)}")
        self.spec  # noqa: B018  (validates frames and stride)

    @property
    def spec(self) -> HistorySpec:
        """The student's memory."""
        return HistorySpec(frames=self.frames, stride=self.stride, memory=self.memory)

    @property
    def rollout(self) -> bool:
        """Whether the teacher is the rollout over the state machine (option students)."""
        return self.teacher_name == "rollout"

    def steps(self, name: str) -> int:
        """The time setting ``name`` (s) in control steps (:func:`control_steps`)."""
        return control_steps(f"DistillSettings.{name}", getattr(self, name), CONTROL_DT)

    @property
    def rule(self) -> OptionRule:
        """The option student's decision rule (with the ``rollout`` teacher)."""
        return OptionRule(hold=self.steps("hold"), every=self.steps("decide_every"),
                          threshold=self.threshold)

    @property
    def n_features(self) -> int:
        """Width of the student's input (the history, and the state machine's share)."""
        return self.spec.n_features() + (1 if self.residual or self.rollout else 0)

    def mixture(self, iteration: int) -> float:
        """The teacher's weight in the played share at ``iteration`` (1 at iteration 0; with
        the ``rollout`` teacher the student alone drives from iteration 1)."""
        if self.rollout:
            return 1.0 if iteration == 0 else 0.0
        return 1.0 if iteration == 0 else self.beta * self.beta_decay ** (iteration - 1)


def training_seeds(settings: DistillSettings) -> list[list[list[int]]]:
    """``seeds[i][j]``: the training seeds of iteration i and id j, distinct, drawn from
    ``[0, TRAIN_SEED_END)`` (inside TUNE_SEEDS) by ``settings.seed``."""
    n_ids, k = len(settings.ids), settings.episodes_per_id
    total = settings.iterations * n_ids * k
    if total > TRAIN_SEED_END or TRAIN_SEED_END > TUNE_SEEDS.stop:
        raise ValueError(f"{total} training episodes do not fit in the seeds [0, "
                         f"{TRAIN_SEED_END})")
    flat = np.random.default_rng(settings.seed).choice(TRAIN_SEED_END, total, replace=False)
    return [[[int(s) for s in flat[(i * n_ids + j) * k:(i * n_ids + j + 1) * k]]
             for j in range(n_ids)] for i in range(settings.iterations)]


def validation_seeds(env_id: str, episodes: int, base: int = VALIDATION_SEED_BASE,
                     per_id: int = 100) -> list[int]:
    """Held-out TUNE_SEEDS of ``env_id``: ``base + per_id x (its suite index) + k``."""
    if episodes > per_id:
        raise ValueError(f"{episodes} episodes per id: at most {per_id}")
    seeds = [base + per_id * SUITE_IDS.index(env_id) + k for k in range(episodes)]
    if seeds[-1] not in TUNE_SEEDS:
        raise ValueError(f"seed {seeds[-1]} is not a tuning seed")
    return seeds


# ----------------------------------------------------------------------------------------
def collect(env_id: str, seeds: Sequence[int], spec: HistorySpec,
            student: dict[str, np.ndarray] | None, mixture: float,
            teacher: dict[str, Any], teacher_name: str = "mpc_privileged",
            residual: float = 0.0) -> dict[str, Any]:
    """Play one episode per seed of ``env_id`` and label every step with the teacher.

    Parameters
    ----------
    env_id, seeds : the episodes (one lane each, all in one batch).
    spec : the student's memory: the features recorded are the student's input.
    student : the student network's arrays (:meth:`MLPNetwork.arrays`), or None (the
        teacher drives).
    mixture : the teacher's weight in the played share (1: the teacher drives).
    teacher : keyword arguments of the teacher on top of the id's calibration.
    teacher_name : the teacher (:data:`TEACHERS`).
    residual : > 0: the features end with the state machine's share (a residual
        student's input, :func:`agents.mpc.distilled.with_base_share`).

    Returns
    -------
    ``features`` (float32 ``(m, n_features)``), ``target`` (the teacher's share, float32
    ``(m,)``), ``stakes`` (of the teacher's decision behind each label, m/s, float32
    ``(m,)``), ``episodes``, ``labels`` (= m), ``scores`` (of the episodes as played, m/s),
    ``state_machine_scores`` (the state machine on the same seeds, m/s), ``wall_s`` and
    ``cpu_s`` (this process's CPU seconds, the state machine's episodes included),
    ``decision_ms`` (the teacher's mean compute per decision).
    """
    t0, c0 = time.perf_counter(), time.process_time()
    net = None if student is None else MLPNetwork.from_arrays(student)
    n = len(seeds)
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    features: list[np.ndarray] = []
    labels: list[np.ndarray] = []
    stakes: list[np.ndarray] = []
    try:
        obs, _ = venv.reset(seed=[int(s) for s in seeds])
        ctrl = make_controller(teacher_name, **{**calibration(teacher_name, env_id), **teacher})
        playing = np.ones(n, dtype=bool)
        ctrl.attach(venv.unwrapped.batch, np.arange(n), playing)
        inputs = StudentInput(n, spec, base_state_machine(env_id) if residual else None)
        state, scores = None, np.zeros(n)
        while playing.any():
            told, state = ctrl.predict(obs, state)
            x, _ = inputs.push(obs)
            share = 0.5 * (told[:, 0].astype(np.float64) + 1.0)
            features.append(x[playing].astype(np.float32))
            labels.append(share[playing].astype(np.float32))
            stakes.append(state.stakes[playing].astype(np.float32))
            if net is not None and mixture < 1.0:
                share = mixture * share + (1.0 - mixture) * net.share(x)
            action = np.where(playing, 2.0 * share - 1.0, 0.0).astype(np.float32)
            obs = step_playing(venv, action, playing, scores)
    finally:
        venv.close()
    decisions = ctrl.timing.decision_ms
    sm = make_controller("state_machine", **calibration("state_machine", env_id))
    (paired,) = run_episodes(sm, env_id, seeds, names=["state_machine"])
    return {"features": np.concatenate(features), "target": np.concatenate(labels),
            "stakes": np.concatenate(stakes), "episodes": n,
            "labels": int(sum(len(b) for b in labels)),
            "scores": scores.tolist(), "state_machine_scores": [fi["score"] for fi in paired],
            "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
            "decision_ms": float(np.mean(decisions)) if decisions else 0.0}


def validate(env_id: str, seeds: Sequence[int],
             student: dict[str, np.ndarray]) -> dict[str, Any]:
    """Paired scores of the student and the state machine (its calibration for ``env_id``)
    on ``seeds``: per-episode ``student`` and ``state_machine`` scores (m/s) and
    failures."""
    ctrl = DistilledController(env_id, network=MLPNetwork.from_arrays(student))
    sm = make_controller("state_machine", **calibration("state_machine", env_id))
    infos = run_episodes([ctrl, sm], env_id, seeds, names=["mpc_distilled", "state_machine"])
    out: dict[str, Any] = {"seeds": [int(s) for s in seeds]}
    for name, runs in zip(("student", "state_machine"), infos, strict=True):
        out[name] = [round(float(fi["score"]), 4) for fi in runs]
        out[f"{name}_failures"] = int(sum(fi["outcome"] != "exit" for fi in runs))
    return out


def label_weights(stakes: np.ndarray, scale: float) -> np.ndarray:
    """Each label's weight in the loss: 1 (``scale`` 0), else min(stakes / scale, 1)."""
    if not scale:
        return np.ones(stakes.shape)
    return np.clip(np.asarray(stakes, dtype=np.float64) / scale, 0.0, 1.0)


def _train(features: np.ndarray, n_out: int, loss_of: Any, settings: DistillSettings,
           seed: int) -> tuple[dict[str, Any], dict[str, float]]:
    """Fit a fresh MLP (``settings.hidden`` x ``settings.layers`` tanh, ``n_out`` linear
    outputs) on the normalised ``features`` with Adam and a cosine schedule, the mini-batch
    loss being ``loss_of(outputs, index)``; return the network's arrays (``mean``,
    ``scale``, ``weights``, ``biases``) and the training's ``loss`` (last epoch's mean),
    ``loss_first`` and ``wall_s``."""
    import torch

    t0 = time.perf_counter()
    torch.manual_seed(seed)
    mean = features.mean(axis=0).astype(np.float64)
    scale = np.maximum(features.std(axis=0).astype(np.float64), 1e-3)
    x = torch.tensor((features - mean) / scale, dtype=torch.float32)
    sizes = [features.shape[1]] + [settings.hidden] * settings.layers + [n_out]
    linears = [torch.nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
    modules: list[torch.nn.Module] = []
    for layer in linears[:-1]:
        modules += [layer, torch.nn.Tanh()]
    model = torch.nn.Sequential(*modules, linears[-1])
    opt = torch.optim.Adam(model.parameters(), lr=settings.lr,
                           weight_decay=settings.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=settings.epochs)
    gen = torch.Generator().manual_seed(seed)
    losses: list[float] = []
    for _ in range(settings.epochs):
        order = torch.randperm(x.shape[0], generator=gen)
        total = 0.0
        for start in range(0, x.shape[0], settings.batch_size):
            idx = order[start:start + settings.batch_size]
            loss = loss_of(model(x[idx]), idx)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * idx.numel()
        sched.step()
        losses.append(total / x.shape[0])
    arrays = {"mean": mean, "scale": scale,
              "weights": [lin.weight.detach().double().numpy().T.copy() for lin in linears],
              "biases": [lin.bias.detach().double().numpy().copy() for lin in linears]}
    return arrays, {"loss": losses[-1], "loss_first": losses[0],
                    "wall_s": time.perf_counter() - t0}


def fit(features: np.ndarray, share: np.ndarray, settings: DistillSettings,
        seed: int, stakes: np.ndarray | None = None) -> tuple[MLPNetwork, dict[str, float]]:
    """Fit a fresh MLP to the labels ``share`` by MSE (torch, Adam): of the share, or for a
    residual student (``settings.residual`` = A > 0) of its correction ``A tanh(z)`` of
    the base share (the last feature) against the label's, clipped to [-A, A]; each label
    weighted by :func:`label_weights` of its ``stakes`` (None: all 1), plus
    ``settings.shrink`` times the mean square of the correction; return it and the
    training's ``loss`` (last epoch's mean), ``loss_first`` and ``wall_s``."""
    import torch

    amplitude = settings.residual
    target = np.clip(share - features[:, -1], -amplitude, amplitude) if amplitude else share
    y = torch.tensor(target, dtype=torch.float32)
    w = torch.tensor(np.ones(share.shape) if stakes is None
                     else label_weights(stakes, settings.stakes), dtype=torch.float32)

    def loss_of(out: Any, idx: Any) -> Any:
        z = out[:, 0]
        pred = amplitude * torch.tanh(z) if amplitude else torch.sigmoid(z)
        loss = torch.mean(w[idx] * (pred - y[idx]) ** 2)
        return loss + settings.shrink * torch.mean(pred ** 2) if settings.shrink else loss

    arrays, train = _train(features, 1, loss_of, settings, seed)
    return MLPNetwork(spec=settings.spec, residual=amplitude, **arrays), train


def fit_gains(features: np.ndarray, gains: np.ndarray, settings: DistillSettings,
              seed: int) -> tuple[MLPNetwork, dict[str, float]]:
    """Fit ``settings.ensemble`` fresh MLPs (seeds ``seed``, ``seed + 1``, ...) to the
    options' gains ``gains`` ``(m, len(levels))`` (m/s) by the Huber loss of threshold
    ``settings.huber`` and return their average as one option network
    (:meth:`MLPNetwork.ensemble`, with ``settings.rule``) and the training's mean ``loss``,
    ``loss_first`` and total ``wall_s``."""
    import torch

    y = torch.tensor(gains, dtype=torch.float32)

    def loss_of(out: Any, idx: Any) -> Any:
        return torch.nn.functional.huber_loss(out, y[idx], delta=settings.huber)

    members, trains = [], []
    for k in range(settings.ensemble):
        arrays, train = _train(features, gains.shape[1], loss_of, settings, seed + k)
        members.append(MLPNetwork(spec=settings.spec, rule=settings.rule, **arrays))
        trains.append(train)
    return MLPNetwork.ensemble(members), {
        "loss": float(np.mean([t["loss"] for t in trains])),
        "loss_first": float(np.mean([t["loss_first"] for t in trains])),
        "wall_s": float(sum(t["wall_s"] for t in trains))}


def _map(fn: Any, tasks: list[tuple[Any, ...]], workers: int, bar: Any) -> list[Any]:
    """``fn(*task)`` for every task, in order, in ``workers`` processes (1: this one)."""
    if workers == 1:
        out = []
        for task in tasks:
            out.append(fn(*task))
            bar.update(1)
        return out
    # spawn: a process forked after torch has run its thread pool can hang
    with ProcessPoolExecutor(max_workers=workers,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(fn, *task) for task in tasks]
        out = []
        for fut in futures:
            out.append(fut.result())
            bar.update(1)
        return out


def _summary(validation: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Mean paired difference (student - state machine, m/s) with its standard error,
    the means and failures over every id's validation episodes."""
    student = np.concatenate([v["student"] for v in validation.values()])
    sm = np.concatenate([v["state_machine"] for v in validation.values()])
    diff = student - sm
    sem = float(diff.std(ddof=1) / np.sqrt(diff.size)) if diff.size > 1 else None
    return {"episodes": int(diff.size), "student_mean": float(student.mean()),
            "state_machine_mean": float(sm.mean()), "diff_mean": float(diff.mean()),
            "diff_sem": sem,
            "student_failures": int(sum(v["student_failures"] for v in validation.values())),
            "state_machine_failures": int(sum(v["state_machine_failures"]
                                              for v in validation.values()))}


def _played(parts: list[dict[str, Any]], ids: Sequence[str]) -> dict[str, Any]:
    """Mean score (m/s) of the training episodes as played (the teacher at iteration 0,
    the mixture later) and of the state machine on the same seeds, overall and per id."""
    played = np.concatenate([p["scores"] for p in parts])
    sm = np.concatenate([p["state_machine_scores"] for p in parts])
    return {"mean": float(played.mean()), "state_machine_mean": float(sm.mean()),
            "failures": int((played <= 0).sum()), "state_machine_failures": int((sm <= 0).sum()),
            "per_id": {e: [round(float(np.mean(p["scores"])), 4),
                           round(float(np.mean(p["state_machine_scores"])), 4)]
                       for e, p in zip(ids, parts, strict=True)}}


def _stakes_summary(stakes: np.ndarray) -> dict[str, float]:
    """Share of the labels whose decision had no stakes, and the stakes' quartiles (m/s)."""
    finite = stakes[np.isfinite(stakes)]
    if not finite.size:
        return {"zero_share": 0.0}
    q = np.percentile(finite, [25, 50, 75])
    return {"zero_share": round(float(np.mean(finite <= 0.0)), 4),
            **{k: round(float(v), 4) for k, v in zip(("q25", "median", "q75"), q, strict=True)}}


def _save_dataset(path: Path, features: list[np.ndarray], target: list[np.ndarray],
                  stakes: list[np.ndarray], iteration: list[np.ndarray],
                  env_index: list[np.ndarray]) -> None:
    """Write the labels: each one's features, target (the teacher's share, or the options'
    gains), stakes, DAgger iteration and id (``env_index``, its index in
    :data:`SUITE_IDS`; -1 where a resumed run's older data did not record it)."""
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, features=np.concatenate(features), target=np.concatenate(target),
             stakes=np.concatenate(stakes), iteration=np.concatenate(iteration),
             env_index=np.concatenate(env_index))
    os.replace(tmp, path)


def _target(data: Any) -> np.ndarray:
    """The labels of a ``dataset.npz`` (``share`` in one saved before the gains existed)."""
    return data["target"] if "target" in data.files else data["share"]


def _write_meta(out: Path, meta: dict[str, Any]) -> None:
    tmp = out / (META_FILE + ".tmp")
    tmp.write_text(json.dumps(meta, indent=1) + "\n")
    os.replace(tmp, out / META_FILE)


def distill(out: str | Path, settings: DistillSettings, command: str | None = None,
            progress: bool = True, resume: bool = False) -> dict[str, Any]:
    """Run DAgger (see the module docstring) and write the folder ``out``.

    Parameters
    ----------
    out : the output folder (created; an existing one's files are overwritten).
    settings : the :class:`DistillSettings`.
    command : the command line recorded in meta.json (default: this process's argv).
    progress : show a tqdm bar per iteration.
    resume : take the iterations whose data ``out/dataset.npz`` holds (an earlier run with
        the same settings that stopped) instead of playing them again, and their networks
        ``iteration_<i>.npz`` where saved; their collection cost is then not recorded.

    Returns
    -------
    The contents of ``meta.json``.
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec = settings.spec
    seeds = training_seeds(settings)
    val = {env_id: validation_seeds(env_id, settings.val_episodes) for env_id in settings.ids} \
        if settings.val_episodes else {}
    meta: dict[str, Any] = {
        "controller": "mpc_distilled", "teacher": settings.teacher_name,
        "command": command if command is not None else " ".join(
            ["python -m agents.mpc.distill", *sys.argv[1:]]),
        "settings": asdict(settings) | {"ids": list(settings.ids)},
        "spec": asdict(spec), "n_features": settings.n_features,
        "seed_policy": f"training seeds drawn from [0, {TRAIN_SEED_END}) (TUNE_SEEDS) by "
                       f"seed {settings.seed}; validation seeds {VALIDATION_SEED_BASE} + 100 "
                       f"x (suite index) + k; no reported seed",
        "validation_seeds": val, "iterations": [], "best_iteration": None,
        "data_cost": {"teacher_episodes": 0, "labels": 0, "collect_wall_s": 0.0,
                      "collect_cpu_s": 0.0, "train_wall_s": 0.0, "validation_wall_s": 0.0},
        "files": [WEIGHTS_FILE, ONNX_FILE, META_FILE],
    }
    data_x: list[np.ndarray] = []
    data_y: list[np.ndarray] = []
    data_w: list[np.ndarray] = []
    data_it: list[np.ndarray] = []
    data_env: list[np.ndarray] = []
    stored = np.zeros(0, dtype=np.int16)
    if resume and (out / "dataset.npz").is_file():
        with np.load(out / "dataset.npz") as old:
            data_x, data_y, data_it = [old["features"]], [_target(old)], [old["iteration"]]
            m = len(data_y[0])
            # a dataset saved before the stakes were recorded: every label counts fully
            data_w = [old["stakes"] if "stakes" in old.files
                      else np.full(m, np.inf, np.float32)]
            data_env = [old["env_index"] if "env_index" in old.files
                        else np.full(m, -1, np.int16)]
        stored = data_it[0]
        log.info("resuming: iterations %s from %s", sorted(set(stored.tolist())), out)
    student: dict[str, np.ndarray] | None = None
    best = -np.inf
    for i in range(settings.iterations):
        mix = settings.mixture(i)
        t0 = time.perf_counter()
        resumed = bool((stored == i).any())
        if resumed:
            parts: list[dict[str, Any]] = []
            labels_i = int((stored == i).sum())
        else:
            if settings.rollout:
                collector, tasks = collect_gains, [
                    (env_id, seeds[i][j], spec, student, settings.rule,
                     settings.steps("label_every")) for j, env_id in enumerate(settings.ids)]
            else:
                collector, tasks = collect, [
                    (env_id, seeds[i][j], spec, student, mix, settings.teacher,
                     settings.teacher_name, settings.residual)
                    for j, env_id in enumerate(settings.ids)]
            with tqdm(total=len(tasks), desc=f"DAgger {i} collect (beta {mix:.3g})",
                      disable=not progress, unit="id") as bar:
                parts = _map(collector, tasks, settings.workers, bar)
            labels_i = sum(p["labels"] for p in parts)
            for env_id, part in zip(settings.ids, parts, strict=True):
                data_x.append(part["features"])
                data_y.append(part["target"])
                data_w.append(part["stakes"])
                data_it.append(np.full(part["labels"], i, dtype=np.int16))
                data_env.append(np.full(part["labels"], SUITE_IDS.index(env_id), np.int16))
            _save_dataset(out / "dataset.npz", data_x, data_y, data_w, data_it, data_env)
        collect_wall = time.perf_counter() - t0
        features, target = np.concatenate(data_x), np.concatenate(data_y)
        mask = np.concatenate(data_it) <= i
        features, target = features[mask], target[mask]
        label_stakes = np.concatenate(data_w)[mask]
        played = _played(parts, settings.ids) if parts else None
        if played is not None:
            log.info("iteration %d: %d labels this iteration, %d in all, %.1f s wall; played "
                     "%.3f m/s (%d failures), state machine %.3f m/s (%d) on the same seeds",
                     i, labels_i, len(target), collect_wall, played["mean"],
                     played["failures"], played["state_machine_mean"],
                     played["state_machine_failures"])
        saved = out / f"iteration_{i}.npz"
        if resumed and saved.is_file():
            net = MLPNetwork.load(saved)
            train: dict[str, Any] = {"wall_s": 0.0, "resumed": 1.0}
        else:
            net, train = (fit_gains(features, target, settings, seed=settings.seed + i)
                          if settings.rollout else
                          fit(features, target, settings, seed=settings.seed + i,
                              stakes=label_stakes))
            np.savez(saved, **net.arrays())
            log.info("iteration %d: fit on %d samples, loss %.5f (first epoch %.5f), %.1f s",
                     i, len(target), train["loss"], train["loss_first"], train["wall_s"])
        student = net.arrays()
        t1 = time.perf_counter()
        validation: dict[str, dict[str, Any]] = {}
        if val:
            with tqdm(total=len(val), desc=f"DAgger {i} validate", disable=not progress,
                      unit="id") as bar:
                try:
                    results = _map(validate, [(e, s, student) for e, s in val.items()],
                                   settings.workers, bar)
                    validation = dict(zip(val, results, strict=True))
                except Exception:  # a validation lost must not lose the iteration's data
                    log.exception("iteration %d: validation failed", i)
        val_wall = time.perf_counter() - t1
        record: dict[str, Any] = {
            "iteration": i, "beta": mix, "training_seeds": dict(zip(settings.ids, seeds[i],
                                                                     strict=True)),
            "teacher_episodes": len(settings.ids) * settings.episodes_per_id,
            "labels": labels_i, "samples_total": len(target), "resumed": resumed,
            "collect_wall_s": None if resumed else round(collect_wall, 2),
            "collect_cpu_s": None if resumed else round(sum(p["cpu_s"] for p in parts), 2),
            "teacher_decision_ms": None if resumed else round(float(np.mean(
                [p["decision_ms"] for p in parts])), 3),
            "played": played,
            "train": {k: round(v, 6) for k, v in train.items()},
            "label_stakes": _stakes_summary(label_stakes),
            "validation_wall_s": round(val_wall, 2)}
        if validation:
            record["validation"] = _summary(validation)
            record["validation_per_id"] = {
                e: {"student_mean": float(np.mean(v["student"])),
                    "state_machine_mean": float(np.mean(v["state_machine"])),
                    "student_failures": v["student_failures"],
                    "state_machine_failures": v["state_machine_failures"]}
                for e, v in validation.items()}
            score = record["validation"]["diff_mean"]
            log.info("iteration %d: validation student - state machine %+.3f +- %s m/s "
                     "(%d episodes; failures %d vs %d)", i, score,
                     record["validation"]["diff_sem"], record["validation"]["episodes"],
                     record["validation"]["student_failures"],
                     record["validation"]["state_machine_failures"])
        else:
            score = -np.inf if val else float(i)  # no validation: the last is the best
        meta["iterations"].append(record)
        cost = meta["data_cost"]
        cost["teacher_episodes"] += record["teacher_episodes"]
        cost["labels"] += record["labels"]
        cost["collect_wall_s"] = round(cost["collect_wall_s"]
                                       + (record["collect_wall_s"] or 0.0), 2)
        cost["collect_cpu_s"] = round(cost["collect_cpu_s"] + (record["collect_cpu_s"] or 0.0),
                                      2)
        cost["train_wall_s"] = round(cost["train_wall_s"] + train["wall_s"], 2)
        cost["validation_wall_s"] = round(cost["validation_wall_s"] + val_wall, 2)
        if score > best:
            best = score
            meta["best_iteration"] = i
            net.save(out)
            net.export_onnx(out / ONNX_FILE)
        meta["wall_s"] = round(time.perf_counter() - t_start, 2)
        _write_meta(out, meta)
    return meta


def _read_labels(data_run: Path, settings: DistillSettings
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The features, labels and stakes of ``data_run/dataset.npz``, checked against the
    student of ``settings``: its input's width, its kind of labels (the gains of the
    rollout teacher's levels, or a share), and stakes where it weighs by them."""
    with np.load(data_run / "dataset.npz") as data:
        features, target = data["features"], _target(data)
        stakes = data["stakes"] if "stakes" in data.files else None
    width, need_stakes = settings.n_features, bool(settings.stakes)
    if features.shape[1] != width:
        raise ValueError(f"{data_run}/dataset.npz has {features.shape[1]} features, this "
                         f"student takes {width}: use the data run's --frames, --stride, "
                         f"--no-memory, --residual (on or off) and --teacher-controller")
    expected = (len(settings.rule.levels),) if settings.rollout else ()
    if target.shape[1:] != expected:
        kind = "the gains of a rollout run" if target.ndim == 2 else "an MPC teacher's shares"
        raise ValueError(f"{data_run}/dataset.npz holds {kind} (labels of shape "
                         f"{target.shape}): refit it with the --teacher-controller it was "
                         f"collected with")
    if stakes is None and need_stakes:
        raise ValueError(f"{data_run}/dataset.npz has no stakes (collected before they were "
                         f"recorded): refit it without --stakes")
    return features, target, stakes


def refit(data_runs: str | Path | Sequence[str | Path], out: str | Path,
          settings: DistillSettings, command: str | None = None,
          progress: bool = True) -> dict[str, Any]:
    """Fit a fresh network on the labels earlier runs collected (each ``dataset.npz``,
    every iteration's, of one run or of several pooled) with ``settings``' loss and network
    (``stakes``, ``shrink``, ``epochs``, ``hidden``, ...), validate it as :func:`distill`
    does and write the folder ``out`` (``weights.npz``, ``model.onnx``, ``meta.json``,
    which records the data runs and their cost): other students from the same teacher
    episodes, without playing them again.

    Raises ``ValueError`` where a run's features are not ``settings``' student's (its
    history settings, or ``residual`` on one side only), or where the runs' teachers
    differ.
    """
    from tqdm import tqdm

    runs = ([Path(data_runs)] if isinstance(data_runs, str | Path)
            else [Path(r) for r in data_runs])
    if not runs:
        raise ValueError("refit needs at least one data run")
    out = Path(out)
    sources = []
    for run in runs:
        source = json.loads((run / META_FILE).read_text())
        sources.append({"run": str(run), "teacher": source.get("teacher"),
                        "command": source.get("command"), "data_cost": source.get("data_cost")})
    teachers = sorted({str(s["teacher"]) for s in sources})
    if len(teachers) > 1:
        raise ValueError(f"the data runs have different teachers {teachers}: pool the runs "
                         f"of one teacher")
    if (teachers[0] == "rollout") != settings.rollout:
        raise ValueError(f"the data runs' teacher is {teachers[0]}: refit them with "
                         f"--teacher-controller {teachers[0]}")
    parts = [_read_labels(run, settings) for run in runs]
    features = np.concatenate([p[0] for p in parts])
    target = np.concatenate([p[1] for p in parts])
    stakes = (None if any(p[2] is None for p in parts)
              else np.concatenate([p[2] for p in parts]))
    t0 = time.perf_counter()
    net, train = (fit_gains(features, target, settings, seed=settings.seed) if settings.rollout
                  else fit(features, target, settings, seed=settings.seed, stakes=stakes))
    out.mkdir(parents=True, exist_ok=True)
    net.save(out)
    net.export_onnx(out / ONNX_FILE)
    val = {e: validation_seeds(e, settings.val_episodes) for e in settings.ids} \
        if settings.val_episodes else {}
    with tqdm(total=len(val), desc="validate", disable=not progress, unit="id") as bar:
        results = _map(validate, [(e, s_, net.arrays()) for e, s_ in val.items()],
                       settings.workers, bar)
    validation = dict(zip(val, results, strict=True))
    meta: dict[str, Any] = {
        "controller": "mpc_distilled", "teacher": sources[0]["teacher"],
        "command": command if command is not None else " ".join(
            ["python -m agents.mpc.distill", *sys.argv[1:]]),
        "refit_of": sources[0] if len(sources) == 1 else {"runs": sources},
        "settings": asdict(settings) | {"ids": list(settings.ids)},
        "spec": asdict(settings.spec), "n_features": settings.n_features,
        "validation_seeds": val, "samples": len(target),
        "label_stakes": None if stakes is None else _stakes_summary(stakes),
        "train": {k: round(v, 6) for k, v in train.items()},
        "validation": _summary(validation) if validation else None,
        "files": [WEIGHTS_FILE, ONNX_FILE, META_FILE],
        "wall_s": round(time.perf_counter() - t0, 2)}
    _write_meta(out, meta)
    if validation:
        log.info("refit: validation student - state machine %+.3f +- %s m/s (%d episodes; "
                 "failures %d vs %d)", meta["validation"]["diff_mean"],
                 meta["validation"]["diff_sem"], meta["validation"]["episodes"],
                 meta["validation"]["student_failures"],
                 meta["validation"]["state_machine_failures"])
    return meta


def evaluate(folder: str | Path, episodes: int, ids: Sequence[str] = SUITE_IDS,
             workers: int = 1, progress: bool = True) -> dict[str, Any]:
    """Play the network of ``folder`` against the state machine on ``episodes`` held-out
    tuning seeds per id (``EVALUATION_SEED_BASE + 200 x (suite index) + k``: neither
    training nor validation seeds, nor reported ones) and record the result as
    ``evaluation`` in its meta.json.

    Returns
    -------
    The summary (:func:`_summary`'s keys) with ``per_id`` means and ``seeds``.
    """
    from tqdm import tqdm

    folder = Path(folder)
    student = MLPNetwork.load(folder).arrays()
    seeds = {e: validation_seeds(e, episodes, EVALUATION_SEED_BASE, per_id=200) for e in ids}
    t0 = time.perf_counter()
    with tqdm(total=len(ids), desc="evaluate", disable=not progress, unit="id") as bar:
        results = dict(zip(ids, _map(validate, [(e, s, student) for e, s in seeds.items()],
                                     workers, bar), strict=True))
    out = _summary(results) | {
        "wall_s": round(time.perf_counter() - t0, 2),
        "seeds": {e: [s[0], s[-1]] for e, s in seeds.items()},
        "per_id": {e: {"student_mean": float(np.mean(r["student"])),
                       "state_machine_mean": float(np.mean(r["state_machine"])),
                       "diff_mean": float(np.mean(np.subtract(r["student"],
                                                              r["state_machine"]))),
                       "student_failures": r["student_failures"],
                       "state_machine_failures": r["state_machine_failures"]}
                   for e, r in results.items()}}
    meta_path = folder / META_FILE
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text())
        meta["evaluation"] = out
        _write_meta(folder, meta)
    log.info("evaluation: student - state machine %+.3f +- %.3f m/s over %d held-out "
             "episodes (failures %d vs %d)", out["diff_mean"], out["diff_sem"] or 0.0,
             out["episodes"], out["student_failures"], out["state_machine_failures"])
    return out


def ship(run: str | Path, dest: str | Path) -> None:
    """Copy a run's shipped files (``weights.npz``, ``model.onnx``, ``meta.json``) to
    ``dest`` (created)."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    for name in (WEIGHTS_FILE, ONNX_FILE, META_FILE):
        shutil.copy2(Path(run) / name, dest / name)


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``--help``)."""
    d = DistillSettings()
    p = argparse.ArgumentParser(prog="python -m agents.mpc.distill", description=(
        "Train mpc_distilled: behaviour cloning of an MPC teacher with DAgger on tuning "
        "seeds (iteration 0 the teacher drives, later ones the student with the teacher "
        "mixed in), validated against the state machine on held-out tuning seeds."))
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--iterations", type=int, default=d.iterations)
    p.add_argument("--episodes-per-id", type=int, default=d.episodes_per_id)
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--ids", nargs="+", default=list(d.ids), help="scenario ids (the suite)")
    p.add_argument("--frames", type=int, default=d.frames, help="observations in the history")
    p.add_argument("--stride", type=int, default=d.stride, help="control steps between them")
    p.add_argument("--no-memory", action="store_true",
                   help="no running min/max of the observations")
    p.add_argument("--hidden", type=int, default=d.hidden)
    p.add_argument("--layers", type=int, default=d.layers)
    p.add_argument("--beta", type=float, default=d.beta,
                   help="teacher's weight in the played share at iteration 1")
    p.add_argument("--beta-decay", type=float, default=d.beta_decay)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--val-episodes", type=int, default=d.val_episodes,
                   help="held-out validation episodes per id and iteration")
    p.add_argument("--teacher", type=json.loads, default={},
                   help='the teacher\'s settings as JSON, e.g. \'{"candidates": 16}\'')
    p.add_argument("--teacher-controller", choices=TEACHERS, default=d.teacher_name,
                   help=f"the teacher (default {d.teacher_name}; mpc estimates the hidden "
                        f"draws from the sensors, as the student must; rollout labels the "
                        f"gains of clutch options over the state machine)")
    p.add_argument("--residual", type=float, default=d.residual, metavar="A", help=(
        "a residual student: a correction in [-A, A] of the state machine's share "
        "(calibrated per id) instead of the share itself (default 0: off)"))
    p.add_argument("--stakes", type=float, default=d.stakes, metavar="S", help=(
        "cost-sensitive labels: each weighs min(stakes / S, 1), its stakes being the "
        "teacher's best plan's gain over its median candidate (m/s; default 0: all 1)"))
    p.add_argument("--shrink", type=float, default=d.shrink, help=(
        "with --residual: weight of the mean square of the correction in the loss, pulling "
        "the student to the state machine where the teacher's choice does not matter "
        "(default 0)"))
    p.add_argument("--hold", type=float, default=d.hold, help=(
        f"with --teacher-controller rollout: the time an option holds its level, s "
        f"(default {d.hold})"))
    p.add_argument("--decide-every", type=float, default=d.decide_every, help=(
        f"with rollout: the time between the student's decisions, s (default "
        f"{d.decide_every})"))
    p.add_argument("--threshold", type=float, default=d.threshold, help=(
        f"with rollout: the least predicted gain the student acts on, m/s (default "
        f"{d.threshold})"))
    p.add_argument("--label-every", type=float, default=d.label_every, help=(
        f"with rollout: the time between labelled steps, s (default {d.label_every})"))
    p.add_argument("--ensemble", type=int, default=d.ensemble, help=(
        "with rollout: networks fitted and averaged into one (default 1)"))
    p.add_argument("--huber", type=float, default=d.huber, help=(
        f"with rollout: the Huber loss's threshold, m/s (default {d.huber})"))
    p.add_argument("--workers", type=int, default=d.workers, help="parallel processes")
    p.add_argument("--evaluate-episodes", type=int, default=0, help=(
        "after training, play the best network against the state machine on this many "
        "held-out tuning seeds per id (written into meta.json)"))
    p.add_argument("--refit", type=Path, nargs="+", metavar="RUN", help=(
        "play no teacher episodes: fit one fresh network on the dataset.npz of RUN (of "
        "several RUNs pooled) with this command's loss and network settings, validate it, "
        "and write --out (the history settings and --residual must be the data's)"))
    p.add_argument("--resume", action="store_true", help=(
        "reuse the iterations whose data --out/dataset.npz holds (a stopped run's)"))
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    settings = DistillSettings(
        iterations=args.iterations, episodes_per_id=args.episodes_per_id, epochs=args.epochs,
        seed=args.seed, ids=tuple(args.ids), frames=args.frames, stride=args.stride,
        memory=not args.no_memory, hidden=args.hidden, layers=args.layers, beta=args.beta,
        beta_decay=args.beta_decay, lr=args.lr, batch_size=args.batch_size,
        val_episodes=args.val_episodes, teacher=args.teacher,
        teacher_name=args.teacher_controller, residual=args.residual, stakes=args.stakes,
        shrink=args.shrink, hold=args.hold, decide_every=args.decide_every,
        threshold=args.threshold, label_every=args.label_every, ensemble=args.ensemble,
        huber=args.huber, workers=args.workers)
    command = " ".join(["python -m agents.mpc.distill",
                        *(sys.argv[1:] if argv is None else argv)])
    if args.refit is not None:
        meta = refit(args.refit, args.out, settings, command=command, progress=not args.quiet)
        log.info("refit in %.1f s, files in %s", meta["wall_s"], args.out)
    else:
        meta = distill(args.out, settings, command=command, progress=not args.quiet,
                       resume=args.resume)
        log.info("done in %.1f s: best iteration %s, files in %s", meta["wall_s"],
                 meta["best_iteration"], args.out)
    if args.evaluate_episodes:
        evaluate(args.out, args.evaluate_episodes, settings.ids, settings.workers,
                 progress=not args.quiet)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
