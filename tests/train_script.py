"""``train.py`` (a top-level script, not a module of the package) loaded once for the tests
that call its ``main`` and ``build_parser``.

Imported as ``from train_script import train_cli``: the tests folder is not a package, so
pytest puts it on ``sys.path``.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "train_cli", Path(__file__).resolve().parents[1] / "train.py")
train_cli = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(train_cli)
