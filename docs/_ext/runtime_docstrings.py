"""A griffe extension for the API reference: the docstrings that classes build when they are defined.

The env classes of :mod:`radar_avoid_gym.envs.radar_avoid` assemble their docstring (Gymnasium's
environment documentation: spaces, reward, arguments) from shared parts with ``__doc__ = ...`` in
the class body, which reading the source cannot evaluate. For the classes named in ``objects``
this extension imports the class and takes its docstring as Python sees it.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

import griffe


class RuntimeDocstrings(griffe.Extension):
    """Replace the docstring of each listed class by its ``__doc__`` at run time.

    :param objects: dotted paths of classes, e.g. ``radar_avoid_gym.envs.radar_avoid.RadarAvoid2DEnv``.
    """

    def __init__(self, objects: list[str]) -> None:
        super().__init__()
        self.objects = set(objects)

    def on_class_members(self, *, cls: griffe.Class, **kwargs: Any) -> None:
        if cls.path not in self.objects:
            return
        module, _, name = cls.path.rpartition(".")
        doc = inspect.getdoc(getattr(importlib.import_module(module), name))
        if doc:
            cls.docstring = griffe.Docstring(doc, parent=cls)
