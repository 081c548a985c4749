"""docs/design.md's recipes are what they say: performing one on a copy of the package is
enough for the change to reach the environment.

Recipe 4.4 (a reward term) is done here as a newcomer would: one edit of
``lsdiff_env/envs/reward.py`` (a row in ``TERMS``, its ``TERM_*`` constant and its line in
``reward_terms``), nothing else; a fresh process compiles the copy (an empty cache of its
own, no native module: about a minute) and steps both environments.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import lsdiff_env

PACKAGE = Path(lsdiff_env.__file__).resolve().parent

#: (old, new) text edits of envs/reward.py: the whole recipe
REWARD_EDITS = (
    ('               "-weight once, when the episode ends by spin, off_track or stalled."),\n',
     '               "-weight once, when the episode ends by spin, off_track or stalled."),\n'
     '    RewardTerm("sideslip_sq", 0.0, "-weight x beta^2 dt (rad^2 s)."),\n'),
    (" TERM_ACTION_RATE, TERM_FAILURE) = range(len(TERM_NAMES))",
     " TERM_ACTION_RATE, TERM_FAILURE, TERM_SIDESLIP_SQ) = range(len(TERM_NAMES))"),
    ("    tm[TERM_FAILURE] = -w[TERM_FAILURE] if f.failed else 0.0\n",
     "    tm[TERM_FAILURE] = -w[TERM_FAILURE] if f.failed else 0.0\n"
     "    tm[TERM_SIDESLIP_SQ] = -w[TERM_SIDESLIP_SQ] * f.beta * f.beta * f.dt\n"),
)

#: steps both environments of the edited copy; prints what the test checks, as JSON
_SCRIPT = """
import json, math
import numpy as np
from lsdiff_env.envs import LSDiffCornerEnv, LSDiffCornerVectorEnv
from lsdiff_env.envs.reward import DEFAULT_WEIGHTS

env = LSDiffCornerEnv(reward_weights={"sideslip_sq": 2.0})
env.reset(seed=3)
rows = []
for _ in range(1500):
    _, reward, term, trunc, info = env.step(np.full(1, 0.5, np.float32))
    st = env._batch.vehicle.S[0]
    beta = math.atan2(st[1], max(abs(st[0]), 1.0))
    terms = info["reward_terms"]
    rows.append([terms["sideslip_sq"], -2.0 * beta * beta * env.dt,
                 reward, sum(terms.values())])
    if term or trunc:
        break
venv = LSDiffCornerVectorEnv(2)
venv.reset(seed=0)
_, _, _, _, infos = venv.step(np.zeros((2, 1), np.float32))
print(json.dumps({"rows": rows, "default": DEFAULT_WEIGHTS["sideslip_sq"],
                  "documented": "``sideslip_sq``" in LSDiffCornerEnv.__doc__,
                  "vector": infos["reward_terms"]["sideslip_sq"].tolist()}))
"""


def test_a_reward_term_added_in_one_file_reaches_both_environments(tmp_path: Path) -> None:
    copy = tmp_path / "lsdiff_env"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    reward = copy / "envs" / "reward.py"
    text = reward.read_text()
    for old, new in REWARD_EDITS:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    reward.write_text(text)

    env = {**os.environ, "PYTHONPATH": str(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "c"),
           "LSDIFF_NATIVE": "0"}
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    rows = got["rows"]
    assert len(rows) > 10
    for term, expected, reward, total in rows:
        assert term == expected
        assert reward == total
    assert min(term for term, *_ in rows) < 0.0  # the car slides: the new term costs
    assert got["default"] == 0.0 and got["documented"]
    assert got["vector"] == [0.0, 0.0]  # default weight 0
