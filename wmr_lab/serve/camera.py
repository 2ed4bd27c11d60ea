"""The camera that follows the robot: one tab's view glides after the lesson's ``FOLLOW`` node.

The tab's camera keeps the offset (position − look-at) the student last left it at, so orbiting
and zooming still work while it follows; only the look-at point moves, smoothed with a time
constant of ``TAU`` seconds so a jump (a restart) is a short glide, not a cut. With the panel
laid out as a fixed sidebar the canvas is exactly the visible part of the page, so centring the
robot in the view frames it where the student can see it, at every window size.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

TAU = 0.25  # s: smoothing time constant of the look-at point
HZ = 30.0  # camera messages per second at most, per tab
STILL = 1e-3  # m: a target closer than this to the look-at point sends nothing


class FollowCamera:
    """Moves ``camera`` (viser's per-tab camera handle) so that ``target`` stays centred."""

    def __init__(self, camera: Any, hz: float = HZ, tau: float = TAU) -> None:
        self.camera = camera
        self.period = 1.0 / hz
        self.tau = tau
        self._last = -math.inf
        self.sent = 0  # camera updates sent (for the benchmark)

    def update(self, target: Sequence[float] | np.ndarray | None, now: float) -> bool:
        """One step of the follow at wall time ``now`` (s); True if the camera was moved."""
        if target is None or now - self._last < self.period - 1e-6:
            return False
        dt = min(now - self._last, 0.5)
        self._last = now
        try:
            look = np.asarray(self.camera.look_at, dtype=float)
            pos = np.asarray(self.camera.position, dtype=float)
        except (AssertionError, AttributeError):  # the tab has not reported its camera yet
            return False
        goal = np.asarray(target, dtype=float)
        if not (np.all(np.isfinite(goal)) and np.all(np.isfinite(look))):
            return False
        gap = goal - look
        if float(np.linalg.norm(gap)) < STILL:
            return False
        new_look = look + gap * (1.0 - math.exp(-dt / self.tau))
        if float(np.linalg.norm(goal - new_look)) < STILL:
            new_look = goal
        self.camera.position = pos + (new_look - look)
        self.camera.look_at = new_look
        self.sent += 1
        return True

    def jump(self, target: Sequence[float] | np.ndarray) -> None:
        """Centre the view on ``target`` at once (the first frame of a tab)."""
        try:
            look = np.asarray(self.camera.look_at, dtype=float)
            pos = np.asarray(self.camera.position, dtype=float)
        except (AssertionError, AttributeError):
            return
        goal = np.asarray(target, dtype=float)
        self.camera.position = pos + (goal - look)
        self.camera.look_at = goal
