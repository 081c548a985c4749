"""A griffe extension for the API reference: classes whose docstring the code fills in at
import time (``LSDiffCornerEnv.__doc__`` gets its observation, reward and option tables
from ``lsdiff_env.envs.corner._fill_docstring``) are documented with the filled-in text,
not the template that static analysis reads. Named in mkdocs.yml's mkdocstrings options."""

from __future__ import annotations

import importlib
import inspect
from typing import Any

import griffe

#: objects whose runtime docstring replaces the static one
RUNTIME_DOCSTRINGS = ("lsdiff_env.envs.corner.LSDiffCornerEnv",)


class RuntimeDocstrings(griffe.Extension):
    """Replace the static docstring of each object in :data:`RUNTIME_DOCSTRINGS`."""

    def on_class_instance(self, *, cls: griffe.Class, **kwargs: Any) -> None:
        if cls.path not in RUNTIME_DOCSTRINGS:
            return
        module, _, name = cls.path.rpartition(".")
        doc = inspect.getdoc(getattr(importlib.import_module(module), name))
        if doc:
            cls.docstring = griffe.Docstring(doc, parent=cls)
