"""Tests for wmr_lab.physics.integrate: observed order against tight references, stiff behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_lab.physics.integrate import (
    euler_step,
    integrate_fixed,
    integrate_reference,
    linear_implicit_euler_step,
    numerical_jacobian,
    rk4_step,
)
from wmr_lab.physics.slip import burckhardt
from wmr_lab.physics.wheel import WheelParams, wheel_jacobian, wheel_rhs


# a smooth nonlinear test problem: damped pendulum theta'' = -(g/l) sin(theta) - c theta'
def pend(y):
    return np.array([y[1], -4.0 * math.sin(y[0]) - 0.3 * y[1]])


def pend_jac(y):
    return np.array([[0.0, 1.0], [-4.0 * math.cos(y[0]), -0.3]])


Y0 = np.array([1.2, -0.4])
T_END = 2.5


def _final_error(step, dt, f=pend, jac=pend_jac, y0=Y0, t_end=T_END, ref=None):
    _, y = integrate_fixed(step, f, y0, t_end, dt, jac=jac)
    return np.max(np.abs(y[-1] - ref))


@pytest.fixture(scope="module")
def pend_ref():
    _, y = integrate_reference(pend, Y0, T_END, [T_END], method="Radau", jac=pend_jac)
    return y[-1]


@pytest.mark.parametrize(
    ("step", "order", "dts"),
    [
        (euler_step, 1, (0.01, 0.005, 0.0025)),
        (linear_implicit_euler_step, 1, (0.01, 0.005, 0.0025)),
        (rk4_step, 4, (0.05, 0.025, 0.0125)),
    ],
)
def test_observed_order_smooth_ode(step, order, dts, pend_ref):
    errs = [_final_error(step, dt, ref=pend_ref) for dt in dts]
    ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
    for q in ratios:
        assert 2**order * 0.85 < q < 2**order * 1.15, (errs, ratios)


def test_reference_methods_agree_with_closed_form():
    # y' = -k y + linear coupling: y = expm(A t) y0, checked against the eigen-decomposition
    a = np.array([[-3.0, 1.0], [0.5, -0.2]])
    w, v = np.linalg.eig(a)
    y0 = np.array([1.0, -2.0])
    t = np.linspace(0.0, 3.0, 7)
    exact = np.array([(v @ np.diag(np.exp(w * s)) @ np.linalg.solve(v, y0)).real for s in t])
    for method in ("Radau", "LSODA"):
        tt, y = integrate_reference(lambda y: a @ y, y0, 3.0, t, method=method, jac=lambda y: a)
        np.testing.assert_allclose(tt, t)
        np.testing.assert_allclose(y, exact, rtol=1e-8, atol=1e-10)


def test_linear_implicit_euler_is_backward_euler_on_linear_problems():
    a = np.array([[-1e6, 2.0, 0.0], [0.0, -3.0, 1.0], [1.0, 0.0, -0.5]])
    y = np.array([0.3, -1.1, 2.0])
    dt = 0.1
    y1 = linear_implicit_euler_step(lambda s: a @ s, lambda s: a, y, dt)
    # backward Euler residual y1 - y - dt A y1 = 0
    # to rounding: the solve loses ~cond(I - dt A) ~ 1e5 times machine precision
    scale = np.abs(y) + np.abs(dt * a) @ np.abs(y1)
    np.testing.assert_array_less(np.abs(y1 - y - dt * (a @ y1)), 1e-10 * scale)


def test_stiff_decay_damped_by_rosenbrock_not_by_rk4():
    lam = -1e5
    f = lambda y: lam * y  # noqa: E731
    jac = lambda y: np.array([[lam]])  # noqa: E731
    _, yr = integrate_fixed(linear_implicit_euler_step, f, [1.0], 1.0, 1 / 60, jac=jac)
    assert np.all(np.abs(np.diff(np.abs(yr[:, 0]))) <= 1.0) and abs(yr[-1, 0]) < 1e-30
    _, yk = integrate_fixed(rk4_step, f, [1.0], 0.1, 1 / 60)
    assert abs(yk[-1, 0]) > 1e10  # explicit RK4 far outside its stability region
    # and stable once dt |lambda| < 2.78 (the real-axis RK4 stability limit ~2.785)
    _, yk2 = integrate_fixed(rk4_step, f, [1.0], 0.01, 2.7e-5)
    assert abs(yk2[-1, 0]) < 1.0


def test_no_mutation_and_grid():
    y0 = np.array([1.2, -0.4])
    keep = y0.copy()
    for step in (euler_step, rk4_step):
        out = step(pend, y0, 0.1)
        assert out is not y0
    out = linear_implicit_euler_step(pend, pend_jac, y0, 0.1)
    np.testing.assert_array_equal(y0, keep)
    jm = pend_jac(y0)
    jm_keep = jm.copy()
    linear_implicit_euler_step(pend, lambda y: jm, y0, 0.1)
    np.testing.assert_array_equal(jm, jm_keep)
    t, y = integrate_fixed(rk4_step, pend, y0, 1.0, 0.3)
    assert t[-1] == 1.0 and len(t) == 5 and y.shape == (5, 2)
    np.testing.assert_allclose(np.diff(t)[:3], 0.3)
    np.testing.assert_array_equal(y[0], keep)
    t, y = integrate_fixed(euler_step, pend, y0, 1.0, 0.1)
    assert len(t) == 11  # 1.0 / 0.1 is not exactly 10 in floating point; no sliver step
    np.testing.assert_array_equal(y0, keep)


def test_bad_arguments():
    with pytest.raises(ValueError, match="jac"):
        integrate_fixed(linear_implicit_euler_step, pend, Y0, 1.0, 0.1)
    with pytest.raises(ValueError, match="dt"):
        integrate_fixed(rk4_step, pend, Y0, 1.0, 0.0)
    with pytest.raises(ValueError, match="t_end"):
        integrate_fixed(rk4_step, pend, Y0, math.nan, 0.1)
    with pytest.raises(ValueError, match="method"):
        integrate_reference(pend, Y0, 1.0, method="Euler")


def test_numerical_jacobian():
    y = np.array([0.7, 1.3])
    np.testing.assert_allclose(numerical_jacobian(pend, y), pend_jac(y), rtol=1e-7, atol=1e-8)


# ------------------------------------------------ the wheel (slide 18), a smooth regime
# M = 12.5 kg, r = 0.1 m, J = 0.02 kg m^2, dry asphalt, quadratic drag 0.4 N s^2/m^2; start
# driving with 5 % slip (the steady slip is ~1.7 %), theta_dot > v/r throughout, so the slip
# denominator is theta_dot and the RHS is smooth.  Without drag the run would be useless here:
# J theta_dot + M r v = tau t is linear (conserved exactly by every scheme) and lambda settles
# on the same root, so the final state carries no integration error.
WP = WheelParams(12.5, 0.1, 0.02, drag=0.4)
CURVE = burckhardt("dry_asphalt")
TAU = 6.0
W0 = np.array([0.0, 1.9, 0.0, 20.0])
W_END = 0.5


def wf(y):
    return wheel_rhs(y, TAU, WP, CURVE)


def wj(y):
    return wheel_jacobian(y, TAU, WP, CURVE)


@pytest.fixture(scope="module")
def wheel_ref():
    _, y = integrate_reference(wf, W0, W_END, [W_END], method="Radau", jac=wj)
    _, y2 = integrate_reference(wf, W0, W_END, [W_END], method="LSODA", jac=wj)
    np.testing.assert_allclose(y[-1], y2[-1], rtol=1e-7)
    return y[-1]


@pytest.mark.parametrize(
    ("step", "order", "dts"),
    [
        (linear_implicit_euler_step, 1, (1 / 60, 1 / 120, 1 / 240)),
        (rk4_step, 4, (1e-3, 5e-4, 2.5e-4)),
    ],
)
def test_observed_order_on_wheel(step, order, dts, wheel_ref):
    errs = []
    for dt in dts:
        _, y = integrate_fixed(step, wf, W0, W_END, dt, jac=wj)
        errs.append(np.max(np.abs(y[-1] - wheel_ref)))
    ratios = [errs[i] / errs[i + 1] for i in range(len(errs) - 1)]
    for q in ratios:
        assert 2**order * 0.8 < q < 2**order * 1.2, (errs, ratios)
