"""The layering of the package: physics knows nothing of Gymnasium, the environment nothing
of stable-baselines3 or torch, and nothing in ``lsdiff_env`` imports ``agents``
(docs/design.md, section 1). ``import lsdiff_env`` itself imports Gymnasium to register
the ids (Gymnasium 1.x has no plugin entry points), so the first rule is checked on the
modules' own imports."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lsdiff_env"

_CHECK = "import sys; {body}; print(sorted(m for m in {mods} if m in sys.modules))"


def _loaded(body: str, mods: tuple[str, ...]) -> list[str]:
    code = _CHECK.format(body=body, mods=mods)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    return ast.literal_eval(out)  # a printed list of module names


def _imports(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports only)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize("layer, banned", [
    ("vehicle", {"gymnasium", "stable_baselines3", "torch", "agents"}),
    ("analysis", {"gymnasium", "stable_baselines3", "torch", "agents"}),
    ("scenario", {"gymnasium", "stable_baselines3", "torch", "agents"}),
    ("envs", {"stable_baselines3", "torch", "agents"}),
    (".", {"stable_baselines3", "torch", "agents"}),
])
def test_layers_import_nothing_above_them(layer: str, banned: set[str]) -> None:
    files = sorted((PACKAGE / layer).glob("*.py"))
    assert files
    for path in files:
        assert not (_imports(path) & banned), (path, _imports(path) & banned)


@pytest.mark.parametrize("env_id", ["LSDiffCorner-v0", "LSDiffF1Corner-v0"])
def test_environment_does_not_import_stable_baselines3_or_torch(env_id: str) -> None:
    body = (f"import gymnasium as gym, numpy as np; e = gym.make('lsdiff_env:{env_id}'); "
            "e.reset(seed=0); e.step(np.zeros(1, np.float32)); "
            f"v = gym.make_vec('{env_id}', num_envs=2, vectorization_mode='vector_entry_point'); "
            "v.reset(seed=0); import agents.bench.oracle")
    assert _loaded(body, ("stable_baselines3", "torch")) == []


def _package_imports(path: Path) -> set[str]:
    """The ``lsdiff_env`` sub-packages ``path`` imports, relative imports resolved."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts  # ("lsdiff_env", ...)
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = parts[:len(parts) - node.level]
            module = (*base, *(node.module.split(".") if node.module else ()))
        elif isinstance(node, ast.ImportFrom) and node.module:
            module = tuple(node.module.split("."))
        elif isinstance(node, ast.Import):
            for a in node.names:
                mod = tuple(a.name.split("."))
                if mod[0] == "lsdiff_env" and len(mod) > 1:
                    names.add(mod[1])
            continue
        else:
            continue
        if module[0] == "lsdiff_env" and len(module) > 1:
            names.add(module[1])
    return names


@pytest.mark.parametrize("layer, banned", [
    ("vehicle", {"scenario", "envs", "analysis"}),
    ("scenario", {"envs", "analysis"}),
])
def test_layers_import_no_layer_below_them_in_the_package(layer: str,
                                                          banned: set[str]) -> None:
    """The scenario owns the scenario: drawing, packing the row and the road's friction
    live in ``scenario/`` and never reach into ``envs/`` (which only wraps them)."""
    for path in sorted((PACKAGE / layer).glob("*.py")):
        assert not (_package_imports(path) & banned), (path, _package_imports(path) & banned)


def test_envs_fill_no_scenario_column() -> None:
    """Only ``scenario/pack.py`` writes the scenario row: ``envs/batch.py`` names none of
    its columns, and the draw is not defined under ``envs/``."""
    import re

    batch = (PACKAGE / "envs" / "batch.py").read_text()
    assert not re.findall(r"\bQ_[A-Z0-9_]+", batch)
    for path in sorted((PACKAGE / "envs").glob("*.py")):
        assert "def draw_scenario" not in path.read_text(), path


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Each module of ``lsdiff_env`` (a package by its ``__init__``) -> the package's modules
    it imports anywhere in its source (function-level imports included), relative imports
    resolved; ``from pkg import name`` counts as an import of ``pkg.name`` where that is a
    module."""
    paths = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in paths.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    source = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    source = node.module or ""
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in paths else source
                           for a in node.names]
            else:
                continue
            edges |= {t for t in targets if t in paths and t != name}
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of ``graph`` as the list of its nodes, first repeated at the end; [] if
    the graph has none."""
    done: set[str] = set()

    def visit(node: str, stack: list[str]) -> list[str]:
        if node in stack:
            return [*stack[stack.index(node):], node]
        if node in done:
            return []
        for nxt in sorted(graph[node]):
            cycle = visit(nxt, [*stack, node])
            if cycle:
                return cycle
        done.add(node)
        return []

    for start in sorted(graph):
        cycle = visit(start, [])
        if cycle:
            return cycle
    return []


def test_find_cycle_finds_a_circle_and_nothing_else() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []


def test_the_import_graph_resolves_relative_and_function_level_imports() -> None:
    graph = import_graph()
    assert "lsdiff_env.vehicle._jit" in graph["lsdiff_env.native"]
    assert "lsdiff_env.native" in graph["lsdiff_env.envs.kernel"]
    assert "lsdiff_env.native" in graph["lsdiff_env.precompile"]  # imported in a function


def test_the_package_import_graph_has_no_cycle() -> None:
    """No module of ``lsdiff_env`` imports, directly or through others, one that imports it
    (the compile layer ``vehicle/_jit.py`` learns of the native module through
    ``use_ahead_of_time``, it does not import it)."""
    assert find_cycle(import_graph()) == []
