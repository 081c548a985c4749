"""Soak test: many fuzzed episodes over every preset and registered id, single and vector.

    python benchmarks/soak.py --episodes 1000 [--seed 0] [--lanes 16]

Each episode draws scenario options inside their documented ranges (radius, turn angle,
mu, aggressiveness, entry speed factor, track width, split mu, actuator lag and rate,
sensor noise) and a policy (uniform random, bang-bang, maximum-rate chatter between -1
and 1, a constant, or a random walk, some with finite actions outside [-1, 1], which are
clipped).  Half the episodes run in ``gym.make`` single envs, half in native vector envs
of ``--lanes`` lanes (autoreset).  Prints the counts (episodes, steps, non-finite
observations or rewards, observations outside the declared space, exceptions by type,
outcomes) and the resident memory at the start, once every code path has run ("warm":
kernels loaded) and at the end, then one JSON line; exits 1 if anything was non-finite,
outside the space or raised.
"""

from __future__ import annotations

import argparse
import collections
import itertools
import json
import math
import os
import traceback
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import lsdiff_env
from lsdiff_env.envs.registration import VARIANTS

POLICIES = ("random", "bang_bang", "chatter", "constant", "walk")


def resident_mib() -> float:
    """Resident memory of this process, MiB (Linux ``/proc/self/statm``)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def draw_options(rng: np.random.Generator, env_id: str, preset: str) -> dict[str, Any]:
    """Scenario options inside the documented ranges (some fixed, some ranges)."""
    radius = float(rng.uniform(12.0, 150.0))
    opts: dict[str, Any] = {
        "vehicle": preset,
        "radius": radius,
        "turn_angle": float(rng.uniform(0.3, math.pi)),
        "mu": (lo := float(rng.uniform(0.4, 1.2)), lo + float(rng.uniform(0.0, 0.2))),
        "aggressiveness": float(rng.uniform(0.8, 1.0)),
        "entry_speed_factor": float(rng.uniform(1.0, 1.8)),
        "track_width": float(rng.uniform(6.0, min(16.0, 1.5 * radius))),
        "split_mu": float(rng.choice([1.0, rng.uniform(0.4, 1.0)])),
        "actuator_tau": float(rng.uniform(0.005, 0.2)),
        "actuator_rate": float(10 ** rng.uniform(4.0, 6.0)),
        "sensor_noise": float(rng.choice([0.0, rng.uniform(0.0, 0.1)])),
    }
    if env_id == "LSDiffF1Corner-v0" or preset == "f1":
        opts["aggressiveness"] = float(rng.uniform(0.8, 0.94))
    return opts


class Policy:
    """One of :data:`POLICIES`, acting on ``n`` lanes."""

    def __init__(self, kind: str, rng: np.random.Generator, n: int) -> None:
        self.kind, self.rng, self.n = kind, rng, n
        self.level = rng.uniform(-1.2, 1.2, n)
        self.k = 0

    def __call__(self) -> np.ndarray:
        self.k += 1
        rng, n = self.rng, self.n
        if self.kind == "random":
            a = rng.uniform(-1.1, 1.1, n)
        elif self.kind == "bang_bang":
            if rng.random() < 0.05:
                self.level = np.sign(rng.uniform(-1, 1, n))
            a = np.sign(self.level) + 0.0
        elif self.kind == "chatter":
            a = np.full(n, 1.0 if self.k % 2 else -1.0)
        elif self.kind == "constant":
            a = self.level
        else:
            self.level = np.clip(self.level + rng.normal(0.0, 0.2, n), -1.0, 1.0)
            a = self.level
        return a.astype(np.float32).reshape(n, 1)


class Counts:
    """What the soak saw."""

    def __init__(self) -> None:
        self.episodes = 0
        self.steps = 0
        self.non_finite = 0
        self.outside_space = 0
        self.exceptions: collections.Counter[str] = collections.Counter()
        self.outcomes: collections.Counter[str] = collections.Counter()
        self.first_exception: str | None = None

    def check(self, obs: np.ndarray, reward: Any, space: gym.spaces.Box) -> None:
        obs = np.asarray(obs)
        if not (np.isfinite(obs).all() and np.isfinite(reward).all()):
            self.non_finite += 1
        if obs.dtype != space.dtype or (obs < space.low).any() or (obs > space.high).any():
            self.outside_space += 1

    def failed(self, exc: BaseException) -> None:
        self.exceptions[type(exc).__name__] += 1
        if self.first_exception is None:
            self.first_exception = traceback.format_exc()


def single_episode(env_id: str, opts: dict[str, Any], policy: str, seed: int,
                   counts: Counts) -> None:
    """One ``gym.make`` episode to its end."""
    rng = np.random.default_rng(seed)
    env = gym.make(env_id, **opts)
    try:
        obs, _ = env.reset(seed=seed)
        counts.check(obs, 0.0, env.observation_space)
        act = Policy(policy, rng, 1)
        while True:
            obs, r, term, trunc, info = env.step(act()[0])
            counts.steps += 1
            counts.check(obs, r, env.observation_space)
            if term or trunc:
                counts.outcomes[info.get("outcome", "timeout")] += 1
                counts.episodes += 1
                return
    finally:
        env.close()


def vector_episodes(env_id: str, opts: dict[str, Any], policy: str, seed: int, lanes: int,
                    episodes: int, counts: Counts) -> int:
    """Run a native vector env until ``episodes`` lane episodes ended; return that count."""
    rng = np.random.default_rng(seed)
    venv = gym.make_vec(env_id, num_envs=lanes, vectorization_mode="vector_entry_point",
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **opts)
    done = 0
    try:
        obs, _ = venv.reset(seed=seed)
        space = venv.unwrapped.single_observation_space
        counts.check(obs, 0.0, space)
        act = Policy(policy, rng, lanes)
        while done < episodes:
            obs, r, term, trunc, info = venv.step(act())
            counts.steps += lanes
            counts.check(obs, r, space)
            ended = np.flatnonzero(term | trunc)
            for i in ended:
                counts.check(info["final_obs"][i], 0.0, space)
                counts.outcomes[str(info["final_info"]["outcome"][i])] += 1
            counts.episodes += len(ended)
            done += len(ended)
    finally:
        venv.close()
    return done


def soak(episodes: int, seed: int = 0, lanes: int = 16, progress: bool = True) -> dict[str, Any]:
    """Run about ``episodes`` fuzzed episodes; return the counts."""
    rng = np.random.default_rng(seed)
    combos = itertools.cycle(itertools.product(VARIANTS, lsdiff_env.PRESETS, POLICIES))
    counts = Counts()
    rss_start = resident_mib()
    bar = tqdm(total=episodes, disable=not progress, unit="episode")
    single_share = episodes // 2
    k = 0
    rss_warm = None  # after the first vector batch: every kernel loaded, every path run
    while counts.episodes < episodes:
        env_id, preset, policy = next(combos)
        opts = draw_options(rng, env_id, preset)
        before = counts.episodes
        try:
            if counts.episodes < single_share:
                single_episode(env_id, opts, policy, seed + k, counts)
            else:
                batch = min(4 * lanes, episodes - counts.episodes)
                vector_episodes(env_id, opts, policy, seed + k, lanes, batch, counts)
        except Exception as exc:  # counted and reported, the soak goes on
            counts.failed(exc)
            counts.episodes += 1
        bar.update(counts.episodes - before)
        if rss_warm is None and counts.episodes > single_share:
            rss_warm = resident_mib()
        k += 1
    bar.close()
    return {
        "episodes": counts.episodes, "steps": counts.steps, "non_finite": counts.non_finite,
        "outside_space": counts.outside_space, "exceptions": dict(counts.exceptions),
        "outcomes": dict(counts.outcomes), "rss_start_mib": round(rss_start, 1),
        "rss_warm_mib": round(rss_warm or resident_mib(), 1),
        "rss_end_mib": round(resident_mib(), 1), "first_exception": counts.first_exception,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=1000, help="episodes in all (>= 1)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the fuzzing")
    ap.add_argument("--lanes", type=int, default=16, help="lanes of the vector envs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.episodes < 1 or args.lanes < 1:
        ap.error("--episodes and --lanes must be >= 1")
    res = soak(args.episodes, args.seed, args.lanes, not args.no_progress)
    print("| count | value |\n|---|---|")
    for key in ("episodes", "steps", "non_finite", "outside_space", "exceptions", "outcomes",
                "rss_start_mib", "rss_warm_mib", "rss_end_mib"):
        print(f"| {key} | {res[key]} |")
    if res["first_exception"]:
        print("first exception:\n" + res["first_exception"])
    print(json.dumps({"soak": {k: v for k, v in res.items() if k != "first_exception"}}))
    clean = not (res["non_finite"] or res["outside_space"] or res["exceptions"])
    return 0 if clean else 1


if __name__ == "__main__":
    raise SystemExit(main())
