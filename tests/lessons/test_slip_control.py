"""Lesson slip-control: traction limits, the ghost, the PID ramp and the view, against
independent derivations at non-default values."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lessons import slip_control as sc
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.physics import reproduce
from wmr_lab.physics.control import Circle, PIDController, simulate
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


@pytest.mark.parametrize(("mu", "mass"), [(0.37, 80.0), (0.13, 35.0)])
def test_traction_limit_readouts(mu, mass):
    # independent: worst direction of three wheels at 120°, each |F| <= mu N, N = M g / 3:
    # a_max = 1.5 mu N / M = 0.5 mu g, and a circle of radius R needs v^2 / R
    p = _params(mu_peak=mu, M_p=mass, trajectory="circle")
    r = sc.readouts(sc.initial(p), p)
    assert r["a_max"] == pytest.approx(1.5 * mu * (mass * G / 3) / mass, rel=1e-9)
    assert r["v_max"] == pytest.approx(math.sqrt(0.5 * mu * G * 2.0), rel=1e-9)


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


def test_ramp_start_demand_and_its_brief_overshoot():
    # from rest the model-based controller asks tau' = Kv (v - u) + Kp e, ~ Kv v at once; a
    # brief over-demand is absorbed by the heavy wheels: traction goes only at ~2-3x a_max/Kv
    mu, kp = 0.3, 22.0
    kv = 2 * math.sqrt(kp)
    p = _params(controller="model-based", trajectory="ramp", mu_peak=mu, Kp=kp, Kv=kv)
    assert p.model.v_max is None
    bound = 0.5 * mu * G / kv
    mild = run_lesson(L, {**p.as_dict(), "speed": 1.6 * bound}, 2.0)
    hard = run_lesson(L, {**p.as_dict(), "speed": 3.2 * bound}, 2.0)
    assert max(mild.state("accel_asked")) == pytest.approx(kv * 1.6 * bound, rel=0.05)
    assert max(mild.state("accel_asked")) > 1.5 * 0.5 * mu * G  # asks for more than a_max...
    assert not _lost(mild)  # ...but only briefly
    assert _lost(hard)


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
    assert np.max(np.abs((x_d - ghost_ex) - sol.y[1])) < 0.01 * np.max(np.abs(sol.y[1]))
    # the ramp runs along the layout's mirror axis: no y error at all, slip or not
    assert np.max(np.abs(traj.state("err_y"))) < 1e-12
    assert np.max(np.abs(traj.state("ghost_y"))) < 1e-12


def test_lesson_is_control_simulate_on_both_plants():
    # the lesson's two robots are exactly control.simulate's sampled loop at dt = 1/60
    plant = PlatformParams(M_p=60.0, I_p=4.0, I_w=1.7)
    ctrl = PIDController(plant, Kp=18.0, Kv=7.0, Ki=0.2)
    p = _params(controller="PID", trajectory="circle", speed=0.9, mu_peak=0.3)
    p = p.replace(M_p=60.0, I_p=4.0, I_w=1.7, Kp=18.0, Kv=7.0, Ki=0.2)
    T = 3.0
    traj = run_lesson(L, p, T)
    circle = Circle(radius=2.0, speed=0.9)
    slip = simulate(ctrl, circle, "slip", 0.3, t_end=T, dt=sc.DT, params=plant)
    ideal = simulate(ctrl, circle, "ideal", t_end=T, dt=sc.DT, params=plant, method="rk4")
    np.testing.assert_allclose(traj.states[-1, sc.STATE["robot"]], slip.states[-1], atol=1e-9)
    np.testing.assert_allclose(traj.states[-1, sc.STATE["ghost"]], ideal.states[-1], atol=1e-9)


def test_mu_falls_circle_error_grows_ghost_does_not():
    errs, ghost = [], []
    for mu in (0.8, 0.25, 0.1):
        traj = run_lesson(L, {"speed": 1.3, "mu_peak": mu}, 6.0)
        errs.append(traj.state("max_err_radial")[-1])
        ghost.append(traj.state("ghost_max_err_radial")[-1])
    # v_max = sqrt(0.5 mu g 2) = 2.80, 1.57, 0.99 m/s: only the last is below 1.3 m/s
    assert errs[0] < 0.01 and errs[1] < 0.01 and errs[2] > 0.5
    assert max(ghost) < 1e-3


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


def test_status_and_past_peak_flags():
    p = _params(mu_peak=0.05, speed=1.5)
    traj = run_lesson(L, p, 3.0)
    lam = traj.states[-1, sc.STATE["lam"]]
    r = sc.readouts(traj.states[-1], p)
    star = p.model.lam_star
    assert star == pytest.approx(math.log(1.2801 * 23.99 / 0.52) / 23.99, rel=1e-9)
    assert r["status"].startswith("traction lost") and r["t_lost"] is not None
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


def test_draw_colours_wheels_past_peak(monkeypatch):
    view, scene = _view()
    p = _params(mu_peak=0.05, speed=1.5)
    run = LessonRun(L, p, record_dt=sc.DT)
    h = L.build(view, run.params)
    assert "/robot" in scene.nodes and "/ghost" in scene.nodes
    run.advance(3.0)
    L.draw(view, h, run.state, run.params, run.history)
    star = p.model.lam_star
    lam = sc.STATE.view(run.state).lam
    for i in range(3):
        past = abs(lam[i]) > star
        assert h["robot"]["lost"][i].visible == past
        assert h["robot"]["grip"][i].visible == (not past)
    t, ex, ey, er, ger = h["plot"].data
    assert len(t) == len(ex) >= 2 and t[-1] == pytest.approx(run.t)

    # the Paper figures task returns the table (reproduce.run stubbed: fast), reporting progress
    def fake_run(progress):
        progress(0.5, "pid_line_mu0.8")
        progress(1.0, "pid_line_mu0.2")
        return _fake_results()

    monkeypatch.setattr(reproduce, "run", fake_run)
    steps = []
    md = L.task("paper").run(run.params, lambda f, text: steps.append(f))
    assert "| PID line |" in md
    assert steps == [0.0, 0.5, 1.0]  # the task's start, then each case as reproduce reports it


def _fake_results():
    def case(name, mu, ex, ey, rad, lam, lost):
        return {
            "name": name,
            "mu_peak": mu,
            "max_error_x": ex,
            "max_error_y": ey,
            "max_error_radial": rad,
            "max_abs_slip": lam,
            "lost": lost,
        }

    cases = [
        case(f"pid_line_mu{m}", m, 0.443, 1e-15, 0.443, 0.001, False) for m in (0.8, 0.2, 0.08)
    ]
    cases += [
        case(f"model_based_circle_mu{m}", m, 0.1, 0.1, r, lam, lost)
        for m, r, lam, lost in (
            (0.8, 2e-4, 0.005, False),
            (0.2, 7e-4, 0.03, False),
            (0.08, 4.9, 1.0, True),
        )
    ]
    chk = {"0.95_vmax": {"lost": False}, "1.05_vmax": {"lost": True}}
    return {
        "cases": cases,
        "traction_limit": {
            str(m): {"a_max": 0.5 * m * G, "v_max_circle": math.sqrt(m * G), "checks": chk}
            for m in (0.8, 0.2, 0.08)
        },
        "assumptions": {"circle": "radius 2 m, 1 m/s", "line": "0.1 m/s from rest"},
        "notes": ["a note"],
        "total_wall_time_s": 1.5,
    }


def test_paper_markdown_table():
    md = sc.paper_markdown(_fake_results())
    lines = md.splitlines()
    rows = [ln for ln in lines if ln.startswith(("| PID line", "| MB circle"))]
    assert len(rows) == 6
    assert "x ≈ 0.5, y ≈ 0.2" in rows[0] and "| 0.4430 |" in rows[0]
    assert "(lost)" in rows[5] and "radial ≈ 1.7" in rows[5] and "| 4.9000 |" in rows[5]
    assert "(lost)" not in rows[3]
    assert "- circle: radius 2 m, 1 m/s" in md and "nothing cached" in md
    assert "at 0.95 v_max held, at 1.05 v_max lost" in md
