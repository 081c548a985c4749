"""A short run of ``benchmarks/soak.py``: fuzzed episodes over every id, preset and policy,
single and vector, with no non-finite value, no observation outside the space and no
exception (the full figure is in README's Speed section)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SOAK = Path(__file__).resolve().parents[1] / "benchmarks" / "soak.py"


def test_short_soak_is_clean(capsys):
    spec = importlib.util.spec_from_file_location("soak", SOAK)
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    assert soak.main(["--episodes", "12", "--lanes", "4", "--no-progress"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["soak"]
    assert res["episodes"] >= 12 and res["steps"] > 12 * 50
    assert res["non_finite"] == res["outside_space"] == 0 and res["exceptions"] == {}
