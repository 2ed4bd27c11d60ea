"""Lesson trailer: physics against independent derivations, measurement, ICRs, view."""

from __future__ import annotations

import math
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
