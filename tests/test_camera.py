"""The camera that follows the robot (serve.camera.FollowCamera), against a stand-in camera."""

from __future__ import annotations

import numpy as np

from wmr_lab.serve.camera import FollowCamera


class Camera:
    def __init__(self, position, look_at) -> None:
        self.position = np.array(position, dtype=float)
        self.look_at = np.array(look_at, dtype=float)
        self.writes = 0

    def __setattr__(self, name, value):
        object.__setattr__(self, name, np.asarray(value, dtype=float))
        if name in ("position", "look_at") and hasattr(self, "writes"):
            object.__setattr__(self, "writes", self.writes + 1)


def test_it_glides_to_the_target_and_keeps_the_students_offset():
    cam = Camera((-4.0, -6.0, 6.0), (0.0, 0.0, 0.0))
    f = FollowCamera(cam, hz=30.0, tau=0.25)
    offset = cam.position - cam.look_at
    target = np.array([7.0, -3.0, 0.2])
    t, gaps = 0.0, []
    for _ in range(90):  # 3 s at 30 Hz
        t += 1 / 30
        f.update(target, t)
        gaps.append(np.linalg.norm(cam.look_at - target))
        assert np.allclose(cam.position - cam.look_at, offset)  # orbit and zoom are kept
    assert np.all(np.diff(gaps) <= 1e-12)  # no overshoot
    # after 1 s (4 time constants) within 2 % of the 7.6 m jump; after 3 s on it
    assert gaps[29] < 0.02 * np.linalg.norm(target) and gaps[-1] < 1e-3
    # the student orbits: the new offset is kept from then on
    cam.position = cam.look_at + np.array([0.0, -3.0, 2.0])
    target = target + np.array([1.0, 0.0, 0.0])
    for _ in range(60):
        t += 1 / 30
        f.update(target, t)
    assert np.allclose(cam.position - cam.look_at, (0.0, -3.0, 2.0))
    assert np.linalg.norm(cam.look_at - target) < 1e-3


def test_it_sends_nothing_for_a_still_target_and_at_most_hz_updates():
    cam = Camera((1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    f = FollowCamera(cam, hz=30.0)
    for i in range(120):  # asked 120 times a second for one second: a moving target
        f.update((0.01 * i, 0.0, 0.0), i / 120)
    assert 25 <= f.sent <= 31
    cam2 = Camera((1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    f2 = FollowCamera(cam2)
    for i in range(60):
        f2.update((0.0, 0.0, 0.0), i / 60)
    assert f2.sent == 0 and cam2.writes == 0
    assert not f2.update(None, 5.0) and not f2.update((np.nan, 0.0, 0.0), 6.0)


def test_a_stale_mixed_report_does_not_drift_the_offset():
    """A tab's report can pair an old position with the new look-at: over a long run that must
    not pull the camera in (the trailer's 30 s runaway once ended zoomed onto the cab)."""
    cam = Camera((-2.5, -12.5, 11.0), (0.0, 0.0, 0.0))
    f = FollowCamera(cam, hz=30.0)
    offset = cam.position - cam.look_at
    t, x = 0.0, 0.0
    previous = cam.position.copy()
    for _ in range(900):  # 30 s of a robot reversing at 3 m/s
        t += 1 / 30
        x -= 0.1
        f.update((x, 0.0, 0.0), t)
        written = cam.position.copy()
        cam.position = previous  # the report that arrives: the position one update behind
        previous = written
    assert np.allclose(f._offset, offset)
    f.update((x, 0.0, 0.0), t + 1)
    assert np.allclose(cam.position - cam.look_at, offset)


# --- against viser's own camera handle ---------------------------------------------------------
class Connection:
    """What a viser ClientHandle queues its camera messages on (recorded)."""

    def __init__(self) -> None:
        self.queued: list = []
        self.atomic_depth = 0

    def queue_message(self, message) -> None:
        self.queued.append(message)

    def atomic(self):
        import contextlib

        @contextlib.contextmanager
        def block():
            self.atomic_depth += 1
            yield
            self.atomic_depth -= 1

        return block()


def _viser_camera(position, look_at):
    import time

    from viser._viser import CameraHandle

    client = type("Client", (), {})()
    client._websock_connection = Connection()
    cam = CameraHandle(client)
    st = cam._state
    st.position, st.look_at = np.array(position, float), np.array(look_at, float)
    st.up_direction, st.update_timestamp = np.array([0.0, 0.0, 1.0]), time.time()
    st.wxyz = np.array([1.0, 0.0, 0.0, 0.0])
    cam.look_at = np.array(look_at, float) + 1e-3  # viser works out the orientation
    cam.look_at = np.array(look_at, float)
    client._websock_connection.queued.clear()
    return cam, client._websock_connection


def test_the_fast_move_leaves_what_visers_setters_leave_and_queues_the_same():
    """move_camera reads viser 1.1 internals: a translation must leave the same camera state
    and queue the same messages as the public setters (a viser change that breaks it fails
    here); a move that is not a translation is left to the setters."""
    from wmr_lab.serve import camera as c

    offset = np.array([-1.5, -2.0, 2.5])
    for look in ((0.3, -0.2, 0.0), (4.0, 2.5, 0.1)):
        slow, slow_q = _viser_camera(offset, (0.0, 0.0, 0.0))
        fast, fast_q = _viser_camera(offset, (0.0, 0.0, 0.0))
        pos = tuple(np.add(look, offset))
        slow.position = np.array(pos)  # what FollowCamera did before (viser's setters)
        slow.look_at = np.array(look)
        assert c.move_camera(fast, pos, look)
        assert np.allclose(fast.position, slow.position) and np.allclose(fast.look_at, look)
        assert np.allclose(fast.wxyz, slow.wxyz) and np.allclose(fast.look_at, slow.look_at)
        assert [type(m) for m in fast_q.queued] == [type(m) for m in slow_q.queued]
        for got, want in zip(fast_q.queued, slow_q.queued, strict=True):
            field = "position" if hasattr(want, "position") else "look_at"
            assert np.allclose(getattr(got, field), getattr(want, field))
            assert got.initial == want.initial is False
    cam, q = _viser_camera(offset, (0.0, 0.0, 0.0))
    assert not c.move_camera(cam, (0.0, -5.0, 1.0), (0.0, 0.0, 0.0))  # an orbit: not ours
    assert q.queued == []


def test_a_follow_through_viser_moves_it_the_fast_way():
    cam, q = _viser_camera((-4.0, -6.0, 6.0), (0.0, 0.0, 0.0))
    f = FollowCamera(cam)
    for i in range(30):
        f.update((0.1 * i, 0.0, 0.0), i / 30)
    assert f.sent == 29 and len(q.queued) == 2 * 29  # position and look-at, once a move
    assert np.allclose(cam.position - cam.look_at, (-4.0, -6.0, 6.0))
    assert np.allclose(cam.look_at, q.queued[-1].look_at)


def test_a_narrow_canvas_backs_the_first_view_off_and_a_wide_one_brings_it_back():
    """The lessons' cameras are framed for the 1280×800 canvas (aspect 1.1). The canvas beside
    the panel at 800×700 is 412 × 700 px (aspect 0.59): there icr's arrows and C left the view.
    The follow backs the camera off along its offset by FRAMED_ASPECT / aspect (at most
    MAX_BACKOFF), also when the canvas narrows after the first frame (the panel docks then),
    and comes back in when it widens again."""
    from wmr_lab.serve import camera as cm

    cam = Camera((-4.0, -6.0, 6.0), (0.0, 0.0, 0.0))
    object.__setattr__(cam, "aspect", 800 / 700)  # the first frame: the whole window
    f = FollowCamera(cam, hz=30.0)
    base = float(np.linalg.norm(cam.position - cam.look_at))
    f.jump((0.0, 0.0, 0.0))
    assert np.isclose(np.linalg.norm(cam.position - cam.look_at), base)  # wide enough: as framed
    object.__setattr__(cam, "aspect", 412 / 700)  # the panel docked
    assert f.update((0.0, 0.0, 0.0), 1.0)  # nothing to glide to, but the view is re-framed
    far = float(np.linalg.norm(cam.position - cam.look_at))
    assert np.isclose(far / base, cm.FRAMED_ASPECT / (412 / 700))
    assert np.allclose(cam.look_at, 0.0)  # the same point in view, from further back
    object.__setattr__(cam, "aspect", 0.2)  # a sliver: capped
    f.update((0.0, 0.0, 0.0), 2.0)
    assert np.isclose(np.linalg.norm(cam.position - cam.look_at) / base, cm.MAX_BACKOFF)
    object.__setattr__(cam, "aspect", 1.6)  # a wide window again: back to the lesson's framing
    f.update((0.0, 0.0, 0.0), 3.0)
    assert np.isclose(np.linalg.norm(cam.position - cam.look_at), base)
    assert cm.backoff(None) == 1.0 and cm.backoff(float("nan")) == 1.0
