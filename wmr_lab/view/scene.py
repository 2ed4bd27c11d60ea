"""Scene-drawing helpers shared by every lesson: robot bodies, wheels, trails, arrows, ICR lines.

Each helper takes the scene object it is handed (a viser ``SceneApi``, per browser tab) and
returns handles; afterwards lessons only assign ``position``, ``wxyz``, ``points``, ``visible``
and ``text`` (creating nodes is the expensive case in viser, moving them is cheap). This module
does not import viser at module level, so lessons may import it and stay importable headless.

Scene conventions: +Z up, ground grid at z = 0, 1 scene unit = 1 m, world X/Y as in the physics.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

RGB = tuple[int, int, int]

BODY = (70, 110, 200)
WHEEL = (35, 35, 40)
SPOKE = (240, 190, 40)
TRAIL = (230, 120, 30)
ICR = (200, 30, 60)
AXLE_LINE = (120, 120, 130)
VELOCITY = (20, 160, 70)
SLIP = (220, 40, 200)
GHOST = (150, 150, 150)
OLD_TRAIL = (190, 190, 190)  # a trail from before the last parameter change


def _same_key(value: Any) -> Any:
    """A cheap, exact identity for an assigned value, or None when it cannot be compared."""
    if isinstance(value, np.ndarray):
        return (value.dtype.str, value.shape, value.tobytes())
    if isinstance(value, (bool, int, float, str)):
        return (type(value), value)
    if type(value) is tuple:  # poses: tuples of numbers (hashable); not tuples of arrays
        try:
            hash(value)
        except TypeError:
            return None
        return value
    return None


def _pose_messages() -> dict[str, Any]:
    """viser 1.1's pose message classes, for :func:`_set_pose_fast` (empty: use the setters)."""
    try:
        import viser
        from viser import _messages
    except ImportError:
        return {}
    if not viser.__version__.startswith("1.1."):
        return {}
    _install_fast_cast()
    _install_wire_memo()
    for cls, attr in (
        (_messages.SetPositionMessage, "position"),
        (_messages.SetOrientationMessage, "wxyz"),
    ):
        if "as_serializable_dict" not in cls.__dict__:  # once per process
            cls.as_serializable_dict = _pose_wire_dict(cls, attr)  # type: ignore[method-assign]
    return {"position": _messages.SetPositionMessage, "wxyz": _messages.SetOrientationMessage}


def _pose_wire_dict(cls: Any, attr: str) -> Callable[..., dict[str, Any]]:
    """A pose message's wire dict without viser's generic walk over the dataclass.

    viser 1.1 serialises every message by walking its fields against their type hints (about
    11 µs for a pose message, which carries a name, a tuple of floats and an owner); a running
    tab sends 5-10 of them per frame. This builds the same dict directly and hands anything
    that is not a plain tuple (a numpy array, a wrong length) to viser's own code.
    ``tests/test_view.py`` compares both on the same messages.
    """
    generic = cls.as_serializable_dict
    kind, n = cls.__name__, _POSE_MESSAGES[attr]

    def as_serializable_dict(self: Any, binary_buffers: Any = None) -> dict[str, Any]:
        value = getattr(self, attr)
        if type(value) is not tuple or len(value) != n:
            return generic(self, binary_buffers)
        return {
            "name": self.name,
            attr: tuple(map(float, value)),
            "owner": self.owner,
            "type": kind,
        }

    as_serializable_dict.generic = generic  # type: ignore[attr-defined]
    return as_serializable_dict


def _install_fast_cast() -> None:
    """viser 1.1's ``AssignablePropsBase._cast_value_recursive`` with its array hints built once.

    viser casts every assigned prop (a trail's points, a flag) by comparing the prop's hint with
    ``npt.NDArray[np.float16]``, ``[np.float32]``, ... each built anew by subscripting on every
    call: several µs per assignment, a few thousand assignments a second in a busy class. The
    replacement below makes the same decisions against hints built once; ``tests/test_view.py``
    runs both on the same hints and values."""
    import numpy.typing as npt
    from viser import _assignable_props_api as props_api

    cls = props_api.AssignablePropsBase
    original = cls.__dict__["_cast_value_recursive"]
    if getattr(original, "fast", False):
        return
    colors_to_uint8 = props_api.colors_to_uint8
    f16, f32, f64 = npt.NDArray[np.float16], npt.NDArray[np.float32], npt.NDArray[np.float64]
    u8 = npt.NDArray[np.uint8]
    casts = {f16: np.float16, f32: np.float32, f64: np.float64}

    def cast(self: Any, hint: Any, value: Any, prop_name: str) -> Any:
        try:
            dtype = casts.get(hint)
        except TypeError:  # an unhashable hint: viser's own code decides
            return original(self, hint, value, prop_name)
        if dtype is not None:
            return np.asarray(value).astype(dtype)
        if hint == u8 and "color" in prop_name:
            return colors_to_uint8(value)
        if isinstance(value, np.ndarray):
            return value
        if isinstance(value, tuple):  # tuple[T, ...] and the rest: viser's own code
            return original(self, hint, value, prop_name)
        return value

    cast.fast = True  # type: ignore[attr-defined]
    cast.original = original  # type: ignore[attr-defined]
    cls._cast_value_recursive = cast  # type: ignore[method-assign]


def _install_wire_memo() -> None:
    """viser 1.1 serialises a message once per window it rides in: for the class's broadcast
    scene that is once per follower (60 followers: 60 walks of the same dataclass against its
    type hints per message). A message is not changed once queued, so its wire dict is kept on
    it after the first walk and handed out again; only for messages that carried no numpy array
    (an array becomes a placeholder whose index depends on the window it rides in).
    ``tests/test_view.py`` checks both kinds against fresh walks."""
    from viser.infra import _messages as infra_messages

    cls = infra_messages.Message
    original = cls.__dict__["as_serializable_dict"]
    if getattr(original, "memo", False):
        return

    def as_serializable_dict(self: Any, binary_buffers: Any = None) -> dict[str, Any]:
        if binary_buffers is None:  # arrays inlined: another wire form, not kept
            return original(self, binary_buffers)
        kept = self.__dict__.get("_wmr_wire")
        if kept is not None:
            return kept
        n = len(binary_buffers)
        out = original(self, binary_buffers)
        if len(binary_buffers) == n:
            self.__dict__["_wmr_wire"] = out
        return out

    as_serializable_dict.memo = True  # type: ignore[attr-defined]
    as_serializable_dict.original = original  # type: ignore[attr-defined]
    cls.as_serializable_dict = as_serializable_dict  # type: ignore[method-assign]


_POSE_MESSAGES = {"position": 3, "wxyz": 4}  # prop -> length
_POSE_FAST: dict[str, Any] = {}  # filled on first use (importing viser is not free)


def _set_pose_fast(handle: Any, attr: str, value: Any) -> None:
    """``handle.position = value`` (or ``wxyz``) without viser's per-call ``np.allclose``.

    viser 1.1's pose setter casts the value, compares it with ``np.allclose`` (half of its
    36 µs), stores it in place and queues a Set*Message through the scene's owner-stamping
    queue. This does the same store and queue. Quiet has already dropped equal values, so the
    comparison is not needed. ``tests/test_view.py`` checks that both paths queue the same
    message and leave the same state, so a viser change that breaks this fails there.
    """
    impl = getattr(handle, "_impl", None)
    make = _POSE_FAST.get(attr)
    if impl is None or make is None:
        setattr(handle, attr, value)
        return
    cast = tuple(float(x) for x in value)
    if len(cast) != _POSE_MESSAGES[attr]:
        raise ValueError(f"{attr} needs {_POSE_MESSAGES[attr]} numbers, got {len(cast)}")
    getattr(impl, attr)[:] = cast
    impl.api._queue_scene_message(make(impl.name, cast))


class Quiet:
    """A scene handle that drops an assignment equal to the last one it passed on.

    viser checks every assignment itself, but that check (cast, then ``np.allclose``) costs
    about 20 µs, and a frame assigns 20-40 props per tab of which most (labels, markers,
    wheel offsets, paths) have not changed: the exact comparison here costs under 1 µs. Reads
    and method calls go to the handle. Only for props the server alone writes (a value the
    browser changes, such as a dragged gizmo, would make the cache stale).
    """

    __slots__ = ("_handle", "_last")

    def __init__(self, handle: Any) -> None:
        object.__setattr__(self, "_handle", handle)
        object.__setattr__(self, "_last", {})

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._handle, attr)

    def __setattr__(self, attr: str, value: Any) -> None:
        key = _same_key(value)
        last = self._last
        if key is not None and last.get(attr) == key:
            return
        if attr in _POSE_MESSAGES and _POSE_FAST:
            _set_pose_fast(self._handle, attr, value)
        else:
            setattr(self._handle, attr, value)
        if key is None:
            last.pop(attr, None)
        else:
            last[attr] = key


class QuietScene:
    """A tab's scene whose ``add_*`` methods return :class:`Quiet` handles."""

    def __init__(self, scene: Any) -> None:
        self._scene = scene
        self.nodes: dict[str, Quiet] = {}  # every node added through this scene, by name
        if not _POSE_FAST:
            _POSE_FAST.update(_pose_messages())

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._scene, name)
        if not (name.startswith("add_") and callable(attr)):
            return attr

        def add(*args: Any, **kwargs: Any) -> Quiet:
            handle = Quiet(attr(*args, **kwargs))
            node = kwargs.get("name", args[0] if args else None)
            if isinstance(node, str):
                self.nodes[node] = handle
            return handle

        return add

    def world_position(self, name: str) -> np.ndarray | None:
        """Where node ``name`` is in the world (its parents' poses applied), or None if absent.

        Plain float arithmetic: a tab asks for it every frame (``np.cross`` alone is ~50 µs)."""
        if name not in self.nodes:
            return None
        parts = name.strip("/").split("/")
        p = (0.0, 0.0, 0.0)
        for i in range(len(parts), 0, -1):  # innermost first: p ← R(q) p + t, up to the root
            h = self.nodes.get("/" + "/".join(parts[:i]))
            if h is None:
                continue
            x, y, z = _rotate(h.wxyz, p)
            tx, ty, tz = h.position
            p = (x + float(tx), y + float(ty), z + float(tz))
        return np.array(p)


def quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by ``yaw`` about +Z."""
    return (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


def _rotate(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """``v`` rotated by the unit quaternion ``q = (w, x, y, z)``: v + 2 u × (u × v + w v)."""
    w, ux, uy, uz = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v)
    cx = uy * vz - uz * vy + w * vx
    cy = uz * vx - ux * vz + w * vy
    cz = ux * vy - uy * vx + w * vz
    return (
        vx + 2.0 * (uy * cz - uz * cy),
        vy + 2.0 * (uz * cx - ux * cz),
        vz + 2.0 * (ux * cy - uy * cx),
    )


def quat_rotate(q: Sequence[float], v: np.ndarray) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``q = (w, x, y, z)``."""
    x, y, z = _rotate(q, [float(c) for c in np.asarray(v, dtype=float).reshape(3)])
    return np.array([x, y, z])


def quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a·b of quaternions (w, x, y, z): rotate by b, then by a."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_axis(axis: str, angle: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle`` about the body axis x, y or z."""
    c, s = math.cos(angle / 2), math.sin(angle / 2)
    return {"x": (c, s, 0.0, 0.0), "y": (c, 0.0, s, 0.0), "z": (c, 0.0, 0.0, s)}[axis]


def quat_from_matrix(
    m: Sequence[Sequence[float]] | np.ndarray,
) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a 3×3 rotation matrix (Shepperd's method: the largest of
    w², x², y², z² picks the branch, so no division by a small number); w ≥ 0."""
    r = np.asarray(m, dtype=float)
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    diag = (tr, r[0, 0], r[1, 1], r[2, 2])
    k = int(np.argmax(diag))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    sign = -1.0 if q[0] < 0 else 1.0
    w, x, y, z = (sign * float(c) for c in q)
    return (w, x, y, z)


_AXLE_ALONG_Y = quat_axis("x", math.pi / 2)  # cylinder height axis (+Z) onto the body y axis


@dataclass
class Wheel:
    """A wheel: a frame (steer about z, roll about its axle) holding a disc and a spoke."""

    frame: Any
    radius: float

    def set(self, x: float, y: float, steer: float, roll: float) -> None:
        self.frame.position = (x, y, self.radius)
        self.frame.wxyz = steer_roll_quat(steer, roll)


def steer_roll_quat(steer: float, roll: float) -> tuple[float, float, float, float]:
    """``quat_mul(quat_yaw(steer), quat_axis("y", roll))`` in closed form (every wheel, every
    frame): (c₁c₂, −s₁s₂, c₁s₂, s₁c₂) with c₁, s₁ of steer/2 and c₂, s₂ of roll/2."""
    c1, s1 = math.cos(0.5 * steer), math.sin(0.5 * steer)
    c2, s2 = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (c1 * c2, -s1 * s2, c1 * s2, s1 * c2)


GROUND_SECTION = 5.0  # m: the ground's darker lines; it is re-centred in steps of this


def ground_segments(size: float, spacing: float, skip: float | None = None) -> np.ndarray:
    """Grid lines in the XY plane, ``spacing`` apart over a ``size`` square centred on the
    origin, as (N, 2, 3) segments (lines on multiples of ``skip`` left out)."""
    half = size / 2
    ticks = np.arange(-half, half + 1e-9, spacing)
    if skip is not None:
        ticks = ticks[np.abs(np.round(ticks / skip) * skip - ticks) > 1e-9]
    n = len(ticks)
    seg = np.zeros((2 * n, 2, 3))
    seg[:n, :, 0] = ticks[:, None]
    seg[:n, 0, 1], seg[:n, 1, 1] = -half, half
    seg[n:, :, 1] = ticks[:, None]
    seg[n:, 0, 0], seg[n:, 1, 0] = -half, half
    return seg


def add_ground(scene: Any, size: float = 40.0, visible: bool = True) -> Any:
    """Ground grid in the XY plane: 1 m cells, darker lines every ``GROUND_SECTION`` m.

    Drawn as thin screen-space lines, not viser's grid: that is a shader evaluated at every pixel
    of the plane, and with the camera close to the ground it covered the whole canvas (under
    software WebGL the page drew 11 frames/s with it and 42 without). The grid is periodic, so
    moving it by whole sections (:func:`recentre_ground`) under a robot that drives far keeps
    the floor under it without any visible jump. A lesson with ground of its own
    (``GROUND = False``) gets it hidden.
    """
    frame = scene.add_frame(
        "/ground", show_axes=False, position=(0.0, 0.0, -0.001), visible=visible
    )
    minor = ground_segments(size, 1.0, skip=GROUND_SECTION)
    major = ground_segments(size, GROUND_SECTION)
    scene.add_line_segments(
        "/ground/cells", minor, colors=(196, 196, 202), thickness=1.0, thickness_units="screen"
    )
    scene.add_line_segments(
        "/ground/sections", major, colors=(135, 135, 148), thickness=1.5, thickness_units="screen"
    )
    return frame


def recentre_ground(ground: Any, target: Sequence[float] | np.ndarray) -> None:
    """Move the ground by whole sections so that it stays under ``target`` (the robot)."""
    x, y = (round(float(c) / GROUND_SECTION) * GROUND_SECTION for c in target[:2])
    ground.position = (x, y, -0.001)


def add_wheel(
    scene: Any,
    name: str,
    radius: float,
    width: float,
    color: RGB = WHEEL,
    spoke_color: RGB = SPOKE,
) -> Wheel:
    """A wheel whose axle is along the parent's y axis; the spoke makes rolling visible."""
    frame = scene.add_frame(name, show_axes=False)
    scene.add_cylinder(f"{name}/disc", radius=radius, height=width, color=color, wxyz=_AXLE_ALONG_Y)
    scene.add_box(
        f"{name}/spoke",
        dimensions=(1.9 * radius, width * 1.15, 0.22 * radius),
        color=spoke_color,
    )
    return Wheel(frame, radius)


def add_body(
    scene: Any, name: str, length: float, width: float, height: float, color: RGB = BODY, **kw: Any
) -> Any:
    return scene.add_box(name, dimensions=(length, width, height), color=color, **kw)


def set_pose(handle: Any, x: float, y: float, yaw: float, z: float = 0.0) -> None:
    handle.position = (float(x), float(y), float(z))
    handle.wxyz = quat_yaw(float(yaw))


def _segments_f32(xy: np.ndarray, z: float) -> np.ndarray:
    """(N, 2) points → (N-1, 2, 3) float32 segments at height z, as viser takes them (built in
    place: this runs per frame); one point gives one degenerate segment."""
    if len(xy) < 2:
        return polyline_segments(xy, z).astype(np.float32)
    seg = np.empty((len(xy) - 1, 2, 3), dtype=np.float32)
    seg[:, 0, :2] = xy[:-1]
    seg[:, 1, :2] = xy[1:]
    seg[:, :, 2] = z
    return seg


def polyline_segments(xy: np.ndarray, z: float = 0.01) -> np.ndarray:
    """(N, 2) points → (N-1, 2, 3) segments at height z (at least one degenerate segment)."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 2:
        p = xy[0] if len(xy) else np.zeros(2)
        xy = np.vstack([p, p])
    pts = np.column_stack([xy, np.full(len(xy), z)])
    return np.stack([pts[:-1], pts[1:]], axis=1)


def add_polyline(
    scene: Any, name: str, color: RGB = TRAIL, thickness: float = 3.0, z: float = 0.01
) -> Any:
    """A polyline (trail, reference path); update with ``set_polyline``."""
    return scene.add_line_segments(
        name,
        points=polyline_segments(np.zeros((2, 2)), z),
        colors=color,
        thickness=thickness,
        thickness_units="screen",
    )


def set_polyline(handle: Any, xy: np.ndarray, z: float = 0.01, max_points: int = 1500) -> None:
    xy = np.asarray(xy, dtype=float)
    if len(xy) > max_points:
        idx = np.linspace(0, len(xy) - 1, max_points).astype(int)
        xy = xy[idx]
    handle.points = _segments_f32(xy, z)


class Trail:
    """A long polyline drawn as a ring of fixed chunks, so that a frame sends only the newest.

    A trail re-sent whole every frame costs bytes in proportion to its length, per tab and per
    frame (1 200 points are 29 KB, 60 times a second). Here the trail is ``len(chunks)`` line
    nodes of at most ``chunk`` segments each: a finished chunk stays on the client untouched, and
    a frame re-sends only the live chunk (at most ``chunk`` segments). When every chunk is used,
    the oldest is reused, so the trail shows the last ``len(chunks) * chunk`` samples.

    The trail follows a recording (``runner.History``) by its sample count, so a new recording
    (reset), a recording restarted further on, or a jump longer than the live chunk redraws it
    from the points it is given. When the run's parameters change mid-run (the recording's
    parameter timeline grows), the trail so far turns grey (``OLD_TRAIL``) and the new part
    is drawn in the trail's colour, so the effect of the change stands out. ``wrap`` folds points onto the square [-wrap, wrap)²
    (a floor tile), and a segment longer than ``max_jump`` is not drawn (where a point wrapped).
    """

    def __init__(
        self,
        chunks: Sequence[Any],
        chunk: int,
        z: float = 0.01,
        wrap: float | None = None,
        max_jump: float | None = None,
        color: RGB | None = None,
    ) -> None:
        if chunk < 1 or len(chunks) < 2:
            raise ValueError("a trail needs at least 2 chunks of at least 1 segment")
        self.chunks = list(chunks)
        self.chunk = chunk
        self.z = z
        self.wrap = wrap
        self.max_jump = max_jump
        self._source: Any = None
        self._first = 0  # sample number of the live chunk's first point
        self._end = 0  # one past the last sample drawn
        self._live = 0  # index of the live chunk
        self._dirty: set[int] = set()  # chunks that hold points
        self.color = color  # None: never grey (the colour is not known)
        self._grey: set[int] = set()  # chunks drawn grey (from before a parameter change)
        self._change = 0.0  # time of the last parameter change seen

    @property
    def capacity(self) -> int:
        """Samples shown at most (older ones are dropped chunk by chunk)."""
        return (len(self.chunks) - 1) * self.chunk + 1

    def update(self, history: Any, xy: np.ndarray) -> None:
        """Draw ``xy``, the last ``len(xy)`` samples of ``history`` (its ``count`` so far)."""
        end = int(history.count)
        n = len(xy)
        start = end - n
        if n == 0:
            return
        if history is not self._source or end < self._end or start > self._first:
            self._restart(history, max(start, end - self.capacity))
            self._change = self._last_change(history)
        if end == self._end:
            return
        change = self._last_change(history)
        if change > self._change and self.color is not None:
            self._change = change  # parameters changed: what is drawn so far turns grey
            # the new part starts in a fresh chunk, joined on; while a slider is dragged the
            # live chunk holds only points since the last change, so it stays and stays coloured
            rotate = self._end - self._first >= 3
            for i in self._dirty - self._grey:
                if rotate or i != self._live:
                    self.chunks[i].colors = np.array(OLD_TRAIL, dtype=np.uint8)
                    self._grey.add(i)
            if rotate:
                self._first = self._end - 1
                self._live = (self._live + 1) % len(self.chunks)
        k = self.chunk
        while end - self._first > k + 1:  # the live chunk is full: freeze it, open the next
            if self._end < self._first + k + 1:  # not yet sent with all its points
                self._send(self._live, xy, self._first, self._first + k + 1, start)
            self._first += k
            self._live = (self._live + 1) % len(self.chunks)
        self._send(self._live, xy, self._first, end, start)
        self._end = end

    @staticmethod
    def _last_change(history: Any) -> float:
        changes = getattr(history, "param_changes", None)
        return float(changes[-1][0]) if changes and len(changes) > 1 else 0.0

    def _restart(self, source: Any, first: int) -> None:
        empty = polyline_segments(np.zeros((1, 2)), self.z).astype(np.float32)
        for i in self._dirty:
            self.chunks[i].points = empty
        for i in self._grey:
            self.chunks[i].colors = np.array(self.color, dtype=np.uint8)
        self._dirty.clear()
        self._grey.clear()
        self._source = source
        self._first = self._end = first
        self._live = 0

    def _send(self, i: int, xy: np.ndarray, a: int, b: int, start: int) -> None:
        pts = xy[a - start : b - start, :2]
        if self.wrap is not None:
            pts = (pts + self.wrap) % (2 * self.wrap) - self.wrap
        seg = _segments_f32(pts, self.z)
        if self.max_jump is not None:
            d = seg[:, 1, :2] - seg[:, 0, :2]
            jump = np.einsum("ij,ij->i", d, d) > self.max_jump**2
            seg[jump, 1] = seg[jump, 0]
        if i in self._grey:  # a grey chunk reused for new points
            self.chunks[i].colors = np.array(self.color, dtype=np.uint8)
            self._grey.discard(i)
        self.chunks[i].points = seg
        self._dirty.add(i)


def add_trail(
    scene: Any,
    name: str,
    color: RGB = TRAIL,
    thickness: float = 3.0,
    z: float = 0.01,
    chunks: int = 32,
    chunk: int = 128,
    wrap: float | None = None,
    max_jump: float | None = None,
) -> Trail:
    """A trail of recorded positions (``name/0`` … ``name/{chunks-1}``); see :class:`Trail`."""
    scene.add_frame(name, show_axes=False)
    nodes = [add_polyline(scene, f"{name}/{i}", color, thickness, z) for i in range(chunks)]
    return Trail(nodes, chunk, z, wrap, max_jump, color)


def add_segments(
    scene: Any, name: str, n: int, color: RGB = AXLE_LINE, thickness: float = 2.0
) -> Any:
    """``n`` independent line segments (axle lines, construction lines)."""
    return scene.add_line_segments(
        name,
        points=np.zeros((n, 2, 3), dtype=np.float32),
        colors=color,
        thickness=thickness,
        thickness_units="screen",
    )


def set_segments(handle: Any, segments: np.ndarray, z: float = 0.02) -> None:
    seg = np.asarray(segments, dtype=float)
    if seg.shape[-1] == 2:
        out = np.empty(seg.shape[:-1] + (3,), dtype=np.float32)
        out[..., :2] = seg
        out[..., 2] = z
        handle.points = out
    else:
        handle.points = seg.astype(np.float32)


def add_arrows(scene: Any, name: str, n: int, color: RGB = VELOCITY, radius: float = 0.02) -> Any:
    """``n`` arrows; set with ``set_arrows(handle, starts, vectors)``."""
    pts = np.zeros((n, 2, 3), dtype=np.float32)
    pts[:, 1, 0] = 1e-3
    return scene.add_arrows(
        name,
        points=pts,
        colors=color,
        shaft_radius=radius,
        head_radius=2.2 * radius,
        head_length=5 * radius,
    )


def set_arrows(handle: Any, starts: np.ndarray, vectors: np.ndarray, z: float = 0.05) -> None:
    s = np.asarray(starts, dtype=float).reshape(-1, 2)
    v = np.array(vectors, dtype=float).reshape(-1, 2)  # a copy
    # a zero-length arrow renders oddly; keep a tiny length along x
    v[np.einsum("ij,ij->i", v, v) < 1e-12] = (1e-4, 0.0)
    pts = np.empty((len(s), 2, 3), dtype=np.float32)
    pts[:, 0, :2] = s
    pts[:, 1, :2] = s + v
    pts[:, :, 2] = z
    handle.points = pts


def add_marker(scene: Any, name: str, color: RGB = ICR, radius: float = 0.08) -> Any:
    return scene.add_icosphere(name, radius=radius, color=color, subdivisions=2)


def add_label(scene: Any, name: str, text: str, position: Sequence[float] = (0, 0, 0.3)) -> Any:
    return scene.add_label(name, text=text, position=tuple(position))


@functools.lru_cache(maxsize=8)
def _unit_circle(n: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * math.pi, n)
    out = np.column_stack([np.cos(a), np.sin(a)])
    out.setflags(write=False)
    return out


def circle_points(cx: float, cy: float, radius: float, n: int = 96) -> np.ndarray:
    return radius * _unit_circle(n) + (cx, cy)


def axle_segment(
    p0: np.ndarray, u: np.ndarray, c: np.ndarray | None, half: float = 4.0
) -> np.ndarray:
    """A construction line through ``p0`` along unit ``u`` that reaches 1 m past the ICR ``c``
    (the foot of ``c`` on the line), or ``half`` metres each way when there is no ICR."""
    if c is None:
        return np.array([p0 - half * u, p0 + half * u])
    t = float(np.dot(c - p0, u))
    lo, hi = min(t, 0.0) - 1.0, max(t, 0.0) + 1.0
    return np.array([p0 + lo * u, p0 + hi * u])


def clamp_far(xy: Sequence[float] | None, limit: float = 200.0) -> tuple[float, float] | None:
    """A finite point, or None when it is farther than ``limit`` (an ICR at infinity)."""
    if xy is None:
        return None
    x, y = float(xy[0]), float(xy[1])
    if not (math.isfinite(x) and math.isfinite(y)) or math.hypot(x, y) > limit:
        return None
    return (x, y)


def heading_unit(a: float | np.ndarray) -> np.ndarray:
    """The unit vector (cos a, sin a) of a heading angle: shape (2,), or (N, 2) for N angles."""
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def heading_normal(a: float | np.ndarray) -> np.ndarray:
    """(−sin a, cos a): the heading turned a quarter turn left, the direction of a wheel's axle
    line; shape (2,), or (N, 2) for N angles."""
    return np.stack([-np.sin(a), np.cos(a)], axis=-1)


def rect_segments(x0: float, x1: float, half: float) -> np.ndarray:
    """The outline of the rectangle [x0, x1] × [−half, half] as 4 segments, shape (4, 2, 2)."""
    c = [(x0, -half), (x1, -half), (x1, half), (x0, half)]
    return np.array([[c[i], c[(i + 1) % 4]] for i in range(4)], dtype=float)


def add_vehicle(
    scene: Any,
    wheels: Sequence[str],
    wheel_radius: float,
    wheel_width: float,
    chassis: int,
    name: str = "/robot",
    color: RGB = BODY,
    thickness: float = 6.0,
) -> dict[str, Any]:
    """A vehicle drawn in its body frame: the frame ``name`` ("robot": move it with
    :func:`set_pose`), ``chassis`` line segments ("chassis") and one wheel per name in
    ``wheels`` ("wheels": name → :class:`Wheel`), as a dict of handles a lesson adds to."""
    return {
        "robot": scene.add_frame(name, show_axes=False),
        "chassis": add_segments(scene, f"{name}/chassis", chassis, color, thickness),
        "wheels": {
            k: add_wheel(scene, f"{name}/wheel_{k}", wheel_radius, wheel_width) for k in wheels
        },
    }


def draw_vehicle(
    h: dict[str, Any],
    pose: Sequence[float],
    wheels: Iterable[Sequence[Any]],
    model: Any,
    construction: Callable[[], None],
    history: Any = None,
) -> None:
    """One frame of a vehicle from :func:`add_vehicle` whose construction lines are drawn in its
    body frame: move the frame to ``pose`` (x, y, ψ) and each wheel (rows ``(name, x, y, steer,
    roll)`` in the body frame), extend the trail ``h["trail"]`` by the recorded (x, y) columns of
    ``history``, and call ``construction()`` only when ``model`` (what the parameters fix) is not
    the one it was last called for: the construction changes only with a parameter."""
    set_pose(h["robot"], pose[0], pose[1], pose[2])
    for k, x, y, steer, roll in wheels:
        h["wheels"][k].set(float(x), float(y), float(steer), float(roll))
    if h.get("drawn_for") is not model:
        h["drawn_for"] = model
        construction()
    if history is not None and len(history) >= 1:
        h["trail"].update(history, history.states[:, :2])


@dataclass
class IcrMarks:
    """An ICR drawn as a sphere ``marker`` resting on the ground, its ``label`` above it and,
    optionally, the ``circle`` about it through the origin of the frame they are drawn in (in a
    body frame: the circle the body's origin drives on)."""

    marker: Any
    label: Any
    circle: Any | None
    radius: float
    label_z: float

    def show(self, c: Sequence[float] | np.ndarray | None) -> None:
        """Put the ICR at the point ``c`` of the frame, or hide it (None: no ICR)."""
        self.marker.visible = self.label.visible = c is not None
        if self.circle is not None:
            self.circle.visible = c is not None
        if c is None:
            return
        x, y = float(c[0]), float(c[1])
        self.marker.position = (x, y, self.radius)
        self.label.position = (x, y, self.label_z)
        if self.circle is not None:
            set_polyline(self.circle, circle_points(x, y, math.hypot(x, y), 120), z=0.005)


def add_icr(
    scene: Any,
    name: str,
    text: str = "C",
    radius: float = 0.09,
    label_z: float = 0.35,
    color: RGB = ICR,
    circle: bool = True,
) -> IcrMarks:
    """An ICR: the sphere ``name``, the label ``{name}_label`` saying ``text`` and, if
    ``circle``, the circle ``{name}_circle``; move them with :meth:`IcrMarks.show`."""
    ring = add_polyline(scene, f"{name}_circle", color, 1.5, 0.005) if circle else None
    marker = add_marker(scene, name, color, radius)
    label = add_label(scene, f"{name}_label", text, (0.0, 0.0, label_z))
    return IcrMarks(marker, label, ring, radius, label_z)


def add_icr_marks(
    scene: Any, name: str, radius: float, label_z: float, axle_thickness: float = 2.0
) -> dict[str, Any]:
    """A vehicle's ICR construction under ``name``: 3 axle lines (handle "axles") and the ICR C
    with its circle (:func:`add_icr`: handle "icr"; its marker and label also as "marker" and
    "label")."""
    axles = add_segments(scene, f"{name}/axle_lines", 3, thickness=axle_thickness)
    icr = add_icr(scene, f"{name}/C", "C", radius, label_z)
    return {"axles": axles, "icr": icr, "marker": icr.marker, "label": icr.label}
