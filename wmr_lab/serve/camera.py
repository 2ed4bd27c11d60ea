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
        # the follow's own state: a tab reports its camera now and then, and a report can mix
        # a position from before our last update with a look-at from after it; taking such a
        # report as the offset would drift the camera in (or out) over a long run
        self._look: np.ndarray | None = None
        self._offset: np.ndarray | None = None

    def _read(self) -> tuple[np.ndarray, np.ndarray] | None:
        try:
            look = np.asarray(self.camera.look_at, dtype=float)
            pos = np.asarray(self.camera.position, dtype=float)
        except (AssertionError, AttributeError):  # the tab has not reported its camera yet
            return None
        if not (np.all(np.isfinite(look)) and np.all(np.isfinite(pos))):
            return None
        return look, pos

    def _adopt_student_view(self, look: np.ndarray, pos: np.ndarray) -> None:
        """Keep the student's orbit or zoom: a reported offset that differs by more than 5 %
        around the look-at point we sent is the student's, anything smaller is a stale mix."""
        if self._look is None or self._offset is None:
            self._look, self._offset = look, pos - look
            return
        offset = pos - look
        near = float(np.linalg.norm(look - self._look)) < 0.05
        if near and np.linalg.norm(offset - self._offset) > 0.05 * np.linalg.norm(self._offset):
            self._offset = offset

    def update(self, target: Sequence[float] | np.ndarray | None, now: float) -> bool:
        """One step of the follow at wall time ``now`` (s); True if the camera was moved."""
        if target is None or now - self._last < self.period - 1e-6:
            return False
        dt = min(now - self._last, 0.5)
        self._last = now
        seen = self._read()
        if seen is None:
            return False
        self._adopt_student_view(*seen)
        assert self._look is not None and self._offset is not None
        goal = np.asarray(target, dtype=float)
        if not np.all(np.isfinite(goal)):
            return False
        gap = goal - self._look
        if float(np.linalg.norm(gap)) < STILL:
            return False
        new_look = self._look + gap * (1.0 - math.exp(-dt / self.tau))
        if float(np.linalg.norm(goal - new_look)) < STILL:
            new_look = goal
        self._look = new_look
        self.camera.position = new_look + self._offset
        self.camera.look_at = new_look
        self.sent += 1
        return True

    def jump(self, target: Sequence[float] | np.ndarray) -> None:
        """Centre the view on ``target`` at once (the first frame of a tab)."""
        seen = self._read()
        if seen is None:
            return
        self._adopt_student_view(*seen)
        assert self._offset is not None
        goal = np.asarray(target, dtype=float)
        self._look = goal
        self.camera.position = goal + self._offset
        self.camera.look_at = goal
