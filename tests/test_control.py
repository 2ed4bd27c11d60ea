"""Tests for the controllers, trajectories and closed-loop simulation (slides 21-22)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wmr_lab.physics.control import (
    KV_DEFAULT,
    Circle,
    FigureEight,
    ModelBasedController,
    PIDController,
    Ramp,
    pid_damping,
    pid_ramp_error_linear,
    simulate,
)
from wmr_lab.physics.platform import PlatformParams

P = PlatformParams()


def test_damping_ratio_by_hand():
    d = pid_damping(P)
    # m_eff = M_p + I_w * 1.5 / r^2 (translation), I_p + I_w * 3 L^2 / r^2 (yaw)
    m_xy, m_psi = 50 + 2 * 1.5 / 0.01, 5 + 2 * 3 * 0.25 / 0.01
    assert d["x"]["m_eff"] == pytest.approx(m_xy) and d["psi"]["m_eff"] == pytest.approx(m_psi)
    assert d["x"]["zeta"] == pytest.approx(1 / math.sqrt(350.0), rel=1e-12)  # 0.0535
    assert d["psi"]["zeta"] == pytest.approx(1 / math.sqrt(155.0), rel=1e-12)  # 0.0803
    assert d["x"]["omega_n"] == pytest.approx(math.sqrt(15 / 350))
    assert d["model_based_zeta"] == pytest.approx(1.0)
    # the poles are roots of m s^3 + Kv s^2 + Kp s + Ki
    for z in d["x"]["poles"]:
        assert abs(350 * z**3 + KV_DEFAULT * z**2 + 15 * z + 0.1) < 1e-9
    assert 0 < d["x"]["zeta_with_integral"] < d["x"]["zeta"]


@settings(max_examples=50, deadline=None)
@given(t=st.floats(0.0, 30.0))
def test_trajectory_derivatives_consistent(t):
    h = 1e-5
    for traj in (
        Ramp(speed=0.3, direction=0.7, start=(1.0, -2.0)),
        Circle(radius=2.0, speed=1.3, face_velocity=True),
        FigureEight(size=1.5, period=13.0),
    ):
        X, Xd, Xdd = traj(t + h)
        Xm, Xdm, _ = traj(t - h) if t > h else traj(t)
        if t > h:
            np.testing.assert_allclose((X - Xm) / (2 * h), traj(t)[1], atol=1e-6)
            np.testing.assert_allclose((Xd - Xdm) / (2 * h), traj(t)[2], atol=1e-5)


def test_circle_geometry():
    c = Circle(radius=2.0, speed=1.0)
    for t in (0.0, 1.0, 5.5):
        X, Xd, Xdd = c(t)
        assert math.hypot(X[0] - c.center[0], X[1] - c.center[1]) == pytest.approx(2.0)
        assert np.hypot(*Xd[:2]) == pytest.approx(1.0)
        assert np.hypot(*Xdd[:2]) == pytest.approx(0.5)  # v^2 / R
    np.testing.assert_allclose(c(0.0)[0], [0, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    "traj",
    [
        Circle(radius=2.0, speed=1.0),
        Circle(radius=2.0, speed=0.8, face_velocity=True),  # exercises the omega x v term
        FigureEight(size=2.0, period=15.0),
    ],
)
def test_model_based_tracks_exactly_on_ideal_plant(traj):
    mb = ModelBasedController(P)
    r = simulate(mb, traj, "ideal", t_end=8.0, dt=0.1, method="DOP853", rtol=1e-11, atol=1e-12)
    assert np.abs(r.errors).max() < 1e-6


def test_model_based_without_omega_cross_v_term_would_not_track():
    """Independent check that the body-frame acceleration needs omega x v: integrate the
    ideal plant with a controller that omits it and see a real error."""

    class NoCross(ModelBasedController):
        def body_acceleration(self, state, ref):
            a = super().body_acceleration(state, ref)
            u, v, om = state[3], state[4], state[5]
            return a - np.array([om * v, -om * u, 0.0])

    traj = Circle(radius=2.0, speed=0.8, face_velocity=True)
    r = simulate(NoCross(P), traj, "ideal", t_end=8.0, dt=0.1, method="DOP853", rtol=1e-10)
    assert np.abs(r.errors[:, :2]).max() > 0.005


def test_model_based_fixed_step_error_is_first_order_in_dt():
    mb = ModelBasedController(P)
    traj = Circle(radius=2.0, speed=1.0)
    e = [
        np.abs(simulate(mb, traj, "ideal", t_end=6.0, dt=dt).errors).max()
        for dt in (0.02, 0.01, 0.005)
    ]
    assert e[2] < e[1] < e[0] < 0.01
    assert 1.6 < e[0] / e[1] < 2.5


@pytest.mark.parametrize("plant", ["ideal", "slip"])
def test_pid_ramp_error_matches_linear_theory_and_scales_with_speed(plant):
    pid = PIDController(P)
    t_end = 15.0
    maxes = []
    for v in (0.05, 0.2):
        r = simulate(
            pid,
            Ramp(speed=v),
            plant,
            0.8,
            t_end=t_end,
            dt=0.1,
            method="DOP853" if plant == "ideal" else "LSODA",
            start="rest",
            rtol=1e-9,
            atol=1e-11,
        )
        lin = pid_ramp_error_linear(r.t, v, P.M_star[0, 0])
        tol = 1e-6 if plant == "ideal" else 2e-3 * v
        np.testing.assert_allclose(r.error_x, lin, atol=tol)
        assert np.abs(r.error_y).max() < 1e-9  # mirror symmetry about x
        maxes.append(np.abs(r.error_x).max())
    assert maxes[1] / maxes[0] == pytest.approx(4.0, rel=2e-3)
    # linear theory: first peak ~ v / omega_d exp(-zeta omega_n t_peak), about 4.43 s x v
    assert maxes[0] / 0.05 == pytest.approx(4.43, abs=0.02)


def test_pid_ramp_linear_theory_by_hand_at_small_time():
    # Taylor series of m e'' + Kv e' + Kp e + Ki int e = 0 with e(0) = 0, e'(0) = v:
    # e''(0) = -Kv v / m, e'''(0) = (Kv^2 / m - Kp) v / m
    m, v, t, kv = 350.0, 0.1, 0.05, KV_DEFAULT
    e = pid_ramp_error_linear([t], v, m)[0]
    taylor = v * t - kv * v / (2 * m) * t**2 + (kv**2 / m - 15.0) * v / m * t**3 / 6
    assert e == pytest.approx(taylor, rel=1e-7)


def test_fixed_step_converges_to_continuous_on_slip_plant():
    mb = ModelBasedController(P)
    traj = Circle(radius=2.0, speed=1.0)
    ref = simulate(
        mb, traj, "slip", 0.2, t_end=4.0, dt=0.05, method="LSODA", rtol=1e-10, atol=1e-12
    )
    diffs = []
    for dt in (0.01, 0.005, 0.0025):
        r = simulate(mb, traj, "slip", 0.2, t_end=4.0, dt=dt)
        k = round(0.05 / dt)
        diffs.append(np.abs(r.states[::k, :6] - ref.states[:, :6]).max())
    assert diffs[2] < diffs[1] < diffs[0] < 5e-3


def test_circle_lost_above_traction_limit_and_tracked_below():
    mb = ModelBasedController(P)
    vmax = math.sqrt(0.5 * 0.2 * 9.81 * 2.0)
    below, above = (
        simulate(
            mb,
            Circle(speed=f * vmax),
            "slip",
            0.2,
            t_end=8.0,
            dt=0.05,
            method="LSODA",
            rtol=1e-6,
            atol=1e-8,
        )
        for f in (0.9, 1.1)
    )
    assert np.abs(below.radial).max() < 0.01 and np.abs(below.lambdas).max() < 0.17
    assert np.abs(above.radial).max() > 0.5 and np.abs(above.lambdas).max() == pytest.approx(1.0)


def test_pid_torque_is_R_inverse_transpose_of_body_force():
    pid = PIDController(P, Kp=15.0, Kv=0.0, Ki=0.0)
    psi = 0.6
    state = np.array([0.0, 0.0, psi, 0.0, 0.0, 0.0])
    ref = (np.array([1.0, 2.0, psi]), np.zeros(3), np.zeros(3))
    tau = pid.torque(state, ref, np.zeros(3))
    # world force (15, 30) seen from a body rotated by psi
    fb = np.array(
        [15 * math.cos(psi) + 30 * math.sin(psi), -15 * math.sin(psi) + 30 * math.cos(psi), 0]
    )
    np.testing.assert_allclose(P.R.T @ tau, fb, atol=1e-9)


def test_bad_arguments():
    mb = ModelBasedController(P)
    with pytest.raises(ValueError, match="plant"):
        simulate(mb, Ramp(), plant="nope")
    with pytest.raises(ValueError, match="method"):
        simulate(mb, Ramp(), method="nope", t_end=0.1)
    with pytest.raises(ValueError, match="start"):
        simulate(mb, Ramp(), start="nope", t_end=0.1)
    with pytest.raises(ValueError, match="radius"):
        Circle(radius=-1.0)
    with pytest.raises(ValueError, match="speed"):
        Ramp(speed=float("nan"))
    with pytest.raises(ValueError, match="Kp"):
        PIDController(P, Kp=-1.0)
    with pytest.raises(ValueError, match="period"):
        FigureEight(period=0.0)


# ----------------------------------------------------------------------------- live step
def _fd_torque_jacobian(c, y, ref, z, h=1e-6):
    cols = []
    for j in range(6 + c.n_internal):
        yp, ym, zp, zm = y.copy(), y.copy(), z.copy(), z.copy()
        if j < 6:
            yp[j] += h
            ym[j] -= h
        else:
            zp[j - 6] += h
            zm[j - 6] -= h
        cols.append((c.torque(yp, ref, zp) - c.torque(ym, ref, zm)) / (2 * h))
    return np.array(cols).T


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_torque_jacobians_match_finite_differences(seed):
    rng = np.random.default_rng(seed)
    plant = PlatformParams(M_p=60.0, I_w=1.7, drag=0.3, drag_rot=0.2)
    gains = {"Kp": (10.0, 12.0, 14.0), "Kv": (5.0, 6.0, 7.0)}
    ref = Circle(radius=2.0, speed=1.3, face_velocity=True)(float(rng.uniform(0, 10)))
    y, z = rng.normal(size=12), rng.normal(size=3)
    for c in (
        ModelBasedController(plant, **gains),
        PIDController(plant, Ki=(0.1, 0.2, 0.3), **gains),
    ):
        J = c.torque_jacobian(y, ref, z)
        np.testing.assert_allclose(
            J, _fd_torque_jacobian(c, y, ref, z), atol=1e-6 * np.abs(J).max()
        )


def test_ramp_velocity_is_right_continuous():
    r = Ramp(speed=0.3, duration=2.0)
    assert r(0.0)[1][0] == 0.3 and r(1.0)[1][0] == 0.3 and r(-0.1)[1][0] == 0.0
    assert r(2.0)[1][0] == 0.0 and r(2.0 - 1e-12)[1][0] == 0.0  # round-off counts as stopped
    assert r(2.0 - 1e-6)[1][0] == 0.3 and r(5.0)[0][0] == pytest.approx(0.6)


def test_live_step_follows_the_continuous_loop_near_the_traction_limit():
    """At 0.97 v_max the circle is held (LSODA): the live step at 1/60 s agrees within 1 %;
    the first-order implicit Euler step with a held controller errs by tens of percent."""
    mb = ModelBasedController(P)
    traj = Circle(radius=2.0, speed=0.97 * math.sqrt(0.5 * 0.3 * 9.81 * 2.0))
    kw = {"t_end": 7.0, "dt": 1 / 60}
    ref = simulate(mb, traj, "slip", 0.3, method="LSODA", rtol=1e-9, atol=1e-11, **kw)
    live = simulate(mb, traj, "slip", 0.3, method="live", **kw)
    old = simulate(mb, traj, "slip", 0.3, **kw)
    e_ref, e_live, e_old = (r.max_errors()["radial"] for r in (ref, live, old))
    assert np.abs(ref.lambdas).max() < 0.17 and np.abs(live.lambdas).max() < 0.17
    assert e_live == pytest.approx(e_ref, rel=0.01)
    assert abs(e_old / e_ref - 1.0) > 0.2


def test_live_step_ramp_stop_and_start_from_rest_match_the_continuous_loop():
    """A ramp's stop on a step boundary (the reference velocity jumps) and a start from rest
    (the slip jumps): the live step's slip and errors are the continuous loop's."""
    plant = PlatformParams(M_p=87.0, I_p=10.55, I_w=3.11)
    cases = (
        (PIDController(plant, Kp=31.65, Kv=14.13, Ki=0.8), Ramp(1.925, duration=125 / 60), 0.51),
        (ModelBasedController(plant), Ramp(0.8, duration=5.0), 0.3),
    )
    for c, traj, mu in cases:
        kw = {"t_end": 3.0, "dt": 1 / 60, "params": plant, "start": "rest"}
        ref = simulate(c, traj, "slip", mu, method="LSODA", rtol=1e-9, atol=1e-11, **kw)
        live = simulate(c, traj, "slip", mu, method="live", **kw)
        lam_ref, lam = np.abs(ref.lambdas).max(), np.abs(live.lambdas).max()
        assert lam == pytest.approx(lam_ref, rel=0.1, abs=1e-3)
        assert live.max_errors()["radial"] == pytest.approx(ref.max_errors()["radial"], rel=0.01)


def test_substeps_only_where_the_slip_changes_fast():
    from wmr_lab.physics.control import closed_loop_step, substeps_for
    from wmr_lab.physics.platform import platform_rhs, rolling_state
    from wmr_lab.physics.slip import scalable

    mb, crv = ModelBasedController(P), scalable(0.8)
    circle = Circle(radius=2.0, speed=1.0)
    y = rolling_state((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), P)
    for k in range(30):  # let the slip settle on the circle
        y, _ = closed_loop_step(mb, circle, P, crv, y, np.zeros(0), k / 60, 1 / 60)
    f = platform_rhs(y, mb.torque(y, circle(0.5)), P, crv)
    assert substeps_for(y, f, P, 1 / 60) == 2
    rest = rolling_state((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), P)
    ramp = Ramp(1.0, duration=4.0)
    f = platform_rhs(rest, mb.torque(rest, ramp(0.0)), P, crv)
    assert substeps_for(rest, f, P, 1 / 60) > 8  # from rest the slip jumps


def test_ideal_closed_loop_tracks_exactly():
    mb = ModelBasedController(P)
    for traj in (Circle(radius=2.0, speed=1.3, face_velocity=True), FigureEight(2.0, 15.0)):
        r = simulate(mb, traj, "ideal", t_end=10.0, dt=1 / 60, method="live")
        assert np.abs(r.errors).max() < 1e-6
