"""Lesson-specific physics tests for ``slip-curve`` at non-default values.

Independent derivations: the slip ratio and Burckhardt μ by hand from the table coefficients;
the angular-momentum balance M r Δv + J Δθ̇ = τ Δt (the traction force cancels); the steady
torque T(λ) written out by hand; the locked-wheel deceleration μ(1) g; the mirror symmetry of
the model (v, θ̇, τ) → (−v, −θ̇, −τ); the measured M v̇ against μ(λ) N in reverse.
"""

from __future__ import annotations

import math
import re

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import slip_curve as sc
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.physics.slip import BURCKHARDT_TABLE
from wmr_lab.serve.live import ViewContext

LESSON = registry.get("slip-curve")
G = 9.81


def params(**kw):
    return LESSON.defaults().replace(**LESSON.validate(kw))


def mu_by_hand(surface: str, lam: float) -> float:
    c1, c2, c3 = BURCKHARDT_TABLE[surface]
    m = abs(lam)
    return math.copysign(c1 * (1.0 - math.exp(-c2 * m)) - c3 * m, lam)


def go(seconds: float, *actions: str, **kw) -> LessonRun:
    run = LessonRun("slip-curve")
    run.set(**kw)
    for a in actions:
        run.apply_action(a)
    run.play()
    run.advance(seconds)
    return run


def test_readouts_at_a_hand_built_state() -> None:
    # r = 0.12 m, v = 2.4 m/s -> omega* = 20 rad/s; theta_dot = 30 rad/s -> lambda = 10/30
    p = params(radius=0.12, mass=20.0, surface="wet_asphalt", inertia=0.05)
    out = LESSON.readouts(np.array([1.0, 2.4, 0.3, 30.0, 7.0]), p)
    lam = 1.0 / 3.0
    mu = mu_by_hand("wet_asphalt", lam)
    assert math.isclose(out["lam"], lam, rel_tol=1e-12)
    assert math.isclose(out["lam_slide"], lam, rel_tol=1e-12)  # forward: the slide's formula
    assert math.isclose(out["mu"], mu, rel_tol=1e-12)
    assert math.isclose(out["force"], mu * 20.0 * G, rel_tol=1e-12)
    assert math.isclose(out["tread"], 3.6, rel_tol=1e-12)
    assert math.isclose(out["k"], 0.05 / (20.0 * 0.12**2), rel_tol=1e-12)
    c1, c2, c3 = BURCKHARDT_TABLE["wet_asphalt"]
    lam_star = math.log(c1 * c2 / c3) / c2
    assert math.isclose(out["lam_star"], lam_star, rel_tol=1e-12)
    assert out["lam"] > lam_star and "past the peak" in out["status"]


def test_slip_formulas_in_reverse_by_hand() -> None:
    """Backwards, θ̇ = −30 and ω* = −20 rad/s (r = 0.1): with magnitudes λ = (3 − 2)/3; the
    slide's y picks ω* (−20 > −30): (−30 + 20)/(−20) = 0.5; braking backwards (θ̇ = −10):
    magnitudes (1 − 2)/2 = −0.5, the slide's y = θ̇: (−10 + 20)/(−10) = −1."""
    p = params()
    out = LESSON.readouts(np.array([0.0, -2.0, 0.0, -30.0, 7.0]), p)
    assert math.isclose(out["lam"], 1.0 / 3.0, rel_tol=1e-12)
    assert math.isclose(out["lam_slide"], 0.5, rel_tol=1e-12)
    assert out["status"].startswith("reverse:")
    out = LESSON.readouts(np.array([0.0, -2.0, 0.0, -10.0, 7.0]), p)
    assert math.isclose(out["lam"], -0.5, rel_tol=1e-12)
    assert math.isclose(out["lam_slide"], -1.0, rel_tol=1e-12)
    assert math.isclose(out["force"], -mu_by_hand("dry_asphalt", 0.5) * p.model.wheel.N)
    # a locked wheel rolling backwards: the slide divides by theta_dot = 0
    out = LESSON.readouts(np.array([0.0, -2.0, 0.0, 0.0, 7.0]), p)
    assert out["lam_slide"] is None and math.isclose(out["lam"], -1.0)
    # the wheel turning against the motion skids: lambda = -1, force against the motion
    out = LESSON.readouts(np.array([0.0, 2.0, 0.0, -5.0, 7.0]), p)
    assert out["lam"] == -1.0 and "against the motion" in out["status"]
    assert out["force"] < 0.0 and out["lam_heading"] is None


def test_reverse_run_magnitude_formula_agrees_with_the_physics_slide_does_not() -> None:
    """Driving backwards from rest at −40 N m: |λ| runs to ≈ 0.95. The measured force along
    x, M v̇, is backwards and equals μ(λ) N in size with λ by the magnitude formula, so the
    tyre drives the robot the way λ > 0 says; the slide's formula gives λ / (1 − λ) ≫ 1
    (outside μ's domain) and, put into F = μ(λ) N along x, a forward push."""
    run = go(0.8, torque=-40.0, v0=0.0)
    traj = run.trajectory()
    p, wp = run.params, run.params.model.wheel
    v, thd, t = traj.state("v"), traj.state("theta_dot"), traj.t
    i = len(t) - 2
    lam_m = (abs(0.1 * thd[i]) - abs(v[i])) / max(abs(0.1 * thd[i]), abs(v[i]))
    lam_s = (thd[i] - v[i] / 0.1) / (v[i] / 0.1)  # omega* > theta_dot: y = omega*
    assert v[i] < -1.0 and thd[i] < 0.0
    assert math.isclose(traj.readouts["lam"][i], lam_m, rel_tol=1e-9)
    assert math.isclose(traj.readouts["lam_slide"][i], lam_s, rel_tol=1e-9)
    assert lam_m > 0.9 and lam_s > 5.0 and abs(lam_s - lam_m / (1.0 - lam_m)) < 1e-6
    # M dv/dt over the step (Rosenbrock: about the midpoint value) vs mu(lambda) N
    f_x = p.mass * (v[i + 1] - v[i - 1]) / (t[i + 1] - t[i - 1])
    assert f_x < 0.0  # backwards: along the motion, as lambda_m > 0 says
    assert math.isclose(-f_x, mu_by_hand("dry_asphalt", lam_m) * wp.N, rel_tol=2e-3)
    assert mu_by_hand("dry_asphalt", min(lam_s, 1.0)) > 0.0  # the slide's sign: forwards


def test_reverse_run_mirrors_the_forward_run() -> None:
    kw = {"torque": 25.0, "v0": 3.0, "brake": 2.0, "traction": True, "surface": "wet_asphalt"}
    fwd = run_lesson(LESSON, kw, 1.0)
    back = run_lesson(LESSON, {**kw, "torque": -25.0, "v0": -3.0}, 1.0)
    mirrored = fwd.states.copy()
    mirrored[:, :4] *= -1.0  # x, v, theta, theta_dot; the controller's |tau_I| stays
    assert np.array_equal(mirrored, back.states)
    for name in ("lam", "mu", "force", "traction_ratio", "lam_heading"):
        assert np.array_equal(fwd.readouts[name], back.readouts[name]), name
    assert np.array_equal(fwd.readouts["wheel_torque"], -back.readouts["wheel_torque"])
    assert not np.allclose(fwd.readouts["lam_slide"], back.readouts["lam_slide"])


def test_normal_load_override() -> None:
    p = params(load_from_mass=False, normal_load=300.0, mass=10.0)
    out = LESSON.readouts(np.array([0.0, 1.0, 0.0, 11.0, 7.0]), p)  # r = 0.1: lambda = 1/11
    assert math.isclose(out["force"], mu_by_hand("dry_asphalt", 1 / 11) * 300.0, rel_tol=1e-12)


def test_angular_momentum_balance_is_exact() -> None:
    """M r v' + J θ̈ = τ whatever the traction force: the drive torque's impulse."""
    kw = {"mass": 20.0, "radius": 0.15, "inertia": 0.05, "torque": 12.0, "surface": "snow"}
    traj = run_lesson(LESSON, kw, 1.5)
    v, thd = traj.state("v"), traj.state("theta_dot")
    balance = 20.0 * 0.15 * (v[-1] - v[0]) + 0.05 * (thd[-1] - thd[0])
    assert math.isclose(balance, 12.0 * traj.t[-1], rel_tol=1e-9)
    # on snow 12 N m is far above mu* N r = 0.19 * 196 * 0.15 = 5.6 N m: the wheel spins up
    assert traj.readouts["lam"][-1] > 0.8


def test_steady_torque_root_by_hand() -> None:
    """The heading root from rolling solves μ(λ) N r [1 + J/((1 − λ) M r²)] = τ."""
    m, r, j, tau = 30.0, 0.2, 0.3, 40.0
    p = params(mass=m, radius=r, inertia=j, torque=tau, surface="dry_concrete", v0=3.0)
    lam = LESSON.readouts(LESSON.initial(p), p)["lam_heading"]
    t_hand = mu_by_hand("dry_concrete", lam) * m * G * r * (1 + j / ((1 - lam) * m * r * r))
    assert math.isclose(t_hand, tau, rel_tol=1e-9)
    traj = run_lesson(LESSON, dict(p), 2.0)  # and the wheel gets there
    assert abs(traj.readouts["lam"][-1] - lam) < 1e-3


def test_braking_heading_root_by_hand_and_a_lock() -> None:
    """Braking at constant slip λ < 0 (θ̇ = (1 + λ) ω*): μ(λ) N r [1 + k (1 + λ)] = τ − τ_b.
    A moderate brake settles there; one beyond every root locks the wheel (heading −1)."""
    kw = {"torque": 0.0, "brake": 8.0, "v0": 6.0, "radius": 0.15, "inertia": 0.05}
    p = params(**kw)
    wp = p.model.wheel
    lam = LESSON.readouts(LESSON.initial(p), p)["lam_heading"]
    assert -p.model.curve.peak()[0] < lam < 0.0
    t_hand = mu_by_hand("dry_asphalt", lam) * wp.N * 0.15 * (1 + wp.k * (1 + lam))
    assert math.isclose(t_hand, -8.0, rel_tol=1e-9)
    traj = run_lesson(LESSON, kw, 0.5)
    assert abs(traj.readouts["lam"][-1] - lam) < 2e-3
    p = params(**{**kw, "brake": 40.0})
    assert LESSON.readouts(LESSON.initial(p), p)["lam_heading"] == -1.0
    assert run_lesson(LESSON, {**kw, "brake": 40.0}, 0.3).readouts["lam"][-1] == -1.0


def test_hysteresis_spinning_wheel_stays_spinning() -> None:
    """Light wheel: after a runaway, a torque just below the max steady torque keeps it on the
    far branch (heading stays near 1), while from rolling the same torque settles left of λ*."""
    kw = {"inertia": 0.01, "mass": 15.0, "surface": "dry_asphalt"}
    p = params(**kw)
    tmax = sc.max_steady_torque(p.model.wheel, p.model.curve)
    lam_star = p.model.curve.peak()[0]
    run = LessonRun(LESSON, {**kw, "torque": round(1.5 * tmax, 1)})
    run.advance(1.0)
    assert run.readouts()["lam"] > 0.9
    run.set(torque=round(0.95 * tmax, 1))
    run.advance(0.5)
    assert run.readouts()["lam"] > 0.8 and run.readouts()["lam_heading"] > 0.8
    fresh = run_lesson(LESSON, {**kw, "torque": round(0.95 * tmax, 1)}, 1.0)
    assert fresh.readouts["lam"][-1] < lam_star


def test_locked_wheel_skids_at_mu_one_g_on_wet_asphalt() -> None:
    kw = {"surface": "wet_asphalt", "radius": 0.2, "mass": 30.0, "inertia": 0.1, "v0": 6.0}
    traj = run_lesson(LESSON, kw, 1.5, action="hard_brake")
    v, thd, lam = traj.state("v"), traj.state("theta_dot"), traj.readouts["lam"]
    assert np.all(thd >= 0.0)
    locked = (thd == 0.0) & (v > 0.05)
    assert np.count_nonzero(locked) > 50
    assert np.all(lam[locked] <= -0.999)
    decel = -np.polyfit(traj.t[locked], v[locked], 1)[0]
    assert math.isclose(decel, mu_by_hand("wet_asphalt", 1.0) * G, rel_tol=1e-3)  # 0.51 g


def test_traction_control_on_snow_holds_below_the_peak() -> None:
    kw = {"surface": "snow", "torque": 20.0, "traction": True, "mass": 20.0, "radius": 0.15}
    traj = run_lesson(LESSON, kw, 2.0)
    lam_star = params(**kw).model.curve.peak()[0]  # 0.06
    lam = traj.readouts["lam"]
    assert np.max(lam) < lam_star
    late = traj.t > 0.5
    assert np.min(traj.readouts["traction_ratio"][late]) > 0.97
    assert np.all(traj.readouts["wheel_torque"] <= 20.0 + 1e-12)
    off = run_lesson(LESSON, {**kw, "traction": False}, 2.0)
    assert off.readouts["lam"][-1] > 0.9
    assert off.readouts["traction_ratio"][-1] < 0.75  # mu(1)/mu* = 0.13/0.19


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    lam=st.floats(-1.0, 1.0),
    tau=st.floats(-100.0, 100.0),
    tau_i=st.floats(-5.0, 120.0),
    thd=st.floats(0.0, 500.0),
)
def test_traction_control_only_limits_the_driver_torque(lam, tau, tau_i, thd) -> None:
    p = params(torque=tau, traction=True, surface="cobblestone_wet")
    v = 0.1 * thd * (1.0 - max(lam, 0.0))
    cmd = sc.wheel_torque(np.array([0.0, v, 0.0, thd, tau_i]), p)
    assert 0.0 <= cmd * math.copysign(1.0, tau) <= abs(tau)  # never more, never the other way
    new = LESSON.step(np.array([0.0, v, 0.0, thd, min(max(tau_i, 0), abs(tau))]), p, LESSON.dt)
    assert 0.0 <= new[4] <= abs(tau)


def test_surface_switch_keeps_the_state_and_moves_the_operating_point() -> None:
    run = LessonRun(LESSON, {"torque": 9.0, "radius": 0.12})
    run.advance(0.5)
    before = run.readouts()
    state = run.state.copy()
    run.apply_action("to_ice")
    after = run.readouts()
    assert np.array_equal(run.state, state)
    assert math.isclose(after["lam"], before["lam"])
    assert math.isclose(after["mu"], mu_by_hand("ice", before["lam"]), rel_tol=1e-12)
    assert after["mu"] < 0.06 < before["mu"]


def _visible(x, y):
    lo, hi = sc.Y_RANGE
    on = (y >= lo) & (y <= hi)
    return x[on], y[on]


def test_curve_plot_shading_markers_and_range() -> None:
    model = params(surface="cobblestone_dry", inertia=0.05, mass=20.0).model
    wp = model.wheel
    lam_star, mu_star = model.curve.peak()  # 0.40, 1.00
    trail = np.array([0.1, 0.15, 0.22])
    cols = sc.curve_plot_data(model, 0.25, trail, 0.55, 30.0)
    x, stable, unstable, mu, lines, ask, tr, head, now = cols
    assert len({len(a) for a in cols}) == 1 and all(np.all(np.isfinite(a)) for a in cols)
    assert np.all(np.diff(x) >= 0.0)  # uPlot needs sorted x
    assert x[0] == -x[-1] == -1.0  # 3 lambda* = 1.2, capped at the whole range
    hand = np.array([mu_by_hand("cobblestone_dry", s) for s in x])
    assert np.allclose(mu, hand, atol=1e-12)
    # the fills: mu inside +-lambda* (stable) or outside (unstable), 0 where not theirs
    inner, outer = np.abs(x) < lam_star - 1e-12, np.abs(x) > lam_star + 1e-12
    assert np.allclose(stable[inner], hand[inner]) and np.all(stable[outer] == 0.0)
    assert np.allclose(unstable[outer], hand[outer]) and np.all(unstable[inner] == 0.0)
    # at +lambda* the stable fill drops from mu* to 0 and the unstable one rises from 0 to mu*
    at = np.nonzero(np.isclose(x, lam_star, atol=1e-12))[0]
    assert np.allclose(stable[at], [mu_star, 0.0]) and np.allclose(unstable[at], [0.0, mu_star])
    jumps = np.nonzero(np.diff(lines))[0]  # the dashed lines cross the chart only at ±λ*
    assert np.allclose(x[jumps], [-lam_star, lam_star]) and np.array_equal(x[jumps], x[jumps + 1])
    assert np.all(np.abs(lines) > sc.Y_RANGE[1])
    # the torque curve: tau / (N r (1 + k / (1 - lambda))) for lambda >= 0
    pos = (x >= 0.0) & (x < 0.99)
    k = 0.05 / (20.0 * 0.01)
    assert np.allclose(ask[pos], 30.0 / (wp.N * 0.1 * (1 + k / (1 - x[pos]))))
    for col, want in ((tr, trail), (head, [0.55]), (now, [0.25])):  # the dots sit on the curve
        xv, yv = _visible(x, col)
        assert np.allclose(xv, want)
        assert np.allclose(yv, [mu_by_hand("cobblestone_dry", s) for s in want])
    # dry asphalt, rolling: the axis spans 3 lambda* = 0.51 and widens to show a far point
    dry = params().model
    assert math.isclose(sc.curve_plot_data(dry, 0.02, trail, 0.03, 7.0)[0][-1], 0.51, rel_tol=1e-3)
    assert math.isclose(sc.curve_plot_data(dry, 0.02, trail, 0.9, 7.0)[0][-1], 0.972)
    assert np.all(sc.curve_plot_data(dry, 0.02, trail, None, None)[5] < sc.Y_RANGE[0])


def _fake_view(fake_scene):
    rec = fake_scene()
    return ViewContext(scene=rec, gui=rec, client=rec)


def test_paused_torque_and_brake_changes_show_on_the_plot_at_once(fake_scene) -> None:
    """Paused, no step: the lab redraws with the new parameters; the orange torque curve and
    the heading ring move to the new steady slip, which solves T(λ) = τ by hand (a negative
    torque or the brake while rolling forward: a braking slip)."""
    view = _fake_view(fake_scene)
    run = LessonRun(LESSON)
    h = sc.build(view, run.params)
    run.advance(0.3)
    run.pause()
    state = run.state.copy()
    wp = run.params.model.wheel
    for kw in ({"torque": 12.0}, {"torque": -12.0}, {"torque": 0.0, "brake": 5.0}):
        p = run.params.replace(**kw)
        sc.draw(view, h, state, p, run.history)
        x, *_, ask, _, head, _ = h["curve_plot"].data
        net = kw["torque"] - kw.get("brake", 0.0)  # along the motion (forward): -12 brakes
        lam_h = float(_visible(x, head)[0][0])
        rho = 1 / (1 - lam_h) if lam_h >= 0 else 1 + lam_h
        want = net / (wp.N * 0.1 * (1 + wp.k * rho))  # T(lam_h) = net, by hand
        assert math.isclose(mu_by_hand("dry_asphalt", lam_h), want, rel_tol=1e-7)
        assert (lam_h > 0) == (net > 0)
        i = int(np.argmin(np.abs(x - 0.05)))
        r05 = 1 / (1 - x[i]) if x[i] >= 0 else 1 + x[i]
        assert math.isclose(ask[i], net / (wp.N * 0.1 * (1 + wp.k * r05)), rel_tol=1e-9)
    assert np.array_equal(run.state, state)


def test_labels_below_the_wheels_do_not_overlap(fake_scene) -> None:
    """The ghost's label ends (top-right anchor) left of the gap between the wheels, the
    wheel's starts (top-left) right of it, at every radius."""
    labels: dict[str, dict] = {}

    class Scene(fake_scene):
        def add_label(self, name, **kw):
            labels[name] = kw
            return fake_scene.__getattr__(self, "add_label")(name, **kw)

    rec = Scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    for r in (0.05, 0.3):
        p = params(radius=r)
        h = sc.build(view, p)
        sc.draw(view, h, LESSON.initial(p), p, None)
        ghost, wheel = h["ghost_label"].position, h["wheel_label"].position
        assert labels["/ghost/label"]["anchor"] == "top-right"
        assert labels["/robot/label"]["anchor"] == "top-left"
        assert math.isclose(ghost[0], -2 * r) and math.isclose(wheel[0], -r)  # a gap of r


def test_equation_has_the_numbers() -> None:
    p = params(radius=0.12, mass=20.0, surface="wet_asphalt")
    text = sc.equation(np.array([0.0, -2.4, 0.0, -25.0, 0.0]), p)  # backwards, spinning
    a, b = 0.12 * 25.0, 2.4  # |r theta_dot| = 3.00 m/s, |v| = 2.40 m/s
    lam = (a - b) / a  # 0.200
    mu = mu_by_hand("wet_asphalt", lam)
    assert f"({a:.2f} − {b:.2f}) / {a:.2f} m/s = {lam:.3f}" in text
    assert f"{mu:.3f} · {20 * G:.1f} N = {mu * 20 * G:.1f} N" in text
    assert len(text.splitlines()) == 2
    text = sc.equation(np.array([0.0, 2.0, 0.0, -5.0, 0.0]), p)
    assert "against the motion" in text and "λ = −1" in text


# --- exercises: each passes on a run that does it and fails on one that does not -----------
def test_exercise_runaway() -> None:
    v = go(2.0, "floor_it").check_exercise("runaway")
    assert v.passed and "ran on to 0.94" in v.message and "0.67 μ* N" in v.message
    v = go(2.0).check_exercise("runaway")  # 7 N m: left of the peak
    assert not v.passed and "λ* = 0.170" in v.message
    v = go(2.0, "floor_it", traction=True).check_exercise("runaway")
    assert not v.passed


def test_exercise_brake_lock() -> None:
    v = go(1.0, "hard_brake", v0=10.0).check_exercise("brake-lock")
    assert v.passed and "v = 9.8 m/s" in v.message and "λ = −1" in v.message
    assert not go(1.0, v0=10.0).check_exercise("brake-lock").passed  # no brake
    v = go(1.0, "hard_brake").check_exercise("brake-lock")  # locks, but from 2 m/s
    assert not v.passed and "from 1.8 m/s" in v.message
    v = go(1.0, "hard_brake", v0=-10.0).check_exercise("brake-lock")  # rolling backwards
    assert v.passed and "v = -9.8 m/s" in v.message


def test_exercise_reverse() -> None:
    run = go(1.0, torque=-40.0)
    v = run.check_exercise("reverse")
    out = run.readouts()
    assert v.passed and f"Slip λ = {out['lam']:.3f}" in v.message
    assert f"(θ̇ − ω*)/y = {out['lam_slide']:.3f}" in v.message and out["lam_slide"] > 10
    assert not go(1.0).check_exercise("reverse").passed
    v = go(3.0, torque=-3.0).check_exercise("reverse")  # backwards, but hardly any slip
    assert not v.passed and "nearly agree" in v.message


def test_exercise_traction_control() -> None:
    v = go(2.0, "floor_it", traction=True).check_exercise("traction-control")
    assert v.passed and "λ ≤ 0.153" in v.message and "0.998 μ* N" in v.message
    assert not go(2.0, "floor_it").check_exercise("traction-control").passed
    v = go(1.0, "floor_it", traction=True).check_exercise("traction-control")
    assert not v.passed and "1.5 s" in v.message
    assert go(2.0, "floor_it", traction=True, torque=-7.0).check_exercise("traction-control").passed


def test_exercise_judges_do_not_raise_on_a_fresh_run() -> None:
    run = LessonRun("slip-curve")
    for ex in LESSON.exercises:
        assert not run.check_exercise(ex.id).passed


def test_prompts_name_real_labels() -> None:
    """Every 'quoted' name in a prompt is a readout, slider or button label as shown."""
    shown = [r.label for r in LESSON.readout_specs] + [p.label for p in LESSON.params]
    shown += [a.label for a in LESSON.actions]
    assert len(LESSON.exercises) >= 3
    for ex in LESSON.exercises:
        for name in re.findall(r"'([^']+)'|\"([^\"]+)\"", ex.prompt):
            quoted = name[0] or name[1]
            assert any(label.startswith(quoted) for label in shown), (ex.id, quoted)
