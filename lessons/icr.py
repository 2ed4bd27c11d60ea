"""# The instantaneous centre of rotation (slides 12–13)

A wheel that rolls without slipping can only move along its own heading: its contact point has
no velocity along the axle. So at every instant the contact point's velocity is perpendicular to
the wheel's **axle line**. A rigid body whose points all move perpendicular to lines through one
point C is, at that instant, **rotating about C**: C is the *instantaneous centre of rotation*
(ICR), and every point P moves with speed Ω·|CP| perpendicular to CP.

## Bicycle (slide 12)

Rear contact point (x, y), body heading ψ, steering angle φ of the front wheel, wheelbase l.
The rear axle line is perpendicular to the body; the front axle line is turned by φ. The two
meet at C, on the rear axle line at the signed distance

  R = l cot φ  (positive: C is on the left)

so the rear point moves on a circle of radius |R| with yaw rate Ω = ψ̇ = v / R = v tan φ / l.
Slide 12 writes the same kinematics with the front wheel's speed v_f = v / cos φ:

  ẋ = v_f cos ψ cos φ,  ẏ = v_f sin ψ cos φ,  ψ̇ = v_f sin φ / l.

Here the **speed slider sets v, the speed of the rear-axle midpoint**, for both vehicles.

At φ = 0 the axle lines are parallel: there is **no ICR** (C "at infinity") and the
robot drives in a straight line. The readouts then say "none" instead of a huge number.

## Tricycle (slide 13)

Now there are two rear wheels at ±d/2 (d = track) on the rear axle line. With C on that line
at R, each wheel's contact point must move at Ω times its distance from C:

  v_left = v (1 − d tan φ / (2l)),  v_right = v (1 + d tan φ / (2l)),  v_front = v / cos φ,

and the wheel rates are θ̇_i = v_i / r_i. The inner wheel turns slower than the outer one: a
tricycle needs a free wheel or a differential, exactly as the slide says.

**Detune the right rear wheel** (the "detune" slider) and it is driven at a rate that no longer
fits one C. The front wheel and the left rear wheel keep rolling, so they still fix C and the
body's motion; the right wheel's tread now runs faster (or slower) than the ground passes under
it: it **slips** along its heading by r θ̇ − v_contact (the magenta arrow and the slip readout).
The two rear wheels alone would imply a different centre C′ (magenta marker, found where the line
through the tips of their velocity arrows crosses the axle line): the wheels no longer agree on
one C, and one of them has to slip (slide 13: "if no single C → wheel(s) slip will occur").

## What you see

- grey lines: each wheel's axle line, drawn long enough to reach C;
- red sphere **C** and the circle the rear-axle midpoint drives on (radius |R|);
- green arrows: each contact point's velocity, perpendicular to the line from C to the wheel;
- yellow spokes: the wheels roll (their angle is integrated from the wheel rates);
- orange trail: the path of the rear-axle midpoint.

Numbers: wheel radius r = 0.2 m for every wheel. Source: A. Ghosal, *Robotics: basics and
advanced concepts*, NPTEL 2020, slides 12–13.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import (
    Action,
    Check,
    CheckResult,
    Lesson,
    Params,
    Readout,
    Trajectory,
    choice,
    number,
)
from wmr_lab.physics import kinematics as kin

WHEEL_RADIUS = 0.2  # m, every wheel
WHEEL_WIDTH = 0.08  # m
RADII = (WHEEL_RADIUS, WHEEL_RADIUS, WHEEL_RADIUS)
MAX_STEER = math.radians(60)
ARROW_SCALE = 0.8  # m of arrow per m/s
FAR = 60.0  # an ICR farther than this from the robot is drawn as "at infinity"

PARAMS = (
    choice(
        "vehicle",
        "Vehicle",
        ("bicycle", "tricycle"),
        "tricycle",
        "Bicycle (slide 12): one rear wheel. Tricycle (slide 13): two rear wheels.",
    ),
    number(
        "steer",
        "Steering angle φ",
        "rad",
        -MAX_STEER,
        MAX_STEER,
        math.radians(1),
        math.radians(20),
        "Front wheel angle relative to the body; positive turns left",
        degrees=True,
    ),
    number("wheelbase", "Wheelbase l", "m", 0.5, 3.0, 0.05, 1.2, "Rear axle to front wheel"),
    number("track", "Track d (tricycle)", "m", 0.3, 2.0, 0.05, 0.8, "Distance between rear wheels"),
    number("speed", "Speed v", "m/s", -2.0, 2.0, 0.05, 1.0, "Speed of the rear-axle midpoint"),
    number(
        "detune",
        "Right-rear detune (tricycle)",
        "%",
        -50.0,
        50.0,
        1.0,
        0.0,
        "Drive the right rear wheel this much faster (+) or slower (−) than one ICR needs",
    ),
)

STATE_NAMES = ("x", "y", "psi", "roll_front", "roll_left", "roll_right")

READOUTS = (
    Readout("status", "Status"),
    Readout("icr_x", "ICR C, x", "m"),
    Readout("icr_y", "ICR C, y", "m"),
    Readout("radius", "Turning radius R = l cot φ (signed)", "m"),
    Readout("yaw_rate", "Yaw rate ψ̇", "rad/s"),
    Readout("rate_front", "Front wheel rate θ̇_f", "rad/s"),
    Readout("rate_left", "Rear(-left) wheel rate θ̇_l", "rad/s"),
    Readout("rate_right", "Rear-right wheel rate θ̇_r", "rad/s"),
    Readout("rate_right_needed", "θ̇_r needed for one C", "rad/s"),
    Readout("slip_speed", "Right-rear slip r θ̇_r − v_contact", "m/s", 4),
    Readout("slip_ratio", "Right-rear slip ratio λ", "", 4),
    Readout("rear_radius", "Centre C′ the rear wheels imply", "m"),
    Readout("psi", "Heading ψ", "rad", 2, "°", 180 / math.pi),
)


# --------------------------------------------------------------------------- physics
def _is_tricycle(p: Params) -> bool:
    return p.vehicle == "tricycle"


def _track(p: Params) -> float:
    return float(p.track) if _is_tricycle(p) else 0.0


def _wheel_rates(p: Params) -> tuple[float, float, float, kin.TricycleSlip | None]:
    """(front, left, right) wheel rates [rad/s] and the slip result (tricycle only)."""
    return _rates(_is_tricycle(p), p.speed, p.steer, p.wheelbase, p.track, p.detune)


@functools.lru_cache(maxsize=256)
def _rates(
    tri: bool, speed: float, steer: float, wheelbase: float, track: float, detune: float
) -> tuple[float, float, float, kin.TricycleSlip | None]:
    """The rates depend on the parameters only: computed once per parameter set, not per step."""
    w = kin.tricycle_wheel_speeds(speed, steer, wheelbase, track if tri else 0.0, RADII)
    if not tri:
        return w.rate_front, w.rate_left, w.rate_left, None
    s = kin.tricycle_slip(speed, steer, wheelbase, track, RADII, right_rate_detune=detune / 100.0)
    return w.rate_front, w.rate_left, s.rate_commanded, s


def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE_NAMES))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Body: slide-12 bicycle kinematics of the rear-axle midpoint (the tricycle's front and
    left wheels roll, so it moves the same way); wheel angles integrate the wheel rates."""
    x, y, psi = float(state[0]), float(state[1]), float(state[2])
    v_f = p.speed / math.cos(p.steer)  # slide 12's input is the front wheel's speed
    x, y, psi, _ = kin.bicycle_step((x, y, psi, p.steer), v_f, 0.0, p.wheelbase, dt)
    rf, rl, rr, _ = _wheel_rates(p)
    return np.array(
        [x, y, psi, state[3] + rf * dt, state[4] + rl * dt, state[5] + rr * dt], dtype=float
    )


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    x, y, psi = float(state[0]), float(state[1]), float(state[2])
    w = kin.tricycle_wheel_speeds(p.speed, p.steer, p.wheelbase, _track(p), RADII)
    rf, rl, rr, s = _wheel_rates(p)
    icr = kin.bicycle_icr(x, y, psi, p.steer, p.wheelbase)
    radius = kin.bicycle_turning_radius(p.steer, p.wheelbase)
    detuned = s is not None and abs(s.slip_speed) > 1e-12
    if icr is None:
        status = "no ICR (straight line): the axle lines are parallel"
    elif detuned:
        status = "no single ICR: the right rear wheel slips"
    else:
        status = "one ICR: every wheel rolls"
    if icr is None and detuned:
        status = "no ICR (straight line) and the right rear wheel slips"
    return {
        "status": status,
        "icr_x": None if icr is None else icr[0],
        "icr_y": None if icr is None else icr[1],
        "radius": radius,
        "yaw_rate": w.yaw_rate,
        "rate_front": rf,
        "rate_left": rl,
        "rate_right": rr if s is not None else None,
        "rate_right_needed": s.rate_required if s is not None else None,
        "slip_speed": s.slip_speed if s is not None else None,
        "slip_ratio": s.slip_ratio if s is not None else None,
        "rear_radius": s.rear_radius if s is not None else None,
        "psi": psi,
    }


# --------------------------------------------------------------------------- view
def _body_points(p: Params) -> dict[str, tuple[float, float]]:
    """Wheel contact points in the body frame (rear-axle midpoint origin)."""
    h = 0.5 * p.track
    if _is_tricycle(p):
        return {"front": (p.wheelbase, 0.0), "left": (0.0, h), "right": (0.0, -h)}
    return {"front": (p.wheelbase, 0.0), "left": (0.0, 0.0), "right": (0.0, 0.0)}


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    robot = sc.add_frame("/robot", show_axes=False)
    h: dict[str, Any] = {"robot": robot}
    h["chassis"] = v.add_segments(sc, "/robot/chassis", 2, color=v.BODY, thickness=7.0)
    h["seat"] = v.add_body(sc, "/robot/seat", 0.3, 0.22, 0.12, position=(0.0, 0.0, 0.32))
    h["wheels"] = {
        k: v.add_wheel(sc, f"/robot/wheel_{k}", WHEEL_RADIUS, WHEEL_WIDTH)
        for k in ("front", "left", "right")
    }
    h["axles"] = v.add_segments(sc, "/robot/icr/axle_lines", 3, thickness=2.0)
    h["circle"] = v.add_polyline(sc, "/robot/icr/circle", color=v.ICR, thickness=1.5, z=0.005)
    h["marker"] = v.add_marker(sc, "/robot/icr/C", radius=0.09)
    h["label"] = v.add_label(sc, "/robot/icr/C_label", "C", (0.0, 0.0, 0.35))
    h["vel"] = v.add_arrows(sc, "/robot/icr/velocities", 3, radius=0.025)
    h["construct"] = v.add_segments(sc, "/robot/icr/construction", 1, color=v.GHOST, thickness=1.5)
    h["slip"] = v.add_arrows(sc, "/robot/icr/slip", 1, color=v.SLIP, radius=0.035)
    h["c2"] = v.add_marker(sc, "/robot/icr/C2", color=v.SLIP, radius=0.07)
    h["c2_label"] = v.add_label(sc, "/robot/icr/C2_label", "C′ (rear wheels)", (0.0, 0.0, 0.35))
    h["c2_line"] = v.add_segments(sc, "/robot/icr/C2_line", 1, color=v.SLIP, thickness=2.0)
    h["trail"] = v.add_trail(sc, "/icr/trail")
    h["drawn_for"] = None  # the params the body-frame construction was drawn for
    return h


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    """Per frame only the pose, the wheels' roll and the trail change: everything else is drawn
    in the body frame (children of /robot), so it is redrawn only when a parameter changes."""
    v.set_pose(h["robot"], float(state[0]), float(state[1]), float(state[2]))
    body = _body_points(p)
    wl = h["wheels"]
    wl["front"].set(*body["front"], p.steer, float(state[3]))
    wl["left"].set(*body["left"], 0.0, float(state[4]))
    wl["right"].set(*body["right"], 0.0, float(state[5]))
    if h["drawn_for"] is not p and h["drawn_for"] != p:
        h["drawn_for"] = p
        _draw_construction(h, p, body)
    if history is not None and len(history) >= 1:
        h["trail"].update(history, history.states[:, :2])


def _draw_construction(h: dict[str, Any], p: Params, pts: dict[str, tuple[float, float]]) -> None:
    """Axle lines, C, the rear point's circle, velocity arrows and the slip construction, in
    the body frame: origin at the rear-axle midpoint, x forward, y to the left."""
    tri = _is_tricycle(p)
    wb = p.wheelbase
    h["wheels"]["right"].frame.visible = tri
    half = 0.5 * p.track if tri else 0.0
    v.set_segments(
        h["chassis"],
        np.array([[[0.0, 0.0], [wb, 0.0]], [[0.0, -half], [0.0, half]]]),
        z=WHEEL_RADIUS + 0.05,
    )
    e = np.array([1.0, 0.0])
    n = np.array([0.0, 1.0])
    ef = np.array([math.cos(p.steer), math.sin(p.steer)])
    nf = np.array([-math.sin(p.steer), math.cos(p.steer)])
    pt = {k: np.array(b) for k, b in pts.items()}
    icr = v.clamp_far(kin.bicycle_icr(0.0, 0.0, 0.0, p.steer, wb), FAR)
    c = None if icr is None else np.array(icr)
    mid = np.zeros(2)

    # axle lines: front wheel, and the rear axle line through both rear wheels
    rear_seg = v.axle_segment(mid, n, c)
    if tri:  # make sure the rear line covers both rear wheels
        t0 = min(float(rear_seg[0][1]), -half) - 0.3
        t1 = max(float(rear_seg[1][1]), half) + 0.3
        rear_seg = np.array([t0 * n, t1 * n])
    front_seg = v.axle_segment(pt["front"], nf, c)
    v.set_segments(h["axles"], np.array([rear_seg, front_seg, front_seg]))

    h["marker"].visible = c is not None
    h["label"].visible = c is not None
    h["circle"].visible = c is not None
    if c is not None:
        h["marker"].position = (float(c[0]), float(c[1]), 0.09)
        h["label"].position = (float(c[0]), float(c[1]), 0.35)
        r = float(np.linalg.norm(c))
        v.set_polyline(h["circle"], v.circle_points(float(c[0]), float(c[1]), r, 120), z=0.005)

    w = kin.tricycle_wheel_speeds(p.speed, p.steer, wb, _track(p), RADII)
    s = _wheel_rates(p)[3]
    k = ARROW_SCALE
    starts = np.array([pt["front"], pt["left"], pt["right"]])
    vecs = np.array([k * w.v_front * ef, k * w.v_left * e, k * w.v_right * e])
    if not tri:
        vecs[2] = vecs[1]
    v.set_arrows(h["vel"], starts, vecs, z=0.06)

    # construction line through the tips of the rear velocity arrows (they meet the axle at C)
    if tri and c is not None:
        tips = [pt["left"] + vecs[1], pt["right"] + vecs[2]]
        far_tip = max(tips, key=lambda q: float(np.linalg.norm(q - c)))
        v.set_segments(h["construct"], np.array([[c, far_tip]]), z=0.06)
        h["construct"].visible = True
    else:
        h["construct"].visible = False

    detuned = tri and s is not None and abs(s.slip_speed) > 1e-9
    h["slip"].visible = detuned
    c2_shown = False
    if detuned and s is not None:
        v.set_arrows(h["slip"], pt["right"] + vecs[2], k * s.slip_speed * e, z=0.06)
        if s.rear_radius is not None and abs(s.rear_radius) < FAR:
            c2 = s.rear_radius * n
            tips = [pt["left"] + vecs[1], pt["right"] + k * RADII[2] * s.rate_commanded * e]
            far_tip = max(tips, key=lambda q: float(np.linalg.norm(q - c2)))
            h["c2"].position = (float(c2[0]), float(c2[1]), 0.07)
            h["c2_label"].position = (float(c2[0]), float(c2[1]), 0.55)
            v.set_segments(h["c2_line"], np.array([[c2, far_tip]]), z=0.065)
            c2_shown = True
    for key in ("c2", "c2_label", "c2_line"):
        h[key].visible = c2_shown


# --------------------------------------------------------------------------- checks
def _wheel_paths(traj: Trajectory, body: dict[str, tuple[float, float]]) -> dict[str, np.ndarray]:
    x, y, psi = traj.state("x"), traj.state("y"), traj.state("psi")
    c, s = np.cos(psi), np.sin(psi)
    return {
        k: np.column_stack([x + c * bx - s * by, y + s * bx + c * by])
        for k, (bx, by) in body.items()
    }


def _central_velocity(path: np.ndarray, t: np.ndarray) -> np.ndarray:
    return (path[2:] - path[:-2]) / (t[2:] - t[:-2])[:, None]


def _check_perpendicular(traj: Trajectory) -> CheckResult:
    """Velocity of every wheel (finite differences of the integrated path) ⟂ line C→wheel."""
    p = traj.params
    paths = _wheel_paths(traj, _body_points(p))
    cx, cy = traj.readouts["icr_x"][1:-1], traj.readouts["icr_y"][1:-1]
    if not (np.all(np.isfinite(cx)) and np.all(np.isfinite(cy))):
        return CheckResult(False, "no ICR reported", "an ICR at every instant")
    worst = 0.0
    for path in paths.values():
        vel = _central_velocity(path, traj.t)
        rel = path[1:-1] - np.column_stack([cx, cy])
        cosang = np.abs(np.sum(vel * rel, axis=1)) / (
            np.linalg.norm(vel, axis=1) * np.linalg.norm(rel, axis=1)
        )
        worst = max(worst, float(np.max(cosang)))
    return CheckResult(
        worst < 1e-4, f"max |cos(v, CP)| = {worst:.2e}", "< 1e-4 (v ⟂ CP for all 3 wheels)"
    )


def _fit_circle(xy: np.ndarray) -> tuple[float, float, float]:
    """Algebraic least-squares circle through points: x² + y² + a x + b y + c = 0."""
    a = np.column_stack([xy[:, 0], xy[:, 1], np.ones(len(xy))])
    rhs = -(xy[:, 0] ** 2 + xy[:, 1] ** 2)
    (aa, bb, cc), *_ = np.linalg.lstsq(a, rhs, rcond=None)
    cx, cy = -aa / 2, -bb / 2
    return cx, cy, math.sqrt(cx * cx + cy * cy - cc)


def _check_radius(traj: Trajectory) -> CheckResult:
    p = traj.params
    xy = traj.states[:, :2]
    _, _, r_fit = _fit_circle(xy)
    # the side of the centre: sign of the heading change
    sign = math.copysign(1.0, traj.state("psi")[-1] - traj.state("psi")[0]) * math.copysign(
        1.0, p.speed
    )
    r_fit *= sign
    expected = p.wheelbase / math.tan(p.steer)
    ok = abs(r_fit - expected) < 1e-6 * abs(expected)
    return CheckResult(ok, f"R from circle fit = {r_fit:.6f} m", f"l cot φ = {expected:.6f} m")


def _check_detuned(traj: Trajectory) -> CheckResult:
    """Tread speed r·Δθ/Δt minus contact speed from the path: right wheel slips, others 0."""
    p = traj.params
    paths = _wheel_paths(traj, _body_points(p))
    t = traj.t
    slips = {}
    for key, roll in (("front", "roll_front"), ("left", "roll_left"), ("right", "roll_right")):
        vel = _central_velocity(paths[key], t)
        if key == "front":
            psi = traj.state("psi")[1:-1] + p.steer
        else:
            psi = traj.state("psi")[1:-1]
        along = vel[:, 0] * np.cos(psi) + vel[:, 1] * np.sin(psi)
        tread = WHEEL_RADIUS * _central_velocity(traj.state(roll)[:, None], t)[:, 0]
        slips[key] = float(np.max(np.abs(tread - along)))
    right = float(np.median(traj.readouts["slip_speed"]))
    w = kin.tricycle_wheel_speeds(p.speed, p.steer, p.wheelbase, p.track, RADII)
    expected_right = p.detune / 100.0 * w.v_right
    ok = (
        slips["front"] < 1e-4
        and slips["left"] < 1e-4
        and abs(slips["right"] - abs(expected_right)) < 1e-4
        and abs(right - expected_right) < 1e-9
    )
    return CheckResult(
        ok,
        f"slip front {slips['front']:.1e}, left {slips['left']:.1e}, right {slips['right']:.4f} "
        f"m/s (readout {right:.4f})",
        f"front 0, left 0 (< 1e-4), right {abs(expected_right):.4f} m/s",
    )


def _check_straight(traj: Trajectory) -> CheckResult:
    no_icr = bool(np.all(np.isnan(traj.readouts["icr_x"])))
    dpsi = float(np.max(np.abs(traj.state("psi"))))
    dy = float(np.max(np.abs(traj.state("y"))))
    finite = all(np.all(np.isfinite(traj.readouts[k])) for k in ("yaw_rate", "rate_front"))
    ok = no_icr and dpsi < 1e-12 and dy < 1e-12 and finite
    return CheckResult(
        ok,
        f"ICR {'none' if no_icr else 'reported'}, max|ψ| = {dpsi:.1e}, max|y| = {dy:.1e}",
        "no ICR, ψ and y stay 0",
    )


CHECKS = (
    Check(
        "velocities ⟂ CP",
        "Set φ = −35°, l = 1.5 m, d = 1.0 m: every green velocity arrow stays perpendicular to "
        "the line from C to its wheel, and all axle lines pass through C.",
        {
            "vehicle": "tricycle",
            "steer": math.radians(-35),
            "wheelbase": 1.5,
            "track": 1.0,
            "speed": 1.3,
        },
        3.0,
        _check_perpendicular,
    ),
    Check(
        "R = l cot φ",
        "Bicycle, φ = 25°, l = 1.6 m: the trail is a circle of radius l cot φ = 3.43 m about C "
        "(the red circle), and the readout R agrees.",
        {"vehicle": "bicycle", "steer": math.radians(25), "wheelbase": 1.6, "speed": 1.5},
        6.0,
        _check_radius,
    ),
    Check(
        "detuned wheel slips",
        "Tricycle, detune +15 %: the right rear wheel now spins faster than the ground passes "
        "(magenta arrow, slip readout ≈ 0.15 v_right), while the front and left wheels still "
        "roll without slip and the body keeps the same circle about C.",
        {
            "vehicle": "tricycle",
            "steer": math.radians(20),
            "detune": 15.0,
            "speed": 1.2,
            "wheelbase": 1.4,
            "track": 0.9,
        },
        2.0,
        _check_detuned,
    ),
    Check(
        "straight: no ICR",
        "Press 'straight' (φ = 0): the axle lines become parallel, C disappears, the readouts say "
        "'none' and the robot drives a straight line.",
        {"steer": 0.0, "speed": 1.7},
        2.0,
        _check_straight,
    ),
)


# --------------------------------------------------------------------------- actions
def _straight(state: np.ndarray, p: Params):
    return state.copy(), {"steer": 0.0}


def _full_left(state: np.ndarray, p: Params):
    return state.copy(), {"steer": MAX_STEER}


def _full_right(state: np.ndarray, p: Params):
    return state.copy(), {"steer": -MAX_STEER}


def _detune(state: np.ndarray, p: Params):
    return state.copy(), {"vehicle": "tricycle", "detune": 20.0}


ACTIONS = (
    Action("straight", "Straight (φ = 0)", _straight, "No ICR: the axle lines are parallel"),
    Action("full_left", "Full left (φ = 60°)", _full_left),
    Action("full_right", "Full right (φ = −60°)", _full_right),
    Action("detune", "Detune right rear +20 %", _detune, "Tricycle: one wheel too fast"),
)


LESSON = Lesson(
    id="icr",
    title="Instantaneous centre of rotation",
    summary=(
        "Bicycle and tricycle (slides 12–13): every rolling wheel moves perpendicular to its "
        "axle line, so the axle lines meet at the instantaneous centre of rotation C and the "
        "robot turns about it with R = l cot φ. Detune one rear wheel of the tricycle and the "
        "wheels no longer agree on one C: a wheel has to slip."
    ),
    text=__doc__,
    params=PARAMS,
    state_names=STATE_NAMES,
    initial=initial,
    step=step,
    readouts=readouts,
    readout_specs=READOUTS,
    dt=0.01,
    checks=CHECKS,
    actions=ACTIONS,
    build=build,
    draw=draw,
    order=10,
    camera=((2.3, -2.6, 4.3), (2.1, 1.8, 0.0)),
)
