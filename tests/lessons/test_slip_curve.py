"""Lesson-specific physics tests for ``slip-curve`` at non-default values.

Independent derivations: the slip ratio and Burckhardt μ by hand from the table coefficients;
the angular-momentum balance M r Δv + J Δθ̇ = τ Δt (the traction force cancels); the steady
torque T(λ) written out by hand; the locked-wheel deceleration μ(1) g.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import slip_curve as sc
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.physics.slip import BURCKHARDT_TABLE

LESSON = registry.get("slip-curve")
G = 9.81


def params(**kw):
    return LESSON.defaults().replace(**LESSON.validate(kw))


def mu_by_hand(surface: str, lam: float) -> float:
    c1, c2, c3 = BURCKHARDT_TABLE[surface]
    m = abs(lam)
    return math.copysign(c1 * (1.0 - math.exp(-c2 * m)) - c3 * m, lam)


def test_readouts_at_a_hand_built_state() -> None:
    # r = 0.12 m, v = 2.4 m/s -> omega* = 20 rad/s; theta_dot = 30 rad/s -> lambda = 10/30
    p = params(radius=0.12, mass=20.0, surface="wet_asphalt", inertia=0.05)
    out = LESSON.readouts(np.array([1.0, 2.4, 0.3, 30.0, 7.0]), p)
    lam = 1.0 / 3.0
    mu = mu_by_hand("wet_asphalt", lam)
    assert math.isclose(out["lam"], lam, rel_tol=1e-12)
    assert math.isclose(out["mu"], mu, rel_tol=1e-12)
    assert math.isclose(out["force"], mu * 20.0 * G, rel_tol=1e-12)
    assert math.isclose(out["omega_star"], 20.0, rel_tol=1e-12)
    assert math.isclose(out["k"], 0.05 / (20.0 * 0.12**2), rel_tol=1e-12)
    c1, c2, c3 = BURCKHARDT_TABLE["wet_asphalt"]
    lam_star = math.log(c1 * c2 / c3) / c2
    assert math.isclose(out["lam_star"], lam_star, rel_tol=1e-12)
    assert out["lam"] > lam_star and "past the peak" in out["status"]


def test_normal_load_override() -> None:
    p = params(load_from_mass=False, normal_load=300.0, mass=10.0)
    out = LESSON.readouts(np.array([0.0, 1.0, 0.0, 11.0, 7.0]), p)  # r = 0.1: lambda = 1/11
    assert math.isclose(out["normal"], 300.0)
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
    out = LESSON.readouts(LESSON.initial(p), p)
    lam = out["lam_heading"]
    assert lam is not None and math.isclose(lam, out["lam_steady"], abs_tol=1e-12)
    t_hand = mu_by_hand("dry_concrete", lam) * m * G * r * (1 + j / ((1 - lam) * m * r * r))
    assert math.isclose(t_hand, tau, rel_tol=1e-9)
    # and the wheel gets there: run, compare
    traj = run_lesson(LESSON, dict(p), 2.0)
    assert abs(traj.readouts["lam"][-1] - lam) < 1e-3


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
    tau=st.floats(0.0, 100.0),
    tau_i=st.floats(-5.0, 120.0),
    thd=st.floats(0.0, 500.0),
)
def test_traction_control_only_limits_the_driver_torque(lam, tau, tau_i, thd) -> None:
    p = params(torque=tau, traction=True, surface="cobblestone_wet")
    v = 0.1 * thd * (1.0 - max(lam, 0.0))
    cmd = sc.wheel_torque(np.array([0.0, v, 0.0, thd, tau_i]), p)
    assert 0.0 <= cmd <= tau
    new = LESSON.step(np.array([0.0, v, 0.0, thd, min(max(tau_i, 0), tau)]), p, LESSON.dt)
    assert 0.0 <= new[4] <= tau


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


def test_curve_plot_data_split_and_markers() -> None:
    model = params(surface="cobblestone_dry").model
    lam_star, mu_star = model.curve.peak()
    x, stable, unstable, op, head = sc.curve_plot_data(model, 0.25, 0.55)
    assert len({len(a) for a in (x, stable, unstable, op, head)}) == 1
    assert np.all(np.diff(x) >= 0.0)
    assert all(np.all(np.isfinite(a)) for a in (x, stable, unstable, op, head))
    lo, hi = sc.Y_RANGE
    on = (stable >= lo) & (stable <= hi)
    assert np.all(np.abs(x[on]) <= lam_star + 1e-12)  # stable series only inside ±lambda*
    mu_on = np.array([mu_by_hand("cobblestone_dry", s) for s in x[on]])
    assert np.allclose(stable[on], mu_on, atol=1e-12)
    on_u = (unstable >= lo) & (unstable <= hi)
    assert np.all(np.abs(x[on_u]) >= lam_star - 1e-12)
    # the markers are visible exactly at (0.25, mu(0.25)) and (0.55, mu(0.55))
    vis = (op >= lo) & (op <= hi)
    assert np.allclose(x[vis], 0.25) and np.allclose(op[vis], mu_by_hand("cobblestone_dry", 0.25))
    vis = (head >= lo) & (head <= hi)
    assert np.allclose(x[vis], 0.55)
    assert np.allclose(head[vis], mu_by_hand("cobblestone_dry", 0.55))
    assert mu_star <= hi  # the peak fits in the fixed y range


def test_no_steady_readouts_with_drag_or_braking() -> None:
    p = params(drag=0.5)
    assert LESSON.readouts(LESSON.initial(p), p)["lam_heading"] is None
    p = params(brake=30.0, v0=5.0)
    out = LESSON.readouts(LESSON.initial(p), p)
    assert out["lam_heading"] is None and out["lam_steady"] is None
