"""Shared check: lanes of a vector env (NEXT_STEP autoreset) against single envs.

Imported as ``from lane_checks import ...``: the tests folder is not a package, so
pytest's default (prepend) import mode puts it on ``sys.path``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from lsdiff_env.envs.batch import FINAL_INFO_KEYS


@dataclass
class LaneRun:
    """Per compared lane: episodes that ended (terminated or truncated), of them the
    truncations, and the autoresets the vector env made (an end on the last step has
    none yet)."""

    ends: dict[int, int] = field(default_factory=dict)
    truncations: dict[int, int] = field(default_factory=dict)
    resets: dict[int, int] = field(default_factory=dict)


def assert_lanes_equal_single_envs(venv: Any, singles: Mapping[int, gym.Env],
                                   acts: np.ndarray, seed: int,
                                   options: dict[str, Any] | None = None) -> LaneRun:
    """Reset ``venv`` with ``seed`` (and ``options``) and each single env ``singles[i]``
    with ``seed + i``, then step them all through ``acts`` (steps, num_envs, 1): lane i
    must equal its single env bit for bit, in observations, rewards, flags, reward terms
    and final info, across NEXT_STEP autoresets (the step after an episode's end resets
    the lane, with reward 0 and no flags, where the single env calls ``reset()``).  A
    ``TimeLimit`` that ``gym.make`` added ends a single env's episode without final info
    (the env cannot know its last step): the lane must then say "timeout"."""
    vobs, _ = venv.reset(seed=seed, options=options)
    sobs = {i: e.reset(seed=seed + i, options=options)[0] for i, e in singles.items()}
    for i in singles:
        assert np.array_equal(vobs[i], sobs[i]), ("reset", i)
    run = LaneRun(*(dict.fromkeys(singles, 0) for _ in range(3)))
    pending = dict.fromkeys(singles, False)
    for k in range(len(acts)):
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(acts[k])
        for i, e in singles.items():
            if pending[i]:  # NEXT_STEP autoreset: this step reset the lane
                sobs[i], _ = e.reset()
                pending[i] = False
                run.resets[i] += 1
                assert vrew[i] == 0.0 and not vterm[i] and not vtrunc[i], (k, i)
            else:
                sobs[i], r, term, trunc, info = e.step(acts[k, i])
                assert (vrew[i], vterm[i], vtrunc[i]) == (r, term, trunc), (k, i)
                for name, value in info["reward_terms"].items():
                    assert vinfo["reward_terms"][name][i] == value, (k, i, name)
                if term or trunc:
                    pending[i] = True
                    run.ends[i] += 1
                    run.truncations[i] += bool(trunc)
                    if term or "outcome" in info:
                        for key in FINAL_INFO_KEYS:
                            assert vinfo[key][i] == info[key], (k, i, key)
                    else:  # a TimeLimit that gym.make added: the env had no last step
                        assert vinfo["outcome"][i] == "timeout", (k, i)
            assert np.array_equal(vobs[i], sobs[i]), (k, i)
    return run
