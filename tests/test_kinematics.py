"""Tests of wmr_lab.physics.kinematics (slides 10-14) against independent derivations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from wmr_lab.physics import kinematics as km
from wmr_lab.physics.kinematics import TrailerParams

HP = math.pi / 2
FAST = settings(max_examples=80, deadline=None)


def perp_to_line(vel, point, centre) -> float:
    """|cos| of the angle between a velocity and the line from the centre to the point."""
    vel, r = np.asarray(vel, float), np.asarray(point, float) - np.asarray(centre, float)
    return abs(vel @ r) / (np.linalg.norm(vel) * np.linalg.norm(r))


def line_intersection(p1, d1, p2, d2):
    """Intersection of p1 + s d1 and p2 + t d2 (a generic 2x2 solve)."""
    a = np.column_stack([d1, -np.asarray(d2, float)])
    s, _ = np.linalg.solve(a, np.asarray(p2, float) - np.asarray(p1, float))
    return np.asarray(p1, float) + s * np.asarray(d1, float)


# --------------------------------------------------------------------------- rolling disk
def test_disk_constraint_on_integrated_path_by_numerical_differentiation():
    # v, omega held over each 1 ms step but varying smoothly; the sampled path is
    # differentiated numerically (central differences, O(h^2))
    state = (0.7, -1.3, 0.4)
    h = 1e-3
    path = [state]
    for k in range(3000):
        v = 1.7 + 0.8 * math.sin(0.002 * k)
        omega = 1.4 * math.sin(0.003 * k + 0.5)
        state = km.disk_step(state, v, omega, h)
        path.append(state)
    p = np.array(path)
    xdot = (p[2:, 0] - p[:-2, 0]) / (2 * h)
    ydot = (p[2:, 1] - p[:-2, 1]) / (2 * h)
    res = km.disk_constraint(xdot, ydot, p[1:-1, 2])
    assert np.max(np.abs(res)) < 1e-5
    # a side-slipping path violates it by its lateral speed: translate sideways at 0.3 m/s
    res_bad = km.disk_constraint(
        xdot - 0.3 * np.sin(p[1:-1, 2]), ydot + 0.3 * np.cos(p[1:-1, 2]), p[1:-1, 2]
    )
    assert np.allclose(res_bad, -0.3, atol=1e-5)


def test_disk_step_is_an_exact_arc():
    x0, y0, phi0, v, omega, dt = 1.2, -0.4, 2.1, 1.9, 0.65, 3.7
    cx, cy = x0 - v / omega * math.sin(phi0), y0 + v / omega * math.cos(phi0)  # circle centre
    x, y, phi = km.disk_step((x0, y0, phi0), v, omega, dt)
    assert math.hypot(x - cx, y - cy) == pytest.approx(abs(v / omega), rel=1e-13)
    assert phi == pytest.approx(phi0 + omega * dt)
    # the position angle about the centre advanced by omega dt
    a0 = math.atan2(y0 - cy, x0 - cx)
    a1 = math.atan2(y - cy, x - cx)
    assert math.remainder(a1 - a0 - omega * dt, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    # one big step equals many small ones (exactness)
    s = (x0, y0, phi0)
    for _ in range(100):
        s = km.disk_step(s, v, omega, dt / 100)
    assert np.allclose(s, (x, y, phi), atol=1e-12)


def test_disk_step_straight_limit_has_no_blow_up():
    x0, y0, phi0, v, dt = 0.3, 0.2, -0.7, 2.5, 1.6
    straight = (x0 + v * dt * math.cos(phi0), y0 + v * dt * math.sin(phi0), phi0)
    assert np.allclose(km.disk_step((x0, y0, phi0), v, 0.0, dt), straight, atol=1e-15)
    for omega in (1e-6, 1e-9, -1e-12):
        assert np.allclose(km.disk_step((x0, y0, phi0), v, omega, dt), straight, atol=1e-5)
    assert km.disk_rates(0.5, 2.0, 0.3) == pytest.approx(
        (2 * math.cos(0.5), 2 * math.sin(0.5), 0.3)
    )


# --------------------------------------------------------------------------- bicycle
BIKE_CASES = [
    ((1.3, -0.8, 0.7, 0.35), 2.4, 1.05),
    ((-2.0, 4.0, -2.2, -0.6), 1.1, 0.8),  # right turn
    ((0.0, 0.0, 3.0, 1.55), 3.2, 0.6),  # near the left limit
    ((5.0, 1.0, -0.3, -1.5), 0.9, 2.0),  # near the right limit
    ((0.4, 0.1, 1.0, 1e-4), 2.7, 1.0),  # nearly straight
]


@pytest.mark.parametrize(("state", "wheelbase", "v_f"), BIKE_CASES)
def test_bicycle_wheel_velocities_perpendicular_to_icr_lines(state, wheelbase, v_f):
    x, y, psi, phi = state
    xd, yd, psid, _ = km.bicycle_rates(state, v_f, 0.37, wheelbase)
    rear_vel = (xd, yd)
    front = (x + wheelbase * math.cos(psi), y + wheelbase * math.sin(psi))
    # front contact velocity: time derivative of the front position
    front_vel = (xd - wheelbase * math.sin(psi) * psid, yd + wheelbase * math.cos(psi) * psid)
    icr = km.bicycle_icr(x, y, psi, phi, wheelbase)
    assert icr is not None
    assert perp_to_line(rear_vel, (x, y), icr) < 1e-9
    assert perp_to_line(front_vel, front, icr) < 1e-9
    # the front velocity points along the front wheel (psi + phi) with speed v_f
    assert math.hypot(*front_vel) == pytest.approx(abs(v_f), rel=1e-12)
    assert math.atan2(front_vel[1], front_vel[0]) == pytest.approx(
        math.atan2(math.sin(psi + phi), math.cos(psi + phi)), abs=1e-9
    )
    # the ICR is where the two axle lines meet
    meet = line_intersection(
        (x, y), (-math.sin(psi), math.cos(psi)), front, (-math.sin(psi + phi), math.cos(psi + phi))
    )
    assert np.allclose(meet, icr, rtol=1e-8, atol=1e-9)
    # signed radius: positive = centre to the left of the heading
    r = km.bicycle_turning_radius(phi, wheelbase)
    assert abs(r) == pytest.approx(math.hypot(icr[0] - x, icr[1] - y), rel=1e-12)
    left = -math.sin(psi) * (icr[0] - x) + math.cos(psi) * (icr[1] - y)
    assert math.copysign(1, r) == math.copysign(1, left) == math.copysign(1, phi)


def test_bicycle_icr_none_straight_and_rear_contact_at_limit():
    assert km.bicycle_icr(1.0, 2.0, 0.3, 0.0, 1.5) is None
    assert km.bicycle_turning_radius(0.0, 1.5) is None
    assert km.bicycle_turning_radius(-0.0, 1.5) is None
    x, y = km.bicycle_icr(1.0, 2.0, 0.3, HP - 1e-12, 1.5)
    assert math.hypot(x - 1.0, y - 2.0) < 1e-11
    assert km.bicycle_turning_radius(-(HP - 1e-9), 1.5) == pytest.approx(0.0, abs=1e-8)
    assert km.bicycle_turning_radius(0.3, 2.0) == pytest.approx(2.0 / math.tan(0.3))


def test_bicycle_constraints_values():
    state = (0.5, -1.0, 0.9, -0.45)
    l, v_f = 1.35, 2.2
    rates = km.bicycle_rates(state, v_f, 0.2, l)
    rear, front = km.bicycle_constraints(state, rates, l)
    assert abs(rear) < 1e-14 and abs(front) < 1e-14
    # add a lateral body velocity u: the rear contact's side slip is -u (residual = v . (sin, -cos))
    u = 0.31
    psi = state[2]
    bad = (rates[0] - u * math.sin(psi), rates[1] + u * math.cos(psi), rates[2])
    rear, front = km.bicycle_constraints(state, bad, l)
    assert rear == pytest.approx(-u)
    assert front == pytest.approx(-u * math.cos(state[3]))


def _bike_reference(state, v_f, omega, l, t_end):
    def f(_t, s):
        _, _, psi, phi = s
        return [
            v_f * math.cos(psi) * math.cos(phi),
            v_f * math.sin(psi) * math.cos(phi),
            v_f * math.sin(phi) / l,
            omega,
        ]

    sol = solve_ivp(f, (0, t_end), state, method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1]


def _integrate(state, v_f, omega, l, t_end, n, method):
    for _ in range(n):
        state = km.bicycle_step(state, v_f, omega, l, t_end / n, method)
    return np.array(state)


def test_bicycle_rk4_fourth_order_and_euler_first_order():
    s0, v_f, omega, l, t_end = (0.2, -0.5, 0.4, -0.3), 2.3, 0.45, 1.15, 3.0
    ref = _bike_reference(s0, v_f, omega, l, t_end)
    e = [np.linalg.norm(_integrate(s0, v_f, omega, l, t_end, n, "rk4") - ref) for n in (20, 40, 80)]
    assert 13.0 < e[0] / e[1] < 19.0 and 13.0 < e[1] / e[2] < 19.0
    e = [np.linalg.norm(_integrate(s0, v_f, omega, l, t_end, n, "euler") - ref) for n in (400, 800)]
    assert 1.8 < e[0] / e[1] < 2.2


def test_bicycle_heading_closed_form_and_constant_steer_circle():
    s0, v_f, omega, l = (0.0, 0.0, 0.3, 0.2), 1.8, 0.25, 0.9
    t = 2.0
    s = _integrate(s0, v_f, omega, l, t, 200, "rk4")
    psi_exact = s0[2] - v_f / (l * omega) * (math.cos(s0[3] + omega * t) - math.cos(s0[3]))
    assert s[2] == pytest.approx(psi_exact, abs=1e-9)
    # constant steering: the rear contact stays on the circle about the (fixed) ICR
    s0 = (1.0, 2.0, -0.4, -0.5)
    c = km.bicycle_icr(*s0, l)
    r = abs(km.bicycle_turning_radius(s0[3], l))
    s = s0
    for _ in range(300):
        s = km.bicycle_step(s, v_f, 0.0, l, 0.02)
        assert math.hypot(s[0] - c[0], s[1] - c[1]) == pytest.approx(r, rel=1e-8)


def test_bicycle_batch_matches_scalar():
    rng = np.random.default_rng(3)
    n = 50
    states = np.column_stack(
        [rng.normal(size=n), rng.normal(size=n), rng.uniform(-3, 3, n), rng.uniform(-1.4, 1.4, n)]
    )
    v_f, om, wb = rng.uniform(-3, 3, n), rng.uniform(-1, 1, n), rng.uniform(0.3, 3, n)
    before = states.copy()
    for method in ("rk4", "euler"):
        out = km.bicycle_step_batch(states, v_f, om, wb, 0.07, method)
        ref = np.array(
            [
                km.bicycle_step(tuple(s), a, b, c, 0.07, method)
                for s, a, b, c in zip(states, v_f, om, wb, strict=True)
            ]
        )
        assert np.allclose(out, ref, rtol=0, atol=1e-13)
    assert np.array_equal(states, before)
    out = km.bicycle_step_batch(states, 1.5, 0.1, 2.0, 0.05)
    assert out.shape == (n, 4)
    with pytest.raises(ValueError, match="wheelbase"):
        km.bicycle_step_batch(states, v_f, om, np.where(wb > 1, wb, 0.0), 0.1)
    with pytest.raises(ValueError, match="states"):
        km.bicycle_step_batch(states[:, :3], v_f, om, wb, 0.1)
    with pytest.raises(ValueError, match="omega"):
        km.bicycle_step_batch(states, v_f, om[:3], wb, 0.1)


# --------------------------------------------------------------------------- tricycle
def _tricycle_velocities(w, phi, l, d):
    """Each contact's velocity vector from its returned rolling speed and heading."""
    pts = {"left": (0.0, d / 2), "right": (0.0, -d / 2), "front": (l, 0.0)}
    vel = {
        "left": (w.v_left, 0.0),
        "right": (w.v_right, 0.0),
        "front": (w.v_front * math.cos(phi), w.v_front * math.sin(phi)),
    }
    return pts, vel


@pytest.mark.parametrize(
    ("v", "phi", "l", "d", "radii"),
    [
        (2.0, 0.4, 1.2, 0.8, (0.2, 0.25, 0.3)),
        (-1.3, -0.7, 0.9, 0.65, (0.15, 0.15, 0.2)),
        (0.8, 1.3, 1.0, 1.1, (0.3, 0.1, 0.12)),  # ICR between the rear wheels
    ],
)
def test_tricycle_single_icr(v, phi, l, d, radii):
    w = km.tricycle_wheel_speeds(v, phi, l, d, radii)
    pts, vel = _tricycle_velocities(w, phi, l, d)
    # rigid body: relative velocities are perpendicular to the relative positions
    names = list(pts)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            dv = np.subtract(vel[a], vel[b])
            dp = np.subtract(pts[a], pts[b])
            assert abs(dv @ dp) < 1e-12
    # the rear-axle midpoint (midway between the rear wheels) moves at v
    assert (w.v_left + w.v_right) / 2 == pytest.approx(v)
    # ICR: intersection of the front axle line and the rear axle line
    c = line_intersection((l, 0.0), (-math.sin(phi), math.cos(phi)), (0.0, 0.0), (0.0, 1.0))
    assert np.allclose(w.icr, c, atol=1e-12)
    for n in names:
        assert perp_to_line(vel[n], pts[n], c) < 1e-12
    # yaw rate: speed / distance to the ICR, for every wheel
    for n in names:
        dist = math.hypot(*np.subtract(pts[n], c))
        assert abs(w.yaw_rate) * dist == pytest.approx(math.hypot(*vel[n]), rel=1e-12)
    assert (w.rate_front, w.rate_left, w.rate_right) == pytest.approx(
        (w.v_front / radii[0], w.v_left / radii[1], w.v_right / radii[2])
    )
    if phi > 1.2:
        assert w.v_left < 0.0  # the inner rear wheel rolls backwards


def test_tricycle_straight_has_no_icr_and_equal_speeds():
    w = km.tricycle_wheel_speeds(1.5, 0.0, 1.0, 0.7, (0.2, 0.3, 0.3))
    assert w.icr is None and w.radius is None and w.yaw_rate == 0.0
    assert w.v_left == w.v_right == w.v_front == 1.5


def test_tricycle_detune_gives_expected_slip():
    v, phi, l, d, radii = 2.0, 0.4, 1.2, 0.8, (0.2, 0.25, 0.3)
    w = km.tricycle_wheel_speeds(v, phi, l, d, radii)
    # right wheel contact speed by geometry: yaw rate times the distance to the ICR
    R = l / math.tan(phi)
    v_contact = v / R * (R + d / 2)
    s = km.tricycle_slip(v, phi, l, d, radii, 0.1)
    assert s.contact_speed == pytest.approx(v_contact)
    assert s.rate_commanded == pytest.approx(1.1 * v_contact / 0.3)
    assert s.slip_speed == pytest.approx(0.1 * v_contact)
    assert s.slip_ratio == pytest.approx(0.1 / 1.1)
    assert s.wheels == w and s.slipping == "right" and "left" in s.rolling
    s = km.tricycle_slip(v, phi, l, d, radii, -0.25)
    assert s.slip_ratio == pytest.approx(-0.25) and s.slip_speed == pytest.approx(-0.25 * v_contact)
    # locked wheel: skidding, lambda = -1, slip speed = -contact speed
    s = km.tricycle_slip(v, phi, l, d, radii, right_rate=0.0)
    assert s.slip_ratio == -1.0 and s.slip_speed == pytest.approx(-v_contact)
    # reverse: a 10 % faster wheel (more negative) gives a negative ratio (sign(r th - v))
    s = km.tricycle_slip(-v, phi, l, d, radii, 0.1)
    assert s.slip_ratio == pytest.approx(-0.1 / 1.1) and s.slip_speed == pytest.approx(
        -0.1 * v_contact
    )
    # no detune: no slip, and the rear wheels imply the same ICR as the front wheel
    s = km.tricycle_slip(v, phi, l, d, radii, 0.0)
    assert s.slip_speed == 0.0 and s.slip_ratio == 0.0
    assert s.rear_radius == pytest.approx(R)
    # detuned: the rear wheels alone would ask for another centre
    s = km.tricycle_slip(v, phi, l, d, radii, 0.1)
    v_r = 1.1 * v_contact
    v_l = v / R * (R - d / 2)
    assert s.rear_radius == pytest.approx(d / 2 * (v_r + v_l) / (v_r - v_l))


# --------------------------------------------------------------------------- Ackermann car
ACK_CASES = [
    (2.7, 1.55, 0.35),
    (2.7, 1.55, -0.35),
    (1.1, 0.9, 1.5),  # near the limit: inner wheel past 90 deg
    (1.1, 0.9, -1.5),
    (4.2, 2.0, 0.02),
    (0.6, 0.45, -1.2),
]


def _front_wheels(l, d, steer):
    inner, outer = km.ackermann_angles(l, d, steer)
    left, right = (inner, outer) if steer > 0 else (outer, inner)
    return ((l, d / 2), left), ((l, -d / 2), right)


@pytest.mark.parametrize(("l", "d", "steer"), ACK_CASES)
def test_ackermann_axle_lines_meet_at_icr(l, d, steer):
    inner, outer = km.ackermann_angles(l, d, steer)
    assert math.copysign(1, inner) == math.copysign(1, outer) == math.copysign(1, steer)
    assert abs(inner) > abs(steer) > abs(outer)
    icr = (0.0, l / math.tan(steer))  # rear-axle midpoint radius R = l cot(steer)
    (pl, al), (pr, ar) = _front_wheels(l, d, steer)
    meet = line_intersection(pl, (-math.sin(al), math.cos(al)), pr, (-math.sin(ar), math.cos(ar)))
    assert np.allclose(meet, icr, atol=1e-9 * max(1.0, abs(icr[1])))
    # cot(phi_o) - cot(phi_i) = d / l for the magnitudes
    assert 1 / math.tan(abs(outer)) - 1 / math.tan(abs(inner)) == pytest.approx(d / l, rel=1e-10)
    if abs(icr[1]) < d / 2:
        assert abs(inner) > HP


def test_ackermann_zero_and_blend():
    assert km.ackermann_angles(2.5, 1.5, 0.0) == (0.0, 0.0)
    l, d, s = 2.5, 1.5, -0.4
    inner, outer = km.ackermann_angles(l, d, s)
    assert km.steering_blend(l, d, s, 0) == (s, s)
    assert km.steering_blend(l, d, s, 100) == pytest.approx(
        (outer, inner)
    )  # right turn: left is outer
    half = km.steering_blend(l, d, s, 50)
    assert half == pytest.approx(((s + outer) / 2, (s + inner) / 2))
    with pytest.raises(ValueError, match="ackermann_percent"):
        km.steering_blend(l, d, s, 120)


@pytest.mark.parametrize(("l", "d", "steer"), ACK_CASES)
def test_axle_mismatch_zero_for_ackermann(l, d, steer):
    (_, left), (_, right) = _front_wheels(l, d, steer)
    m = km.axle_mismatch(l, d, left, right)
    assert max(abs(a) for a in m.slip_angles) < 1e-12
    assert m.equivalent_steer == pytest.approx(steer, abs=1e-12)
    assert m.radius == pytest.approx(l / math.tan(steer), rel=1e-10)
    assert max(m.line_distances) < 1e-9 * max(1.0, abs(m.radius))


def _slip_angle(point, heading, centre):
    """Angle between the wheel's rolling line and its velocity for rotation about centre,
    computed with vectors (rotation sense irrelevant: lines, not rays)."""
    r = np.subtract(point, centre)
    vel = np.array([-r[1], r[0]])
    h = np.array([math.cos(heading), math.sin(heading)])
    return math.atan((h[0] * vel[1] - h[1] * vel[0]) / (h @ vel))


@pytest.mark.parametrize(
    ("l", "d", "left", "right"),
    [(2.6, 1.5, 0.3, 0.3), (1.9, 1.2, -0.5, -0.42), (2.2, 1.6, 0.25, 0.33)],
)
def test_axle_mismatch_against_brute_force(l, d, left, right):
    m = km.axle_mismatch(l, d, left, right)
    wheels = [((0, d / 2), 0.0), ((0, -d / 2), 0.0), ((l, d / 2), left), ((l, -d / 2), right)]

    def cost(rad):
        return sum(_slip_angle(p, a, (0.0, rad)) ** 2 for p, a in wheels)

    # reference: minimise over the radius of a centre on the rear axle line
    rs = [d / 2 + l / math.tan(left), -d / 2 + l / math.tan(right)]
    ref = minimize_scalar(
        cost, bounds=(min(rs), max(rs)), method="bounded", options={"xatol": 1e-12}
    )
    assert m.radius == pytest.approx(ref.x, rel=1e-6)
    ref_slips = [_slip_angle(p, a, (0.0, ref.x)) for p, a in wheels]
    assert np.allclose(m.slip_angles, ref_slips, atol=1e-7)
    assert max(abs(a) for a in m.slip_angles[2:]) > 1e-3  # not Ackermann: the wheels scrub
    # the front axle lines cross the rear axle line at the two radii rs
    assert m.rear_axle_gap == pytest.approx(abs(rs[0] - rs[1]))


def test_axle_mismatch_pure_toe_is_straight():
    m = km.axle_mismatch(2.0, 1.4, 0.05, -0.05)
    assert m.radius is None and m.equivalent_steer == pytest.approx(0.0, abs=1e-12)
    assert m.slip_angles[2:] == pytest.approx((-0.05, 0.05))


def test_car_step_arc():
    l, steer, v, dt = 2.8, -0.3, 4.0, 1.7
    x, y, psi = km.car_step((1.0, 1.0, 0.2), v, steer, l, dt)
    c = km.bicycle_icr(1.0, 1.0, 0.2, steer, l)
    assert math.hypot(x - c[0], y - c[1]) == pytest.approx(abs(l / math.tan(steer)))
    assert psi == pytest.approx(0.2 + v * math.tan(steer) / l * dt)


# --------------------------------------------------------------------------- truck-trailer
def _trailer_path(state, v, phi, p, dt, n):
    out = [state]
    for _ in range(n):
        state = km.trailer_step(state, v, phi, p, dt)
        out.append(state)
    return out


@pytest.mark.parametrize("a", [1.2, 0.0, -0.8])
@pytest.mark.parametrize("v", [3.0, -1.5])
def test_trailer_axle_does_not_slip_sideways(a, v):
    p = TrailerParams(wheelbase=3.8, hitch_offset=a, trailer_length=5.5)
    dt = 2e-3
    path = _trailer_path((0.5, -1.0, 0.3, 0.1), v, 0.35, p, dt, 2000)
    pos = np.array([km.trailer_axle_position(s, p) for s in path])
    vel = (pos[2:] - pos[:-2]) / (2 * dt)
    psi1 = np.array([s[3] for s in path[1:-1]])
    lateral = -vel[:, 0] * np.sin(psi1) + vel[:, 1] * np.cos(psi1)
    assert np.max(np.abs(lateral)) < 1e-5 * abs(v)
    assert np.max(np.abs(np.hypot(*vel.T))) > 0.1  # and it does move
    # hitch is shared: the trailer axle is L_t behind the hitch
    h = np.array([km.hitch_position(s, p) for s in path])
    assert np.allclose(np.hypot(*(h - pos).T), 5.5)


def _linear_wrong_way(a, lt):
    """Linearised (small phi) trailer-axle lateral offset per unit curvature kappa:
    Y1 / kappa = s^2/2 - (a + L) s + L (L + a)(1 - exp(-s / L)), s the distance travelled."""

    def f(s):
        return s * s / 2 - (a + lt) * s + lt * (lt + a) * (1 - math.exp(-s / lt))

    s_cross = brentq(f, 1e-3 * a, 50 * (a + lt))
    s_min = minimize_scalar(f, bounds=(0, s_cross), method="bounded", options={"xatol": 1e-10}).x
    return s_cross, -f(s_min)


@pytest.mark.parametrize(("a", "lt", "l"), [(1.2, 5.5, 3.8), (0.35, 2.0, 1.6), (0.01, 6.0, 3.8)])
def test_trailer_wrong_way_matches_linear_theory(a, lt, l):
    p = TrailerParams(l, a, lt)
    v, phi = 2.5, 0.004
    kappa = math.tan(phi) / l
    s_cross, depth = _linear_wrong_way(a, lt)
    w = km.trailer_wrong_way(v, phi, p)
    assert w.duration * v == pytest.approx(s_cross, rel=2e-3)
    assert w.distance == pytest.approx(s_cross, rel=2e-3)
    assert w.size == pytest.approx(depth * kappa, rel=2e-3)
    size, duration = w
    assert (size, duration) == (w.size, w.duration)
    # mirror: a right step gives the same wrong-way size (to the left)
    w2 = km.trailer_wrong_way(v, -phi, p)
    assert w2.size == pytest.approx(w.size, rel=1e-9)


def test_trailer_wrong_way_large_step_and_its_absence():
    v, phi = 4.0, 0.3
    p = TrailerParams(3.8, 1.2, 5.5)
    w = km.trailer_wrong_way(v, phi, p)
    assert w.size > 0.01 and w.duration > 0.1 and 0 < w.time_of_extreme < w.duration
    # check against the raw trajectory: the axle went right by `size`, then back
    n = int(1.5 * w.duration / 1e-3)
    ys = np.array(
        [km.trailer_axle_position(s, p)[1] for s in _trailer_path((0, 0, 0, 0), v, phi, p, 1e-3, n)]
    )
    assert -ys.min() == pytest.approx(w.size, rel=1e-3)
    assert ys[-1] > 0
    for a in (0.0, -0.9):
        q = TrailerParams(3.8, a, 5.5)
        assert tuple(km.trailer_wrong_way(v, phi, q)) == (0.0, 0.0)
        ys = np.array(
            [
                km.trailer_axle_position(s, q)[1]
                for s in _trailer_path((0, 0, 0, 0), v, phi, q, 1e-3, 3000)
            ]
        )
        assert ys.min() > -1e-12 and ys.max() > 0.1


def test_jackknife_limit():
    m = 0.5
    p = TrailerParams(wheelbase=4.0, hitch_offset=0.6, trailer_length=2.5)
    th = km.jackknife_angle(p, m)
    assert th is not None and 0.2 < th < 1.2

    def theta_dot(theta, phi, v=-1.0):
        r = km.trailer_rates((0.0, 0.0, theta, 0.0), v, phi, p)
        return r[2] - r[3]

    phis = np.linspace(-m, m, 41)
    # beyond the limit no admissible steering reduces the hitch angle when reversing
    assert min(theta_dot(th + 0.02, f) for f in phis) > 0
    # just inside it, full steering still reduces it
    assert theta_dot(th - 0.02, m) < 0
    assert abs(theta_dot(th, m)) < 1e-12
    # on-axle hitch: the steady-turn relation sin(theta) = L_t tan(phi) / l
    q = TrailerParams(4.0, 0.0, 2.5)
    assert math.sin(km.jackknife_angle(q, 0.3)) == pytest.approx(2.5 * math.tan(0.3) / 4.0)
    # strong steering and a long trailer: recoverable from any hitch angle
    assert km.jackknife_angle(TrailerParams(2.0, 0.3, 6.0), 1.0) is None


# --------------------------------------------------------------------------- properties
lengths = st.floats(0.05, 20.0)
steers = st.floats(-HP + 1e-6, HP - 1e-6)
angles = st.floats(-10.0, 10.0)
speeds = st.floats(-30.0, 30.0)


@FAST
@given(x=st.floats(-100, 100), y=st.floats(-100, 100), psi=angles, phi=steers, l=lengths, v=speeds)
def test_prop_bicycle_icr(x, y, psi, phi, l, v):
    rates = km.bicycle_rates((x, y, psi, phi), v, 0.0, l)
    assert all(math.isfinite(r) for r in rates)
    rear, front = km.bicycle_constraints((x, y, psi, phi), rates, l)
    assert abs(rear) <= 1e-12 * (1 + abs(v)) and abs(front) <= 1e-12 * (1 + abs(v))
    c = km.bicycle_icr(x, y, psi, phi, l)
    if abs(math.sin(phi)) < km.NO_ICR_SIN:
        assert c is None
        return
    assert all(math.isfinite(q) for q in c)
    if abs(v) > 1e-3 and abs(math.sin(phi)) > 1e-6:
        fv = (rates[0] - l * math.sin(psi) * rates[2], rates[1] + l * math.cos(psi) * rates[2])
        front_pt = (x + l * math.cos(psi), y + l * math.sin(psi))
        assert perp_to_line(fv, front_pt, c) < 1e-6
        if math.hypot(c[0] - x, c[1] - y) > 1e-6 * l:
            assert perp_to_line(rates[:2], (x, y), c) < 1e-6


@FAST
@given(l=lengths, d=st.floats(0.0, 10.0), steer=steers)
def test_prop_ackermann(l, d, steer):
    inner, outer = km.ackermann_angles(l, d, steer)
    assert math.isfinite(inner) and math.isfinite(outer)
    assert abs(inner) < math.pi and abs(outer) < HP
    if steer == 0.0:
        assert inner == outer == 0.0
        return
    assert math.copysign(1, inner) == math.copysign(1, steer)
    # each wheel's axle line passes through the ICR (0, l cot s): distance * sin(s), no cot
    s = abs(steer)
    for y, a in ((d / 2, abs(inner)), (-d / 2, abs(outer))):
        resid = -l * math.cos(a) * math.sin(s) + (l * math.cos(s) - y * math.sin(s)) * math.sin(a)
        assert abs(resid) < 1e-9 * (l + d)
    (_, left), (_, right) = _front_wheels(l, d, steer)
    m = km.axle_mismatch(l, d, left, right)
    assert max(abs(q) for q in m.slip_angles) < 1e-9


@FAST
@given(l=lengths, d=st.floats(0.0, 10.0), left=st.floats(-3.1, 3.1), right=st.floats(-3.1, 3.1))
def test_prop_axle_mismatch_finite(l, d, left, right):
    m = km.axle_mismatch(l, d, left, right)
    vals = [m.equivalent_steer, m.steer_gap, *m.slip_angles]
    assert all(math.isfinite(q) for q in vals)
    assert all(abs(q) <= HP for q in m.slip_angles)
    assert m.slip_angles[:2] == (0.0, 0.0)

    # optimality: nudging the common centre does not reduce the squared-slip cost
    def cost(theta):
        return sum(
            km._wrap_half(km._gamma(theta, y / l) - a) ** 2
            for y, a in ((d / 2, left), (-d / 2, right))
        )

    c0 = cost(m.equivalent_steer)
    assert (
        c0 <= cost(m.equivalent_steer + 1e-4) + 1e-12
        and c0 <= cost(m.equivalent_steer - 1e-4) + 1e-12
    )


@FAST
@given(
    v=speeds,
    phi=steers,
    l=lengths,
    d=st.floats(0.0, 5.0),
    r=st.tuples(*[st.floats(0.01, 2.0)] * 3),
    det=st.floats(-3, 3),
)
def test_prop_tricycle(v, phi, l, d, r, det):
    s = km.tricycle_slip(v, phi, l, d, r, det)
    w = s.wheels
    nums = [
        w.v_left,
        w.v_right,
        w.v_front,
        w.rate_left,
        w.rate_right,
        w.rate_front,
        w.yaw_rate,
        s.slip_speed,
        s.slip_ratio,
    ]
    assert all(math.isfinite(q) for q in nums)
    assert -1.0 <= s.slip_ratio <= 1.0
    # rigid body: rear-left vs front and rear-right vs front relative velocity _|_ relative position
    for y, vr in ((d / 2, w.v_left), (-d / 2, w.v_right)):
        dv = (w.v_front * math.cos(phi) - vr, w.v_front * math.sin(phi))
        scale = (abs(w.v_front) + abs(vr)) * (l + d)
        assert abs(dv[0] * l + dv[1] * (-y)) <= 1e-9 * scale
    # r θ̇ − v = (1 + det) v_right − v_right: its rounding is relative to |v_right|, not to 1
    tol = 1e-12 * (1.0 + abs(w.v_right)) * (1.0 + abs(det)) * 8.0
    assert s.slip_speed == pytest.approx(det * w.v_right, rel=1e-9, abs=tol)


@FAST
@given(
    state=st.tuples(st.floats(-50, 50), st.floats(-50, 50), angles, angles),
    v=speeds,
    phi=steers,
    a=st.floats(-5, 5),
    lt=lengths,
    l=lengths,
    dt=st.floats(0, 0.05),
)
def test_prop_trailer_and_steps_finite(state, v, phi, a, lt, l, dt):
    p = TrailerParams(l, a, lt)
    s = state
    for _ in range(5):
        s = km.trailer_step(s, v, max(-1.4, min(1.4, phi)), p, dt)
    assert all(math.isfinite(q) for q in s)
    b = km.bicycle_step(state, v, 0.3, l, dt)
    assert all(math.isfinite(q) for q in b)
    c = km.car_step(state[:3], v, phi, l, dt)
    assert all(math.isfinite(q) for q in c)
    dk = km.disk_step(state[:3], v, 3.0 * phi, dt)
    assert all(math.isfinite(q) for q in dk)


# --------------------------------------------------------------------------- bad arguments
@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: km.bicycle_icr(0, 0, 0, 0.2, 0.0), "wheelbase"),
        (lambda: km.bicycle_icr(0, 0, 0, 0.2, -1.0), "wheelbase"),
        (lambda: km.bicycle_icr(0, 0, 0, HP, 1.0), "phi"),
        (lambda: km.bicycle_icr(0, 0, 0, -2.0, 1.0), "phi"),
        (lambda: km.bicycle_icr(float("nan"), 0, 0, 0.2, 1.0), "x"),
        (lambda: km.bicycle_turning_radius(float("nan"), 1.0), "phi"),
        (lambda: km.bicycle_step((0, 0, 0, 0), 1.0, 0.0, 0.0, 0.1), "wheelbase"),
        (lambda: km.bicycle_step((0, 0, float("nan"), 0), 1.0, 0.0, 1.0, 0.1), "psi"),
        (lambda: km.bicycle_step((0, 0, 0, 0), 1.0, float("inf"), 1.0, 0.1), "omega"),
        (lambda: km.bicycle_step((0, 0, 0, 0), 1.0, 0.0, 1.0, -0.1), "dt"),
        (lambda: km.bicycle_step((0, 0, 0, 0), 1.0, 0.0, 1.0, 0.1, "midpoint"), "method"),
        (lambda: km.bicycle_rates((0, 0, 0, 0), float("nan"), 0.0, 1.0), "v_f"),
        (lambda: km.ackermann_angles(2.0, 1.0, HP), "steer"),
        (lambda: km.ackermann_angles(2.0, 1.0, -HP - 0.1), "steer"),
        (lambda: km.ackermann_angles(0.0, 1.0, 0.2), "wheelbase"),
        (lambda: km.ackermann_angles(2.0, -1.0, 0.2), "track"),
        (lambda: km.ackermann_angles(2.0, 1.0, float("nan")), "steer"),
        (lambda: km.axle_mismatch(2.0, -1.0, 0.1, 0.1), "track"),
        (lambda: km.axle_mismatch(2.0, 1.0, float("nan"), 0.1), "left"),
        (lambda: km.tricycle_wheel_speeds(1.0, 0.2, 1.0, 0.5, (0.1, -0.1, 0.1)), "radii"),
        (lambda: km.tricycle_wheel_speeds(1.0, 0.2, 1.0, 0.5, (0.1, 0.1, 0.0)), "radii"),
        (lambda: km.tricycle_wheel_speeds(1.0, 0.2, 1.0, -0.5), "track"),
        (lambda: km.tricycle_wheel_speeds(1.0, 0.2, -1.0, 0.5), "wheelbase"),
        (lambda: km.tricycle_wheel_speeds(1.0, 1.6, 1.0, 0.5), "phi"),
        (
            lambda: km.tricycle_slip(1.0, 0.2, 1.0, 0.5, (0.1, 0.1, 0.1), float("nan")),
            "right_rate_detune",
        ),
        (lambda: km.disk_step((0, 0, 0), float("nan"), 0.0, 0.1), "v"),
        (lambda: km.disk_constraint(1.0, float("nan"), 0.0), "ydot"),
        (lambda: TrailerParams(0.0, 1.0, 5.0), "wheelbase"),
        (lambda: TrailerParams(3.0, float("nan"), 5.0), "hitch_offset"),
        (lambda: TrailerParams(3.0, 1.0, -5.0), "trailer_length"),
        (lambda: km.trailer_step((0, 0, 0, 0), 1.0, HP, TrailerParams(3, 1, 5), 0.1), "phi"),
        (lambda: km.trailer_wrong_way(-1.0, 0.2, TrailerParams(3, 1, 5)), "v"),
        (lambda: km.trailer_wrong_way(1.0, 0.0, TrailerParams(3, 1, 5)), "phi"),
        (lambda: km.jackknife_angle(TrailerParams(3, 1, 5), 0.0), "max_steer"),
        (lambda: km.car_step((0, 0, 0), 1.0, 0.2, 0.0, 0.1), "wheelbase"),
    ],
)
def test_bad_arguments_name_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.parametrize(
    ("a", "l", "lt", "v", "phi"),
    [(0.5, 2.5, 3.5, 2.0, 0.01), (1.0, 3.0, 4.0, 2.0, 0.005), (0.01, 2.0, 3.0, 1.0, 0.01)],
)
def test_wrong_way_small_steer_closed_form_matches_simulation(a, l, lt, v, phi):
    p = km.TrailerParams(l, a, lt)
    sim = km.trailer_wrong_way(v, phi, p)
    lin = km._wrong_way_linear(v, math.tan(phi) / l, a, lt)
    assert lin.size == pytest.approx(sim.size, rel=2e-3)
    assert lin.duration == pytest.approx(sim.duration, rel=2e-3)


@pytest.mark.parametrize(
    ("a", "phi"), [(1.6e-248, -6.5e-85), (1e-9, 0.3), (0.5, 1e-9), (1e-300, 1e-300)]
)
def test_wrong_way_degenerate_inputs_use_the_closed_form(a, phi):
    # these used to need ~1e10 integration steps (a test run hung on the first one)
    r = km.trailer_wrong_way(1.67, phi, km.TrailerParams(1.67, a, 1.5))
    assert r.size >= 0.0 and math.isfinite(r.size)
    assert r.duration > 0.0 and math.isfinite(r.duration)
    assert r.duration == pytest.approx(3.0 * a * 1.5 / (1.5 + a) / 1.67, rel=1e-2) or a > 1e-3


def test_trailer_wrong_way_too_slow_to_time_is_an_error_not_inf():
    # found by the reliability test: a subnormal speed made the closed form's duration inf
    p = TrailerParams(wheelbase=3.0, hitch_offset=0.5, trailer_length=4.0)
    with pytest.raises(ValueError, match="too small to time"):
        km.trailer_wrong_way(1e-310, 1e-12, p)  # tiny step: the closed-form path
    with pytest.raises(ValueError, match="too small to time"):
        km.trailer_wrong_way(1e-310, 0.3, p)  # the simulated path
    w = km.trailer_wrong_way(1e-3, 1e-12, p)  # slow but timeable: finite and = s_cross / v
    assert math.isfinite(w.duration) and w.duration == pytest.approx(w.distance / 1e-3)
