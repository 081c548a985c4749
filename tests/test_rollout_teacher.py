"""The rollout teacher and its option students (``agents.mpc.advantage``,
``agents.mpc.distilled.OptionRule``): the labels are exact rollouts of the state machine,
choosing by them never scores below it, an option network that predicts no gain is the
state machine, an ensemble is its members' mean, and a tiny run writes a playable folder."""

import json

import gymnasium as gym
import numpy as np
import pytest

from agents.bench.rollout import run_episodes
from agents.mpc.advantage import option_scores
from agents.mpc.distill import DistillSettings, distill, fit_gains, refit
from agents.mpc.distilled import (
    DistilledController,
    HistorySpec,
    MLPNetwork,
    OptionRule,
    base_state_machine,
)
from lsdiff_env.envs.batch import CornerBatch

ENV = "LSDiffPowerOversteer-v0"  # a power exit: the clutch decides the episode's end
SEEDS = [99_100, 99_101, 99_102]
LEVELS = np.array([0.0, 0.5, 1.0])


def play_greedy_on_true_gains(hold: int) -> tuple[np.ndarray, np.ndarray]:
    """Scores of the lanes driven, every ``hold`` steps, by the level of the largest true
    gain (the rollouts' own, where positive; else the state machine), and the state
    machine's score from each episode's first decision."""
    n = len(SEEDS)
    venv = gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point")
    try:
        obs, _ = venv.reset(seed=SEEDS)
        real = venv.unwrapped.batch
        model = CornerBatch(n * (1 + LEVELS.size), real.config)
        sm = base_state_machine(ENV)
        state = sm.initial_state(n)
        playing, scores, first, step = np.ones(n, bool), np.zeros(n), None, 0
        held = np.full(n, np.nan)
        while playing.any():
            before = state.copy()
            action, state = sm.act(obs.astype(np.float64), state)
            if step % hold == 0:
                lanes = np.flatnonzero(playing)
                s = option_scores(real, lanes, model, sm, before[lanes], LEVELS, hold)
                if first is None:
                    first = s[:, 0].copy()
                gains = s[:, 1:] - s[:, :1]
                best = gains.argmax(axis=1)
                held[:] = np.nan
                held[lanes] = np.where(gains.max(axis=1) > 0, LEVELS[best], np.nan)
            share = np.where(np.isnan(held), 0.5 * (action[:, 0] + 1.0), held)
            obs, _, term, trunc, info = venv.step((2 * share - 1).astype(np.float32)[:, None])
            step += 1
            for i in np.flatnonzero((term | trunc) & playing):
                scores[i] = info["exit_speed"][i] if info["outcome"][i] == "exit" else 0.0
            playing &= ~(term | trunc)
    finally:
        venv.close()
    return scores, first


def test_the_state_machine_option_replays_its_episode_and_greedy_never_loses():
    """Column 0 of the first decision is the state machine's own episode, bit for bit (the
    fork is exact, and this id has no sensor noise); choosing the best option at every
    decision (the rollout algorithm on the true model) scores at least as much on every
    seed, and more on some: the labels carry a real gain."""
    greedy, first = play_greedy_on_true_gains(hold=25)
    sm = base_state_machine(ENV)
    (infos,) = run_episodes(sm, ENV, SEEDS, names=["state_machine"])
    sm_scores = np.array([fi["score"] for fi in infos])
    np.testing.assert_array_equal(first, sm_scores)
    assert np.all(greedy >= sm_scores - 1e-9)
    assert greedy.mean() > sm_scores.mean() + 0.05


def option_network(rule: OptionRule, scale: float = 0.0, seed: int = 0) -> MLPNetwork:
    spec = HistorySpec()
    width = spec.n_features() + 1
    rng = np.random.default_rng(seed)
    w = [scale * rng.normal(size=(width, 8)), scale * rng.normal(size=(8, len(rule.levels)))]
    return MLPNetwork(spec=spec, mean=np.zeros(width), scale=np.ones(width), weights=w,
                      biases=[np.zeros(8), np.zeros(len(rule.levels))], rule=rule)


def test_an_option_network_that_predicts_no_gain_plays_the_state_machine():
    net = option_network(OptionRule(threshold=0.0))  # every gain 0: never above 0
    ctrl = DistilledController(ENV, network=net)
    sm = base_state_machine(ENV)
    mine, ref = run_episodes([ctrl, sm], ENV, SEEDS[:2], names=["student", "state_machine"])
    assert [fi["score"] for fi in mine] == [fi["score"] for fi in ref]


def test_an_option_network_holds_its_choice_and_decides_on_its_clock():
    """Biased to predict a gain of 1 m/s for level 1.0 only, it holds 1.0 for ``hold``
    steps from every decision and plays the state machine between (hold < every)."""
    rule = OptionRule(levels=(0.0, 1.0), hold=3, every=5, threshold=0.5)
    net = option_network(rule)
    net.biases[-1][:] = [0.0, 1.0]
    ctrl = DistilledController(ENV, network=net)
    sm = base_state_machine(ENV)
    venv = gym.make_vec(ENV, num_envs=2, vectorization_mode="vector_entry_point")
    try:
        obs, _ = venv.reset(seed=SEEDS[:2])
        state, sm_state = ctrl.initial_state(2), sm.initial_state(2)
        for step in range(12):
            action, state = ctrl.act(obs, state)
            sm_action, sm_state = sm.act(obs, sm_state)
            expect = np.ones((2, 1)) if step % 5 < 3 else sm_action
            np.testing.assert_allclose(action, expect, atol=1e-6)
            obs, *_ = venv.step(action)
        ctrl.reset_lanes(state, np.array([True, False]))
        assert state.clock.tolist() == [0, 12] and np.isnan(state.held[0])
    finally:
        venv.close()


def test_an_ensemble_is_the_mean_of_its_members():
    rule = OptionRule()
    members = [option_network(rule, scale=0.1, seed=k) for k in range(3)]
    for m in members:
        m.biases[0][:] = np.arange(8) * 0.01
    merged = MLPNetwork.ensemble(members)
    x = np.random.default_rng(5).normal(size=(7, members[0].n_features))
    np.testing.assert_allclose(merged.outputs(x),
                               np.mean([m.outputs(x) for m in members], axis=0), atol=1e-12)
    with pytest.raises(ValueError, match="differ"):
        MLPNetwork.ensemble([members[0], option_network(OptionRule(levels=(0.0, 1.0)))])


def test_bad_rules_and_settings_are_refused():
    with pytest.raises(ValueError, match="levels"):
        OptionRule(levels=(0.5, 1.5))
    with pytest.raises(ValueError, match="hold"):
        OptionRule(hold=0)
    with pytest.raises(ValueError, match="threshold"):
        OptionRule(threshold=float("nan"))
    with pytest.raises(ValueError, match="no residual"):
        DistillSettings(teacher_name="rollout", residual=0.5)
    with pytest.raises(ValueError, match="multiple of the control period"):
        DistillSettings(teacher_name="rollout", hold=0.03)
    with pytest.raises(ValueError, match="multiple of the control period"):
        DistillSettings(teacher_name="rollout", label_every=float("nan"))
    with pytest.raises(ValueError, match="rollout teacher only"):
        DistillSettings(teacher_name="mpc", ensemble=3)
    with pytest.raises(ValueError, match="not finite"):
        OptionRule().choose(np.array([[0.0, np.nan, 1.0, 0.0, 0.0]]))
    assert OptionRule(levels=[0, 1]).levels == (0.0, 1.0)
    with pytest.raises(ValueError, match="hidden"):
        MLPNetwork.ensemble([])
    net = option_network(OptionRule())
    with pytest.raises(ValueError, match="DistilledController"):
        net.share(np.zeros((1, net.n_features)))


def test_fit_gains_learns_which_level_gains(tmp_path):
    """Gains that depend on one feature's sign: the fitted ensemble picks the right level
    on either side."""
    settings = DistillSettings(teacher_name="rollout", epochs=20, hidden=16, ensemble=2)
    rng = np.random.default_rng(0)
    x = np.zeros((2000, settings.n_features), np.float32)
    x[:, 3] = rng.normal(size=2000)
    gains = np.zeros((2000, 5), np.float32)
    gains[:, 0] = np.where(x[:, 3] > 0, 1.0, -1.0)
    gains[:, 4] = -gains[:, 0]
    net, train = fit_gains(x, gains, settings, seed=0)
    assert net.weights[0].shape[1] == 32 and train["loss"] < train["loss_first"]
    clear = np.abs(x[:, 3]) > 0.1
    chosen = net.rule.choose(net.outputs(x[clear]))
    np.testing.assert_array_equal(chosen, np.where(x[clear, 3] > 0, 0.0, 1.0))


def test_tiny_rollout_run_writes_a_playable_folder(tmp_path):
    ort = pytest.importorskip("onnxruntime")
    settings = DistillSettings(teacher_name="rollout", iterations=2, episodes_per_id=1,
                               epochs=2, hidden=8, ids=(ENV,), val_episodes=1, ensemble=2,
                               label_every=0.5)
    meta = distill(tmp_path, settings, command="test", progress=False)
    assert json.loads((tmp_path / "meta.json").read_text()) == meta
    assert [it["beta"] for it in meta["iterations"]] == [1.0, 0.0]
    with np.load(tmp_path / "dataset.npz") as data:
        assert data["target"].shape == (meta["data_cost"]["labels"], 5)
        assert data["features"].shape[1] == settings.n_features
        assert np.all(data["stakes"] >= np.ptp(data["target"], axis=1) - 1e-4)
    ctrl = DistilledController(ENV, path=tmp_path)
    assert ctrl.network.rule == settings.rule and ctrl.network.weights[0].shape[1] == 16
    (infos,) = run_episodes(ctrl, ENV, [99_998])
    assert np.isfinite(infos[0]["score"])
    session = ort.InferenceSession(str(tmp_path / "model.onnx"),
                                   providers=["CPUExecutionProvider"])
    x = np.random.default_rng(1).normal(size=(4, ctrl.network.n_features))
    (out,) = session.run(["gain"], {"obs": x.astype(np.float32)})
    np.testing.assert_allclose(out, ctrl.network.outputs(x), rtol=1e-4, atol=1e-4)
    again = refit(tmp_path, tmp_path / "refit", settings, command="test", progress=False)
    assert again["teacher"] == "rollout" and again["samples"] == meta["data_cost"]["labels"]
    with pytest.raises(ValueError, match="--teacher-controller rollout"):
        refit(tmp_path, tmp_path / "bad", DistillSettings(ids=(ENV,), residual=0.5),
              progress=False)
