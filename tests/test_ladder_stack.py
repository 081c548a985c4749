"""The ladder grows by runs (agents.bench.ladder): the shipped 30-episode ladder cut into
two runs of 15 seeds each, stacked again, gives its tables exactly; a run of the heavy ids
alone on further seeds extends their table and not the suite's; blocks that overlap or
lack a controller are refused."""

from __future__ import annotations

import copy
import gzip
import json
from pathlib import Path

import pytest

from agents.bench.ladder import (
    HEAVY_IDS,
    join_runs,
    ladder_table,
    main,
    oracle_of,
    restrict,
    stack_runs,
)
from agents.bench.leaderboard import load_run
from agents.bench.oracle_file import read_oracle

ROOT = Path(__file__).resolve().parents[1]
LADDER = ROOT / "results" / "leaderboard" / "ladder.json.gz"
ORACLE = str(ROOT / "benchmarks" / "results" / "headroom_suite.json")


def _part(run: dict, seeds: list[int], env_ids: list[str] | None = None) -> dict:
    """``run`` as if it had played only ``seeds`` of ``env_ids``."""
    env_ids = run["config"]["env_ids"] if env_ids is None else env_ids
    part = copy.deepcopy(run)
    part["config"].update(seeds=seeds, env_ids=env_ids)
    part["episodes"] = [e for e in run["episodes"]
                        if e["seed"] in seeds and e["env_id"] in env_ids]
    return part


@pytest.fixture(scope="module")
def whole() -> dict:
    return load_run(LADDER)


def test_two_halves_stacked_give_the_whole_runs_tables(whole: dict) -> None:
    seeds, ids = whole["config"]["seeds"], whole["config"]["env_ids"]
    stacked = stack_runs([_part(whole, seeds[15:]), _part(whole, seeds[:15])])
    assert stacked["config"]["seeds_by_env"][ids[0]] == seeds[15:] + seeds[:15]
    oracle = read_oracle(ORACLE, ids, seeds)
    for table_ids in (ids, list(HEAVY_IDS)):
        part = restrict(stacked, table_ids)
        assert part["config"]["seeds_by_env"][table_ids[0]] == seeds  # sorted again
        assert (ladder_table(part, oracle_of([ORACLE], part, table_ids), table_ids)
                == ladder_table(join_runs([whole]), oracle, table_ids))


def test_a_run_of_the_heavy_ids_extends_their_table_only(whole: dict,
                                                        capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    seeds = whole["config"]["seeds"]
    stacked = stack_runs([_part(whole, seeds[:20]),
                          _part(whole, seeds[20:], list(HEAVY_IDS))])
    assert restrict(stacked, whole["config"]["env_ids"])["config"]["seeds_by_env"][
        "LSDiffHairpin-v0"] == seeds[:20]
    assert restrict(stacked, list(HEAVY_IDS))["config"]["seeds_by_env"][HEAVY_IDS[0]] == seeds
    files = []
    for k, part in enumerate((_part(whole, seeds[:20]),
                              _part(whole, seeds[20:], list(HEAVY_IDS)))):
        files.append(tmp_path / f"run{k}.json.gz")
        files[-1].write_bytes(gzip.compress(json.dumps(part).encode()))
    assert main([*map(str, files), "--oracle", ORACLE]) == 0
    out = capsys.readouterr().out
    assert "Suite: 13 ids x 20 episodes" in out and "heavy ids x 30 episodes" in out


def test_overlapping_or_incomplete_blocks_are_refused(whole: dict) -> None:
    seeds = whole["config"]["seeds"]
    with pytest.raises(ValueError, match="on seeds"):
        stack_runs([_part(whole, seeds[:20]), _part(whole, seeds[10:], list(HEAVY_IDS))])
    fewer = _part(whole, seeds[15:])
    fewer["config"]["names"] = fewer["config"]["names"][:-1]
    with pytest.raises(ValueError, match="lack mpc_privileged"):
        stack_runs([_part(whole, seeds[:15]), fewer])
