"""Fixed-policy tables for LSDiffCorner: does the differential matter, and does any constant win?

Runs every fixed policy (open p = 0, constant preloads, locked p = p_max, and the phase
rule "light in the corner, locking on the throttle", :class:`agents.baselines.PhaseRule`)
on the same seeded episodes of an environment id and prints two markdown tables:

1. per policy: finish rate, outcomes, mean benchmark score (:func:`lsdiff_env.episode_score`:
   exit speed, a failure scoring 0), mean exit speed (finished episodes and all, a failed
   episode counting with the speed it had when it failed), mean return;
2. "no constant may win": for each scenario the best constant p (highest score), how often
   each constant is best, and the phase rule's mean score against every constant's.

Usage::

    python benchmarks/fixed_policies.py --episodes 200 --seed 0 --out results/fixed.json

The episodes of one policy run as the lanes of one native vector env (lane i seeded with
seed + i), so every policy sees exactly the same scenarios.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import lsdiff_env
from agents.baselines import PhaseRule

CONSTANTS = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0)  # p / p_max


def run_policy(env_id: str, policy: Any, episodes: int, seed: int, kwargs: dict[str, Any],
               bar: Any = None) -> dict[str, Any]:
    """Run one episode per lane; return per-episode outcome, exit speed, return, scenario."""
    venv = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point",
                        **kwargs)
    obs, _ = venv.reset(seed=seed)
    unwrapped = venv.unwrapped
    scen = [unwrapped.batch.scenarios[i].summary() for i in range(episodes)]
    done = np.zeros(episodes, dtype=bool)
    ret = np.zeros(episodes)
    outcome = np.full(episodes, "", dtype=object)
    exit_speed = np.zeros(episodes)
    corner_time = np.zeros(episodes)
    max_beta = np.zeros(episodes)
    while not done.all():
        act = (policy.predict(obs)[0] if hasattr(policy, "predict")
               else np.full((episodes, 1), policy))
        obs, rew, term, trunc, info = venv.step(act.astype(np.float32))
        ret += np.where(done, 0.0, rew)
        ended = (term | trunc) & ~done
        for i in np.flatnonzero(ended):
            outcome[i] = info["outcome"][i]
            exit_speed[i] = info["exit_speed"][i]
            corner_time[i] = info["corner_time"][i]
            max_beta[i] = info["max_abs_beta"][i]
        done |= ended
        if bar is not None:
            bar.update(int(ended.sum()))
    venv.close()
    return {"outcome": outcome.tolist(), "exit_speed": exit_speed.tolist(),
            "return": ret.tolist(), "corner_time": corner_time.tolist(),
            "max_abs_beta": max_beta.tolist(), "scenario": scen}


def summarise(res: dict[str, Any]) -> dict[str, float]:
    out = np.array(res["outcome"])
    v = np.array(res["exit_speed"])
    ok = out == "exit"
    summary = {"finish_rate": float(ok.mean()), "score": float(score(res).mean()),
               "exit_speed_finished": float(v[ok].mean()) if ok.any() else float("nan"),
               "exit_speed_all": float(v.mean()), "return": float(np.mean(res["return"]))}
    for name in ("spin", "off_track", "stalled", "timeout"):
        summary[name] = int((out == name).sum())
    return summary


def score(res: dict[str, Any]) -> np.ndarray:
    """Per-episode benchmark score (:func:`lsdiff_env.episode_score`), m/s."""
    return np.array([lsdiff_env.episode_score({"outcome": o, "exit_speed": v})
                     for o, v in zip(res["outcome"], res["exit_speed"], strict=True)])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="LSDiffCorner-v0", help="environment id")
    ap.add_argument("--episodes", type=int, default=200, help="seeded episodes per policy")
    ap.add_argument("--seed", type=int, default=0, help="seed of lane 0 (lane i: seed + i)")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON here")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                    help="scenario option for gym.make (Python literal), repeatable")
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error(f"--episodes {args.episodes}: expected at least 1")
    kwargs: dict[str, Any] = {}
    import ast
    for item in args.option:
        if "=" not in item:
            ap.error(f"--option {item!r}: expected KEY=VALUE")
        key, value = item.split("=", 1)
        try:
            kwargs[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            kwargs[key] = value
    try:  # a bad id or option: a usage error now, not a traceback from the first batch
        gym.make(args.env, **kwargs).close()
    except (gym.error.Error, ValueError, TypeError) as err:
        ap.error(f"--env {args.env!r} with options {kwargs}: {err}")

    policies: dict[str, Any] = {f"p={c:g}": 2.0 * c - 1.0 for c in CONSTANTS}
    policies["phase rule"] = PhaseRule()
    try:
        from tqdm import tqdm
        bar = None if args.no_progress else tqdm(total=args.episodes * len(policies),
                                                 unit="ep", file=sys.stderr)
    except ImportError:  # pragma: no cover
        bar = None
    t0 = time.perf_counter()
    results = {name: run_policy(args.env, pol, args.episodes, args.seed, kwargs, bar)
               for name, pol in policies.items()}
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0

    summaries = {name: summarise(r) for name, r in results.items()}
    print(f"\n### Fixed policies on {args.env}: {args.episodes} episodes, seeds "
          f"{args.seed}..{args.seed + args.episodes - 1}\n")
    print("| policy (p / p_max) | score (m/s) | finished | spin | off track | stalled | "
          "timeout | exit speed, finished (m/s) | exit speed, all (m/s) | mean return |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, s in summaries.items():
        print(f"| {name} | {s['score']:.2f} | {s['finish_rate']:.1%} | {s['spin']} | "
              f"{s['off_track']} | "
              f"{s['stalled']} | {s['timeout']} | {s['exit_speed_finished']:.2f} | "
              f"{s['exit_speed_all']:.2f} | {s['return']:.2f} |")

    const_names = [f"p={c:g}" for c in CONSTANTS]
    scores = np.stack([score(results[n]) for n in const_names])  # (n_const, episodes)
    best = np.argmax(scores, axis=0)
    counts = np.bincount(best, minlength=len(CONSTANTS))
    rule = score(results["phase rule"])
    best_const_mean = max(summaries[n]["score"] for n in const_names)
    print("\n### No constant may win\n")
    print("| constant | best in scenarios | mean score (m/s) | phase rule minus "
          "constant (m/s) | phase rule better in |")
    print("|---|---|---|---|---|")
    for k, n in enumerate(const_names):
        diff = summaries["phase rule"]["score"] - summaries[n]["score"]
        better = float(np.mean(rule > scores[k]))
        print(f"| {n} | {counts[k]} ({counts[k] / args.episodes:.0%}) | "
              f"{summaries[n]['score']:.2f} | {diff:+.2f} | {better:.0%} |")
    # the clairvoyant choice: the best-scoring constant of each scenario
    oracle = float(scores[best, np.arange(args.episodes)].mean())
    print(f"\nphase rule mean score {summaries['phase rule']['score']:.2f} m/s; "
          f"best constant {best_const_mean:.2f} m/s; per-scenario best constant "
          f"{oracle:.2f} m/s.  Distinct best constants: "
          f"{int((counts > 0).sum())} of {len(CONSTANTS)}.  ({wall:.0f} s)")

    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        payload = {"env": args.env, "episodes": args.episodes, "seed": args.seed,
                   "options": {k: repr(v) for k, v in kwargs.items()},
                   "summary": summaries,
                   "best_constant_counts": dict(zip(const_names, counts.tolist(),
                                                    strict=True)),
                   "episodes_by_policy": results}
        args.out.write_text(json.dumps(payload, indent=1))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
