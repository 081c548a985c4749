"""Regenerate the tables of docs/environment.md from the code.

The environment's tables (action and observation spaces, observation entries, reward terms,
options, registered scenarios) live in the code (``lsdiff_env.envs.kernel.OBS``,
``lsdiff_env.envs.reward.TERMS``, ``lsdiff_env.envs.config.CornerConfig``,
``lsdiff_env.envs.registration.VARIANTS``). This script writes each between its pair of
markers in docs/environment.md::

    <!-- BEGIN GENERATED observation: python docs/gen_tables.py -->
    ...
    <!-- END GENERATED observation -->

    python docs/gen_tables.py           # rewrite docs/environment.md
    python docs/gen_tables.py --check   # exit 1 if the committed page is out of date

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

PAGE = Path(__file__).resolve().parent / "environment.md"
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


GENERATORS: dict[str, Callable[[], str]] = {"spaces": spaces, "observation": observation,
                                            "rewards": rewards, "options": options,
                                            "scenarios": scenarios}


def render(page: str) -> str:
    """``page`` with every generated block rewritten from the code."""
    seen: set[str] = set()

    def fill(m: re.Match[str]) -> str:
        name = m["name"]
        if name not in GENERATORS:
            raise ValueError(f"{PAGE.name}: unknown generated block {name!r}")
        seen.add(name)
        return m.group(1) + GENERATORS[name]() + "\n" + m.group(4)

    out = _BLOCK.sub(fill, page)
    missing = set(GENERATORS) - seen
    if missing:
        raise ValueError(f"{PAGE.name}: no markers for {', '.join(sorted(missing))}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="exit 1 if docs/environment.md is not what the code generates")
    args = ap.parse_args(argv)
    page = PAGE.read_text(encoding="utf-8")
    new = render(page)
    if args.check:
        if new != page:
            print(f"{PAGE} is out of date: run python docs/gen_tables.py", file=sys.stderr)
            return 1
        return 0
    if new != page:
        PAGE.write_text(new, encoding="utf-8")
        print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
