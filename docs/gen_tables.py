"""Regenerate the tables of docs/environment.md and docs/design.md from the code.

The environment's tables (action and observation spaces, observation entries, reward terms,
options, registered scenarios) live in the code (``lsdiff_env.envs.kernel.OBS``,
``lsdiff_env.envs.reward.TERMS``, ``lsdiff_env.envs.config.CornerConfig``,
``lsdiff_env.envs.registration.VARIANTS``), and so do the columns of every compiled row
(the ``Record`` declarations, ``lsdiff_env.records``). This script writes each table between
its pair of markers in its page (:data:`PAGES`)::

    <!-- BEGIN GENERATED observation: python docs/gen_tables.py -->
    ...
    <!-- END GENERATED observation -->

    python docs/gen_tables.py           # rewrite the pages
    python docs/gen_tables.py --check   # exit 1 if a committed page is out of date

``tests/test_docs.py`` runs the check.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

DOCS = Path(__file__).resolve().parent
_BLOCK = re.compile(r"(<!-- BEGIN GENERATED (?P<name>[a-z_]+)[^>]*-->\n)(?P<body>.*?)"
                    r"(<!-- END GENERATED (?P=name) -->)", re.S)


def _markdown(text: str) -> str:
    """Docstring markup (Sphinx roles) as plain Markdown code."""
    return re.sub(r":(?:func|data|mod|class|meth|attr):`~?([^`]+)`", r"`\1`", text)


def _cell(text: str) -> str:
    return _markdown(text).replace("|", "\\|")


def _table(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def spaces() -> str:
    from lsdiff_env.envs.kernel import NOBS, OBS_BOUND

    return _table(("space", "value"), [
        ("action", "`Box(-1, 1, (1,), float32)`: the clutch force command "
                   "`p_cmd = (a + 1) / 2 p_max`"),
        ("observation", f"`Box({-OBS_BOUND:g}, {OBS_BOUND:g}, ({NOBS},), float32)`, every "
                        f"entry clipped to the bounds, names in `env.unwrapped.obs_names`"),
    ])


def observation() -> str:
    from lsdiff_env.envs.kernel import OBS

    return _table(("idx", "name", "scale", "meaning"),
                  [(str(k), f"`{o.name}`", o.scale, o.meaning) for k, o in enumerate(OBS)])


def rewards() -> str:
    from lsdiff_env.envs.reward import TERMS

    return _table(("term", "default weight", "each control step"),
                  [(f"`{t.name}`", f"{t.weight:g}", t.doc) for t in TERMS])


def options() -> str:
    from lsdiff_env.envs.config import options_doc
    from lsdiff_env.envs.corner import RENDER_MODE_ROW

    rows = [tuple(c.strip() for c in line.strip().strip("|").split("|"))
            for line in options_doc((RENDER_MODE_ROW,)).splitlines()[2:]]
    return _table(("option", "type", "default", "description"),
                  [(f"`{r[0]}`", r[1], r[2], r[3]) for r in rows])


def _value(x: Any) -> str:
    if isinstance(x, bool) or x is None:
        return str(x)
    if isinstance(x, float):
        for den in (1, 2, 3, 4, 6):
            if math.isclose(x, math.pi / den):
                return "pi" if den == 1 else f"pi/{den}"
        return f"{x:.4g}"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, tuple) and len(x) == 2 and all(isinstance(v, float | int) for v in x):
        return f"{_value(x[0])}-{_value(x[1])}"
    if isinstance(x, dict):
        return ", ".join(f"{k} {_value(v)}" for k, v in x.items())
    return str(x)


def scenarios() -> str:
    from lsdiff_env.envs.config import option_fields
    from lsdiff_env.envs.registration import FLAGSHIP_SLICES, OUTSIDE_THE_MIX, VARIANTS

    units = {f.name: f.metadata["option"].unit for f in option_fields()}

    def setting(key: str, value: Any) -> str:
        unit = units.get(key) if not isinstance(value, dict | str) else None
        return f"{key}: {_value(value)}" + (f" {unit}" if unit else "")

    rows = []
    for env_id, kwargs in VARIANTS.items():
        if "mix" in kwargs:
            mix, what = "(the mix)", (f"one of its {len(FLAGSHIP_SLICES)} slices per episode, "
                                      f"uniformly: " + ", ".join(FLAGSHIP_SLICES))
        else:
            mix = "no" if env_id in OUTSIDE_THE_MIX else "yes"
            what = "; ".join(setting(k, v) for k, v in kwargs.items()) or "the defaults"
        rows.append((f"`{env_id}`", mix, what))
    return _table(("id", "in the flagship mix", "options over the defaults"), rows)


def records() -> str:
    """One table per compiled row: its columns with index, unit and meaning."""
    from lsdiff_env.analysis.steady_state import SOLVER_IN_ROW, SOLVER_OUT_ROW
    from lsdiff_env.envs.kernel import ENV_ROW, EPISODE_ROW
    from lsdiff_env.scenario.driver import DRIVER_ROW, SCENARIO_ROW
    from lsdiff_env.scenario.track import ROAD_ROW
    from lsdiff_env.vehicle.layout import INPUT_ROW, PARAM_ROW, STATE_ROW, TEL_ROW

    rows = (PARAM_ROW, STATE_ROW, INPUT_ROW, TEL_ROW, ROAD_ROW, SCENARIO_ROW, DRIVER_ROW,
            ENV_ROW, EPISODE_ROW, SOLVER_IN_ROW, SOLVER_OUT_ROW)
    return "\n\n".join(f"**{r.title}** (size {r.size})\n\n{_markdown(r.table())}"
                       for r in rows)


#: the generated blocks of each page of docs/, by page file name
PAGES: dict[str, dict[str, Callable[[], str]]] = {
    "environment.md": {"spaces": spaces, "observation": observation, "rewards": rewards,
                       "options": options, "scenarios": scenarios},
    "design.md": {"records": records},
}


def render(page: str, name: str = "environment.md") -> str:
    """``page`` (the text of docs/``name``) with every generated block rewritten from the
    code."""
    generators = PAGES[name]
    seen: set[str] = set()

    def fill(m: re.Match[str]) -> str:
        block = m["name"]
        if block not in generators:
            raise ValueError(f"{name}: unknown generated block {block!r}")
        seen.add(block)
        return m.group(1) + generators[block]() + "\n" + m.group(4)

    out = _BLOCK.sub(fill, page)
    missing = set(generators) - seen
    if missing:
        raise ValueError(f"{name}: no markers for {', '.join(sorted(missing))}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if a page is not what the code generates")
    args = ap.parse_args(argv)
    stale = 0
    for name in PAGES:
        path = DOCS / name
        page = path.read_text(encoding="utf-8")
        new = render(page, name)
        if new == page:
            continue
        if args.check:
            print(f"{path} is out of date: run python docs/gen_tables.py", file=sys.stderr)
            stale = 1
        else:
            path.write_text(new, encoding="utf-8")
            print(f"wrote {path}")
    return stale


if __name__ == "__main__":
    sys.exit(main())
