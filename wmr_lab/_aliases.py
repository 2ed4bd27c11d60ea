"""The documented import paths from before the layers had folders keep working.

``import wmr_lab.kinematics`` (or ``from wmr_lab import omni``, ``python -m wmr_lab.bench``) gives
the very module object of ``wmr_lab.physics.kinematics``: one module, two names, so instructors'
scripts and notebooks written against the old paths see the same functions and the same state.
New code imports the layered paths. Installed by ``wmr_lab/__init__.py``.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
import types
from typing import Any

LAYERS = {
    "physics": ("kinematics omni slip wheel platform control integrate reproduce errors".split()),
    "lab": "lesson registry runner checks classroom demo".split(),
    "serve": "live web api guard".split(),
    "tools": "bench soak".split(),
}
OLD_TO_NEW = {
    f"wmr_lab.{name}": f"wmr_lab.{layer}.{name}"
    for layer, names in LAYERS.items()
    for name in names
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str) -> None:
        self.target = target
        self.module: types.ModuleType | None = None
        self.spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType:
        self.module = importlib.import_module(self.target)
        self.spec = self.module.__spec__
        return self.module

    def exec_module(self, module: types.ModuleType) -> None:
        """Nothing to run: the module is the target's, already executed. The import system has
        just stamped the alias's spec on it: give the module its own spec back."""
        module.__spec__ = self.spec

    def get_code(self, fullname: str) -> Any:
        """For ``python -m wmr_lab.bench``: runpy runs the target's code as ``__main__``."""
        spec = importlib.util.find_spec(self.target)
        assert spec is not None and spec.loader is not None
        return spec.loader.get_code(self.target)  # type: ignore[attr-defined]  # SourceFileLoader


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: Any = None, target: Any = None
    ) -> importlib.machinery.ModuleSpec | None:
        new = OLD_TO_NEW.get(fullname)
        if new is None:
            return None
        real = importlib.util.find_spec(new)
        origin = real.origin if real is not None else None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new), origin=origin)


def install() -> None:
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
