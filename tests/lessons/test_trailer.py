"""Lesson trailer: physics against independent derivations, measurement, ICRs, view."""

from __future__ import annotations

import dataclasses
import math
import re
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import trailer as tr
from wmr_lab.lab import registry
from wmr_lab.lab.runner import History, LessonRun, run_lesson
from wmr_lab.physics import kinematics as kin

L = registry.get("trailer")
GEOM = {"hitch_offset": 0.7, "wheelbase": 2.2, "trailer_length": 3.1}


def _hitch_angles(traj) -> np.ndarray:
    return traj.state("psi0") - traj.state("psi1")


def test_trailer_first_yaws_the_wrong_way():
    # At θ = 0 the hitch, a behind the rear axle, moves sideways at −a ψ̇₀ (the tractor's rear
    # end swings about C₀) while the trailer axle has no sideways velocity, so the trailer
    # turns at −a ψ̇₀ / L_t: opposite to the tractor.
    v, phi = 1.6, math.radians(18)
    traj = run_lesson(L, {**GEOM, "speed": v, "steer": phi, "step_time": 0.3}, 0.33)
    i = int(np.searchsorted(traj.t, 0.3 - 1e-9))
    dpsi1 = (traj.state("psi1")[i + 1] - traj.state("psi1")[i]) / L.dt
    yaw0 = v * math.tan(phi) / GEOM["wheelbase"]
    expected = -GEOM["hitch_offset"] * yaw0 / GEOM["trailer_length"]
    assert dpsi1 == pytest.approx(expected, rel=0.02)
    assert traj.state("y1")[i] == 0.0


def test_early_lateral_displacement_is_quadratic_and_wrong_way():
    # Second-order expansion: Y₁ = y₀ − a sin ψ₀ − L_t sin ψ₁ with y₀ ≈ v ψ̇₀ t²/2,
    # ψ₁ ≈ −a ψ̇₀ t / L_t + v ψ̇₀ (1 + a/L_t) t² / (2 L_t): linear terms cancel and
    # Y₁ ≈ −a ψ̇₀ v t² / (2 L_t).
    v, phi, t_on = 1.6, math.radians(18), 0.2
    traj = run_lesson(L, {**GEOM, "speed": v, "steer": phi, "step_time": t_on}, t_on + 0.05)
    yaw0 = v * math.tan(phi) / GEOM["wheelbase"]
    a, lt = GEOM["hitch_offset"], GEOM["trailer_length"]
    t = traj.t[-1] - t_on
    expected = -a * yaw0 * v * t * t / (2 * lt)
    assert traj.state("y1")[-1] == pytest.approx(expected, rel=0.05)


def _steady_hitch_angle(a: float, wheelbase: float, lt: float, phi: float) -> float:
    """Hitch angle in a steady left turn, from the geometry of the turn.

    Tractor frame, rear axle at the origin: C₀ = (0, R), R = l / tan φ; hitch H = (−a, 0).
    The trailer axle P₁ turns about C₀ too, so C₀P₁ ⟂ HP₁, |HP₁| = L_t: the angle β at H
    between HC₀ and HP₁ has cos β = L_t / |HC₀|. HC₀ points at γ = atan2(R, a); HP₁ at γ + β;
    the trailer heading is the opposite direction, so θ = 0 − (γ + β − π).
    """
    r = wheelbase / math.tan(phi)
    d = math.hypot(r, a)
    return math.pi - math.atan2(r, a) - math.acos(lt / d)


@pytest.mark.parametrize("a", [0.6, 0.0, -0.4])
def test_steady_turn_hitch_angle_matches_geometry(a):
    wheelbase, lt, phi = 2.0, 2.8, math.radians(20)
    params = {
        "hitch_offset": a,
        "wheelbase": wheelbase,
        "trailer_length": lt,
        "speed": 2.5,
        "steer": phi,
        "step_time": 0.0,
    }
    traj = run_lesson(L, params, 30.0)
    theta = _hitch_angles(traj)[-1]
    assert theta == pytest.approx(_steady_hitch_angle(a, wheelbase, lt, phi), abs=1e-6)


def test_jackknife_angle_is_the_full_lock_steady_hitch_angle():
    # reversing can hold θ only where θ̇ = 0 with the steering available: the forward steady
    # turn at full lock; beyond it no steering stops θ growing.
    p = L.defaults().replace(
        hitch_offset=0.5, wheelbase=3.5, trailer_length=2.5, steer_lock=math.radians(25)
    )
    jk = tr.readouts(tr.initial(p), p)["jackknife"]
    assert jk == pytest.approx(_steady_hitch_angle(0.5, 3.5, 2.5, math.radians(25)), abs=1e-12)


def test_measured_wrong_way_grows_with_hitch_offset():
    sizes, times = [], []
    for a in (0.0, 0.3, 0.6, 0.9, 1.2):
        traj = run_lesson(
            L, {**GEOM, "hitch_offset": a, "speed": 2.0, "steer": math.radians(22)}, 5.0
        )
        sizes.append(float(traj.readouts["ww_size"][-1]))
        times.append(float(traj.readouts["ww_time"][-1]))
    assert sizes[0] == 0.0 and times[0] == 0.0
    assert all(b > a_ for a_, b in zip(sizes, sizes[1:], strict=False))
    assert all(b > a_ for a_, b in zip(times, times[1:], strict=False))


def test_measured_matches_kinematics_prediction():
    p = {**GEOM, "hitch_offset": 1.1, "speed": 1.3, "steer": math.radians(-15)}
    traj = run_lesson(L, p, 6.0)
    pred = kin.trailer_wrong_way(1.3, math.radians(-15), kin.TrailerParams(2.2, 1.1, 3.1))
    assert traj.readouts["ww_size"][-1] == pytest.approx(pred.size, rel=0.01)
    assert traj.readouts["ww_time"][-1] == pytest.approx(pred.duration, rel=0.01)
    assert traj.readouts["ww_size_pred"][-1] == pred.size
    # steering right: the wrong way is to the left (Y₁ > 0 first)
    y1 = traj.state("y1")
    first = y1[np.abs(y1) > 1e-9][0]
    assert first > 0.0


def test_trailer_icr_is_consistent_with_the_motion():
    # the trailer axle and the hitch (a point of both bodies) move perpendicular to C₁P
    p = L.defaults().replace(**GEOM, speed=1.7, steer=math.radians(-24), step_time=0.0)
    s = tr.initial(p)
    for _ in range(150):
        s = tr.step(s, p, L.dt)
    phi = tr.steer_at(float(s[tr.STATE["t"]]), p)
    c0, c1 = tr.icrs(s, p, phi)
    tp = p.model.rig
    h = 1e-6
    s2 = tr.step(s, p, h)
    for point in (kin.trailer_axle_position, kin.hitch_position):
        p_a, p_b = np.array(point(tr.rig_of(s), tp)), np.array(point(tr.rig_of(s2), tp))
        vel = (p_b - p_a) / h
        rel = p_a - np.array(c1)
        cosang = abs(vel @ rel) / (np.linalg.norm(vel) * np.linalg.norm(rel))
        assert cosang < 1e-4
    # the tractor's ICR: its rear axle midpoint moves perpendicular to C₀P₀
    vel0 = (s2[:2] - s[:2]) / h
    rel0 = s[:2] - np.array(c0)
    assert abs(vel0 @ rel0) / (np.linalg.norm(vel0) * np.linalg.norm(rel0)) < 1e-4


def test_straight_driving_has_no_tractor_icr_but_a_trailer_icr_after_a_swerve():
    p = L.defaults().replace(steer=0.0)
    s = tr.initial(p)
    c0, c1 = tr.icrs(s, p, 0.0)
    assert c0 is None and c1 is None  # aligned and straight: everything translates
    s[tr.STATE["psi1"]] = 0.2  # trailer still turned: it rotates while straightening
    c0, c1 = tr.icrs(s, p, 0.0)
    assert c0 is None and c1 is not None


def test_reversing_stops_at_the_hitch_limit_and_warns():
    p = {**GEOM, "speed": -2.0, "steer": math.radians(8), "step_time": 0.0}
    run = LessonRun(L, p)
    warned = False
    for _ in range(300):
        run.advance(0.1)
        status = run.readouts()["status"]
        warned = warned or status.startswith("JACKKNIFE")
        if run.state[tr.STATE["stopped"]] >= 0.5:
            break
    assert warned
    assert run.readouts()["status"].startswith("jackknifed")
    frozen = run.state.copy()
    run.advance(1.0)
    keep = [i for i, n in enumerate(L.state_names) if n != "t"]
    assert np.array_equal(run.state[keep], frozen[keep])
    assert abs(kin.hitch_angle(tr.rig_of(run.state))) >= tr.HITCH_LIMIT


def test_sine_profile():
    p = L.defaults().replace(profile="sine", steer=math.radians(30), step_time=1.0, sine_period=4)
    assert tr.steer_at(0.5, p) == 0.0
    assert tr.steer_at(2.0, p) == pytest.approx(math.radians(30))
    assert tr.steer_at(3.0, p) == pytest.approx(0.0, abs=1e-12)
    assert tr.steer_at(4.0, p) == pytest.approx(-math.radians(30))
    r = tr.readouts(tr.initial(p), p)
    assert r["ww_size_pred"] is None  # the prediction is for a step


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-1.5, 1.5),
    st.floats(1.0, 5.0),
    st.floats(1.5, 8.0),
    st.floats(-3.0, 4.0),
    st.sampled_from(["step", "sine"]),
    st.floats(-math.radians(40), math.radians(40)) | st.just(0.0),
    st.floats(0.0, 2.0),
)
def test_readouts_never_nan(a, wheelbase, lt, v, profile, steer, step_time):
    params = {
        "hitch_offset": a,
        "wheelbase": wheelbase,
        "trailer_length": lt,
        "speed": v,
        "profile": profile,
        "steer": steer,
        "step_time": step_time,
    }
    run = LessonRun(L, params)
    for _ in range(3):
        run.advance(1.0)
        for name, value in run.readouts().items():
            assert value is None or isinstance(value, str) or math.isfinite(value), name


def test_build_and_draw_only_touch_handles():
    view = mock.MagicMock()
    view.add_plot.side_effect = lambda *a, **k: mock.MagicMock()
    p = L.defaults()
    h = tr.build(view, p)
    run = LessonRun(L, record_dt=1 / 60)
    run.advance(4.0)
    names = tuple(spec.name for spec in L.readout_specs)
    hist = History(1000, len(L.state_names), names)
    for t, s in zip(run.history.t, run.history.states, strict=True):
        hist.append(float(t), s, tr.readouts(s, p))
    n_calls = len(view.scene.method_calls)
    tr.draw(view, h, run.state, run.params, hist)
    assert len(view.scene.method_calls) == n_calls, "draw must not create nodes"
    x, y = h["zoom"].data
    assert len(x) == len(y) >= 2
    # the zoom window starts just before the steering and shows the wrong-way dip
    assert x[0] < p.step_time < x[-1]
    assert np.min(y) < 0.0
    x, y0, y1 = h["whole"].data
    assert len(x) == len(y0) == len(y1) >= 2


# --- no side slip (audit item 14), exercises, equation, view while paused -------------------
NO_SLIP = next(c for c in L.checks if c.name == "wheels roll without side slip")


def _flipped_hitch_term(monkeypatch):
    """The trailer heading rate with the hitch term's sign flipped, (v sin θ + a ψ̇₀ cos θ)/L_t:
    a must-fail model (in trailer_step a enters only that term)."""
    real = kin.trailer_step

    def step(state, v, phi, p, dt):
        return real(
            state, v, phi, kin.TrailerParams(p.wheelbase, -p.hitch_offset, p.trailer_length), dt
        )

    monkeypatch.setattr(kin, "trailer_step", step)


def test_no_slip_check_passes_and_measures_discretisation_error_only():
    from wmr_lab.lab.checks import run_check

    row = run_check(L, NO_SLIP)
    assert row.passed, row.measured
    # central differences of a smooth path at 0.01 s: errors ~ dt² |P'''| / 6, far below 1 mm/s
    traj = run_lesson(L, NO_SLIP.params, NO_SLIP.duration)
    assert max(tr._side_speeds(traj)) < 1e-4


def test_no_slip_check_fails_with_the_hitch_term_sign_flipped(monkeypatch):
    from wmr_lab.lab.checks import run_check

    _flipped_hitch_term(monkeypatch)
    # the old check still passes on the wrong model: it compares the run with its own prediction
    wrong_way = next(c for c in L.checks if c.name == "wrong way first")
    params = {**wrong_way.params, "step_time": 0.6}  # other values: no cached prediction
    assert run_check(L, dataclasses.replace(wrong_way, params=params)).passed
    row = run_check(L, dataclasses.replace(NO_SLIP, params={**NO_SLIP.params, "step_time": 0.6}))
    assert not row.passed
    traj = run_lesson(L, {**NO_SLIP.params, "step_time": 0.6}, NO_SLIP.duration)
    tractor, trailer = tr._side_speeds(traj)
    assert tractor < 1e-4 < 0.1 < trailer  # the tractor is still right; the trailer skids


def _run(seconds, **params):
    run = LessonRun(L, params)
    run.play()
    run.advance(seconds)
    return run


def test_exercise_deep_dip():
    v = _run(4.0).check_exercise("deep-dip")  # defaults: 3.4 cm (kinematics.trailer_wrong_way)
    pred = kin.trailer_wrong_way(2.0, math.radians(25), kin.TrailerParams(3.0, 1.2, 4.0))
    assert not v.passed and f"{pred.size * 100:.1f} cm" in v.message
    v = _run(4.0, hitch_offset=1.5, steer=math.radians(40)).check_exercise("deep-dip")
    pred = kin.trailer_wrong_way(2.0, math.radians(40), kin.TrailerParams(3.0, 1.5, 4.0))
    assert v.passed and f"{pred.size * 100:.1f} cm" in v.message and pred.size > 0.05
    # the dip is a matter of distance, not time: at half the speed it is the same
    slow = _run(8.0, hitch_offset=1.5, steer=math.radians(40), speed=1.0)
    assert slow.check_exercise("deep-dip").message == v.message
    assert not LessonRun(L).check_exercise("deep-dip").passed  # an empty run never raises


def test_exercise_no_dip():
    v = _run(4.0, hitch_offset=-0.5).check_exercise("no-dip")
    assert v.passed and "a = -0.50 m" in v.message
    v = _run(4.0).check_exercise("no-dip")  # a = 1.2 m behind the axle: a 3.4 cm dip
    pred = kin.trailer_wrong_way(2.0, math.radians(25), kin.TrailerParams(3.0, 1.2, 4.0))
    assert not v.passed and "a = 1.20 m" in v.message and f"{pred.size * 100:.1f} cm" in v.message
    v = _run(0.5, hitch_offset=0.0).check_exercise("no-dip")  # the steering starts at 1 s
    assert not v.passed and "not steered" in v.message


def test_exercise_jackknife_judges_the_reversing_part_of_the_run():
    run = _run(8.0, speed=-1.0)
    v = run.check_exercise("jackknife")
    theta = np.abs(tr._hitch_angles(run.trajectory()))
    assert v.passed and f"{math.degrees(theta.max()):.0f}°" in v.message
    v = _run(2.0, speed=-1.0).check_exercise("jackknife")
    assert not v.passed and "reversing" in v.message
    # forward driving never counts, however large the hitch angle (steady turn here ~ 37°)
    assert "not reversed" in _run(8.0).check_exercise("jackknife").message


def test_equation_numbers_match_the_run():
    # 2 s into a 30° step: θ ≠ 0; the rates in the line against finite differences of the run
    run = _run(3.0, steer=math.radians(30), hitch_offset=0.8)
    text = tr.equation(run.state, run.params)
    nums = [float(x) for x in re.findall(r"-?\d+\.\d+(?= rad/s)", text)]
    traj = run.trajectory()
    h = traj.t[-1] - traj.t[-2]
    yaw0 = (traj.state("psi0")[-1] - traj.state("psi0")[-2]) / h
    psi1 = traj.state("psi1")
    rate1 = (psi1[-3] - 4 * psi1[-2] + 3 * psi1[-1]) / (2 * h)  # one-sided, 2nd order
    assert nums[0] == pytest.approx(yaw0, abs=2e-3)
    assert nums[1] == pytest.approx(rate1, abs=2e-3)
    assert abs(rate1) > 0.01 and "sin 0.0°" not in text


def test_paused_changes_move_the_predicted_path_at_once_and_it_is_the_run_ahead(fake_scene):
    from wmr_lab.view.context import ViewContext

    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    run = LessonRun(L, {"step_time": 0.0})
    h = tr.build(view, run.params)
    run.advance(1.0)
    run.pause()
    tr.draw(view, h, run.state, run.params, run.history)
    before = np.asarray(h["pred"][1].points).copy()
    for change in ({"steer": math.radians(-10)}, {"speed": -1.0}, {"hitch_offset": 0.2}):
        p = run.params.replace(**change)  # paused: the lab draws the new params at once
        tr.draw(view, h, run.state, p, run.history)
        assert not np.allclose(np.asarray(h["pred"][1].points), before), change
    # the prediction (0.1 s steps) is where the run then goes (0.01 s steps), within 1 mm
    tr.draw(view, h, run.state, run.params, run.history)
    end = np.asarray(h["pred"][1].points)[-1, 1, :2]
    run.advance(tr.PREDICT_S)
    assert np.linalg.norm(end - run.state[tr.STATE["axle"]]) < 1e-3


def test_icr_labels_merge_when_the_centres_meet(fake_scene):
    from wmr_lab.view.context import ViewContext

    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    run = LessonRun(L, {"step_time": 0.0})
    h = tr.build(view, run.params)
    run.advance(0.05)  # the turn has just begun: C₁ is far from C₀
    tr.draw(view, h, run.state, run.params, run.history)
    assert h["c1"].label.visible and h["c0"].label.text == "C₀ tractor"
    run.advance(40.0)  # steady turn: both bodies turn about one point
    tr.draw(view, h, run.state, run.params, run.history)
    c0, c1 = tr.icrs(run.state, run.params, run.params.steer)
    assert math.dist(c0, c1) < 1e-3
    assert h["c1"].label.visible is False and h["c0"].label.text == "C₀ ≈ C₁"
    # the whole-run chart covers the whole run, 0 … 40 s, not a stale window
    x, y0, _ = h["whole"].data
    assert x[0] == 0.0 and x[-1] == pytest.approx(run.t)
    assert y0[-1] == pytest.approx(run.state[tr.STATE["y0"]])
