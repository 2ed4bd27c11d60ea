"""Omni-directional wheels and omni/mecanum platforms (lecture slides 15-16).

Conventions
-----------
* SI units and radians; angles counter-clockwise positive.
* World frame X, Y; body frame x forward, y left; ``psi`` is the heading of the body
  x axis in the world frame.
* A platform twist is ``(xdot, ydot, psidot)``.  Functions taking ``psi`` build their
  matrices for the WORLD-frame twist (xdot, ydot measured along X, Y); ``psi = 0``
  makes the world and body frames coincide and gives the body-frame matrix.
* Wheel frame (slide 15): the first component is along the wheel's *drive direction*
  ``d`` (the direction the wheel centre moves when the wheel rolls with
  ``theta_dot > 0``), the second along its *axle* ``a``, which is ``d`` turned 90 deg
  clockwise: ``a = (d_y, -d_x)``.  For the three-wheel robot this makes ``a`` the
  outward radial direction.
* Barrel (roller) angle ``alpha``: the free barrel lets the wheel centre slide with the
  sliding speed ``sigma`` along the direction ``cos(alpha) d + sin(alpha) a``.  The
  wheel-centre velocity is then (slide 15)::

      v_centre = (r theta_dot + sigma cos(alpha)) d + sigma sin(alpha) a

  ``alpha = pi/2`` is the ordinary omni wheel (free along the axle); ``alpha -> 0``
  (mod pi) makes the free direction coincide with the drive direction: the wheel can no
  longer move along its axle and ``theta_dot`` is no longer determined by the motion,
  so it is singular (``SingularConfigurationError``).  Barrel angles with
  ``|sin(alpha)| < SIN_ALPHA_MIN`` are rejected as singular.
* Singular matrices are detected with a *relative* tolerance on the singular values:
  a matrix is treated as singular (rank deficient) when its smallest singular value is
  ``<= SINGULAR_RTOL * largest singular value`` (``SINGULAR_RTOL = 1e-9``).  The columns
  of [R] carry different units (1/m for xdot, ydot and 1 for psidot, times 1/r), so the
  condition number depends on the length unit; in SI with moment arms of centimetres to
  metres the threshold is far below any real geometry.

Models
------
* Single omni wheel: :func:`omni_wheel_centre_velocity` and its inverse
  :func:`omni_wheel_rates` (slide 15).
* Three-omni-wheel robot of slide 16: :func:`omni_matrix`, :func:`body_velocity`,
  :func:`omni_det`, :func:`singular_geometry`, :func:`sliding_matrix`,
  :func:`unreachable_motion`, :func:`omni_step`.
* General N-wheel platform: :func:`wheel_matrix`, :func:`wheel_sliding_matrix`,
  :func:`solve_body_velocity`, :func:`mecanum_geometry`, :func:`three_wheel_geometry`.
  The three-wheel robot and the four-wheel mecanum platform are both built by
  :func:`wheel_matrix`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from wmr_lab.physics._validate import finite_array, sinc
from wmr_lab.physics.errors import SingularConfigurationError

__all__ = [
    "BETA",
    "SINGULAR_RTOL",
    "SIN_ALPHA_MIN",
    "BodyVelocitySolution",
    "WheelGeometry",
    "body_to_world",
    "body_velocity",
    "mecanum_geometry",
    "numerical_rank",
    "omni_det",
    "omni_matrix",
    "omni_step",
    "omni_wheel_centre_velocity",
    "omni_wheel_rates",
    "singular_geometry",
    "sliding_matrix",
    "solve_body_velocity",
    "three_wheel_geometry",
    "unreachable_motion",
    "wheel_matrix",
    "wheel_sliding_matrix",
    "world_to_body",
]

#: Body angles of the three wheels of slide 16 (0, 120, 240 deg), radians.
BETA: NDArray[np.float64] = np.array([0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0])
#: Relative tolerance on the smallest singular value (see the module docstring).
SINGULAR_RTOL: float = 1e-9
#: Barrel angles with |sin(alpha)| below this are singular (free direction = drive direction).
SIN_ALPHA_MIN: float = 1e-6

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------- validation


def _finite_scalar(name: str, value: ArrayLike) -> float:
    arr = finite_array(name, value)
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a scalar, got shape {arr.shape}")
    return float(arr)


def _positive_scalar(name: str, value: ArrayLike) -> float:
    x = _finite_scalar(name, value)
    if x <= 0.0:
        raise ValueError(f"{name} must be > 0 (a length in metres), got {x!r}")
    return x


def _vector(value: ArrayLike, name: str, n: int) -> FloatArray:
    arr = finite_array(name, value)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got shape {arr.shape}")
    return arr


def _per_wheel(value: ArrayLike, name: str, n: int) -> FloatArray:
    """A scalar broadcast to n wheels, or an array of shape (n,)."""
    arr = finite_array(name, value)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    return arr


def _check_alpha(alpha: FloatArray, name: str = "alpha") -> FloatArray:
    s = np.sin(alpha)
    bad = np.abs(s) < SIN_ALPHA_MIN
    if np.any(bad):
        idx = [int(i) + 1 for i in np.flatnonzero(np.atleast_1d(bad))]
        raise SingularConfigurationError(
            f"{name} = {np.atleast_1d(alpha)[np.atleast_1d(bad)]} rad (wheel(s) {idx}): "
            "sin(alpha) = 0, the barrel's free direction coincides with the drive direction, "
            "so the wheel cannot move along its axle and its rate is not determined"
        )
    return alpha


def _cot(alpha: FloatArray) -> FloatArray:
    return np.cos(alpha) / np.sin(alpha)


def _rot(psi: float) -> FloatArray:
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s], [s, c]])


def _world_map(psi: float) -> FloatArray:
    """blockdiag(Rot(-psi), 1): maps a world-frame twist to the body-frame twist."""
    m = np.eye(3)
    m[:2, :2] = _rot(-psi)
    return m


# --------------------------------------------------------------------------- frames


def world_to_body(psi: float, xdot: ArrayLike, ydot: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """World-frame velocity (xdot, ydot) -> body-frame (u, v) (u forward, v left).

    (u, v) = Rot(-psi) (xdot, ydot):  u = xdot cos psi + ydot sin psi,
    v = -xdot sin psi + ydot cos psi.  Vectorised over xdot, ydot.
    """
    p = _finite_scalar("psi", psi)
    x = finite_array("xdot", xdot)
    y = finite_array("ydot", ydot)
    c, s = math.cos(p), math.sin(p)
    return c * x + s * y, -s * x + c * y


def body_to_world(psi: float, u: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Body-frame velocity (u forward, v left) -> world-frame (xdot, ydot).

    (xdot, ydot) = Rot(psi) (u, v):  xdot = u cos psi - v sin psi,
    ydot = u sin psi + v cos psi.  Vectorised over u, v.
    """
    p = _finite_scalar("psi", psi)
    uu = finite_array("u", u)
    vv = finite_array("v", v)
    c, s = math.cos(p), math.sin(p)
    return c * uu - s * vv, s * uu + c * vv


# --------------------------------------------------------------------------- single wheel


def omni_wheel_centre_velocity(
    r: float, theta_dot: ArrayLike, sigma: ArrayLike, alpha: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Wheel-centre velocity of one omni wheel, in the wheel frame (slide 15).

    (v_drive, v_axle) = (r theta_dot + sigma cos(alpha), sigma sin(alpha))

    ``theta_dot`` is the wheel rotation rate (rad/s), ``sigma`` the sliding speed of the
    barrel in contact (m/s), ``alpha`` the barrel angle (rad).  ``v_drive`` is along the
    drive direction, ``v_axle`` along the axle.  alpha = pi/2 gives (r theta_dot, sigma).
    Vectorised (numpy broadcasting).
    """
    rr = _positive_scalar("r", r)
    td = finite_array("theta_dot", theta_dot)
    sg = finite_array("sigma", sigma)
    al = finite_array("alpha", alpha)
    return rr * td + sg * np.cos(al), sg * np.sin(al)


def omni_wheel_rates(
    r: float, v_drive: ArrayLike, v_axle: ArrayLike, alpha: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`omni_wheel_centre_velocity` (slide 15).

    sigma = v_axle / sin(alpha),   theta_dot = (v_drive - v_axle cot(alpha)) / r

    Returns ``(theta_dot, sigma)``.  Raises ``SingularConfigurationError`` when
    |sin(alpha)| < ``SIN_ALPHA_MIN``: the free barrel direction is then the drive
    direction, sideways (axle) motion is impossible and theta_dot is not determined.
    """
    rr = _positive_scalar("r", r)
    vd = finite_array("v_drive", v_drive)
    va = finite_array("v_axle", v_axle)
    al = _check_alpha(finite_array("alpha", alpha))
    sigma = va / np.sin(al)
    theta_dot = (vd - va * _cot(al)) / rr
    return theta_dot, sigma


# --------------------------------------------------------------------------- N-wheel platform


@dataclass(frozen=True)
class WheelGeometry:
    """Wheels of a platform, all in the body frame.

    positions (N, 2) m: wheel centre / contact point; drive_dirs (N, 2): unit drive
    directions; radii (N,) m; alpha (N,) rad barrel angles; names: a label per wheel.
    """

    positions: FloatArray
    drive_dirs: FloatArray
    radii: FloatArray
    alpha: FloatArray
    names: tuple[str, ...]

    def matrix(self, psi: float = 0.0) -> FloatArray:
        """The N x 3 wheel matrix (see :func:`wheel_matrix`)."""
        return wheel_matrix(self.positions, self.drive_dirs, self.radii, self.alpha, psi)

    def sliding(self, psi: float = 0.0) -> FloatArray:
        """The N x 3 sliding-speed matrix (see :func:`wheel_sliding_matrix`)."""
        return wheel_sliding_matrix(self.positions, self.drive_dirs, self.alpha, psi=psi)


def _wheel_arrays(
    positions: ArrayLike, drive_dirs: ArrayLike, alpha: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    p = finite_array("positions", positions)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1:
        raise ValueError(f"positions must have shape (N, 2) with N >= 1, got shape {p.shape}")
    n = p.shape[0]
    d = finite_array("drive_dirs", drive_dirs)
    if d.shape != (n, 2):
        raise ValueError(f"drive_dirs must have shape ({n}, 2) like positions, got {d.shape}")
    norms = np.linalg.norm(d, axis=1)
    if np.any(norms < 1e-12):
        raise ValueError("drive_dirs must be non-zero vectors (they are normalised)")
    d = d / norms[:, None]
    a = np.column_stack([d[:, 1], -d[:, 0]])  # axle = drive direction turned -90 deg
    al = _check_alpha(_per_wheel(alpha, "alpha", n))
    return p, d, a, al


def wheel_matrix(
    positions: ArrayLike,
    drive_dirs: ArrayLike,
    radii: ArrayLike,
    alpha: ArrayLike = math.pi / 2,
    psi: float = 0.0,
) -> FloatArray:
    """N x 3 matrix W of a platform of omni/mecanum wheels: theta_dot = W (xdot, ydot, psidot).

    Derivation (slide 15 applied to every wheel of slide 16).  Wheel i sits at body
    position p_i with drive direction d_i and axle a_i = (d_iy, -d_ix).  For a body twist
    (u, v, omega) (body frame) its centre moves with c_i = (u, v) + omega z x p_i,
    z x p = (-p_y, p_x).  Slide 15 says c_i = (r theta_dot_i + sigma_i cos alpha_i) d_i +
    sigma_i sin alpha_i a_i; projecting on a_i and d_i and eliminating sigma_i::

        sigma_i     = (a_i . c_i) / sin(alpha_i)
        r_i theta_dot_i = d_i . c_i - cot(alpha_i) (a_i . c_i) = e_i . c_i,
        e_i = d_i - cot(alpha_i) a_i

    so row_i (body frame) = (1/r_i) [ e_i , e_i . (z x p_i) ].  For the world-frame
    twist (xdot, ydot measured along X, Y) the body velocity is Rot(-psi)(xdot, ydot),
    so W(psi) = W(0) blockdiag(Rot(-psi), 1).

    ``positions`` (N, 2) m and ``drive_dirs`` (N, 2) (normalised here) are in the body
    frame; ``radii`` scalar or (N,) m, > 0; ``alpha`` scalar or (N,) rad with
    |sin alpha| >= SIN_ALPHA_MIN.  For N > 3 use :func:`solve_body_velocity`.
    """
    p, d, a, al = _wheel_arrays(positions, drive_dirs, alpha)
    n = p.shape[0]
    rad = _per_wheel(radii, "radii", n)
    if np.any(rad <= 0.0):
        raise ValueError(f"radii must be > 0 (wheel radius in metres), got {rad}")
    ps = _finite_scalar("psi", psi)
    e = d - _cot(al)[:, None] * a
    zxp = np.column_stack([-p[:, 1], p[:, 0]])
    body = np.column_stack([e, np.sum(e * zxp, axis=1)]) / rad[:, None]
    return body @ _world_map(ps)


def wheel_sliding_matrix(
    positions: ArrayLike,
    drive_dirs: ArrayLike,
    alpha: ArrayLike = math.pi / 2,
    *,
    psi: float = 0.0,
) -> FloatArray:
    """N x 3 sliding-speed matrix S: sigma = S (xdot, ydot, psidot)  (slide 16).

    sigma_i = (a_i . c_i) / sin(alpha_i): the wheel-centre velocity along the axle over
    sin(alpha) (see :func:`wheel_matrix` for c_i, a_i), i.e.
    row_i (body frame) = [ a_i , a_i . (z x p_i) ] / sin(alpha_i), and
    S(psi) = S(0) blockdiag(Rot(-psi), 1).  sigma is a linear speed (m/s), so S does not
    depend on the wheel radius.
    """
    p, _d, a, al = _wheel_arrays(positions, drive_dirs, alpha)
    ps = _finite_scalar("psi", psi)
    zxp = np.column_stack([-p[:, 1], p[:, 0]])
    body = np.column_stack([a, np.sum(a * zxp, axis=1)]) / np.sin(al)[:, None]
    return body @ _world_map(ps)


def numerical_rank(m: ArrayLike, rtol: float = SINGULAR_RTOL) -> int:
    """Number of singular values of ``m`` above ``rtol`` times the largest one."""
    arr = finite_array("m", m)
    if arr.ndim != 2:
        raise ValueError(f"m must be a 2-D matrix, got shape {arr.shape}")
    s = np.linalg.svd(arr, compute_uv=False)
    if s.size == 0 or s[0] == 0.0:
        return 0
    return int(np.sum(s > rtol * s[0]))


@dataclass(frozen=True)
class BodyVelocitySolution:
    """Least-squares body velocity from N wheel rates (see :func:`solve_body_velocity`).

    velocity (3,): (xdot, ydot, psidot) in the frame W was made for (minimum-norm if
    rank < 3); residual (N,) rad/s: theta_dot - W velocity, the wheel-rate mismatch that
    an inconsistent command needs as slip (wheel i slips by r_i * residual_i m/s along its
    rolling direction); rank; smallest_singular_value; condition_number (inf if
    singular); consistent: |residual| <= 1e-9 |theta_dot| (reachable without slip).
    """

    velocity: FloatArray
    residual: FloatArray
    rank: int
    smallest_singular_value: float
    condition_number: float
    consistent: bool


def unit_free_condition_number(w: ArrayLike) -> tuple[float, float]:
    """(κ, L_c): the condition number of the wheel matrix W (N × 3) with its ψ̇ column measured
    in m/s at a characteristic length, κ = cond(W diag(1, 1, 1/L_c)), and that length.

    W maps (ẋ, ẏ, ψ̇) to wheel rates; its first two columns are 1/m, its ψ̇ column is
    dimensionless, so cond(W) itself changes with the length unit (a robot measured in mm
    looks better or worse conditioned than the same robot in m). With the twist written as
    (ẋ, ẏ, L_c ψ̇), all in m/s, κ is unit-free. L_c is the ratio of the RMS of the ψ̇ column to
    the RMS of the rows' translational part (for the three-wheel [R], the RMS of the Lᵢ).
    κ = inf for a singular W.
    """
    wm = finite_array("W", w)
    if wm.ndim != 2 or wm.shape[1] != 3:
        raise ValueError(f"W must have shape (N, 3), got shape {wm.shape}")
    trans = float(np.sqrt(np.mean(np.sum(wm[:, :2] ** 2, axis=1))))
    rot = float(np.sqrt(np.mean(wm[:, 2] ** 2)))
    if trans == 0.0 or rot == 0.0:
        return math.inf, 0.0
    length = rot / trans
    s = np.linalg.svd(wm * np.array([1.0, 1.0, 1.0 / length]), compute_uv=False)
    if s[-1] <= SINGULAR_RTOL * s[0]:
        return math.inf, length
    return float(s[0] / s[-1]), length


def solve_body_velocity(w: ArrayLike, theta_dot: ArrayLike) -> BodyVelocitySolution:
    """Body velocity from wheel rates for an N x 3 wheel matrix (N >= 3), least squares.

    velocity = W^+ theta_dot (Moore-Penrose pseudo-inverse, singular values below
    SINGULAR_RTOL * s_max treated as zero), residual = theta_dot - W velocity.  For a
    consistent command the residual is zero; otherwise it is the component of theta_dot
    orthogonal to the column space of W: the wheel-rate mismatch the wheels must absorb
    as slip.  Generalises the inverse of [R] (slide 16) to N > 3 wheels.
    """
    wm = finite_array("W", w)
    if wm.ndim != 2 or wm.shape[1] != 3 or wm.shape[0] < 1:
        raise ValueError(f"W must have shape (N, 3), got shape {wm.shape}")
    td = _vector(theta_dot, "theta_dot", wm.shape[0])
    s = np.linalg.svd(wm, compute_uv=False)
    s_max = float(s[0])
    s_min = float(s[-1]) if wm.shape[0] >= 3 else 0.0
    rank = numerical_rank(wm)
    vel = np.linalg.pinv(wm, rcond=SINGULAR_RTOL) @ td
    residual = td - wm @ vel
    cond = s_max / s_min if s_min > SINGULAR_RTOL * s_max and s_min > 0.0 else math.inf
    consistent = bool(np.linalg.norm(residual) <= 1e-9 * max(float(np.linalg.norm(td)), 1e-300))
    return BodyVelocitySolution(vel, residual, rank, s_min, cond, consistent)


# --------------------------------------------------------------------------- three-wheel robot


def three_wheel_geometry(L: ArrayLike, r: float, alpha: ArrayLike = math.pi / 2) -> WheelGeometry:
    """Geometry of the three-omni-wheel robot of slide 16.

    Wheel i at body angle beta_i = 0, 120, 240 deg; contact point p_i = L_i a_i at signed
    moment arm L_i (m, negative allowed) along the radial axle a_i = (cos beta_i,
    sin beta_i); drive direction d_i = (-sin beta_i, cos beta_i); radius r; barrel angle
    alpha (scalar or per wheel).
    """
    ll = _vector(L, "L", 3)
    rr = _positive_scalar("r", r)
    al = _check_alpha(_per_wheel(alpha, "alpha", 3))
    a = np.column_stack([np.cos(BETA), np.sin(BETA)])
    d = np.column_stack([-np.sin(BETA), np.cos(BETA)])
    return WheelGeometry(ll[:, None] * a, d, np.full(3, rr), al, ("wheel 1", "wheel 2", "wheel 3"))


def omni_matrix(
    L: ArrayLike, r: float, psi: float = 0.0, alpha: ArrayLike = math.pi / 2
) -> FloatArray:
    """[R] of the three-omni-wheel robot: theta_dot = R (xdot, ydot, psidot)  (slide 16).

    xdot, ydot are in the WORLD frame; psi is the heading.  At psi = 0 (and alpha = 90
    deg) this is exactly the slide's matrix::

        R = (1/r) [[     0,    1, L1],
                   [-sqrt3/2, -1/2, L2],
                   [ sqrt3/2, -1/2, L3]]

    General barrel angle alpha (scalar or per wheel), from slide 15 (derivation in
    :func:`wheel_matrix`): row_i = (1/r) [ d_i - cot(alpha_i) a_i , L_i ].  The psidot
    column stays L_i for every alpha because the contact point p_i = L_i a_i moves with
    psidot z x p_i = psidot L_i d_i, and (d_i - cot(alpha_i) a_i) . (L_i d_i) = L_i since
    a_i is perpendicular to d_i.  For psi != 0, R(psi) = R(0) blockdiag(Rot(-psi), 1).

    Built by :func:`wheel_matrix` from :func:`three_wheel_geometry`.  ``L`` shape (3,)
    m, ``r`` > 0 m.  Raises ValueError for bad arguments and SingularConfigurationError
    for sin(alpha_i) = 0.  [R] itself may be singular (L1 + L2 + L3 = 0): see
    :func:`singular_geometry` and :func:`body_velocity`.
    """
    g = three_wheel_geometry(L, r, alpha)
    return g.matrix(_finite_scalar("psi", psi))


def _null_twist_text(n: FloatArray) -> str:
    """Describe a unit twist (vx, vy, w) as a rotation about a point or a translation."""
    vx, vy, w = (float(x) for x in n)
    if abs(w) > 1e-9 * max(1.0, math.hypot(vx, vy)):
        cx, cy = -vy / w, vx / w
        return f"a rotation about the point ({cx:.4g}, {cy:.4g}) m from the platform centre (axes of the matrix's frame)"
    ang = math.degrees(math.atan2(vy, vx))
    return f"a translation at {ang:.4g} deg"


def _three_wheel_det_terms(alpha: FloatArray) -> FloatArray:
    """k_i with det R = (1/r^3) sum_i L_i k_i (see :func:`omni_det`)."""
    c = _cot(alpha)
    j = np.array([1, 2, 0])
    k = np.array([2, 0, 1])
    return (math.sqrt(3.0) / 2.0) * (1.0 + c[j] * c[k]) + 0.5 * (c[j] - c[k])


def omni_det(L: ArrayLike, r: float, alpha: ArrayLike = math.pi / 2) -> float:
    """Closed-form det[R] of the three-omni-wheel robot (slide 16); independent of psi.

    alpha = 90 deg: expanding along the psidot column, each cofactor is a 2 x 2 minor of
    two drive directions 120 deg apart, sin 120 deg = sqrt3/2, so::

        det R = (sqrt3 / 2) (L1 + L2 + L3) / r^3

    General per-wheel alpha, c_i = cot(alpha_i), (i, j, k) cyclic (1,2,3), (2,3,1), (3,1,2)::

        det R = (1/r^3) sum_i L_i [ (sqrt3/2)(1 + c_j c_k) + (c_j - c_k)/2 ]

    (the minor of rows j, k is the cross product of e_j = d_j - c_j a_j and
    e_k = d_k - c_k a_k; a_k is 120 deg ahead of a_j).  Equal alpha:
    det R = (sqrt3/2) (L1 + L2 + L3) / (r^3 sin^2 alpha), since e_i = M a_i with
    det M = 1 + cot^2 alpha = 1/sin^2 alpha.  The psi dependence drops out because
    det blockdiag(Rot(-psi), 1) = 1.
    """
    ll = _vector(L, "L", 3)
    rr = _positive_scalar("r", r)
    al = _check_alpha(_per_wheel(alpha, "alpha", 3))
    return float(np.dot(ll, _three_wheel_det_terms(al)) / rr**3)


def singular_geometry(L: ArrayLike, alpha: ArrayLike = math.pi / 2) -> str | None:
    """None if [R] of the three-wheel robot is invertible, else a human-readable reason.

    Singular means smallest singular value <= SINGULAR_RTOL * largest (r and psi do not
    change that ratio).  With equal barrel angles the cause is L1 + L2 + L3 = 0 (see
    :func:`omni_det`); with unequal ones it is sum_i L_i k_i = 0, k_i as in omni_det;
    sin(alpha_i) = 0 is also reported.
    """
    ll = _vector(L, "L", 3)
    al = _per_wheel(alpha, "alpha", 3)
    try:
        _check_alpha(al)
    except SingularConfigurationError as exc:
        return str(exc)
    return _diagnose_three_wheel(omni_matrix(ll, 1.0, 0.0, al), ll, al)


def _diagnose_three_wheel(m: FloatArray, ll: FloatArray, al: FloatArray) -> str | None:
    _u, s, vt = np.linalg.svd(m)
    if s[-1] > SINGULAR_RTOL * s[0]:
        return None
    null = _null_twist_text(vt[-1])
    total = float(np.sum(np.abs(ll)))
    if np.allclose(al, al[0], rtol=0.0, atol=1e-12) and abs(ll.sum()) <= 1e-6 * total + 1e-300:
        return (
            f"L1 + L2 + L3 = 0 (here {ll.sum():.3g} m): [R] is singular; the three wheel rates "
            "always sum to zero (any other command needs slip) and the wheels cannot control "
            f"rotation: {null} turns no wheel"
        )
    k = _three_wheel_det_terms(al)
    if abs(float(ll @ k)) > 1e-6 * float(np.abs(ll) @ np.abs(k)) + 1e-300:
        return (
            f"[R] is ill-conditioned (condition number {s[0] / max(s[-1], 1e-300):.3g}): "
            f"moment arms L = {ll} m are tiny against 1/sin(alpha) for alpha = "
            f"{np.round(al, 6)} rad; {null} barely turns any wheel"
        )
    return (
        f"sum_i L_i k_i = {float(ll @ k):.3g} = 0 with k = {np.round(k, 4)} (unequal barrel "
        f"angles alpha = {np.round(al, 4)} rad): [R] is singular; {null} turns no wheel"
    )


def _check_square3(m: ArrayLike, name: str) -> FloatArray:
    arr = finite_array(name, m)
    if arr.shape != (3, 3):
        raise ValueError(
            f"{name} must be a 3 x 3 matrix, got shape {arr.shape} (use solve_body_velocity "
            "for N x 3 wheel matrices)"
        )
    return arr


def body_velocity(R: ArrayLike, theta_dot: ArrayLike) -> FloatArray:
    """(xdot, ydot, psidot) = R^-1 theta_dot, in the frame R was made for (slide 16).

    Slide 16: [R] is invertible, so the WMR is controllable with the wheel rates.
    Raises SingularConfigurationError when the smallest singular value of R is
    <= SINGULAR_RTOL times the largest; the message names the cause: "L1 + L2 + L3 = 0"
    when R has the structure of the three-wheel robot with equal barrel angles (wheel
    rows whose translational parts sum to zero), otherwise the condition number, the
    motion the wheels cannot see and, if one row dominates, a barrel angle near 0.
    """
    m = _check_square3(R, "R")
    td = _vector(theta_dot, "theta_dot", 3)
    u, s, vt = np.linalg.svd(m)
    if s[0] == 0.0:
        raise SingularConfigurationError("R is the zero matrix: no wheel sees any motion")
    if s[-1] <= SINGULAR_RTOL * s[0]:
        raise SingularConfigurationError(_singular_reason(m, u, s, vt))
    return np.asarray(np.linalg.solve(m, td), dtype=float)


def _singular_reason(m: FloatArray, u: FloatArray, s: FloatArray, vt: FloatArray) -> str:
    null = _null_twist_text(vt[-1])
    scale = float(s[0])
    trans_sum = np.linalg.norm(m[:, :2].sum(axis=0))
    left = u[:, -1]
    ones = np.ones(3) / math.sqrt(3.0)
    if trans_sum <= 1e-9 * scale and abs(abs(left @ ones) - 1.0) < 1e-6:
        # Three-wheel robot with equal barrel angles: sum of rows = (0, 0, sum L / r).
        return (
            "L1 + L2 + L3 = 0: [R] is singular; the wheel rates always sum to zero (a command "
            "with theta_dot_1 + theta_dot_2 + theta_dot_3 != 0 needs slip) and the wheels "
            f"cannot control rotation: {null} turns no wheel"
        )
    cond = s[0] / s[-1] if s[-1] > 0.0 else math.inf
    row_norms = np.linalg.norm(m, axis=1)
    order = np.sort(row_norms)
    if order[-1] > 1e6 * max(order[-2], 1e-300):
        i = int(np.argmax(row_norms)) + 1
        return (
            f"R is singular (condition number {cond:.3g}): row {i} dominates, its barrel "
            "angle alpha is near 0 (free direction = drive direction)"
        )
    return (
        f"R is singular (condition number {cond:.3g}, smallest singular value "
        f"{s[-1]:.3g} <= {SINGULAR_RTOL:g} x {s[0]:.3g}): {null} turns no wheel, so the "
        "wheel rates do not determine the motion"
    )


def sliding_matrix(L: ArrayLike, *, psi: float = 0.0, alpha: ArrayLike = math.pi / 2) -> FloatArray:
    """3 x 3 sliding-speed matrix S of the three-wheel robot: sigma = S (xdot, ydot, psidot).

    Slide 16: sigma_i = (velocity of wheel centre along the axle) / sin(alpha_i).  The
    contact point p_i = L_i a_i moves with (xdot, ydot) + psidot L_i d_i and a_i . d_i = 0,
    so row_i (body frame) = [ cos beta_i, sin beta_i, 0 ] / sin(alpha_i): the psidot
    column is zero and the rank is 2 (rows are the three radial directions).  Slide 16:
    not invertible, so the WMR cannot be controlled by the sliding speeds alone; the
    motion they cannot produce is :func:`unreachable_motion` (pure rotation).
    World frame: S(psi) = S(0) blockdiag(Rot(-psi), 1).  Built by
    :func:`wheel_sliding_matrix`.  ``psi`` and ``alpha`` are keyword-only (S does not
    depend on r).
    """
    g = three_wheel_geometry(L, 1.0, alpha)
    return g.sliding(_finite_scalar("psi", psi))


def unreachable_motion(
    L: ArrayLike, *, psi: float = 0.0, alpha: ArrayLike = math.pi / 2
) -> FloatArray:
    """Orthonormal basis (k, 3) of the twists the sliding speeds cannot produce (slide 16).

    This is the null space of S (equivalently the orthogonal complement of the column
    space of S^T, the twists S^+ sigma can reach): twists with sigma = S twist = 0 are
    invisible to, and cannot be commanded by, the sliding speeds.  For the three-wheel
    robot (any alpha) it is pure rotation (0, 0, +-1); the sign is fixed so that the
    largest component is positive.
    """
    s_mat = sliding_matrix(L, psi=psi, alpha=alpha)
    _u, s, vt = np.linalg.svd(s_mat)
    rank = int(np.sum(s > SINGULAR_RTOL * s[0])) if s[0] > 0 else 0
    basis = vt[rank:].copy()
    for row in basis:
        if row[np.argmax(np.abs(row))] < 0:
            row *= -1.0
    return basis


def _key3(value: ArrayLike) -> tuple[float, ...] | None:
    """Hashable float tuple of a scalar or a length-3 sequence (None if not that shape)."""
    try:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return (float(arr),)
        if arr.shape != (3,):
            return None
        return tuple(float(x) for x in arr)
    except (TypeError, ValueError):
        return None


@functools.lru_cache(maxsize=128)
def _twist_map(L: tuple[float, ...], r: float, alpha: tuple[float, ...]) -> tuple:
    """Rows of R(0)^-1 for one geometry, validated once (as :func:`body_velocity` does)."""
    m = omni_matrix(np.array(L), r, 0.0, np.array(alpha) if len(alpha) == 3 else alpha[0])
    body_velocity(m, np.zeros(3))  # raises SingularConfigurationError with the diagnosis
    inv = np.linalg.inv(m)
    return tuple(tuple(float(x) for x in row) for row in inv)


def omni_step(
    pose: ArrayLike,
    theta_dot: ArrayLike,
    L: ArrayLike,
    r: float,
    dt: float,
    alpha: ArrayLike = math.pi / 2,
) -> FloatArray:
    """Pose (x, y, psi) after dt with constant wheel rates (slide 16 kinematics).

    Constant wheel rates give a constant BODY twist (u, v, omega) = R(0)^-1 theta_dot.
    Integrating exactly on SE(2): psi' = psi + omega dt and
    (x', y') = (x, y) + Rot(psi) dt [[A, -B], [B, A]] (u, v),
    A = sin(omega dt)/(omega dt), B = (1 - cos(omega dt))/(omega dt), both finite at 0
    (A = sinc, B = sin(h) sinc(h), h = omega dt / 2).  dt >= 0.  psi is not wrapped.
    R(0)^-1 is computed (and the geometry checked) once per (L, r, alpha) and cached; the
    step itself is plain float math.
    """
    ps = _vector(pose, "pose", 3).tolist()
    td = _vector(theta_dot, "theta_dot", 3).tolist()
    step = _finite_scalar("dt", dt)
    if step < 0.0:
        raise ValueError(f"dt must be >= 0 (seconds), got {step!r}")
    key_l, key_a, key_r = _key3(L), _key3(alpha), _key3(r)
    if key_l is None or len(key_l) != 3 or key_a is None or key_r is None or len(key_r) != 1:
        omni_matrix(L, r, 0.0, alpha)  # raises the argument's ValueError
        raise ValueError("L must have shape (3,), r be a scalar, alpha a scalar or shape (3,)")
    rows = _twist_map(key_l, key_r[0], key_a)
    u, v, w = (row[0] * td[0] + row[1] * td[1] + row[2] * td[2] for row in rows)
    x = w * step
    h = 0.5 * x
    a_coef = sinc(x)
    b_coef = math.sin(h) * sinc(h)
    bx = step * (a_coef * u - b_coef * v)
    by = step * (b_coef * u + a_coef * v)
    c, s = math.cos(ps[2]), math.sin(ps[2])
    return np.array([ps[0] + c * bx - s * by, ps[1] + s * bx + c * by, ps[2] + x])


# --------------------------------------------------------------------------- mecanum


def mecanum_geometry(half_length: float, half_width: float, r: float) -> WheelGeometry:
    """Four-wheel mecanum platform (rollers at 45 deg) as a :class:`WheelGeometry`.

    Wheels, in this order: front-left (lx, ly), front-right (lx, -ly), rear-right
    (-lx, -ly), rear-left (-lx, ly); every drive direction is body x, axle
    a = (0, -1); barrel angles alpha = (-45, +45, -45, +45) deg.  Handedness: the free
    (sliding) direction of the roller touching the ground is (1, 1)/sqrt2 for front-left
    and rear-right and (1, -1)/sqrt2 for front-right and rear-left -- the usual "X"
    arrangement in which strafing left turns the wheels (-, +, -, +) and the one of Lynch
    & Park, Modern Robotics, eq. (13.10).  :func:`wheel_matrix` then gives, body twist
    (u, v, omega)::

        theta_dot_FL = (u - v - (lx + ly) omega) / r
        theta_dot_FR = (u + v + (lx + ly) omega) / r
        theta_dot_RR = (u - v + (lx + ly) omega) / r
        theta_dot_RL = (u + v - (lx + ly) omega) / r
    """
    lx = _positive_scalar("half_length", half_length)
    ly = _positive_scalar("half_width", half_width)
    rr = _positive_scalar("r", r)
    pos = np.array([[lx, ly], [lx, -ly], [-lx, -ly], [-lx, ly]])
    drive = np.tile([1.0, 0.0], (4, 1))
    q = math.pi / 4
    alpha = np.array([-q, q, -q, q])
    return WheelGeometry(
        pos, drive, np.full(4, rr), alpha, ("front-left", "front-right", "rear-right", "rear-left")
    )
