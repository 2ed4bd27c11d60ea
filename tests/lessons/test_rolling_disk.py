"""Lesson rolling-disk: physics against independent derivations, manoeuvre, actions, view."""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import rolling_disk as rd
from wmr_lab.lab import registry
from wmr_lab.lab.runner import History, LessonRun, run_lesson

L = registry.get("rolling-disk")


def _params(**kw):
    return L.defaults().replace(**kw)


def test_circle_matches_closed_form():
    # constant v, ω from the origin: the contact point runs on a circle of radius v/ω centred
    # at (0, v/ω): x = (v/ω) sin ωt, y = (v/ω)(1 − cos ωt); the wheel turns by v t / r.
    v, w, t_end = 0.85, -0.65, 4.3
    traj = run_lesson(L, {"v": v, "omega": w}, t_end)
    t = traj.t[-1]
    assert t == pytest.approx(t_end)
    r = v / w
    assert traj.state("x")[-1] == pytest.approx(r * math.sin(w * t), abs=1e-12)
    assert traj.state("y")[-1] == pytest.approx(r * (1 - math.cos(w * t)), abs=1e-12)
    assert traj.state("phi")[-1] == pytest.approx(w * t, abs=1e-12)
    assert traj.state("roll")[-1] == pytest.approx(v * t / rd.RADIUS, rel=1e-12)
    # speed from the path: chord / dt = 2 (v/ω) sin(ω dt / 2) / dt
    dt = L.dt
    chord_speed = abs(2 * r * math.sin(w * dt / 2) / dt)
    assert traj.readouts["speed"][-1] == pytest.approx(chord_speed, rel=1e-9)
    assert np.max(np.abs(traj.readouts["residual"])) < 1e-12


def test_residual_readout_is_the_sideways_velocity():
    # a state whose last step moved purely along the axle (a skid) must show the skid speed:
    # heading 30°, velocity 0.7 m/s along the left normal (−sin φ, cos φ) → ẋ sin φ − ẏ cos φ
    # = −0.7 (sin² + cos²) = −0.7.
    s = rd.initial(L.defaults())
    phi = math.radians(30)
    s[rd.STATE["phi"]] = phi
    s[rd.STATE["phi_mid"]] = phi
    s[rd.STATE["vx_fd"]] = -0.7 * math.sin(phi)
    s[rd.STATE["vy_fd"]] = 0.7 * math.cos(phi)
    assert rd.readouts(s, L.defaults())["residual"] == pytest.approx(-0.7, rel=1e-12)


def _run_park(start, target, dt=L.dt, max_steps=20000):
    p = _params(target_x=target[0], target_y=target[1], target_phi=target[2], v=0.4, omega=-0.3)
    s = rd.initial(p)
    s[0], s[1], s[2] = start
    s, updates = rd._park(s, p)
    p = p.replace(**updates)
    states = [s]
    for _ in range(max_steps):
        s = rd.step(s, p, dt)
        states.append(s)
        if s[rd.STATE["mode"]] < 0.5:
            break
    return p, np.array(states)


angles = st.floats(-math.pi + 1e-3, math.pi - 1e-3)
coords = st.floats(-4.0, 4.0)


@settings(max_examples=40, deadline=None)
@given(coords, coords, angles, coords, coords, angles)
def test_scripted_manoeuvre_reaches_any_pose_with_pure_v_or_pure_omega(sx, sy, sphi, tx, ty, tphi):
    p, states = _run_park((sx, sy, sphi), (tx, ty, tphi))
    end = states[-1]
    assert end[rd.STATE["mode"]] == 0.0, "the manoeuvre ends"
    assert math.hypot(end[0] - tx, end[1] - ty) < 1e-9
    err = math.atan2(math.sin(end[2] - tphi), math.cos(end[2] - tphi))
    assert abs(err) < 1e-9
    d = np.diff(states[:, :3], axis=0)
    moved = np.hypot(d[:, 0], d[:, 1])
    turned = np.abs(d[:, 2])
    # every step is either pure rolling or pure turning (alternating v and ω) ...
    assert np.all((moved < 1e-12) | (turned < 1e-12))
    # ... and rolling steps move exactly along the heading (the constraint, from the path)
    mid = 0.5 * (states[1:, 2] + states[:-1, 2])
    side = d[:, 0] * np.sin(mid) - d[:, 1] * np.cos(mid)
    assert np.max(np.abs(side)) < 1e-12
    # readouts: parked!
    r = rd.readouts(end, p)
    assert r["status"] == "parked!"


def test_manoeuvre_end_pose_does_not_depend_on_dt():
    start, target = (0.3, -0.2, 0.4), (-1.1, 1.7, -2.0)
    ends = [_run_park(start, target, dt)[1][-1, :3] for dt in (0.01, 0.0037)]
    assert np.allclose(ends[0], ends[1], atol=1e-12)


def test_target_behind_is_reached_by_reversing_without_turning():
    p, states = _run_park((0.0, 0.0, 0.0), (-1.5, 0.0, 0.0))
    assert np.all(states[:, 2] == 0.0)
    assert np.all(np.diff(states[:, 0]) <= 0.0)
    assert states[-1, 0] == pytest.approx(-1.5, abs=1e-12)
    legs = rd.plan((0.0, 0.0, 0.0), (-1.5, 0.0, 0.0), L.dt)
    assert len(legs) == 1 and legs[0][1] < 0.0 and legs[0][2] == 0.0


def test_sideways_parking_time_and_status_text():
    # turn 90° at 1 rad/s, drive 1.3 m at 0.5 m/s, turn back: (π/2 + 2.6 + π/2) s, rounded up
    # to whole steps per leg
    legs = rd.plan((0.0, 0.0, 0.0), (0.0, 1.3, 0.0), L.dt)
    assert [n for n, *_ in legs] == [158, 260, 158]
    run = LessonRun(L, {"target_x": 0.0, "target_y": 1.3, "target_phi": 0.0})
    run.apply_action("park")
    assert run.params["v"] == 0.0 and run.params["omega"] == 0.0
    run.advance(1.0)
    assert run.readouts()["status"].startswith("scripted, leg 1 of 3: turning")
    run.advance(2.0)
    assert "driving straight" in run.readouts()["status"]
    run.advance(3.0)
    r = run.readouts()
    assert r["status"] == "parked!"
    assert r["distance"] < 1e-9


def test_spinning_in_place_reaches_every_heading_at_one_point():
    # slide 11: at fixed (x, y) every φ is possible, so no f(x, y, φ) = 0 exists
    traj = run_lesson(L, {"v": 0.0, "omega": -1.7}, 4.0)
    assert np.all(traj.state("x") == 0.0) and np.all(traj.state("y") == 0.0)
    phis = np.mod(traj.state("phi"), 2 * math.pi)
    hist, _ = np.histogram(phis, bins=12, range=(0, 2 * math.pi))
    assert np.all(hist > 0), "every 30° sector of headings visited at (0, 0)"


@pytest.mark.parametrize(
    ("name", "v", "omega"),
    [
        ("forward", rd.DRIVE_SPEED, 0.0),
        ("back", -rd.DRIVE_SPEED, 0.0),
        ("left", 0.0, rd.DRIVE_TURN),
        ("right", 0.0, -rd.DRIVE_TURN),
        ("stop", 0.0, 0.0),
    ],
)
def test_drive_buttons_are_pure_and_cancel_the_manoeuvre(name, v, omega):
    p = _params()
    s = rd.initial(p)
    s, _ = rd._park(s, p)
    before = s.copy()
    new, updates = L.action(name).apply(s, p)
    assert np.array_equal(s, before), "apply must not mutate its input"
    assert updates == {"v": v, "omega": omega}
    assert new[rd.STATE["mode"]] == 0.0


def test_back_button_drives_backwards():
    run = LessonRun(L)
    run.apply_action("back")
    run.advance(1.5)
    st_ = run.state_dict()
    assert st_["x"] == pytest.approx(-0.9, abs=1e-12)
    assert st_["y"] == 0.0 and st_["phi"] == 0.0
    assert st_["roll"] == pytest.approx(-0.9 / rd.RADIUS)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(-2.0, 2.0),
    st.floats(-5, 5),
    st.floats(-5, 5),
    st.floats(-math.pi, math.pi),
    st.floats(0.0, 3.0),
)
def test_readouts_finite(v, w, tx, ty, tphi, duration):
    traj = run_lesson(
        L, {"v": v, "omega": w, "target_x": tx, "target_y": ty, "target_phi": tphi}, duration
    )
    for name, values in traj.readouts.items():
        if name == "status":
            continue
        assert np.all(np.isfinite(values)), name


def test_build_and_draw_only_touch_handles():
    view = mock.MagicMock()
    p = _params()
    h = rd.build(view, p)
    run = LessonRun(L, record_dt=1 / 60)
    run.apply_action("park")
    run.advance(2.0)
    names = tuple(spec.name for spec in L.readout_specs)
    hist = History(100, len(L.state_names), names)
    for t, s in zip(run.history.t, run.history.states, strict=True):
        hist.append(float(t), s, rd.readouts(s, p))
    n_calls = len(view.scene.method_calls)
    rd.draw(view, h, run.state, run.params, hist)
    assert len(view.scene.method_calls) == n_calls, "draw must not create nodes"
    x, r = h["plot"].data
    assert len(x) == len(r) >= 2 and np.all(np.isfinite(r))
