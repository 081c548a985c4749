"""Controllers: the registry, the predict interface, each rule's documented behaviour,
the eq. 4.33 lock torque estimate, one episode each, and the tuning script end to end."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import agents
from agents.base import OBS_INDEX
from agents.bench import tuning
from agents.bench.rollout import run_episodes
from agents.signals import signals
from agents.state_machine import (
    BRAKING,
    OVERRIDE,
    PHASE,
    TRACTION,
    StateMachine,
    StateMachineParams,
    lock_torque_estimate,
    tyre_estimate,
)
from lsdiff_env import get_preset
from lsdiff_env.envs.kernel import (
    BETA_SCALE,
    DW_SCALE,
    KAP_SCALE,
    OBS_NAMES,
    R_SCALE,
    STEER_SCALE,
    V_SCALE,
)
from lsdiff_env.vehicle.layout import STATE

RULES = ["open", "locked", "passive", "phase_rule", "slip_feedback", "yaw_feedback",
         "state_machine"]
SPORTS = get_preset("sports")


def obs(u=20.0, dw=0.0, yaw_rate=0.0, kappa=0.0, throttle=0.0, brake=0.0, ay=0.0, ax=0.0,
        steer=0.0, beta=0.0, n=1):
    """A hand-made observation batch from SI values (entries by name)."""
    o = np.zeros((n, len(OBS_NAMES)))
    col = OBS_INDEX
    for name in ("wheel_speed_11", "wheel_speed_12"):
        o[:, col[name]] = u / V_SCALE
    o[:, col["wheel_speed_21"]] = (u - dw / 2) / V_SCALE
    o[:, col["wheel_speed_22"]] = (u + dw / 2) / V_SCALE
    o[:, col["rear_speed_difference"]] = dw / DW_SCALE
    o[:, col["yaw_rate"]] = yaw_rate / R_SCALE
    o[:, col["curvature_0m"]] = o[:, col["curvature_20m"]] = kappa * KAP_SCALE
    o[:, col["throttle"]], o[:, col["brake"]] = throttle, brake
    o[:, col["accel_y"]], o[:, col["accel_x"]] = ay, ax
    o[:, col["steer"]] = steer / STEER_SCALE
    o[:, col["sideslip_estimate"]] = beta / BETA_SCALE
    return o


def share(ctrl, o, state=None):
    a, state = ctrl.predict(o, state)
    return (np.asarray(a).reshape(-1) + 1.0) / 2.0, state


# --- registry ------------------------------------------------------------------------------
def test_list_controllers_names_every_controller():
    assert agents.list_controllers() == [*RULES, "ppo", "ppo_residual", "mpc", "mpc_privileged",
                                        "mpc_distilled"]


@pytest.mark.parametrize("name, kwargs, words", [
    ("nope", {}, ["'nope'", "phase_rule", "state_machine"]),
    ("passive", {"shar": 0.5}, ["'shar'", "share"]),
    ("state_machine", {"gian": 1.0}, ["'gian'", "lock_margin"]),
    ("passive", {"share": 1.5}, ["share", "1.5"]),
    ("phase_rule", {"throttle_on": 0.2, "env_id": "LSDiffCorner-v0"}, ["not both"]),
    ("yaw_feedback", {"reference": "gps"}, ["'gps'", "bicycle"]),
    ("state_machine", {"throttle_off": 0.9}, ["throttle_off", "throttle_on"]),
    ("state_machine", {"params": StateMachineParams(), "env_id": "LSDiffCorner-v0"},
     ["not both"]),
])
def test_make_controller_rejects_bad_names_and_kwargs(name, kwargs, words):
    with pytest.raises(ValueError) as err:
        agents.make_controller(name, **kwargs)
    for w in words:
        assert w in str(err.value)


def test_import_agents_does_not_import_torch():
    code = "import sys, agents; agents.make_controller('state_machine'); " \
           "print('torch' in sys.modules, 'stable_baselines3' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]


# --- the predict interface -----------------------------------------------------------------
@pytest.fixture(scope="module")
def real_obs():
    venv = gym.make_vec("LSDiffCorner-v0", num_envs=4, vectorization_mode="vector_entry_point")
    o, _ = venv.reset(seed=0)
    for _ in range(200):
        o, *_ = venv.step(np.zeros((4, 1), dtype=np.float32))
    venv.close()
    return o


@pytest.mark.parametrize("name", RULES)
def test_predict_shapes_and_range(name, real_obs):
    ctrl = agents.make_controller(name)
    a, state = ctrl.predict(real_obs[0])
    assert a.shape == (1,) and a.dtype == np.float32
    a, state = ctrl.predict(real_obs, None, episode_start=np.ones(4, bool))
    assert a.shape == (4, 1)
    rand = np.random.default_rng(0).uniform(-10, 10, size=(64, len(OBS_NAMES)))
    a, _ = ctrl.predict(rand)
    assert np.isfinite(a).all() and (np.abs(a) <= 1.0).all()


@pytest.mark.parametrize("name", RULES)
def test_predict_rejects_bad_observations(name):
    ctrl = agents.make_controller(name)
    with pytest.raises(ValueError, match="shape"):
        ctrl.predict(np.zeros(len(OBS_NAMES) - 1))
    bad = obs()
    bad[0, OBS_INDEX["yaw_rate"]] = np.nan
    with pytest.raises(ValueError, match="not finite"):
        ctrl.predict(bad)


def test_state_machine_state_round_trip_and_episode_start_reset():
    sm = StateMachine(params=StateMachineParams())
    o = obs(n=3, brake=0.5)
    _, state = sm.predict(o)
    assert state.shape == (3, 4) and (state[:, PHASE] == BRAKING).all()
    again = state.copy()
    _, state2 = sm.predict(o, state)
    np.testing.assert_array_equal(state, again)  # the caller's state is not mutated
    assert (state2[:, 1] > state[:, 1]).all()  # time in phase advances
    _, state3 = sm.predict(obs(n=3), state2, episode_start=np.array([True, False, False]))
    assert sm.phases(state3) == ["straight", "braking", "braking"]  # lanes 1, 2: off-delay
    assert state3[0, 1] == pytest.approx(sm.params.dt)
    np.testing.assert_array_equal(sm.reset_lanes(state2, np.array([True, False, False]))[0],
                                  sm.initial_state(1)[0])
    with pytest.raises(ValueError, match="episode_start"):
        sm.predict(o, state, episode_start=np.ones(2, bool))
    with pytest.raises(ValueError, match="state"):
        sm.predict(o, np.zeros((3, 2)))


# --- documented behaviour on hand-made observations ------------------------------------------
def test_phase_rule_locks_on_the_throttle_only():
    rule = agents.make_controller("phase_rule", throttle_on=0.3, light=0.1)
    s, _ = share(rule, np.vstack([obs(throttle=0.5), obs(throttle=0.2),
                                  obs(throttle=0.5, brake=0.1)]))
    np.testing.assert_allclose(s, [1.0, 0.1, 0.1], atol=1e-6)


def test_slip_feedback_locks_with_the_speed_difference_and_releases_on_yaw_excess():
    ctrl = agents.make_controller("slip_feedback", gain=0.5, throttle_on=0.3, yaw_margin=0.1)
    kappa, u = 1 / 40, 20.0
    s, _ = share(ctrl, np.vstack([
        obs(u=u, throttle=0.8, dw=-1.0, kappa=kappa, yaw_rate=u * kappa),
        obs(u=u, throttle=0.8, dw=-0.4, kappa=kappa, yaw_rate=u * kappa),
        obs(u=u, throttle=0.8, dw=-1.0, kappa=kappa, yaw_rate=u * kappa + 0.2),  # yaws too fast
        obs(u=u, throttle=0.8, dw=1.0, kappa=-kappa, yaw_rate=-u * kappa - 0.2),  # right turn
        obs(u=u, throttle=0.1, dw=-1.0, kappa=kappa, yaw_rate=u * kappa)]))
    np.testing.assert_allclose(s, [0.5, 0.2, 0.0, 0.0, 0.0], atol=1e-6)


def test_yaw_feedback_locks_on_oversteer_and_releases_on_understeer():
    ctrl = agents.make_controller("yaw_feedback", lock_throttle=0.5)
    kappa, u = 1 / 40, 20.0
    s, _ = share(ctrl, np.vstack([obs(u=u, kappa=kappa, yaw_rate=u * kappa, throttle=0.6),
                                  obs(u=u, kappa=kappa, yaw_rate=u * kappa + 0.05, throttle=0.6),
                                  obs(u=u, kappa=kappa, yaw_rate=u * kappa - 0.05, throttle=0.6),
                                  obs(u=u, kappa=-kappa, yaw_rate=-u * kappa - 0.05,
                                      throttle=0.6)]))
    assert s[0] == pytest.approx(0.3, abs=1e-6)
    assert s[1] > s[0] > s[2]
    assert s[3] == pytest.approx(s[1], abs=1e-6)  # mirror image of the oversteer case


def test_state_machine_enters_braking_on_the_pedal_and_rides_over_a_blip():
    sm = StateMachine(params=StateMachineParams(dwell=0.1, braking_share=0.4))
    s, state = share(sm, obs(brake=0.5))
    assert sm.phases(state) == ["braking"] and s[0] >= 0.4 - 1e-6
    _, state = sm.predict(obs(throttle=0.05), state)  # one-step throttle blip, brake off
    assert sm.phases(state) == ["braking"]
    for _ in range(6):  # brake released for longer than the off-delay
        _, state = sm.predict(obs(), state)
    assert sm.phases(state) == ["straight"]


def test_state_machine_overrides_on_yaw_excess_by_the_physics():
    sm = StateMachine(params=StateMachineParams())
    kappa, u = 1 / 40, 20.0
    r_slide = u * kappa + 0.3  # 0.3 rad/s more yaw rate than the road asks
    batch = np.vstack([
        obs(u=u, kappa=kappa, yaw_rate=r_slide, dw=0.5, throttle=0.0, ay=0.8),
        obs(u=u, kappa=kappa, yaw_rate=r_slide, dw=-2.0, throttle=0.5, ay=0.8),
        obs(u=u, kappa=kappa, yaw_rate=u * kappa, dw=-2.0, throttle=0.5, ay=0.8),
        obs(u=u, kappa=kappa, yaw_rate=r_slide, dw=0.5, throttle=0.5, ay=0.8),
        obs(u=u, kappa=kappa, yaw_rate=r_slide, dw=0.0, throttle=0.0, ay=0.8),
        obs(u=u, kappa=0.0, yaw_rate=0.4, dw=-2.0, throttle=0.5, ay=0.8)])
    s, state = share(sm, batch)
    assert list(state[:, PHASE]) == [OVERRIDE, OVERRIDE, TRACTION, OVERRIDE, OVERRIDE,
                                     OVERRIDE]
    assert s[0] > 0.3  # off the throttle, outer wheel faster: locking opposes the turn
    assert s[1] == 0.0  # inner wheel spinning: locking would push into the slide
    assert s[2] > 0.3  # traction with the inner wheel spinning: lock
    assert s[3] == 0.0  # under power added rear drive costs side force: release
    assert s[4] > 0.3  # locked axle, off the throttle: its moment (sign of Tf) opposes the turn
    assert s[5] == 0.0  # a straight asks for no yaw rate: rotating under power, release


def test_lock_torque_estimate_against_a_hand_computation():
    """Linear tyres, no load transfer: Fx2j = BCD(Fz) (V - vx2j) / V, Tf = (Fx22 - Fx21)
    R2 hd / ld with vx21,22 = u -/+ r t2 / 2 [4.33]."""
    u, r = 20.0, 0.2
    sig = signals(obs(u=u, yaw_rate=r, dw=0.0))
    veh = SPORTS
    ch, ty, df, ae = veh.chassis, veh.tyres.rear, veh.differential, veh.aero
    fz = ch.m * 9.81 * ch.a1 / (2 * ch.l) + 0.5 * (1 - ae.balance) * 0.5 * ae.rho * ae.S \
        * ae.cz * u**2
    k = ty.slip_stiffness(fz)
    fx21, fx22 = k * (r * ch.t2 / 2) / u, -k * (r * ch.t2 / 2) / u
    assert abs(fx21) < ty.friction(fz) * fz  # inside the friction circle
    expected = (fx22 - fx21) * ty.radius * df.hd / df.ld
    assert lock_torque_estimate(sig, veh)[0] == pytest.approx(expected, rel=1e-9)
    # far beyond the grip: clipped to the friction circle, mu Fz each
    big = lock_torque_estimate(signals(obs(u=u, yaw_rate=5.0)), veh, mu_road=0.5)[0]
    assert big == pytest.approx(-2 * 0.5 * ty.friction(fz) * fz * ty.radius * df.hd / df.ld,
                                rel=1e-9)


@pytest.mark.parametrize("preset", ["sports", "f1"])
def test_tyre_estimate_matches_the_tyre_parameters(preset):
    tyre = get_preset(preset).tyres.rear
    loads = np.array([0.0, 1000.0, 4000.0, 8000.0, 1.5 * tyre.max_load])
    stiffness, friction = tyre_estimate(tyre, loads, mu_road=0.8)
    np.testing.assert_allclose(stiffness, [tyre.slip_stiffness(f) for f in loads], rtol=1e-12)
    np.testing.assert_allclose(friction, [0.8 * tyre.friction(f) * f for f in loads],
                               rtol=1e-12)


def test_lock_torque_estimate_tracks_the_simulated_clutch_torque():
    """On a locked run the estimate follows the simulator's Tf [4.35] (sign and trend)."""
    env = gym.make("LSDiffCorner-v0")
    o, _ = env.reset(seed=2)
    est, true = [], []
    done = False
    while not done:
        est.append(lock_torque_estimate(signals(o[None].astype(float)), SPORTS)[0])
        o, _, term, trunc, _ = env.step(np.ones(1, dtype=np.float32))
        true.append(env.unwrapped.batch.vehicle.S[0, STATE.tf])
        done = term or trunc
    est, true = np.array(est), np.array(true)
    big = np.abs(true) > 50.0
    assert big.sum() > 50
    assert np.corrcoef(est[big], true[big])[0, 1] > 0.8
    assert np.mean(np.sign(est[big]) == np.sign(true[big])) > 0.9


# --- episodes -------------------------------------------------------------------------------
def test_one_episode_per_controller_on_the_corner():
    ctrls = [agents.make_controller(n) for n in RULES]
    infos = run_episodes(ctrls, "LSDiffCorner-v0", [0])
    by_name = {}
    for name, (fi,) in zip(RULES, infos, strict=True):
        assert fi["outcome"] in ("exit", "spin", "off_track", "stalled", "timeout"), name
        assert np.isfinite(fi["score"]) and fi["seed"] == 0
        # the score is the exit speed on an exit, else 0 m/s (docs/model.md, section 13.6)
        assert fi["score"] == (fi["exit_speed"] if fi["outcome"] == "exit" else 0.0), name
        assert 0.0 <= fi["mean_p"] <= 1.0 and fi["clutch_heat"] >= 0.0, name
        by_name[name] = fi
    # open: p = 0 throughout, so Tf = 0 and no clutch slip energy (sections 8, 10)
    assert by_name["open"]["mean_p"] == 0.0 and by_name["open"]["clutch_heat"] == 0.0
    # locked: p commanded at p_max; only the actuator's 30 ms lag from p = 0 at the reset
    # keeps the mean below one (section 9)
    assert by_name["locked"]["mean_p"] > 0.9
    # passive's default share is 0: the open differential, the same episode exactly
    assert by_name["passive"] == by_name["open"]
    # the closed-loop rules do use the clutch, but less than a locked one
    for name in ("phase_rule", "slip_feedback", "yaw_feedback", "state_machine"):
        assert 0.0 < by_name[name]["mean_p"] < by_name["locked"]["mean_p"], name


def test_tuning_script_writes_files_the_controllers_load(tmp_path, capsys):
    module = tuning
    assert module.main(["--envs", "LSDiffCorner-v0", "--seeds", "1", "--budget", "2", "--popsize",
                 "2", "--throttle-grid", "0.2,0.4", "--out-dir", str(tmp_path),
                 "--no-progress"]) == 0
    for name in ("phase_rule", "slip_feedback"):
        rule = json.loads((tmp_path / f"{name}.json").read_text())
        assert rule["throttle_on"]["LSDiffCorner-v0"] in (0.2, 0.4)
    # tuning another id adds its threshold and keeps the others' (it used to drop them)
    assert module.main(["--controller", "phase_rule", "--envs", "LSDiffHairpin-v0", "--seeds",
                        "1", "--throttle-grid", "0.3", "--out-dir", str(tmp_path),
                        "--no-progress"]) == 0
    rule = json.loads((tmp_path / "phase_rule.json").read_text())
    assert rule["throttle_on"]["LSDiffHairpin-v0"] == 0.3
    assert rule["throttle_on"]["LSDiffCorner-v0"] in (0.2, 0.4)
    assert rule["tuned_by"]["LSDiffCorner-v0"]["grid"] == [0.2, 0.4]
    assert list(rule["throttle_on"]) == ["LSDiffCorner-v0", "LSDiffHairpin-v0"]
    sm = json.loads((tmp_path / "state_machine.json").read_text())
    assert sm["score"] >= sm["default_score"]
    params = StateMachineParams.tuned(tmp_path / "state_machine.json")
    assert params.to_dict() == pytest.approx(sm["params"])
    assert "state machine: suite score" in capsys.readouterr().out


def test_per_id_tuning_writes_a_calibration_the_state_machine_loads(tmp_path, capsys,
                                                                    monkeypatch):
    module = tuning
    start = StateMachineParams(throttle_on=0.35, throttle_off=0.2)
    (tmp_path / "state_machine.json").write_text(json.dumps({"params": start.to_dict()}))
    assert module.main(["--controller", "state_machine", "--per-id", "--envs",
                        "LSDiffHairpin-v0,LSDiffChicane-v0", "--seeds", "2", "--budget", "4",
                        "--popsize", "2", "--out-dir", str(tmp_path), "--no-progress"]) == 0
    table = json.loads((tmp_path / "state_machine_per_id.json").read_text())["per_id"]
    assert set(table) == {"LSDiffHairpin-v0", "LSDiffChicane-v0"}
    for row in table.values():
        assert row["score"] >= row["default_score"]  # never below the suite-wide start
    per_id, base = tmp_path / "state_machine_per_id.json", tmp_path / "state_machine.json"
    hairpin = StateMachineParams.tuned_for("LSDiffHairpin-v0", per_id, base)
    assert hairpin.to_dict() == pytest.approx(
        {**start.to_dict(), **table["LSDiffHairpin-v0"]["params"]})
    # an id the file does not name: the suite-wide parameters
    assert StateMachineParams.tuned_for("LSDiffCorner-v0", per_id, base) == start
    assert "| LSDiffChicane-v0 |" in capsys.readouterr().out
    # tuning another id adds its entry and keeps the others as they were
    assert module.main(["--controller", "state_machine", "--per-id", "--envs",
                        "LSDiffWetCorner-v0", "--seeds", "2", "--budget", "4", "--popsize",
                        "2", "--out-dir", str(tmp_path), "--no-progress"]) == 0
    merged = json.loads(per_id.read_text())["per_id"]
    assert list(merged) == ["LSDiffHairpin-v0", "LSDiffWetCorner-v0", "LSDiffChicane-v0"]
    assert {k: merged[k] for k in table} == table
    assert "--envs LSDiffWetCorner-v0" in merged["LSDiffWetCorner-v0"]["command"]
