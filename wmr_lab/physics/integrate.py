"""Fixed-step integrators and a tight-tolerance reference solver (issue 3, item 3).

All schemes integrate an autonomous ODE ``y' = f(y)``; inputs (torques, commands) are held
constant over a step by closing over them (``lambda y: rhs(y, tau)``).  ``y`` is a 1-D float
array; no function mutates its input.

* :func:`euler_step` -- explicit Euler, order 1.
* :func:`rk4_step` -- classical Runge-Kutta, order 4.  Explicit: for the stiff slip ODE near
  lambda = 0 it needs ``dt |lambda_max| < ~2.8`` (see ``wmr_lab.physics.wheel.stiff_eigenvalue``).
* :func:`linear_implicit_euler_step` -- linearly implicit (Rosenbrock-) Euler,
  ``y+ = y + (I - dt J)^-1 dt f(y)`` with J = df/dy at y; order 1, L-stable on linear
  problems, one linear solve per step and no iteration: the choice for live stepping at
  60 Hz on the stiff slip dynamics.
* :func:`exponential_euler_step` -- exponential Rosenbrock-Euler,
  ``y+ = y + dt phi_1(dt J) f(y)``: order 2, exact for linear autonomous systems however
  stiff (no stability limit and no numerical lag of fast modes); ``phi_1`` from the matrix
  exponential (:func:`expm`) of an augmented matrix.
* :func:`integrate_fixed` -- runs any of these on a fixed grid.
* :func:`integrate_reference` -- ``scipy.integrate.solve_ivp`` (Radau or LSODA) at tight
  tolerances: the reference for offline runs and for convergence tests.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from wmr_lab.physics._scipy import solve_ivp

__all__ = [
    "euler_step",
    "rk4_step",
    "linear_implicit_euler_step",
    "numerical_jacobian",
    "expm",
    "exponential_euler_step",
    "integrate_fixed",
    "integrate_reference",
]

Rhs = Callable[[np.ndarray], np.ndarray]
Jac = Callable[[np.ndarray], np.ndarray]


def euler_step(f: Rhs, y: np.ndarray, dt: float) -> np.ndarray:
    """Explicit Euler: ``y+ = y + dt f(y)`` (order 1)."""
    return y + dt * np.asarray(f(y), dtype=float)


def rk4_step(f: Rhs, y: np.ndarray, dt: float) -> np.ndarray:
    """Classical RK4: ``y+ = y + dt (k1 + 2 k2 + 2 k3 + k4) / 6`` (order 4)."""
    h = 0.5 * dt
    k1 = np.asarray(f(y), dtype=float)
    k2 = np.asarray(f(y + h * k1), dtype=float)
    k3 = np.asarray(f(y + h * k2), dtype=float)
    k4 = np.asarray(f(y + dt * k3), dtype=float)
    return y + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def linear_implicit_euler_step(f: Rhs, jac: Jac, y: np.ndarray, dt: float) -> np.ndarray:
    """Linearly implicit (Rosenbrock-) Euler: ``y+ = y + (I - dt J(y))^-1 dt f(y)``.

    One Newton iteration of backward Euler started at y; order 1; exact for linear
    autonomous systems' stability function ``1/(1 - dt lambda)`` (L-stable), so stiff slip
    modes are damped instead of oscillating.  ``jac(y)`` returns the n x n matrix df/dy.
    """
    fy = np.asarray(f(y), dtype=float)
    a = -dt * np.asarray(jac(y), dtype=float)  # new array: never mutates jac's result
    a.flat[:: a.shape[0] + 1] += 1.0  # I - dt J without allocating an identity
    return y + np.linalg.solve(a, dt * fy)


linear_implicit_euler_step.needs_jac = True  # type: ignore[attr-defined]  # read by integrators


def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the [6/6] Pade approximant.

    ``A / 2^s`` is brought to 1-norm <= 0.5, where the [6/6] Pade approximant's truncation
    error is below 1e-16 (Higham, *SIAM J. Matrix Anal. Appl.* 26, 2005: theta_6 = 0.54), and
    the result is squared s times.  For the small dense matrices of a live step (about
    16 x 16), several times cheaper than ``scipy.linalg.expm``, which picks among Pade
    degrees by norm estimates.
    """
    A = np.asarray(A, dtype=float)
    nrm = float(np.abs(A).sum(axis=0).max()) if A.size else 0.0
    s = max(0, math.ceil(math.log2(nrm / 0.5))) if nrm > 0.5 else 0
    X = A / 2.0**s
    X2 = X @ X
    X4 = X2 @ X2
    eye = np.eye(A.shape[0])
    U = X @ (0.5 * eye + X2 / 66.0 + X4 / 15840.0)
    V = eye + (5.0 / 44.0) * X2 + X4 / 792.0 + (X4 @ X2) / 665280.0
    E = np.linalg.solve(V - U, V + U)
    for _ in range(s):
        E = E @ E
    return E


def exponential_euler_step(
    fj: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], y: np.ndarray, dt: float
) -> np.ndarray:
    """Exponential Rosenbrock-Euler step ``y+ = y + dt phi_1(dt J) f(y)``, ``phi_1(z) =
    (e^z - 1) / z``, for ``fj(y) -> (f(y), J(y))``.

    Order 2 (with the exact Jacobian; Hochbruck, Ostermann & Schweitzer, *SIAM J. Numer.
    Anal.* 47, 2009); exact for ``y' = J y + b``, so a stiff mode is neither amplified nor
    damped or delayed wrongly, whatever ``dt J``.  ``phi_1(dt J) dt f`` is the last column of
    the exponential of ``[[dt J, dt f], [0, 0]]``.
    """
    f, J = fj(np.asarray(y, dtype=float))
    n = f.size
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = dt * np.asarray(J, dtype=float)
    A[:n, n] = dt * np.asarray(f, dtype=float)
    return y + expm(A)[:n, n]


def numerical_jacobian(f: Rhs, y: np.ndarray, h: float = 1e-7) -> np.ndarray:
    """Central-difference Jacobian df/dy (for tests and for models without an analytic one)."""
    y = np.asarray(y, dtype=float)
    n = y.size
    out = np.empty((n, n))
    for j in range(n):
        s = h * max(1.0, abs(y[j]))
        e = np.zeros(n)
        e[j] = s
        out[:, j] = (np.asarray(f(y + e)) - np.asarray(f(y - e))) / (2.0 * s)
    return out


def integrate_fixed(
    step: Callable,
    f: Rhs,
    y0,
    t_end: float,
    dt: float,
    jac: Jac | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate ``y' = f(y)`` from t = 0 to t_end with a fixed-step scheme.

    ``step`` is one of :func:`euler_step`, :func:`rk4_step`, :func:`linear_implicit_euler_step`
    (or any callable with the same signature; a step that needs a Jacobian carries the
    attribute ``needs_jac = True`` and is called as ``step(f, jac, y, dt)``).
    The grid has ``n = ceil(t_end / dt)`` steps (to 1e-9 relative); the last step is shortened
    so that it ends exactly at t_end.  Returns ``(t, Y)`` with t of shape (n+1,) and Y of shape
    (n+1, len(y0)), ``Y[0] = y0``.
    """
    dt = float(dt)
    t_end = float(t_end)
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"dt must be finite and > 0, got {dt!r}")
    if not math.isfinite(t_end) or t_end < 0.0:
        raise ValueError(f"t_end must be finite and >= 0, got {t_end!r}")
    needs_jac = bool(getattr(step, "needs_jac", False))
    if needs_jac and jac is None:
        raise ValueError("jac: this step needs a Jacobian function jac(y) -> df/dy")
    y = np.array(y0, dtype=float).ravel()
    n = max(0, math.ceil(t_end / dt * (1.0 - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt, t_end)
    if n:
        t[-1] = t_end
    out = np.empty((n + 1, y.size))
    out[0] = y
    for i in range(n):
        h = t[i + 1] - t[i]
        y = step(f, jac, y, h) if needs_jac else step(f, y, h)
        out[i + 1] = y
    return t, out


def integrate_reference(
    f: Rhs,
    y0,
    t_end: float,
    t_eval=None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str = "Radau",
    jac: Jac | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Tight-tolerance reference solution with ``scipy.integrate.solve_ivp``.

    ``method`` is "Radau" (implicit Runge-Kutta, order 5) or "LSODA" (switches between
    Adams and BDF on detected stiffness); both use ``jac`` if given.  Returns ``(t, Y)`` with
    Y of shape (len(t), len(y0)) (the same layout as :func:`integrate_fixed`); t is t_eval if
    given, otherwise the solver's own steps.  Raises RuntimeError if the solver fails.
    """
    if method not in ("Radau", "LSODA", "BDF", "RK45", "DOP853"):
        raise ValueError(f"method must be 'Radau' or 'LSODA' (or BDF/RK45/DOP853), got {method!r}")
    y0 = np.array(y0, dtype=float).ravel()
    kw = {}
    if jac is not None and method in ("Radau", "LSODA", "BDF"):
        kw["jac"] = lambda _t, y: jac(y)
    sol = solve_ivp(
        lambda _t, y: f(y),
        (0.0, float(t_end)),
        y0,
        method=method,
        t_eval=None if t_eval is None else np.asarray(t_eval, dtype=float),
        rtol=rtol,
        atol=atol,
        **kw,
    )
    if not sol.success:
        raise RuntimeError(f"reference solve ({method}) failed: {sol.message}")
    return sol.t, sol.y.T.copy()
