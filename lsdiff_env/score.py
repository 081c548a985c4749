"""The benchmark score of one episode: the single number every benchmark ranks by.

``episode_score(info)`` takes the final ``info`` of an episode (the keys of
:meth:`lsdiff_env.envs.batch.CornerBatch.final_info`) and returns

* the exit speed (m/s) at the exit line when the car got there (``outcome == "exit"``);
* :data:`FAILURE_SCORE` (0 m/s) for every other outcome (spin, off track, stalled,
  timeout): a car that does not finish the corner has no exit speed.

A failure therefore costs the whole exit speed (about 30 m/s on the default corner): one
failure in 30 episodes moves a mean by about 1 m/s. That is deliberate: a control unit
that gains 0.5 % exit speed but puts one car in thirty into the barrier is worse. The
benchmarks also report exit speed over the episodes that every compared controller
finishes, so that a gain is never only crash avoidance.

``fixed_policies.py``, ``headroom.py``, the oracle and ``lsdiff-bench`` all call this
function; nothing else defines the score.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: score (m/s) of an episode that does not end at the exit line
FAILURE_SCORE = 0.0


def episode_score(info: Mapping[str, Any]) -> float:
    """Benchmark score (m/s) of one episode from its final ``info``.

    Parameters
    ----------
    info : the final step's ``info`` (needs ``outcome`` and ``exit_speed``).

    Returns
    -------
    The exit speed at the exit line (m/s) if ``outcome == "exit"``, else
    :data:`FAILURE_SCORE`.
    """
    try:
        outcome, speed = info["outcome"], float(info["exit_speed"])
    except KeyError as err:
        raise ValueError(f"episode_score needs the final info of an episode (keys 'outcome' "
                         f"and 'exit_speed'); missing {err}") from None
    if outcome != "exit":
        return FAILURE_SCORE
    if not math.isfinite(speed):
        raise ValueError(f"episode_score: exit_speed = {speed!r} is not finite")
    return speed


__all__ = ["FAILURE_SCORE", "episode_score"]
