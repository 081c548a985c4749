"""The reward terms of the cornering environment: one table, everything else derived.

Each :class:`RewardTerm` gives a term's name (the key in ``info["reward_terms"]`` and in the
``reward_weights`` option), its default weight and what it measures.  From :data:`TERMS`
come :data:`TERM_NAMES`, :data:`DEFAULT_WEIGHTS`, the term indices ``TERM_*`` the compiled
kernel writes, the weight columns of the kernel's E row and the Rewards section of the
environment's docstring (:func:`rewards_doc`).  The formula of each term lives in
:func:`lsdiff_env.envs.kernel._lane_step`, next to its index.

Adding a term: a row here, its ``TERM_*`` constant below, its ``E_W_*`` column constant in
:mod:`.kernel` (the import fails until both exist) and its formula in the kernel.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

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
