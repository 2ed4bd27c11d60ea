"""Kinematic models of conventional-wheel robots (lecture slides 10-14).

Rolling disk, bicycle, tricycle, Ackermann car and tractor-trailer, as small pure functions.
Scalar functions use plain ``math`` on floats (fast in a Python loop); the bicycle also has a
vectorised batch step for many robots at once.

Conventions: SI units and radians; angles counter-clockwise positive; positive steering turns
left; world frame X, Y; body frame x forward, y left.  Headings are not wrapped by the
integrators (they stay continuous).  "Slide N" is the "N / 86" mark of the lecture
(A. Ghosal, Robotics: basics and advanced concepts, NPTEL 2020).

Bad arguments raise ``ValueError`` naming the argument and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from wmr_lab.physics._scipy import brentq, minimize_scalar
from wmr_lab.physics._validate import finite, sinc
from wmr_lab.physics.slip import slip_ratio

__all__ = [
    "HALF_PI",
    "NO_ICR_SIN",
    "AxleMismatch",
    "TrailerParams",
    "TrailerWrongWay",
    "TricycleSlip",
    "TricycleWheelSpeeds",
    "ackermann_angles",
    "axle_mismatch",
    "bicycle_constraints",
    "bicycle_icr",
    "bicycle_rates",
    "bicycle_step",
    "bicycle_step_batch",
    "bicycle_turning_radius",
    "car_step",
    "disk_constraint",
    "disk_rates",
    "disk_step",
    "hitch_angle",
    "hitch_position",
    "jackknife_angle",
    "steering_blend",
    "trailer_axle_position",
    "trailer_rates",
    "trailer_step",
    "trailer_wrong_way",
    "tricycle_slip",
    "tricycle_wheel_speeds",
]

HALF_PI = 0.5 * math.pi
#: Below this |sin(phi)| a steering angle counts as straight: there is no ICR (the radius
#: would exceed 1e12 wheelbases).  ``bicycle_icr`` / ``bicycle_turning_radius`` return None.
NO_ICR_SIN = 1e-12
_EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------- argument checks
_finite = finite


def _positive(name: str, value: float) -> float:
    v = _finite(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _nonnegative(name: str, value: float) -> float:
    v = _finite(name, value)
    if v < 0.0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return v


def _steer(name: str, value: float) -> float:
    v = _finite(name, value)
    if abs(v) >= HALF_PI:
        raise ValueError(f"{name} must lie in (-pi/2, pi/2) exclusive, got {value!r}")
    return v


def _method(method: str) -> str:
    if method not in ("rk4", "euler"):
        raise ValueError(f"method must be 'rk4' or 'euler', got {method!r}")
    return method


def _arc(x: float, y: float, heading: float, v: float, yaw_rate: float, dt: float):
    """Exact pose after dt moving at constant speed v and yaw rate along heading (an arc).

    Delta = v dt sinc(w dt/2) (cos, sin)(heading + w dt/2): the chord of the arc, from
    sin(a + 2u) - sin(a) = 2 cos(a + u) sin(u); finite and exact as w -> 0 (straight line).
    """
    u = 0.5 * yaw_rate * dt
    chord = v * dt * sinc(u)
    mid = heading + u
    return x + chord * math.cos(mid), y + chord * math.sin(mid), heading + 2.0 * u


# --------------------------------------------------------------------------- 1. rolling disk
def disk_rates(phi: float, v: float, omega: float) -> tuple[float, float, float]:
    """Rates of a disk rolling without slip on the plane (slide 11).

    (xdot, ydot, phidot) = (v cos phi, v sin phi, omega): (x, y) the contact point [m],
    phi the heading of the disk [rad], v the forward rolling speed [m/s], omega the steering
    (turning) rate [rad/s].  Satisfies the non-holonomic constraint of slide 10 identically.
    """
    phi = _finite("phi", phi)
    v = _finite("v", v)
    omega = _finite("omega", omega)
    return v * math.cos(phi), v * math.sin(phi), omega


def disk_constraint(xdot, ydot, phi):
    """Residual of the rolling (no side-slip) constraint of slide 10 [m/s].

    r = xdot sin phi - ydot cos phi: the contact-point velocity perpendicular to the disk's
    heading.  Zero when rolling without slip.  numpy-vectorised (arrays broadcast); NaN or
    inf inputs raise ValueError.
    """
    xdot = np.asarray(xdot, dtype=float)
    ydot = np.asarray(ydot, dtype=float)
    phi = np.asarray(phi, dtype=float)
    for name, arr in (("xdot", xdot), ("ydot", ydot), ("phi", phi)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
    r = xdot * np.sin(phi) - ydot * np.cos(phi)
    return float(r) if r.ndim == 0 else r


def disk_step(
    state: Sequence[float], v: float, omega: float, dt: float
) -> tuple[float, float, float]:
    """Exact integration of the disk kinematics (slide 11) over dt for constant v, omega.

    state = (x, y, phi).  phi(t) = phi0 + omega t and the contact point moves on an arc of
    radius v/omega; written as x += v dt sinc(omega dt/2) cos(phi0 + omega dt/2) (same with
    sin for y), which is exact and stays finite as omega -> 0 (straight line).  dt >= 0 [s].
    """
    x, y, phi = state
    if not math.isfinite(x + y + phi + v + omega + dt) or dt < 0.0:
        for name, val in (("x", x), ("y", y), ("phi", phi), ("v", v), ("omega", omega)):
            _finite(name, val)
        _nonnegative("dt", dt)
    return _arc(float(x), float(y), float(phi), float(v), float(omega), float(dt))


# --------------------------------------------------------------------------- 2. bicycle
def _check_bicycle(state, v_f, omega, wheelbase, dt=0.0) -> None:
    if len(state) != 4:
        raise ValueError(f"state must be (x, y, psi, phi), got length {len(state)}")
    for name, val in zip(("x", "y", "psi", "phi"), state, strict=True):
        _finite(f"state.{name}", val)
    _finite("v_f", v_f)
    _finite("omega", omega)
    _positive("wheelbase", wheelbase)
    _nonnegative("dt", dt)


def bicycle_rates(
    state: Sequence[float], v_f: float, omega: float, wheelbase: float
) -> tuple[float, float, float, float]:
    """Bicycle kinematics of slide 12.

    state = (x, y, psi, phi): (x, y) the rear contact point [m], psi the body (rear wheel)
    heading [rad], phi the front steering angle relative to the body [rad].  Inputs v_f the
    front wheel's rolling speed [m/s] and omega the steering rate [rad/s]; l = wheelbase [m]:

        xdot = v_f cos psi cos phi,  ydot = v_f sin psi cos phi,
        psidot = v_f sin phi / l,    phidot = omega.

    The equations are smooth for every finite phi (at phi = +-pi/2 the rear contact stops and
    the body pivots about it); the physical steering domain is (-pi/2, pi/2).
    """
    x, y, psi, phi = state
    if not (wheelbase > 0.0 and math.isfinite(x + y + psi + phi + v_f + omega + wheelbase)):
        _check_bicycle(state, v_f, omega, wheelbase)
    c = v_f * math.cos(phi)
    return c * math.cos(psi), c * math.sin(psi), v_f * math.sin(phi) / wheelbase, float(omega)


def bicycle_constraints(
    state: Sequence[float], rates: Sequence[float], wheelbase: float
) -> tuple[float, float]:
    """Residuals of the bicycle's two rolling constraints (slide 12) [m/s].

    rear:  xdot sin psi - ydot cos psi
    front: xdot sin(psi + phi) - ydot cos(psi + phi) - l psidot cos phi

    (the side-slip velocities of the rear and front contact points).  Both are zero for rates
    from :func:`bicycle_rates`.  rates = (xdot, ydot, psidot[, phidot]).
    """
    _check_bicycle(state, 0.0, 0.0, wheelbase)
    if len(rates) not in (3, 4):
        raise ValueError("rates must be (xdot, ydot, psidot[, phidot])")
    _, _, psi, phi = (float(s) for s in state)
    xd, yd, psid = (
        _finite(n, r) for n, r in zip(("xdot", "ydot", "psidot"), rates[:3], strict=True)
    )
    rear = xd * math.sin(psi) - yd * math.cos(psi)
    front = xd * math.sin(psi + phi) - yd * math.cos(psi + phi) - wheelbase * psid * math.cos(phi)
    return rear, front


def bicycle_step(
    state: Sequence[float],
    v_f: float,
    omega: float,
    wheelbase: float,
    dt: float,
    method: str = "rk4",
) -> tuple[float, float, float, float]:
    """One step of the slide-12 bicycle kinematics, constant v_f and omega over dt.

    method "rk4" (classical 4th-order Runge-Kutta, global error O(dt^4)) or "euler"
    (explicit Euler, O(dt)).  phi advances exactly (phi + omega dt) either way.  Plain float
    math: this is the fast scalar path.  Returns the new (x, y, psi, phi).
    """
    x, y, psi, phi = state
    if not (
        wheelbase > 0.0
        and dt >= 0.0
        and math.isfinite(x + y + psi + phi + v_f + omega + wheelbase + dt)
    ):
        _check_bicycle(state, v_f, omega, wheelbase, dt)
    cos, sin = math.cos, math.sin
    k = v_f / wheelbase
    if method == "rk4":
        h2 = 0.5 * dt
        p_mid = phi + h2 * omega
        p_end = phi + dt * omega
        c1 = v_f * cos(phi)
        c23 = v_f * cos(p_mid)
        c4 = v_f * cos(p_end)
        r1 = k * sin(phi)
        r23 = k * sin(p_mid)
        r4 = k * sin(p_end)
        s2 = psi + h2 * r1
        s3 = psi + h2 * r23
        s4 = psi + dt * r23
        d6 = dt / 6.0
        x_new = x + d6 * (c1 * cos(psi) + 2.0 * c23 * (cos(s2) + cos(s3)) + c4 * cos(s4))
        y_new = y + d6 * (c1 * sin(psi) + 2.0 * c23 * (sin(s2) + sin(s3)) + c4 * sin(s4))
        psi_new = psi + d6 * (r1 + 4.0 * r23 + r4)
        return x_new, y_new, psi_new, p_end
    if method == "euler":
        c = v_f * cos(phi)
        return (
            x + dt * c * cos(psi),
            y + dt * c * sin(psi),
            psi + dt * k * sin(phi),
            phi + dt * omega,
        )
    _method(method)
    raise AssertionError  # pragma: no cover


def bicycle_step_batch(states, v_f, omega, wheelbase, dt: float, method: str = "rk4"):
    """Vectorised :func:`bicycle_step` for N robots at once (same equations, slide 12).

    states (N, 4) array of (x, y, psi, phi); v_f, omega, wheelbase scalars or (N,) arrays;
    dt >= 0 a scalar.  Returns a new (N, 4) float array (the input is not modified).
    """
    s = np.asarray(states, dtype=float)
    if s.ndim != 2 or s.shape[1] != 4:
        raise ValueError(f"states must have shape (N, 4), got {s.shape}")
    n = s.shape[0]
    args = {}
    for name, val in (("v_f", v_f), ("omega", omega), ("wheelbase", wheelbase)):
        a = np.asarray(val, dtype=float)
        if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != n):
            raise ValueError(f"{name} must be a scalar or shape ({n},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be finite")
        args[name] = a
    if not np.all(np.isfinite(s)):
        raise ValueError("states must be finite")
    if np.any(args["wheelbase"] <= 0.0):
        raise ValueError("wheelbase must be > 0")
    dt = _nonnegative("dt", dt)
    _method(method)
    vf, om, wb = args["v_f"], args["omega"], args["wheelbase"]
    x, y, psi, phi = s[:, 0], s[:, 1], s[:, 2], s[:, 3]
    k = vf / wb
    out = np.empty_like(s)
    if method == "euler":
        c = vf * np.cos(phi)
        out[:, 0] = x + dt * c * np.cos(psi)
        out[:, 1] = y + dt * c * np.sin(psi)
        out[:, 2] = psi + dt * k * np.sin(phi)
        out[:, 3] = phi + dt * om
        return out
    # Same RK4 stages as bicycle_step, with 8 array sin/cos instead of 14: the stage angles
    # phi + a, phi + 2a (a = omega dt/2) and psi + b (b = dt/2 r1, dt/2 r23, dt r23) come
    # from the sin/cos of phi, psi, a, b by the angle-addition and double-angle formulas
    # (cos 2b = 1 - 2 sin^2 b, sin 2b = 2 sin b cos b); equal to the direct form to ~1 ulp.
    h2 = 0.5 * dt
    p_end = phi + dt * om
    cp, sp = np.cos(phi), np.sin(phi)
    a = h2 * om
    ca, sa = np.cos(a), np.sin(a)
    c2a, s2a = 1.0 - 2.0 * sa * sa, 2.0 * sa * ca
    c1, r1 = vf * cp, k * sp
    c23, r23 = vf * (cp * ca - sp * sa), k * (sp * ca + cp * sa)
    c4, r4 = vf * (cp * c2a - sp * s2a), k * (sp * c2a + cp * s2a)
    cq, sq = np.cos(psi), np.sin(psi)
    b1, b2 = h2 * r1, h2 * r23
    cb1, sb1 = np.cos(b1), np.sin(b1)
    cb2, sb2 = np.cos(b2), np.sin(b2)
    cb4, sb4 = 1.0 - 2.0 * sb2 * sb2, 2.0 * sb2 * cb2
    cos_sum = 2.0 * c23 * (cq * (cb1 + cb2) - sq * (sb1 + sb2)) + c4 * (cq * cb4 - sq * sb4)
    sin_sum = 2.0 * c23 * (sq * (cb1 + cb2) + cq * (sb1 + sb2)) + c4 * (sq * cb4 + cq * sb4)
    d6 = dt / 6.0
    out[:, 0] = x + d6 * (c1 * cq + cos_sum)
    out[:, 1] = y + d6 * (c1 * sq + sin_sum)
    out[:, 2] = psi + d6 * (r1 + 4.0 * r23 + r4)
    out[:, 3] = p_end
    return out


def bicycle_turning_radius(phi: float, wheelbase: float) -> float | None:
    """Signed turning radius of the bicycle's rear contact point, R = l cot phi [m] (slide 12).

    Positive: the centre of rotation is to the left.  Computed as l cos phi / sin phi, so it
    goes smoothly to 0 as |phi| -> pi/2 (the ICR reaches the rear contact point).  Returns
    None (no ICR, straight motion) when |sin phi| < NO_ICR_SIN.  phi in (-pi/2, pi/2).
    """
    phi = _steer("phi", phi)
    wheelbase = _positive("wheelbase", wheelbase)
    s = math.sin(phi)
    if abs(s) < NO_ICR_SIN:
        return None
    return wheelbase * math.cos(phi) / s


def bicycle_icr(
    x: float, y: float, psi: float, phi: float, wheelbase: float
) -> tuple[float, float] | None:
    """Instantaneous centre of rotation of the bicycle (slide 12), world frame [m].

    The intersection of the rear wheel's axle line (through the rear contact (x, y), along
    the body's left normal (-sin psi, cos psi)) with the front wheel's axle line: the point
    (x, y) + R (-sin psi, cos psi) with R = l cot phi (:func:`bicycle_turning_radius`).
    None when phi = 0 (|sin phi| < NO_ICR_SIN; the axle lines are parallel).  At
    |phi| -> pi/2 the ICR tends to the rear contact point.  phi in (-pi/2, pi/2).
    """
    x = _finite("x", x)
    y = _finite("y", y)
    psi = _finite("psi", psi)
    r = bicycle_turning_radius(phi, wheelbase)
    if r is None:
        return None
    return x - r * math.sin(psi), y + r * math.cos(psi)


# --------------------------------------------------------------------------- 3. tricycle
@dataclass(frozen=True)
class TricycleWheelSpeeds:
    """Wheel speeds a tricycle needs for a single ICR (slide 13).

    Ground speeds are the contact-point speeds along each wheel's heading [m/s] (negative =
    rolling backwards); rates are theta_dot_i = v_i / r_i [rad/s].  ``yaw_rate`` [rad/s];
    ``radius`` the signed radius of the rear-axle midpoint (positive = centre left, None when
    straight); ``icr`` the ICR in the body frame of the rear-axle midpoint (x forward,
    y left) [m], None when straight.
    """

    v: float
    phi: float
    v_left: float
    v_right: float
    v_front: float
    rate_left: float
    rate_right: float
    rate_front: float
    yaw_rate: float
    radius: float | None
    icr: tuple[float, float] | None


def _radii3(radii: Sequence[float]) -> tuple[float, float, float]:
    if len(radii) != 3:
        raise ValueError(f"radii must be (r_front, r_left, r_right), got length {len(radii)}")
    return (
        _positive("radii[0] (front wheel radius)", radii[0]),
        _positive("radii[1] (left rear wheel radius)", radii[1]),
        _positive("radii[2] (right rear wheel radius)", radii[2]),
    )


def tricycle_wheel_speeds(
    v: float,
    phi: float,
    wheelbase: float,
    track: float,
    radii: Sequence[float] = (0.1, 0.1, 0.1),
) -> TricycleWheelSpeeds:
    """Wheel speeds and rates of a tricycle with a single ICR (slide 13).

    Reference point: the rear-axle midpoint, moving at speed v [m/s] along the body x axis.
    Front steered wheel on the centre line, wheelbase l ahead, steering angle phi in
    (-pi/2, pi/2); rear wheels at y = +-d/2 (d = track >= 0); radii = (r_f, r_l, r_r) > 0.
    The ICR lies on the rear axle line at R = l cot phi; the yaw rate is
    Omega = v tan(phi) / l, and each contact point moves at Omega times its distance from the
    ICR, perpendicular to the line to the ICR:

        v_left  = v (1 - d tan(phi) / (2 l)),   v_right = v (1 + d tan(phi) / (2 l)),
        v_front = v / cos(phi),                 theta_dot_i = v_i / r_i.

    (Signed forms, no division by R, so phi = 0 is regular.)
    """
    v = _finite("v", v)
    phi = _steer("phi", phi)
    wheelbase = _positive("wheelbase", wheelbase)
    track = _nonnegative("track", track)
    r_f, r_l, r_r = _radii3(radii)
    t = math.tan(phi)
    half = 0.5 * track * t / wheelbase
    v_l = v * (1.0 - half)
    v_r = v * (1.0 + half)
    v_f = v / math.cos(phi)
    radius = bicycle_turning_radius(phi, wheelbase)
    return TricycleWheelSpeeds(
        v=v,
        phi=phi,
        v_left=v_l,
        v_right=v_r,
        v_front=v_f,
        rate_left=v_l / r_l,
        rate_right=v_r / r_r,
        rate_front=v_f / r_f,
        yaw_rate=v * t / wheelbase,
        radius=radius,
        icr=None if radius is None else (0.0, radius),
    )


@dataclass(frozen=True)
class TricycleSlip:
    """Result of :func:`tricycle_slip`.

    The front wheel and the LEFT rear wheel keep rolling without slip, so the body moves
    exactly as the single-ICR kinematics says (``wheels``).  The RIGHT rear wheel spins at
    ``rate_commanded`` instead of ``rate_required`` and slips longitudinally (its contact
    point still moves at ``contact_speed`` along its heading, no lateral slip):

    * ``slip_speed`` = r_r theta_dot - v_contact [m/s] (positive: the tread runs faster
      than the ground passes, i.e. spinning);
    * ``slip_ratio`` = lambda of slide 17, (theta_dot - omega*) / max(|theta_dot|, |omega*|)
      with omega* = v_contact / r_r, in [-1, 1];
    * ``rear_radius`` the radius the two rear wheels alone would imply if both rolled,
      (d/2)(r_r theta_dot + v_left)/(r_r theta_dot - v_left), None when their speeds are equal
      (straight).
    """

    wheels: TricycleWheelSpeeds
    rate_required: float
    rate_commanded: float
    contact_speed: float
    slip_speed: float
    slip_ratio: float
    rear_radius: float | None
    rolling: tuple[str, ...] = ("front", "left")
    slipping: str = "right"


def tricycle_slip(
    v: float,
    phi: float,
    wheelbase: float,
    track: float,
    radii: Sequence[float] = (0.1, 0.1, 0.1),
    right_rate_detune: float = 0.0,
    *,
    right_rate: float | None = None,
) -> TricycleSlip:
    """Slip of an independently commanded right rear wheel of a tricycle (slide 13).

    Slide 13: "if no single C, wheel(s) slip will occur".  Kept constraints: the front wheel
    and the left rear wheel roll without slip, so the ICR and the body motion are those of
    :func:`tricycle_wheel_speeds`.  The right rear wheel is driven at
    theta_dot = theta_dot_required * (1 + right_rate_detune) (relative detune, e.g. 0.05 =
    5 % fast), or at the absolute rate ``right_rate`` [rad/s] if given (then the detune is
    ignored).  Its contact point moves at v_right, so it slips longitudinally by
    r_r theta_dot - v_right [m/s]; slip ratio as slide 17 (``wmr_lab.physics.slip.slip_ratio``).
    """
    w = tricycle_wheel_speeds(v, phi, wheelbase, track, radii)
    r_r = _radii3(radii)[2]
    if right_rate is None:
        cmd = w.rate_right * (1.0 + _finite("right_rate_detune", right_rate_detune))
    else:
        cmd = _finite("right_rate", right_rate)
    tread = r_r * cmd
    diff = tread - w.v_left
    rear_radius = None
    if abs(diff) > 1e-15 * max(abs(tread), abs(w.v_left), 1e-300) and track > 0.0:
        rear_radius = 0.5 * track * (tread + w.v_left) / diff
    return TricycleSlip(
        wheels=w,
        rate_required=w.rate_right,
        rate_commanded=cmd,
        contact_speed=w.v_right,
        slip_speed=tread - w.v_right,
        slip_ratio=float(slip_ratio(cmd, w.v_right, r_r)),
        rear_radius=rear_radius,
    )


# --------------------------------------------------------------------------- 4. Ackermann car
def ackermann_angles(wheelbase: float, track: float, steer: float) -> tuple[float, float]:
    """Inner and outer front-wheel angles of Ackermann steering (slide 14) [rad].

    ``steer`` is the angle of a virtual centre front wheel, in (-pi/2, pi/2): the rear-axle
    midpoint turns on radius R = l cot(steer) (l = wheelbase, d = track).  The inner wheel
    (left in a left turn) is at lateral distance R - d/2 from the centre of rotation and the
    outer at R + d/2, both a wheelbase ahead of the rear axle, so for a left turn

        tan(phi_i) = l / (R - d/2),   tan(phi_o) = l / (R + d/2),
        cot(phi_o) - cot(phi_i) = (R + d/2)/l - (R - d/2)/l = d / l.

    The slide PRINTS cot(phi_i) - cot(phi_o) = d/l, with the sign reversed; the spoken text
    (and the derivation above) give cot(phi_o) - cot(phi_i) = d/l, which holds for the
    magnitudes in either turn direction.  Computed with atan2(l sin s, l cos s -+ (d/2) sin s)
    (s = |steer|), i.e. numerator and denominator multiplied by sin s: finite at steer = 0,
    and when the centre lies between the rear wheels (cot s < d/(2l)) the inner angle passes
    90 deg correctly.  Both results carry the sign of ``steer``; steer = 0 gives (0, 0).
    """
    wheelbase = _positive("wheelbase", wheelbase)
    track = _nonnegative("track", track)
    steer = _steer("steer", steer)
    s = abs(steer)
    ls, lc, hs = wheelbase * math.sin(s), wheelbase * math.cos(s), 0.5 * track * math.sin(s)
    inner = math.atan2(ls, lc - hs)
    outer = math.atan2(ls, lc + hs)
    sign = -1.0 if steer < 0.0 else 1.0
    return sign * inner, sign * outer


def steering_blend(
    wheelbase: float, track: float, steer: float, ackermann_percent: float
) -> tuple[float, float]:
    """Left and right front-wheel angles for a blend of parallel and Ackermann steering [rad].

    0 % = parallel steering (both wheels at ``steer``), 100 % = true Ackermann
    (:func:`ackermann_angles`, slide 14).  The blend is linear in the angles:
    phi_wheel = steer + p/100 (phi_ackermann - steer), so the toe-out difference scales with
    p.  ackermann_percent in [0, 100]; steer in (-pi/2, pi/2).
    """
    p = _finite("ackermann_percent", ackermann_percent)
    if not 0.0 <= p <= 100.0:
        raise ValueError(f"ackermann_percent must lie in [0, 100], got {ackermann_percent!r}")
    inner, outer = ackermann_angles(wheelbase, track, steer)
    steer = float(steer)
    left, right = (inner, outer) if steer >= 0.0 else (outer, inner)
    f = p / 100.0
    return steer + f * (left - steer), steer + f * (right - steer)


@dataclass(frozen=True)
class AxleMismatch:
    """How far four wheel axle lines are from meeting in one ICR (see :func:`axle_mismatch`).

    ``equivalent_steer``: the virtual centre-wheel angle of the best common ICR [rad];
    ``radius``: its signed radius from the rear-axle midpoint [m] (None when straight);
    ``icr``: body-frame ICR (0, radius) or None; ``slip_angles``: side-slip angle of each
    wheel, (rear_left, rear_right, front_left, front_right) [rad], the angle from the wheel's
    rolling direction to its contact-point velocity, in (-pi/2, pi/2]; ``line_distances``:
    distance from the ICR to the front-left and front-right axle lines [m] (None if no ICR);
    ``steer_gap``: difference of the centre-wheel angles each front wheel alone asks for
    (left minus right) [rad]; ``rear_axle_gap``: distance along the rear axle line between
    the points where the two front axle lines cross it [m] (0 when both are parallel to it,
    None when only one is).
    """

    equivalent_steer: float
    radius: float | None
    icr: tuple[float, float] | None
    slip_angles: tuple[float, float, float, float]
    line_distances: tuple[float, float] | None
    steer_gap: float
    rear_axle_gap: float | None


def _wrap_half(a: float) -> float:
    """Wrap an angle to (-pi/2, pi/2] (a wheel rolls both ways: lines, not rays)."""
    a = math.fmod(a + HALF_PI, math.pi)
    if a <= 0.0:
        a += math.pi
    return a - HALF_PI


def _gamma(theta: float, k: float) -> float:
    """Direction of the velocity of body point (l, k l) when turning with centre-wheel angle
    theta about (0, l cot theta); continuous and strictly increasing in theta."""
    return math.atan2(math.sin(theta), math.cos(theta) - k * math.sin(theta))


_GRID = 256


def _mismatch_cost(theta, ks, angles):
    """Sum of squared (line) side-slip angles of the front wheels; theta scalar or array."""
    theta = np.asarray(theta, dtype=float)
    s, c = np.sin(theta), np.cos(theta)
    total = np.zeros_like(theta)
    for k, a in zip(ks, angles, strict=True):
        alpha = np.mod(np.arctan2(s, c - k * s) - a + HALF_PI, math.pi) - HALF_PI
        total = total + alpha * alpha
    return total


def _best_theta(lo, hi, ks, angles, t_i, dcost) -> float:
    """Global minimiser (mod pi) of the squared-slip cost.

    Candidate 1: the stationary point between the two zero-slip angles, by Brent's method on
    the derivative of the (unwrapped) cost, valid while no slip angle reaches +-pi/2 there.
    Candidate 2: the best of a 256-point grid over one period, refined by bounded Brent.
    Candidate 1 is returned unless candidate 2 is cheaper by more than 1e-12 rad^2.
    """
    cands: list[float] = []
    spans = [_gamma(hi, k) - _gamma(lo, k) for k in ks]
    if max(abs(x) for x in spans) < HALF_PI:
        f_lo, f_hi = dcost(lo), dcost(hi)
        if f_lo >= 0.0:
            cands.append(lo)
        elif f_hi <= 0.0:
            cands.append(hi)
        else:
            cands.append(brentq(dcost, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps))
    grid = lo + math.pi * np.arange(_GRID) / _GRID
    g0 = float(grid[int(np.argmin(_mismatch_cost(grid, ks, angles)))])
    cell = math.pi / _GRID
    res = minimize_scalar(
        lambda th: float(_mismatch_cost(th, ks, angles)),
        bounds=(g0 - cell, g0 + cell),
        method="bounded",
        options={"xatol": 1e-13},
    )
    g_best = float(res.x)
    if cands:
        c_stat = float(_mismatch_cost(cands[0], ks, angles))
        if c_stat <= float(_mismatch_cost(g_best, ks, angles)) + 1e-12:
            return cands[0]  # the stationary point is exact; the grid one only to ~1e-8
    return g_best


def axle_mismatch(wheelbase: float, track: float, left: float, right: float) -> AxleMismatch:
    """Best common ICR for arbitrary front-wheel angles and each wheel's side slip (slide 14).

    Slide 14: with the wrong steering angles there is no single instantaneous centre and the
    wheels slip.  Geometry in the rear-axle-midpoint body frame: rear wheels (0, +-d/2)
    heading 0, front wheels (l, +-d/2) at angles left, right (radians, in (-pi, pi)).
    Criterion (chosen): the rear wheels do not slip sideways, so the ICR lies on the rear axle
    line, at (0, l cot theta); theta (the equivalent centre-wheel angle) minimises the sum of
    squared side-slip angles of the two front wheels.  A wheel at (l, k l) has velocity
    direction gamma(theta) = atan2(sin theta, cos theta - k sin theta), strictly increasing in
    theta, so each wheel alone is satisfied at one theta_i = atan2(l sin phi_i,
    l cos phi_i + y_i sin phi_i); the minimiser normally lies between theta_left and
    theta_right (Brent's method on the derivative), checked against a global grid search over
    one period (slip angles are taken mod pi, so extreme geometries can put it elsewhere).
    For Ackermann angles the two coincide and every slip angle is zero (to rounding).
    """
    wheelbase = _positive("wheelbase", wheelbase)
    track = _nonnegative("track", track)
    left = _finite("left", left)
    right = _finite("right", right)
    for name, a in (("left", left), ("right", right)):
        if abs(a) >= math.pi:
            raise ValueError(f"{name} must lie in (-pi, pi), got {a!r}")
    l, h = wheelbase, 0.5 * track
    wheels = ((h, left), (-h, right))
    ks = [y / l for y, _ in wheels]
    # zero-slip centre-wheel angle of each front wheel alone, as a line angle in (-pi/2, pi/2]
    th = [
        _wrap_half(math.atan2(l * math.sin(a), l * math.cos(a) + y * math.sin(a)))
        for y, a in wheels
    ]
    t_l = th[0]
    t_r = t_l + _wrap_half(th[1] - t_l)  # the nearer representative (mod pi)

    def alpha(theta: float, i: int, t_i: float) -> float:
        return _gamma(theta, ks[i]) - _gamma(t_i, ks[i])

    def dcost(theta: float) -> float:
        total = 0.0
        for i, t_i in ((0, t_l), (1, t_r)):
            s, c = math.sin(theta), math.cos(theta)
            dg = 1.0 / ((c - ks[i] * s) ** 2 + s * s)
            total += alpha(theta, i, t_i) * dg
        return total

    lo, hi = min(t_l, t_r), max(t_l, t_r)
    if hi - lo < 1e-15:
        theta = 0.5 * (lo + hi)
    else:
        theta = _best_theta(lo, hi, ks, (left, right), (t_l, t_r), dcost)
    theta = _wrap_half(theta)
    # side-slip angles, velocity direction minus wheel heading, as lines.  The rear wheels at
    # (0, +-d/2) move along (cos theta -+ (d/2l) sin theta, 0): parallel to their heading.
    slips = [0.0, 0.0] + [_wrap_half(_gamma(theta, y / l) - a) for y, a in wheels]
    s = math.sin(theta)
    if abs(s) < NO_ICR_SIN:
        radius = None
        icr = None
        dists = None
    else:
        radius = l * math.cos(theta) / s
        icr = (0.0, radius)
        d0, d1 = (abs(-l * math.cos(a) + (radius - y) * math.sin(a)) for y, a in wheels)
        dists = (d0, d1)
    # where the front axle lines cross the rear axle line x = 0: y = y_i + l cot(phi_i)
    sl, sr = math.sin(left), math.sin(right)
    if sl == 0.0 and sr == 0.0:
        gap: float | None = 0.0
    elif sl == 0.0 or sr == 0.0:
        gap = None
    else:
        # (h + l cot L) - (-h + l cot R) = 2h + l sin(R - L) / (sin L sin R): no cancellation of
        # two huge cotangents at tiny angles (divide one factor at a time: no underflow to 0)
        g = abs(2.0 * h + l * (math.sin(right - left) / sl) / sr)
        gap = g if math.isfinite(g) else None
    return AxleMismatch(
        equivalent_steer=theta,
        radius=radius,
        icr=icr,
        slip_angles=(slips[0], slips[1], slips[2], slips[3]),
        line_distances=dists,
        steer_gap=_wrap_half(th[0] - th[1]),
        rear_axle_gap=gap,
    )


def car_step(
    state: Sequence[float], v: float, steer: float, wheelbase: float, dt: float
) -> tuple[float, float, float]:
    """Exact pose step of an Ackermann car, bicycle-equivalent at the rear-axle midpoint.

    state = (x, y, psi) of the rear-axle midpoint; v its speed [m/s]; steer the virtual
    centre-wheel angle in (-pi/2, pi/2) held constant over dt; yaw rate psidot =
    v tan(steer) / l (slides 12 and 14), so the midpoint moves on an exact arc (straight line
    for steer = 0).  Returns the new (x, y, psi).
    """
    x, y, psi = state
    x, y, psi = _finite("x", x), _finite("y", y), _finite("psi", psi)
    v = _finite("v", v)
    steer = _steer("steer", steer)
    wheelbase = _positive("wheelbase", wheelbase)
    dt = _nonnegative("dt", dt)
    return _arc(x, y, psi, v, v * math.tan(steer) / wheelbase, dt)


# --------------------------------------------------------------------------- 5. truck-trailer
@dataclass(frozen=True)
class TrailerParams:
    """Tractor with one trailer (slide 14, multi-axle vehicles).

    ``wheelbase`` l > 0: tractor rear axle to front axle [m].  ``hitch_offset`` a: hitch
    position measured BACKWARDS from the tractor's rear axle (a > 0 behind it, a = 0 on the
    axle, a < 0 ahead of it) [m].  ``trailer_length`` L_t > 0: hitch to trailer axle [m].
    """

    wheelbase: float
    hitch_offset: float
    trailer_length: float

    def __post_init__(self) -> None:
        _positive("wheelbase", self.wheelbase)
        _finite("hitch_offset", self.hitch_offset)
        _positive("trailer_length", self.trailer_length)


def _trailer_f(psi0: float, psi1: float, v: float, yaw0: float, a: float, lt: float):
    th = psi0 - psi1
    return (
        v * math.cos(psi0),
        v * math.sin(psi0),
        yaw0,
        (v * math.sin(th) - a * yaw0 * math.cos(th)) / lt,
    )


def _check_trailer(state, v, phi) -> tuple[float, float, float, float]:
    if len(state) != 4:
        raise ValueError(f"state must be (x0, y0, psi0, psi1), got length {len(state)}")
    x0, y0, psi0, psi1 = (
        _finite(f"state.{n}", s) for n, s in zip(("x0", "y0", "psi0", "psi1"), state, strict=True)
    )
    _finite("v", v)
    _steer("phi", phi)
    return x0, y0, psi0, psi1


def trailer_rates(
    state: Sequence[float], v: float, phi: float, params: TrailerParams
) -> tuple[float, float, float, float]:
    """Kinematic tractor-trailer rates (slide 14's multi-axle vehicle).

    state = (x0, y0, psi0, psi1): tractor rear-axle midpoint and heading, trailer heading.
    Inputs: v the tractor rear-axle speed [m/s], phi the (bicycle-equivalent) steering angle
    in (-pi/2, pi/2).  With e_i = (cos psi_i, sin psi_i), n_i = (-sin psi_i, cos psi_i):
    psidot0 = v tan(phi) / l; the hitch H = P0 - a e0 moves at v e0 - a psidot0 n0; the
    trailer axle P1 = H - L_t e1 must not slip sideways, (dP1/dt) . n1 = 0, which with
    dP1/dt = dH/dt - L_t psidot1 n1, e0 . n1 = sin(theta1), n0 . n1 = cos(theta1) gives

        psidot1 = (v sin(theta1) - a psidot0 cos(theta1)) / L_t,  theta1 = psi0 - psi1.
    """
    _, _, psi0, psi1 = _check_trailer(state, v, phi)
    yaw0 = v * math.tan(phi) / params.wheelbase
    return _trailer_f(psi0, psi1, float(v), yaw0, params.hitch_offset, params.trailer_length)


def trailer_step(
    state: Sequence[float], v: float, phi: float, params: TrailerParams, dt: float
) -> tuple[float, float, float, float]:
    """One RK4 step of :func:`trailer_rates` with v and phi constant over dt >= 0.

    The tractor part is integrated exactly (an arc); the trailer heading with classical RK4
    (psi0 is known in closed form inside the step).  Returns the new (x0, y0, psi0, psi1).
    """
    x0, y0, psi0, psi1 = _check_trailer(state, v, phi)
    return _trailer_step(x0, y0, psi0, psi1, float(v), phi, params, _nonnegative("dt", dt))


def _trailer_step(x0, y0, psi0, psi1, v, phi, params, dt) -> tuple[float, float, float, float]:
    """:func:`trailer_step` on values already checked (a loop checks once)."""
    a, lt = params.hitch_offset, params.trailer_length
    yaw0 = v * math.tan(phi) / params.wheelbase
    x_new, y_new, psi0_new = _arc(x0, y0, psi0, v, yaw0, dt)

    def g(p0: float, p1: float) -> float:
        th = p0 - p1
        return (v * math.sin(th) - a * yaw0 * math.cos(th)) / lt

    p_mid = psi0 + 0.5 * dt * yaw0
    k1 = g(psi0, psi1)
    k2 = g(p_mid, psi1 + 0.5 * dt * k1)
    k3 = g(p_mid, psi1 + 0.5 * dt * k2)
    k4 = g(psi0_new, psi1 + dt * k3)
    return x_new, y_new, psi0_new, psi1 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def hitch_position(state: Sequence[float], params: TrailerParams) -> tuple[float, float]:
    """World position of the hitch, H = P0 - a (cos psi0, sin psi0) [m]."""
    if len(state) != 4:
        raise ValueError(f"state must be (x0, y0, psi0, psi1), got length {len(state)}")
    x0, y0, psi0 = (
        _finite(f"state.{n}", s) for n, s in zip(("x0", "y0", "psi0"), state[:3], strict=True)
    )
    a = params.hitch_offset
    return x0 - a * math.cos(psi0), y0 - a * math.sin(psi0)


def trailer_axle_position(state: Sequence[float], params: TrailerParams) -> tuple[float, float]:
    """World position of the trailer axle midpoint, P1 = H - L_t (cos psi1, sin psi1) [m]."""
    hx, hy = hitch_position(state, params)
    psi1 = _finite("psi1", state[3])
    lt = params.trailer_length
    return hx - lt * math.cos(psi1), hy - lt * math.sin(psi1)


def hitch_angle(state: Sequence[float]) -> float:
    """Hitch angle theta1 = psi0 - psi1 wrapped to (-pi, pi] [rad] (positive: tractor turned
    left of the trailer)."""
    th = _finite("psi0", state[2]) - _finite("psi1", state[3])
    return math.atan2(math.sin(th), math.cos(th))


def trailer_path(
    state: Sequence[float],
    v: float,
    steer: Callable[[float], float],
    params: TrailerParams,
    dt: float,
    n: int,
    max_hitch: float = math.pi / 2,
) -> np.ndarray:
    """Where the rig goes: up to ``n`` steps of :func:`trailer_step` from ``state`` at speed v
    with the steering ``steer(s)`` (s = time since now [s], held over each step), stopping
    before |theta1| reaches ``max_hitch`` (the trailer would hit the tractor).  Returns rows
    (x0, y0, x1, y1): the tractor's rear-axle midpoint and the trailer axle
    P1 = P0 - a e0 - L_t e1 (:func:`trailer_axle_position`), the first row for ``state``."""
    rows = [_check_trailer(state, v, steer(0.0))]
    v, dt = float(v), _positive("dt", dt)
    for k in range(n):
        new = _trailer_step(*rows[-1], v, _steer("phi", steer(k * dt)), params, dt)
        if abs(math.remainder(new[2] - new[3], 2.0 * math.pi)) >= max_hitch:
            break
        rows.append(new)
    x0, y0, psi0, psi1 = np.array(rows).T
    a, lt = params.hitch_offset, params.trailer_length
    x1 = x0 - a * np.cos(psi0) - lt * np.cos(psi1)
    return np.column_stack([x0, y0, x1, y0 - a * np.sin(psi0) - lt * np.sin(psi1)])


@dataclass(frozen=True)
class TrailerWrongWay:
    """Initial wrong-way (non-minimum-phase) motion of the trailer axle after a steering step.

    ``size``: the largest lateral displacement opposite to the steering direction before the
    axle crosses back [m] (>= 0); ``duration``: time the displacement stays on the wrong side
    [s]; ``time_of_extreme``: when the wrong-way displacement peaks (the axle moves the wrong
    way until then) [s]; ``distance``: tractor distance travelled during ``duration`` [m].
    All 0 when there is no wrong-way motion.  Unpacks as ``size, duration``.
    """

    size: float
    duration: float
    time_of_extreme: float
    distance: float

    def __iter__(self) -> Iterator[float]:
        return iter((self.size, self.duration))


def trailer_wrong_way(
    v: float,
    phi: float,
    params: TrailerParams,
    *,
    dt: float | None = None,
    max_distance: float | None = None,
) -> TrailerWrongWay:
    """Measure the non-minimum-phase effect of slide 14 by simulation.

    Start straight (tractor and trailer aligned along the X axis, theta1 = 0) and apply a
    steering step phi != 0 at constant forward speed v > 0.  The trailer axle's lateral
    displacement Y1(t) in the initial heading frame, signed so that positive is the steering
    direction, first goes the WRONG way for a > 0: initially psidot1 = -a psidot0 / L_t, so
    the trailer yaws opposite to the tractor and Y1 ~ -a psidot0 v t^2 / (2 L_t) < 0.  For
    a = 0, Y1 ~ +v^2 psidot0 t^3 / (6 L_t); for a < 0 it starts positive; both give 0.
    Integrated with :func:`trailer_step` (default dt: a 200th of the shortest of l, L_t, |a|,
    |R| travelled at v); the zero crossing is located by linear interpolation.  The sign of
    Y1 counts only once |Y1| exceeds the rounding level of its terms, so even a tiny a > 0
    (wrong-way depth ~ 2 a^3 tan(phi) / (3 l L_t), after 3a of travel) is detected.  Gives up
    (RuntimeError) if no crossing within ``max_distance`` (default 2 pi |R| + 50 (l + L_t +
    |a|)) of travel.
    """
    v = _positive("v", v)
    phi = _steer("phi", phi)
    if phi == 0.0:
        raise ValueError("phi must be non-zero (a steering step), got 0.0")
    sgn = 1.0 if phi > 0.0 else -1.0
    l, a, lt = params.wheelbase, params.hitch_offset, params.trailer_length
    radius = l / math.tan(abs(phi))
    # |a| sets the time scale only when a > 0 (the dip lasts ~3a of travel); for a <= 0 the
    # first excursion is the right way and shows on the scale of l, L_t, R
    lengths = [l, lt, radius] + ([a] if a > 0.0 else [])
    if 0.0 < a < 1e-6 * min(l, lt):
        # a hitch a hair behind the axle: the dip (depth ~ a^3) lasts ~3a of travel
        return _wrong_way_linear(v, math.tan(abs(phi)) / l, a, lt)
    if dt is None:
        dt = min(lengths) / 200.0 / v
        if not math.isfinite(dt):
            raise ValueError(f"v = {v!r} m/s is too small to time the wrong-way motion")
    dt = _positive("dt", dt)
    if max_distance is None:
        max_distance = 2.0 * math.pi * radius + 50.0 * (l + lt + abs(a))
    max_distance = _positive("max_distance", max_distance)
    n_steps = max_distance / (v * dt)
    if a > 0.0 and n_steps > _WRONG_WAY_MAX_STEPS:
        # a steering step so small that the first crossing lies kilometres ahead: simulating
        # would take millions of steps. Use the small-angle closed form instead (same model,
        # linearised in kappa = tan(phi)/l).
        return _wrong_way_linear(v, math.tan(abs(phi)) / l, a, lt)
    state = (0.0, 0.0, 0.0, 0.0)
    y_prev = t = y_min = t_min = 0.0
    wrong = False
    n_max = int(math.ceil(n_steps))
    for _ in range(n_max):
        state = trailer_step(state, v, phi, params, dt)
        t += dt
        _, y0, psi0, psi1 = state
        ta, tb = a * math.sin(psi0), lt * math.sin(psi1)
        y1 = sgn * (y0 - ta - tb)  # lateral position of the trailer axle, P1 = P0 - a e0 - L_t e1
        # rounding level of that sum: below it the sign of y1 is not known
        tol = 64.0 * _EPS * (abs(y0) + abs(ta) + abs(tb))
        if not wrong:
            if y1 > tol:  # first excursion is the right way: no wrong-way motion
                return TrailerWrongWay(0.0, 0.0, 0.0, 0.0)
            wrong = y1 < -tol
        if y1 < y_min:
            y_min, t_min = y1, t
        if wrong and y1 >= 0.0:
            t_cross = t - dt * y1 / (y1 - y_prev)
            if not math.isfinite(v * t_cross):
                raise ValueError(f"v = {v!r} m/s is too small to time the wrong-way motion")
            return TrailerWrongWay(-y_min, t_cross, t_min, v * t_cross)
        y_prev = y1
    raise RuntimeError("trailer_wrong_way: no crossing found within max_distance")


_WRONG_WAY_MAX_STEPS = 200_000


def _wrong_way_linear(v: float, kappa: float, a: float, lt: float) -> TrailerWrongWay:
    """Small-steering closed form of the wrong-way dip (a > 0), in tractor distance s:

        Y1(s) / kappa = s^2/2 - (a + L_t) s + L_t (L_t + a) (1 - exp(-s/L_t)),

    which near s = 0 is -a s^2/(2 L_t) + (L_t + a) s^3/(6 L_t^2): the dip is deepest at
    s* = 2 a L_t/(L_t + a) with depth (2/3) kappa a^3 L_t/(L_t + a)^2 and crosses back at
    s_c = 3 a L_t/(L_t + a) when a << L_t; otherwise both are found from the full form.
    """
    if a < 1e-3 * lt:
        s_min = 2.0 * a * lt / (lt + a)
        s_cross = 3.0 * a * lt / (lt + a)
        depth = (2.0 / 3.0) * kappa * a**3 * lt / (lt + a) ** 2
    else:

        def g(s: float) -> float:
            return 0.5 * s * s - (a + lt) * s - lt * (lt + a) * math.expm1(-s / lt)

        def dg(s: float) -> float:
            return s - (a + lt) + (lt + a) * math.exp(-s / lt)

        hi = 10.0 * (a + lt)
        s_cross = brentq(g, 1e-9 * lt, hi)
        s_min = brentq(dg, 1e-9 * lt, s_cross)
        depth = -kappa * g(s_min)
    if not math.isfinite(s_cross / v):
        raise ValueError(f"v = {v!r} m/s is too small to time the wrong-way motion")
    return TrailerWrongWay(max(depth, 0.0), s_cross / v, s_min / v, s_cross)


def jackknife_angle(params: TrailerParams, max_steer: float) -> float | None:
    """Jackknife hitch angle for reversing with steering limited to |phi| <= max_steer [rad].

    From :func:`trailer_rates`, thetadot1 = psidot0 - psidot1
    = (v / L_t) [k (L_t + a cos theta) - sin theta] with k = tan(phi) / l.  Reversing (v < 0)
    reduces theta > 0 only if sin theta - a k cos theta < L_t k; the best the driver can do is
    k = tan(max_steer) / l.  Writing sin theta - a k cos theta = sqrt(1 + a^2 k^2)
    sin(theta - atan(a k)), the limit is

        theta_jk = atan(a k) + asin(L_t k / sqrt(1 + a^2 k^2)),

    beyond which (up to pi - asin(...) + atan(a k)) no admissible steering stops theta from
    growing.  (For a = 0: sin theta_jk = L_t tan(max_steer) / l, the steady-turn hitch angle.)
    Returns None when L_t k >= sqrt(1 + a^2 k^2): the steering is strong enough to recover
    from any hitch angle.  Symmetric: the limit for theta < 0 is -theta_jk.
    max_steer in (0, pi/2).
    """
    m = _steer("max_steer", max_steer)
    if m <= 0.0:
        raise ValueError(f"max_steer must be > 0, got {max_steer!r}")
    k = math.tan(m) / params.wheelbase
    a, lt = params.hitch_offset, params.trailer_length
    q = lt * k / math.sqrt(1.0 + a * a * k * k)
    if q >= 1.0:
        return None
    return math.atan(a * k) + math.asin(q)
