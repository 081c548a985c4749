"""It must matter: what the differential does to the car in the corner (thesis claims),
what the driver does, and that the reward ranks episodes like exit speed."""

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env  # noqa: F401
from lsdiff_env.envs import LSDiffCornerVectorEnv
from lsdiff_env.scenario.driver import DRIVER, driver_update
from lsdiff_env.vehicle.layout import INPUT, STATE

SEEDS = 24


def _run(p_share, n=SEEDS, seed=100, **kw):
    """Run n seeded episodes at constant p = p_share p_max; record per-phase statistics."""
    venv = LSDiffCornerVectorEnv(num_envs=n, **kw)
    venv.reset(seed=seed)
    b = venv.batch
    S, C, D = b.vehicle.S, b.vehicle.C, b.D
    wheelbase = b.vehicle.params[0].chassis.l
    sign = b.Q[:, 0]  # turn direction
    done = np.zeros(n, bool)
    stats = {k: np.zeros(n) for k in ("mid_r", "mid_k", "exit_spin", "exit_n", "mid_n")}
    exit_speed, outcome, ret = np.zeros(n), np.empty(n, object), np.zeros(n)
    while not done.all():
        _, r, term, trunc, info = venv.step(np.full((n, 1), 2 * p_share - 1, np.float32))
        ret += np.where(done, 0, r)
        live = ~done
        mid = live & (D[:, DRIVER.phase] == 2)
        # handling H = delta - l / R_actual, R_actual = u / r (thesis [2.8]: H = alpha1 - alpha2)
        h = sign * (C[:, INPUT.steer] - wheelbase * S[:, STATE.r] / np.maximum(S[:, STATE.u], 1))
        stats["mid_r"] += np.where(mid, h, 0)
        stats["mid_n"] += mid
        ex = live & (D[:, DRIVER.phase] == 3)
        inner = np.where(sign > 0, S[:, STATE.w21], S[:, STATE.w22])
        outer = np.where(sign > 0, S[:, STATE.w22], S[:, STATE.w21])
        stats["exit_spin"] += np.where(ex, (inner - outer) * 0.33, 0)
        stats["exit_n"] += ex
        for i in np.flatnonzero((term | trunc) & ~done):
            exit_speed[i], outcome[i] = info["exit_speed"][i], info["outcome"][i]
        done |= term | trunc
    return {"mid_h": stats["mid_r"] / np.maximum(stats["mid_n"], 1),
            "exit_spin": stats["exit_spin"] / np.maximum(stats["exit_n"], 1),
            "exit_speed": exit_speed, "outcome": outcome, "return": ret}


@pytest.fixture(scope="module")
def runs():
    return {p: _run(p) for p in (0.0, 0.1, 0.35, 1.0)}


def test_open_differential_lets_the_inner_rear_wheel_spin_on_exit(runs):
    """Thesis 4.6 (Figs. 4.9-4.12): with p = 0 the inner rear wheel, unloaded by the lateral
    transfer, spins up under power (W_inner > W_outer although it rolls on the shorter path);
    locked, the two stay equal."""
    assert np.mean(runs[0.0]["exit_spin"]) > 0.3  # m/s of rim speed
    assert np.mean(runs[0.0]["exit_spin"] > 0) > 0.8
    assert np.all(np.abs(runs[1.0]["exit_spin"]) < 0.05)


def test_locking_in_the_corner_adds_understeer(runs):
    """Thesis 2.2-2.3: a locked axle gives a yaw moment against the turn (the slower inner
    wheel gets more torque), so mid-corner the driver needs more steer for the curvature the
    car follows: H = delta - l r / u is larger locked than open."""
    open_h, locked_h = runs[0.0]["mid_h"], runs[1.0]["mid_h"]
    assert np.mean(locked_h > open_h) > 0.75


def test_fixed_policies_give_measurably_different_exit_speeds(runs):
    v = np.stack([runs[p]["exit_speed"] for p in runs])
    spread = v.max(axis=0) - v.min(axis=0)
    # m/s per scenario (the integration is deterministic; measured 0.85 mean, 0.33 least)
    assert np.mean(spread) > 0.6
    assert np.all(spread > 0.15)
    # and no constant is best in every scenario: at least three constants are best somewhere
    best = np.argmax(np.where(np.stack([runs[p]["outcome"] for p in runs]) == "exit", v, -1), 0)
    assert len(set(best.tolist())) >= 3
    assert np.max(np.bincount(best)) <= 0.75 * SEEDS


def test_return_ranks_finished_episodes_like_exit_speed(runs):
    """Within each scenario, across the fixed-p policies, the return orders the finished
    episodes like the exit speed (Spearman rank correlation >= 0.8 on average)."""
    corr = []
    for i in range(SEEDS):
        ok = [p for p in runs if runs[p]["outcome"][i] == "exit"]
        v = np.array([runs[p]["exit_speed"][i] for p in ok])
        g = np.array([runs[p]["return"][i] for p in ok])
        if len(ok) >= 3 and np.ptp(v) > 0.05:
            rv, rg = np.argsort(np.argsort(v)), np.argsort(np.argsort(g))
            corr.append(np.corrcoef(rv, rg)[0, 1])
    assert len(corr) >= SEEDS // 2
    assert np.mean(corr) >= 0.8


def test_driver_goes_through_the_phases_in_order_and_brakes_before_the_corner():
    env = gym.make("LSDiffCorner-v0").unwrapped
    env.reset(seed=5)
    b = env.batch
    phases, pedal_before, thr_after = [], 0.0, 0.0
    while True:
        *_, term, trunc, info = env.step(np.zeros(1, np.float32))
        ph = int(b.D[0, DRIVER.phase])
        if not phases or phases[-1] != ph:
            phases.append(ph)
        if ph == 0:
            pedal_before = max(pedal_before, b.vehicle.C[0, INPUT.mb11])
        if ph == 3:
            thr_after = max(thr_after, b.vehicle.C[0, INPUT.throttle])
        if term or trunc:
            break
    assert phases == [0, 1, 2, 3]
    assert pedal_before > 0.0 and thr_after > 0.9
    assert info["outcome"] == "exit"


def test_driver_does_not_see_the_clutch_command():
    # the driver's inputs hold no trace of the differential: command, applied force and
    # clutch torque may all change without changing what the driver does (the
    # differential's mode is not among driver_update's arguments)
    env = gym.make("LSDiffCorner-v0").unwrapped
    env.reset(seed=2)
    for _ in range(200):
        env.step(np.zeros(1, np.float32))
    b = env.batch
    outs = []
    for p, tf in ((0.0, 0.0), (1.0e4, 350.0)):
        P, S, C = b.vehicle.P[0].copy(), b.vehicle.S[0].copy(), b.vehicle.C[0].copy()
        D, gear = b.D[0].copy(), b.vehicle.gear.copy()
        C[INPUT.p_cmd], S[STATE.p_act], S[STATE.tf] = p, p, tf
        driver_update(P, S, C, gear, 0, b.TR[0], b.NPTS[0], b.Q[0], D)
        outs.append((C[INPUT.steer], C[INPUT.throttle], C[INPUT.mb11], gear[0], D[DRIVER.s],
                     D[DRIVER.phase]))
    assert outs[0] == outs[1]
