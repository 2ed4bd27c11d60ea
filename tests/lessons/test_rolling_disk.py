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
        if name == "status" or (name == "radius" and abs(w) <= 1e-9):
            continue  # no turning radius when ω = 0 (a straight line): "none"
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
    x, along, across = h["plot"].data
    assert len(x) == len(along) == len(across) >= 2 and np.all(np.isfinite(across))


# --------------------------------------------------------------------------- lesson v2 contract
def _played(seconds, **kw):
    run = LessonRun(L)
    if kw:
        run.set(**kw)
    run.play()
    run.advance(seconds)
    return run


def test_full_circle_exercise():
    # v/ω = 2 m; a full turn takes 2π/ω = 12.57 s
    good = _played(13.0, v=1.0, omega=0.5).check_exercise("full-circle")
    assert good.passed and "radius 2.00 m" in good.message
    wrong = _played(13.0, v=0.9, omega=0.5).check_exercise("full-circle")  # v/ω = 1.8 m
    assert not wrong.passed and "radius 1.80 m" in wrong.message
    short = _played(6.0, v=1.0, omega=0.5).check_exercise("full-circle")  # ω t = 3 rad = 172°
    assert not short.passed and f"{math.degrees(3.0):.0f}°" in short.message


def test_spin_exercise():
    good = _played(7.0, v=0.0, omega=1.0).check_exercise("spin-on-the-spot")
    assert good.passed and f"{math.degrees(7.0):.0f}°" in good.message
    moved = _played(3.0).check_exercise("spin-on-the-spot")  # defaults: v = 0.6 m/s, ω = 0.4
    chord = 2 * (0.6 / 0.4) * math.sin(0.4 * 3.0 / 2)  # straight-line distance along the arc
    assert not moved.passed and f"{chord:.3f} m" in moved.message


def test_park_by_hand_exercise():
    # target (2.0, 1.2, 0°): turn to face it, roll straight to it, turn back; each leg of whole
    # steps at a rate that fits (independent of the lesson's planner)
    run = LessonRun(L)
    run.play()
    aim, dist = math.atan2(1.2, 2.0), math.hypot(2.0, 1.2)
    for v_, w_, amount, rate in ((0.0, 1, aim, 0.5), (1, 0.0, dist, 0.5), (0.0, -1, aim, 0.5)):
        n = math.ceil(amount / rate / L.dt)
        u = amount / (n * L.dt)
        run.set(v=v_ * u, omega=w_ * u)
        run.advance(n * L.dt)
    run.set(v=0.0, omega=0.0)
    good = run.check_exercise("park-by-hand")
    assert good.passed and f"{dist:.2f} m from the start" in good.message
    assert not _played(3.0).check_exercise("park-by-hand").passed
    scripted = LessonRun(L)  # the scripted button parks, but that is not by hand
    scripted.apply_action("park")
    scripted.play()
    scripted.advance(8.0)
    assert scripted.readouts()["status"] == "parked!"
    verdict = scripted.check_exercise("park-by-hand")
    assert not verdict.passed and "scripted" in verdict.message


def test_exercises_do_not_raise_on_an_empty_run():
    run = LessonRun(L)
    for ex in L.exercises:
        assert not run.check_exercise(ex.id).passed


def test_turning_radius_readout():
    assert rd.readouts(rd.initial(L.defaults()), _params(v=1.2, omega=-0.4))["radius"] == (
        pytest.approx(-3.0)
    )
    assert rd.readouts(rd.initial(L.defaults()), _params(omega=0.0))["radius"] is None


def test_equation_has_the_numbers_of_the_last_step():
    # closed form: after t = k dt at constant v, ω the last step went from φ₀ = ω(t − dt) to
    # φ₁ = ω t; its chord velocity is (v/ω)(sin φ₁ − sin φ₀, cos φ₀ − cos φ₁)/dt
    v_, w_, dt = 0.8, 0.5, L.dt
    run = LessonRun(L, {"v": v_, "omega": w_})
    run.advance(1.3)
    t = run.t
    p0, p1 = w_ * (t - dt), w_ * t
    vx = (v_ / w_) * (math.sin(p1) - math.sin(p0)) / dt
    vy = (v_ / w_) * (math.cos(p0) - math.cos(p1)) / dt
    text = rd.equation(run.state, run.params)
    mid = math.degrees(0.5 * (p0 + p1))
    assert f"{vx:.3f} m/s · sin {mid:.1f}°" in text and f"{vy:.3f} m/s · cos {mid:.1f}°" in text
    assert "= 0.000 m/s" in text
    along = math.hypot(vx, vy)  # the chord is along the mid-step heading
    assert f"0.30 m · {along / 0.3:.3f} rad/s = {along:.3f} m/s" in text


def test_main_plot_splits_the_velocity_along_and_across_the_heading():
    view = mock.MagicMock()
    h = rd.build(view, L.defaults())
    assert L.main_plot == rd.MAIN_PLOT
    run = LessonRun(L, {"v": -0.7, "omega": 1.1}, record_dt=1 / 30)
    run.advance(2.0)
    rd.draw(view, h, run.state, run.params, run.history)
    t, along, across = h["plot"].data
    # rolling backwards at 0.7 m/s: the chord speed 2 |v/ω| sin(ω dt/2)/dt, signed, along φ
    chord = 2 * (0.7 / 1.1) * math.sin(1.1 * L.dt / 2) / L.dt
    assert along[-1] == pytest.approx(-chord, rel=1e-9)
    assert np.max(np.abs(across)) < 1e-12


def test_paused_slider_change_shows_the_command_and_the_path(fake_scene):
    from wmr_lab.view.context import ViewContext

    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    p = L.defaults()
    h = rd.build(view, p)
    s = rd.initial(p)
    rd.draw(view, h, s, p, None)
    p2 = p.replace(v=1.2, omega=0.6)  # paused: the state is the same, only the sliders moved
    rd.draw(view, h, s, p2, None)
    arrow = np.asarray(h["command"].points)
    assert arrow[0, 1, :2] - arrow[0, 0, :2] == pytest.approx([1.2 * rd.ARROW_SCALE, 0.0])
    path = np.asarray(h["predicted"].points)[:, :, :2].reshape(-1, 2)
    # the predicted path (body frame) is the circle of radius v/ω = 2 m about (0, 2)
    assert np.allclose(np.hypot(path[:, 0], path[:, 1] - 2.0), 2.0, atol=1e-9)
    assert path[:, 0].max() > 1.9  # it spans a full 5 s (ω t = 3 rad), beyond the quarter turn
    s2 = s.copy()
    s2[rd.STATE["mode"]] = 1.0  # the scripted manoeuvre ignores the sliders: no prediction
    rd.draw(view, h, s2, p2, None)
    assert h["predicted"].visible is False and h["command"].visible is False
