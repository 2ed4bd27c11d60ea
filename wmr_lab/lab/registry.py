"""Find the lessons: every module ``lessons/<name>.py`` that declares ``PARAMS`` and ``step``.

A file maps to its id by its name with ``_`` replaced by ``-`` (``lessons/rolling_disk.py`` is
``rolling-disk``), and its :class:`~wmr_lab.lab.lesson.Lesson` is assembled from the module's
attributes (:func:`~wmr_lab.lab.lesson.lesson_from_module`). Files starting with ``_`` and the
``lessons/demos/`` folder are ignored. Order: ``ORDER``, then id.
Pure: importing a lesson never imports viser or fastapi.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil

from wmr_lab.lab.lesson import Lesson, lesson_from_module
from wmr_lab.physics.errors import unknown


def file_to_id(module_name: str) -> str:
    return module_name.replace("_", "-")


@functools.cache
def _load() -> tuple[Lesson, ...]:
    import lessons as pkg

    found: list[Lesson] = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.ispkg or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"lessons.{info.name}")
        if hasattr(module, "PARAMS") and hasattr(module, "step"):
            found.append(lesson_from_module(module, file_to_id(info.name)))
    found.sort(key=lambda lesson: (lesson.order, lesson.id))
    return tuple(found)


def all_lessons() -> tuple[Lesson, ...]:
    """Every registered lesson, in index order."""
    return _load()


def lesson_ids() -> list[str]:
    return [lesson.id for lesson in _load()]


def get(lesson_id: str) -> Lesson:
    """The lesson with this id; ``KeyError`` naming the known ids otherwise."""
    for lesson in _load():
        if lesson.id == lesson_id:
            return lesson
    raise unknown("lesson", lesson_id, lesson_ids())
