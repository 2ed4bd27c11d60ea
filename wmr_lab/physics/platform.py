"""Three-omni-wheel platform with wheel slip (lecture slides 20 and 22).

Model (slide 20, written for BODY-frame velocities)
---------------------------------------------------
Body-frame platform velocities ``q_b = (u, v, omega)`` (u forward, v left, omega = psi_dot),
wheel rates ``theta_dot_i`` and the constant slide matrix ``[R]`` (``omni_matrix(L, r)`` at
psi = 0)::

    M q_b' + omega Q q_b = r R^T F - D q_b           M = diag(M_p, M_p, I_p)
    I theta''           = tau - r F                  I = diag(I_1, I_2, I_3)
    Q = [[0, -M_p, 0], [M_p, 0, 0], [0, 0, 0]]       (so omega Q q_b = (-M_p omega v, M_p omega u, 0))
    F_i = mu(lambda_i) N_i,   lambda_i = slip ratio of (theta_dot_i, v_i),   v_i = r (R q_b)_i

``v_i`` is the speed of wheel i's contact point along its drive direction (the speed the
wheel would roll at), so ``r theta_dot_i - v_i`` is the slip velocity.  ``omega Q q_b`` is the
``omega x v`` term of Newton's law in a rotating frame: ``M_p (u' - omega v) = F_x``,
``M_p (v' + omega u) = F_y``.  It holds only for body-frame velocities; the pose is
integrated in the world frame::

    x' = u cos psi - v sin psi,   y' = u sin psi + v cos psi,   psi' = omega.

``D = diag(drag, drag, drag_rot)`` is an optional linear viscous drag (default 0; the
lecture has none).  Normal load per wheel: ``N_i = M_p g / 3`` (the platform's weight shared
equally by the three wheels, centre of mass at the centre; the wheels' own weight is not
counted) unless ``PlatformParams.normal_loads`` sets it.  The slip ratio is
:func:`wmr_lab.physics.slip.slip_ratio_regularised` with ``eps`` (rad/s): it only matters when both
``|theta_dot|`` and ``|v/r|`` are below eps, i.e. near standstill.

Ideal rolling (the model-based controller's model, slide 21): with ``theta_dot = R q_b``,
eliminating ``r F = tau - I R q_b'`` gives::

    M* q_b' + omega Q q_b = R^T tau - D q_b,          M* = M + R^T I R.

For the slide-22 robot ``R^T I R = I_w diag(1.5, 1.5, 3 L^2) / r^2``, so
``M* = diag(350, 350, 155)``: the wheels (I_w / r^2 = 200 kg each) dominate the 50 kg platform.

Energy: ``d/dt KE = tau . theta_dot - sum_i F_i (r theta_dot_i - v_i) - q_b . D q_b`` with
``KE = 1/2 q_b^T M q_b + 1/2 theta_dot^T I theta_dot``; the slip power is >= 0 because
``sign F_i = sign lambda_i = sign(r theta_dot_i - v_i)`` (odd mu, positive on lambda > 0).
Momentum: ``p = M q_b + R^T I theta_dot`` obeys ``p' = R^T tau - omega Q q_b - D q_b``, so with
zero torques and no drag its yaw component is always conserved and, on a straight coast
(omega = 0), all of it.

State layout (12 floats, world pose first)::

    0 x, 1 y, 2 psi        world-frame position [m] and heading [rad]
    3 u, 4 v, 5 omega      body-frame velocities [m/s, m/s, rad/s]
    6..8  theta_1..3       wheel angles [rad]
    9..11 theta_dot_1..3   wheel rates [rad/s]

The ideal-rolling state is the first six entries.  Index names: :data:`STATE_NAMES`,
:data:`IX`, ..., :data:`ITHETA_DOT`.

Integrators: :func:`platform_step` defaults to the linearly implicit (Rosenbrock) Euler step
with the analytic Jacobian, solved as a 6 x 6 system (the pose and wheel-angle rows are
eliminated exactly); it is stable at dt = 1/60 s on the stiff slip modes.  Explicit RK4 needs
dt below ~2.8/|lambda_max| (lambda_max ~ -5000/max(|theta_dot|, |v/r|, eps) 1/s here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from wmr_lab.physics._scipy import ConvexHull
from wmr_lab.physics._validate import state_vector
from wmr_lab.physics.errors import SingularConfigurationError
from wmr_lab.physics.integrate import (
    euler_step,
    integrate_reference,
    linear_implicit_euler_step,
    rk4_step,
)
from wmr_lab.physics.omni import omni_matrix, singular_geometry, three_wheel_geometry
from wmr_lab.physics.slip import slip_ratio_regularised_grad, slip_ratio_regularised_grad_array
from wmr_lab.physics.wheel import G

__all__ = [
    "IX",
    "IY",
    "IPSI",
    "IU",
    "IV",
    "IOMEGA",
    "ITHETA",
    "ITHETA_DOT",
    "STATE_NAMES",
    "IDEAL_STATE_NAMES",
    "STEP_METHODS",
    "PlatformParams",
    "platform_rhs",
    "platform_jacobian",
    "platform_rhs_jacobian",
    "platform_step",
    "platform_step_batch",
    "ideal_rhs",
    "ideal_step",
    "rolling_state",
    "slip_ratios",
    "wheel_forces",
    "kinetic_energy",
    "slip_power",
    "drag_power",
    "momentum",
    "traction_limit",
]

IX, IY, IPSI, IU, IV, IOMEGA = 0, 1, 2, 3, 4, 5
ITHETA = slice(6, 9)
ITHETA_DOT = slice(9, 12)
STATE_NAMES: tuple[str, ...] = (
    "x",
    "y",
    "psi",
    "u",
    "v",
    "omega",
    "theta_1",
    "theta_2",
    "theta_3",
    "theta_dot_1",
    "theta_dot_2",
    "theta_dot_3",
)
IDEAL_STATE_NAMES: tuple[str, ...] = STATE_NAMES[:6]
STEP_METHODS: tuple[str, ...] = (
    "linear_implicit_euler",
    "linear_implicit_euler_full",
    "rk4",
    "euler",
    "Radau",
    "LSODA",
)


def _triple(value, name: str, positive: bool) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(3, float(a))
    if a.shape != (3,):
        raise ValueError(f"{name} must be a number or 3 numbers (one per wheel), got {value!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and np.any(a <= 0.0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if not positive and np.any(a < 0.0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    x0, x1, x2 = (float(x) for x in a)
    return (x0, x1, x2)


@dataclass(frozen=True)
class _Mats:
    """Matrices derived from PlatformParams once (numpy arrays and float copies)."""

    R: np.ndarray
    RT: np.ndarray
    R_inv: np.ndarray
    R_invT: np.ndarray
    M_diag: np.ndarray
    M_star: np.ndarray
    M_star_inv: np.ndarray
    I_w: np.ndarray
    N: np.ndarray
    drag: np.ndarray
    rRT: np.ndarray


@dataclass(frozen=True)
class PlatformParams:
    """Parameters of the three-omni-wheel platform (defaults: slide 22, Balakrishna & Ghosal 1995).

    L [m]: contact-point distances L_1..3 from the platform centre (default 0.5 each);
    r [m]: wheel radius (0.1); M_p [kg]: platform mass (50); I_p [kg m^2]: platform yaw
    inertia (5); I_w [kg m^2]: each wheel's inertia about its axle (2, or 3 values);
    normal_loads [N]: per-wheel normal load, None -> M_p g / 3 on each wheel (assumption:
    centre of mass at the centre, wheel weight not counted); eps [rad/s]: slip-ratio
    regularisation (0.1); drag [N s/m], drag_rot [N m s]: optional linear viscous drag on
    (u, v) and omega (0); g [m/s^2] (9.81).

    Raises ValueError for non-positive r, masses, inertias, eps; negative loads or drag;
    SingularConfigurationError when [R] is singular (L_1 + L_2 + L_3 = 0).
    """

    L: tuple[float, float, float] = (0.5, 0.5, 0.5)
    r: float = 0.1
    M_p: float = 50.0
    I_p: float = 5.0
    I_w: float | tuple[float, float, float] = 2.0
    normal_loads: tuple[float, float, float] | None = None
    eps: float = 0.1
    drag: float = 0.0
    drag_rot: float = 0.0
    g: float = G

    def __post_init__(self) -> None:
        for nm, strict in (
            ("r", True),
            ("M_p", True),
            ("I_p", True),
            ("eps", True),
            ("drag", False),
            ("drag_rot", False),
            ("g", False),
        ):
            val = getattr(self, nm)
            try:
                val = float(val)
            except (TypeError, ValueError):
                raise ValueError(f"{nm} must be a number, got {val!r}") from None
            if not math.isfinite(val) or (val <= 0.0 if strict else val < 0.0):
                raise ValueError(
                    f"{nm} must be finite and {'>' if strict else '>='} 0, got {val!r}"
                )
            object.__setattr__(self, nm, val)
        L = np.asarray(self.L, dtype=float)
        if L.shape != (3,) or not np.all(np.isfinite(L)):
            raise ValueError(f"L must be 3 finite distances (m), got {self.L!r}")
        object.__setattr__(self, "L", tuple(float(x) for x in L))
        reason = singular_geometry(L)
        if reason is not None:
            raise SingularConfigurationError(f"L={self.L!r}: [R] is singular: {reason}")
        iw = _triple(self.I_w, "I_w (wheel inertia, kg m^2)", positive=True)
        object.__setattr__(self, "I_w", iw if len(set(iw)) > 1 else iw[0])
        if self.normal_loads is not None:
            object.__setattr__(
                self,
                "normal_loads",
                _triple(self.normal_loads, "normal_loads (N per wheel)", positive=False),
            )

    @property
    def wheel_inertias(self) -> tuple[float, float, float]:
        """I_1, I_2, I_3 [kg m^2]."""
        return _triple(self.I_w, "I_w", positive=True)

    @property
    def loads(self) -> tuple[float, float, float]:
        """Normal loads N_1..3 [N] (M_p g / 3 each unless normal_loads is set)."""
        if self.normal_loads is not None:
            return self.normal_loads
        n = self.M_p * self.g / 3.0
        return (n, n, n)

    @cached_property
    def mats(self) -> _Mats:
        """Derived matrices: R (slide 16 at psi = 0; round-off entries below 1e-12 of the
        largest are set to exactly 0 so that the layout's mirror symmetry about x is exact),
        R^T, R^-1, R^-T, diag of M, M* = M + R^T I R and its inverse, I, N, drag, r R^T."""
        R = omni_matrix(self.L, self.r)
        R = np.where(np.abs(R) < 1e-12 * np.abs(R).max(), 0.0, R)
        Iw = np.array(self.wheel_inertias)
        Md = np.array([self.M_p, self.M_p, self.I_p])
        Ms = np.diag(Md) + R.T @ np.diag(Iw) @ R
        Ms = np.where(np.abs(Ms) < 1e-12 * np.abs(Ms).max(), 0.0, Ms)
        Rinv = np.linalg.inv(R)
        return _Mats(
            R=R,
            RT=R.T.copy(),
            R_inv=Rinv,
            R_invT=Rinv.T.copy(),
            M_diag=Md,
            M_star=Ms,
            M_star_inv=np.linalg.inv(Ms),
            I_w=Iw,
            N=np.array(self.loads),
            drag=np.array([self.drag, self.drag, self.drag_rot]),
            rRT=self.r * R.T,
        )

    @cached_property
    def fast(self) -> tuple:
        """Float copies for the hot path: (R rows, N, I_w, diag M, drag)."""
        m = self.mats
        return (
            tuple(tuple(float(x) for x in row) for row in m.R),
            tuple(float(x) for x in m.N),
            tuple(float(x) for x in m.I_w),
            tuple(float(x) for x in m.M_diag),
            tuple(float(x) for x in m.drag),
        )

    @cached_property
    def _schur_basis(self) -> np.ndarray:
        """(9, 3) matrix K, ``K[3 a + j, i] = R_ia R_ij / M_a`` (batched step's Schur complement)."""
        m = self.mats
        return np.einsum("ia,ij->aji", m.R, m.R).reshape(9, 3) / np.repeat(m.M_diag, 3)[:, None]

    @property
    def R(self) -> np.ndarray:
        """The slide's constant [R] (body frame): theta_dot = R q_b under pure rolling."""
        return self.mats.R

    @property
    def M_star(self) -> np.ndarray:
        """Ideal-rolling mass matrix M* = M + R^T I R (slide 21)."""
        return self.mats.M_star

    @property
    def Q(self) -> np.ndarray:
        """Q = [[0, -M_p, 0], [M_p, 0, 0], [0, 0, 0]] (slide 20)."""
        return np.array([[0.0, -self.M_p, 0.0], [self.M_p, 0.0, 0.0], [0.0, 0.0, 0.0]])


# ----------------------------------------------------------------------------- checks


def _state12(state) -> np.ndarray:
    return state_vector(state, 12, f"state must have 12 entries {STATE_NAMES}")


def _state6(state) -> np.ndarray:
    return state_vector(state, 6, f"ideal-rolling state must have 6 entries {IDEAL_STATE_NAMES}")


def _torque(tau) -> np.ndarray:
    t = np.asarray(tau, dtype=float)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"tau must be 3 finite wheel torques (N m), got {tau!r}")
    return t


def _mu_fns(curve):
    mu = getattr(curve, "mu_scalar", None)
    dmu = getattr(curve, "dmu_scalar", None)
    if mu is None:

        def mu(lam: float) -> float:
            return float(curve.mu(lam))

    if dmu is None:

        def dmu(lam: float) -> float:
            return float(curve.dmu(lam))

    return mu, dmu


# ----------------------------------------------------------------------------- core


def _contact(yl, p: PlatformParams, curve, want_grad: bool):
    """Per wheel: slip ratio, force F_i = mu(lambda_i) N_i, contact speed v_i = r (R q_b)_i and,
    if asked, dF_i/dq_b (3 per wheel) and dF_i/dtheta_dot_i.  Plain floats (hot path)."""
    R, r, eps, N = p.fast[0], p.r, p.eps, p.fast[1]
    mu, dmu = _mu_fns(curve)
    u, v, om = yl[3], yl[4], yl[5]
    lam, F, vcs, g_q, g_td = [], [], [], [], []
    for i in range(3):
        Ri = R[i]
        vc = r * (Ri[0] * u + Ri[1] * v + Ri[2] * om)
        li, dl_td, dl_v = slip_ratio_regularised_grad(yl[9 + i], vc, r, eps)
        lam.append(li)
        F.append(N[i] * mu(li))
        vcs.append(vc)
        if want_grad:
            k = N[i] * dmu(li)
            a = k * dl_v * r  # dF_i/dq_j = dF_i/dv_i * r R_ij
            g_q.append((a * Ri[0], a * Ri[1], a * Ri[2]))
            g_td.append(k * dl_td)
    return lam, F, vcs, g_q, g_td


def _dyn6(yl, tau, p: PlatformParams, curve, want_jac: bool):
    """q_b' and theta_dot'' (slide 20) and, if asked, the Jacobian blocks w.r.t.
    (q_b, theta_dot): Jqq (3x3), Jqt (3x3), Jtq (3x3) and the diagonal Jtt (3)."""
    R, _, Iw, Md, drag = p.fast
    r, Mp = p.r, p.M_p
    u, v, om = yl[3], yl[4], yl[5]
    _, F, _, g_q, g_td = _contact(yl, p, curve, want_jac)
    gen = [r * (R[0][j] * F[0] + R[1][j] * F[1] + R[2][j] * F[2]) for j in range(3)]
    # omega Q q_b = (-M_p omega v, M_p omega u, 0)
    qd = [
        (gen[0] + Mp * om * v - drag[0] * u) / Md[0],
        (gen[1] - Mp * om * u - drag[1] * v) / Md[1],
        (gen[2] - drag[2] * om) / Md[2],
    ]
    td = [(tau[i] - r * F[i]) / Iw[i] for i in range(3)]
    if not want_jac:
        return qd, td, None
    dcor = ((0.0, -Mp * om, -Mp * v), (Mp * om, 0.0, Mp * u), (0.0, 0.0, 0.0))
    Jqq = [
        [
            (
                r * (R[0][a] * g_q[0][j] + R[1][a] * g_q[1][j] + R[2][a] * g_q[2][j])
                - dcor[a][j]
                - (drag[a] if a == j else 0.0)
            )
            / Md[a]
            for j in range(3)
        ]
        for a in range(3)
    ]
    Jqt = [[r * R[i][a] * g_td[i] / Md[a] for i in range(3)] for a in range(3)]
    Jtq = [[-r * g_q[i][j] / Iw[i] for j in range(3)] for i in range(3)]
    Jtt = [-r * g_td[i] / Iw[i] for i in range(3)]
    return qd, td, (Jqq, Jqt, Jtq, Jtt)


def _pose_rate(yl) -> tuple[float, float, float, float, float]:
    c, s = math.cos(yl[2]), math.sin(yl[2])
    u, v = yl[3], yl[4]
    return c * u - s * v, s * u + c * v, c, s, -s * u - c * v


def platform_rhs(state, tau, params: PlatformParams, curve) -> np.ndarray:
    """Right-hand side of the slip model (slide 20), 12 entries in :data:`STATE_NAMES` order.

    ``q_b' = M^-1 (r R^T F - omega Q q_b - D q_b)``, ``theta'' = I^-1 (tau - r F)``,
    ``F_i = mu(lambda_i) N_i``, pose' = (Rot(psi) (u, v), omega), theta' = theta_dot.
    ``tau``: wheel torques [N m]; ``curve``: an adhesion curve (``wmr_lab.physics.slip``).
    """
    yl = _state12(state).tolist()
    qd, td, _ = _dyn6(yl, _torque(tau).tolist(), params, curve, False)
    xd, yd, *_ = _pose_rate(yl)
    return np.array([xd, yd, yl[5], *qd, *yl[9:12], *td])


def platform_jacobian(state, tau, params: PlatformParams, curve) -> np.ndarray:
    """Analytic 12 x 12 Jacobian d(platform_rhs)/d(state).

    Uses ``dF_i = N_i mu'(lambda_i) (dlambda/dtheta_dot dtheta_dot_i + dlambda/dv dv_i)``
    (slip-ratio partials from :func:`wmr_lab.physics.slip.slip_ratio_regularised_grad`, zero where
    lambda is clipped), ``dv_i = r R_i . dq_b``, the derivative of ``omega Q q_b`` and of the
    world-frame pose rates w.r.t. psi and q_b.  The Jacobian does not depend on tau.
    """
    return platform_rhs_jacobian(state, tau, params, curve)[1]


def platform_rhs_jacobian(
    state, tau, params: PlatformParams, curve, *, check: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`platform_rhs` and :func:`platform_jacobian` together, from one evaluation of
    the contact forces (``check=False`` skips the argument checks, for a hot loop)."""
    yl = (_state12(state) if check else state).tolist()
    qd, td, (Jqq, Jqt, Jtq, Jtt) = _dyn6(
        yl, (_torque(tau) if check else tau).tolist(), params, curve, True
    )
    xd, yd, c, s, dx_dpsi = _pose_rate(yl)
    J = np.zeros((12, 12))
    J[0, 2] = dx_dpsi
    J[1, 2] = xd
    J[0, 3], J[0, 4] = c, -s
    J[1, 3], J[1, 4] = s, c
    J[2, 5] = 1.0
    J[3:6, 3:6] = Jqq
    J[3:6, 9:12] = Jqt
    J[9:12, 3:6] = Jtq
    J[9:12, 9:12] = np.diag(Jtt)
    J[6, 9] = J[7, 10] = J[8, 11] = 1.0
    return np.array([xd, yd, yl[5], *qd, *yl[9:12], *td]), J


def _solve3(A, b):
    """3x3 linear solve by Cramer's rule (floats); None if (near-)singular."""
    (a, b_, c), (d, e, f), (g, h, i) = A
    c0, c1, c2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * c0 + b_ * c1 + c * c2
    scale = max(abs(a), abs(b_), abs(c), abs(d), abs(e), abs(f), abs(g), abs(h), abs(i))
    if abs(det) <= 1e-12 * scale**3:
        return None
    x0, x1, x2 = b
    return [
        (x0 * c0 + x1 * (c * h - b_ * i) + x2 * (b_ * f - c * e)) / det,
        (x0 * c1 + x1 * (a * i - c * g) + x2 * (c * d - a * f)) / det,
        (x0 * c2 + x1 * (b_ * g - a * h) + x2 * (a * e - b_ * d)) / det,
    ]


def _lie_step(y: np.ndarray, tau: np.ndarray, p: PlatformParams, curve, dt: float) -> np.ndarray:
    """Linearly implicit Euler ``y+ = y + (I - dt J)^-1 dt f``, solved by block elimination.

    The rows of x, y, psi and theta only involve (q_b, theta_dot) and psi, so the 12x12
    solve reduces exactly to the 6x6 (q_b, theta_dot) block followed by back-substitution:
    dpsi = dt (omega + d_omega); dtheta = dt (theta_dot + d_theta_dot);
    dx = dt (x' + dx'/dpsi dpsi + dx'/dq_b dq_b), same for y.  In the 6x6 block the
    theta_dot-theta_dot part is diagonal (D), so d_q_b solves the 3x3 Schur complement
    ``(A11 - A12 D^-1 A21) d_q = b1 - A12 D^-1 b2`` and ``d_theta_dot = D^-1 (b2 - A21 d_q)``
    (falls back to a dense 6x6 solve if D or the complement is near-singular).
    """
    yl = y.tolist()
    qd, td, (Jqq, Jqt, Jtq, Jtt) = _dyn6(yl, tau.tolist(), p, curve, True)
    b1 = [dt * q for q in qd]
    b2 = [dt * t for t in td]
    D = [1.0 - dt * j for j in Jtt]
    dq = None
    if min(abs(x) for x in D) > 1e-9:
        # A12 D^-1 = -dt Jqt / D ; A21 = -dt Jtq
        w = [[-dt * Jqt[a][i] / D[i] for i in range(3)] for a in range(3)]
        S = [
            [
                (1.0 if a == j else 0.0)
                - dt * Jqq[a][j]
                + dt * (w[a][0] * Jtq[0][j] + w[a][1] * Jtq[1][j] + w[a][2] * Jtq[2][j])
                for j in range(3)
            ]
            for a in range(3)
        ]
        cvec = [b1[a] - (w[a][0] * b2[0] + w[a][1] * b2[1] + w[a][2] * b2[2]) for a in range(3)]
        dq = _solve3(S, cvec)
    if dq is not None:
        dtd = [
            (b2[i] + dt * (Jtq[i][0] * dq[0] + Jtq[i][1] * dq[1] + Jtq[i][2] * dq[2])) / D[i]
            for i in range(3)
        ]
    else:
        A = np.eye(6)
        A[:3, :3] -= dt * np.array(Jqq)
        A[:3, 3:] -= dt * np.array(Jqt)
        A[3:, :3] -= dt * np.array(Jtq)
        A[3:, 3:] -= dt * np.diag(Jtt)
        d6 = np.linalg.solve(A, np.array(b1 + b2)).tolist()
        dq, dtd = d6[:3], d6[3:]
    xd, yd, c, s, dx_dpsi = _pose_rate(yl)
    dpsi = dt * (yl[5] + dq[2])
    du, dv = dq[0], dq[1]
    return np.array(
        [
            yl[0] + dt * (xd + dx_dpsi * dpsi + c * du - s * dv),
            yl[1] + dt * (yd + (c * yl[3] - s * yl[4]) * dpsi + s * du + c * dv),
            yl[2] + dpsi,
            yl[3] + dq[0],
            yl[4] + dq[1],
            yl[5] + dq[2],
            yl[6] + dt * (yl[9] + dtd[0]),
            yl[7] + dt * (yl[10] + dtd[1]),
            yl[8] + dt * (yl[11] + dtd[2]),
            yl[9] + dtd[0],
            yl[10] + dtd[1],
            yl[11] + dtd[2],
        ]
    )


def platform_step(
    state,
    tau,
    params: PlatformParams,
    curve,
    dt: float,
    method: str = "linear_implicit_euler",
) -> np.ndarray:
    """One step of the slip model with the wheel torques held over the step.

    method: "linear_implicit_euler" (default; Rosenbrock-Euler with the analytic Jacobian,
    reduced to a 6x6 solve: the live-stepping choice), "linear_implicit_euler_full" (the
    same step through :func:`wmr_lab.physics.integrate.linear_implicit_euler_step` with the 12x12
    Jacobian; identical up to round-off, for checking), "rk4", "euler" (explicit: need
    dt << 1/|stiff eigenvalue|), "Radau"/"LSODA" (``integrate_reference`` over [0, dt] at
    rtol 1e-10; slow, for references).  Returns a new state; the input is not modified.
    """
    y = _state12(state)
    t = _torque(tau)
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
    if method == "linear_implicit_euler":
        return _lie_step(y, t, params, curve, dt)

    def f(s):
        return platform_rhs(s, t, params, curve)

    if method == "linear_implicit_euler_full":
        return linear_implicit_euler_step(
            f, lambda s: platform_jacobian(s, t, params, curve), y, dt
        )
    if method == "rk4":
        return rk4_step(f, y, dt)
    if method == "euler":
        return euler_step(f, y, dt)
    if method in ("Radau", "LSODA"):
        _, Y = integrate_reference(
            f,
            y,
            dt,
            t_eval=[dt],
            method=method,
            jac=lambda s: platform_jacobian(s, t, params, curve),
        )
        return Y[-1]
    raise ValueError(f"method must be one of {STEP_METHODS}, got {method!r}")


def platform_step_batch(states, taus, params: PlatformParams, curve, dt: float) -> np.ndarray:
    """Linearly implicit Euler step of N robots at once (the same step as :func:`platform_step`).

    ``states``: (N, 12) in :data:`STATE_NAMES` order; ``taus``: (N, 3) wheel torques [N m]
    (or 3 torques shared by all robots); one PlatformParams and one adhesion curve for all;
    dt [s] > 0.  Slide-20 model, ``y+ = y + (I - dt J)^-1 dt f`` reduced as in the scalar step:
    ``d_q = S^-1 (b1 - A12 D^-1 b2)`` with the 3x3 Schur complement
    ``S = A11 - A12 D^-1 A21`` solved by Cramer's rule per robot, ``d_theta_dot =
    D^-1 (b2 - A21 d_q)``, then the pose and wheel-angle rows by back-substitution.  Since
    ``D_i = 1 + dt r g_i / I_i`` (``g_i = dF_i/dtheta_dot_i``), the complement simplifies to
    ``S_aj = delta_aj + dt (dcor_aj + drag_a delta_aj) / M_a - sum_i R_ia R_ij dt r a_i /
    (M_a D_i)`` (``a_i R_ij = dF_i/dq_j``): one (9 x 3) @ (3 x N) product.  numpy arrays over
    robots, no loop; rows equal :func:`platform_step` up to round-off (the algebra is
    rearranged, so not bit for bit).  Rows whose diagonal block D or Schur determinant is
    near-singular (the scalar step's test) are recomputed with the scalar step, which falls
    back to a dense 6x6 solve.  Returns a new (N, 12) array; the inputs are not modified.
    Raises ValueError for wrong shapes, non-finite values or dt <= 0.
    """
    Y = np.asarray(states, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != 12:
        raise ValueError(f"states must have shape (N, 12) {STATE_NAMES}, got shape {Y.shape}")
    n = Y.shape[0]
    T = np.asarray(taus, dtype=float)
    if T.shape == (3,):
        T = np.broadcast_to(T, (n, 3))
    if T.shape != (n, 3):
        raise ValueError(f"taus must have shape (N, 3) = ({n}, 3) or (3,), got shape {T.shape}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("states must be finite (no NaN or inf)")
    if not np.all(np.isfinite(T)):
        raise ValueError("taus must be finite wheel torques (N m) (no NaN or inf)")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
    if n == 0:
        return np.empty((0, 12))
    p = params
    m = p.mats
    R, r, Mp = m.R, p.r, p.M_p
    Md, drag = m.M_diag, m.drag
    Iw = m.I_w[:, None]
    Nl = m.N[:, None]
    yT = np.ascontiguousarray(Y.T)  # (12, N): one contiguous row per state entry
    u, v, om = yT[3], yT[4], yT[5]
    # contact, wheel index first (3, N): v_i = r (R q_b)_i, F_i = mu(lambda_i) N_i
    vc = (r * R) @ yT[3:6]
    lam, dl_td, dl_v = slip_ratio_regularised_grad_array(yT[9:12], vc, r, p.eps)
    F = Nl * np.asarray(curve.mu(lam), dtype=float)
    k = Nl * np.asarray(curve.dmu(lam), dtype=float)
    a = k * dl_v * r  # dF_i/dq_j = a_i R_ij
    g_td = k * dl_td  # dF_i/dtheta_dot_i
    # b = dt f of the (q_b, theta_dot) rows
    gen = m.rRT @ F
    mom = Mp * om
    b1 = np.empty((3, n))
    b1[0] = gen[0] + mom * v - drag[0] * u
    b1[1] = gen[1] - mom * u - drag[1] * v
    b1[2] = gen[2] - drag[2] * om
    b1 *= dt / Md[:, None]
    b2 = (dt / Iw) * (T.T - r * F)
    # theta_dot block: D_i = 1 - dt dtheta_dot_i''/dtheta_dot_i = 1 + dt r g_td_i / I_i.
    # Schur complement S = A11 - A12 D^-1 A21 = I - dt Jqq - dt^2 Jqt D^-1 Jtq; because
    # 1 - dt r g_td_i / (I_i D_i) = 1 / D_i it is
    # S_aj = delta_aj + dt (dcor_aj + drag_a delta_aj) / M_a - sum_i R_ia R_ij / M_a * dt r a_i / D_i
    D = 1.0 + (dt * r / Iw) * g_td
    ok = np.min(np.abs(D), axis=0) > 1e-9
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        Dinv = 1.0 / D
        S = p._schur_basis @ ((-dt * r) * a * Dinv)  # (9, N), row 3 a + j
        ddt = dt / Md
        S[0] += 1.0 + ddt[0] * drag[0]
        S[1] -= ddt[0] * mom
        S[2] -= ddt[0] * Mp * v
        S[3] += ddt[1] * mom
        S[4] += 1.0 + ddt[1] * drag[1]
        S[5] += ddt[1] * Mp * u
        S[8] += 1.0 + ddt[2] * drag[2]
        # right-hand side b1 - A12 D^-1 b2 = b1 + dt (r R^T / M) D^-1 g_td b2
        cv = b1 + (m.rRT / Md[:, None]) @ ((dt * g_td) * Dinv * b2)
        sa, sb, sc, sd, se, sf, sg, sh, si = S
        c0 = se * si - sf * sh
        c1 = sf * sg - sd * si
        c2 = sd * sh - se * sg
        det = sa * c0 + sb * c1 + sc * c2
        scale = np.abs(S).max(axis=0)
        ok &= np.abs(det) > 1e-12 * (scale * scale * scale)
        x0, x1, x2 = cv
        idet = 1.0 / det
        dq = np.empty((3, n))
        dq[0] = (x0 * c0 + x1 * (sc * sh - sb * si) + x2 * (sb * sf - sc * se)) * idet
        dq[1] = (x0 * c1 + x1 * (sa * si - sc * sg) + x2 * (sc * sd - sa * sf)) * idet
        dq[2] = (x0 * c2 + x1 * (sb * sg - sa * sh) + x2 * (sa * se - sb * sd)) * idet
        # d_theta_dot = D^-1 (b2 - A21 d_q),  A21 = -dt Jtq = dt r a_i R_ij / I_i
        dtd = (b2 - ((dt * r / Iw) * a) * (R @ dq)) * Dinv
    # back-substitution of the pose and wheel-angle rows
    du, dv = dq[0], dq[1]
    c, s = np.cos(yT[2]), np.sin(yT[2])
    dpsi = dt * (om + dq[2])
    xd = c * u - s * v
    yd = s * u + c * v
    out = np.empty((12, n))
    out[0] = yT[0] + dt * (xd - yd * dpsi + c * du - s * dv)
    out[1] = yT[1] + dt * (yd + xd * dpsi + s * du + c * dv)
    out[2] = yT[2] + dpsi
    out[3:6] = yT[3:6] + dq
    out[6:9] = yT[6:9] + dt * (yT[9:12] + dtd)
    out[9:12] = yT[9:12] + dtd
    res = np.ascontiguousarray(out.T)
    bad = np.flatnonzero(~ok)
    for i in bad:  # near-singular rows only: the scalar step with its dense fallback
        res[i] = _lie_step(Y[i].copy(), np.array(T[i]), p, curve, dt)
    return res


# ----------------------------------------------------------------------------- ideal rolling


def ideal_rhs(state, tau, params: PlatformParams, *, check: bool = True) -> np.ndarray:
    """Ideal-rolling model (slide 21): ``M* q_b' + omega Q q_b = R^T tau - D q_b``.

    State (x, y, psi, u, v, omega); M* = M + R^T I R; wheel rates follow as R q_b.
    ``check=False`` skips the argument checks (a hot loop that passes checked float arrays).
    """
    y = _state6(state) if check else state
    t = _torque(tau) if check else tau
    m = params.mats
    u, v, om = y[3], y[4], y[5]
    cor = np.array([-params.M_p * om * v, params.M_p * om * u, 0.0])
    qdot = m.M_star_inv @ (m.RT @ t - cor - m.drag * y[3:6])
    c, s = math.cos(y[2]), math.sin(y[2])
    return np.array([c * u - s * v, s * u + c * v, om, qdot[0], qdot[1], qdot[2]])


def ideal_step(state, tau, params: PlatformParams, dt: float, method: str = "rk4") -> np.ndarray:
    """One step of the ideal-rolling model (not stiff): method "rk4" (default) or "euler"."""
    y = _state6(state)
    t = _torque(tau)
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")

    def f(s):
        return ideal_rhs(s, t, params)

    if method == "rk4":
        return rk4_step(f, y, dt)
    if method == "euler":
        return euler_step(f, y, dt)
    raise ValueError(f"method must be 'rk4' or 'euler', got {method!r}")


def rolling_state(pose, q_b, params: PlatformParams, theta=(0.0, 0.0, 0.0)) -> np.ndarray:
    """12-entry slip-model state that rolls without slip: theta_dot = R q_b (slide 16)."""
    pose = np.asarray(pose, dtype=float).reshape(3)
    q = np.asarray(q_b, dtype=float).reshape(3)
    th = np.asarray(theta, dtype=float).reshape(3)
    return _state12(np.concatenate((pose, q, th, params.mats.R @ q)))


# ----------------------------------------------------------------------------- readouts


def slip_ratios(state, params: PlatformParams, *, check: bool = True) -> np.ndarray:
    """lambda_1..3 (regularised slip ratio of each wheel; slide 17); ``check=False`` skips the
    argument check (a hot loop)."""
    y = _state12(state) if check else state
    vc = params.r * (params.mats.R @ y[3:6])
    return np.array(
        [
            slip_ratio_regularised_grad(float(y[9 + i]), float(vc[i]), params.r, params.eps)[0]
            for i in range(3)
        ]
    )


def wheel_forces(state, params: PlatformParams, curve) -> np.ndarray:
    """Tractive forces F_i = mu(lambda_i) N_i [N] along each wheel's drive direction."""
    return np.array(_contact(_state12(state).tolist(), params, curve, False)[1])


def kinetic_energy(state, params: PlatformParams) -> float:
    """Kinetic energy [J].

    12-entry slip state: ``1/2 q_b^T M q_b + 1/2 sum I_i theta_dot_i^2``;
    6-entry ideal state: ``1/2 q_b^T M* q_b`` (the same number for a rolling state).
    """
    y = np.asarray(state, dtype=float)
    m = params.mats
    q = y[3:6]
    if y.shape == (6,):
        return float(0.5 * q @ m.M_star @ q)
    y = _state12(y)
    td = y[9:12]
    return float(0.5 * np.sum(m.M_diag * q * q) + 0.5 * np.sum(m.I_w * td * td))


def slip_power(state, params: PlatformParams, curve) -> float:
    """Power dissipated in the contacts [W]: ``sum_i F_i (r theta_dot_i - v_i) >= 0``."""
    yl = _state12(state).tolist()
    _, F, vc, _, _ = _contact(yl, params, curve, False)
    return float(sum(F[i] * (params.r * yl[9 + i] - vc[i]) for i in range(3)))


def drag_power(state, params: PlatformParams) -> float:
    """Power dissipated by the optional viscous drag [W]: ``q_b . D q_b >= 0``."""
    q = np.asarray(state, dtype=float)[3:6]
    return float(np.sum(params.mats.drag * q * q))


def momentum(state, params: PlatformParams) -> np.ndarray:
    """Generalised momentum ``p = M q_b + R^T I theta_dot`` (body frame, 3 entries).

    From slide 20: ``p' = R^T tau - omega Q q_b - D q_b``.  With zero torques and no drag,
    p_3 (platform yaw momentum plus the wheels' angular momenta mapped through R^T) is
    conserved; on a straight coast (omega = 0 throughout) all three components are.
    """
    y = _state12(state)
    m = params.mats
    return m.M_diag * y[3:6] + m.RT @ (m.I_w * y[9:12])


# ----------------------------------------------------------------------------- traction


def traction_limit(params: PlatformParams, mu_peak: float) -> dict:
    """Largest platform acceleration the contacts can give in the worst direction.

    The tractive forces act on the platform only (slide 20: ``M_p a = sum_i F_i d_i`` in the
    body frame when omega = 0); each is bounded by ``|F_i| <= mu_peak N_i``, and a
    translation at constant heading needs zero yaw moment ``sum_i F_i L_i = 0``.  The
    feasible body forces form a convex polygon (the image of the cube slice); the worst
    direction is its nearest edge, so ``a_max = (distance of nearest edge) / M_p``.  The
    wheels' inertia does not enter: it loads the motors (``tau = I theta'' + r F``), not the
    contacts.  For the slide-22 robot: vertices ``mu N (d_i - d_j)``, ``a_max = 1.5 mu N / M_p
    = 0.5 mu_peak g`` (worst along a wheel's drive direction, best 0.577 mu g at 30 deg off it).

    Returns a dict: a_max (worst direction), a_best (best direction), worst_direction_deg
    (body frame), and with the yaw constraint dropped a_max_free_yaw.
    """
    mp = float(mu_peak)
    if not math.isfinite(mp) or mp <= 0.0:
        raise ValueError(f"mu_peak must be finite and > 0, got {mu_peak!r}")
    geo = three_wheel_geometry(params.L, params.r)
    d = geo.drive_dirs
    Lv = np.array(params.L)
    c = mp * np.array(params.loads)
    verts = []
    for k in range(3):  # the free coordinate k solves sum F_i L_i = 0
        i, j = [q for q in range(3) if q != k]
        for si in (-1.0, 1.0):
            for sj in (-1.0, 1.0):
                Fv = np.zeros(3)
                Fv[i], Fv[j] = si * c[i], sj * c[j]
                if Lv[k] == 0.0:
                    continue
                Fv[k] = -(Lv[i] * Fv[i] + Lv[j] * Fv[j]) / Lv[k]
                if abs(Fv[k]) <= c[k] * (1.0 + 1e-12):
                    verts.append(Fv @ d)
    P = np.unique(np.round(np.array(verts), 12), axis=0)
    hull = ConvexHull(P)
    dist = -hull.equations[:, 2]  # offsets: n . x + b <= 0 inside, origin inside -> -b > 0
    k = int(np.argmin(dist))
    nrm = hull.equations[k, :2]
    free = ConvexHull(
        np.array([np.array([a, b, e]) * c @ d for a in (-1, 1) for b in (-1, 1) for e in (-1, 1)])
    )
    return {
        "a_max": float(dist[k] / params.M_p),
        "a_best": float(np.max(np.hypot(P[:, 0], P[:, 1])) / params.M_p),
        "worst_direction_deg": float(math.degrees(math.atan2(nrm[1], nrm[0]))),
        "a_max_free_yaw": float(np.min(-free.equations[:, 2]) / params.M_p),
    }
