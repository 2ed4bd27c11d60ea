"""The view layer: scene helpers (bodies, wheels, trails, arrows, ICR lines) and the view context.

Lessons write ``from wmr_lab import view as v`` and call ``v.add_wheel(...)``: the scene helpers
of :mod:`wmr_lab.view.scene` are re-exported here. viser is imported lazily, inside functions.
"""

from wmr_lab.view.scene import *  # noqa: F403 (the package is the helpers' public face)
