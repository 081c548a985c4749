"""The model-predictive controllers (agents.mpc): the model they build, the estimator of
the hidden draws against the truth, the settings' checks, and ``mpc`` through
``lsdiff-bench``."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env  # noqa: F401
from agents import make_controller
from agents.bench.cli import main as bench_main
from agents.bench.rollout import run_episodes
from agents.mpc import KNOWLEDGE, MPCController, MPCSettings, privileged_mpc
from agents.mpc.estimator import HiddenDrawEstimator, hypothesis_grid
from agents.mpc.knowledge import (
    KNOWERS,
    STATIC_DRAWS,
    draw_range,
    id_config,
    knowledge_table,
    model_scenario,
    truth,
)
from lsdiff_env.envs.batch import CornerBatch

TRAIN_SEEDS = [4000 + k for k in range(8)]  # from the tuning range, never reported


def _vector(env_id, seeds):
    venv = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point")
    venv.reset(seed=list(seeds))
    return venv


@pytest.mark.parametrize("env_id", ["LSDiffCornerExit-v0", "LSDiffPowerOversteer-v0",
                                    "LSDiffChicane-v0"])
def test_the_true_hypothesis_rebuilds_the_real_episode(env_id):
    """Without future events (no patch, no lift-off, no mix), the model built from the true
    static draws is the real scenario: the same scenario row and road table, so a model
    lane forked from the real car plays the real episode."""
    venv = _vector(env_id, [7, 8])
    real = venv.unwrapped.batch
    model = CornerBatch(2, id_config(env_id))
    for i in range(2):
        model.fork(i, i, source=real)
        model.load_scenario(i, model_scenario(real.scenarios[i], truth(real.scenarios[i]),
                                              env_id))
        n = int(real.NPTS[i])
        assert np.array_equal(model.Q[i], real.Q[i])
        assert np.array_equal(model.TR[i, :n], real.TR[i, :n])
        assert np.array_equal(model.vehicle.P[i], real.vehicle.P[i])


def test_the_model_replaces_the_hidden_draws_and_keeps_the_road():
    """A hypothesis sets friction, aggressiveness and the car; the road and the entry
    speed stay the real ones; a patch and the lift-off's timing are nominal."""
    venv = _vector("LSDiffLowGripPatch-v0", [3])
    sc = venv.unwrapped.batch.scenarios[0]
    hyp = truth(sc)
    hyp = type(hyp)(mu=0.6, aggressiveness=0.95, car="sports")
    m = model_scenario(sc, hyp, "LSDiffLowGripPatch-v0")
    assert m.geometry == sc.geometry and m.entry_speed == sc.entry_speed
    assert (m.mu, m.aggressiveness) == (0.6, 0.95) and m.patch[0] == 1.0 < 1.0 + sc.patch[0]
    assert sc.patch[0] < 1.0  # the real one has its patch
    lift = model_scenario(_vector("LSDiffLiftOff-v0", [3]).unwrapped.batch.scenarios[0],
                          hyp, "LSDiffLiftOff-v0").driver
    assert (lift.liftoff_delay, lift.liftoff_time) == (pytest.approx(1.2), pytest.approx(0.6))


@pytest.mark.parametrize("env_id", ["LSDiffCorner-v0", "LSDiffWetCorner-v0"])
def test_the_estimator_finds_friction_aggressiveness_and_the_car(env_id):
    """Against the truth on 8 episodes (open differential): the car exactly, friction and
    aggressiveness within two grid spacings once the car reaches the apex."""
    venv = _vector(env_id, TRAIN_SEEDS)
    real = venv.unwrapped.batch
    n = len(TRAIN_SEEDS)
    est = HiddenDrawEstimator(env_id, n, id_config(env_id))
    lanes = np.arange(n)
    for j in range(n):
        est.start(j, real, j)
    action = np.full(n, -1.0)
    while True:
        est.observe(real, lanes)
        if not est.running.any():
            break
        est.predict(real, lanes, action)
        venv.step(action.reshape(-1, 1).astype(np.float32))
        assert (real.outcome == 0).all(), "an episode ended before its apex"
    for j in range(n):
        tru, got = truth(real.scenarios[j]), est.estimate(j)
        assert got.car == tru.car
        mu_step = np.ptp(draw_range(env_id, tru.car, "mu")) / 16
        aggr_step = np.ptp(draw_range(env_id, tru.car, "aggressiveness")) / 6
        assert abs(got.mu - tru.mu) <= 2 * mu_step, (j, tru, got)
        assert abs(got.aggressiveness - tru.aggressiveness) <= 2 * aggr_step, (j, tru, got)


def test_the_grid_spans_each_cars_ranges():
    grid = hypothesis_grid("LSDiffCorner-v0", 3, 2)
    assert {h.car for h in grid} == {"sports", "gt"}
    assert min(h.mu for h in grid if h.car == "gt") == 0.55  # the gt slice's damp road
    assert max(h.mu for h in grid if h.car == "sports") == 1.0
    assert len(hypothesis_grid("LSDiffPowerLiftOff-v0", 3, 2)) == 6


@pytest.mark.parametrize("kwargs, words", [
    ({"candidates": 3}, ["candidates = 3", ">= 7"]),
    ({"iterations": 0}, ["iterations = 0"]),
    ({"horizon": -1.0}, ["horizon = -1.0 s", "0 < horizon <= 30 s"]),
    ({"replan_interval": 0.03}, ["replan_interval = 0.03", "multiple"]),
    ({"segment": 3.0}, ["segment = 3.0", "at most the horizon 2.0 s"]),
    ({"plan_from": 4}, ["plan_from = 4", "braking"]),
    ({"hold": 2.0}, ["hold = 2.0", "0 <= hold <= 1"]),
    ({"noise": "a"}, ["noise = 'a'", "expected a number"]),
    ({"known": ["wind"]}, ["wind", "mu, aggressiveness, car"]),
    ({"mu_points": 0}, ["mu_points = 0"]),
])
def test_bad_settings_are_refused_by_name(kwargs, words):
    with pytest.raises(ValueError) as err:
        MPCController("LSDiffCorner-v0", **kwargs)
    for word in words:
        assert word in str(err.value)


def test_predict_needs_the_env_and_attach_checks_it():
    ctrl = make_controller("mpc", env_id="LSDiffHairpin-v0")
    obs = np.zeros((1, len(lsdiff_env.envs.OBS_NAMES)))
    with pytest.raises(RuntimeError, match=r"call attach\(env.unwrapped.batch, lanes\)"):
        ctrl.predict(obs)
    venv = _vector("LSDiffHairpin-v0", [1, 2])
    with pytest.raises(ValueError, match=r"lanes \[0, 2\] are not lanes of a batch of 2"):
        ctrl.attach(venv.unwrapped.batch, [0, 2])
    fast = gym.make_vec("LSDiffHairpin-v0", num_envs=1, vectorization_mode="vector_entry_point",
                        control_hz=100)
    with pytest.raises(ValueError, match="make the controller with the env's options"):
        ctrl.attach(fast.unwrapped.batch, [0])
    ctrl.attach(venv.unwrapped.batch, [0, 1])
    with pytest.raises(ValueError, match="attached to 2 lanes, predict got 1"):
        ctrl.predict(obs)


def test_settings_are_named_and_checked():
    s = MPCSettings()
    assert s.steps("replan_interval", 0.02) == 10
    with pytest.raises(ValueError, match="not a whole number of control periods"):
        MPCSettings(segment=0.25, horizon=2.0).steps("segment", 0.1)


def test_privileged_mpc_plans_every_episode_and_records_its_compute():
    """A short episode each on two lanes: finite actions in [-1, 1], every episode ends,
    and decisions are timed."""
    ctrl = privileged_mpc("LSDiffHairpin-v0", candidates=8, replan_interval=0.4)
    (infos,) = run_episodes([ctrl], "LSDiffHairpin-v0", [11, 12])
    assert all(fi["outcome"] in ("exit", "spin", "off_track", "stalled") for fi in infos)
    assert ctrl.timing.decision_ms and all(ms > 0.0 for ms in ctrl.timing.decision_ms)
    assert ctrl.name == "mpc_privileged" and ctrl.known == frozenset(STATIC_DRAWS)


def test_mpc_through_lsdiff_bench(tmp_path):
    """``mpc`` (cheap settings) and the state machine on a short suite of two ids."""
    out = tmp_path / "bench"
    code = bench_main(["--controllers", "state_machine,mpc", "--episodes", "1",
                       "--envs", "LSDiffPowerLiftOff-v0,LSDiffCornerExit-v0",
                       "--controller-arg", "mpc:candidates=8",
                       "--controller-arg", "mpc:replan_interval=0.4",
                       "--out", str(out), "--no-plots", "--no-progress"])
    assert code == 0
    res = json.loads((out / "results.json").read_text())
    assert set(res["summary"]) == {"state_machine", "mpc"}
    assert np.isfinite(res["summary"]["mpc"]["score"]["mean"])
    assert len([e for e in res["episodes"] if e["controller"] == "mpc"]) == 2


def test_the_knowledge_table_is_complete_and_in_the_docs():
    for draw, who in KNOWLEDGE.items():
        assert tuple(who) == KNOWERS, draw
    page = (Path(__file__).resolve().parents[1] / "docs" / "controllers.md").read_text()
    assert knowledge_table() in page, "docs/controllers.md: paste knowledge_table()'s output"


def test_an_episode_does_not_depend_on_the_lanes_beside_it():
    """The same seed played alone or beside others gives the same episode, bit for bit (so
    a run cut into tasks of any size gives the same results): each lane's plans restart
    their random stream with its episode, and the estimator and the planner work lane by
    lane."""
    settings = {"candidates": 7, "replan_interval": 0.6}
    seeds = [21, 22]
    together = run_episodes([MPCController("LSDiffCorner-v0", **settings)],
                            "LSDiffCorner-v0", seeds)[0]
    alone = [run_episodes([MPCController("LSDiffCorner-v0", **settings)],
                          "LSDiffCorner-v0", [s])[0][0] for s in seeds[1:]]
    assert together[1:] == alone


def test_a_replan_interval_longer_than_the_horizon_holds_the_last_value():
    ctrl = MPCController("LSDiffHairpin-v0", candidates=7, horizon=0.4, replan_interval=1.0)
    (infos,) = run_episodes([ctrl], "LSDiffHairpin-v0", [1])
    assert infos[0]["outcome"] == "exit"
