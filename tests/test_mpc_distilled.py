"""``mpc_distilled``: the shipped network acts on the env, its memory restarts with each
episode, NumPy and ONNX agree, the forward pass is inside its budget, and a tiny DAgger run
writes a folder the controller loads."""

import json
import time

import gymnasium as gym
import numpy as np
import pytest

import agents
from agents.bench.rollout import run_episodes
from agents.bench.suite import EVAL_SEED_BASE, SUITE_IDS, TUNE_SEEDS
from agents.mpc.distill import (
    EVALUATION_SEED_BASE,
    TEACHERS,
    DistillSettings,
    distill,
    evaluate,
    fit,
    label_weights,
    main,
    refit,
    training_seeds,
    validation_seeds,
)
from agents.mpc.distilled import DEFAULT_PATH as SHIPPED
from agents.mpc.distilled import (
    DistilledController,
    HistorySpec,
    MLPNetwork,
    ObsHistory,
    StudentInput,
    base_state_machine,
)

ENV = "LSDiffCorner-v0"
TINY_TEACHER = {"candidates": 7, "replan_interval": 0.4}


def rollout_features(ctrl: DistilledController, steps: int = 120, n: int = 2) -> np.ndarray:
    """The network's input rows on ``steps`` steps of ``n`` lanes played by ``ctrl``: its
    memory of the observations, and the state machine's share where it has a base."""
    venv = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point")
    net = ctrl.network
    try:
        obs, _ = venv.reset(seed=list(range(99_000, 99_000 + n)))
        base = base_state_machine(ENV) if net.has_base else None
        inputs, rows, state = StudentInput(n, net.spec, base), [], None
        for _ in range(steps):
            rows.append(inputs.push(obs)[0])
            action, state = ctrl.predict(obs, state)
            obs, *_ = venv.step(action)
    finally:
        venv.close()
    return np.concatenate(rows)


def exported(net: MLPNetwork, x: np.ndarray) -> np.ndarray:
    """What the network's ONNX file computes on ``x``: the action, or an option network's
    gains."""
    return net.outputs(x) if net.rule is not None else net.action(x)


@pytest.fixture(scope="module")
def shipped() -> DistilledController:
    return agents.make_controller("mpc_distilled")


def test_shipped_folder_is_complete_and_small():
    files = {p.name: p.stat().st_size for p in SHIPPED.iterdir()}
    assert {"weights.npz", "model.onnx", "meta.json"} <= set(files)
    assert sum(files.values()) < 1_000_000
    meta = json.loads((SHIPPED / "meta.json").read_text())
    assert meta["teacher"] in TEACHERS and meta["command"].startswith("python -m")
    assert {"teacher_episodes", "labels", "collect_wall_s"} <= set(meta["data_cost"])
    seeds = [s for it in meta["iterations"] for ss in it["training_seeds"].values() for s in ss]
    assert seeds and all(s in TUNE_SEEDS for s in seeds)


def test_shipped_network_plays_an_episode_in_the_action_space(shipped):
    (infos,) = run_episodes(shipped, ENV, [99_999], names=["mpc_distilled"])  # checks actions
    assert np.isfinite(infos[0]["score"])
    x = rollout_features(shipped, steps=60)
    assert x.shape[1] == shipped.network.n_features
    a, _ = shipped.predict(x[:2, :len(agents.base.OBS_NAMES)])
    assert a.shape == (2, 1) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)


def test_history_restarts_at_episode_start(shipped):
    x = rollout_features(shipped, steps=40)
    n_obs = len(agents.base.OBS_NAMES)
    first, later = x[:2, :n_obs], x[-2:, :n_obs]  # two lanes' observations
    _, state = shipped.predict(first)
    for _ in range(10):
        _, state = shipped.predict(first, state, np.zeros(2, dtype=bool))
    acted, state = shipped.predict(later, state, np.array([True, False]))
    fresh, _ = shipped.predict(later[0])
    np.testing.assert_array_equal(acted[0], fresh)
    # the history of a fresh lane is its first observation repeated, min = max = it
    hist = ObsHistory(1, HistorySpec(frames=3, stride=2, memory=True))
    feats = hist.push(later[:1])
    np.testing.assert_array_equal(feats.reshape(5, n_obs), np.repeat(later[:1], 5, axis=0))
    feats = hist.push(first[:1])
    np.testing.assert_array_equal(feats[0, :n_obs], first[0])
    np.testing.assert_array_equal(feats[0, n_obs:3 * n_obs], np.tile(later[0], 2))


def test_numpy_and_onnx_forward_passes_agree(shipped):
    ort = pytest.importorskip("onnxruntime")
    session = ort.InferenceSession(str(SHIPPED / "model.onnx"),
                                   providers=["CPUExecutionProvider"])
    x = rollout_features(shipped, steps=80)
    (out,) = session.run(None, {session.get_inputs()[0].name: x.astype(np.float32)})
    np.testing.assert_allclose(out, exported(shipped.network, x), rtol=1e-4, atol=2e-5)


def test_forward_pass_inside_budget(shipped):
    """A generous bound (1 ms) here; benchmarks/distilled_latency.py gives the number."""
    x = rollout_features(shipped, steps=5)[:1]
    times = []
    for _ in range(500):
        t0 = time.perf_counter()
        shipped.network.outputs(x)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 1e-3


def test_bad_shapes_are_refused(shipped):
    with pytest.raises(ValueError, match="HistorySpec.frames"):
        HistorySpec(frames=0)
    net = shipped.network
    with pytest.raises(ValueError, match="do not make a network"):
        MLPNetwork(spec=HistorySpec(frames=net.spec.frames + 1, stride=net.spec.stride),
                   mean=net.mean, scale=net.scale, weights=net.weights, biases=net.biases)
    with pytest.raises(FileNotFoundError, match="no network"):
        DistilledController(path="/nonexistent/folder")


def test_seeds_are_tuning_seeds_and_disjoint():
    settings = DistillSettings(iterations=3, episodes_per_id=10)
    train = {s for it in training_seeds(settings) for ss in it for s in ss}
    assert len(train) == 3 * 10 * len(SUITE_IDS)
    val = {s for e in SUITE_IDS for s in validation_seeds(e, 20)}
    held_out = {s for e in SUITE_IDS
                for s in validation_seeds(e, 200, EVALUATION_SEED_BASE, per_id=200)}
    assert not train & val and not (train | val) & held_out
    assert all(s in TUNE_SEEDS and s < EVAL_SEED_BASE for s in train | val | held_out)


def test_tiny_dagger_run_writes_a_loadable_folder(tmp_path):
    settings = DistillSettings(iterations=2, episodes_per_id=1, epochs=1, ids=(ENV,),
                               val_episodes=1, hidden=8, teacher=TINY_TEACHER)
    meta = distill(tmp_path, settings, command="test", progress=False)
    assert json.loads((tmp_path / "meta.json").read_text()) == meta
    assert [it["iteration"] for it in meta["iterations"]] == [0, 1]
    assert [it["beta"] for it in meta["iterations"]] == [1.0, 0.5]
    assert meta["data_cost"]["teacher_episodes"] == 2 and meta["data_cost"]["labels"] > 100
    assert meta["iterations"][1]["samples_total"] == meta["data_cost"]["labels"]
    assert {"diff_mean", "student_failures"} <= set(meta["iterations"][1]["validation"])
    ctrl = DistilledController(path=tmp_path)
    assert ctrl.network.weights[0].shape[1] == 8
    (infos,) = run_episodes(ctrl, ENV, [99_998])
    assert np.isfinite(infos[0]["score"])
    again = distill(tmp_path, settings, command="test", progress=False, resume=True)
    assert [it["resumed"] for it in again["iterations"]] == [True, True]
    assert again["data_cost"]["labels"] == meta["data_cost"]["labels"]
    result = evaluate(tmp_path, 2, ids=(ENV,), progress=False)
    assert result["episodes"] == 2 and result["seeds"][ENV][0] == EVALUATION_SEED_BASE
    assert json.loads((tmp_path / "meta.json").read_text())["evaluation"] == result
    with np.load(tmp_path / "dataset.npz") as data:
        assert data["features"].shape == (meta["data_cost"]["labels"], ctrl.network.n_features)
        assert np.all((data["target"] >= 0) & (data["target"] <= 1))
        # the stakes of the teacher's decisions: none before its first (the braking), some
        # where the clutch plan changes the episode's end
        stakes = data["stakes"]
        assert stakes.shape == data["target"].shape and np.all(stakes >= 0)
        assert stakes[0] == 0 and (stakes > 0).any()
    assert 0 < meta["iterations"][0]["label_stakes"]["zero_share"] < 1


def test_cli_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "--episodes-per-id" in capsys.readouterr().out


def _residual_net(seed: int, scale: float) -> MLPNetwork:
    """A residual network (amplitude 0.3) with random weights times ``scale``."""
    rng = np.random.default_rng(seed)
    spec = HistorySpec(frames=2, stride=3)
    width = spec.n_features() + 1
    return MLPNetwork(spec=spec, mean=np.zeros(width), scale=np.ones(width),
                      weights=[scale * rng.normal(size=(width, 8)),
                               scale * rng.normal(size=(8, 1))],
                      biases=[np.zeros(8), np.zeros(1)], residual=0.3)


def test_a_residual_network_with_zero_output_plays_the_state_machine():
    """z = 0 everywhere: the residual student is its base, the state machine calibrated for
    the id, episode for episode."""
    seeds = [99_990, 99_991]
    student = DistilledController(ENV, network=_residual_net(0, 0.0))
    sm = agents.make_controller("state_machine", env_id=ENV)
    played, base = run_episodes([student, sm], ENV, seeds)
    assert [fi["score"] for fi in played] == [fi["score"] for fi in base]
    with pytest.raises(ValueError, match="residual"):
        MLPNetwork(spec=HistorySpec(), mean=np.zeros(1), scale=np.ones(1), weights=[],
                   biases=[], residual=1.5)


def test_a_residual_network_round_trips_and_its_onnx_agrees(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    net = _residual_net(1, 0.5)
    net.save(tmp_path)
    again = MLPNetwork.load(tmp_path)
    assert again.residual == 0.3
    x = np.random.default_rng(2).uniform(-1, 1, size=(64, net.n_features))
    x[:, -1] = np.linspace(0.0, 1.0, 64)  # the base share
    assert np.array_equal(again.action(x), net.action(x))
    share = net.share(x)
    assert np.all(np.abs(share - x[:, -1]) <= 0.3 + 1e-12) and np.all((share >= 0) & (share <= 1))
    net.export_onnx(tmp_path / "model.onnx")
    session = ort.InferenceSession(str(tmp_path / "model.onnx"))
    (onnx_action,) = session.run(None, {session.get_inputs()[0].name: x.astype(np.float32)})
    assert np.allclose(onnx_action, net.action(x), atol=1e-5)


def test_tiny_residual_dagger_run_with_the_mpc_teacher(tmp_path):
    settings = DistillSettings(iterations=1, episodes_per_id=1, epochs=1, ids=(ENV,),
                               val_episodes=1, hidden=8, teacher=TINY_TEACHER,
                               teacher_name="mpc", residual=0.25)
    meta = distill(tmp_path, settings, command="test", progress=False)
    assert meta["teacher"] == "mpc" and meta["n_features"] == settings.spec.n_features() + 1
    ctrl = agents.make_controller("mpc_distilled", env_id=ENV, path=tmp_path)
    assert ctrl.network.residual == 0.25 and ctrl.base is not None
    (infos,) = run_episodes(ctrl, ENV, [99_997])
    assert np.isfinite(infos[0]["score"])
    # another student from the same labels: cost-sensitive, pulled to the state machine
    again = DistillSettings(**{**vars(settings), "stakes": 0.5, "shrink": 0.1, "epochs": 2})
    with np.load(tmp_path / "dataset.npz") as data:  # each label records its id
        assert set(data["env_index"].tolist()) == {SUITE_IDS.index(ENV)}
    refitted = refit(tmp_path, tmp_path / "refit", again, command="test", progress=False)
    assert refitted["refit_of"]["data_cost"] == meta["data_cost"]
    assert refitted["samples"] == meta["data_cost"]["labels"]
    assert refitted["validation"]["episodes"] == 1
    student = agents.make_controller("mpc_distilled", env_id=ENV, path=tmp_path / "refit")
    assert student.network.residual == 0.25
    # several runs' labels pooled (here the same run twice: twice the labels)
    pooled = refit([tmp_path, tmp_path], tmp_path / "pooled", again, command="test",
                   progress=False)
    assert pooled["samples"] == 2 * meta["data_cost"]["labels"]
    assert [r["data_cost"] for r in pooled["refit_of"]["runs"]] == [meta["data_cost"]] * 2
    with pytest.raises(ValueError, match="at least one data run"):
        refit([], tmp_path / "none", again, progress=False)
    with pytest.raises(ValueError, match="features"):
        refit(tmp_path, tmp_path / "bad", DistillSettings(**{**vars(settings), "residual": 0.0}),
              progress=False)
    with pytest.raises(ValueError, match="teacher_name"):
        DistillSettings(teacher_name="oracle")
    with pytest.raises(ValueError, match="needs residual"):
        DistillSettings(shrink=0.1)
    with pytest.raises(ValueError, match="stakes"):
        DistillSettings(stakes=-1.0)


def test_label_weights():
    stakes = np.array([0.0, 0.25, 0.5, 3.0, np.inf])
    assert label_weights(stakes, 0.0).tolist() == [1.0] * 5
    assert label_weights(stakes, 0.5).tolist() == [0.0, 0.5, 1.0, 1.0, 1.0]


def test_a_residual_fit_follows_the_labels_only_where_the_stakes_are():
    """Labels that correct the base share by +-0.2 with the sign of the first feature: fitted
    where every label has stakes, ignored (the correction pulled to 0, the state machine)
    where none has and ``shrink`` is on."""
    settings = DistillSettings(frames=2, stride=3, hidden=16, epochs=40, lr=1e-2,
                               residual=0.3, stakes=0.5, shrink=1.0)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, size=(2000, settings.spec.n_features() + 1)).astype(np.float32)
    x[:, -1] = rng.uniform(0.3, 0.7, size=2000)  # the base share
    label = (x[:, -1] + 0.2 * np.sign(x[:, 0])).astype(np.float32)
    every = np.full(2000, 2.0, np.float32)
    net, _ = fit(x, label, settings, seed=0, stakes=every)
    correction = net.share(x) - x[:, -1]
    assert np.corrcoef(correction, np.sign(x[:, 0]))[0, 1] > 0.9
    net, _ = fit(x, label, settings, seed=0, stakes=np.zeros(2000, np.float32))
    assert np.max(np.abs(net.share(x) - x[:, -1])) < 0.02
