"""The documentation's generated tables are the code's: docs/environment.md and
docs/design.md are what ``python docs/gen_tables.py`` writes, and every relative link of
README and docs/ lands on a file."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _gen_tables():
    spec = importlib.util.spec_from_file_location("gen_tables", ROOT / "docs" / "gen_tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", ["environment.md", "design.md"])
def test_generated_pages_are_up_to_date(name: str) -> None:
    gen = _gen_tables()
    assert set(gen.PAGES) == {"environment.md", "design.md"}
    page = (gen.DOCS / name).read_text(encoding="utf-8")
    assert gen.render(page, name) == page, f"docs/{name} is stale: run python docs/gen_tables.py"


def test_generated_tables_list_every_name() -> None:
    from lsdiff_env.envs.config import option_fields
    from lsdiff_env.envs.kernel import OBS_NAMES
    from lsdiff_env.envs.registration import VARIANTS
    from lsdiff_env.envs.reward import TERM_NAMES

    page = (ROOT / "docs" / "environment.md").read_text(encoding="utf-8")
    for name in (*OBS_NAMES, *TERM_NAMES, *(f.name for f in option_fields()), *VARIANTS):
        assert f"| `{name}` |" in page, name


def test_relative_links_resolve() -> None:
    link = re.compile(r"\]\(([^)\s]+)\)")
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for md in files:
        text = re.sub(r"```.*?```", "", md.read_text(encoding="utf-8"), flags=re.S)
        for target in link.findall(text):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            assert (md.parent / path).exists(), f"{md.relative_to(ROOT)}: broken link {target}"
