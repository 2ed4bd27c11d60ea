"""Lesson ackermann: angles, the cot relation, scrub and the path against independent
derivations."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import ackermann as ak
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.view.context import ViewContext

L = registry.get("ackermann")


def _params(**kw):
    return L.defaults().replace(**kw)


def _fake_view(fake_scene):
    """The suite's recording fake scene (conftest), which also validates what draw() sets."""
    rec = fake_scene()
    return ViewContext(scene=rec, gui=rec, client=rec)


def _ro(**kw):
    p = _params(**kw)
    return ak.readouts(ak.initial(p), p)


def test_defaults_and_order():
    p = L.defaults()
    assert L.order == 20 and L.id == "ackermann"
    assert p.wheelbase == 1.2 and p.track == 0.8 and p.speed == 1.0
    assert math.degrees(p.steer) == pytest.approx(20.0)
    assert 0.0 <= p.ackermann <= 100.0


def test_text_states_the_sign_correction():
    text = L.text
    assert "slide 14" in text.lower()
    assert "cot(φ_i) − cot(φ_o) = d/l" in text  # what the slide prints
    assert "cot φ_o − cot φ_i = d / l" in text  # the spoken, correct version
    assert "cot φ_i = (R − d/2) / l" in text and "cot φ_o = (R + d/2) / l" in text
    assert "reversed" in text


@settings(max_examples=80, deadline=None)
@given(
    l=st.floats(0.5, 3.0),
    d=st.floats(0.3, 2.0),
    steer=st.floats(math.radians(1), math.radians(40)),
    sign=st.sampled_from([-1.0, 1.0]),
)
def test_true_ackermann_angles_from_geometry(l, d, steer, sign):
    # Independent: C at R = l cot φ on the rear axle line; the inner wheel is R − d/2 and the
    # outer R + d/2 across from C and l ahead: tan φ_i = l / (R − d/2) (atan2 for R < d/2).
    ro = _ro(wheelbase=l, track=d, steer=sign * steer, ackermann=100.0)
    r = l / math.tan(steer)
    assert ro["phi_inner"] == pytest.approx(math.atan2(l, r - d / 2), abs=1e-12)
    assert ro["phi_outer"] == pytest.approx(math.atan2(l, r + d / 2), abs=1e-12)
    assert ro["cot_diff"] == pytest.approx(d / l, rel=1e-9, abs=1e-12)
    assert abs(ro["relation_error"]) < 1e-9
    assert ro["rear_axle_gap"] < 1e-9
    assert abs(ro["front_meet_x"]) < 1e-9
    assert max(abs(ro[f"slip_{k}"]) for k in ak.WHEELS) < 1e-9
    assert ro["scrub_speed"] < 1e-9
    assert ro["radius"] == pytest.approx(sign * r, rel=1e-9)
    assert "meet" in ro["status"]
    # the inner wheel is on the side of the turn
    inner_side = "phi_left" if sign > 0 else "phi_right"
    assert abs(ro[inner_side]) == pytest.approx(ro["phi_inner"], abs=1e-15)


def test_parallel_steering_scrubs_more_with_more_steer():
    kw = {"wheelbase": 1.3, "track": 0.95, "ackermann": 0.0}
    slips = []
    for deg in (5, 10, 20, 30, 40):
        ro = _ro(**kw, steer=math.radians(deg))
        assert ro["phi_left"] == ro["phi_right"] == pytest.approx(math.radians(deg))
        assert ro["cot_diff"] == pytest.approx(0.0, abs=1e-12)
        assert ro["front_meet_x"] is None  # parallel lines never meet
        # parallel front lines cross the rear axle line exactly one track apart
        assert ro["rear_axle_gap"] == pytest.approx(0.95, rel=1e-9)
        assert ro["slip_rl"] == ro["slip_rr"] == 0.0
        # inner wheel steers too little (slip one way), outer too much (the other way)
        assert ro["slip_fl"] > 0.0 > ro["slip_fr"]
        slips.append(max(abs(ro["slip_fl"]), abs(ro["slip_fr"])))
    assert all(b > a for a, b in zip(slips, slips[1:], strict=False))


def test_blend_is_linear_between_parallel_and_ackermann():
    kw = {"wheelbase": 1.6, "track": 1.05, "steer": math.radians(24)}
    a0, a100, a35 = (_ro(**kw, ackermann=p) for p in (0.0, 100.0, 35.0))
    for k in ("phi_left", "phi_right"):
        assert a35[k] == pytest.approx(a0[k] + 0.35 * (a100[k] - a0[k]), abs=1e-12)
    # partial Ackermann: the lines still miss, but by less than with parallel steering
    assert 0.0 < a35["rear_axle_gap"] < a0["rear_axle_gap"]


def test_path_is_the_circle_about_c_and_wheels_roll_at_their_radius():
    # 100 %: rigid rotation about C = (0, R): midpoint x = R sin Ωt, y = R (1 − cos Ωt), and
    # each wheel's rolling speed is Ω times its distance from C.
    l, d, steer, v, t_end = 1.45, 0.85, math.radians(-26), 1.3, 2.2
    traj = run_lesson(
        L, {"wheelbase": l, "track": d, "steer": steer, "speed": v, "ackermann": 100.0}, t_end
    )
    t = traj.t[-1]
    r = l / math.tan(steer)
    om = v / r
    assert traj.state("x")[-1] == pytest.approx(r * math.sin(om * t), abs=1e-9)
    assert traj.state("y")[-1] == pytest.approx(r * (1 - math.cos(om * t)), abs=1e-9)
    assert traj.state("psi")[-1] == pytest.approx(om * t, abs=1e-9)
    dist = {
        "fl": math.hypot(l, r - d / 2),
        "fr": math.hypot(l, r + d / 2),
        "rl": abs(r - d / 2),
        "rr": abs(r + d / 2),
    }
    for k, dk in dist.items():
        roll = traj.state(f"roll_{k}")[-1]
        assert roll * ak.WHEEL_RADIUS == pytest.approx(abs(om) * dk * t, rel=1e-9), k


def test_parallel_path_turns_about_the_best_common_c():
    # 0 %: the car turns about the equivalent ICR; its radius is between the radii each
    # front wheel alone would ask for, and the rear wheels still roll without side slip.
    l, d, steer = 1.2, 0.8, math.radians(20)
    ro = _ro(wheelbase=l, track=d, steer=steer, ackermann=0.0)
    r_left_alone = d / 2 + l / math.tan(steer)  # left line crosses the rear axle here
    r_right_alone = -d / 2 + l / math.tan(steer)
    assert r_right_alone < ro["radius"] < r_left_alone
    traj = run_lesson(L, {"steer": steer, "ackermann": 0.0}, 3.0)
    psi = traj.state("psi")
    vx = np.gradient(traj.state("x"), traj.t)
    vy = np.gradient(traj.state("y"), traj.t)
    side = -vx * np.sin(psi) + vy * np.cos(psi)
    assert np.max(np.abs(side[1:-1])) < 1e-6  # rear-axle midpoint: no sideways motion


def test_straight_is_regular():
    ro = _ro(steer=0.0, ackermann=60.0)
    assert ro["radius"] is None and ro["cot_diff"] is None and ro["relation_error"] is None
    assert ro["phi_left"] == ro["phi_right"] == 0.0
    assert ro["scrub_speed"] == 0.0
    for k, val in ro.items():
        assert val is None or isinstance(val, str) or math.isfinite(val), k


def test_mirror():
    kw = {"wheelbase": 1.1, "track": 0.7, "ackermann": 45.0, "speed": 0.9}
    a = _ro(**kw, steer=math.radians(17))
    b = _ro(**kw, steer=math.radians(-17))
    assert a["phi_left"] == pytest.approx(-b["phi_right"], abs=1e-15)
    assert a["slip_fl"] == pytest.approx(-b["slip_fr"], abs=1e-12)
    assert a["cot_diff"] == pytest.approx(b["cot_diff"], abs=1e-12)


def test_plot_data_shows_d_over_l_at_full_ackermann():
    p = _params(wheelbase=1.5, track=0.9, ackermann=100.0)
    x, y, ref, _ = ak._plot_data(p)
    assert len(x) == len(y) == len(ref) >= 2 and np.all(np.isfinite(y))
    assert np.allclose(y, 0.9 / 1.5, atol=1e-9) and np.allclose(ref, 0.6)
    _, y0, _, _ = ak._plot_data(p.replace(ackermann=0.0))
    assert np.allclose(y0, 0.0, atol=1e-12)


def test_actions():
    p = _params()
    s = ak.initial(p)
    assert L.action("parallel").apply(s, p)[1] == {"ackermann": 0.0}
    assert L.action("ackermann").apply(s, p)[1] == {"ackermann": 100.0}
    assert L.action("straight").apply(s, p)[1] == {"steer": 0.0}


def test_view_markers_follow_the_mismatch(fake_scene):
    view = _fake_view(fake_scene)
    p = _params(ackermann=100.0)
    h = ak.build(view, p)
    ak.draw(view, h, ak.initial(p), p, None)
    assert h["marker"].visible is True
    assert h["cross"][0].visible is False and h["slip"].visible is False
    p0 = p.replace(ackermann=0.0)
    run = LessonRun(L, p0.as_dict())
    run.advance(0.5)
    ak.draw(view, h, run.state, p0, run.history)
    assert h["cross"][0].visible is True and h["cross"][1].visible is True
    assert h["slip"].visible is True and h["meet"].visible is False  # parallel: no meeting
    assert h["gap_label"].text == "gap 0.80 m"


def test_an_icr_between_the_rear_wheels_is_warned() -> None:
    """l = 0.5 m, d = 2 m, φ = 40°: R = 0.60 m < d/2, φ_i = 128.9°: the status must say that C
    lies between the rear wheels, not just "no scrub"; at l = 1.2 m it must not."""
    from wmr_lab.lab.runner import LessonRun

    odd = LessonRun("ackermann", {"wheelbase": 0.5, "track": 2.0, "steer": math.radians(40)})
    status = odd.readouts()["status"]
    assert status.startswith("warning: C lies between the rear wheels"), status
    assert math.degrees(odd.readouts()["phi_inner"]) > 90.0
    normal = LessonRun("ackermann", {"wheelbase": 1.2, "track": 0.8, "steer": math.radians(40)})
    assert not normal.readouts()["status"].startswith("warning"), normal.readouts()["status"]


# --- the plot's marker, cause and effect while paused, exercises, equation ------------------
def _marker(data):
    x, y, _, here = (np.asarray(a, dtype=float) for a in data)
    k = np.flatnonzero(np.isfinite(here))
    assert len(k) == 1, "exactly one marker point"
    assert here[k[0]] == y[k[0]]  # on the curve
    return x[k[0]], here[k[0]]


@pytest.mark.parametrize(("deg", "ack"), [(20.0, 100.0), (-13.7, 35.0), (33.3, 0.0)])
def test_plot_marker_sits_at_the_current_steering(deg, ack):
    p = _params(wheelbase=1.5, track=0.9, steer=math.radians(deg), ackermann=ack)
    x, y = _marker(ak._plot_data(p))
    assert x == pytest.approx(deg, abs=1e-9)
    # independent: the blended angles, φ_i,o = φ + b (atan(l / (R ∓ d/2)) − φ), R = l cot|φ|
    phi, b = math.radians(abs(deg)), ack / 100.0
    r = 1.5 / math.tan(phi)
    fi, fo = (
        phi + b * (math.atan(1.5 / (r - 0.45)) - phi),
        phi + b * (math.atan(1.5 / (r + 0.45)) - phi),
    )
    assert y == pytest.approx(1 / math.tan(fo) - 1 / math.tan(fi), abs=1e-9)
    assert np.all(np.diff(ak._plot_data(p)[0]) > 0)  # uPlot needs sorted x


def test_paused_changes_show_at_once(fake_scene):
    view = _fake_view(fake_scene)
    run = LessonRun(L, {"ackermann": 60.0})
    h = ak.build(view, run.params)
    run.advance(0.5)
    run.pause()
    ak.draw(view, h, run.state, run.params, run.history)
    icr, vel = h["marker"].position, np.asarray(h["vel"].points).copy()
    p = run.params.replace(steer=math.radians(-25))  # no step: the lab draws the new params
    ak.draw(view, h, run.state, p, run.history)
    assert _marker(h["plot"].data)[0] == pytest.approx(-25.0)
    assert h["marker"].position[1] < 0 < icr[1]  # C jumps to the right side
    p = p.replace(speed=2.0)
    ak.draw(view, h, run.state, p, run.history)
    assert not np.allclose(np.asarray(h["vel"].points), vel)
    p = p.replace(wheelbase=2.0)  # geometry: the marker's value follows
    ak.draw(view, h, run.state, p, run.history)
    assert _marker(h["plot"].data)[1] == pytest.approx(ak.readouts(run.state, p)["cot_diff"])


def _go(seconds, **params):
    run = LessonRun(L, params)
    run.play()
    run.advance(seconds)
    return run


def test_exercise_one_centre_needs_the_blend_found_and_a_rolling_run():
    run = _go(1.0)  # defaults are already 100 %: nothing found yet
    assert not run.check_exercise("one-centre").passed
    run.set(ackermann=0.0)
    run.advance(1.0)
    v = run.check_exercise("one-centre")
    assert not v.passed and "0.8000 m" in v.message  # parallel lines: one track apart
    run.set(ackermann=100.0)
    run.advance(1.0)
    v = run.check_exercise("one-centre")
    assert v.passed and "gap 0.0000 m" in v.message and "0.0000°" in v.message


def test_exercise_parallel_scrub_is_measured_from_the_path():
    v = _go(2.0, ackermann=0.0, steer=math.radians(30)).check_exercise("parallel-scrub")
    ro = _ro(ackermann=0.0, steer=math.radians(30))  # the model's front-right slip, 5.52°
    assert v.passed and f"{math.degrees(abs(ro['slip_fr'])):.2f}°" in v.message
    v = _go(2.0, ackermann=0.0).check_exercise("parallel-scrub")
    assert not v.passed and f"{math.degrees(abs(_ro(ackermann=0.0)['slip_fr'])):.2f}°" in v.message
    assert "100 %" in _go(2.0, steer=math.radians(30)).check_exercise("parallel-scrub").message
    assert not LessonRun(L, {"ackermann": 0.0}).check_exercise("parallel-scrub").passed


def test_exercise_circle_fits_the_driven_path():
    # R = l cot φ = 3 m needs φ = 21.8°; the slider gives 22°: R = 2.970 m
    v = _go(6.0, steer=math.radians(22)).check_exercise("circle-3m")
    assert v.passed and f"{1.2 / math.tan(math.radians(22)):.3f} m" in v.message
    v = _go(6.0).check_exercise("circle-3m")  # 20°: 3.297 m
    assert not v.passed and f"{1.2 / math.tan(math.radians(20)):.3f} m" in v.message
    assert not _go(2.0, steer=math.radians(22)).check_exercise("circle-3m").passed  # < 90°
    # a wrong setting is named at once, before any driving
    first = LessonRun(L, {"steer": math.radians(30)}).check_exercise("circle-3m")
    r = 1.2 / math.tan(math.radians(30))
    assert not first.passed and f"reads {r:.3f} m" in first.message, first.message


@pytest.mark.parametrize("ack", [100.0, 40.0])
def test_equation_has_the_correct_sign_and_numbers(ack):
    l, d, deg = 1.7, 1.1, 28.0
    p = _params(wheelbase=l, track=d, steer=math.radians(deg), ackermann=ack)
    text = ak.equation(ak.initial(p), p)
    assert text.startswith("cot φ_o − cot φ_i")  # not the slide's printed cot φ_i − cot φ_o
    nums = [float(x) for x in re.findall(r"-?\d+\.\d+", text)]
    phi, b = math.radians(deg), ack / 100.0
    r = l / math.tan(phi)
    fi = phi + b * (math.atan(l / (r - d / 2)) - phi)
    fo = phi + b * (math.atan(l / (r + d / 2)) - phi)
    want = [math.degrees(fo), math.degrees(fi), 1 / math.tan(fo), 1 / math.tan(fi)]
    assert nums[:4] == pytest.approx(want, abs=0.006)
    assert nums[4] == pytest.approx(1 / math.tan(fo) - 1 / math.tan(fi), abs=6e-4)
    assert nums[-1] == pytest.approx(d / l, abs=6e-4)
    assert ("= d / l" in text) == (ack == 100.0) and ("< d / l" in text) == (ack < 100.0)
    straight = ak.equation(ak.initial(p), p.replace(steer=0.0))
    assert "straight" in straight and f"{d / l:.3f}" in straight
