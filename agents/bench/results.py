"""The ``results.json`` object of ``lsdiff-bench`` and its markdown tables (the schema is
in the :mod:`agents.bench.cli` docstring)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.bench.stats import METRICS, UNITS, compare, headroom, select, summarise
from agents.bench.suite import SUITE_VERSION

#: version of the ``results.json`` layout (:data:`SCHEMA_FILE` describes it); bumped
#: whenever a field is renamed, removed or changes meaning
SCHEMA_VERSION = 2
#: the JSON Schema of ``results.json``, shipped with the package
SCHEMA_FILE = Path(__file__).with_name("results.schema.json")


def build_results(episodes: list[dict[str, Any]], controllers: Sequence[str],
                  env_ids: Sequence[str], reference: str,
                  oracle: Mapping[str, Mapping[str, float]] | None,
                  config: dict[str, Any], provenance: Mapping[str, Any],
                  status: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The ``results.json`` object (its schema: :data:`SCHEMA_FILE`; the fields are
    described in the :mod:`agents.bench.cli` docstring).

    The statistics are over the episodes of ``env_ids``; ``episodes`` may hold more (the
    finished episodes of an id a failed run did not complete), all of which are kept.
    ``status`` (``complete``, ``env_ids_completed``, ``error``) defaults to a complete run.
    """
    scored = [e for e in episodes if e["env_id"] in env_ids]
    results: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION, "suite_version": SUITE_VERSION,
        **(status or {"complete": True, "env_ids_completed": list(env_ids), "error": None}),
        "provenance": dict(provenance), "units": dict(UNITS),
        "summary": {c: summarise(select(scored, c)) for c in controllers} if scored else {},
        "by_env": {e: {c: summarise(select(scored, c, e)) for c in controllers}
                   for e in env_ids},
        "paired": {"reference": reference,
                   "suite": {c: compare(scored, c, reference) for c in controllers
                             if c != reference} if scored else {},
                   "by_env": {e: {c: compare(scored, c, reference, e) for c in controllers
                                  if c != reference} for e in env_ids}},
    }
    if oracle is not None and scored:
        results["headroom"] = {"oracle": {e: dict(oracle[e]) for e in env_ids},
                               "controllers": headroom(scored, controllers, env_ids, oracle)}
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


def fmt_stat(stat: Mapping[str, Any] | None) -> str:
    if stat is None or stat["mean"] is None:
        return "-"
    text = _num(stat["mean"])
    if stat["ci95"] is not None:
        text += f" [{_num(stat['ci95'][0])}, {_num(stat['ci95'][1])}]"
    return text


def fmt_share(share: Mapping[str, Any]) -> str:
    """A headroom share with its interval ("unbounded" where the headroom's reaches 0)."""
    text = fmt_stat({"mean": share["share"], "ci95": share["ci95"]})
    room_ci = share.get("headroom_ci95")
    if share["share"] is not None and share["ci95"] is None and room_ci is not None:
        text += " [unbounded]"
    return text


def fmt_diff(stat: Mapping[str, Any]) -> str:
    return fmt_stat({"mean": stat["mean_diff"], "ci95": stat["ci95"]})


def markdown_tables(results: Mapping[str, Any], wide: bool = True) -> str:
    """The summary as markdown: metrics, paired comparison (and headroom), score per id.

    ``wide=False`` gives the short form, within 100 columns: success rate, score and exit
    speed, and the paired score difference (and headroom share) per controller.
    """
    summary, paired = results["summary"], results["paired"]
    if not summary:
        return "No scenario id was completed: no statistics.\n"
    ref = paired["reference"]
    names = list(summary)
    head = results.get("headroom")
    if not wide:
        return _short_table(results, names, ref, head)
    lines = ["Mean [95 % CI] over the suite's episodes (units: " + _units(results) + ").", "",
             "| controller | success_rate | " + " | ".join(METRICS) + " |",
             "|---" * (len(METRICS) + 2) + "|"]
    for c in names:
        s = summary[c]
        lines.append(f"| {c} | {s['success_rate']:.3f} | "
                     + " | ".join(fmt_stat(s[m]) for m in METRICS) + " |")
    lines += ["", f"Paired against `{ref}` (same episodes): mean difference [95 % CI]; "
              "better / worse: share of episodes.", "",
              "| controller | d score | better / worse | d success_rate | d exit_speed |"
              + (" headroom share [95 % CI] |" if head else ""),
              "|---|---|---|---|---|" + ("---|" if head else "")]
    for c in names:
        row = f"| {c} | "
        if c == ref:
            row += "(reference) | | | |"
        else:
            p = paired["suite"][c]
            row += (f"{fmt_diff(p['score'])} | {_better_worse(p)} | "
                    f"{fmt_diff(p['success_rate'])} | {fmt_diff(p['exit_speed'])} |")
        if head:
            h = head["controllers"][c]["suite"]
            row += f" {fmt_share(h)} |"
        lines.append(row)
    env_ids = list(results["by_env"])
    lines += ["", "Mean score (m/s) [95 % CI] per scenario id.", "",
              "| controller | " + " | ".join(env_ids) + " |", "|---" * (len(env_ids) + 1) + "|"]
    for c in names:
        lines.append(f"| {c} | " + " | ".join(fmt_stat(results["by_env"][e][c]["score"])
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
                fmt_share(shares[e]) for e in env_ids)
                + " |")
    lines += ["", "Intervals: Student t over episodes (paired: over per-episode differences)."]
    return "\n".join(lines) + "\n"


def _units(results: Mapping[str, Any]) -> str:
    return ", ".join(f"{m} {u}" for m, u in results["units"].items() if m in METRICS)


def _better_worse(p: Mapping[str, Any]) -> str:
    return (f"{p['score']['better']:.2f} / {p['score']['worse']:.2f}"
            if p["score"]["better"] is not None else "-")


def _short_table(results: Mapping[str, Any], names: Sequence[str], ref: str,
                 head: Mapping[str, Any] | None) -> str:
    """The 100-column table of :func:`markdown_tables` (``wide=False``)."""
    summary, paired = results["summary"], results["paired"]
    lines = [f"Mean [95 % CI] over {len(results['config']['seeds'])} episodes per id, "
             f"{len(results['by_env'])} ids; d score: paired against `{ref}`.", "",
             "| controller | success | score (m/s) | d score (m/s) | better/worse |"
             + (" headroom share |" if head else ""),
             "|---|---|---|---|---|" + ("---|" if head else "")]
    for c in names:
        p = paired["suite"].get(c)
        row = (f"| {c} | {summary[c]['success_rate']:.3f} | {fmt_stat(summary[c]['score'])} | "
               + ("(reference) | |" if p is None else
                  f"{fmt_diff(p['score'])} | {_better_worse(p)} |"))
        if head:
            row += f" {fmt_share(head['controllers'][c]['suite'])} |"
        lines.append(row)
    return "\n".join(lines) + "\n"
