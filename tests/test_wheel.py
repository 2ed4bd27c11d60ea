"""Tests for wmr_lab.physics.wheel: single-wheel dynamics with slip (slide 18)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from wmr_lab.physics.integrate import integrate_reference, numerical_jacobian
from wmr_lab.physics.slip import burckhardt, scalable
from wmr_lab.physics.wheel import (
    WheelParams,
    kinetic_energy,
    max_steady_torque,
    steady_state_slip,
    steady_torque,
    stiff_eigenvalue,
    stiff_eigenvalue_estimate,
    wheel_jacobian,
    wheel_powers,
    wheel_rhs,
    wheel_slip,
    wheel_step,
)

P = WheelParams(mass=12.5, radius=0.1, inertia=0.02)  # k = J/(M r^2) = 0.16, N = 122.625 N
DRY = burckhardt("dry_asphalt")
LOW = scalable(0.2)
G = 9.81


def reference(y0, tau, params, curve, t_end, t_eval=None, tau_brake=0.0):
    def f(y):
        return wheel_rhs(y, tau, params, curve, tau_brake)

    def jac(y):
        return wheel_jacobian(y, tau, params, curve, tau_brake)

    return integrate_reference(f, y0, t_end, t_eval, method="LSODA", jac=jac)


def run(y0, tau, tau_brake, params, curve, t_end, dt, method="rosenbrock"):
    n = int(round(t_end / dt))
    out = np.empty((n + 1, 4))
    out[0] = y = np.asarray(y0, dtype=float)
    for i in range(n):
        y = wheel_step(y, tau, tau_brake, params, curve, dt, method)
        out[i + 1] = y
    return out


# ------------------------------------------------------------------ steady state


@pytest.mark.parametrize("curve", [DRY, LOW], ids=["dry_asphalt", "mu_peak_0.2"])
@pytest.mark.parametrize("fraction", [0.3, 0.8, 1.05])
def test_steady_state_slip_matches_simulation(curve, fraction):
    tau = fraction * curve.mu_peak * P.N * P.radius
    lam, exists = steady_state_slip(tau, P, curve)
    assert exists
    # independent check of the root: in steady driving v_dot = mu N / M and
    # theta_ddot = v_dot / (r (1 - lam)); the torque balance J theta_ddot + F r must give tau
    v_dot = float(curve.mu(lam)) * P.N / P.mass
    theta_ddot = v_dot / (P.radius * (1.0 - lam))
    assert P.inertia * theta_ddot + float(curve.mu(lam)) * P.N * P.radius == pytest.approx(tau)
    # the simulated wheel, started from rest, settles there
    _, y = reference(np.zeros(4), tau, P, curve, 3.0, [3.0])
    assert wheel_slip(y[-1], P) == pytest.approx(lam, abs=1e-6)
    # and so does the live-stepping scheme at 60 Hz
    y60 = run(np.zeros(4), tau, 0.0, P, curve, 3.0, 1 / 60)
    assert wheel_slip(y60[-1], P) == pytest.approx(lam, abs=1e-6)
    assert curve.stable(lam)


def test_steady_slip_mirrors_in_reverse():
    tau = 9.0
    lam, ok = steady_state_slip(tau, P, DRY)
    lam_r, ok_r = steady_state_slip(-tau, P, DRY)
    assert ok and ok_r and lam_r == -lam
    _, y = reference(np.zeros(4), -tau, P, DRY, 3.0, [3.0])
    assert y[-1, 1] < 0 and y[-1, 3] < 0
    assert wheel_slip(y[-1], P) == pytest.approx(-lam, abs=1e-6)
    assert steady_state_slip(0.0, P, DRY) == (0.0, True)


def test_max_steady_torque_and_runaway():
    t_max = max_steady_torque(P, DRY)
    lam_star, mu_star = DRY.peak()
    # the bracket [1 + k/(1 - lam)] rises, so the torque peak lies past lambda*, above mu* N r
    assert t_max > mu_star * P.N * P.radius * (1 + P.k / (1 - lam_star)) - 1e-9
    lam_grid = np.linspace(0, 0.5, 50001)
    assert t_max == pytest.approx(np.max(steady_torque(lam_grid, P, DRY)), rel=1e-9)
    # just below: a steady slip on the rising branch, before the torque peak
    lam_below, _ = steady_state_slip(0.99 * t_max, P, DRY)
    assert lam_below < 0.3
    # above: the wheel leaves the rising branch, lambda ends far past lambda*
    tau = 1.1 * t_max
    lam_far, exists = steady_state_slip(tau, P, DRY)
    assert exists and lam_far > lam_star + 0.5
    _, y = reference(np.zeros(4), tau, P, DRY, 40.0, [1.0, 40.0])
    assert wheel_slip(y[0], P) > lam_star + 0.3
    assert wheel_slip(y[-1], P) == pytest.approx(lam_far, abs=2e-3)
    assert not DRY.stable(wheel_slip(y[-1], P))  # settled on the falling side of mu


def test_small_inertia_peak_torque_is_mu_star_N_r_and_slip_runs_to_one():
    p = WheelParams(mass=12.5, radius=0.1, inertia=1.25e-4)  # k = 1e-3
    mu_nr = DRY.mu_peak * p.N * p.radius
    t_max = max_steady_torque(p, DRY)
    assert t_max / mu_nr == pytest.approx(1.0, abs=2e-3)
    tau = 1.05 * t_max
    lam, _ = steady_state_slip(tau, p, DRY)
    # far root from the derivation: 1 - lam ~ k mu(1) / (tau/(N r) - mu(1))
    mu1 = DRY.mu(1.0)
    assert 1 - lam == pytest.approx(p.k * mu1 / (tau / (p.N * p.radius) - mu1), rel=0.05)
    _, y = reference(np.zeros(4), tau, p, DRY, 5.0, [5.0])
    assert wheel_slip(y[-1], p) > 0.99


def test_heavy_wheel_settles_on_falling_side():
    # the lecture's platform wheel: J = 2 kg m^2 under a third of 50 kg, r = 0.1 m: k = 12
    p = WheelParams(mass=50 / 3, radius=0.1, inertia=2.0)
    assert p.k == pytest.approx(12.0)
    assert max_steady_torque(p, DRY) == math.inf  # T(lambda) monotone: no runaway
    tau = steady_torque(0.5, p, DRY)
    lam, exists = steady_state_slip(tau, p, DRY)
    assert exists and lam == pytest.approx(0.5, abs=1e-9)
    assert not DRY.stable(lam)  # dmu/dlambda < 0 there, yet the wheel settles
    _, y = reference(np.zeros(4), tau, p, DRY, 30.0, [30.0])
    assert wheel_slip(y[-1], p) == pytest.approx(0.5, abs=1e-4)


# ------------------------------------------------------------------ energy


def _energy_residual(y0, tau, tau_brake, dt, t_end):
    ys = run(y0, tau, tau_brake, P, DRY, t_end, dt)
    pw = [wheel_powers(s, tau, tau_brake, P, DRY) for s in ys]

    def integral(key):
        a = np.array([q[key] for q in pw])
        return float(np.sum(0.5 * (a[1:] + a[:-1])) * dt), a

    work, _ = integral("input")
    slip, slip_power = integral("slip")
    brake, brake_power = integral("brake")
    d_ke = kinetic_energy(ys[-1], P) - kinetic_energy(ys[0], P)
    assert np.all(slip_power >= 0.0) and np.all(brake_power >= 0.0)
    return work - d_ke - slip - brake, abs(work) + abs(d_ke)


@pytest.mark.parametrize(
    ("name", "y0", "tau", "tau_brake"),
    [
        ("driving", [0.0, 0.0, 0.0, 0.0], 12.0, 0.0),
        ("reverse", [0.0, 0.0, 0.0, 0.0], -12.0, 0.0),
        ("runaway", [0.0, 0.0, 0.0, 0.0], 20.0, 0.0),
        ("braking", [0.0, 10.0, 0.0, 100.0], 0.0, 30.0),
        ("drive_against_brake", [0.0, 2.0, 0.0, 25.0], 6.0, 4.0),
    ],
)
def test_energy_balance_closes_as_dt_shrinks(name, y0, tau, tau_brake):
    res = [_energy_residual(y0, tau, tau_brake, dt, 2.0) for dt in (1 / 60, 1 / 240, 1 / 960)]
    errs = [abs(r) / scale for r, scale in res]
    assert errs[2] < 2e-3, errs
    assert errs[1] < errs[0] and errs[2] < errs[1], errs


# ------------------------------------------------------------------ brake


def test_hard_brake_locks_wheel_and_never_reverses_it():
    mu1 = DRY.mu(1.0)
    assert 30.0 > mu1 * P.N * P.radius  # the brake can hold against the skid torque
    y0 = [0.0, 10.0, 0.0, 100.0]  # rolling at 10 m/s
    dt = 1 / 240
    ys = run(y0, 0.0, 30.0, P, DRY, 2.0, dt)
    assert np.all(ys[:, 3] >= 0.0)  # never spun backwards
    locked = np.nonzero(ys[:, 3] == 0.0)[0]
    # locks after ~ theta_dot0 J / (tau_b - mu* N r) = 100 * 0.02 / (30 - 14.35) = 0.128 s
    assert locked.size > 0
    assert locked[0] * dt == pytest.approx(100 * 0.02 / (30 - 1.17 * P.N * P.radius), abs=0.02)
    assert np.all(ys[locked[0] :, 3] == 0.0)  # and stays locked
    mid = locked[0] + 40
    assert wheel_slip(ys[mid], P) == -1.0  # skidding
    # skid deceleration mu(-1) g, independently: 0.76 * 9.81 for dry asphalt
    decel = (ys[mid, 1] - ys[mid + 40, 1]) / (40 * dt)
    assert decel == pytest.approx(0.7601 * G, rel=1e-3)
    # the body stops and stays stopped; the deceleration never exceeds mu* g and is at least
    # mu(1) g, so the stopping distance lies between v0^2/(2 mu* g) and v0^2/(2 mu(1) g)
    assert ys[-1, 1] == 0.0 and np.all(ys[:, 1] >= 0.0)
    assert 10.0**2 / (2 * 1.17 * G) < ys[-1, 0] < 10.0**2 / (2 * 0.7601 * G)


def test_rk4_brake_also_locks_without_reversing():
    ys = run([0.0, 10.0, 0.0, 100.0], 0.0, 30.0, P, DRY, 2.0, 1e-3, method="rk4")
    assert np.all(ys[:, 3] >= 0.0) and ys[-1, 3] == 0.0


def test_weak_brake_slows_wheel_without_locking():
    y0 = [0.0, 10.0, 0.0, 100.0]
    ys = run(y0, 0.0, 5.0, P, DRY, 1.0, 1 / 240)  # 5 N m < mu(1) N r = 9.32 N m
    assert np.all(ys[:, 3] > 0.0)
    lam = wheel_slip(ys[-1], P)
    assert -DRY.peak()[0] < lam < 0.0  # a steady braking slip on the stable side


def test_brake_stiction_holds_and_breakaway():
    rest = np.zeros(4)
    held = run(rest, 2.0, 5.0, P, DRY, 1.0, 1 / 60)
    assert np.all(held == 0.0)
    assert np.all(wheel_rhs(rest, 2.0, P, DRY, 5.0) == 0.0)
    # above the holding torque the brake just subtracts: tau 8 with brake 5 == tau 3 unbraked
    moved = run(rest, 8.0, 5.0, P, DRY, 1.0, 1 / 60)
    plain = run(rest, 3.0, 0.0, P, DRY, 1.0, 1 / 60)
    np.testing.assert_allclose(moved, plain, rtol=1e-12, atol=1e-12)


# ------------------------------------------------------------------ stiffness, Jacobian


@pytest.mark.parametrize(
    "state",
    [[0.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 20.0], [1.0, -0.5, 2.0, -5.0], [0.0, 0.004, 0.0, 0.04]],
)
def test_stiff_eigenvalue_closed_form_at_rolling(state):
    # lambda = 0 states; worked by hand: (N r^2/J + N/M) mu'(0) / (r D)
    n = 12.5 * 9.81
    mu0 = 1.2801 * 23.99 - 0.52
    d = max(abs(state[3]), abs(state[1] / 0.1), 0.1)
    expected = -(n * 0.01 / 0.02 + n / 12.5) * mu0 / (0.1 * d)
    assert stiff_eigenvalue(state, P, DRY) == pytest.approx(expected, rel=1e-10)
    assert stiff_eigenvalue_estimate(state, P, DRY) == pytest.approx(expected, rel=1e-12)
    # independently of the analytic Jacobian: eigenvalues of a finite-difference Jacobian
    jn = numerical_jacobian(lambda y: wheel_rhs(y, 0.0, P, DRY), np.asarray(state, float), 1e-9)
    assert np.min(np.linalg.eigvals(jn).real) == pytest.approx(expected, rel=1e-4)


def test_stiff_eigenvalue_at_rest_numbers():
    assert stiff_eigenvalue(np.zeros(4), P, DRY) == pytest.approx(-2.147e5, rel=1e-3)
    # with eps = 1 rad/s the standstill value is 10x smaller; away from standstill eps is inert
    p1 = WheelParams(12.5, 0.1, 0.02, eps=1.0)
    assert stiff_eigenvalue(np.zeros(4), p1, DRY) == pytest.approx(-2.147e4, rel=1e-3)
    s = np.array([0.0, 2.0, 0.0, 21.0])
    np.testing.assert_array_equal(wheel_rhs(s, 5.0, P, DRY), wheel_rhs(s, 5.0, p1, DRY))


@settings(max_examples=100, deadline=None)
@given(
    st.floats(min_value=-30.0, max_value=30.0),
    st.floats(min_value=-3.0, max_value=3.0),
    st.sampled_from([DRY, LOW, burckhardt("snow")]),
)
def test_jacobian_against_finite_differences(theta_dot, v, curve):
    w = v / P.radius
    # stay away from the kinks of the max() in the slip denominator and from clipping
    assume(abs(abs(theta_dot) - abs(w)) > 0.05 and abs(max(abs(theta_dot), abs(w)) - 0.1) > 0.02)
    # same signs clear of zero (lambda = +-1 at v = 0 or theta_dot = 0 is a one-sided kink),
    # or both inside the eps zone, where no clipping happens
    assume(
        (theta_dot * w > 0 and min(abs(theta_dot), abs(w)) > 0.05)
        or max(abs(theta_dot), abs(w)) < 0.04
    )
    y = np.array([0.3, v, 1.0, theta_dot])
    jm = wheel_jacobian(y, 4.0, P, curve)
    jn = numerical_jacobian(lambda s: wheel_rhs(s, 4.0, P, curve), y, 1e-8)
    np.testing.assert_allclose(jm, jn, rtol=1e-5, atol=1e-4 * max(1.0, np.abs(jm).max()))
    assert np.all(np.isfinite(wheel_rhs(y, 4.0, P, curve)))


# ------------------------------------------------------------------ integrator accuracy


def test_rosenbrock_60hz_accurate_rk4_60hz_chatters():
    p = WheelParams(12.5, 0.1, 0.02, drag=0.3)  # drag gives a non-trivial, bounded run
    tau = 0.5 * DRY.mu_peak * p.N * p.radius
    dt = 1 / 60
    t = np.arange(1, 601) * dt
    _, ref = reference(np.zeros(4), tau, p, DRY, 10.0, t)
    ros = run(np.zeros(4), tau, 0.0, p, DRY, 10.0, dt)[1:]
    rk4 = run(np.zeros(4), tau, 0.0, p, DRY, 10.0, dt, method="rk4")[1:]
    v_scale = np.max(np.abs(ref[:, 1]))
    lam_ref = np.array([wheel_slip(s, p) for s in ref])
    lam_ros = np.array([wheel_slip(s, p) for s in ros])
    lam_rk4 = np.array([wheel_slip(s, p) for s in rk4])
    # measured: max relative v error ~1e-3, max slip error ~0.02 (first steps from rest)
    assert np.max(np.abs(ros[:, 1] - ref[:, 1])) / v_scale < 2e-3
    assert np.max(np.abs(lam_ros - lam_ref)) < 0.05
    # RK4 at 60 Hz does not blow up but returns a wrong slip (clipped chatter near rest)
    assert np.all(np.isfinite(rk4))
    assert np.max(np.abs(lam_rk4 - lam_ref)) > 0.5


# ------------------------------------------------------------------ arguments


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"mass": 0.0, "radius": 0.1, "inertia": 0.02}, "mass"),
        ({"mass": 1.0, "radius": -0.1, "inertia": 0.02}, "radius"),
        ({"mass": 1.0, "radius": 0.1, "inertia": math.nan}, "inertia"),
        ({"mass": 1.0, "radius": 0.1, "inertia": 0.02, "eps": 0.0}, "eps"),
        ({"mass": 1.0, "radius": 0.1, "inertia": 0.02, "normal_load": -5.0}, "normal_load"),
        ({"mass": 1.0, "radius": 0.1, "inertia": 0.02, "drag": -1.0}, "drag"),
    ],
)
def test_bad_params(kwargs, word):
    with pytest.raises(ValueError, match=word):
        WheelParams(**kwargs)


def test_bad_step_arguments_and_no_mutation():
    y = np.array([0.0, 1.0, 0.0, 10.0])
    keep = y.copy()
    with pytest.raises(ValueError, match="tau_brake"):
        wheel_step(y, 1.0, -1.0, P, DRY, 0.01)
    with pytest.raises(ValueError, match="method"):
        wheel_step(y, 1.0, 0.0, P, DRY, 0.01, method="euler")
    with pytest.raises(ValueError, match="dt"):
        wheel_step(y, 1.0, 0.0, P, DRY, 0.0)
    with pytest.raises(ValueError, match="state"):
        wheel_step(y[:3], 1.0, 0.0, P, DRY, 0.01)
    out = wheel_step(y, 1.0, 2.0, P, DRY, 0.01)
    assert out is not y
    np.testing.assert_array_equal(y, keep)


def test_normal_load_override():
    p = WheelParams(12.5, 0.1, 0.02, normal_load=60.0)
    assert p.N == 60.0 and P.N == pytest.approx(12.5 * 9.81)
    y = np.array([0.0, 1.0, 0.0, 12.0])
    lam = wheel_slip(y, p)
    assert wheel_rhs(y, 0.0, p, DRY)[1] == pytest.approx(DRY.mu(lam) * 60.0 / 12.5)
