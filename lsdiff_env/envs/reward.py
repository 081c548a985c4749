"""The reward terms of the cornering environment: one table, one formula each, here.

Each :class:`RewardTerm` gives a term's name (the key in ``info["reward_terms"]`` and in the
``reward_weights`` option), its default weight and what it measures.  From :data:`TERMS`
come :data:`TERM_NAMES`, :data:`DEFAULT_WEIGHTS`, the term indices ``TERM_*`` the compiled
kernel writes, the weight block of the kernel's E row (one column per term, in this order)
and the Rewards section of the environment's docstring (:func:`rewards_doc`).  The formula
of each term is its line in :func:`reward_terms`, computed from the step's
:class:`StepFacts` (filled by :func:`lsdiff_env.envs.kernel._lane_step`).

Adding a term: a row in :data:`TERMS`, its ``TERM_*`` constant below (the import fails
until it exists) and its line in :func:`reward_terms`, all in this file; a fact the
formula needs that :class:`StepFacts` lacks is a field there and its value in the kernel.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..vehicle._jit import jit

CLUTCH_ENERGY_SCALE = 1.0e5  # J of clutch slip energy per unit of the clutch_slip term


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: ``name``, default ``weight`` and ``doc``, what the term adds to the
    reward each control step (in words and units, the weight included)."""

    name: str
    weight: float
    doc: str


TERMS: tuple[RewardTerm, ...] = (
    RewardTerm("progress", 1.0,
               "weight x (distance travelled along the road) / (distance from the start to "
               "the exit line): a finished episode collects the weight once."),
    RewardTerm("speed", 10.0,
               "the benchmark score paid as it is earned: weight x (v_k - v_{k-1}) / "
               "grip-limit speed of the (final) arc, v_k the car's speed (m/s) after step k, "
               "the exit speed at the exit line, and 0 when the episode fails. Over an "
               "episode that ends at the exit line or fails it sums to weight x (score - "
               "entry speed) / grip speed (one cut by the time limit: to its last speed "
               "instead of the score's 0), so the return ranks episodes like "
               ":func:`lsdiff_env.episode_score`, and the credit "
               "for speed comes when the speed is gained, not seconds later at the exit "
               "line."),
    RewardTerm("yaw_rate", 0.1,
               "-weight x (r - u kappa)^2 dt, kappa the road's curvature under the car (yaw "
               "stability against the path's yaw rate; (rad/s)^2 s)."),
    RewardTerm("sideslip", 0.1,
               "-weight x max(|beta| - ``sideslip_threshold``, 0) dt (rad s)."),
    RewardTerm("clutch_slip", 0.1,
               f"-weight x clutch slip energy of the step / {CLUTCH_ENERGY_SCALE / 1e3:g} kJ."),
    RewardTerm("action_rate", 1e-4,
               "-weight x (a_k - a_{k-1})^2 (zero at the first step)."),
    RewardTerm("failure", 5.0,
               "-weight once, when the episode ends by spin, off_track or stalled."),
)

TERM_NAMES: tuple[str, ...] = tuple(t.name for t in TERMS)
(TERM_PROGRESS, TERM_SPEED, TERM_YAW_RATE, TERM_SIDESLIP, TERM_CLUTCH_SLIP,
 TERM_ACTION_RATE, TERM_FAILURE) = range(len(TERM_NAMES))
NTERM = len(TERM_NAMES)

#: default weight of every term, by name
DEFAULT_WEIGHTS: dict[str, float] = {t.name: t.weight for t in TERMS}


def rewards_doc() -> str:
    """The docstring's list of reward terms: one Markdown bullet per term."""
    return "\n".join(textwrap.fill(f"- ``{t.name}`` [{t.weight:g}]: {t.doc}", width=88,
                                   subsequent_indent="  ") for t in TERMS)


class StepFacts(NamedTuple):
    """What one control step's reward terms are computed from (SI units)."""

    #: station along the road after the step, before it, of the exit line (m)
    s: float
    s_prev: float
    s_exit: float
    #: the car's speed after the step and before it (m/s); the speed at the exit line,
    #: interpolated, if the step crossed it, else ``speed``
    speed: float
    speed_prev: float
    exit_speed: float
    #: grip-limit speed of the (final) arc (m/s)
    grip_speed: float
    #: yaw rate minus the path's, r - u kappa (rad/s); sideslip and its threshold (rad)
    yaw_error: float
    beta: float
    sideslip_threshold: float
    #: control period (s); clutch slip energy of the step (J)
    dt: float
    clutch_energy: float
    #: the action and the previous one (above 1 before the first step)
    action: float
    prev_action: float
    #: whether the state is finite, and whether the episode failed (spin, off track,
    #: stalled) at this step
    finite: bool
    failed: bool


@jit
def reward_terms(tm: np.ndarray, w: np.ndarray, f: StepFacts) -> None:
    """Write this step's reward terms into ``tm`` (index ``TERM_*``) from the weights ``w``
    (same order) and the facts ``f``; every term is 0 when the state is not finite."""
    if not f.finite:
        for k in range(NTERM):
            tm[k] = 0.0
        return
    tm[TERM_PROGRESS] = w[TERM_PROGRESS] * (min(f.s, f.s_exit) - f.s_prev) / f.s_exit
    speed_scale = w[TERM_SPEED] / f.grip_speed
    if f.failed:  # a failure earns no speed (score 0)
        tm[TERM_SPEED] = -speed_scale * f.speed_prev
    else:
        tm[TERM_SPEED] = speed_scale * (f.exit_speed - f.speed_prev)
    tm[TERM_YAW_RATE] = -w[TERM_YAW_RATE] * f.yaw_error * f.yaw_error * f.dt
    tm[TERM_SIDESLIP] = -w[TERM_SIDESLIP] * max(abs(f.beta) - f.sideslip_threshold, 0.0) * f.dt
    tm[TERM_CLUTCH_SLIP] = -w[TERM_CLUTCH_SLIP] * f.clutch_energy / CLUTCH_ENERGY_SCALE
    tm[TERM_ACTION_RATE] = (-w[TERM_ACTION_RATE] * (f.action - f.prev_action) ** 2
                            if f.prev_action <= 1.0 else 0.0)
    tm[TERM_FAILURE] = -w[TERM_FAILURE] if f.failed else 0.0
