"""The ``results.json`` object of ``lsdiff-bench`` and its markdown tables (the schema is
in the :mod:`agents.bench.cli` docstring)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.bench.stats import METRICS, compare, headroom, select, summarise


def build_results(episodes: list[dict[str, Any]], controllers: Sequence[str],
                  env_ids: Sequence[str], reference: str,
                  oracle: Mapping[str, Mapping[str, float]] | None,
                  config: dict[str, Any]) -> dict[str, Any]:
    """The ``results.json`` object (see the module docstring)."""
    results: dict[str, Any] = {
        "summary": {c: summarise(select(episodes, c)) for c in controllers},
        "by_env": {e: {c: summarise(select(episodes, c, e)) for c in controllers}
                   for e in env_ids},
        "paired": {"reference": reference,
                   "suite": {c: compare(episodes, c, reference) for c in controllers
                             if c != reference},
                   "by_env": {e: {c: compare(episodes, c, reference, e) for c in controllers
                                  if c != reference} for e in env_ids}},
    }
    if oracle is not None:
        results["headroom"] = {"oracle": {e: dict(oracle[e]) for e in env_ids},
                               "controllers": headroom(episodes, controllers, env_ids, oracle)}
    results["episodes"] = episodes
    results["config"] = config
    return _json_ready(results)


def _json_ready(value: Any) -> Any:
    """NaN and inf -> None, NumPy scalars -> Python, recursively."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _num(x: float) -> str:
    return f"{x:.0f}" if abs(x) >= 1000.0 else f"{x:.3g}"


def _fmt(stat: Mapping[str, Any] | None) -> str:
    if stat is None or stat["mean"] is None:
        return "-"
    text = _num(stat["mean"])
    if stat["ci95"] is not None:
        text += f" [{_num(stat['ci95'][0])}, {_num(stat['ci95'][1])}]"
    return text


def _fmt_share(share: Mapping[str, Any]) -> str:
    """A headroom share with its interval ("unbounded" where the headroom's reaches 0)."""
    text = _fmt({"mean": share["share"], "ci95": share["ci95"]})
    room_ci = share.get("headroom_ci95")
    if share["share"] is not None and share["ci95"] is None and room_ci is not None:
        text += " [unbounded]"
    return text


def _fmt_diff(stat: Mapping[str, Any]) -> str:
    return _fmt({"mean": stat["mean_diff"], "ci95": stat["ci95"]})


def markdown_tables(results: Mapping[str, Any]) -> str:
    """The summary as markdown: metrics, paired comparison (and headroom), score per id."""
    summary, paired = results["summary"], results["paired"]
    ref = paired["reference"]
    names = list(summary)
    lines = ["Mean [95 % CI] over the suite's episodes (SI units: m/s, s, rad, rad/s, J).", "",
             "| controller | success | " + " | ".join(METRICS) + " |",
             "|---" * (len(METRICS) + 2) + "|"]
    for c in names:
        s = summary[c]
        lines.append(f"| {c} | {s['success_rate']:.3f} | "
                     + " | ".join(_fmt(s[m]) for m in METRICS) + " |")
    head = results.get("headroom")
    lines += ["", f"Paired against `{ref}` (same episodes): mean difference [95 % CI]; "
              "better / worse: share of episodes.", "",
              "| controller | d score | better / worse | d success | d exit_speed |"
              + (" headroom share [95 % CI] |" if head else ""),
              "|---|---|---|---|---|" + ("---|" if head else "")]
    for c in names:
        row = f"| {c} | "
        if c == ref:
            row += "(reference) | | | |"
        else:
            p = paired["suite"][c]
            bw = (f"{p['score']['better']:.2f} / {p['score']['worse']:.2f}"
                  if p["score"]["better"] is not None else "-")
            row += (f"{_fmt_diff(p['score'])} | {bw} | {_fmt_diff(p['success'])} | "
                    f"{_fmt_diff(p['exit_speed'])} |")
        if head:
            h = head["controllers"][c]["suite"]
            row += f" {_fmt_share(h)} |"
        lines.append(row)
    env_ids = list(results["by_env"])
    lines += ["", "Mean score (m/s) [95 % CI] per scenario id.", "",
              "| controller | " + " | ".join(env_ids) + " |", "|---" * (len(env_ids) + 1) + "|"]
    for c in names:
        lines.append(f"| {c} | " + " | ".join(_fmt(results["by_env"][e][c]["score"])
                                              for e in env_ids) + " |")
    if head:
        lines += ["", "Share of the oracle's headroom over the best simple rule captured, "
                  "(controller - rule) / (oracle - rule) on the mean score [95 % CI; paired "
                  "per episode where the best rule was run; Fieller's interval with the "
                  "headroom's own uncertainty, unbounded where that reaches 0].", "",
                  "| controller | " + " | ".join(env_ids) + " |",
                  "|---" * (len(env_ids) + 1) + "|",
                  "| (oracle - rule, m/s) | " + " | ".join(
                      _num(head["controllers"][names[0]]["by_env"][e]["headroom"])
                      for e in env_ids) + " |"]
        for c in names:
            shares = head["controllers"][c]["by_env"]
            lines.append(f"| {c} | " + " | ".join(
                _fmt_share(shares[e]) for e in env_ids)
                + " |")
    lines += ["", "Intervals: Student t over episodes (paired: over per-episode differences)."]
    return "\n".join(lines) + "\n"
