"""Tests for wmr_lab.physics.omni (slides 15-16): independent derivations, non-trivial values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import wmr_lab
from wmr_lab import SingularConfigurationError
from wmr_lab.physics.omni import (
    body_to_world,
    body_velocity,
    mecanum_geometry,
    numerical_rank,
    omni_det,
    omni_matrix,
    omni_step,
    omni_wheel_centre_velocity,
    omni_wheel_rates,
    singular_geometry,
    sliding_matrix,
    solve_body_velocity,
    unreachable_motion,
    wheel_matrix,
    wheel_sliding_matrix,
    world_to_body,
)

S3 = math.sqrt(3.0)
BETAS = np.radians([0.0, 120.0, 240.0])


def rot(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def three_wheel_frames():
    """Slide-16 geometry written out by hand: radial axle a_i and drive direction d_i."""
    a = [np.array([math.cos(b), math.sin(b)]) for b in BETAS]
    d = [np.array([-math.sin(b), math.cos(b)]) for b in BETAS]
    return a, d


def contact_solve(positions, drives, axles, alphas, r, psi, theta_dot):
    """Achieved world twist from each wheel's contact constraints, no [R] involved.

    Wheel i (body position p_i) moves with v + w z x (Rot(psi) p_i).  It must equal the
    rolling velocity r theta_dot_i along the drive direction plus an unknown free
    sliding sigma_i along the barrel's free direction cos(alpha) d + sin(alpha) a.
    Unknowns (xdot, ydot, w, sigma_1..sigma_N): 2N equations, solved by least squares.
    """
    n = len(positions)
    rp = rot(psi)
    a_mat = np.zeros((2 * n, 3 + n))
    b = np.zeros(2 * n)
    for i in range(n):
        p_w = rp @ np.asarray(positions[i], float)
        d_w = rp @ np.asarray(drives[i], float)
        a_w = rp @ np.asarray(axles[i], float)
        free = math.cos(alphas[i]) * d_w + math.sin(alphas[i]) * a_w
        rows = slice(2 * i, 2 * i + 2)
        a_mat[rows, 0:2] = np.eye(2)
        a_mat[rows, 2] = [-p_w[1], p_w[0]]
        a_mat[rows, 3 + i] = -free
        b[rows] = r[i] * theta_dot[i] * d_w
    x, *_ = np.linalg.lstsq(a_mat, b, rcond=None)
    return x[:3], x[3:], a_mat @ x - b


def wheel_rates_by_contact(positions, drives, axles, alphas, r, psi, twist):
    """Each wheel on its own: solve the 2 x 2 system v_centre = r th d + sigma free."""
    rp = rot(psi)
    v = np.asarray(twist[:2], float)
    w = float(twist[2])
    rates, sigmas = [], []
    for i in range(len(positions)):
        p_w = rp @ np.asarray(positions[i], float)
        d_w = rp @ np.asarray(drives[i], float)
        a_w = rp @ np.asarray(axles[i], float)
        free = math.cos(alphas[i]) * d_w + math.sin(alphas[i]) * a_w
        c = v + w * np.array([-p_w[1], p_w[0]])
        th_r, sig = np.linalg.solve(np.column_stack([d_w, free]), c)
        rates.append(th_r / r[i])
        sigmas.append(sig)
    return np.array(rates), np.array(sigmas)


# ----------------------------------------------------------------- slide 15: single wheel


def test_single_wheel_centre_velocity_numbers():
    r, th, sg, al = 0.05, 12.0, 0.3, math.radians(60.0)
    vd, va = omni_wheel_centre_velocity(r, th, sg, al)
    assert vd == pytest.approx(0.6 + 0.3 * 0.5)
    assert va == pytest.approx(0.3 * S3 / 2)
    vd, va = omni_wheel_centre_velocity(r, th, sg, math.pi / 2)
    assert (vd, va) == pytest.approx((0.6, 0.3))


def test_single_wheel_inverse_recovers_rates():
    r = 0.07
    th = np.array([-3.0, 0.5, 8.0])
    sg = np.array([0.2, -0.4, 1.1])
    for al in (math.radians(30.0), math.radians(-45.0), 2.5):
        vd, va = omni_wheel_centre_velocity(r, th, sg, al)
        th2, sg2 = omni_wheel_rates(r, vd, va, al)
        np.testing.assert_allclose(th2, th, rtol=1e-12)
        np.testing.assert_allclose(sg2, sg, rtol=1e-12)


def test_single_wheel_alpha_zero_is_singular():
    with pytest.raises(SingularConfigurationError, match="alpha"):
        omni_wheel_rates(0.05, 1.0, 0.2, 0.0)
    with pytest.raises(SingularConfigurationError, match="drive direction"):
        omni_wheel_rates(0.05, 1.0, 0.2, math.pi)
    assert issubclass(SingularConfigurationError, ValueError)
    assert wmr_lab.SingularConfigurationError is SingularConfigurationError


# ----------------------------------------------------------------- slide 16: three wheels


def test_slide_matrix_literally_at_psi_zero():
    L = np.array([0.21, -0.07, 0.15])
    r = 0.045
    expected = (1 / r) * np.array([[0.0, 1.0, L[0]], [-S3 / 2, -0.5, L[1]], [S3 / 2, -0.5, L[2]]])
    np.testing.assert_allclose(omni_matrix(L, r), expected, rtol=1e-12, atol=1e-12)


def test_world_frame_matrix_is_body_matrix_times_rotation():
    L, r, psi = [0.2, 0.12, -0.04], 0.06, 1.234
    rb = omni_matrix(L, r)
    rw = omni_matrix(L, r, psi)
    twist_w = np.array([0.4, -0.3, 0.9])
    u, v = world_to_body(psi, twist_w[0], twist_w[1])
    np.testing.assert_allclose(rw @ twist_w, rb @ np.array([u, v, twist_w[2]]), rtol=1e-12)


@pytest.mark.parametrize(
    ("L", "psi"),
    [
        ([0.25, 0.10, -0.05], 0.0),
        ([0.30, -0.12, -0.02], 2.1),
        ([-0.4, -0.1, -0.25], -0.77),
        ([0.05, 0.5, 0.13], 4.0),
    ],
)
def test_det_closed_form_alpha_90(L, psi):
    r = 0.04
    hand = (S3 / 2) * sum(L) / r**3  # cofactors of the psidot column are all sin(120 deg)
    assert np.linalg.det(omni_matrix(L, r, psi)) == pytest.approx(hand, rel=1e-10)
    assert omni_det(L, r) == pytest.approx(hand, rel=1e-12)


def test_det_closed_form_random_psi_and_alpha():
    rng = np.random.default_rng(7)
    for _ in range(30):
        L = rng.uniform(-0.5, 0.5, 3)
        r = rng.uniform(0.02, 0.2)
        psi = rng.uniform(-math.pi, math.pi)
        al = rng.uniform(0.3, math.pi - 0.3)
        num = np.linalg.det(omni_matrix(L, r, psi, al))
        hand = (S3 / 2) * L.sum() / (r**3 * math.sin(al) ** 2)
        assert num == pytest.approx(hand, rel=1e-8, abs=1e-9 * abs(hand) + 1e-9)
        assert omni_det(L, r, al) == pytest.approx(num, rel=1e-8, abs=1e-6)
        al3 = rng.uniform(0.3, math.pi - 0.3, 3) * rng.choice([-1, 1], 3)
        num3 = np.linalg.det(omni_matrix(L, r, psi, al3))
        assert omni_det(L, r, al3) == pytest.approx(num3, rel=1e-8, abs=1e-6)


def test_wheel_rates_match_per_wheel_contact_kinematics():
    a, d = three_wheel_frames()
    L = np.array([0.22, -0.06, 0.17])
    r = 0.05
    for psi, alphas in [(0.0, [math.pi / 2] * 3), (0.9, [1.1, 2.0, -0.8]), (-2.5, [0.6] * 3)]:
        pos = [L[i] * a[i] for i in range(3)]
        twist = np.array([0.35, -0.2, 1.3])
        rates, sigmas = wheel_rates_by_contact(pos, d, a, alphas, [r] * 3, psi, twist)
        np.testing.assert_allclose(omni_matrix(L, r, psi, alphas) @ twist, rates, rtol=1e-10)
        np.testing.assert_allclose(
            sliding_matrix(L, psi=psi, alpha=alphas) @ twist, sigmas, rtol=1e-10, atol=1e-12
        )


def test_achieved_velocity_from_contact_constraints():
    """Wheel rates from [R]; the motion they produce from the rolling/free-barrel constraints."""
    a, d = three_wheel_frames()
    L = np.array([0.18, 0.26, -0.09])
    r = 0.038
    for psi, alphas in [
        (0.0, [math.pi / 2] * 3),
        (1.7, [math.pi / 2] * 3),
        (-0.4, [1.2, 1.9, 0.9]),
    ]:
        pos = [L[i] * a[i] for i in range(3)]
        for cmd in ([0.5, 0.0, 0.0], [-0.2, 0.45, 0.7], [0.0, 0.0, -2.0]):
            cmd = np.array(cmd)
            theta_dot = omni_matrix(L, r, psi, alphas) @ cmd
            achieved, _sig, mismatch = contact_solve(pos, d, a, alphas, [r] * 3, psi, theta_dot)
            np.testing.assert_allclose(achieved, cmd, atol=1e-10)
            assert np.max(np.abs(mismatch)) < 1e-12
            inv = body_velocity(omni_matrix(L, r, psi, alphas), theta_dot)
            np.testing.assert_allclose(inv, achieved, atol=1e-10)


def test_pure_motions_have_expected_wheel_rates():
    L = np.array([0.2, 0.2, 0.2])
    r = 0.05
    # pure rotation in place: every wheel turns at L omega / r
    np.testing.assert_allclose(omni_matrix(L, r) @ [0, 0, 1.5], [6.0, 6.0, 6.0])
    # moving along body +y is wheel 1's drive direction: wheel 1 at v/r, others at -v/(2r)
    np.testing.assert_allclose(omni_matrix(L, r) @ [0, 0.3, 0], [6.0, -3.0, -3.0], atol=1e-12)
    # heading 90 deg: world +X is body -y
    np.testing.assert_allclose(
        omni_matrix(L, r, math.pi / 2) @ [0.3, 0, 0], [-6.0, 3.0, 3.0], atol=1e-12
    )


# ----------------------------------------------------------------- singular geometry


def test_sum_of_moment_arms_zero_raises_naming_cause():
    L = [0.3, -0.1, -0.2]
    assert singular_geometry(L) is not None
    assert "L1 + L2 + L3 = 0" in singular_geometry(L)
    for psi in (0.0, 1.1):
        R = omni_matrix(L, 0.05, psi)
        assert abs(omni_det(L, 0.05)) < 1e-9
        with pytest.raises(SingularConfigurationError, match=r"L1 \+ L2 \+ L3 = 0"):
            body_velocity(R, [1.0, -2.0, 0.5])
    # equal non-90 barrel angles: same cause
    with pytest.raises(SingularConfigurationError, match=r"L1 \+ L2 \+ L3 = 0"):
        body_velocity(omni_matrix(L, 0.05, 0.3, 1.0), [1.0, 2.0, 3.0])


def test_singular_rates_sum_to_zero_and_null_motion():
    L = np.array([0.3, -0.1, -0.2])
    R = omni_matrix(L, 0.05)
    rng = np.random.default_rng(3)
    for _ in range(5):
        twist = rng.normal(size=3)
        assert abs((R @ twist).sum()) < 1e-12  # rows sum to (0, 0, sum L / r) = 0


def test_nonsingular_geometries_report_none():
    assert singular_geometry([0.2, 0.2, 0.2]) is None
    assert singular_geometry([0.3, -0.1, -0.19]) is None
    assert singular_geometry([-0.2, -0.3, -0.1]) is None


def test_unequal_alpha_singular_geometry():
    al = np.array([1.0, 2.0, 1.4])
    c = np.cos(al) / np.sin(al)
    # k_i from the cyclic cofactor expansion (derived by hand in the test)
    k = np.array(
        [
            S3 / 2 * (1 + c[1] * c[2]) + (c[1] - c[2]) / 2,
            S3 / 2 * (1 + c[2] * c[0]) + (c[2] - c[0]) / 2,
            S3 / 2 * (1 + c[0] * c[1]) + (c[0] - c[1]) / 2,
        ]
    )
    L = np.array([0.2, 0.1, 0.0])
    L[2] = -(L[0] * k[0] + L[1] * k[1]) / k[2]
    assert abs(np.linalg.det(omni_matrix(L, 0.05, 0.0, al))) < 1e-8
    reason = singular_geometry(L, al)
    assert reason is not None and "unequal" in reason
    with pytest.raises(SingularConfigurationError, match="singular"):
        body_velocity(omni_matrix(L, 0.05, 0.5, al), [1.0, 0.0, 0.0])


def test_alpha_zero_is_singular_configuration():
    with pytest.raises(SingularConfigurationError, match="alpha"):
        omni_matrix([0.2, 0.2, 0.2], 0.05, 0.0, [math.pi / 2, 0.0, math.pi / 2])
    assert "alpha" in singular_geometry([0.2, 0.2, 0.2], 0.0)


# ----------------------------------------------------------------- sliding speeds


@pytest.mark.parametrize(("psi", "alpha"), [(0.0, math.pi / 2), (0.8, math.pi / 2), (-1.9, 1.1)])
def test_sliding_matrix_rank_and_null_space(psi, alpha):
    L = [0.25, -0.08, 0.14]
    S = sliding_matrix(L, psi=psi, alpha=alpha)
    assert numerical_rank(S) == 2
    assert np.linalg.matrix_rank(S) == 2
    np.testing.assert_allclose(S[:, 2], 0.0, atol=1e-15)  # rotation produces no sliding
    null = unreachable_motion(L, psi=psi, alpha=alpha)
    assert null.shape == (1, 3)
    np.testing.assert_allclose(null[0], [0.0, 0.0, 1.0], atol=1e-12)
    if psi == 0.0 and alpha == math.pi / 2:
        a, _d = three_wheel_frames()
        np.testing.assert_allclose(S[:, :2], np.array(a), atol=1e-12)  # radial rows


def test_wheel_rate_matrix_is_full_rank_where_sliding_is_not():
    L = [0.25, -0.08, 0.14]
    assert numerical_rank(omni_matrix(L, 0.05, 0.7)) == 3


# ----------------------------------------------------------------- mecanum / N wheels


def test_mecanum_forward_matches_textbook_form():
    lx, ly, r = 0.31, 0.22, 0.048
    W = mecanum_geometry(lx, ly, r).matrix()
    k = lx + ly
    textbook = (1 / r) * np.array([[1, -1, -k], [1, 1, k], [1, -1, k], [1, 1, -k]])
    np.testing.assert_allclose(W, textbook, rtol=1e-12, atol=1e-12)
    # strafing left: (-, +, -, +)
    assert np.all(np.sign(W @ [0, 0.4, 0]) == [-1, 1, -1, 1])


def test_mecanum_matches_contact_kinematics():
    lx, ly, r = 0.31, 0.22, 0.048
    g = mecanum_geometry(lx, ly, r)
    axles = [np.array([0.0, -1.0])] * 4
    psi = 0.6
    twist = np.array([0.3, -0.5, 0.8])
    rates, _s = wheel_rates_by_contact(
        g.positions, g.drive_dirs, axles, g.alpha, g.radii, psi, twist
    )
    np.testing.assert_allclose(g.matrix(psi) @ twist, rates, rtol=1e-10)
    achieved, _sig, mismatch = contact_solve(
        g.positions, g.drive_dirs, axles, g.alpha, g.radii, psi, rates
    )
    np.testing.assert_allclose(achieved, twist, atol=1e-10)
    assert np.max(np.abs(mismatch)) < 1e-12


def test_mecanum_inverse_consistency():
    g = mecanum_geometry(0.25, 0.2, 0.05)
    rng = np.random.default_rng(11)
    for psi in (0.0, 1.3, -2.8):
        W = g.matrix(psi)
        for _ in range(5):
            twist = rng.normal(size=3)
            sol = solve_body_velocity(W, W @ twist)
            np.testing.assert_allclose(sol.velocity, twist, atol=1e-10)
            assert np.max(np.abs(sol.residual)) < 1e-10
            assert sol.consistent
            assert sol.rank == 3
            assert math.isfinite(sol.condition_number)


def test_mecanum_inconsistent_command_residual():
    g = mecanum_geometry(0.25, 0.2, 0.05)
    W = g.matrix()
    sol = solve_body_velocity(W, [2.0, 0.0, 0.0, 0.0])
    # left null space of the textbook matrix is n = (1, 1, -1, -1)/2 (FL, FR, RR, RL):
    # residual = (n . theta) n
    np.testing.assert_allclose(sol.residual, [0.5, 0.5, -0.5, -0.5], atol=1e-12)
    assert not sol.consistent
    np.testing.assert_allclose(W.T @ sol.residual, 0.0, atol=1e-10)
    # the least-squares motion: the textbook inverse (r/4) [[1,1,1,1],[-1,1,-1,1],...]
    k = 0.45
    np.testing.assert_allclose(sol.velocity, 0.05 / 4 * np.array([2.0, -2.0, -2.0 / k]))
    # singular values of the textbook matrix: (2, 2, 2k)/r
    assert sol.smallest_singular_value == pytest.approx(2 * k / 0.05)
    assert sol.condition_number == pytest.approx(1 / k)


def test_three_wheel_robot_is_an_instance_of_wheel_matrix():
    a, d = three_wheel_frames()
    L = np.array([0.2, 0.15, -0.05])
    alphas = [1.2, 1.5, 2.2]
    pos = np.array([L[i] * a[i] for i in range(3)])
    W = wheel_matrix(pos, np.array(d) * 3.0, 0.05, alphas, 0.4)  # drive dirs get normalised
    np.testing.assert_allclose(W, omni_matrix(L, 0.05, 0.4, alphas), rtol=1e-12)
    np.testing.assert_allclose(
        wheel_sliding_matrix(pos, d, alphas, psi=0.4),
        sliding_matrix(L, psi=0.4, alpha=alphas),
        atol=1e-12,
    )
    sol = solve_body_velocity(W, [1.0, -2.0, 0.5])
    np.testing.assert_allclose(sol.velocity, body_velocity(W, [1.0, -2.0, 0.5]), rtol=1e-10)


def test_solve_reports_rank_deficiency():
    W = omni_matrix([0.3, -0.1, -0.2], 0.05)
    sol = solve_body_velocity(W, [1.0, 1.0, 1.0])
    assert sol.rank == 2
    assert sol.condition_number == math.inf
    np.testing.assert_allclose(sol.residual, [1.0, 1.0, 1.0], atol=1e-10)


# ----------------------------------------------------------------- frames and integration


def test_frame_helpers():
    u, v = world_to_body(math.radians(30.0), 1.0, 0.0)
    assert (u, v) == pytest.approx((S3 / 2, -0.5))
    x, y = body_to_world(math.radians(30.0), u, v)
    assert (x, y) == pytest.approx((1.0, 0.0))


def test_omni_step_matches_numerical_integration():
    from scipy.integrate import solve_ivp

    L, r = [0.2, 0.12, 0.16], 0.05
    theta_dot = np.array([4.0, -1.0, 2.5])
    a, d = three_wheel_frames()
    pos = [L[i] * a[i] for i in range(3)]
    # body twist from contact constraints at psi = 0 (independent of [R]^-1)
    twist, *_ = contact_solve(pos, d, a, [math.pi / 2] * 3, [r] * 3, 0.0, theta_dot)
    u, v, w = twist

    def f(_t, q):
        c, s = math.cos(q[2]), math.sin(q[2])
        return [c * u - s * v, s * u + c * v, w]

    pose0 = [1.5, -0.7, 0.4]
    ref = solve_ivp(f, (0, 0.8), pose0, rtol=1e-11, atol=1e-12).y[:, -1]
    np.testing.assert_allclose(omni_step(pose0, theta_dot, L, r, 0.8), ref, atol=1e-8)
    # straight line (omega = 0) is exact too
    straight = omni_matrix(L, r) @ [0.3, 0.1, 0.0]
    np.testing.assert_allclose(
        omni_step([0, 0, 0.5], straight, L, r, 2.0),
        [
            2 * (0.3 * math.cos(0.5) - 0.1 * math.sin(0.5)),
            2 * (0.3 * math.sin(0.5) + 0.1 * math.cos(0.5)),
            0.5,
        ],
        atol=1e-12,
    )


# ----------------------------------------------------------------- property-based

arm = st.floats(-1.0, 1.0)
radius = st.floats(0.005, 0.5)
angle = st.floats(-math.pi, math.pi)
barrel = st.floats(0.15, math.pi - 0.15).flatmap(lambda x: st.sampled_from([x, -x]))


@settings(max_examples=150, deadline=None)
@given(
    st.lists(arm, min_size=3, max_size=3), radius, angle, st.lists(barrel, min_size=3, max_size=3)
)
def test_property_finite_and_inverse(L, r, psi, alphas):
    R = omni_matrix(L, r, psi, alphas)
    S = sliding_matrix(L, psi=psi, alpha=alphas)
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(S))
    assert math.isfinite(omni_det(L, r, alphas))
    sv = np.linalg.svd(R, compute_uv=False)
    w = np.array([1.3, -0.4, 2.2])
    if singular_geometry(L, alphas) is None:
        assume(sv[0] / sv[-1] < 1e7)
        vel = body_velocity(R, w)
        assert np.all(np.isfinite(vel))
        np.testing.assert_allclose(R @ vel, w, rtol=1e-6, atol=1e-6 * np.abs(w).max())
    else:
        with pytest.raises(SingularConfigurationError):
            body_velocity(R, w)


@settings(max_examples=80, deadline=None)
@given(
    st.floats(0.05, 1.0),
    st.floats(0.05, 1.0),
    radius,
    angle,
    st.lists(st.floats(-50, 50), min_size=4, max_size=4),
)
def test_property_mecanum_least_squares(lx, ly, r, psi, theta):
    W = mecanum_geometry(lx, ly, r).matrix(psi)
    sol = solve_body_velocity(W, theta)
    assert np.all(np.isfinite(sol.velocity)) and np.all(np.isfinite(sol.residual))
    assert sol.rank == 3
    # residual is orthogonal to every achievable wheel-rate vector
    np.testing.assert_allclose(
        W.T @ sol.residual, 0.0, atol=1e-8 * max(1.0, np.abs(theta).max()) / r
    )
    np.testing.assert_allclose(
        W @ sol.velocity + sol.residual, theta, atol=1e-9 * max(1.0, np.abs(theta).max())
    )


@settings(max_examples=60, deadline=None)
@given(
    st.lists(arm, min_size=3, max_size=3),
    radius,
    st.floats(0.0, 5.0),
    st.lists(st.floats(-30, 30), min_size=3, max_size=3),
)
def test_property_step_finite(L, r, dt, theta):
    assume(singular_geometry(L) is None)
    R = omni_matrix(L, r)
    sv = np.linalg.svd(R, compute_uv=False)
    assume(sv[0] / sv[-1] < 1e7)
    pose = omni_step([0.1, -0.2, 0.3], theta, L, r, dt)
    assert np.all(np.isfinite(pose))


# ----------------------------------------------------------------- bad arguments


@pytest.mark.parametrize("bad_r", [0.0, -0.05, float("nan"), float("inf")])
def test_bad_radius(bad_r):
    with pytest.raises(ValueError, match=r"\br\b"):
        omni_matrix([0.2, 0.2, 0.2], bad_r)
    with pytest.raises(ValueError, match=r"\br\b"):
        omni_wheel_centre_velocity(bad_r, 1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match=r"\br\b"):
        mecanum_geometry(0.2, 0.2, bad_r)


def test_bad_arguments_name_the_argument():
    with pytest.raises(ValueError, match="L must have shape"):
        omni_matrix([0.2, 0.2], 0.05)
    with pytest.raises(ValueError, match="L must be finite"):
        omni_matrix([0.2, float("nan"), 0.2], 0.05)
    with pytest.raises(ValueError, match="psi"):
        omni_matrix([0.2, 0.2, 0.2], 0.05, float("nan"))
    with pytest.raises(ValueError, match="alpha"):
        omni_matrix([0.2, 0.2, 0.2], 0.05, 0.0, [1.0, 1.0])
    with pytest.raises(ValueError, match="theta_dot"):
        body_velocity(omni_matrix([0.2, 0.2, 0.2], 0.05), [1.0, 2.0])
    with pytest.raises(ValueError, match="R must be a 3 x 3"):
        body_velocity(np.eye(4)[:, :3], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="theta_dot"):
        body_velocity(np.eye(3), [1.0, float("nan"), 3.0])
    with pytest.raises(ValueError, match="positions"):
        wheel_matrix(np.zeros((3, 3)), np.zeros((3, 2)), 0.05)
    with pytest.raises(ValueError, match="drive_dirs"):
        wheel_matrix(np.ones((3, 2)), np.zeros((3, 2)), 0.05)
    with pytest.raises(ValueError, match="radii"):
        wheel_matrix(np.ones((2, 2)), np.ones((2, 2)), [0.05, -0.01])
    with pytest.raises(ValueError, match="W must have shape"):
        solve_body_velocity(np.ones((4, 2)), [1, 2, 3, 4])
    with pytest.raises(ValueError, match="half_width"):
        mecanum_geometry(0.2, 0.0, 0.05)
    with pytest.raises(ValueError, match="dt"):
        omni_step([0, 0, 0], [1, 1, 1], [0.2, 0.2, 0.2], 0.05, -0.1)


def test_the_condition_number_is_unit_free() -> None:
    """The same robot in metres and in millimetres: the raw cond([R]) changes (its ψ̇ column
    has other units than the ẋ, ẏ columns), the unit-free κ does not."""
    from wmr_lab.physics.omni import omni_matrix, unit_free_condition_number

    L, r, alpha = (0.3, -0.1, 0.25), 0.05, (1.2, 1.5, 1.9)
    w_m = omni_matrix(L, r, alpha=alpha)
    w_mm = omni_matrix(tuple(1000 * x for x in L), 1000 * r, alpha=alpha)
    kappa_m, lc_m = unit_free_condition_number(w_m)
    kappa_mm, lc_mm = unit_free_condition_number(w_mm)
    assert math.isclose(kappa_m, kappa_mm, rel_tol=1e-9)
    assert math.isclose(lc_mm, 1000 * lc_m, rel_tol=1e-9)
    raw_m, raw_mm = np.linalg.cond(w_m), np.linalg.cond(w_mm)
    assert not math.isclose(raw_m, raw_mm, rel_tol=1e-3)  # the raw one is not unit-free
    singular = omni_matrix((0.3, -0.1, -0.2), r)  # L1 + L2 + L3 = 0 at alpha = 90°
    assert math.isinf(unit_free_condition_number(singular)[0])
