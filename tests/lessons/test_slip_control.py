"""Lesson slip-control: traction limits, the ghost, the PID ramp, the live step's accuracy, the
exercises, the equation and the view, against independent derivations and solvers."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lessons import slip_control as sc
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.physics import reproduce
from wmr_lab.physics.control import (
    Circle,
    ModelBasedController,
    PIDController,
    Ramp,
    pid_ramp_error_linear,
    simulate,
)
from wmr_lab.physics.platform import PlatformParams

L = registry.get("slip-control")
T_AT = sc.STATE["t"]
G = 9.81


def _params(**kw):
    return L.defaults().replace(**kw)


def _lost(traj) -> bool:
    return bool(traj.state("t_lost")[-1] >= 0.0)


def test_declaration():
    assert L.id == "slip-control" and L.order == 70 and L.dt == pytest.approx(1 / 60)
    p = L.defaults()
    assert (p.Kp, p.Kv, p.Ki) == pytest.approx((15.0, 2 * math.sqrt(15.0), 0.1))  # slide 22
    assert (p.M_p, p.I_p, p.I_w) == (50.0, 5.0, 2.0)
    assert len(L.state_names) == len(sc.initial(p))
    assert L.state_names[:12][-1] == "theta_dot_3" and "ghost_x" in L.state_names
    assert len(L.exercises) >= 3 and L.equation is not None
    assert L.main_plot == sc.MAIN_PLOT
    assert "body" in L.text and "(u, v, ω)" in L.text  # slide 20's velocities are body-frame


@pytest.mark.parametrize(("mu", "mass"), [(0.37, 80.0), (0.13, 35.0)])
def test_traction_limit_readouts(mu, mass):
    # independent: worst direction of three wheels at 120°, each |F| <= mu N, N = M g / 3:
    # a_max = 1.5 mu N / M = 0.5 mu g, and a circle of radius R needs v^2 / R
    p = _params(mu_peak=mu, M_p=mass, trajectory="circle", speed=1.3)
    r = sc.readouts(sc.initial(p), p)
    assert r["a_max"] == pytest.approx(1.5 * mu * (mass * G / 3) / mass, rel=1e-9)
    assert r["v_max"] == pytest.approx(math.sqrt(0.5 * mu * G * 2.0), rel=1e-9)
    assert r["a_path"] == pytest.approx(1.3**2 / 2.0, rel=1e-12)
    # on the path with its velocity the model-based controller asks exactly X_d'' (e = e' = 0)
    assert r["asked"] == pytest.approx(1.3**2 / 2.0, rel=1e-9)


def test_figure_eight_limit_from_its_own_acceleration():
    # lemniscate x = a sin wt, y = a/2 sin 2wt: x'' = -a w² sin wt, y'' = -2 a w² sin 2wt,
    # peak speed a w = v
    mu, speed = 0.35, 1.1
    p = _params(mu_peak=mu, trajectory="figure-eight", speed=speed)
    a = sc.EIGHT_SIZE
    w = speed / a
    s = np.linspace(0.0, 2 * math.pi, 200001)
    peak = np.max(np.hypot(a * w * w * np.sin(s), 2 * a * w * w * np.sin(2 * s)))
    expected = speed * math.sqrt(0.5 * mu * G / peak)
    assert p.model.v_max == pytest.approx(expected, rel=1e-4)
    # the model-based controller holds the eight just below it and loses it above
    period = 2 * math.pi * a / expected
    below = run_lesson(L, {**p.as_dict(), "speed": 0.9 * expected}, 0.6 * period / 0.9)
    above = run_lesson(L, {**p.as_dict(), "speed": 1.2 * expected}, 0.6 * period / 1.2)
    assert not _lost(below) and below.state("max_err_radial")[-1] < 0.02
    assert _lost(above)


def test_ramp_start_demand_slips_for_a_moment_and_spins_only_far_above():
    # from rest the model-based controller asks tau' = Kv (v - u) + Kp e = Kv v at once; the
    # wheels pass the peak slip for a moment but spin for good only at ~3 a_max/Kv. The
    # independent reference: the continuous closed loop solved by LSODA.
    mu, kp = 0.3, 22.0
    kv = 2 * math.sqrt(kp)
    p = _params(controller="model-based", trajectory="ramp", mu_peak=mu, Kp=kp, Kv=kv)
    assert p.model.v_max is None and p.model.a_path == 0.0
    bound = 0.5 * mu * G / kv
    plant, ctrl = PlatformParams(), ModelBasedController(PlatformParams(), Kp=kp, Kv=kv)
    for factor, spins in ((1.6, False), (3.2, True)):
        v = factor * bound
        traj = run_lesson(L, {**p.as_dict(), "speed": v}, 2.0)
        assert traj.readouts["asked"][0] == pytest.approx(kv * v, rel=1e-9)
        assert traj.readouts["asked"][0] > 1.5 * 0.5 * mu * G  # asks for more than a_max
        ref = simulate(ctrl, Ramp(v, duration=4.0 / v), "slip", mu, t_end=2.0, dt=0.005,
                       params=plant, method="LSODA", start="rest", rtol=1e-8, atol=1e-10)  # fmt: skip
        lam = np.abs(ref.lambdas).max()
        assert lam > p.model.lam_star  # past the peak for a moment, in both
        assert _lost(traj) == spins == (lam > 0.99)


def test_ghost_pid_ramp_matches_third_order_theory():
    # ideal rolling along x through tau = R^-T F: m e'' + Kv e' + Kp e + Ki ∫e = 0 with
    # m = M_p + 1.5 I_w / r² (R^T I R = I_w diag(1.5, 1.5, 3 L²) / r²); e(0) = 0, e'(0) = v
    mp, iw, kp, kv, ki, v = 70.0, 1.5, 20.0, 6.0, 0.3, 0.25
    m = mp + 1.5 * iw / 0.1**2
    p = _params(controller="PID", trajectory="ramp", M_p=mp, I_w=iw, Kp=kp, Kv=kv, Ki=ki)
    p = p.replace(speed=v)
    T = 12.0
    traj = run_lesson(L, p, T)
    ghost_ex = traj.state("ghost_x")

    def rhs(_t, z):  # z = (∫e, e, e')
        return [z[1], z[2], -(kv * z[2] + kp * z[1] + ki * z[0]) / m]

    sol = solve_ivp(rhs, (0, T), [0.0, 0.0, v], t_eval=traj.t, rtol=1e-10, atol=1e-12)
    x_d = np.minimum(v * traj.t, v * (math.ceil(sc.RAMP_LENGTH / v / sc.DT - 1e-6) * sc.DT))
    assert np.max(np.abs((x_d - ghost_ex) - sol.y[1])) < 1e-3 * np.max(np.abs(sol.y[1]))
    # the ramp runs along the layout's mirror axis: no y error at all, slip or not
    assert np.max(np.abs(traj.state("err_y"))) < 1e-12
    assert np.max(np.abs(traj.state("ghost_y"))) < 1e-12


def test_lesson_is_the_continuous_closed_loop_on_both_plants():
    # the lesson's two robots are control.simulate's "live" loop, and that agrees with
    # the continuous closed loop (LSODA / DOP853 at tight tolerances) at the live step
    plant = PlatformParams(M_p=60.0, I_p=4.0, I_w=1.7)
    ctrl = PIDController(plant, Kp=18.0, Kv=7.0, Ki=0.2)
    p = _params(controller="PID", trajectory="circle", speed=0.9, mu_peak=0.3)
    p = p.replace(M_p=60.0, I_p=4.0, I_w=1.7, Kp=18.0, Kv=7.0, Ki=0.2)
    T = 3.0
    traj = run_lesson(L, p, T)
    circle = Circle(radius=2.0, speed=0.9)
    kw = {"t_end": T, "dt": sc.DT, "params": plant}
    slip = simulate(ctrl, circle, "slip", 0.3, method="live", **kw)
    ideal = simulate(ctrl, circle, "ideal", method="live", **kw)
    np.testing.assert_allclose(traj.states[-1, sc.STATE["robot"]], slip.states[-1], atol=1e-9)
    np.testing.assert_allclose(traj.states[-1, sc.STATE["ghost"]], ideal.states[-1], atol=1e-9)
    tight = {"rtol": 1e-9, "atol": 1e-11, **kw}
    slip_ref = simulate(ctrl, circle, "slip", 0.3, method="LSODA", **tight)
    ideal_ref = simulate(ctrl, circle, "ideal", method="DOP853", **tight)
    np.testing.assert_allclose(slip.states[-1, :6], slip_ref.states[-1, :6], atol=2e-5)
    np.testing.assert_allclose(ideal.states[-1], ideal_ref.states[-1], atol=2e-5)


CONVERGED = ("max_err_x", "max_err_y", "max_err_radial")


@pytest.mark.parametrize("mu", [0.8, 0.2])
def test_live_step_reads_the_converged_tracking_error(mu):
    # the figures the student reads at the live step agree within 10 % with the same run at
    # dt/8 and with the continuous closed loop (LSODA), for the tracked circle's sub-mm errors
    T = 2.0 * math.pi  # half a lap at 1 m/s
    live = run_lesson(L, {"mu_peak": mu}, T)
    fine = run_lesson(L, {"mu_peak": mu}, T, dt=sc.DT / 8)
    for name in CONVERGED + ("lambda_1", "lambda_2", "lambda_3"):
        a = live.readouts[name][-1]
        assert a == pytest.approx(fine.readouts[name][-1], rel=0.1), name
    ref = simulate(ModelBasedController(PlatformParams()), Circle(2.0, 1.0), "slip", mu,
                   t_end=T, dt=0.01, method="LSODA", rtol=1e-9, atol=1e-11).max_errors()  # fmt: skip
    assert live.readouts["max_err_radial"][-1] == pytest.approx(ref["radial"], rel=0.1)
    assert live.readouts["max_err_x"][-1] == pytest.approx(ref["x"], rel=0.1)


def test_the_mu_trend_is_visible_at_the_live_step():
    # converged: 0.15 mm at 0.8, 0.74 mm at 0.2 (a factor ~5); the first-order step of old
    # read 2.1 and 2.3 mm, which hid it
    err = {mu: run_lesson(L, {"mu_peak": mu}, 4 * math.pi).state("max_err_radial")[-1]
           for mu in (0.8, 0.2)}  # fmt: skip
    assert 1e-4 < err[0.8] < 2e-4 and 6e-4 < err[0.2] < 9e-4
    assert err[0.2] > 4.0 * err[0.8]


def test_mu_falls_circle_error_grows_ghost_does_not():
    errs, ghost = [], []
    for mu in (0.8, 0.25, 0.1):
        traj = run_lesson(L, {"speed": 1.3, "mu_peak": mu}, 6.0)
        errs.append(traj.state("max_err_radial")[-1])
        ghost.append(traj.state("ghost_max_err_radial")[-1])
    # v_max = sqrt(0.5 mu g 2) = 2.80, 1.57, 0.99 m/s: only the last is below 1.3 m/s
    assert errs[0] < errs[1] < 0.01 and errs[2] > 0.5
    assert max(ghost) < 1e-6


def test_paper_line_is_the_same_run_as_reproduce():
    # the lecture's ramp "stays at the same place": both places run x_d = 0.1 t up to 4 m, then
    # held; both give the same max x error, and linear theory (the PID barely slips at 0.8:
    # e = g(t) - g(t - 40 s), g the third-order ramp response) gives it too
    run = LessonRun(L)
    run.apply_action("paper_line")
    run.advance(reproduce.LINE_T_END)
    lesson = float(run.state[sc.STATE["max_err_x"]])
    rep = reproduce.paper_line(0.8)
    assert lesson == pytest.approx(rep["max_error_x"], rel=2e-3)
    t = np.linspace(0.0, 60.0, 60001)
    g = pid_ramp_error_linear(t, 0.1, 350.0)
    e = g - np.where(t >= 40.0, pid_ramp_error_linear(np.maximum(t - 40.0, 0.0), 0.1, 350.0), 0)
    assert lesson == pytest.approx(np.abs(e).max(), rel=5e-3)  # 0.652 m, after the stop
    assert rep["max_error_x_during_ramp"] == pytest.approx(np.abs(g[t <= 40]).max(), rel=5e-3)


def test_restart_on_case_change_not_on_mu():
    # controller, trajectory and speed are declared restarts=True: the lab restarts the run
    # the moment one of them changes (no step needed), μ_peak acts on the running robot
    run = LessonRun(L, {"speed": 1.1})
    run.advance(1.0)
    assert run.state[T_AT] == pytest.approx(1.0)
    run.set(mu_peak=0.5)
    run.advance(0.5)
    assert run.state[T_AT] == pytest.approx(1.5)  # μ acts on the running robot
    run.set(speed=0.7)
    assert run.state[T_AT] == 0.0  # a new speed starts the lap again
    np.testing.assert_allclose(run.state[:2], (0.0, 0.0))
    np.testing.assert_allclose(run.state[3], 0.7)  # on the circle with its velocity


def test_status_flags_past_peak_and_spinning():
    p = _params(mu_peak=0.05, speed=1.5)
    traj = run_lesson(L, p, 3.0)
    r = sc.readouts(traj.states[-1], p)
    star = p.model.lam_star
    assert star == pytest.approx(math.log(1.2801 * 23.99 / 0.52) / 23.99, rel=1e-9)
    lam = np.array([r[f"lambda_{i}"] for i in (1, 2, 3)])
    # independent slip ratio (slide 17): (r θ̇ − v_i) / max(r|θ̇|, |v_i|), v_i = r (R q)_i
    y, plant = traj.states[-1, :12], PlatformParams()
    vc = plant.r * plant.R @ y[3:6]
    raw = (plant.r * y[9:12] - vc) / np.maximum(np.abs(plant.r * y[9:12]), np.abs(vc))
    np.testing.assert_allclose(lam, np.clip(raw, -1, 1), atol=1e-12)
    assert r["status"].startswith("traction lost: wheel") and r["t_lost"] is not None
    flagged = [i + 1 for i in range(3) if abs(lam[i]) > star]
    assert r["past_peak"] == ", ".join(f"wheel {i}" for i in flagged)
    ok = sc.readouts(sc.initial(_params(speed=0.6)), _params(speed=0.6))
    assert ok["status"].startswith("tracking") and ok["t_lost"] is None


def test_actions_presets_and_limit():
    p = _params(mu_peak=0.4)
    state = sc.initial(p)
    _, upd = L.action("mu_0_08").apply(state, p)
    assert upd == {"mu_peak": 0.08}
    new, upd = L.action("above_limit").apply(state, p)
    assert upd["speed"] == pytest.approx(1.05 * math.sqrt(0.5 * 0.4 * G * 2.0))
    assert new[sc.STATE["case_speed"]] == pytest.approx(upd["speed"])
    new, upd = L.action("paper_line").apply(state, p)
    assert upd == {"controller": "PID", "trajectory": "ramp", "speed": 0.1}


# --- equation -----------------------------------------------------------------------------
def test_equation_has_the_live_numbers():
    mu, v = 0.37, 1.3
    p = _params(mu_peak=mu, speed=v)
    text = L.equation(sc.initial(p), p)
    a_max, need = 0.5 * mu * G, v * v / 2.0  # on the path the controller asks exactly v²/R
    for part in (f"({v:.2f} m/s)² / 2 m = {need:.2f} m/s² ≤", f"0.5 · {mu:.2f} · 9.81",
                 f"= {a_max:.2f} m/s²", f"v_max = {math.sqrt(a_max * 2):.2f} m/s",
                 f"|a| = {need:.2f} m/s² = {need / a_max:.0%} of a_max"):  # fmt: skip
        assert part in text, part
    assert "\n" in text and "$" not in text and "<" not in text
    p2 = p.replace(mu_peak=0.1)  # a slipperier floor: the same circle needs more than a_max
    assert f"{need:.2f} m/s² > a_max" in L.equation(sc.initial(p2), p2)
    ramp = _params(trajectory="ramp", mu_peak=mu, speed=0.5)
    text = L.equation(sc.initial(ramp), ramp)
    # from rest the model-based controller asks Kv v = 7.75 · 0.5 at once
    assert "ramp" in text and f"|a| = {2 * math.sqrt(15) * 0.5:.2f} m/s²" in text


# --- exercises ----------------------------------------------------------------------------
def _judge(exercise, seconds, *settings, action=None):
    run = LessonRun("slip-control")
    for values in settings:
        run.set(**values)
    if action:
        run.apply_action(action)
    run.play()
    run.advance(seconds)
    return run.check_exercise(exercise)


@pytest.mark.parametrize("exercise", [e.id for e in L.exercises])
def test_exercises_judge_a_run_that_has_not_started_without_raising(exercise):
    for case in ({}, {"controller": "PID", "trajectory": "ramp"}):
        v = LessonRun(L, case).check_exercise(exercise)
        assert not v.passed and v.message.startswith("Not yet:")


def test_exercise_ghost_stays():
    v = _judge("ghost-stays", 8.0, {"mu_peak": 0.08})
    assert v.passed and "a_max = 0.39 m/s²" in v.message and "v²/R = 0.50" in v.message
    mm = float(re.search(r"got (\d+) mm", v.message).group(1))
    assert mm > 1000
    v = _judge("ghost-stays", 3.0)
    assert not v.passed and "ghost" in v.message and "0.10" in v.message  # μ < 2 v²/(g R)
    v = _judge("ghost-stays", 3.0, {"controller": "PID"})
    assert not v.passed and "PID" in v.message
    assert not _judge("ghost-stays", 0.0, {"mu_peak": 0.08}).passed  # nothing ran yet


def test_exercise_fastest_circle():
    vm = math.sqrt(0.5 * 0.3 * G * 2.0)  # 1.716 m/s
    lap = 2 * math.pi * 2.0 / (0.97 * vm)
    v = _judge("fastest-circle", lap + 0.1, {"mu_peak": 0.3}, {"speed": round(0.97 * vm, 2)})
    assert v.passed and "97% of v_max = 1.72 m/s" in v.message
    v = _judge("fastest-circle", 13.0, {"mu_peak": 0.3})
    assert not v.passed and "58% of v_max" in v.message
    v = _judge("fastest-circle", 8.0, {"mu_peak": 0.3}, {"speed": round(1.05 * vm, 2)})
    assert not v.passed and "lost" in v.message
    v = _judge("fastest-circle", 3.0, {"mu_peak": 0.3}, {"speed": round(0.97 * vm, 2)})
    assert not v.passed and "the lap takes" in v.message


def test_exercise_ramp_start():
    # μ 0.8: a_max/Kv = 3.924/7.746 = 0.507 m/s; spins from about three times that
    v = _judge("ramp-start", 2.5, {"trajectory": "ramp", "speed": 1.6})
    assert (
        v.passed and "K_v v = 12.39 m/s² at the start" in v.message and "a wheel spun" in v.message
    )
    v = _judge("ramp-start", 2.5, {"trajectory": "ramp", "speed": 0.8})
    assert not v.passed and "6.20 m/s²" in v.message and "1.52 m/s" in v.message


def test_exercise_paper_line():
    v = _judge("paper-line", 53.0, action="paper_line")
    lin = reproduce.paper_line(0.8)  # the same run, by LSODA
    assert v.passed and f"{1000 * lin['max_error_x']:.0f} mm" in v.message
    assert f"{1000 * lin['max_error_x_during_ramp']:.0f} mm during the ramp" in v.message
    v = _judge("paper-line", 20.0, action="paper_line")
    assert not v.passed and "t = 20.0 s" in v.message


# --- view -------------------------------------------------------------------------------------
class _H(SimpleNamespace):
    pass


class _Scene:
    def __init__(self):
        self.nodes = {}

    def __getattr__(self, name):
        def add(*args, **kw):
            h = _H(visible=kw.get("visible", True), content=kw.get("content", ""))
            if args and isinstance(args[0], str):
                self.nodes[args[0]] = h
            return h

        return add


def _view():
    scene = _Scene()
    return SimpleNamespace(scene=scene, add_plot=lambda *a, **k: _H()), scene


def test_draw_colours_wheels_and_plots_both_robots(monkeypatch):
    view, scene = _view()
    p = _params(mu_peak=0.05, speed=1.5)
    run = LessonRun(L, p, record_dt=sc.DT)
    h = L.build(view, run.params)
    assert "/robot" in scene.nodes and "/ghost" in scene.nodes and "/limit/ring" in scene.nodes
    run.advance(3.0)
    L.draw(view, h, run.state, run.params, run.history)
    star = p.model.lam_star
    lam = [run.readouts()[f"lambda_{i}"] for i in (1, 2, 3)]
    for i in range(3):
        past = abs(lam[i]) > star
        assert h["robot"]["lost"][i].visible == past
        assert h["robot"]["grip"][i].visible == (not past)
    t, robot, ghost = h["plot"].data
    assert len(t) == len(robot) >= 2 and t[-1] == pytest.approx(run.t)
    assert robot[-1] == pytest.approx(1000 * abs(run.readouts()["err_radial"]))
    assert max(ghost) < 0.01 < 1000 < robot[-1]  # the ghost on the circle, the robot metres off
    ta, asked, a_max = h["accel"].data
    assert asked[-1] == pytest.approx(run.readouts()["asked"]) and a_max[-1] == p.model.a_max

    # the Paper figures task returns the table (reproduce.run stubbed: fast), reporting progress
    def fake_run(progress):
        progress(0.5, "pid_line_mu0.8")
        progress(1.0, "pid_line_mu0.2")
        return {"stub": True}

    monkeypatch.setattr(reproduce, "run", fake_run)
    monkeypatch.setattr(reproduce, "format_markdown", lambda res: f"| PID line | {res}")
    steps = []
    md = L.task("paper").run(run.params, lambda f, text: steps.append(f))
    assert md == "| PID line | {'stub': True}"
    assert steps == [0.0, 0.5, 1.0]  # the task's start, then each case as reproduce reports it


def _ring_radius(h) -> float:
    pts = np.asarray(h["ring_line"].points)[:, 0, :2]
    return float(np.hypot(pts[:, 0], pts[:, 1]).mean())


def test_paused_mu_change_shows_at_once_in_ring_and_arrow():
    view, _ = _view()
    run = LessonRun(L, {"speed": 1.3}, playing=False)
    h = L.build(view, run.params)
    L.draw(view, h, run.state, run.params, run.history)
    assert _ring_radius(h) == pytest.approx(sc.RING_SCALE * 0.5 * 0.8 * G, rel=1e-6)
    arrow = np.asarray(h["arrow"].points)[0]
    # the arrow: the path's acceleration 1.3²/2 m/s² toward the circle's centre (0, 2)
    vec = arrow[1, :2] - arrow[0, :2]
    np.testing.assert_allclose(vec, (0.0, sc.RING_SCALE * 1.3**2 / 2.0), atol=1e-6)
    run.set(mu_peak=0.1)  # paused: the lab draws at once with the new parameters
    L.draw(view, h, run.state, run.params, run.history)
    assert _ring_radius(h) == pytest.approx(sc.RING_SCALE * 0.5 * 0.1 * G, rel=1e-6)
    assert h["accel"].data[2][-1] == pytest.approx(0.5 * 0.1 * G)  # the a_max line moves
    assert run.t == 0.0


def test_paused_gain_and_case_changes_show_at_once():
    view, _ = _view()
    run = LessonRun(L, {"trajectory": "ramp", "speed": 0.5}, playing=False)
    h = L.build(view, run.params)

    def arrow_length():
        L.draw(view, h, run.state, run.params, run.history)
        pts = np.asarray(h["arrow"].points)[0]
        return float(np.hypot(*(pts[1, :2] - pts[0, :2])))

    # from rest the model-based controller asks Kv v along the ramp
    assert arrow_length() == pytest.approx(sc.RING_SCALE * 2 * math.sqrt(15) * 0.5, rel=1e-6)
    run.set(Kv=4.0)
    assert arrow_length() == pytest.approx(sc.RING_SCALE * 4.0 * 0.5, rel=1e-6)
    run.set(controller="PID")  # restarts at rest: the PID asks Kv v / m_eff (350 kg)
    assert arrow_length() == pytest.approx(sc.RING_SCALE * 4.0 * 0.5 / 350.0, rel=1e-6)
