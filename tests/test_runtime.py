"""Runtime behaviour: the episode contract, copies, the episode limit, the actuator bound,
the compile-cache folder and the measured choice of threads."""

from __future__ import annotations

import dataclasses
import os
import pickle
import subprocess
import sys
import types
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env
from lsdiff_env.envs.corner import LSDiffCornerEnv
from lsdiff_env.envs.registration import MAX_EPISODE_SECONDS, episode_steps
from lsdiff_env.envs.vector import LSDiffCornerVectorEnv
from lsdiff_env.vehicle import threads
from lsdiff_env.vehicle.threads import KernelChooser

ROOT = Path(__file__).resolve().parents[1]
ZERO = np.zeros(1, np.float32)


def _run_to_end(env: gym.Env) -> dict:
    for _ in range(5000):
        *_, term, trunc, info = env.step(ZERO)
        if term or trunc:
            return info
    raise AssertionError("the episode did not end")


# --- episode contract ---------------------------------------------------------------------
def test_step_before_reset_raises_reset_needed_on_the_raw_class():
    env = LSDiffCornerEnv()
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(ZERO)


@pytest.mark.parametrize("raw", [True, False], ids=["raw class", "gym.make"])
def test_step_after_the_end_raises_until_reset(raw):
    env = LSDiffCornerEnv() if raw else gym.make("LSDiffCorner-v0")
    env.reset(seed=3)
    info = _run_to_end(env)
    for _ in range(2):
        with pytest.raises(gym.error.ResetNeeded, match=info["outcome"]):
            env.step(ZERO)
    env.reset()
    env.step(ZERO)


def test_step_after_truncation_raises():
    env = LSDiffCornerEnv(control_hz=1.0, physics_dt=0.01)  # 30 steps of one second
    env.reset(seed=0)
    env.unwrapped.batch.set_time_limit(0, 3)  # the same path as the 30 s limit, sooner
    for _ in range(3):
        *_, term, trunc, info = env.step(ZERO)
    assert trunc and not term and info["outcome"] == "timeout"
    with pytest.raises(gym.error.ResetNeeded, match="timeout"):
        env.step(ZERO)


# --- copies -------------------------------------------------------------------------------
def test_pickled_env_comes_back_fresh_and_asks_for_reset():
    env = gym.make("LSDiffCorner-v0", radius=40.0)
    env.reset(seed=0)
    env.step(ZERO)
    back = pickle.loads(pickle.dumps(env))
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        back.step(ZERO)
    obs, _ = back.reset(seed=0)
    assert np.array_equal(obs, env.reset(seed=0)[0])
    assert back.unwrapped.config.radius == 40.0


# --- episode limit --------------------------------------------------------------------------
def test_episode_limit_is_a_time_converted_with_control_hz():
    assert episode_steps(50.0) == 1500 and episode_steps(1000.0) == 30_000
    for hz in (10.0, 200.0):
        venv = LSDiffCornerVectorEnv(num_envs=1, control_hz=hz)
        assert venv.max_episode_steps * venv.dt == pytest.approx(MAX_EPISODE_SECONDS)
        env = gym.make("LSDiffCorner-v0", control_hz=hz)
        env.reset(seed=0)
        limit = env.unwrapped.batch.max_steps[0]
        assert limit * env.unwrapped.dt == pytest.approx(MAX_EPISODE_SECONDS)


def test_stall_speed_must_stay_below_entry_and_apex_speed():
    with pytest.raises(ValueError, match="stall_speed"):
        LSDiffCornerEnv(entry_speed=8.0, stall_speed=9.0)
    env = LSDiffCornerEnv(radius=12.0, mu=0.4, stall_speed=12.0)
    with pytest.raises(ValueError, match="stall_speed = 12.0"):
        env.reset(seed=0)


# --- actuator -----------------------------------------------------------------------------
def test_actuator_lag_is_exact_and_bounded_for_any_dt():
    base = lsdiff_env.get_preset("sports")
    p_max = base.differential.p_max
    for tau, dt in ((0.03, 1e-3), (0.002, 0.01)):  # dt / tau = 1/30 and 5 (explicit: -4x)
        params = dataclasses.replace(base, differential=dataclasses.replace(
            base.differential, actuator_tau=tau, actuator_rate=1e12))
        tel = lsdiff_env.simulate(params, lambda t: lsdiff_env.Inputs(throttle=0.2, p=p_max),
                                  t_end=0.1, dt=dt, control_dt=0.01, actuator=True)
        p = np.asarray(tel.p)
        assert np.all((p >= 0.0) & (p <= p_max))
        k = np.arange(1, len(p) + 1)
        np.testing.assert_allclose(p, p_max * -np.expm1(-k * dt / tau), rtol=1e-9, atol=1e-6)


# --- compile cache folder -----------------------------------------------------------------
def _cache_dir_in_subprocess(tmp_path: Path, **env: str) -> str:
    full = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    full.update(env, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", "from lsdiff_env.vehicle import _jit; "
                          "print(_jit.CACHE_DIR)"], cwd=tmp_path, env=full, check=True,
                         capture_output=True, text=True)
    return out.stdout.strip() + "\n" + out.stderr


def test_empty_xdg_cache_home_never_caches_in_the_working_directory(tmp_path):
    out = _cache_dir_in_subprocess(tmp_path, XDG_CACHE_HOME="")
    assert os.path.isabs(out.splitlines()[0]) and not list(tmp_path.iterdir())


def test_unwritable_cache_folder_falls_back_with_one_warning(tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder should be")
    out = _cache_dir_in_subprocess(tmp_path, XDG_CACHE_HOME=str(blocker))
    where, log = out.split("\n", 1)
    assert where.startswith(os.path.realpath("/tmp")) or "lsdiff_env-" in where
    assert log.count("cannot write the compile cache folder") == 1


# --- threads ------------------------------------------------------------------------------
def _recorder(calls: list[str], name: str):
    """A kernel that only records its calls (for the tests that fix the choice)."""
    def kernel(*args):
        calls.append(name)
    return kernel


class _FakeClock:
    """``time.perf_counter`` for the chooser: time moves only when a fake kernel runs, by
    its fixed cost, so the chooser's measurements and decisions are exact."""

    def __init__(self) -> None:
        self.now = 0.0

    def perf_counter(self) -> float:
        return self.now

    def kernel(self, name: str, cost: dict[str, float], calls: list[str]):
        def run(*args):
            calls.append(name)
            self.now += cost[name]
        return run


@pytest.fixture
def fake_clock(monkeypatch: pytest.MonkeyPatch) -> _FakeClock:
    """The chooser measures on a :class:`_FakeClock` and chooses between serial and 2
    threads, whatever this machine's cores and load (the fake kernels run no numba, so
    the thread count is not set)."""
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    clock = _FakeClock()
    monkeypatch.setattr(threads, "time", types.SimpleNamespace(perf_counter=clock.perf_counter))
    monkeypatch.setattr(threads, "available_threads", lambda: 2)
    monkeypatch.setattr(threads, "set_num_threads", lambda k: None)
    monkeypatch.setattr(threads, "_pool_pid", None)  # the fake parallel "launch" sets it
    return clock


@pytest.mark.parametrize("slow", ["parallel", "serial"])
def test_chooser_settles_on_the_faster_kernel_and_rarely_probes_the_other(slow, fake_clock):
    calls: list[str] = []
    fast = "serial" if slow == "parallel" else "parallel"
    cost = {fast: 0.0005, slow: 0.002}
    chooser = KernelChooser(fake_clock.kernel("serial", cost, calls),
                            fake_clock.kernel("parallel", cost, calls), n_items=64,
                            min_items=32)
    assert chooser.candidates == [1, 2]
    for _ in range(400):
        chooser()
    assert chooser.threads == (1 if fast == "serial" else 2)
    assert 1 <= calls[-200:].count(slow) <= 5  # still probed, but rarely


def test_chooser_leaves_a_kernel_that_slows_down_without_waiting_for_a_probe(fake_clock):
    calls: list[str] = []
    cost = {"serial": 0.001, "parallel": 0.0003}
    chooser = KernelChooser(fake_clock.kernel("serial", cost, calls),
                            fake_clock.kernel("parallel", cost, calls), n_items=64,
                            min_items=32)
    for _ in range(1500):  # idle: parallel wins and the probes back off to PROBE_MAX
        chooser()
    assert chooser.threads == 2 and chooser._gap == threads.PROBE_MAX
    assert chooser._until_probe > 200  # no probe is due in the 200 calls below
    # a load arrives: the parallel kernel waits for its descheduled threads
    cost["parallel"] = 0.02
    calls.clear()
    for _ in range(200):
        chooser()
    assert chooser.threads == 1
    # so the running mean of the parallel calls, passing serial's cost, made the switch
    # after a few calls; the parallel calls after that are the (new, frequent) probes
    first_serial = calls.index("serial")
    assert 1 <= first_serial <= 50 and set(calls[:first_serial]) == {"parallel"}
    assert calls.count("parallel") <= 50


def test_thread_count_override_and_its_errors(monkeypatch):
    calls: list[str] = []
    monkeypatch.setenv(threads.ENV_VAR, "1")
    chooser = KernelChooser(_recorder(calls, "serial"), _recorder(calls, "parallel"), 64, 32)
    for _ in range(50):
        chooser()
    assert set(calls) == {"serial"}
    monkeypatch.setenv(threads.ENV_VAR, "many")
    with pytest.raises(ValueError, match="LSDIFF_NUM_THREADS"):
        KernelChooser(_recorder(calls, "serial"), _recorder(calls, "parallel"), 64, 32)


def test_small_batches_always_run_serial(monkeypatch):
    monkeypatch.delenv(threads.ENV_VAR, raising=False)
    calls: list[str] = []
    chooser = KernelChooser(_recorder(calls, "serial"), _recorder(calls, "parallel"), 4, 32)
    for _ in range(20):
        chooser()
    assert set(calls) == {"serial"}


def _forked_vector_run(queue) -> None:
    queue.put((threads.parallel_allowed(), _vector_rewards(LSDIFF_LANES)))


LSDIFF_LANES = 64


def _vector_rewards(n: int) -> float:
    env = LSDiffCornerVectorEnv(num_envs=n)
    env.reset(seed=3)
    total = 0.0
    for _ in range(40):
        _, rew, *_ = env.step(np.zeros((n, 1), np.float32))
        total += float(rew.sum())
    env.close()
    return total


@pytest.mark.skipif(threads.available_threads() < 2 or sys.platform != "linux",
                    reason="needs two cores and fork")
def test_a_child_forked_after_parallel_kernels_runs_serial_and_agrees(monkeypatch):
    """GNU OpenMP is not fork-safe: numba kills a forked child that launches a parallel
    kernel after its parent did.  The child must run the serial kernels and give the same
    episode."""
    import multiprocessing as mp

    monkeypatch.setenv(threads.ENV_VAR, "2")  # the parent surely launches parallel kernels
    parent = _vector_rewards(LSDIFF_LANES)
    assert not threads.parallel_allowed() or threads._pool_pid == os.getpid()
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_forked_vector_run, args=(queue,))
    child.start()
    allowed, rewards = queue.get(timeout=120)
    child.join(timeout=60)
    assert child.exitcode == 0
    assert allowed is False
    assert rewards == parent
