"""WMR Lab: kinematics and slip dynamics of wheeled mobile robots.

The physics core (``kinematics``, ``omni``, ``slip``, ``wheel``, ``platform``, ``control``,
``integrate``) is pure numpy/scipy and never imports viser or fastapi.

Conventions (every function, every lesson):

* SI units and radians everywhere; a slider may *display* degrees, its declaration says so.
* Angles are counter-clockwise positive; a positive steering angle turns left.
* World frame X, Y (Z up in the 3D scene); body frame x forward, y left.

Headless use (scripts, notebooks, tests)::

    import wmr_lab
    run = wmr_lab.open_lesson("icr", steer=0.3)   # radians
    run.advance(2.0)                              # simulated seconds
    run.readouts(), run.trajectory(), run.to_csv(), run.to_json()
    run.to_html(), run.show()                     # the run as one HTML file; inline in Jupyter
"""

from __future__ import annotations

from typing import Any

from wmr_lab import _aliases
from wmr_lab.physics.errors import SingularConfigurationError

_aliases.install()

__all__ = ["SingularConfigurationError", "__version__", "lesson_ids", "open_lesson"]
__version__ = "0.1.0"


def open_lesson(lesson_id: str, **params: Any):
    """A headless :class:`wmr_lab.lab.runner.LessonRun` of a lesson, optionally with parameters.

    Unknown names and out-of-range values raise ``ValueError`` naming the parameter, the value
    and its allowed range. Angles are radians.
    """
    from wmr_lab.lab.runner import LessonRun
    from wmr_lab.view import export  # noqa: F401  (gives runs their to_html() and show())

    return LessonRun(lesson_id, params or None)


def lesson_ids() -> list[str]:
    """The registered lesson ids, in index order."""
    from wmr_lab.lab import registry

    return registry.lesson_ids()
