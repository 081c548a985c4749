"""Statistics of ``lsdiff-bench``: means with t-intervals, paired differences, headroom.

Every function works on episode records (dicts with ``env_id``, ``controller``, ``seed``,
``outcome`` and the metrics of :data:`METRICS`) and is deterministic: intervals are Student
t-intervals ``mean +- t(0.975, n - 1) s / sqrt(n)``, no resampling.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats

log = logging.getLogger(__name__)

#: per-episode metrics, in table order
METRICS: tuple[str, ...] = ("score", "exit_speed", "corner_time", "max_abs_beta",
                            "yaw_rate_rms_error", "mean_p", "clutch_heat", "return")
#: +1 higher is better, -1 lower is better, 0 no direction (paired better/worse shares)
DIRECTION: dict[str, int] = {"score": 1, "exit_speed": 1, "corner_time": -1,
                             "max_abs_beta": -1, "yaw_rate_rms_error": -1, "mean_p": 0,
                             "clutch_heat": -1, "return": 1, "success_rate": 1}
#: the unit of every metric (``1``: dimensionless; ``mean_p`` is p / p_max)
UNITS: dict[str, str] = {"success_rate": "1", "score": "m/s", "exit_speed": "m/s",
                         "corner_time": "s", "max_abs_beta": "rad",
                         "yaw_rate_rms_error": "rad/s", "mean_p": "1", "clutch_heat": "J",
                         "return": "1"}
#: metrics of the paired comparison (``success_rate``: 1 if the episode ends at the exit
#: line, else 0, per episode)
PAIRED_METRICS: tuple[str, ...] = ("success_rate", *METRICS)
CONFIDENCE = 0.95
# ----------------------------------------------------------------------------------------
# statistics
def mean_ci(values: Sequence[float], confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Mean and Student t-interval of the finite ``values``.

    Returns ``{"mean": float | None, "ci95": [low, high] | None}``: the mean is None
    without finite values, the interval None with fewer than two.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": None, "ci95": None}
    mean = float(x.mean())
    if x.size < 2:
        return {"mean": mean, "ci95": None}
    half = float(stats.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1)
                 / math.sqrt(x.size))
    return {"mean": mean, "ci95": [mean - half, mean + half]}


def paired_difference(values: Sequence[float], reference: Sequence[float], direction: int,
                      confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Paired comparison of ``values`` against ``reference`` (same episodes, same order).

    Over the pairs where both are finite, ``d = values - reference``: ``mean_diff`` and
    its t-interval ``ci95`` (:func:`mean_ci`), ``better`` and ``worse`` (shares of pairs
    with ``direction * d`` above and below 0; None when ``direction`` is 0) and ``n``.
    """
    x, r = np.asarray(values, dtype=float), np.asarray(reference, dtype=float)
    if x.shape != r.shape:
        raise ValueError(f"paired_difference: {x.shape[0]} values against {r.shape[0]} "
                         f"reference values; the pairs must be the same episodes")
    both = np.isfinite(x) & np.isfinite(r)
    d = x[both] - r[both]
    ci = mean_ci(d, confidence)
    out: dict[str, Any] = {"mean_diff": ci["mean"], "ci95": ci["ci95"], "better": None,
                           "worse": None, "n": int(d.size)}
    if direction and d.size:
        out["better"] = float(np.mean(direction * d > 0))
        out["worse"] = float(np.mean(direction * d < 0))
    return out


def metric_values(records: Sequence[Mapping[str, Any]], metric: str) -> np.ndarray:
    """``metric`` of each record as floats (None -> NaN; ``success_rate``: 1.0 at the
    exit, else 0.0)."""
    if metric == "success_rate":
        return np.array([float(r["outcome"] == "exit") for r in records])
    return np.array([np.nan if r[metric] is None else r[metric] for r in records], dtype=float)


def summarise(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``{"success_rate": float, METRIC: mean_ci(...)}`` over ``records``."""
    out: dict[str, Any] = {"success_rate": float(metric_values(records, "success_rate").mean())}
    for metric in METRICS:
        out[metric] = mean_ci(metric_values(records, metric))
    return out


def select(episodes: Sequence[Mapping[str, Any]], controller: str,
           env_id: str | None = None) -> list[Mapping[str, Any]]:
    """The records of ``controller`` (on ``env_id`` only, if given), in their order."""
    return [e for e in episodes
            if e["controller"] == controller and (env_id is None or e["env_id"] == env_id)]


def compare(episodes: Sequence[Mapping[str, Any]], controller: str,
            reference: str, env_id: str | None = None) -> dict[str, Any]:
    """:func:`paired_difference` of every metric of ``controller`` against ``reference``."""
    mine, ref = select(episodes, controller, env_id), select(episodes, reference, env_id)
    keys = [(e["env_id"], e["seed"]) for e in mine]
    if keys != [(e["env_id"], e["seed"]) for e in ref]:
        raise ValueError(f"{controller!r} and {reference!r} did not play the same episodes")
    return {m: paired_difference(metric_values(mine, m), metric_values(ref, m), DIRECTION[m])
            for m in PAIRED_METRICS}


def headroom_share(gain: Mapping[str, Any], room: float, room_half: float | None = None,
                   pairs: tuple[np.ndarray, np.ndarray] | None = None,
                   confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Share ``gain / room`` of the headroom ``room`` = oracle - best rule (m/s) that a
    controller's ``gain`` over the rule (``{"mean", "ci95"}``, m/s) captures.

    The interval is Fieller's for a ratio of two uncertain means, in the best form the
    data allow:

    * ``pairs``, the per-episode gains and headrooms ``(g_i, room_i)`` (the oracle's
      per-seed scores known): every theta with ``(mean g - theta mean room)^2 <=
      t^2 var(g_i - theta room_i) / n``, their covariance included (``interval_kind``
      ``"fieller paired"``);
    * ``room_half``, the half-width of the headroom's own 95 % interval (m/s): every
      theta with ``(gain - theta room)^2 <= h_gain^2 + theta^2 h_room^2``, treating gain
      and headroom as independent (``"fieller independent"``). Both are measured against
      the same rule episodes, so their covariance is most likely positive and leaving it
      out widens the interval;
    * neither: the gain's interval over a headroom taken as fixed (``"fixed
      headroom"``), narrower than it should be.

    The interval is None (unbounded) where the headroom's own interval reaches 0.
    ``share`` and ``ci95`` are None where there is no headroom.
    """
    out: dict[str, Any] = {"share": None, "ci95": None, "headroom": room,
                           "headroom_ci95": None, "interval_kind": "fixed headroom"}
    if pairs is not None:
        g_i, r_i = (np.asarray(a, dtype=float) for a in pairs)
        n = g_i.size
        t = float(stats.t.ppf(0.5 + confidence / 2, n - 1))
        cov = np.cov(g_i, r_i, ddof=1)
        q = t * t / n
        room_half = t * math.sqrt(cov[1, 1] / n)
        out["interval_kind"] = "fieller paired"
    elif room_half is not None:
        out["interval_kind"] = "fieller independent"
    if room_half is not None:
        out["headroom_ci95"] = [room - room_half, room + room_half]
    if not room > 0.0 or gain["mean"] is None:
        return out
    g, ci = gain["mean"], gain["ci95"]
    out["share"] = g / room
    if ci is None:
        return out
    if room_half is None:
        out["ci95"] = [ci[0] / room, ci[1] / room]
        return out
    if pairs is not None:  # a theta^2 + b theta + c <= 0
        a = room * room - q * cov[1, 1]
        b = -2.0 * (g * room - q * cov[0, 1])
        c = g * g - q * cov[0, 0]
    else:
        h_gain = 0.5 * (ci[1] - ci[0])
        a = room * room - room_half * room_half
        b = -2.0 * g * room
        c = g * g - h_gain * h_gain
    if a > 0.0:  # the headroom's interval excludes 0: a bounded interval
        root = math.sqrt(max(b * b - 4.0 * a * c, 0.0))
        out["ci95"] = [(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)]
    return out


def _scores(episodes: Sequence[Mapping[str, Any]], controller: str,
            env_ids: Sequence[str]) -> np.ndarray:
    return np.concatenate([metric_values(select(episodes, controller, e), "score")
                           for e in env_ids])


def headroom(episodes: Sequence[Mapping[str, Any]], controllers: Sequence[str],
             env_ids: Sequence[str], oracle: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """``{controller: {"suite": share, "by_env": {env_id: share}}}`` (:func:`headroom_share`).

    The gain over the rule is the paired difference (:func:`paired_difference`) against
    the best rule's own episodes when every id's ``best_rule`` is a controller of this
    run (``"interval": "paired"``), and the headroom is the oracle's score over those same
    episodes; else the gain is the controller's mean score minus the file's
    ``best_rule_score`` with the controller's t-interval, and the headroom the oracle's
    over that score (``"unpaired"``). Over the suite, gains and headroom are means over
    the ids' episodes (every id has the same count), so the suite's share is a ratio of
    pooled means, not a mean of the ids' shares. Where the oracle entries carry the
    oracle's per-seed scores (``oracle_scores``, in the episodes' seed order) and the gain
    is paired, the share's interval is paired per episode; else, where they carry
    ``headroom_half`` (the half-width of the headroom's 95 % interval, m/s), it includes
    the headroom's uncertainty as independent of the gain's (:func:`headroom_share`).
    """
    rule_run = {e: oracle[e]["best_rule"] in controllers for e in env_ids}
    for e in env_ids:
        rule = oracle[e]["best_rule"]
        if rule_run[e]:
            mean = float(np.mean(_scores(episodes, rule, [e])))
            if not math.isclose(mean, oracle[e]["best_rule_score"], rel_tol=1e-9, abs_tol=1e-9):
                log.warning("%s: %s scores %.6f here but %.6f in the oracle file: is it the "
                            "same rule on the same seeds?", e, rule, mean,
                            oracle[e]["best_rule_score"])
        if not oracle[e]["oracle_score"] > oracle[e]["best_rule_score"]:
            log.warning("%s: the oracle (%.3f) does not beat the best rule (%.3f): no "
                        "headroom share", e, oracle[e]["oracle_score"],
                        oracle[e]["best_rule_score"])

    def share(name: str, ids: Sequence[str]) -> dict[str, Any]:
        mine = _scores(episodes, name, ids)
        paired = all(rule_run[e] for e in ids)
        if paired:
            rule = np.concatenate([_scores(episodes, oracle[e]["best_rule"], [e]) for e in ids])
            d = paired_difference(mine, rule, DIRECTION["score"])
            gain = {"mean": d["mean_diff"], "ci95": d["ci95"]}
            rule_mean = float(np.mean(rule))  # the room over the gain's own rule episodes
        else:
            rule_mean = float(np.mean([oracle[e]["best_rule_score"] for e in ids]))
            ci = mean_ci(mine)
            gain = {"mean": None if ci["mean"] is None else ci["mean"] - rule_mean,
                    "ci95": None if ci["ci95"] is None else [v - rule_mean for v in ci["ci95"]]}
        room = float(np.mean([oracle[e]["oracle_score"] for e in ids])) - rule_mean
        halves = [oracle[e].get("headroom_half") for e in ids]
        # the ids' headroom estimates are independent: the mean's half-width adds in squares
        room_half = (None if any(h is None for h in halves)
                     else math.sqrt(sum(h * h for h in halves)) / len(ids))
        pairs = None
        if paired and all(oracle[e].get("oracle_scores") is not None for e in ids):
            for e in ids:  # the oracle's seeds in the episodes' order
                order = [r["seed"] for r in select(episodes, name, e)]
                if order != list(oracle[e].get("seeds", order)):
                    raise ValueError(f"{e}: the episodes' seeds are not the oracle file's "
                                     f"seeds in order; cannot pair them")
            best = np.concatenate([oracle[e]["oracle_scores"] for e in ids])
            pairs = (mine - rule, best - rule)
        return {**headroom_share(gain, room, room_half, pairs),
                "interval": "paired" if paired else "unpaired"}

    return {name: {"suite": share(name, env_ids), "by_env": {e: share(name, [e]) for e in env_ids}}
            for name in controllers}
