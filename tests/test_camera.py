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
