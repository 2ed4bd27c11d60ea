"""Lesson icr: the lesson's path, wheel rates and slip against independent derivations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import icr
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.view.context import ViewContext

L = registry.get("icr")
R_W = icr.WHEEL_RADIUS


def _params(**kw):
    return L.defaults().replace(**kw)


def _fake_view(fake_scene):
    """The suite's recording fake scene (conftest), which also validates what draw() sets."""
    rec = fake_scene()
    return ViewContext(scene=rec, gui=rec, client=rec)


def test_defaults_and_order():
    p = L.defaults()
    assert L.order == 10 and L.id == "icr"
    assert p.vehicle in ("bicycle", "tricycle")
    assert math.degrees(p.steer) == pytest.approx(20.0)
    assert p.wheelbase == 1.2 and p.track == 0.8 and p.speed == 1.0 and p.detune == 0.0
    assert L.param("steer").display_unit == "°"


@pytest.mark.parametrize("vehicle", ["bicycle", "tricycle"])
def test_path_is_the_closed_form_circle(vehicle):
    # constant steering: the rear-axle midpoint runs on a circle about C = (0, R) with
    # R = l / tan φ and yaw rate Ω = v / R, so x = R sin Ωt, y = R (1 − cos Ωt), ψ = Ωt.
    phi, l, v, t_end = math.radians(27), 1.35, 1.4, 2.5
    traj = run_lesson(L, {"vehicle": vehicle, "steer": phi, "wheelbase": l, "speed": v}, t_end)
    t = traj.t[-1]
    r = l / math.tan(phi)
    om = v / r
    assert traj.state("x")[-1] == pytest.approx(r * math.sin(om * t), abs=1e-9)
    assert traj.state("y")[-1] == pytest.approx(r * (1 - math.cos(om * t)), abs=1e-9)
    assert traj.state("psi")[-1] == pytest.approx(om * t, abs=1e-9)
    ro = traj.readouts
    assert ro["radius"][-1] == pytest.approx(r, rel=1e-12)
    assert ro["yaw_rate"][-1] == pytest.approx(om, rel=1e-12)
    # the ICR readout stays at the centre of that circle, (0, R), while the robot moves
    assert np.allclose(ro["icr_x"], 0.0, atol=1e-9)
    assert np.allclose(ro["icr_y"], r, atol=1e-9)


def test_wheel_rates_from_distances_to_c():
    # each wheel's contact speed is Ω times its distance from C (rigid rotation about C):
    # rear wheels at R ∓ d/2 from C, the front wheel at √(l² + R²).
    phi, l, d, v = math.radians(-33), 1.7, 1.1, 0.9
    p = _params(vehicle="tricycle", steer=phi, wheelbase=l, track=d, speed=v)
    ro = icr.readouts(icr.initial(p), p)
    r = l / math.tan(phi)  # negative: C on the right
    om = v / r
    assert ro["rate_left"] * R_W == pytest.approx(om * (r - d / 2), rel=1e-12)
    assert ro["rate_right"] * R_W == pytest.approx(om * (r + d / 2), rel=1e-12)
    assert ro["rate_front"] * R_W == pytest.approx(abs(om) * math.hypot(l, r), rel=1e-12)
    # right turn: the right wheel is the inner one and turns slower
    assert ro["rate_right"] < ro["rate_left"]
    assert ro["slip_speed"] == 0.0 and ro["rate_right"] == ro["rate_right_needed"]


def test_roll_angles_integrate_the_rates():
    p = _params(vehicle="tricycle", steer=math.radians(15), speed=1.3, detune=-12.0)
    run = LessonRun(L, p.as_dict())
    ro = run.readouts()
    run.advance(1.7)
    t = run.t
    s = run.state_dict()
    assert s["roll_front"] == pytest.approx(ro["rate_front"] * t, rel=1e-12)
    assert s["roll_left"] == pytest.approx(ro["rate_left"] * t, rel=1e-12)
    assert s["roll_right"] == pytest.approx(ro["rate_right"] * t, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    phi=st.floats(math.radians(3), math.radians(60)),
    sign=st.sampled_from([-1.0, 1.0]),
    l=st.floats(0.5, 3.0),
    d=st.floats(0.3, 2.0),
    v=st.floats(0.2, 2.0),
    detune=st.floats(-50.0, 50.0),
)
def test_detuned_right_wheel_slip_and_implied_centre(phi, sign, l, d, v, detune):
    # Independent: the tread speed of the right wheel is r·θ̇_cmd = (1 + δ)·Ω (R + d/2); its
    # contact still moves at Ω (R + d/2), so it slips by δ·Ω (R + d/2).  The two rear wheels
    # alone imply the centre C′ = R′ on the axle line with v_l / (R′ − d/2) = v_r' / (R′ + d/2).
    phi *= sign
    p = _params(vehicle="tricycle", steer=phi, wheelbase=l, track=d, speed=v, detune=detune)
    ro = icr.readouts(icr.initial(p), p)
    r = l / math.tan(phi)
    om = v / r
    v_l, v_r = om * (r - d / 2), om * (r + d / 2)
    tread = (1 + detune / 100) * v_r
    assert ro["slip_speed"] == pytest.approx(tread - v_r, rel=1e-9, abs=1e-12)
    if abs(tread - v_l) > 1e-6:
        r2 = ro["rear_radius"]
        assert r2 is not None
        assert v_l * (r2 + d / 2) == pytest.approx(tread * (r2 - d / 2), rel=1e-7, abs=1e-9)
    # the body's motion (and so C) does not depend on the detune
    p0 = p.replace(detune=0.0)
    assert icr.step(icr.initial(p), p, 0.05)[:3] == pytest.approx(
        icr.step(icr.initial(p0), p0, 0.05)[:3], abs=1e-15
    )
    if abs(detune) > 0.5:
        assert "slips" in ro["status"]


def test_straight_has_no_icr_and_no_nan():
    for vehicle in ("bicycle", "tricycle"):
        p = _params(vehicle=vehicle, steer=0.0, speed=1.1, detune=0.0)
        run = LessonRun(L, p.as_dict())
        run.advance(1.0)
        ro = run.readouts()
        assert ro["icr_x"] is None and ro["icr_y"] is None and ro["radius"] is None
        assert "no ICR" in ro["status"]
        for k, val in ro.items():
            assert val is None or isinstance(val, str) or math.isfinite(val), k
        assert run.state_dict()["x"] == pytest.approx(1.1, rel=1e-12)
        assert run.state_dict()["y"] == 0.0


def test_right_turn_mirrors_left():
    kw = {"vehicle": "tricycle", "wheelbase": 1.45, "track": 0.95, "speed": 1.2}
    a = run_lesson(L, {**kw, "steer": math.radians(31)}, 2.0)
    b = run_lesson(L, {**kw, "steer": math.radians(-31)}, 2.0)
    assert np.allclose(a.state("x"), b.state("x"), atol=1e-12)
    assert np.allclose(a.state("y"), -b.state("y"), atol=1e-12)
    # left and right rear wheels swap roles
    assert np.allclose(a.state("roll_left"), b.state("roll_right"), atol=1e-12)


def test_bicycle_has_no_right_wheel_readouts():
    p = _params(vehicle="bicycle", steer=math.radians(22), detune=30.0)
    ro = icr.readouts(icr.initial(p), p)
    assert ro["rate_right"] is None and ro["slip_speed"] is None
    assert ro["rate_left"] * R_W == pytest.approx(p.speed, rel=1e-12)
    assert ro["rate_front"] * R_W == pytest.approx(p.speed / math.cos(p.steer), rel=1e-12)


def test_actions():
    p = _params(steer=math.radians(12))
    s = icr.initial(p)
    assert L.action("straight").apply(s, p)[1] == {"steer": 0.0}
    assert L.action("full_left").apply(s, p)[1]["steer"] == pytest.approx(math.radians(60))
    assert L.action("full_right").apply(s, p)[1]["steer"] == pytest.approx(math.radians(-60))
    new, upd = L.action("detune").apply(s, p)
    assert upd == {"vehicle": "tricycle", "detune": 20.0}
    # a preset changes parameters only: the state comes back unchanged (states are never
    # mutated, so it may be the same array)
    assert np.array_equal(new, s) and new is not s


def test_view_hides_c_when_straight_and_shows_c_prime_when_detuned(fake_scene):
    view = _fake_view(fake_scene)
    p = _params(steer=0.0)
    h = icr.build(view, p)
    run = LessonRun(L, p.as_dict())
    run.advance(0.3)
    icr.draw(view, h, run.state, p, run.history)
    assert h["marker"].visible is False and h["label"].visible is False
    assert h["c2"].visible is False and h["slip"].visible is False
    p2 = _params(vehicle="tricycle", steer=math.radians(25), detune=25.0)
    icr.draw(view, h, icr.initial(p2), p2, None)
    assert h["marker"].visible is True and h["c2"].visible is True and h["slip"].visible is True
    # the marker sits at the ICR readout
    ro = icr.readouts(icr.initial(p2), p2)
    assert h["marker"].position[:2] == pytest.approx((ro["icr_x"], ro["icr_y"]), abs=1e-12)


# --------------------------------------------------------------------------- lesson v2 contract
def _played(seconds, **kw):
    run = LessonRun(L)
    if kw:
        run.set(**kw)
    run.play()
    run.advance(seconds)
    return run


def test_circle_exercise_passes_at_two_metres_and_fails_at_the_default():
    # l cot φ = 1.2 m · cot 31° = 1.997 m: half a circle at v = 1 m/s takes π R / v ≈ 6.3 s
    good = _played(7.0, steer=math.radians(31)).check_exercise("circle-2m")
    assert good.passed and f"{1.2 / math.tan(math.radians(31)):.2f} m" in good.message
    bad = _played(12.0).check_exercise("circle-2m")  # R = 1.2 cot 20° = 3.30 m, 206° turned
    assert not bad.passed and f"{1.2 / math.tan(math.radians(20)):.2f} m" in bad.message
    short = _played(2.0, steer=math.radians(31)).check_exercise("circle-2m")
    assert not short.passed and "57°" in short.message  # Ω t = v tan φ / l · 2 s = 57°
    # a wrong setting is named at once, before any driving, with the φ that would do
    first = LessonRun(L, {"wheelbase": 1.5}).check_exercise("circle-2m")
    r = 1.5 / math.tan(math.radians(20))
    assert not first.passed and f"reads {r:.2f} m" in first.message, first.message
    assert f"φ ≈ {math.degrees(math.atan(1.5 / 2)):.0f}°" in first.message


def test_detune_exercise_is_judged_from_the_slip_history():
    # the right contact moves at v (1 + d tan φ / 2l); the tread 15 % faster: slip 0.15 × that
    v_r = 1.0 * (1 + 0.8 * math.tan(math.radians(20)) / 2.4)
    good = _played(2.5, detune=15.0).check_exercise("detune-slip")
    assert good.passed and f"{0.15 * v_r:.3f} m/s" in good.message and "2.5 s" in good.message
    short = _played(1.0, detune=15.0).check_exercise("detune-slip")
    assert not short.passed and "1.0 s" in short.message
    assert not _played(3.0).check_exercise("detune-slip").passed  # no detune, no slip
    assert not _played(3.0, vehicle="bicycle", detune=30.0).check_exercise("detune-slip").passed


def test_no_icr_exercise():
    good = _played(1.5, steer=0.0, speed=1.0).check_exercise("no-icr")
    assert good.passed and "1.50 m" in good.message
    bad = _played(3.0).check_exercise("no-icr")  # ψ̇ = v tan φ / l = 0.303 rad/s: 52.1° in 3 s
    expect = math.degrees(3.0 * math.tan(math.radians(20)) / 1.2)
    assert not bad.passed and f"{expect:.1f}°" in bad.message
    assert not _played(0.5, steer=0.0).check_exercise("no-icr").passed  # 0.5 m only


def test_exercises_do_not_raise_on_an_empty_run():
    run = LessonRun(L)
    for ex in L.exercises:
        assert not run.check_exercise(ex.id).passed


def test_equation_has_the_live_numbers():
    p = _params(vehicle="tricycle", steer=math.radians(-27), wheelbase=1.65, speed=1.4, detune=12.0)
    text = icr.equation(icr.initial(p), p)
    r = 1.65 / math.tan(math.radians(-27))
    assert "1.65 m · cot -27.0°" in text and f"= {r:.2f} m" in text
    assert f"{1.4 / r:.3f} rad/s" in text
    # right rear: contact at Ω (R + d/2), tread 12 % faster
    v_r = (1.4 / r) * (r + 0.4)
    assert f"{0.12 * v_r:.3f} m/s" in text and f"{v_r:.2f} m/s" in text
    assert "∞" in icr.equation(icr.initial(p), p.replace(steer=0.0))


def test_main_plot_is_the_wheel_speed_chart(fake_scene):
    view = _fake_view(fake_scene)
    h = icr.build(view, L.defaults())
    assert L.main_plot == icr.MAIN_PLOT
    phi, l, d, det = math.radians(-24), 1.45, 1.1, -18.0
    p = _params(vehicle="tricycle", steer=phi, wheelbase=l, track=d, detune=det)
    icr.draw(view, h, icr.initial(p), p, None)  # paused: the chart follows the sliders at once
    x, left, right, front, dots, tread = (np.asarray(a) for a in h["plot"].data)
    assert np.all(np.diff(x) >= 0) and x[[0, -1]] == pytest.approx([-60, 60])
    # every row: the single-ICR contact speeds of slide 13 divided by v
    k = d * np.tan(np.radians(x)) / (2 * l)
    assert np.allclose(left, 1 - k) and np.allclose(right, 1 + k)
    assert np.allclose(front, 1 / np.cos(np.radians(x)))
    shown = dots > icr.OFF
    assert np.allclose(x[shown], math.degrees(phi)) and shown.sum() == 3
    k0 = d * math.tan(phi) / (2 * l)
    assert sorted(dots[shown]) == pytest.approx(sorted([1 - k0, 1 + k0, 1 / math.cos(phi)]))
    # the detuned tread: 18 % slower than the right wheel's single-ICR speed
    assert tread[tread > icr.OFF] == pytest.approx([(1 + det / 100) * (1 + k0)])
    ro = icr.readouts(icr.initial(p), p)
    assert tread[tread > icr.OFF][0] * p.speed - (1 + k0) * p.speed == pytest.approx(
        ro["slip_speed"]
    )


def test_paused_speed_change_moves_the_velocity_arrows(fake_scene):
    view = _fake_view(fake_scene)
    p = L.defaults()
    h = icr.build(view, p)
    state = icr.initial(p)
    icr.draw(view, h, state, p, None)
    before = np.array(h["vel"].points)
    icr.draw(view, h, state, p.replace(speed=-0.6), None)  # same state: only the slider moved
    after = np.array(h["vel"].points)
    vec_b, vec_a = before[:, 1, :2] - before[:, 0, :2], after[:, 1, :2] - after[:, 0, :2]
    assert np.allclose(vec_a, -0.6 * vec_b, atol=1e-6)  # arrows ∝ v, reversed
