"""Read the oracle's headroom file (the JSON line :mod:`agents.bench.headroom` writes) for
``lsdiff-bench --oracle``: per id, the oracle's and the best simple rule's scores on the
run's own seeds."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.bench.stats import paired_difference


def read_oracle(path: str | Path, env_ids: Sequence[str],
                seeds: Sequence[int]) -> dict[str, dict[str, float]]:
    """Read the oracle's result: the JSON line of ``benchmarks/headroom.py``.

    The file's last non-empty line (so its whole stdout log works too) is the JSON object
    that ``headroom.py`` prints and writes with ``--json``; per env id this reads::

        {"envs": {env_id: {"seeds": [int, ...],                  # its evaluation seeds
                           "oracle_mean_score": float,          # m/s
                           "best_simple_rule_mean_score": float,  # m/s
                           "best_simple_rule": str, ...}}}      # e.g. "phase rule"

    Every id of ``env_ids`` must be present with ``seeds`` (the headroom must be measured
    on the same episodes): exactly those, or more that hold them with the per-seed scores
    of the oracle and the best rule (``oracle_scores``, ``best_simple_rule_scores``), which
    are then restricted to the run's seeds. Returns ``{env_id: {"oracle_score",
    "best_rule_score", "best_rule", "headroom_half", "oracle_scores", "seeds"}}``
    (``headroom_half``: half the width of the entry's ``headroom.ci95_mps``, m/s, and
    ``oracle_scores`` the oracle's per-seed scores, each None where the file has none;
    ``best_rule`` with underscores, so "phase rule"
    names the ``phase_rule`` controller); anything else raises ``ValueError`` naming the
    problem.
    """
    path = Path(path)
    try:
        lines = [line for line in path.read_text().splitlines() if line.strip()]
    except OSError as err:
        raise ValueError(f"--oracle {path}: cannot read it ({err.strerror})") from None
    if not lines:
        raise ValueError(f"--oracle {path}: the file is empty; expected the JSON line of "
                         f"benchmarks/headroom.py")
    try:
        data = json.loads(lines[-1])
    except json.JSONDecodeError as err:
        raise ValueError(f"--oracle {path}: the last line is not JSON ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("envs"), dict):
        raise ValueError(f"--oracle {path}: expected a JSON object with the key 'envs' "
                         f"(benchmarks/headroom.py's JSON line)")
    out: dict[str, dict[str, Any]] = {}
    for env_id in env_ids:
        entry = data["envs"].get(env_id)
        if not isinstance(entry, dict):
            raise ValueError(f"--oracle {path}: no entry for {env_id!r} in 'envs'; run "
                             f"headroom.py with --env {env_id} (or --env suite)")
        file_seeds = _parse_seeds(entry.get("seeds"), path)
        if file_seeds != [int(s) for s in seeds]:
            entry = _restricted(entry, file_seeds, [int(s) for s in seeds])
            if entry is None:
                raise ValueError(f"--oracle {path}: {env_id}'s seeds "
                                 f"{_seed_range(file_seeds)} are not this run's "
                                 f"{_seed_range(seeds)} (nor do they hold them with per-seed "
                                 f"scores); run headroom.py and lsdiff-bench on the same "
                                 f"seeds (same --seed and --episodes)")
            file_seeds = [int(s) for s in seeds]
        row: dict[str, Any] = {
            "best_rule": str(entry.get("best_simple_rule", "best rule")).replace(" ", "_")}
        for key, field in (("oracle_score", "oracle_mean_score"),
                           ("best_rule_score", "best_simple_rule_mean_score")):
            value = entry.get(field)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not math.isfinite(value):
                raise ValueError(f"--oracle {path}: envs[{env_id!r}][{field!r}] = {value!r}: "
                                 f"expected a finite number (mean score, m/s)")
            row[key] = float(value)
        row["headroom_half"] = _headroom_half(entry.get("headroom"), env_id, path)
        row["oracle_scores"] = _oracle_scores(entry.get("oracle_scores"), len(file_seeds),
                                              env_id, path)
        row["seeds"] = file_seeds
        out[env_id] = row
    return out


def _restricted(entry: dict[str, Any], file_seeds: list[int],
                seeds: list[int]) -> dict[str, Any] | None:
    """``entry`` on ``seeds`` only, its means and headroom interval recomputed from the
    per-seed scores; None where it lacks a seed or the per-seed scores."""
    oracle, rule = entry.get("oracle_scores"), entry.get("best_simple_rule_scores")
    if not (set(seeds) <= set(file_seeds) and _finite_numbers(oracle, len(file_seeds))
            and _finite_numbers(rule, len(file_seeds))):
        return None
    at = [file_seeds.index(s) for s in seeds]
    oracle_s, rule_s = np.asarray(oracle, float)[at], np.asarray(rule, float)[at]
    room = paired_difference(oracle_s, rule_s, +1)
    return {**entry, "seeds": seeds, "oracle_scores": oracle_s.tolist(),
            "best_simple_rule_scores": rule_s.tolist(),
            "oracle_mean_score": float(oracle_s.mean()),
            "best_simple_rule_mean_score": float(rule_s.mean()),
            "headroom": None if room["ci95"] is None else {"ci95_mps": room["ci95"]}}


def _finite_numbers(value: Any, n: int) -> bool:
    """Whether ``value`` is a list of ``n`` finite real numbers (JSON numbers, no bools)."""
    return isinstance(value, list) and len(value) == n and all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
        for v in value)


def _headroom_half(headroom: Any, env_id: str, path: Path) -> float | None:
    """Half-width (m/s) of the headroom's 95 % interval in a headroom.py entry
    (``{"ci95_mps": [lo, hi], ...}``); None where the file has none (the share's interval
    then takes the headroom as fixed)."""
    if headroom is None:
        return None
    ci = headroom.get("ci95_mps") if isinstance(headroom, dict) else None
    if not (_finite_numbers(ci, 2) and ci[0] <= ci[1]):
        raise ValueError(f"--oracle {path}: envs[{env_id!r}]['headroom'] = {headroom!r}: "
                         f"expected {{'ci95_mps': [low, high], ...}} (m/s), as headroom.py "
                         f"writes it")
    return 0.5 * (float(ci[1]) - float(ci[0]))


def _oracle_scores(value: Any, n: int, env_id: str, path: Path) -> list[float] | None:
    """The oracle's per-seed scores of a headroom.py entry (m/s, in its seeds' order);
    None where the file predates them."""
    if value is None:
        return None
    if not _finite_numbers(value, n):
        raise ValueError(f"--oracle {path}: envs[{env_id!r}]['oracle_scores'] must be {n} "
                         f"finite scores (m/s), one per seed, as headroom.py writes them")
    return [float(v) for v in value]


def _parse_seeds(value: Any, path: Path) -> list[int]:
    if isinstance(value, str) and value.count(":") == 1:
        a, b = value.split(":")
        if a.strip().isdigit() and b.strip().isdigit():
            return list(range(int(a), int(b)))
    if isinstance(value, list) and all(isinstance(s, int) and not isinstance(s, bool)
                                       for s in value):
        return list(value)
    raise ValueError(f"--oracle {path}: 'seeds' = {value!r}: expected a list of ints or 'A:B'")


def _seed_range(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}:{seeds[-1] + 1}"
    return str(seeds)
