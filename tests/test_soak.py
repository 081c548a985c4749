"""A short run of ``benchmarks/soak.py``: fuzzed episodes over every id, preset and policy,
single and vector, with no non-finite value, no observation outside the space and no
exception (the full figure is in README's Speed section)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOAK = ROOT / "benchmarks" / "soak.py"


def test_short_soak_is_clean(tmp_path: Path) -> None:
    """The script as its users run it, a command (a test imports no script)."""
    out = subprocess.run([sys.executable, str(SOAK), "--episodes", "12", "--lanes", "4",
                          "--no-progress"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads(out.stdout.strip().splitlines()[-1])["soak"]
    assert res["episodes"] >= 12 and res["steps"] > 12 * 50
    assert res["non_finite"] == res["outside_space"] == 0 and res["exceptions"] == {}
