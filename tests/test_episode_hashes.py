"""Regression guard: fixed seeds give bit-identical episodes across refactors.

Every registered id runs three seeds with a fixed open-loop action sequence (a chirp
through the whole action range), and the vehicle core runs the step-steer manoeuvre of
section 4.6 through ``simulate``. The SHA-256 of every observation, reward, reward term
and final-info value, and of the telemetry, must equal the hashes stored in
``tests/data/episode_hashes.json``.

A change that is *meant* to alter behaviour (new defaults, a new driver law) regenerates
the file with ``python tests/test_episode_hashes.py --write`` and says why in its commit.

The file also binds the hashes to the benchmark's ``SUITE_VERSION``
(``agents/bench/suite.py``): ``suite_versions`` maps each version to the digest of the
hashes, the suite's ids and its first reported seed. ``--write`` refuses to store changed
episodes under a version that already names other ones, so a change of behaviour cannot
land without a new suite version (and results of the two are never merged).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import lsdiff_env
from agents.bench.suite import EVAL_SEED_BASE, SUITE_IDS, SUITE_VERSION
from lsdiff_env.envs.registration import VARIANTS

DATA = Path(__file__).parent / "data" / "episode_hashes.json"
SEEDS = (0, 1, 2)
#: the final-info keys hashed (new keys may be added to info without changing a hash)
FINAL_KEYS = ("outcome", "exit_speed", "corner_time", "max_abs_beta", "yaw_rate_rms_error")


def _episode_hash(env_id: str, seed: int) -> str:
    env = gym.make(env_id)
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    h.update(obs.tobytes())
    for k in range(2000):
        a = np.array([math.sin(0.37 * k)], dtype=np.float32)
        obs, rew, term, trunc, info = env.step(a)
        h.update(obs.tobytes())
        h.update(np.float64(rew).tobytes())
        h.update(np.array(list(info["reward_terms"].values())).tobytes())
        if term or trunc:
            h.update(repr([(key, info[key]) for key in FINAL_KEYS]).encode())
            break
    env.close()
    return h.hexdigest()


def _telemetry_hash() -> str:
    car = lsdiff_env.get_preset("f1")
    p_max = car.differential.p_max

    def inputs(t: float) -> lsdiff_env.Inputs:
        p = p_max if t < 4.0 else max(p_max * (1.0 - (t - 4.0) / 4.0), 0.0)
        return lsdiff_env.Inputs(steer=0.02 if t > 1.5 else 0.0, throttle=0.3, p=p)

    tel = lsdiff_env.simulate(car, inputs, t_end=6.0, initial_speed=30.0)
    h = hashlib.sha256()
    for name in ("t", "u", "v", "r", "omega", "mode", "Tf", "Fx", "Fy", "Fz", "p"):
        h.update(np.ascontiguousarray(getattr(tel, name)).tobytes())
    return h.hexdigest()


def current_hashes() -> dict[str, str]:
    out = {f"{env_id}/seed{seed}": _episode_hash(env_id, seed)
           for env_id in VARIANTS for seed in SEEDS}
    out["simulate/step_steer_f1"] = _telemetry_hash()
    return out


@pytest.mark.parametrize("env_id", list(VARIANTS))
def test_episodes_bit_identical_to_stored(env_id: str) -> None:
    stored = json.loads(DATA.read_text())
    for seed in SEEDS:
        key = f"{env_id}/seed{seed}"
        assert key in stored, f"no stored hash for {key}: run python {__file__} --write"
        assert _episode_hash(env_id, seed) == stored[key], (
            f"{key} changed; if intended, regenerate with python {__file__} --write")


def test_simulate_bit_identical_to_stored() -> None:
    stored = json.loads(DATA.read_text())
    assert _telemetry_hash() == stored["simulate/step_steer_f1"]


def suite_digest(hashes: dict[str, str]) -> str:
    """SHA-256 of the episode hashes, the suite's ids and its first reported seed."""
    body = {k: v for k, v in hashes.items() if k != "suite_versions"}
    text = json.dumps([sorted(body.items()), list(SUITE_IDS), EVAL_SEED_BASE])
    return hashlib.sha256(text.encode()).hexdigest()


def test_suite_version_names_these_episodes() -> None:
    """The stored hashes (checked against the code above) are SUITE_VERSION's episodes."""
    stored = json.loads(DATA.read_text())
    versions = stored.get("suite_versions", {})
    assert versions.get(SUITE_VERSION) == suite_digest(stored), (
        f"the stored episodes are not those of SUITE_VERSION {SUITE_VERSION!r}: bump "
        f"SUITE_VERSION in agents/bench/suite.py, then python {__file__} --write")


def test_suite_digest_changes_with_any_episode() -> None:
    stored = {k: v for k, v in json.loads(DATA.read_text()).items() if k != "suite_versions"}
    key = next(iter(stored))
    assert suite_digest({**stored, key: "0" * 64}) != suite_digest(stored)


if __name__ == "__main__":
    if "--write" not in sys.argv:
        sys.exit(f"usage: python {sys.argv[0]} --write  (regenerates {DATA})")
    hashes = current_hashes()
    versions = json.loads(DATA.read_text()).get("suite_versions", {}) if DATA.exists() else {}
    digest = suite_digest(hashes)
    if versions.get(SUITE_VERSION, digest) != digest:
        sys.exit(f"the episodes changed but SUITE_VERSION is still {SUITE_VERSION!r}: bump it "
                 f"in agents/bench/suite.py (and say why in CHANGELOG.md), then rerun")
    versions[SUITE_VERSION] = digest
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps({**hashes, "suite_versions": versions}, indent=1,
                               sort_keys=True) + "\n")
    print(f"wrote {DATA}")
