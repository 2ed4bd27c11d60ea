"""The camera that follows the robot: one tab's view glides after the lesson's ``FOLLOW`` node.

The tab's camera keeps the offset (position − look-at) the student last left it at, so orbiting
and zooming still work while it follows; only the look-at point moves, smoothed with a time
constant of ``TAU`` seconds so a jump (a restart) is a short glide, not a cut. With the panel
laid out as a fixed sidebar the canvas is exactly the visible part of the page, so centring the
robot in the view frames it where the student can see it, at every window size.

This runs per tab, up to ``HZ`` times a second (for 60 class followers, 1 800 moves a second),
so it is plain float arithmetic on 3-tuples, and a move that only translates the camera skips
viser's setters (see :func:`move_camera`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

TAU = 0.25  # s: smoothing time constant of the look-at point
HZ = 30.0  # camera messages per second at most, per tab
STILL = 1e-3  # m: a target closer than this to the look-at point sends nothing

Vec = tuple[float, float, float]
FRAMED_ASPECT = 1.1  # width / height of the canvas the lessons' cameras are framed for (1280×800)
MAX_BACKOFF = 2.0  # times the lesson's camera distance, at most (the robot stays large enough)


def backoff(aspect: float | None) -> float:
    """How much further back a first view goes on a canvas of this aspect: keeping the visible
    width means a distance ∝ 1 / aspect (small angles), capped at MAX_BACKOFF; 1 for a canvas as
    wide as FRAMED_ASPECT or wider, or an aspect the tab has not reported."""
    if aspect is None or not math.isfinite(aspect) or aspect <= 0.0:
        return 1.0
    return min(max(FRAMED_ASPECT / aspect, 1.0), MAX_BACKOFF)


def _aspect(camera: Any) -> float | None:
    try:
        return float(camera.aspect)
    except (AssertionError, AttributeError, TypeError, ValueError, ZeroDivisionError):
        return None


def _vec(value: Any) -> Vec | None:
    """Three finite floats, or None (not three numbers, or not finite)."""
    try:
        x, y, z = (float(c) for c in value)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return None
    return (x, y, z)


def _norm(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


def _camera_messages() -> tuple[Any, Any] | None:
    """viser 1.1's camera position and look-at messages, for :func:`move_camera` (None: use
    the setters)."""
    try:
        import viser
        from viser import _messages
    except ImportError:
        return None
    if not viser.__version__.startswith("1.1."):
        return None
    return (_messages.SetCameraPositionMessage, _messages.SetCameraLookAtMessage)


_CAMERA_MESSAGES: list[tuple[Any, Any] | None] = []  # filled on first use


def move_camera(camera: Any, position: Vec, look_at: Vec) -> bool:
    """``camera.position = position; camera.look_at = look_at`` for a move that only translates
    the camera (its offset position − look-at is the one it has): True if done this way.

    viser 1.1's setters cost about 0.5 ms a move: ``np.allclose`` in each, and the position
    setter shifts the look-at too, which rebuilds the orientation from scratch (``SO3.exp``,
    ``from_matrix``). A translation leaves the orientation as it is, so this stores the new
    position and look-at, stamps the state and queues the same two messages the setters queue,
    in one window (``tests/test_camera.py`` checks both paths against each other, so a viser
    change that breaks this fails there). Anything else (another viser, a camera that has not
    reported yet, an offset that differs) returns False: the caller uses the setters.
    """
    if not _CAMERA_MESSAGES:
        _CAMERA_MESSAGES.append(_camera_messages())
    messages = _CAMERA_MESSAGES[0]
    state = getattr(camera, "_state", None)
    if messages is None or state is None:
        return False
    try:
        conn = state.client._websock_connection
        if state.update_timestamp == 0.0:
            return False
        cur_pos, cur_look = state.position, state.look_at
        have = (
            float(cur_pos[0]) - float(cur_look[0]),
            float(cur_pos[1]) - float(cur_look[1]),
            float(cur_pos[2]) - float(cur_look[2]),
        )
    except (AttributeError, IndexError, TypeError, ValueError):
        return False
    want = (position[0] - look_at[0], position[1] - look_at[1], position[2] - look_at[2])
    scale = max(1.0, _norm(*have))
    if _norm(want[0] - have[0], want[1] - have[1], want[2] - have[2]) > 1e-9 * scale:
        return False  # not a pure translation: the orientation changes (the setters' case)
    make_position, make_look_at = messages
    state.position = np.array(position, dtype=np.float64)
    state.look_at = np.array(look_at, dtype=np.float64)
    state.update_timestamp = time.time()
    with conn.atomic():  # both in one window (the setters may split them in two)
        conn.queue_message(make_position(position))
        conn.queue_message(make_look_at(look_at))
    return True


def _broadcast_queue(server: Any) -> Any:
    """The class server's broadcast ``queue_message`` (viser 1.1), or None."""
    if not _CAMERA_MESSAGES:
        _CAMERA_MESSAGES.append(_camera_messages())
    if _CAMERA_MESSAGES[0] is None:
        return None
    return getattr(getattr(server, "_websock_server", None), "queue_message", None)


class BroadcastCamera:
    """Every follower's camera at once, as the class server broadcasts it.

    A class server's scene goes to its followers as one broadcast: a window per frame for all
    of them. A camera moved per follower is a second window per frame for each (viser sends a
    tab's own messages apart from the broadcast, and each goes through the relay), which halved
    the frame rate of 60 followers. While every follower keeps the class's view (nobody orbited
    or zoomed), :class:`~wmr_lab.serve.live.ClassView` moves this one camera instead: its
    position and look-at ride in the broadcast window of the frame. ``position`` and ``look_at``
    are what was last sent.
    """

    def __init__(self, server: Any, position: Sequence[float], look_at: Sequence[float]) -> None:
        self.server = server
        self.position = np.array(position, dtype=float)
        self.look_at = np.array(look_at, dtype=float)
        self.sent = 0

    def move(self, position: Vec, look_at: Vec) -> None:
        self.position = np.array(position, dtype=float)
        self.look_at = np.array(look_at, dtype=float)
        queue = _broadcast_queue(self.server)
        if queue is None:  # another viser: each follower's camera, the slow way
            for client in self.server.get_clients().values():
                if not move_camera(client.camera, position, look_at):
                    client.camera.position = np.array(position)
                    client.camera.look_at = np.array(look_at)
        else:
            make_position, make_look_at = _CAMERA_MESSAGES[0]  # type: ignore[misc]
            queue(make_position(position))
            queue(make_look_at(look_at))
        self.sent += 1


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
        self._look: Vec | None = None
        self._offset: Vec | None = None
        self._backoff = 1.0  # the canvas-aspect back-off applied to the offset (see jump)

    def _read(self) -> tuple[Vec, Vec] | None:
        try:
            look = _vec(self.camera.look_at)
            pos = _vec(self.camera.position)
        except (AssertionError, AttributeError):  # the tab has not reported its camera yet
            return None
        if look is None or pos is None:
            return None
        return look, pos

    def _adopt_student_view(self, look: Vec, pos: Vec) -> None:
        """Keep the student's orbit or zoom: a reported offset that differs by more than 5 %
        around the look-at point we sent is the student's, anything smaller is a stale mix."""
        offset = (pos[0] - look[0], pos[1] - look[1], pos[2] - look[2])
        if self._look is None or self._offset is None:
            self._look, self._offset = look, offset
            return
        mine, old = self._offset, self._look
        near = _norm(look[0] - old[0], look[1] - old[1], look[2] - old[2]) < 0.05
        moved = _norm(offset[0] - mine[0], offset[1] - mine[1], offset[2] - mine[2])
        if near and moved > 0.05 * _norm(*mine):
            self._offset = offset

    def _move(self, look: Vec) -> None:
        """Put the look-at point at ``look``, the camera at ``look`` + the kept offset."""
        assert self._offset is not None
        off = self._offset
        self._look = look
        pos = (look[0] + off[0], look[1] + off[1], look[2] + off[2])
        if isinstance(self.camera, BroadcastCamera):
            self.camera.move(pos, look)
        elif not move_camera(self.camera, pos, look):
            self.camera.position = np.array(pos)
            self.camera.look_at = np.array(look)

    # --- a follower of the class's view (see BroadcastCamera) ---------------------------
    def share(self, view: FollowCamera) -> None:
        """Take ``view``'s look-at and offset as this camera's own (a follower that joins sees
        the class's view)."""
        self._look, self._offset = view._look, view._offset

    def observe(self, view: FollowCamera) -> bool:
        """Read the tab's camera while ``view`` (the class's) moves it: True if the student has
        a view of their own (an offset more than 5 % from the class's, see
        :meth:`_adopt_student_view`)."""
        if view._look is not None:
            self._look = view._look  # what the tab was last sent
        seen = self._read()
        if seen is not None:
            self._adopt_student_view(*seen)
        mine, theirs = self._offset, view._offset
        if mine is None or theirs is None:
            return False
        moved = _norm(mine[0] - theirs[0], mine[1] - theirs[1], mine[2] - theirs[2])
        return moved > 0.05 * _norm(*theirs)

    def move_to(self, look: Sequence[float] | None) -> None:
        """Put the look-at point at ``look`` keeping this tab's offset (the class's glide)."""
        goal = _vec(look)
        if goal is not None and self._offset is not None:
            self._move(goal)
            self.sent += 1

    @property
    def look(self) -> Vec | None:
        """The look-at point last sent (None before the first)."""
        return self._look

    def _step(self, target: Sequence[float] | np.ndarray | None, now: float) -> Vec | None:
        """The look-at point of the follow's step at wall time ``now``, or None (not due, the
        tab has not reported its camera, the target is not finite or is where we look)."""
        if target is None or now - self._last < self.period - 1e-6:
            return None
        dt = min(now - self._last, 0.5)
        self._last = now
        seen = self._read()
        if seen is None:
            return None
        self._adopt_student_view(*seen)
        assert self._look is not None and self._offset is not None
        goal = _vec(target)
        if goal is None:
            return None
        before = self._backoff
        self._fit_canvas()
        look = self._look
        gap = (goal[0] - look[0], goal[1] - look[1], goal[2] - look[2])
        if _norm(*gap) < STILL and self._backoff == before:
            return None
        k = 1.0 - math.exp(-dt / self.tau)
        new_look = (look[0] + gap[0] * k, look[1] + gap[1] * k, look[2] + gap[2] * k)
        if _norm(goal[0] - new_look[0], goal[1] - new_look[1], goal[2] - new_look[2]) < STILL:
            new_look = goal
        return new_look

    def update(self, target: Sequence[float] | np.ndarray | None, now: float) -> bool:
        """One step of the follow at wall time ``now`` (s); True if the camera was moved."""
        new_look = self._step(target, now)
        if new_look is None:
            return False
        self._move(new_look)
        self.sent += 1
        return True

    def glide(self, target: Sequence[float] | np.ndarray | None, now: float) -> bool:
        """Like :meth:`update`, but only the look-at point moves on (nothing is sent): the
        class's glide while each follower's camera is moved apart. True if it moved."""
        new_look = self._step(target, now)
        if new_look is None:
            return False
        self._look = new_look
        return True

    def jump(self, target: Sequence[float] | np.ndarray) -> None:
        """Centre the view on ``target`` at once (the first frame of a tab). A canvas narrower
        than the lessons' framing was made for (:data:`FRAMED_ASPECT`) gets the camera backed
        off along its offset, so the same width of the scene stays in view (at 800×700 the
        canvas beside the panel is 412 × 700 px: close up, icr's arrows and C left it)."""
        seen = self._read()
        if seen is None:
            return
        self._adopt_student_view(*seen)
        goal = _vec(target)
        if goal is None:
            return
        self._fit_canvas()
        self._move(goal)

    def _fit_canvas(self) -> None:
        """Back the camera off (or in again) by :func:`backoff` of the canvas's present aspect,
        relative to what was applied before: the canvas narrows once the panel docks beside
        it, after the first frame, and again when the window is resized. A student's own zoom
        is kept (it is in the offset; only the ratio is applied)."""
        wanted = backoff(_aspect(self.camera))
        if self._offset is None or abs(wanted / self._backoff - 1.0) < 0.05:
            return
        k = wanted / self._backoff
        self._backoff = wanted
        self._offset = (self._offset[0] * k, self._offset[1] * k, self._offset[2] * k)
