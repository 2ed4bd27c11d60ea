"""Tests for the three-omni-wheel slip model (wmr_lab.physics.platform, slides 20-22)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import linprog

from wmr_lab import SingularConfigurationError
from wmr_lab.physics.integrate import (
    integrate_reference,
    linear_implicit_euler_step,
    numerical_jacobian,
)
from wmr_lab.physics.platform import (
    IOMEGA,
    ITHETA_DOT,
    STATE_NAMES,
    PlatformParams,
    ideal_rhs,
    kinetic_energy,
    momentum,
    platform_jacobian,
    platform_rhs,
    platform_step,
    platform_step_batch,
    rolling_state,
    slip_power,
    slip_ratios,
    traction_limit,
    wheel_forces,
)
from wmr_lab.physics.slip import (
    Pacejka,
    burckhardt,
    scalable,
    slip_ratio_regularised_grad,
    slip_ratio_regularised_grad_array,
)

P = PlatformParams()
SQ3 = math.sqrt(3.0)
# drive directions of the slide-16 layout, written out by hand (wheels at 0, 120, 240 deg)
D_DIRS = np.array([[0.0, 1.0], [-SQ3 / 2, -0.5], [SQ3 / 2, -0.5]])


def test_defaults_and_derived_matrices_by_hand():
    assert P.L == (0.5, 0.5, 0.5) and P.r == 0.1 and P.M_p == 50.0 and P.I_p == 5.0
    assert P.loads == pytest.approx((50 * 9.81 / 3,) * 3)
    R = np.array([[0, 1, 0.5], [-SQ3 / 2, -0.5, 0.5], [SQ3 / 2, -0.5, 0.5]]) / 0.1
    np.testing.assert_allclose(P.R, R, atol=1e-12)
    # M* = M + R^T I R: sum_i d_i d_i^T = 1.5 I_2, sum L_i^2 = 0.75 -> diag(350, 350, 155)
    np.testing.assert_allclose(P.M_star, np.diag([350.0, 350.0, 155.0]), atol=1e-9)
    assert len(STATE_NAMES) == 12 and STATE_NAMES[IOMEGA] == "omega"


@pytest.mark.parametrize(
    "kw",
    [
        {"r": -0.1},
        {"M_p": 0.0},
        {"I_p": float("nan")},
        {"I_w": 0.0},
        {"eps": 0.0},
        {"drag": -1.0},
        {"normal_loads": (1.0, -2.0, 3.0)},
        {"L": (0.5, 0.5)},
    ],
)
def test_bad_params_raise_valueerror(kw):
    with pytest.raises(ValueError):
        PlatformParams(**kw)


def test_singular_layout_raises():
    with pytest.raises(SingularConfigurationError):
        PlatformParams(L=(0.5, -0.25, -0.25))


def test_bad_state_and_torque():
    c = scalable(0.8)
    y = rolling_state((0, 0, 0), (1, 0, 0), P)
    with pytest.raises(ValueError, match="state"):
        platform_rhs(y[:6], (0, 0, 0), P, c)
    with pytest.raises(ValueError, match="tau"):
        platform_rhs(y, (0, np.nan, 0), P, c)
    with pytest.raises(ValueError, match="dt"):
        platform_step(y, (0, 0, 0), P, c, -1.0)
    with pytest.raises(ValueError, match="method"):
        platform_step(y, (0, 0, 0), P, c, 0.01, method="nope")


def _smooth_state(qb, slip, pose=(0.3, -0.7, 0.4)):
    """A state whose wheels slip by the factors (1 + slip_i) (away from the max/clip kinks)."""
    q = np.asarray(qb, dtype=float)
    td = (P.R @ q) * (1.0 + np.asarray(slip))
    return np.concatenate((pose, q, [0.1, 0.2, 0.3], td))


speed = st.floats(-2.0, 2.0).filter(lambda x: abs(x) > 0.2)
slipf = st.floats(0.01, 0.3)


@settings(max_examples=60, deadline=None)
@given(
    u=speed,
    v=speed,
    w=st.floats(-1.0, 1.0),
    s1=slipf,
    s2=slipf,
    s3=slipf,
    mu=st.floats(0.05, 1.0),
    psi=st.floats(-3.0, 3.0),
)
def test_jacobian_matches_finite_differences(u, v, w, s1, s2, s3, mu, psi):
    c = scalable(mu)
    y = _smooth_state((u, v, w), (s1, -s2, s3), pose=(1.0, 2.0, psi))
    vc = P.r * (P.R @ y[3:6])
    if np.min(np.abs(vc / P.r)) < 0.2:  # stay away from the eps floor of the slip ratio
        return
    tau = np.array([3.0, -1.5, 2.0])
    J = platform_jacobian(y, tau, P, c)
    Jn = numerical_jacobian(lambda s: platform_rhs(s, tau, P, c), y, h=1e-7)
    np.testing.assert_allclose(J, Jn, rtol=1e-5, atol=1e-5 * (1.0 + np.abs(Jn).max()))


@settings(max_examples=40, deadline=None)
@given(u=speed, v=speed, w=st.floats(-1.0, 1.0), s=slipf, dt=st.sampled_from([1e-3, 1 / 60, 0.1]))
def test_reduced_implicit_step_equals_full_12x12_step(u, v, w, s, dt):
    c = scalable(0.8)
    y = _smooth_state((u, v, w), (s, -s, 0.5 * s))
    tau = np.array([5.0, -2.0, 1.0])
    a = platform_step(y, tau, P, c, dt)
    b = linear_implicit_euler_step(
        lambda z: platform_rhs(z, tau, P, c), lambda z: platform_jacobian(z, tau, P, c), y, dt
    )
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-11)


@settings(max_examples=100, deadline=None)
@given(
    q=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
    td=st.lists(st.floats(-40, 40), min_size=3, max_size=3),
    mu=st.floats(0.01, 1.5),
)
def test_slip_power_is_nonnegative(q, td, mu):
    y = np.concatenate(([0, 0, 0], q, [0, 0, 0], td))
    c = scalable(mu)
    assert slip_power(y, P, c) >= -1e-12
    # each wheel separately: F_i has the sign of the slip velocity r theta_dot_i - v_i
    F = wheel_forces(y, P, c)
    vslip = P.r * np.asarray(td) - P.r * (P.R @ np.asarray(q))
    assert np.all(F * vslip >= -1e-12)


def _energy_run(y0, tau_fn, t_end, mu=0.8):
    """Radau run of the model augmented with the torque work and the slip dissipation,
    the latter computed on its own from F_i (r theta_dot_i - v_i) (slip_power)."""
    c = scalable(mu)

    def f(t, z):
        y = z[:12]
        tau = tau_fn(t, y)
        return np.concatenate(
            (platform_rhs(y, tau, P, c), [tau @ y[ITHETA_DOT], slip_power(y, P, c)])
        )

    def jac(t, z):
        y = z[:12]
        tau = tau_fn(t, y)
        J = np.zeros((14, 14))
        J[:12, :12] = platform_jacobian(y, tau, P, c)
        J[12:, :12] = numerical_jacobian(
            lambda s: np.array([tau @ s[ITHETA_DOT], slip_power(s, P, c), *np.zeros(10)]), y
        )[:2]
        return J

    sol = solve_ivp(
        f,
        (0, t_end),
        np.concatenate((y0, [0, 0])),
        method="Radau",
        rtol=1e-10,
        atol=1e-10,
        jac=jac,
    )
    assert sol.success
    yT = sol.y[:12, -1]
    work, diss = sol.y[12, -1], sol.y[13, -1]
    return work, kinetic_energy(yT, P) - kinetic_energy(y0, P), diss, sol


def _fixed_energy_residual(y0, tau_fn, t_end, dt, mu=0.8):
    c = scalable(mu)
    y = y0.copy()
    work = diss = 0.0
    n = round(t_end / dt)
    for k in range(n):
        tau = tau_fn(k * dt, y)
        y1 = platform_step(y, tau, P, c, dt)
        # trapezoid rule for both power integrals (torque held over the step)
        work += 0.5 * dt * (tau @ y[ITHETA_DOT] + tau @ y1[ITHETA_DOT])
        diss += 0.5 * dt * (slip_power(y, P, c) + slip_power(y1, P, c))
        y = y1
    return abs(work - (kinetic_energy(y, P) - kinetic_energy(y0, P)) - diss), work


CASES = {
    # hard drive from slow rolling along +y: wheels slip well past the peak
    "driving": (
        rolling_state((0, 0, 0), (0.0, 0.2, 0.0), P),
        lambda t, y: np.array([30.0, -15.0, -15.0]),
    ),
    # moving forward, torques opposing each wheel's rotation
    "braking": (
        rolling_state((0, 0, 0), (1.0, 0.5, 0.3), P),
        lambda t, y: -6.0 * np.sign(y[ITHETA_DOT]),
    ),
    # reverse drive with a time-varying torque
    "reverse": (
        rolling_state((0, 0, 0), (-0.5, 0.0, 0.0), P),
        lambda t, y: -np.array([0.0, -12.0, 12.0]) * (1 + 0.5 * np.sin(3 * t)),
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_energy_balance_work_equals_ke_plus_slip_dissipation(name):
    y0, tau_fn = CASES[name]
    work, dke, diss, sol = _energy_run(y0, tau_fn, 2.0)
    assert diss > 0.0
    assert abs(work - dke - diss) <= 1e-6 * (abs(work) + abs(dke) + diss)
    # dissipation rate never negative along the run
    c = scalable(0.8)
    assert min(slip_power(sol.y[:12, k], P, c) for k in range(sol.y.shape[1])) >= -1e-9


@pytest.mark.parametrize("name", list(CASES))
def test_energy_residual_of_fixed_step_shrinks_with_dt(name):
    y0, tau_fn = CASES[name]
    r1, w = _fixed_energy_residual(y0, tau_fn, 1.0, 0.01)
    r2, _ = _fixed_energy_residual(y0, tau_fn, 1.0, 0.005)
    r3, _ = _fixed_energy_residual(y0, tau_fn, 1.0, 0.0025)
    assert r3 < r2 < r1
    assert r3 < 0.02 * abs(w) + 1e-9


def test_braking_dissipates_kinetic_energy():
    y0, tau_fn = CASES["braking"]
    work, dke, diss, _ = _energy_run(y0, tau_fn, 1.0)
    assert work < 0.0 and dke < 0.0 and diss > 0.0


def test_high_mu_approaches_ideal_rolling():
    def tau_fn(t):
        return np.array([4.0, -2.0, 1.0]) * math.cos(t) + np.array([0.5, 1.0, -1.5])

    q0 = (0.4, -0.2, 0.1)
    y0 = rolling_state((0.0, 0.0, 0.2), q0, P)
    T = 3.0
    ideal = solve_ivp(
        lambda t, s: ideal_rhs(s, tau_fn(t), P),
        (0, T),
        y0[:6],
        rtol=1e-11,
        atol=1e-12,
        method="DOP853",
    )
    errs = []
    for mu in (5.0, 50.0):
        c = scalable(mu)
        sol = solve_ivp(
            lambda t, s, c=c: platform_rhs(s, tau_fn(t), P, c),
            (0, T),
            y0,
            method="Radau",
            rtol=1e-10,
            atol=1e-12,
            jac=lambda t, s, c=c: platform_jacobian(s, tau_fn(t), P, c),
        )
        yT = sol.y[:, -1]
        errs.append(np.abs(yT[:6] - ideal.y[:, -1]).max())
        # the wheels roll: theta_dot ~ R q_b
        assert np.abs(yT[ITHETA_DOT] - P.R @ yT[3:6]).max() < 0.05 * np.abs(yT[ITHETA_DOT]).max()
    assert errs[1] < 2e-3
    assert errs[1] < 0.2 * errs[0]  # error ~ 1/mu


def _reference(y0, tau, c, t_end, t_eval, *, p=P, method="Radau", rtol, atol):
    """Y of a tight reference run of the platform model (constant torque, analytic Jacobian)."""
    _, Y = integrate_reference(
        lambda s: platform_rhs(s, tau, p, c),
        y0,
        t_end,
        t_eval=t_eval,
        method=method,
        rtol=rtol,
        atol=atol,
        jac=lambda s: platform_jacobian(s, tau, p, c),
    )
    return Y


def test_straight_coast_conserves_momentum_by_hand():
    # mirror-symmetric state: u > 0, v = omega = 0, theta_dot_1 = 0, theta_dot_2 = -theta_dot_3
    # and the wheels spinning 40% faster than rolling: a straight coast with slip
    u = 1.2
    td = np.array([0.0, -SQ3 / 2 * u / P.r * 1.4, SQ3 / 2 * u / P.r * 1.4])
    y0 = np.concatenate(([0, 0, 0], [u, 0, 0], [0, 0, 0], td))
    c = scalable(0.3)
    Y = _reference(y0, np.zeros(3), c, 3.0, np.linspace(0, 3, 31), rtol=1e-11, atol=1e-12)
    assert np.abs(Y[:, IOMEGA]).max() < 1e-9 and np.abs(Y[:, 4]).max() < 1e-9
    # p_x = M_p u + sum_i I_i theta_dot_i d_ix / r  (wheel angular momentum mapped through R^T)
    px = P.M_p * Y[:, 3] + 2.0 / P.r * (Y[:, 9:12] @ D_DIRS[:, 0])
    np.testing.assert_allclose(px, px[0], rtol=1e-8)
    assert abs(Y[-1, 3] - Y[0, 3]) > 0.05  # and the platform did speed up (real exchange)
    np.testing.assert_allclose(momentum(Y[-1], P), momentum(Y[0], P), rtol=1e-8, atol=1e-8)
    lam = slip_ratios(Y[-1], P)
    assert np.abs(lam).max() < np.abs(slip_ratios(Y[0], P)).max()


def test_yaw_momentum_conserved_on_any_coast():
    y0 = np.concatenate(([0, 0, 0], [0.5, -0.3, 0.8], [0, 0, 0], [9.0, -4.0, 2.0]))
    c = scalable(0.5)
    Y = _reference(y0, np.zeros(3), c, 1.0, np.linspace(0, 1, 11), rtol=1e-10, atol=1e-12)
    # p_psi = I_p omega + sum_i I_i L_i theta_dot_i / r
    ppsi = P.I_p * Y[:, 5] + 2.0 * 0.5 / P.r * Y[:, 9:12].sum(axis=1)
    np.testing.assert_allclose(ppsi, ppsi[0], rtol=1e-8)
    assert np.ptp(Y[:, 5]) > 0.1


def _drive_problem():
    """A smooth slipping drive along +y (no sign change of any wheel's slip)."""
    c = scalable(0.08)
    y0 = rolling_state((0, 0, 0), (0.0, 1.0, 0.0), P)
    tau = P.mats.R_invT @ np.array([0.0, 25.0, 0.0])
    return c, y0, tau


def test_observed_order_of_fixed_step_schemes():
    c, y0, tau = _drive_problem()
    T = 0.4
    ref = _reference(y0, tau, c, T, [T], rtol=1e-12, atol=1e-13)[-1]

    def err(method, dt):
        y = y0.copy()
        for _ in range(round(T / dt)):
            y = platform_step(y, tau, P, c, dt, method)
        return np.abs(y - ref).max()

    for method, p, dts in (
        ("linear_implicit_euler", 1, (0.004, 0.002, 0.001)),
        ("euler", 1, (0.002, 0.001, 0.0005)),
        ("rk4", 4, (0.004, 0.002, 0.001)),
    ):
        e = [err(method, dt) for dt in dts]
        for a, b in zip(e[:-1], e[1:], strict=True):
            assert 2 ** (p - 0.35) < a / b < 2 ** (p + 0.35), (method, e)


def test_implicit_step_is_stable_and_accurate_at_60hz():
    c, y0, tau = _drive_problem()
    T = 2.0
    v_ref = _reference(y0, tau, c, T, [T], method="LSODA", rtol=1e-11, atol=1e-12)[-1][4]
    y = y0.copy()
    for _ in range(120):
        y = platform_step(y, tau, P, c, 1 / 60)
    assert abs(y[4] - v_ref) < 5e-3 * abs(v_ref)


def test_eps_does_not_change_results_away_from_standstill():
    c, y0, tau = _drive_problem()
    out = []
    for eps in (0.1, 0.01):
        p = PlatformParams(eps=eps)
        out.append(_reference(y0, tau, c, 1.0, [1.0], p=p, rtol=1e-11, atol=1e-12)[-1])
    np.testing.assert_allclose(out[0], out[1], rtol=1e-8, atol=1e-10)


def test_kinetic_energy_by_hand_and_ideal_equivalence():
    q = np.array([0.7, -0.4, 0.9])
    y = rolling_state((1, 2, 3), q, P)
    ke_hand = 0.5 * 50 * (0.7**2 + 0.4**2) + 0.5 * 5 * 0.81 + 0.5 * 2 * np.sum((P.R @ q) ** 2)
    assert kinetic_energy(y, P) == pytest.approx(ke_hand, rel=1e-12)
    assert kinetic_energy(y[:6], P) == pytest.approx(ke_hand, rel=1e-12)


def _lp_traction(p: PlatformParams, mu: float, n_dirs: int = 36) -> float:
    """Worst-direction max acceleration by linear programming over directions."""
    L = np.array(p.L)
    cap = mu * np.array(p.loads)
    best = np.inf
    for ang in np.linspace(0, 2 * np.pi, n_dirs, endpoint=False):
        e = np.array([math.cos(ang), math.sin(ang)])
        n = np.array([-e[1], e[0]])
        # variables F_1..3, s: maximise s with sum F d = s e (so n . sum F d = 0), sum F L = 0
        A_eq = np.array([[*(D_DIRS @ n), 0.0], [*L, 0.0], [*(D_DIRS @ e), -1.0]])
        res = linprog(
            [0, 0, 0, -1],
            A_eq=A_eq,
            b_eq=[0, 0, 0],
            bounds=[(-cap[i], cap[i]) for i in range(3)] + [(0, None)],
        )
        best = min(best, res.x[3] / p.M_p)
    return best


@pytest.mark.parametrize("mu", [0.8, 0.2, 0.08])
def test_traction_limit_is_half_mu_g_and_matches_lp(mu):
    lim = traction_limit(P, mu)
    assert lim["a_max"] == pytest.approx(0.5 * mu * 9.81, rel=1e-9)
    assert lim["a_max_free_yaw"] == pytest.approx(mu * 9.81 / SQ3, rel=1e-9)
    assert lim["a_max"] == pytest.approx(_lp_traction(P, mu), rel=1e-6)


def test_traction_limit_unequal_loads_matches_lp():
    p = PlatformParams(normal_loads=(220.0, 150.0, 120.5))
    assert traction_limit(p, 0.3)["a_max"] == pytest.approx(_lp_traction(p, 0.3, 120), rel=1e-2)


# ----------------------------------------------------------------------------- batched step
def _scalar_grad_rows(td, v, r, eps):
    return np.array(
        [
            slip_ratio_regularised_grad(float(a), float(b), r, eps)
            for a, b in zip(td, v, strict=True)
        ]
    )


def _same(a, b):
    """Elementwise equal, NaN equal to NaN."""
    a, b = np.asarray(a), np.asarray(b)
    return bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_slip_grad_array_hand_values():
    # r = eps = 0.1, lambda = (theta_dot - w) / D, w = v / r, D = max(|theta_dot|, |w|, eps):
    # (2, 0.1): w = 1, D = 2, lambda = 0.5, dl/dtd = (1 - 0.5) / 2, dl/dv = -1 / (r D) = -5
    # (0.03, 0): below eps, D = eps: lambda = 0.3, dl/dtd = 1 / eps, dl/dv = -1 / (r eps)
    # (0, -0.25): locked wheel, ground point moving back (w = -2.5): lambda = 1 exactly, not
    #   clipped: dl/dtd = 1 / 2.5, dl/dv = (-1 - 1 * sign(w)) / (r 2.5) = 0
    # (1.5, 0.05): w = 0.5, lambda = 1 / 1.5, dl/dtd = (1 - lambda) / 1.5, dl/dv = -1 / 0.15
    lam, gt, gv = slip_ratio_regularised_grad_array(
        np.array([2.0, 0.03, 0.0, 1.5]), np.array([0.1, 0.0, -0.25, 0.05]), 0.1, 0.1
    )
    np.testing.assert_allclose(lam, [0.5, 0.3, 1.0, 1.0 / 1.5], rtol=1e-15)
    np.testing.assert_allclose(gt, [0.25, 10.0, 0.4, (1.0 - 1.0 / 1.5) / 1.5], rtol=1e-14)
    np.testing.assert_allclose(gv, [-5.0, -100.0, 0.0, -1.0 / 0.15], rtol=1e-14, atol=1e-15)


def test_slip_grad_array_matches_scalar_on_edge_grid():
    r, eps = 0.1, 0.1
    # zero, signed zero, below/at/above eps, ties |theta_dot| = |v/r|, locked (theta_dot = 0),
    # spinning (v = 0), opposite signs (clipped), huge, tiny, NaN
    vals = [0.0, -0.0, 0.05, -0.05, 0.1, -0.1, 1.0, -1.0, 2.5, -2.5, 1e-300, 1e6, -3e5, np.nan]
    td = np.array([a for a in vals for _ in vals])
    vv = np.array([b * r for _ in vals for b in vals])
    with np.errstate(invalid="ignore"):
        got = np.array(slip_ratio_regularised_grad_array(td, vv, r, eps)).T
    assert _same(got, _scalar_grad_rows(td, vv, r, eps))
    lam = got[:, 0]
    ok = ~np.isnan(lam)
    assert np.all(np.abs(lam[ok]) <= 1.0)
    # beyond +-1 the ratio is clipped and both partials vanish (theta_dot = 2.5, v/r = -2.5)
    i = np.flatnonzero((td == 2.5) & (vv == -2.5 * r))[0]
    assert tuple(got[i]) == (1.0, 0.0, 0.0)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-50.0, 50.0), st.floats(-5.0, 5.0)), min_size=1, max_size=30),
    st.floats(0.01, 1.0),
    st.floats(0.05, 0.5),
)
def test_slip_grad_array_matches_scalar_random(pairs, eps, r):
    td = np.array([p[0] for p in pairs])
    vv = np.array([p[1] for p in pairs])
    got = np.array(slip_ratio_regularised_grad_array(td, vv, r, eps)).T
    assert _same(got, _scalar_grad_rows(td, vv, r, eps))


def test_slip_grad_array_broadcasts_and_checks_args():
    lam, gt, gv = slip_ratio_regularised_grad_array(np.ones((3, 4)), 0.05, 0.1, 0.1)
    assert lam.shape == gt.shape == gv.shape == (3, 4)
    assert np.all(lam == 0.5)
    with pytest.raises(ValueError, match="r"):
        slip_ratio_regularised_grad_array(1.0, 1.0, -0.1, 0.1)
    with pytest.raises(ValueError, match="eps"):
        slip_ratio_regularised_grad_array(1.0, 1.0, 0.1, 0.0)


def _robot_states(n: int, seed: int, p: PlatformParams = P) -> np.ndarray:
    """Random states of n robots, one fifth each: generic slipping, standstill, spinning in
    place (q_b = 0), locked wheels (theta_dot = 0), rolling in reverse (theta_dot = R q_b with
    u < 0, plus tiny slip), with random poses and wheel angles."""
    rng = np.random.default_rng(seed)
    y = rng.normal(size=(n, 12)) * np.array([2, 2, 3, 1.5, 1.5, 2, 5, 5, 5, 12, 12, 12])
    kind = np.arange(n) % 5
    y[kind == 1, 3:6] = 0.0
    y[kind == 1, 9:12] = 0.0
    y[kind == 2, 3:6] = 0.0
    y[kind == 3, 9:12] = 0.0
    rev = kind == 4
    y[rev, 3] = -np.abs(y[rev, 3]) - 0.3
    y[rev, 9:12] = (y[rev, 3:6] @ p.R.T) * (1.0 + 1e-3 * rng.normal(size=(int(rev.sum()), 3)))
    return y


def _assert_rows_match(batch, y, taus, p, curve, dt):
    ref = np.array([platform_step(y[i], taus[i], p, curve, dt) for i in range(len(y))])
    # relative to each row's step size (the solve's round-off scales with the increment)
    scale = np.abs(ref - y).max(axis=1, keepdims=True) + np.abs(ref).max(axis=1, keepdims=True)
    assert np.all(np.abs(batch - ref) <= 1e-12 * scale)


@pytest.mark.parametrize(
    ("curve", "dt"),
    [
        (scalable(0.8), 1 / 60),
        (scalable(0.08), 1e-3),
        (Pacejka(), 1 / 60),
        (burckhardt("ice"), 0.05),
    ],
)
def test_batch_step_equals_scalar_step_row_by_row(curve, dt):
    y = _robot_states(1000, seed=7)
    taus = np.random.default_rng(8).normal(scale=4.0, size=(1000, 3))
    y0, t0 = y.copy(), taus.copy()
    out = platform_step_batch(y, taus, P, curve, dt)
    assert out.shape == (1000, 12) and out is not y
    np.testing.assert_array_equal(y, y0)  # inputs not mutated
    np.testing.assert_array_equal(taus, t0)
    _assert_rows_match(out, y, taus, P, curve, dt)


def test_batch_step_single_robot_and_unequal_params():
    p = PlatformParams(L=(0.45, 0.5, 0.55), r=0.08, I_w=(1.5, 2.0, 2.5), drag=3.0, drag_rot=0.7)
    p.mats  # noqa: B018 (derive once)
    curve = scalable(0.5)
    y = _robot_states(40, seed=3, p=p)
    taus = np.random.default_rng(4).normal(scale=3.0, size=(40, 3))
    for i in range(40):
        one = platform_step_batch(y[i : i + 1], taus[i : i + 1], p, curve, 1 / 60)
        assert one.shape == (1, 12)
        _assert_rows_match(one, y[i : i + 1], taus[i : i + 1], p, curve, 1 / 60)
    # shared torques (3,) broadcast to every robot
    shared = platform_step_batch(y, taus[0], p, curve, 1 / 60)
    np.testing.assert_array_equal(
        shared, platform_step_batch(y, np.tile(taus[0], (40, 1)), p, curve, 1 / 60)
    )


def test_batch_trajectory_follows_scalar_trajectory():
    # every wheel well away from standstill, torques below the adhesion peak (a slow wheel's
    # slip can chatter between -1 and 1 at 60 Hz, where round-off differences grow)
    rng = np.random.default_rng(12)
    curve = scalable(0.8)
    rows = []
    while len(rows) < 10:
        q = rng.uniform(-1.5, 1.5, 3)
        if np.min(np.abs(P.R @ q)) > 3.0:
            rows.append(rolling_state(rng.normal(size=3), q, P))
    y = np.array(rows)
    y[:, 9:12] *= 1.0 + 0.02 * rng.normal(size=(10, 3))
    taus = rng.uniform(-1.0, 1.0, size=(10, 3))
    ys = list(y)
    for _ in range(60):  # one second at 60 Hz
        y = platform_step_batch(y, taus, P, curve, 1 / 60)
        ys = [platform_step(s, t, P, curve, 1 / 60) for s, t in zip(ys, taus, strict=True)]
    np.testing.assert_allclose(y, np.array(ys), rtol=1e-11, atol=1e-11)


class _LinearCurve:
    """mu = c lambda (a test curve: with c < 0 the wheel-rate block D can vanish)."""

    name = "linear"

    def __init__(self, c: float) -> None:
        self.c = c

    def mu(self, lam):
        return self.c * np.asarray(lam, dtype=float)

    def dmu(self, lam):
        return np.full_like(np.asarray(lam, dtype=float), self.c)


def test_batch_step_singular_rows_use_scalar_fallback(monkeypatch):
    import wmr_lab.physics.platform as plat

    # wheel 1: theta_dot = 2, v_1 = 0.1 -> lambda = 0.5, dlam/dtheta_dot = 0.25, so with
    # N = 100, dmu = c: D_1 = 1 + dt r N c 0.25 / I_w = 0 for c = -I_w / (dt r N 0.25) = -8
    p = PlatformParams(normal_loads=(100.0, 100.0, 100.0))
    dt = 0.1
    curve = _LinearCurve(-2.0 / (dt * p.r * 100.0 * 0.25))
    q = np.array([0.0, 0.1 / (p.r * p.R[0, 1]), 0.0])  # v_1 = r R_12 v = 0.1 (R_11 = R_13 = 0)
    sing = np.concatenate(([0.2, -0.1, 0.3], q, [0.0, 0.0, 0.0], [2.0, 0.7, -1.1]))
    assert p.r * (p.R[0] @ q) == pytest.approx(0.1)
    y = np.array([sing, _robot_states(3, seed=1, p=p)[0], sing])
    taus = np.array([[1.0, 2.0, -1.0], [0.5, 0.5, 0.5], [-1.0, 0.0, 2.0]])
    calls = []
    real = plat._lie_step

    def counting(*a):
        calls.append(1)
        return real(*a)

    monkeypatch.setattr(plat, "_lie_step", counting)
    out = platform_step_batch(y, taus, p, curve, dt)
    assert len(calls) == 2  # only the two singular rows went through the scalar step
    monkeypatch.setattr(plat, "_lie_step", real)
    ref = np.array([platform_step(y[i], taus[i], p, curve, dt) for i in range(3)])
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    assert np.all(np.isfinite(out))


def test_batch_step_no_fallback_for_ordinary_rows(monkeypatch):
    import wmr_lab.physics.platform as plat

    def boom(*a):
        raise AssertionError("scalar fallback used for a regular row")

    monkeypatch.setattr(plat, "_lie_step", boom)
    y = _robot_states(200, seed=5)
    out = platform_step_batch(y, np.zeros((200, 3)), P, scalable(0.8), 1 / 60)
    assert np.all(np.isfinite(out))


def test_batch_step_bad_arguments():
    y = _robot_states(4, seed=2)
    c = scalable(0.8)
    with pytest.raises(ValueError, match="states"):
        platform_step_batch(y[:, :11], np.zeros((4, 3)), P, c, 0.01)
    with pytest.raises(ValueError, match="taus"):
        platform_step_batch(y, np.zeros((3, 3)), P, c, 0.01)
    bad = y.copy()
    bad[2, 4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        platform_step_batch(bad, np.zeros((4, 3)), P, c, 0.01)
    with pytest.raises(ValueError, match="dt"):
        platform_step_batch(y, np.zeros((4, 3)), P, c, 0.0)
    assert platform_step_batch(np.zeros((0, 12)), np.zeros((0, 3)), P, c, 0.01).shape == (0, 12)


# ----------------------------------------------------------------------------- live-step helpers
def test_rhs_jacobian_together_equal_the_separate_functions():
    from wmr_lab.physics.platform import platform_rhs_jacobian

    rng = np.random.default_rng(3)
    crv = scalable(0.4)
    for _ in range(5):
        y, tau = rng.normal(size=12), rng.normal(size=3)
        f, J = platform_rhs_jacobian(y, tau, P, crv)
        np.testing.assert_array_equal(f, platform_rhs(y, tau, P, crv))
        np.testing.assert_array_equal(J, platform_jacobian(y, tau, P, crv))
        np.testing.assert_array_equal(
            ideal_rhs(y[:6], tau, P, check=False), ideal_rhs(y[:6], tau, P)
        )


def test_expm_matches_scipy_on_stiff_and_rotating_matrices():
    from scipy.linalg import expm as scipy_expm

    from wmr_lab.physics.integrate import expm

    rng = np.random.default_rng(4)
    for scale, stiff in ((0.01, 0.0), (1.0, 0.0), (1.0, 500.0)):  # stiff: decaying modes to -500
        A = scale * rng.normal(size=(14, 14)) - np.diag(rng.uniform(0.0, stiff, 14))
        want = scipy_expm(A)
        np.testing.assert_allclose(expm(A), want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
    np.testing.assert_allclose(expm(np.zeros((3, 3))), np.eye(3))


def test_exponential_euler_is_exact_on_a_stiff_linear_system_and_second_order():
    from scipy.linalg import expm as scipy_expm

    from wmr_lab.physics.integrate import exponential_euler_step

    A = np.array([[-5000.0, 10.0], [1.0, -2.0]])
    b = np.array([3.0, -1.0])
    y0 = np.array([1.0, 2.0])
    dt = 1 / 60
    y1 = exponential_euler_step(lambda y: (A @ y + b, A), y0, dt)
    # exact: y(t) = e^{At} y0 + A^-1 (e^{At} - I) b
    E = scipy_expm(A * dt)
    np.testing.assert_allclose(y1, E @ y0 + np.linalg.solve(A, (E - np.eye(2)) @ b), rtol=1e-10)

    def fj(y):  # y' = -y^2 + sin(3 y), nonlinear: the step is second order
        return np.array([-(y[0] ** 2) + math.sin(3 * y[0])]), np.array(
            [[-2 * y[0] + 3 * math.cos(3 * y[0])]]
        )

    def run(n):
        y = np.array([0.3])
        for _ in range(n):
            y = exponential_euler_step(fj, y, 1.0 / n)
        return y[0]

    ref = solve_ivp(
        lambda t, y: [-(y[0] ** 2) + math.sin(3 * y[0])], (0, 1), [0.3], rtol=1e-12, atol=1e-14
    ).y[0, -1]
    e1, e2 = abs(run(20) - ref), abs(run(40) - ref)
    assert 3.5 < e1 / e2 < 4.5
