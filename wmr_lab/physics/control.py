"""Controllers and reference trajectories for the three-omni-wheel platform (slides 21-22).

Both controllers see the pose ``X = (x, y, psi)`` (world frame) and the body-frame
velocities ``q_b = (u, v, omega)`` of :mod:`wmr_lab.physics.platform`; the world-frame rates are
``X' = (Rot(psi) (u, v), omega)``.  Errors ``e = X_d - X`` (psi error wrapped to (-pi, pi])
and ``e' = X_d' - X'`` are formed in the WORLD frame.

Cartesian PID (slide 21)::

    F_w = K_v e' + K_p e + K_i int e dt          (a world-frame force and yaw moment)
    F_b = (Rot(-psi) F_w[:2], F_w[2])              (rotated into the body frame)
    tau = R^-T F_b

``R^T tau`` is the generalised force on ``q_b`` in both plant models (slide 20 gives
``r R^T F``; ideal rolling gives ``M* q_b' + omega Q q_b = R^T tau``), so ``tau = R^-T F_b``
applies exactly the Cartesian force ``F_b``.  On the ideal-rolling plant each axis is then
``m_eff e'' + K_v e' + K_p e + K_i int e = m_eff X_d''`` with ``m_eff = M*_kk``: 350 kg for x
and y and 155 kg m^2 for psi with the slide-22 numbers.  ``K_v = 2 sqrt(K_p)`` is critical
damping only for m_eff = 1: here ``zeta = K_v / (2 sqrt(K_p m_eff)) = 1/sqrt(m_eff)``
= 0.053 (x, y) and 0.080 (psi), natural frequencies 0.21 and 0.31 rad/s; K_i = 0.1 barely
moves the poles (see :func:`pid_damping`).  The PID is badly under-damped on this robot.

Model-based controller (slide 21, "ideal rolling" model)::

    tau'  = X_d'' + K_v e' + K_p e                          (world frame, an acceleration)
    a_b   = (Rot(-psi) tau'[:2] + omega (v, -u), tau'[2])   (desired q_b')
    tau   = alpha a_b + beta,   alpha = R^-T M*,   beta = R^-T (omega Q q_b + D q_b)

Body-frame acceleration: ``X'[:2] = Rot(psi) (u, v)`` gives
``X''[:2] = Rot(psi) ((u', v') + omega (-v, u))``, so the ``q_b'`` that produces the world
acceleration ``tau'`` is ``Rot(-psi) tau'[:2] - omega (-v, u)`` (the ``omega x v`` term).
On the ideal-rolling plant this makes ``e'' + K_v e' + K_p e = 0`` exactly (critically damped,
zeta = 1, for K_v = 2 sqrt(K_p)), and from a consistent start the reference is tracked
exactly.  ``D`` is the (optional, default zero) drag of the model.

Reference trajectories (each ``traj(t) -> (X_d, X_d', X_d'')``, arrays of 3): :class:`Ramp`
(straight line at constant speed), :class:`Circle` (radius 2 m by default, constant speed),
:class:`FigureEight` (lemniscate of Gerono).

:func:`simulate` closes the loop on the slip plant or the ideal-rolling plant.
:func:`closed_loop_step` (slip plant or ideal rolling) is one step of the closed loop that is
accurate at the live frame period 1/60 s (``simulate(method="live")`` runs it): a
tracked circle's errors are tenths of a millimetre, and the first-order linearly implicit
Euler step with a sampled-and-held controller overstates them tenfold at 1/60 s (its error,
about 2 mm, is of order dt); the exponential step agrees with the continuous closed loop
(LSODA) within about 1 %, also near the traction limit and at a start from rest (tests).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from wmr_lab.physics._validate import finite
from wmr_lab.physics.integrate import exponential_euler_step, integrate_reference, rk4_step
from wmr_lab.physics.omni import body_to_world, world_to_body
from wmr_lab.physics.platform import (
    PlatformParams,
    ideal_rhs,
    ideal_step,
    platform_jacobian,
    platform_rhs,
    platform_rhs_jacobian,
    platform_step,
    rolling_state,
)
from wmr_lab.physics.slip import scalable, slip_ratio_regularised, slip_ratio_regularised_grad

__all__ = [
    "KP_DEFAULT",
    "KV_DEFAULT",
    "KI_DEFAULT",
    "Ramp",
    "Circle",
    "FigureEight",
    "PIDController",
    "ModelBasedController",
    "SimResult",
    "simulate",
    "closed_loop_step",
    "pid_damping",
    "pid_ramp_error_linear",
    "world_rates",
]

KP_DEFAULT = 15.0
KV_DEFAULT = 2.0 * math.sqrt(KP_DEFAULT)
KI_DEFAULT = 0.1

Ref = tuple[np.ndarray, np.ndarray, np.ndarray]
_KINK_TOL = 1e-9  # s: a time this close to a ramp's start or stop counts as past it


_finite = finite


def _wrap(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


def world_rates(state) -> np.ndarray:
    """World-frame rates ``X' = (Rot(psi)(u, v), omega)`` of a 6- or 12-entry state."""
    y = np.asarray(state, dtype=float)
    xd, yd = body_to_world(y[2], y[3], y[4])
    return np.array([float(xd), float(yd), y[5]])


# ----------------------------------------------------------------------------- trajectories


@dataclass(frozen=True)
class Ramp:
    """Straight line at constant speed (slide 22, top figure): the "ramp" x_d(t).

    ``X_d(t) = (start + speed * s(t) * (cos direction, sin direction), heading)`` with
    ``s = clip(t - t_start, 0, duration)`` (duration None: the ramp never stops).  The
    velocity is right-continuous: ``speed`` from t_start on, zero from the stop on (a
    step's controller, evaluated at the step's start, sees what follows); a time within
    1 ns of the start or the stop counts as past it (a step grid's round-off).
    speed [m/s] >= 0, direction [rad] in the world frame, heading [rad] held constant.
    """

    speed: float = 0.1
    direction: float = 0.0
    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    t_start: float = 0.0
    duration: float | None = None

    def __post_init__(self) -> None:
        _finite("speed", self.speed, nonneg=True)
        _finite("direction", self.direction)
        _finite("heading", self.heading)
        _finite("t_start", self.t_start)
        if self.duration is not None:
            _finite("duration", self.duration, positive=True)

    def __call__(self, t: float) -> Ref:
        s = t - self.t_start
        moving = s >= -_KINK_TOL and (self.duration is None or s < self.duration - _KINK_TOL)
        s = min(max(s, 0.0), math.inf if self.duration is None else self.duration)
        c, sn = math.cos(self.direction), math.sin(self.direction)
        X = np.array(
            [self.start[0] + self.speed * s * c, self.start[1] + self.speed * s * sn, self.heading]
        )
        Xd = np.array([self.speed * c, self.speed * sn, 0.0]) if moving else np.zeros(3)
        return X, Xd, np.zeros(3)

    def radial_error(self, X: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Distance from the reference point (no circle here) [m]."""
        return np.hypot(X[..., 0] - ref[..., 0], X[..., 1] - ref[..., 1])


@dataclass(frozen=True)
class Circle:
    """Circle of ``radius`` [m] (default 2 m, slide 22) at constant ``speed`` [m/s], CCW.

    Starts at ``start`` moving along +X, centre at ``start + (0, radius)``:
    ``phi = speed t / radius``, ``X_d = start + radius (sin phi, 1 - cos phi)``,
    ``X_d' = speed (cos phi, sin phi)``, ``X_d'' = speed^2/radius (-sin phi, cos phi)``.
    Heading: constant ``heading`` (the omni platform translates around the circle), or with
    ``face_velocity`` ``psi_d = heading + phi`` (turns with the tangent).
    """

    radius: float = 2.0
    speed: float = 1.0
    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0
    face_velocity: bool = False

    def __post_init__(self) -> None:
        _finite("radius", self.radius, positive=True)
        _finite("speed", self.speed, nonneg=True)
        _finite("heading", self.heading)

    @property
    def center(self) -> tuple[float, float]:
        return (self.start[0], self.start[1] + self.radius)

    @property
    def rate(self) -> float:
        """Angular rate of the reference point about the centre, speed / radius [rad/s]."""
        return self.speed / self.radius

    def __call__(self, t: float) -> Ref:
        w = self.rate
        ph = w * t
        s, c = math.sin(ph), math.cos(ph)
        R, V = self.radius, self.speed
        psi = self.heading + (ph if self.face_velocity else 0.0)
        wpsi = w if self.face_velocity else 0.0
        X = np.array([self.start[0] + R * s, self.start[1] + R * (1.0 - c), psi])
        Xd = np.array([V * c, V * s, wpsi])
        Xdd = np.array([-V * w * s, V * w * c, 0.0])
        return X, Xd, Xdd

    def radial_error(self, X: np.ndarray, ref: np.ndarray | None = None) -> np.ndarray:
        """Signed radial error ``|X - centre| - radius`` [m] (positive outside)."""
        cx, cy = self.center
        return np.hypot(X[..., 0] - cx, X[..., 1] - cy) - self.radius


@dataclass(frozen=True)
class FigureEight:
    """Figure eight (lemniscate of Gerono) of half-width ``size`` [m] and ``period`` [s].

    ``w = 2 pi / period``: ``X_d = start + size (sin wt, sin wt cos wt)``, heading constant.
    The peak speed is ``size w`` (at the crossing, 45 deg).
    """

    size: float = 2.0
    period: float = 20.0
    start: tuple[float, float] = (0.0, 0.0)
    heading: float = 0.0

    def __post_init__(self) -> None:
        _finite("size", self.size, positive=True)
        _finite("period", self.period, positive=True)
        _finite("heading", self.heading)

    def __call__(self, t: float) -> Ref:
        w = 2.0 * math.pi / self.period
        a = self.size
        s, c = math.sin(w * t), math.cos(w * t)
        s2, c2 = math.sin(2 * w * t), math.cos(2 * w * t)
        X = np.array([self.start[0] + a * s, self.start[1] + 0.5 * a * s2, self.heading])
        Xd = np.array([a * w * c, a * w * c2, 0.0])
        Xdd = np.array([-a * w * w * s, -2.0 * a * w * w * s2, 0.0])
        return X, Xd, Xdd

    def radial_error(self, X: np.ndarray, ref: np.ndarray) -> np.ndarray:
        """Distance from the reference point [m]."""
        return np.hypot(X[..., 0] - ref[..., 0], X[..., 1] - ref[..., 1])


# ----------------------------------------------------------------------------- controllers


def _floats(a) -> list[float]:
    """A state, reference or gain vector as a list of floats (the control hot path works on
    Python floats: 3-vectors in numpy cost more in call overhead than in arithmetic)."""
    return a.tolist() if isinstance(a, np.ndarray) else [float(x) for x in a]


def _errors(y: list[float], ref: Ref) -> tuple[list[float], list[float], float, float]:
    """World-frame e = X_d - X (psi wrapped), e' = X_d' - X', and cos psi, sin psi."""
    X, V = _floats(ref[0]), _floats(ref[1])
    psi, u, v = y[2], y[3], y[4]
    c, s = math.cos(psi), math.sin(psi)
    e = [X[0] - y[0], X[1] - y[1], _wrap(X[2] - psi)]
    return e, [V[0] - (c * u - s * v), V[1] - (s * u + c * v), V[2] - y[5]], c, s


def _mat_vec(rows, x) -> list[float]:
    return [r[0] * x[0] + r[1] * x[1] + r[2] * x[2] for r in rows]


def _pd_jacobian(y: list[float], c: float, s: float, kp, kv) -> list[list[float]]:
    """d(Kv e' + Kp e)/d(x, y, psi, u, v, omega), 3 x 6 (world frame): e = X_d - X gives
    -Kp on the pose; e' = X_d' - Rot(psi) (u, v, omega) gives d e'/d psi = (y', -x', 0) and
    d e'/d(u, v, omega) = -Rot(psi)."""
    xd, yd = c * y[3] - s * y[4], s * y[3] + c * y[4]
    return [
        [-kp[0], 0.0, kv[0] * yd, -kv[0] * c, kv[0] * s, 0.0],
        [0.0, -kp[1], -kv[1] * xd, -kv[1] * s, -kv[1] * c, 0.0],
        [0.0, 0.0, -kp[2], 0.0, 0.0, -kv[2]],
    ]


def _to_body_jacobian(G, vec, c: float, s: float) -> list[list[float]]:
    """d/d(state) of (Rot(-psi) vec[:2], vec[2]) given G = d vec/d(state) (3 x n): the
    rotated G plus, in the psi column, the derivative of Rot(-psi)."""
    out = [
        [c * a + s * b for a, b in zip(G[0], G[1], strict=True)],
        [-s * a + c * b for a, b in zip(G[0], G[1], strict=True)],
        list(G[2]),
    ]
    out[0][2] += -s * vec[0] + c * vec[1]
    out[1][2] += -c * vec[0] - s * vec[1]
    return out


def _gains(name: str, value) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError(f"{name} must be a number or 3 numbers >= 0 (x, y, psi), got {value!r}")
    x, y, z = (float(g) for g in a)
    return (x, y, z)


@dataclass(frozen=True)
class _Gains:
    """What both controllers share: the robot model ``params`` and per-axis gains, each of
    ``_GAINS`` checked once into a float triple ``_<gain>`` (x, y, psi), and the rows of
    ``R^-T`` and ``M*`` as float tuples."""

    _GAINS: ClassVar[tuple[str, ...]] = ("Kp", "Kv")
    params: PlatformParams = field(default_factory=PlatformParams)
    Kp: float | tuple[float, float, float] = KP_DEFAULT
    Kv: float | tuple[float, float, float] = KV_DEFAULT
    _Kp: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _Kv: tuple[float, float, float] = field(init=False, repr=False, compare=False)
    _rows: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for nm in self._GAINS:
            object.__setattr__(self, "_" + nm, _gains(nm, getattr(self, nm)))
        m = self.params.mats
        rows = tuple(tuple(tuple(_floats(r)) for r in a) for a in (m.R_invT, m.M_star))
        object.__setattr__(self, "_rows", (*rows, tuple(_floats(m.drag))))


@dataclass(frozen=True)
class PIDController(_Gains):
    """Cartesian PID of slide 21: ``tau = R^-T F_b``, F formed in the world frame.

    Gains per axis (x, y, psi): Kp [N/m, N m/rad], Kv [N s/m], Ki [N/(m s)]; defaults are
    slide 22's 15, 2 sqrt(15), 0.1.  The integral of the world-frame pose error is the
    controller's internal state (``n_internal = 3``).
    """

    _GAINS: ClassVar[tuple[str, ...]] = ("Kp", "Kv", "Ki")
    Ki: float | tuple[float, float, float] = KI_DEFAULT
    n_internal: int = field(default=3, init=False)
    name: str = field(default="pid", init=False)
    _Ki: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def torque(self, state, ref: Ref, internal) -> np.ndarray:
        """Wheel torques [N m] for a plant state (6 or 12 entries), a reference and the
        error integral ``internal`` (3)."""
        e, ed, c, s = _errors(_floats(state), ref)
        z, kp, kv, ki = _floats(internal), self._Kp, self._Kv, self._Ki
        F = [kv[k] * ed[k] + kp[k] * e[k] + ki[k] * z[k] for k in range(3)]
        fb = (c * F[0] + s * F[1], -s * F[0] + c * F[1], F[2])  # Rot(-psi): body frame
        return np.array(_mat_vec(self._rows[0], fb))

    def torque_jacobian(self, state, ref: Ref, internal) -> np.ndarray:
        """d torque / d(x, y, psi, u, v, omega, z_1, z_2, z_3), 3 x 9 (analytic)."""
        y = _floats(state)
        e, ed, c, s = _errors(y, ref)
        z, kp, kv, ki = _floats(internal), self._Kp, self._Kv, self._Ki
        F = [kv[k] * ed[k] + kp[k] * e[k] + ki[k] * z[k] for k in range(3)]
        G = _pd_jacobian(y, c, s, kp, kv)
        for k in range(3):
            G[k] += [ki[k] if j == k else 0.0 for j in range(3)]
        return self.params.mats.R_invT @ np.array(_to_body_jacobian(G, F, c, s))

    def internal_rate(self, state, ref: Ref) -> np.ndarray:
        """d/dt of the internal state: the world-frame pose error ``X_d - X``."""
        return np.array(_errors(_floats(state), ref)[0])


@dataclass(frozen=True)
class ModelBasedController(_Gains):
    """Model-based ("computed torque") controller of slide 21 on the ideal-rolling model.

    ``tau = R^-T (M* a_b + omega Q q_b + D q_b)``, ``a_b`` the body-frame q_b' that gives the
    world acceleration ``tau' = X_d'' + Kv e' + Kp e`` (module docstring).  ``params`` is the
    controller's model of the robot (it may differ from the simulated plant).
    """

    n_internal: int = field(default=0, init=False)
    name: str = field(default="model_based", init=False)

    def body_acceleration(self, state, ref: Ref) -> np.ndarray:
        """Desired q_b' = (Rot(-psi) tau'[:2] + omega (v, -u), tau'[2])."""
        y = _floats(state)
        e, ed, c, s = _errors(y, ref)
        A, kp, kv = _floats(ref[2]), self._Kp, self._Kv
        acc = [A[k] + kv[k] * ed[k] + kp[k] * e[k] for k in range(3)]
        ax, ay = c * acc[0] + s * acc[1], -s * acc[0] + c * acc[1]  # Rot(-psi)
        return np.array([ax + y[5] * y[4], ay - y[5] * y[3], acc[2]])

    def torque(self, state, ref: Ref, internal=None) -> np.ndarray:
        """Wheel torques [N m]: ``[alpha] tau' + beta`` with the body-frame tau'."""
        y = _floats(state)
        R_invT, M_star, d = self._rows
        u, v, om, Mp = y[3], y[4], y[5], self.params.M_p
        beta = (-Mp * om * v + d[0] * u, Mp * om * u + d[1] * v, d[2] * om)
        g = _mat_vec(M_star, self.body_acceleration(state, ref).tolist())
        return np.array(_mat_vec(R_invT, (g[0] + beta[0], g[1] + beta[1], g[2] + beta[2])))

    def torque_jacobian(self, state, ref: Ref, internal=None) -> np.ndarray:
        """d torque / d(x, y, psi, u, v, omega), 3 x 6 (analytic; for the body acceleration
        of :meth:`body_acceleration` as written here)."""
        y = _floats(state)
        e, ed, c, s = _errors(y, ref)
        A, kp, kv = _floats(ref[2]), self._Kp, self._Kv
        acc = [A[k] + kv[k] * ed[k] + kp[k] * e[k] for k in range(3)]
        G = _to_body_jacobian(_pd_jacobian(y, c, s, kp, kv), acc, c, s)
        u, v, om, Mp = y[3], y[4], y[5], self.params.M_p
        d = self._rows[2]
        G[0][4] += om  # omega (v, -u) and beta = (-Mp om v + d u, Mp om u + d v, d om)
        G[0][5] += v
        G[1][3] -= om
        G[1][5] -= u
        m = self.params.mats
        dbeta = np.array(
            [
                [0, 0, 0, d[0], -Mp * om, -Mp * v],
                [0, 0, 0, Mp * om, d[1], Mp * u],
                [0, 0, 0, 0, 0, d[2]],
            ]
        )
        return m.R_invT @ (m.M_star @ np.array(G) + dbeta)

    def internal_rate(self, state, ref: Ref) -> np.ndarray:
        return np.zeros(0)


# ----------------------------------------------------------------------------- analysis


def pid_damping(
    params: PlatformParams | None = None,
    Kp: float = KP_DEFAULT,
    Kv: float = KV_DEFAULT,
    Ki: float = KI_DEFAULT,
) -> dict:
    """Damping of the Cartesian PID on the ideal-rolling plant, per axis (x, y, psi).

    Through ``tau = R^-T F`` each axis is ``m_eff e'' + Kv e' + Kp e + Ki int e = 0``
    with ``m_eff = M*_kk`` (M* is diagonal for equal L_i and I_i).  Returns, per axis,
    m_eff, the PD values ``omega_n = sqrt(Kp/m_eff)``, ``zeta = Kv / (2 sqrt(Kp m_eff))``,
    and the roots of ``m_eff s^3 + Kv s^2 + Kp s + Ki`` with the damping ratio of the
    complex pair.  The model-based controller gives ``zeta = Kv / (2 sqrt(Kp))`` instead.
    """
    p = params or PlatformParams()
    out: dict[str, Any] = {}
    for k, ax in enumerate(("x", "y", "psi")):
        m = float(p.M_star[k, k])
        roots = np.roots([m, Kv, Kp, Ki])
        cplx = roots[np.abs(roots.imag) > 1e-12]
        zeta3 = float(-cplx[0].real / abs(cplx[0])) if cplx.size else float("nan")
        out[ax] = {
            "m_eff": m,
            "omega_n": math.sqrt(Kp / m),
            "zeta": Kv / (2.0 * math.sqrt(Kp * m)),
            "poles": [complex(z) for z in roots],
            "zeta_with_integral": zeta3,
        }
    out["model_based_zeta"] = Kv / (2.0 * math.sqrt(Kp))
    return out


def pid_ramp_error_linear(
    t,
    speed: float,
    m_eff: float,
    Kp: float = KP_DEFAULT,
    Kv: float = KV_DEFAULT,
    Ki: float = KI_DEFAULT,
) -> np.ndarray:
    """Linear-theory PID ramp error e(t) = x_d - x for a robot starting at rest.

    With ``z = int e``: ``m z''' + Kv z'' + Kp z' + Ki z = 0`` (x_d'' = 0
    after the start), ``z(0) = 0, z'(0) = e(0) = 0, z''(0) = e'(0) = speed``.  Solved by the
    eigen-decomposition of the companion matrix (distinct poles); e is linear in ``speed``.
    """
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-Ki / m_eff, -Kp / m_eff, -Kv / m_eff]])
    z0 = np.array([0.0, 0.0, float(speed)])
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    lam, V = np.linalg.eig(A)  # distinct poles for these gains: z(t) = V e^(lam t) V^-1 z0
    c = np.linalg.solve(V, z0)
    return np.real((np.exp(np.outer(tt, lam)) * c) @ V[1])


# ----------------------------------------------------------------------------- simulation


def closed_loop_step(controller, trajectory, params, curve, y, z, t: float, dt: float):
    """One step ``dt`` of the controller closing the loop on the slip plant (slide 20) or,
    with ``curve=None``, on the ideal-rolling plant (slide 21); the controller is evaluated
    continuously (not sampled and held).

    Slip plant (stiff): exponential Rosenbrock-Euler substeps
    (:func:`wmr_lab.physics.integrate.exponential_euler_step`) on the closed loop
    ``w = (y, z, t)``, whose Jacobian is the analytic plant Jacobian plus the controller's
    coupling (analytic, :meth:`torque_jacobian`; a one-sided difference in t).  Exact for the
    linearised loop, so the fast slip modes (eigenvalues to -25000 1/s) are followed without
    the numerical lag of an implicit Euler step; order 2.  Two substeps of dt/2, more where a
    slip ratio changes fast (:func:`substeps_for`).

    Ideal plant (not stiff): one classical RK4 step of the closed loop, order 4 (a ramp's stop
    on the step's end is seen by the last stage only, a local error of a few micrometres).

    ``y``: 12-entry (6 for ideal rolling) plant state, ``z``: the controller's internal state,
    ``t``: time [s].  Returns ``(y, z)`` at ``t + dt``.
    """
    nz, ny = controller.n_internal, len(y)
    w0 = np.concatenate((y, z, [t]))
    if curve is None:

        def f(w: np.ndarray) -> np.ndarray:
            yy, zz = w[:ny], w[ny : ny + nz]
            ref = trajectory(float(w[-1]))
            tau = controller.torque(yy, ref, zz)
            rates = (ideal_rhs(yy, tau, params, check=False), controller.internal_rate(yy, ref))
            return np.concatenate((*rates, [1.0]))

        w = rk4_step(f, w0, dt)
        return w[:ny], w[ny : ny + nz]
    inv_iw = 1.0 / params.mats.I_w

    def fj(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        yy, zz, tt = w[:12], w[12 : 12 + nz], float(w[-1])
        ref = trajectory(tt)
        tau = controller.torque(yy, ref, zz)
        fp, Jp = platform_rhs_jacobian(yy, tau, params, curve, check=False)
        rate = controller.internal_rate(yy, ref)
        n = w.size
        f = np.concatenate((fp, rate, [1.0]))
        J = np.zeros((n, n))
        J[:12, :12] = Jp
        # the controller's coupling: analytic in the pose, velocities and integral; in t a
        # one-sided difference, on the side where the reference's velocity does not jump
        dtau = controller.torque_jacobian(yy, ref, zz)
        J[9:12, :6] += inv_iw[:, None] * dtau[:, :6]
        J[9:12, 12 : 12 + nz] += inv_iw[:, None] * dtau[:, 6:]
        h = 1e-7 * max(1.0, abs(tt))
        sides = [(trajectory(tt + d), d) for d in (h, -h)]
        r_h, d = min(sides, key=lambda rd: float(np.abs(rd[0][1] - ref[1]).sum()))
        J[9:12, -1] = inv_iw * (controller.torque(yy, r_h, zz) - tau) / d
        if nz:  # PID: z' = e = X_d - X
            J[12:15, :3] = -np.eye(3)
            J[12:15, -1] = (r_h[0] - ref[0]) / d
        return f, J

    first = fj(w0)
    n = substeps_for(y, first[0], params, dt)
    w = exponential_euler_step(lambda _: first, w0, dt / n)
    for _ in range(n - 1):
        w = exponential_euler_step(fj, w, dt / n)
    return w[:ny], w[ny : ny + nz]


SUBSTEP_SLIP = 0.02  # largest change of a wheel's slip ratio per substep (predicted)


def substeps_for(y, f, params, dt: float) -> int:
    """Substeps for a step dt of the slip plant: 2, or more where a slip ratio changes fast
    (predicted from the rates ``f`` at the step's start: d lambda/dt = dlambda/dtheta_dot
    theta_dot'' + dlambda/dv v_i'), so that it changes by at most SUBSTEP_SLIP per substep
    (at most 64).  That happens where the slip builds up at once, from rest above all: the
    wheels spin up before the platform moves, and near standstill the slip ratio, a ratio of
    small speeds, jumps; a step of dt/2 there misses the slip's peak."""
    R, r, eps = params.fast[0], params.r, params.eps
    q, qd = y[3:6].tolist(), f[3:6].tolist()
    rate = 0.0
    for i in range(3):
        v_i = r * (R[i][0] * q[0] + R[i][1] * q[1] + R[i][2] * q[2])
        a_i = r * (R[i][0] * qd[0] + R[i][1] * qd[1] + R[i][2] * qd[2])
        _, dl_td, dl_v = slip_ratio_regularised_grad(float(y[9 + i]), v_i, r, eps)
        rate = max(rate, abs(dl_td * float(f[9 + i]) + dl_v * a_i))
    return int(min(64, max(2, math.ceil(rate * dt / SUBSTEP_SLIP))))


@dataclass(frozen=True)
class SimResult:
    """A closed-loop run.  Arrays over the output grid t (n,):

    states (n, 12 or 6), refs (n, 3) X_d, ref_rates (n, 3) X_d', errors (n, 3) = X_d - X
    (world frame, psi wrapped), radial (n,) (signed radial error for a Circle, else the
    distance to the reference point), lambdas (n, 3) (NaN on the ideal plant), taus (n, 3).
    """

    t: np.ndarray
    states: np.ndarray
    refs: np.ndarray
    ref_rates: np.ndarray
    errors: np.ndarray
    radial: np.ndarray
    lambdas: np.ndarray
    taus: np.ndarray
    plant: str
    method: str
    info: dict = field(default_factory=dict)

    @property
    def error_x(self) -> np.ndarray:
        return self.errors[:, 0]

    @property
    def error_y(self) -> np.ndarray:
        return self.errors[:, 1]

    def max_errors(self) -> dict[str, float]:
        """Max |x|, |y|, |psi| and |radial| errors over the run."""
        return {
            "x": float(np.max(np.abs(self.errors[:, 0]))),
            "y": float(np.max(np.abs(self.errors[:, 1]))),
            "psi": float(np.max(np.abs(self.errors[:, 2]))),
            "radial": float(np.max(np.abs(self.radial))),
        }


CONTINUOUS_METHODS = ("LSODA", "Radau", "BDF", "DOP853", "RK45")


def _initial(trajectory, plant: str, params: PlatformParams, start: str) -> np.ndarray:
    X, Xd, _ = trajectory(0.0)
    if start == "consistent":
        u, v = world_to_body(X[2], Xd[0], Xd[1])
        qb = np.array([float(u), float(v), Xd[2]])
    elif start == "rest":
        qb = np.zeros(3)
    else:
        raise ValueError(f"start must be 'consistent' or 'rest', got {start!r}")
    y = rolling_state(X, qb, params)
    return y if plant == "slip" else y[:6]


def simulate(
    controller,
    trajectory: Callable[[float], Ref],
    plant: str = "slip",
    mu_peak: float = 0.8,
    t_end: float = 20.0,
    dt: float = 0.01,
    *,
    params: PlatformParams | None = None,
    curve=None,
    shape: str = "dry_asphalt",
    method: str = "linear_implicit_euler",
    start: str = "consistent",
    initial_state=None,
    substeps: int = 1,
    rtol: float = 1e-8,
    atol: float = 1e-10,
) -> SimResult:
    """Closed-loop simulation of a controller tracking a trajectory.

    plant: "slip" (slide 20, :func:`wmr_lab.physics.platform.platform_rhs`, curve
    ``scalable(mu_peak, shape)`` unless ``curve`` is given) or "ideal" (ideal rolling).
    params: the simulated robot (default: the controller's model).
    start: "consistent" (on the reference with its velocity, wheels rolling) or "rest" (on
    the reference, at rest); ``initial_state`` overrides it.

    method: a fixed-step scheme -- the controller is sampled every ``dt`` and its torque held
    (zero-order hold) over ``substeps`` plant steps of ``dt/substeps``: "linear_implicit_euler"
    (default), "rk4", "euler" (on the ideal plant "linear_implicit_euler" means RK4, the
    model not being stiff); "live": :func:`closed_loop_step` every ``dt`` (the live
    lab's step) -- or a continuous solve of the closed loop (controller evaluated
    continuously, state augmented with the error integral and time) with
    ``integrate_reference``: "LSODA", "Radau", "BDF" (stiff; with the analytic plant
    Jacobian on the slip plant) or "DOP853", "RK45" (explicit; for the ideal plant) at
    (rtol, atol), output every dt.
    """
    if plant not in ("slip", "ideal"):
        raise ValueError(f"plant must be 'slip' or 'ideal', got {plant!r}")
    t_end = _finite("t_end", t_end, positive=True)
    dt = _finite("dt", dt, positive=True)
    if not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    p = params or controller.params
    crv = curve if curve is not None else (scalable(mu_peak, shape) if plant == "slip" else None)
    if initial_state is None:
        y0 = _initial(trajectory, plant, p, start)
    else:
        y0 = np.array(initial_state, dtype=float)
        if y0.shape != ((12,) if plant == "slip" else (6,)):
            raise ValueError(f"initial_state has shape {y0.shape}, wrong for plant {plant!r}")
    ns = y0.size
    nz = controller.n_internal
    n = max(1, math.ceil(t_end / dt * (1.0 - 1e-9)))
    t = np.minimum(np.arange(n + 1) * dt, t_end)

    def plant_rhs(y, tau):
        return platform_rhs(y, tau, p, crv) if plant == "slip" else ideal_rhs(y, tau, p)

    if method in CONTINUOUS_METHODS:

        def f(w):
            y, z, tt = w[:ns], w[ns : ns + nz], w[-1]
            ref = trajectory(tt)
            tau = controller.torque(y, ref, z)
            return np.concatenate((plant_rhs(y, tau), controller.internal_rate(y, ref), [1.0]))

        jac = None
        if plant == "slip":
            inv_iw = 1.0 / p.mats.I_w

            def jac(w):
                # plant part analytic; the controller's coupling d tau/d(pose, q_b, z, t)
                # and d(internal rate) by forward differences (cheap: no stiffness there)
                y, z, tt = w[:ns], w[ns : ns + nz], w[-1]
                ref = trajectory(tt)
                tau0 = controller.torque(y, ref, z)
                r0 = controller.internal_rate(y, ref)
                J = np.zeros((w.size, w.size))
                J[:ns, :ns] = platform_jacobian(y, tau0, p, crv)
                for j in [*range(6), *range(ns, w.size)]:
                    h = 1e-7 * max(1.0, abs(w[j]))
                    wj = w.copy()
                    wj[j] += h
                    yj, zj, tj = wj[:ns], wj[ns : ns + nz], wj[-1]
                    refj = trajectory(tj)
                    J[9:12, j] += inv_iw * (controller.torque(yj, refj, zj) - tau0) / h
                    J[ns : ns + nz, j] += (controller.internal_rate(yj, refj) - r0) / h
                return J

        w0 = np.concatenate((y0, np.zeros(nz), [0.0]))
        tt, W = integrate_reference(
            f, w0, t_end, t_eval=t, rtol=rtol, atol=atol, method=method, jac=jac
        )
        Y = W[:, :ns]
        Z = W[:, ns : ns + nz]
        t = tt
    else:
        if method not in ("linear_implicit_euler", "rk4", "euler", "live"):
            raise ValueError(
                "method must be 'linear_implicit_euler', 'rk4', 'euler', 'live' or one of "
                f"{CONTINUOUS_METHODS}, got {method!r}"
            )
        Y = np.empty((n + 1, ns))
        Z = np.empty((n + 1, nz))
        refs = np.empty((n + 1, 3))
        rates = np.empty((n + 1, 3))
        taus = np.empty((n + 1, 3))
        y = y0.copy()
        z = np.zeros(nz)
        Y[0], Z[0] = y, z
        for k in range(n + 1):
            ref = trajectory(float(t[k]))
            tau = controller.torque(y, ref, z)
            refs[k], rates[k], taus[k] = ref[0], ref[1], tau
            if k == n:
                break
            h = t[k + 1] - t[k]
            if method == "live":
                c = crv if plant == "slip" else None
                y, z = closed_loop_step(controller, trajectory, p, c, y, z, t[k], h)
                Y[k + 1], Z[k + 1] = y, z
                continue
            z = z + h * controller.internal_rate(y, ref)
            hs = h / substeps
            for _ in range(substeps):
                if plant == "slip":
                    y = platform_step(y, tau, p, crv, hs, method)
                else:
                    y = ideal_step(y, tau, p, hs, "euler" if method == "euler" else "rk4")
            Y[k + 1], Z[k + 1] = y, z
    if method in CONTINUOUS_METHODS:
        refs = np.empty((t.size, 3))
        rates = np.empty((t.size, 3))
        taus = np.empty((t.size, 3))
        for k, tk in enumerate(t):
            ref = trajectory(float(tk))
            refs[k], rates[k] = ref[0], ref[1]
            taus[k] = controller.torque(Y[k], ref, Z[k])
    if plant == "slip":
        vc = p.r * (Y[:, 3:6] @ p.R.T)
        lams = slip_ratio_regularised(Y[:, 9:12], vc, p.r, p.eps)
    else:
        lams = np.full((t.size, 3), np.nan)
    err = refs - Y[:, :3]
    err[:, 2] = (err[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    radial_fn = getattr(trajectory, "radial_error", None)
    radial = radial_fn(Y[:, :3], refs) if radial_fn is not None else np.hypot(err[:, 0], err[:, 1])
    return SimResult(
        t=t,
        states=Y,
        refs=refs,
        ref_rates=rates,
        errors=err,
        radial=np.asarray(radial, dtype=float),
        lambdas=lams,
        taus=taus,
        plant=plant,
        method=method,
        info={
            "mu_peak": mu_peak if plant == "slip" else None,
            "dt": dt,
            "start": start,
            "substeps": substeps,
            "internal": Z,
        },
    )
