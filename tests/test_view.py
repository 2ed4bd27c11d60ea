"""The chunked trail (view.Trail): what it draws equals the recorded path, and a frame sends
only the live chunk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_lab.lab.runner import History
from wmr_lab.view import scene as v


class Node:
    """A line-segments handle stand-in that records what was sent."""

    def __init__(self) -> None:
        self.points = np.zeros((1, 2, 3), dtype=np.float32)
        self.sent: list[int] = []

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)
        if name == "points" and hasattr(self, "sent"):
            self.sent.append(len(value))


def drawn_segments(trail: v.Trail) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    out = []
    for node in trail.chunks:
        for a, b in np.asarray(node.points, dtype=float)[:, :, :2]:
            if not np.allclose(a, b):
                out.append((tuple(a), tuple(b)))
    return out


def record(h: History, path: np.ndarray, k: int) -> None:
    for _ in range(k):
        i = h.count
        h.append(float(i), np.array([path[i, 0], path[i, 1]]), {})


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_trail_draws_the_recorded_path_and_sends_only_the_live_chunk(seed):
    rng = np.random.default_rng(seed)
    chunks, chunk = 6, 10
    path = np.cumsum(rng.normal(size=(5000, 2)), axis=0)  # distinct points: segments identify
    index = {tuple(np.float32(p)): i for i, p in enumerate(path)}
    trail = v.Trail([Node() for _ in range(chunks)], chunk)
    h = History(40, 2, ())  # smaller than the trail's capacity (51 samples)
    drawn_total = 0
    since = 0  # a lesson may draw only the samples since a restart; that point only moves on
    for _ in range(300):
        op = rng.random()
        if op < 0.05:
            h = History(40, 2, ())  # a reset: a new recording
            since = 0
        k = int(rng.choice([0, 1, 1, 1, 2, 3, 9, 15, 60]))
        record(h, path, k)
        if len(h) == 0:
            continue
        for node in trail.chunks:
            node.sent.clear()
        steady = op >= 0.05
        if rng.random() < 0.1:
            since = int(rng.integers(since, h.count))
            steady = False
        tail = h.states[max(0, since - (h.count - len(h))) :]
        trail.update(h, tail)
        segs = drawn_segments(trail)
        starts = sorted(index[tuple(np.float32(a))] for a, _ in segs)
        # every drawn segment joins two consecutive samples ...
        for a, b in segs:
            assert index[tuple(np.float32(b))] == index[tuple(np.float32(a))] + 1
        # ... they are one unbroken run that ends at the newest sample ...
        if len(tail) >= 2:
            assert starts == list(range(starts[0], starts[0] + len(starts)))
            assert starts[-1] == h.count - 2
            # ... which holds the tail it was given, up to the capacity
            assert len(starts) >= min(len(tail), (chunks - 2) * chunk + 1) - 1
            assert len(starts) <= chunks * chunk
        sent = sum(sum(node.sent) for node in trail.chunks)
        if k == 1 and steady:
            assert sent <= chunk, "a one-sample frame sent more than the live chunk"
        drawn_total += sent
    assert drawn_total > 0


def test_trail_steady_state_bytes_do_not_grow_with_length():
    trail = v.Trail([Node() for _ in range(32)], 128)
    h = History(4000, 2, ())
    path = np.column_stack([np.linspace(0, 40, 10000), np.sin(np.linspace(0, 40, 10000))])
    record(h, path, 1)
    per_frame = []
    for _ in range(3000):
        record(h, path, 1)
        for node in trail.chunks:
            node.sent.clear()
        trail.update(h, h.states)
        per_frame.append(sum(sum(node.sent) for node in trail.chunks))
    # a whole-polyline resend would send len(history) - 1 segments: up to 2999 here
    assert max(per_frame) <= 128
    assert np.mean(per_frame) < 70


def test_trail_wraps_onto_the_tile_and_breaks_at_the_fold():
    trail = v.Trail([Node() for _ in range(10)], 16, wrap=1.25, max_jump=0.5)
    h = History(400, 2, ())
    x = np.linspace(0.0, 6.0, 120)  # crosses the tile edge at 1.25 and 3.75
    record(h, np.column_stack([x, 0.3 * x]), 120)
    trail.update(h, h.states)
    pts = np.concatenate([np.asarray(n.points, dtype=float) for n in trail.chunks])
    assert np.all(pts[:, :, :2] >= -1.25) and np.all(pts[:, :, :2] < 1.25)
    lengths = np.linalg.norm(pts[:, 1, :2] - pts[:, 0, :2], axis=1)
    assert lengths.max() < 0.5  # the fold is not drawn as a line across the tile
    assert (lengths > 0).sum() >= 119 - 4  # all other steps are drawn


def test_trail_needs_two_chunks():
    with pytest.raises(ValueError, match="at least 2 chunks"):
        v.Trail([Node()], 10)


class Recording:
    """A handle that records the assignments that reach it."""

    def __init__(self) -> None:
        object.__setattr__(self, "got", [])

    def __setattr__(self, name, value):
        self.got.append((name, value))


def test_quiet_passes_changes_and_drops_repeats():
    h = Recording()
    q = v.Quiet(h)
    q.visible = True
    q.visible = True
    q.text = "C"
    q.text = "C"
    q.points = np.zeros((2, 2, 3), np.float32)
    q.points = np.zeros((2, 2, 3), np.float32)  # equal content: dropped
    q.points = np.ones((2, 2, 3), np.float32)
    q.points = np.ones((3, 2, 3), np.float32)  # new shape: passed
    q.visible = False
    q.color = [1, 2, 3]  # not comparable cheaply: always passed
    q.color = [1, 2, 3]
    names = [n for n, _ in h.got]
    assert names == ["visible", "text", "points", "points", "points", "visible", "color", "color"]


def test_pose_fast_path_queues_what_the_viser_setter_queues():
    """_set_pose_fast reads viser 1.1 internals: it must leave the same state and queue the same
    message as the public setter (a viser change that breaks this fails here)."""
    import contextlib
    import io

    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = v.QuietScene(server.scene)
        assert v._POSE_FAST, "the fast path is off for this viser version"
        fast = scene.add_box("/fast", dimensions=(1, 1, 1))
        slow = server.scene.add_box("/slow", dimensions=(1, 1, 1))
        buffer = server._websock_server.get_message_buffer()

        def last_message():
            return buffer.message_from_id[buffer.message_counter - 1]

        for attr, value in (("position", (0.3, -1.25, 0.5)), ("wxyz", v.quat_yaw(0.7))):
            setattr(slow, attr, value)
            want = last_message()
            setattr(fast, attr, value)
            got = last_message()
            assert type(got) is type(want)
            assert got.name == "/fast" and want.name == "/slow"
            assert getattr(got, attr) == getattr(want, attr) == tuple(value)
            assert got.owner == want.owner
            assert np.array_equal(getattr(fast, attr), getattr(slow, attr))
        with pytest.raises(ValueError, match="needs 3 numbers"):
            fast.position = (1.0, 2.0)
    finally:
        server.stop()


def test_pose_messages_go_on_the_wire_as_viser_would_send_them():
    """The pose messages' own serialiser (viser 1.1's generic walk replaced for speed) gives
    the same dict as viser's code, numpy scalars included, and leaves odd values to viser."""
    from viser import _messages

    v.QuietScene(_NoScene())  # installs it
    cases = [
        (_messages.SetPositionMessage, "position", (0.3, -1.25, 0.5)),
        (_messages.SetPositionMessage, "position", (np.float32(1.5), np.float64(-2.0), 3)),
        (_messages.SetOrientationMessage, "wxyz", v.quat_yaw(0.7)),
        (_messages.SetOrientationMessage, "wxyz", (np.float64(1.0), 0, 0, np.float32(0.0))),
        (_messages.SetPositionMessage, "position", np.array([1.0, 2.0, 3.0])),  # not a tuple
    ]
    for cls, attr, value in cases:
        fast = cls.as_serializable_dict
        assert hasattr(fast, "generic"), f"{cls.__name__} still uses viser's generic serialiser"
        msg = cls("/robot/wheel", value)
        msg.owner = "client-7"
        got_buffers: list = []
        want_buffers: list = []
        got = fast(msg, got_buffers)
        want = fast.generic(msg, want_buffers)
        assert repr(got) == repr(want)  # the same keys, values and value types
        assert attr in got and got["type"] == cls.__name__
        assert [bytes(b) for b in got_buffers] == [bytes(b) for b in want_buffers]


class _NoScene:
    """Enough of a scene for QuietScene's constructor."""


# --- the quaternion helpers against scipy's Rotation (scipy writes (x, y, z, w)) ---------------
def _scipy_wxyz(rot) -> np.ndarray:
    x, y, z, w = rot.as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def _same_rotation(q: tuple[float, float, float, float], ref: np.ndarray) -> bool:
    q = np.asarray(q)
    return bool(np.allclose(q, ref, atol=1e-12) or np.allclose(q, -ref, atol=1e-12))


@pytest.mark.parametrize("angle", [-2.9, -0.7, 0.0, 0.3, 1.9, 3.1])
def test_quaternion_helpers_match_scipy(angle: float) -> None:
    from scipy.spatial.transform import Rotation

    assert _same_rotation(v.quat_yaw(angle), _scipy_wxyz(Rotation.from_euler("z", angle)))
    for axis in "xyz":
        ref = _scipy_wxyz(Rotation.from_euler(axis, angle))
        assert _same_rotation(v.quat_axis(axis, angle), ref)
    a, b = Rotation.from_euler("zyx", [angle, 0.4, -1.1]), Rotation.from_rotvec([0.2, -0.5, 0.9])
    qa, qb = _scipy_wxyz(a), _scipy_wxyz(b)
    assert _same_rotation(v.quat_mul(tuple(qa), tuple(qb)), _scipy_wxyz(a * b))


def test_quat_from_matrix_matches_scipy_on_every_branch() -> None:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    rots = [Rotation.from_rotvec(r) for r in rng.normal(size=(200, 3))]
    # near-half-turns about each axis exercise the x, y and z branches (w ≈ 0)
    rots += [Rotation.from_rotvec(np.pi * 0.999 * np.eye(3)[k]) for k in range(3)]
    for rot in rots:
        q = v.quat_from_matrix(rot.as_matrix())
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12
        assert _same_rotation(q, _scipy_wxyz(rot))


def test_heading_unit_and_normal_for_one_angle_and_for_many():
    assert v.heading_unit(0.0) == pytest.approx([1.0, 0.0])
    assert v.heading_normal(0.0) == pytest.approx([0.0, 1.0])
    a = np.array([0.3, -1.2, 2.9])
    u, n = v.heading_unit(a), v.heading_normal(a)
    assert u.shape == n.shape == (3, 2)
    assert np.einsum("ij,ij->i", u, n) == pytest.approx(np.zeros(3), abs=1e-15)  # ⟂
    assert u[:, 0] * n[:, 1] - u[:, 1] * n[:, 0] == pytest.approx(np.ones(3))  # n is u turned left
    assert v.heading_unit(a[1]) == pytest.approx(u[1])


def test_rect_segments_outline_a_closed_rectangle():
    seg = v.rect_segments(-0.5, 2.0, 0.4)
    assert seg.shape == (4, 2, 2)
    assert np.array_equal(
        seg[:, 1], np.roll(seg[:, 0], -1, axis=0)
    )  # each ends where the next starts
    assert {tuple(p) for p in seg[:, 0]} == {(-0.5, -0.4), (2.0, -0.4), (2.0, 0.4), (-0.5, 0.4)}


def test_add_vehicle_and_draw_vehicle_redraw_the_construction_only_for_a_new_model(fake_scene):
    rec = fake_scene()
    h = v.add_vehicle(rec, ("a", "b"), 0.2, 0.1, chassis=3, name="/car")
    h["trail"] = v.Trail([Node() for _ in range(2)], 4)
    names = {name for _, name in rec.adds}
    assert {"/car", "/car/chassis", "/car/wheel_a", "/car/wheel_b"} <= names
    assert ("add_line_segments", "/car/chassis") in rec.adds
    calls = []
    history = History(10, 2, ())
    for i in range(3):
        history.append(float(i), np.array([float(i), 0.0]), {})
    model = object()
    wheels = [("a", 1.0, 0.5, 0.1, 2.0), ("b", 1.0, -0.5, 0.0, 2.5)]
    for _ in range(2):
        v.draw_vehicle(h, (1.0, 2.0, math.pi), wheels, model, lambda: calls.append(1), history)
    assert calls == [1]  # the same model: drawn once
    v.draw_vehicle(h, (1.0, 2.0, 0.0), wheels, object(), lambda: calls.append(2), None)
    assert calls == [1, 2]
    assert h["robot"].position == (1.0, 2.0, 0.0)
    assert h["wheels"]["a"].frame.position == (1.0, 0.5, 0.2)
    assert len(drawn_segments(h["trail"])) == 2  # the 3 recorded points


def test_icr_marks_show_and_hide_marker_label_and_circle(fake_scene):
    rec = fake_scene()
    h = v.add_icr_marks(rec, "/car/icr", radius=0.1, label_z=0.4)
    assert {"/car/icr/axle_lines", "/car/icr/C", "/car/icr/C_label"} <= {n for _, n in rec.adds}
    marks = h["icr"]
    assert h["marker"] is marks.marker and h["label"] is marks.label
    marks.show((0.0, -3.0))
    assert marks.marker.visible and marks.label.visible and marks.circle.visible
    assert marks.marker.position == (0.0, -3.0, 0.1)
    assert marks.label.position == (0.0, -3.0, 0.4)
    ring = np.asarray(marks.circle.points, dtype=float)[:, 0, :2]
    assert np.hypot(ring[:, 0], ring[:, 1] + 3.0) == pytest.approx(np.full(len(ring), 3.0))
    marks.show(None)
    assert not (marks.marker.visible or marks.label.visible or marks.circle.visible)
    bare = v.add_icr(rec, "/c1", "C₁", 0.2, 1.3, circle=False)  # no circle: marker and label
    bare.show(np.array([2.0, 1.0]))
    assert bare.circle is None and bare.label.position == (2.0, 1.0, 1.3)


def test_a_parameter_change_greys_the_trail_so_far_and_keeps_the_new_part_coloured():
    from wmr_lab.lab import registry

    params = registry.get("icr").defaults()
    trail = v.Trail([Node() for _ in range(8)], 16, color=v.TRAIL)
    h = History(400, 2, ())
    path = np.column_stack([np.linspace(0, 4, 400), np.zeros(400)])
    h.note_params(0.0, params)
    record(h, path, 40)
    trail.update(h, h.states)
    assert all(tuple(getattr(n, "colors", v.TRAIL)) == v.TRAIL for n in trail.chunks)
    h.note_params(40.0, params.replace(steer=0.3))  # the student moves a slider mid-run
    record(h, path, 30)
    trail.update(h, h.states)
    grey = [n for n in trail.chunks if tuple(getattr(n, "colors", ())) == v.OLD_TRAIL]
    assert all(np.asarray(n.colors).dtype == np.uint8 for n in grey)  # as viser takes colours
    old = {tuple(np.float32(p)) for p in path[:40]}
    grey_pts = {tuple(p) for n in grey for p in np.asarray(n.points)[:, :, :2].reshape(-1, 2)}
    assert grey and grey_pts <= old | {tuple(np.float32(path[39]))}
    # the new part (samples 39..69) is drawn, whole, in the trail's colour
    coloured = [n for n in trail.chunks if n not in grey]
    new_segs = {tuple(a) for n in coloured for a, b in np.asarray(n.points)[:, :, :2]}
    assert {tuple(np.float32(p)) for p in path[39:69]} <= new_segs
    # a restart (new recording) brings the colour back on every chunk
    h2 = History(400, 2, ())
    record(h2, path, 5)
    trail.update(h2, h2.states)
    assert all(tuple(getattr(n, "colors", v.TRAIL)) == v.TRAIL for n in trail.chunks)


def test_world_position_composes_the_parents_poses():
    class FakeScene:
        def add_frame(self, name, **kw):
            return type("H", (), {"position": (0.0, 0.0, 0.0), "wxyz": (1.0, 0.0, 0.0, 0.0)})()

    scene = v.QuietScene(FakeScene())
    parent = scene.add_frame("/robot")
    child = scene.add_frame("/robot/mast")
    parent.position, parent.wxyz = (2.0, -1.0, 0.0), v.quat_yaw(math.pi / 2)
    child.position = (0.5, 0.0, 0.3)
    # the mast sits 0.5 m ahead of a robot that faces +y: at (2, -0.5, 0.3)
    assert np.allclose(scene.world_position("/robot/mast"), (2.0, -0.5, 0.3))
    assert np.allclose(scene.world_position("/robot"), (2.0, -1.0, 0.0))
    assert scene.world_position("/nothing") is None


def test_trail_greying_goes_through_real_viser_handles():
    """The colours a trail assigns are ones viser accepts (it casts them as uint8 arrays)."""
    import viser

    from wmr_lab.lab import registry

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        trail = v.add_trail(v.QuietScene(server.scene), "/t", chunks=4, chunk=8)
        params = registry.get("icr").defaults()
        h = History(100, 2, ())
        h.note_params(0.0, params)
        path = np.column_stack([np.linspace(0, 1, 100), np.zeros(100)])
        record(h, path, 20)
        trail.update(h, h.states)
        h.note_params(20.0, params.replace(speed=0.5))
        record(h, path, 10)
        trail.update(h, h.states)  # raised inside viser before the colours were arrays
        assert any(tuple(c.colors) == v.OLD_TRAIL for c in trail.chunks)
    finally:
        server.stop()


def test_the_wheel_quaternion_is_the_product_it_replaces():
    rng = np.random.default_rng(3)
    for steer, roll in rng.uniform(-7.0, 7.0, size=(50, 2)):
        want = v.quat_mul(v.quat_yaw(steer), v.quat_axis("y", roll))
        assert v.steer_roll_quat(steer, roll) == pytest.approx(want, abs=1e-15)


def test_the_fast_prop_cast_decides_as_vipers_own():
    """The cast installed for viser 1.1 gives what viser's own ``_cast_value_recursive`` gives
    (value and dtype) for the hints its props use, and falls back to it for tuples."""
    from typing import Literal, Optional

    import numpy.typing as npt
    from viser import _assignable_props_api as props_api

    v._pose_messages()  # installs it
    cast = props_api.AssignablePropsBase.__dict__["_cast_value_recursive"]
    assert getattr(cast, "fast", False)
    original = cast.original
    pts = np.arange(12.0).reshape(2, 2, 3)
    cases = [
        (npt.NDArray[np.float32], pts, "points"),
        (npt.NDArray[np.float32], pts.tolist(), "points"),
        (npt.NDArray[np.float16], pts, "points"),
        (npt.NDArray[np.float64], pts.astype(np.float32), "points"),
        (npt.NDArray[np.uint8], np.array([255, 10, 0]), "colors"),
        (npt.NDArray[np.uint8], np.array([[0.5, 0.2, 1.0]]), "colors"),
        (npt.NDArray[np.uint8], np.array([1, 2, 3], dtype=np.uint8), "indices"),
        (tuple[float, ...], (1, 2.5), "position"),
        (tuple[npt.NDArray[np.float32], ...], (pts, pts), "frames"),
        (Optional[float], 0.25, "thickness"),  # noqa: UP045 (viser's hints are typing.Optional)
        (Literal["screen", "world"], "screen", "thickness_units"),
        (bool, True, "visible"),
        (float, np.float64(3.0), "radius"),
    ]
    fast_handle = type("Fast", (), {"_cast_value_recursive": cast})()
    viser_handle = type("Viser", (), {"_cast_value_recursive": original})()
    for hint, value, name in cases:
        got = fast_handle._cast_value_recursive(hint, value, name)
        want = viser_handle._cast_value_recursive(hint, value, name)
        if isinstance(want, tuple):
            assert type(got) is tuple and len(got) == len(want)
            for g, w in zip(got, want, strict=True):
                assert np.array_equal(g, w) and np.asarray(g).dtype == np.asarray(w).dtype
        elif isinstance(want, np.ndarray):
            assert isinstance(got, np.ndarray) and got.dtype == want.dtype, (hint, name)
            assert np.array_equal(got, want)
        else:
            assert got == want and type(got) is type(want), (hint, name)


def test_a_messages_wire_dict_is_kept_only_without_arrays():
    """The kept wire dict (see scene._install_wire_memo) is what a fresh walk gives; a message
    carrying an array is walked again each time, its placeholder indexing the window's own
    buffer list."""
    from viser import _messages as vm
    from viser.infra import _messages as infra_messages

    v._pose_messages()  # installs it
    walk = infra_messages.Message.__dict__["as_serializable_dict"].original
    plain = vm.SceneNodeUpdateMessage(name="/a", updates={"visible": True, "thickness": 2.5})
    first, again = plain.as_serializable_dict([]), plain.as_serializable_dict([])
    assert first is again and first == walk(plain, [])
    pts = np.ones((1, 2, 3), dtype=np.float32)
    arr = vm.SceneNodeUpdateMessage(name="/b", updates={"points": pts})
    buffers: list = [memoryview(b"x")]  # a window where another message put a buffer first
    out = arr.as_serializable_dict(buffers)
    assert out["updates"]["points"]["__binary_index"] == 1 and len(buffers) == 2
    out2 = arr.as_serializable_dict([])
    assert out2["updates"]["points"]["__binary_index"] == 0
    assert arr.as_serializable_dict() == walk(arr)  # the inline form is never kept
