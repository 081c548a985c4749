"""docs/design.md's recipes are what they say: performing one on a copy of the package is
enough for the change to reach the environment.

Recipe 4.4 (a reward term) is done here as a newcomer would: one edit of
``lsdiff_env/envs/reward.py`` (a row in ``TERMS``, its ``TERM_*`` constant and its line in
``reward_terms``), nothing else; a fresh process compiles the copy (an empty cache of its
own, no native module: about a minute) and steps both environments.  Recipe 4.8 (a state
variable of the car) likewise: one column appended to ``STATE`` in ``vehicle/rows.toml``
and its update in ``dynamics.substep``; the state grows by one column and every existing one stays
bit-identical.  Recipe 4.5, step 2 (an option the kernel reads): one field of
``CornerConfig`` with ``kernel=True`` is a keyword of both envs, documented, validated, and
a column of every lane's ``E`` row holding its value; a ``"range"`` option declared so is
drawn per episode into it, and at a fixed default changes no episode.
"""

from __future__ import annotations

import inspect
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import lsdiff_env
from lsdiff_env.envs import LSDiffCornerEnv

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


def _edited_copy(tmp_path: Path, edits: dict[str, tuple[tuple[str, str], ...]]) -> Path:
    """A copy of the package under ``tmp_path`` with ``edits`` ((old, new) text pairs, each
    old text found once) applied to its files, by path inside the package."""
    copy = tmp_path / "lsdiff_env"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    for rel, pairs in edits.items():
        path = copy / rel
        text = path.read_text()
        for old, new in pairs:
            assert text.count(old) == 1, old
            text = text.replace(old, new)
        path.write_text(text)
    return tmp_path


def _run(script: str, root: Path, cache: Path | None) -> dict:
    """The JSON ``script`` prints last, run in a fresh process on the package under
    ``root`` without the native module (in a cache of its own where ``cache`` is given)."""
    env = {**os.environ, "PYTHONPATH": str(root), "LSDIFF_NATIVE": "0"}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", script], env=env, cwd=root,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_reward_term_added_in_one_file_reaches_both_environments(tmp_path: Path) -> None:
    root = _edited_copy(tmp_path, {"envs/reward.py": REWARD_EDITS})
    got = _run(_SCRIPT, root, tmp_path / "c")
    rows = got["rows"]
    assert len(rows) > 10
    for term, expected, reward, total in rows:
        assert term == expected
        assert reward == total
    assert min(term for term, *_ in rows) < 0.0  # the car slides: the new term costs
    assert got["default"] == 0.0 and got["documented"]
    assert got["vector"] == [0.0, 0.0]  # default weight 0


#: (old, new) text edits of the recipe 4.8: a column appended to STATE, its update
STATE_EDITS = {
    "vehicle/rows.toml": (
        ('    ["t", "s", "time"],\n]\n\n[INPUT]',
         '    ["t", "s", "time"],\n'
         '    ["odometer", "m", "distance travelled: the integral of u dt"],\n'
         ']\n\n[INPUT]'),),
    "vehicle/dynamics.py": (
        ("    S[STATE.t] += dt\n",
         "    S[STATE.t] += dt\n    S[STATE.odometer] += dt * S[STATE.u]\n"),),
}

#: steps the single environment; prints its state row, the record's size and names
_STATE_SCRIPT = """
import json
import numpy as np
from lsdiff_env.envs import LSDiffCornerEnv
from lsdiff_env.vehicle.layout import STATE_ROW

env = LSDiffCornerEnv()
env.reset(seed=3)
for _ in range(300):
    _, _, term, trunc, _ = env.step(np.full(1, 0.3, np.float32))
    if term or trunc:
        break
S = env._batch.vehicle.S
print(json.dumps({"shape": list(S.shape), "size": STATE_ROW.size, "names": STATE_ROW.names,
                  "row": S[0].tolist()}))
"""


def test_a_state_variable_added_as_one_column_grows_the_state_only(tmp_path: Path) -> None:
    before = _run(_STATE_SCRIPT, PACKAGE.parent, None)
    after = _run(_STATE_SCRIPT, _edited_copy(tmp_path, STATE_EDITS), tmp_path / "c")
    n = before["size"]
    assert before["shape"] == [1, n]
    assert after["size"] == n + 1 and after["shape"] == [1, n + 1]
    assert after["names"] == [*before["names"], "odometer"]
    assert after["row"][:n] == before["row"]  # every existing column bit-identical
    t, odometer = before["row"][before["names"].index("t")], after["row"][n]
    assert 0.0 < odometer < 100.0 * t  # the new column is updated: speeds below 100 m/s


#: (old, new) text edits of the recipe 4.5, step 2: a lane constant the kernel may read
OPTION_EDITS = {
    "envs/config.py": (
        ('                                 "stalled", low=0.5, high=20.0, unit="m/s", '
         'kernel=True)\n',
         '                                 "stalled", low=0.5, high=20.0, unit="m/s", '
         'kernel=True)\n'
         '    max_yaw_rate: float = _option(3.0, "number", "float", "a yaw-rate limit",\n'
         '                                  low=0.0, high=10.0, unit="rad/s", kernel=True)\n'
         '    grip_margin: ValueOrRange = _option(1.0, "range", "range", "a drawn margin",\n'
         '                                        low=0.0, high=5.0, kernel=True)\n'),),
}

#: options under which the package's own episodes are compared with the edited copy's:
#: draws before and after the new option's place (the sensor noise is drawn after it)
PLAIN = {"mu": (0.6, 1.0), "sensor_noise": (0.0, 0.05)}


def consecutive(env: LSDiffCornerEnv, k: int) -> list:
    """Episode ``k`` of ``env``'s stream from seed 3: its first observation, its scenario
    and a few steps' rewards (what one more draw in the stream would change)."""
    obs, info = env.reset(seed=3 if k == 0 else None)
    rewards = [float(env.step([0.0])[1]) for _ in range(5)]
    return [obs.tolist(), info["scenario"], rewards]


#: builds both envs of the edited copy with the new options; prints what the test checks
_OPTION_SCRIPT = f"""
from __future__ import annotations
import json
from lsdiff_env.envs import LSDiffCornerEnv, LSDiffCornerVectorEnv
from lsdiff_env.envs.kernel import ENV, ENV_ROW

PLAIN = {PLAIN!r}
{inspect.getsource(consecutive)}
""" + """
env = LSDiffCornerEnv(max_yaw_rate=1.5)
env.reset(seed=0)
single = float(env._batch.E[0, ENV.max_yaw_rate])
env.reset(seed=1, options={"max_yaw_rate": 0.5})
venv = LSDiffCornerVectorEnv(2, max_yaw_rate=2.5)
venv.reset(seed=0)
try:
    LSDiffCornerEnv(max_yaw_rate=-1.0)
    refused = ""
except ValueError as err:
    refused = str(err)
column = ENV_ROW.columns[ENV_ROW.names.index("max_yaw_rate")]
drawn = LSDiffCornerVectorEnv(8, grip_margin=(0.5, 1.5))
drawn.reset(seed=4)
margins = drawn._batch.E[:, ENV.grip_margin].tolist()
drawn.reset(seed=4)
plain = LSDiffCornerEnv(**PLAIN)
episodes = [consecutive(plain, k) for k in range(3)]
print(json.dumps({"single": single, "reset": float(env._batch.E[0, ENV.max_yaw_rate]),
                  "vector": venv._batch.E[:, ENV.max_yaw_rate].tolist(),
                  "column": [column.unit, column.meaning], "refused": refused,
                  "documented": "| max_yaw_rate " in LSDiffCornerEnv.__doc__,
                  "margins": margins, "again": drawn._batch.E[:, ENV.grip_margin].tolist(),
                  "default_margin": float(plain._batch.E[0, ENV.grip_margin]),
                  "episodes": episodes}))
"""


def test_a_kernel_option_declared_once_reaches_every_lane(tmp_path: Path) -> None:
    got = _run(_OPTION_SCRIPT, _edited_copy(tmp_path, OPTION_EDITS), tmp_path / "c")
    assert got["single"] == 1.5 and got["reset"] == 0.5 and got["vector"] == [2.5, 2.5]
    assert got["column"] == ["rad/s", "a yaw-rate limit"]
    assert "max_yaw_rate" in got["refused"]
    assert got["documented"]
    # a drawn one: each lane's episode draws its own value, the same again for the same seed
    margins = got["margins"]
    assert all(0.5 <= m <= 1.5 for m in margins) and len(set(margins)) == len(margins)
    assert got["again"] == margins
    # at its fixed default it draws nothing: the episode is the package's own, bit for bit
    assert got["default_margin"] == 1.0
    plain = LSDiffCornerEnv(**PLAIN)
    assert got["episodes"] == json.loads(json.dumps([consecutive(plain, k) for k in range(3)]))
