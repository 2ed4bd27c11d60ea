"""# Instantaneous centre of rotation

Bicycle and tricycle (slides 12–13): every rolling wheel moves perpendicular to its axle line,
so the axle lines meet at the instantaneous centre of rotation C and the robot turns about it
with R = l cot φ. Detune one rear wheel of the tricycle and the wheels no longer agree on one
C: a wheel has to slip.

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
- green arrows: each contact point's velocity, perpendicular to the line from C to the wheel
  (they change at once when you move a slider, even while the run is paused);
- yellow spokes: the wheels roll (their angle is integrated from the wheel rates);
- orange trail: the path of the rear-axle midpoint;
- the chart: each wheel's contact speed divided by v against the steering angle φ, for the
  wheelbase and track you set. The dots are the present φ; the magenta dot is the speed the
  detuned right rear wheel's tread runs at, and its distance from the green curve is the slip
  (divided by v).

Numbers: wheel radius r = 0.2 m for every wheel. Source: A. Ghosal, *Robotics: basics and
advanced concepts*, NPTEL 2020, slides 12–13.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import kinematics as kin
from wmr_lab.physics import paths

WHEEL_RADIUS = 0.2  # m, every wheel
WHEEL_WIDTH = 0.08  # m
RADII = (WHEEL_RADIUS, WHEEL_RADIUS, WHEEL_RADIUS)
MAX_STEER = math.radians(60)
ARROW_SCALE = 0.8  # m of arrow per m/s
FAR = 60.0  # an ICR farther than this from the robot is drawn as "at infinity"
WHEELS = ("front", "left", "right")
MAIN_PLOT = "Wheel speeds ÷ v against steering φ"
OFF = -10.0  # chart value of a dot that is not shown (the chart's y range is fixed)
DOT = {"points": {"show": True, "size": 10}, "width": 0}

# fmt: off
PARAMS = (
    choice("vehicle", "Vehicle", ("bicycle", "tricycle"), "tricycle",
           "Bicycle (slide 12): one rear wheel. Tricycle (slide 13): two rear wheels."),
    number("steer", "Steering angle φ", "rad", -MAX_STEER, MAX_STEER, math.radians(1),
           math.radians(20), "Front wheel angle relative to the body; positive turns left",
           degrees=True),
    number("wheelbase", "Wheelbase l", "m", 0.5, 3.0, 0.05, 1.2, "Rear axle to front wheel"),
    number("track", "Track d (tricycle)", "m", 0.3, 2.0, 0.05, 0.8, "Distance between rear wheels"),
    number("speed", "Speed v", "m/s", -2.0, 2.0, 0.05, 1.0, "Speed of the rear-axle midpoint"),
    number("detune", "Right-rear detune (tricycle)", "%", -50.0, 50.0, 1.0, 0.0,
           "Drive the right rear wheel this much faster (+) or slower (−) than one ICR needs"),
)
# fmt: on

STATE = StateLayout("x", "y", "psi", ("roll", tuple(f"roll_{k}" for k in WHEELS)))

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
    Readout("slip_ratio", "Right-rear slip ratio λ", digits=4),
    Readout("rear_radius", "Centre C′ the rear wheels imply", "m"),
    degrees_readout("psi", "Heading ψ", wrap=True),
)


# --------------------------------------------------------------------------- physics
class Model(NamedTuple):
    """What the parameters fix: the wheels' body-frame contact points (rear-axle midpoint
    origin; the bicycle's one rear wheel is "left" and "right" at once), their single-ICR
    speeds, the (front, left, right) wheel rates [rad/s] and the right wheel's slip."""

    tricycle: bool
    body: dict[str, tuple[float, float]]
    speeds: kin.TricycleWheelSpeeds
    rates: tuple[float, float, float]
    slip: kin.TricycleSlip | None  # tricycle only


def prepare(p: Params) -> Model:
    tri = p.vehicle == "tricycle"
    track = float(p.track) if tri else 0.0
    w = kin.tricycle_wheel_speeds(p.speed, p.steer, p.wheelbase, track, RADII)
    s = None
    if tri:
        s = kin.tricycle_slip(p.speed, p.steer, p.wheelbase, track, RADII, p.detune / 100.0)
    h = 0.5 * track
    body = {"front": (p.wheelbase, 0.0), "left": (0.0, h), "right": (0.0, -h)}
    rates = (w.rate_front, w.rate_left, w.rate_left if s is None else s.rate_commanded)
    return Model(tri, body, w, rates, s)


def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Body: slide-12 bicycle kinematics of the rear-axle midpoint (the tricycle's front and
    left wheels roll, so it moves the same way); wheel angles integrate the wheel rates."""
    s = STATE.view(state)
    v_f = p.speed / math.cos(p.steer)  # slide 12's input is the front wheel's speed
    x, y, psi, _ = kin.bicycle_step((s.x, s.y, s.psi, p.steer), v_f, 0.0, p.wheelbase, dt)
    return STATE.pack(x=x, y=y, psi=psi, roll=s.roll + np.multiply(p.model.rates, dt))


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    m: Model = p.model
    st, s = STATE.view(state), m.slip
    icr = kin.bicycle_icr(st.x, st.y, st.psi, p.steer, p.wheelbase)
    detuned = s is not None and abs(s.slip_speed) > 1e-12
    if icr is None:
        status = "no ICR (straight line)" + (
            " and the right rear wheel slips" if detuned else ": the axle lines are parallel"
        )
    elif detuned:
        status = "no single ICR: the right rear wheel slips"
    else:
        status = "one ICR: every wheel rolls"
    return {
        "status": status,
        "icr_x": None if icr is None else icr[0],
        "icr_y": None if icr is None else icr[1],
        "radius": kin.bicycle_turning_radius(p.steer, p.wheelbase),
        "yaw_rate": m.speeds.yaw_rate,
        "rate_front": m.rates[0],
        "rate_left": m.rates[1],
        "rate_right": None if s is None else m.rates[2],
        "rate_right_needed": None if s is None else s.rate_required,
        "slip_speed": None if s is None else s.slip_speed,
        "slip_ratio": None if s is None else s.slip_ratio,
        "rear_radius": None if s is None else s.rear_radius,
        "psi": st.psi,
    }


# --------------------------------------------------------------------------- view
def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h = v.add_vehicle(sc, WHEELS, WHEEL_RADIUS, WHEEL_WIDTH, chassis=2, thickness=7.0)
    h["seat"] = v.add_body(sc, "/robot/seat", 0.3, 0.22, 0.12, position=(0.0, 0.0, 0.32))
    h |= v.add_icr_marks(sc, "/robot/icr", radius=0.09, label_z=0.35)
    h["vel"] = v.add_arrows(sc, "/robot/icr/velocities", 3, radius=0.025)
    h["construct"] = v.add_segments(sc, "/robot/icr/construction", 1, color=v.GHOST, thickness=1.5)
    h["slip"] = v.add_arrows(sc, "/robot/icr/slip", 1, color=v.SLIP, radius=0.035)
    h["c2"] = v.add_marker(sc, "/robot/icr/C2", color=v.SLIP, radius=0.07)
    h["c2_label"] = v.add_label(sc, "/robot/icr/C2_label", "C′ (rear wheels)", (0.0, 0.0, 0.35))
    h["c2_line"] = v.add_segments(sc, "/robot/icr/C2_line", 1, color=v.SLIP, thickness=2.0)
    h["trail"] = v.add_trail(sc, "/icr/trail")
    curves = (("rear-left (bicycle: rear)", v.BODY), ("rear-right", v.VELOCITY), ("front", v.TRAIL))
    dots = (("present φ", v.ICR, DOT), ("right-rear tread (detuned)", v.SLIP, DOT))
    h["plot"] = view.add_plot(
        MAIN_PLOT, "φ (°)", curves + dots, y_label="speed ÷ v", y_range=(-1.0, 3.0),
        x_range=(-60.0, 60.0),
    )  # fmt: skip
    return h


def plot_data(p: Params) -> tuple[np.ndarray, ...]:
    """(φ in degrees, left, right, front, dots, detuned tread): slide 13's contact speeds ÷ v,
    v_l / v = 1 − d tan φ / (2l), v_r / v = 1 + d tan φ / (2l), v_f / v = 1 / cos φ, on a grid
    of φ and at four rows at the present φ that carry the dots (off the chart elsewhere)."""
    tri = p.vehicle == "tricycle"
    phi = np.r_[np.linspace(-MAX_STEER, MAX_STEER, 121), np.full(4, p.steer)]
    k = (p.track if tri else 0.0) * np.tan(phi) / (2.0 * p.wheelbase)
    left, right, front = 1.0 - k, 1.0 + k if tri else np.full_like(k, OFF), 1.0 / np.cos(phi)
    dots, tread = np.full_like(phi, OFF), np.full_like(phi, OFF)
    dots[-4:-1] = left[-1], right[-1], front[-1]
    if tri and p.detune != 0.0:
        tread[-1] = (1.0 + p.detune / 100.0) * right[-1]
    order = np.argsort(phi, kind="stable")
    return tuple(a[order] for a in (np.degrees(phi), left, right, front, dots, tread))


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    """The robot and its trail move; all else is in the body frame and changes with a parameter."""
    m: Model = p.model
    s = STATE.view(state)
    rows = zip(WHEELS, s.roll, strict=True)
    wheels = [(k, *m.body[k], p.steer if k == "front" else 0.0, roll) for k, roll in rows]
    v.draw_vehicle(h, (s.x, s.y, s.psi), wheels, m, lambda: _draw_construction(h, p, m), history)


def _line_to(c: np.ndarray, tips: list[np.ndarray]) -> np.ndarray:
    """The segment from the centre c to the farther of two arrow tips (a line through both)."""
    return np.array([[c, max(tips, key=lambda q: float(np.linalg.norm(q - c)))]])


def _draw_construction(h: dict[str, Any], p: Params, m: Model) -> None:
    """Axle lines, C, the rear point's circle, velocity arrows and the slip construction, in
    the body frame: origin at the rear-axle midpoint, x forward, y to the left."""
    tri, wb, s = m.tricycle, p.wheelbase, m.slip
    h["plot"].data = plot_data(p)
    h["wheels"]["right"].frame.visible = tri
    half = m.body["left"][1]
    chassis = np.array([[[0.0, 0.0], [wb, 0.0]], [[0.0, -half], [0.0, half]]])
    v.set_segments(h["chassis"], chassis, z=WHEEL_RADIUS + 0.05)
    e, n = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    ef, nf = v.heading_unit(p.steer), v.heading_normal(p.steer)
    pt = {k: np.array(b) for k, b in m.body.items()}
    icr = v.clamp_far(kin.bicycle_icr(0.0, 0.0, 0.0, p.steer, wb), FAR)
    c = None if icr is None else np.array(icr)

    # axle lines: front wheel, and the rear axle line through both rear wheels
    rear_seg = v.axle_segment(np.zeros(2), n, c)
    if tri:  # make sure the rear line covers both rear wheels
        t0 = min(float(rear_seg[0][1]), -half) - 0.3
        t1 = max(float(rear_seg[1][1]), half) + 0.3
        rear_seg = np.array([t0 * n, t1 * n])
    front_seg = v.axle_segment(pt["front"], nf, c)
    v.set_segments(h["axles"], np.array([rear_seg, front_seg, front_seg]))

    h["icr"].show(c)

    w, k = m.speeds, ARROW_SCALE
    starts = np.array([pt["front"], pt["left"], pt["right"]])
    vecs = np.array([k * w.v_front * ef, k * w.v_left * e, k * w.v_right * e])
    if not tri:
        vecs[2] = vecs[1]
    v.set_arrows(h["vel"], starts, vecs, z=0.06)

    # construction line through the tips of the rear velocity arrows (they meet the axle at C)
    h["construct"].visible = tri and c is not None
    if tri and c is not None:
        tips = [pt["left"] + vecs[1], pt["right"] + vecs[2]]
        v.set_segments(h["construct"], _line_to(c, tips), z=0.06)

    detuned = s is not None and abs(s.slip_speed) > 1e-9
    h["slip"].visible = detuned
    c2_shown = False
    if s is not None and detuned:
        v.set_arrows(h["slip"], pt["right"] + vecs[2], k * s.slip_speed * e, z=0.06)
        if s.rear_radius is not None and abs(s.rear_radius) < FAR:
            c2 = s.rear_radius * n
            tips = [pt["left"] + vecs[1], pt["right"] + k * RADII[2] * s.rate_commanded * e]
            h["c2"].position = (float(c2[0]), float(c2[1]), 0.07)
            h["c2_label"].position = (float(c2[0]), float(c2[1]), 0.55)
            v.set_segments(h["c2_line"], _line_to(c2, tips), z=0.065)
            c2_shown = True
    h["c2"].visible = h["c2_label"].visible = h["c2_line"].visible = c2_shown


# --------------------------------------------------------------------------- checks
def _contact_velocities(traj: Trajectory) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each wheel's contact point along the integrated path (interior samples) and its velocity
    by central differences."""
    x, y, psi = traj.state("x"), traj.state("y"), traj.state("psi")
    out = {}
    for k, (bx, by) in traj.params.model.body.items():
        path = paths.body_point_path(x, y, psi, bx, by)
        out[k] = (path[1:-1], paths.central_velocity(path, traj.t))
    return out


def _check_perpendicular(traj: Trajectory, rerun: Rerun) -> CheckResult:
    """Velocity of every wheel (finite differences of the integrated path) ⟂ line C→wheel."""
    cx, cy = traj.readouts["icr_x"][1:-1], traj.readouts["icr_y"][1:-1]
    if not (np.all(np.isfinite(cx)) and np.all(np.isfinite(cy))):
        return CheckResult(False, "no ICR reported", "an ICR at every instant")
    worst = 0.0
    for at, vel in _contact_velocities(traj).values():
        rel = at - np.column_stack([cx, cy])
        cosang = np.abs(np.sum(vel * rel, axis=1)) / (
            np.linalg.norm(vel, axis=1) * np.linalg.norm(rel, axis=1)
        )
        worst = max(worst, float(np.max(cosang)))
    return CheckResult(
        worst < 1e-4, f"max |cos(v, CP)| = {worst:.2e}", "< 1e-4 (v ⟂ CP for all 3 wheels)"
    )


def _check_radius(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    _, _, r_fit = paths.fit_circle(traj.states[:, :2])
    # the side of the centre: sign of the heading change
    psi = traj.state("psi")
    r_fit *= math.copysign(1.0, psi[-1] - psi[0]) * math.copysign(1.0, p.speed)
    expected = p.wheelbase / math.tan(p.steer)
    ok = abs(r_fit - expected) < 1e-6 * abs(expected)
    return CheckResult(ok, f"R from circle fit = {r_fit:.6f} m", f"l cot φ = {expected:.6f} m")


def _check_detuned(traj: Trajectory, rerun: Rerun) -> CheckResult:
    """Tread speed r·Δθ/Δt minus contact speed from the path: right wheel slips, others 0."""
    p = traj.params
    psi = traj.state("psi")[1:-1]
    slips = {}
    for k, (_, vel) in _contact_velocities(traj).items():
        head = psi + p.steer if k == "front" else psi
        along, _ = paths.along_side(vel, head)
        tread = WHEEL_RADIUS * paths.central_velocity(traj.state(f"roll_{k}"), traj.t)
        slips[k] = float(np.max(np.abs(tread - along)))
    right = float(np.median(traj.readouts["slip_speed"]))
    expected_right = p.detune / 100.0 * p.model.speeds.v_right
    ok = (
        slips["front"] < 1e-4
        and slips["left"] < 1e-4
        and abs(slips["right"] - abs(expected_right)) < 1e-4
        and abs(right - expected_right) < 1e-9
    )
    got = f"slip front {slips['front']:.1e}, left {slips['left']:.1e}, right {slips['right']:.4f} "
    got += f"m/s (readout {right:.4f})"
    return CheckResult(ok, got, f"front 0, left 0 (< 1e-4), right {abs(expected_right):.4f} m/s")


def _check_straight(traj: Trajectory, rerun: Rerun) -> CheckResult:
    no_icr = bool(np.all(np.isnan(traj.readouts["icr_x"])))
    dpsi = float(np.max(np.abs(traj.state("psi"))))
    dy = float(np.max(np.abs(traj.state("y"))))
    finite = all(np.all(np.isfinite(traj.readouts[k])) for k in ("yaw_rate", "rate_front"))
    ok = no_icr and dpsi < 1e-12 and dy < 1e-12 and finite
    got = f"ICR {'none' if no_icr else 'reported'}, max|ψ| = {dpsi:.1e}, max|y| = {dy:.1e}"
    return CheckResult(ok, got, "no ICR, ψ and y stay 0")


CHECKS = (
    Check(
        "velocities ⟂ CP",
        "Set φ = −35°, l = 1.5 m, d = 1.0 m: every green velocity arrow stays perpendicular to "
        "the line from C to its wheel, and all axle lines pass through C.",
        dict(vehicle="tricycle", steer=math.radians(-35), wheelbase=1.5, track=1.0, speed=1.3),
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
        "Tricycle, detune +15 %: the right rear wheel now spins 15 % faster than one C needs "
        "(magenta arrow; 'Right-rear slip' = 0.15 × its contact speed), while the front and "
        "left wheels still roll without slip and the body keeps the same circle about C.",
        dict(
            vehicle="tricycle",
            steer=math.radians(20),
            detune=15.0,
            speed=1.2,
            wheelbase=1.4,
            track=0.9,
        ),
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


# --------------------------------------------------------------------------- exercises
def _judge_circle(traj: Trajectory) -> Verdict:
    p = traj.params
    r_set = kin.bicycle_turning_radius(p.steer, p.wheelbase)
    if r_set is None or abs(abs(r_set) - 2.0) > 0.05:  # the settings first: no waiting for that
        now = "no circle (φ = 0)" if r_set is None else f"{r_set:.2f} m"
        phi = math.degrees(math.atan(p.wheelbase / 2.0))
        return not_yet(
            f"'Turning radius R = l cot φ' reads {now} with these settings, not ±2.00 m.",
            hint=f"R = l cot φ: with Wheelbase l = {p.wheelbase:.2f} m, φ ≈ {phi:.0f}° gives "
            "R ≈ 2 m",
        )
    i = traj.since_last_change()
    psi, xy = traj.state("psi")[i:], traj.states[i:, :2]
    turned = math.degrees(abs(psi[-1] - psi[0])) if len(psi) else 0.0
    if turned < 180.0:
        return not_yet(
            f"the robot has turned {turned:.0f}° since your last change, less than half a circle.",
            hint="press Play and let it drive on",
        )
    radius = paths.fit_circle(xy)[2]
    if abs(radius - 2.0) > 0.05:
        return not_yet(
            f"the path is a circle of radius {radius:.2f} m, not 2.00 m.",
            hint="keep the settings and let it drive on: the path since your last change counts",
        )
    return yes(
        f"the rear-axle midpoint turned {turned:.0f}° round a circle of radius {radius:.2f} m "
        "(fitted to its path): R = l cot φ."
    )


def _judge_slip(traj: Trajectory) -> Verdict:
    slip = np.nan_to_num(traj.readouts["slip_speed"])
    on = np.abs(slip[1:]) >= 0.02
    seconds = float(np.sum(np.diff(traj.t)[on]))
    if seconds < 2.0:
        return not_yet(
            f"the right rear wheel slipped for {seconds:.1f} s of the run (2 s needed).",
            hint="set Vehicle to tricycle, the detune to +10 % or more, and press Play",
        )
    k = int(np.argmax(np.abs(slip)))
    return yes(
        f"the right rear wheel slipped for {seconds:.1f} s: 'Right-rear slip' reached "
        f"{slip[k]:.3f} m/s (slip ratio {traj.readouts['slip_ratio'][k]:.3f}) while the front "
        "and left wheels kept rolling: no single C fits all three wheels."
    )


def _judge_straight(traj: Trajectory) -> Verdict:
    i = traj.since_last_change()
    x, y, psi = traj.state("x")[i:], traj.state("y")[i:], traj.state("psi")[i:]
    if kin.bicycle_turning_radius(traj.params.steer, 1.0) is not None:
        turned = math.degrees(abs(psi[-1] - psi[0])) if len(psi) else 0.0
        return not_yet(
            f"there is still an ICR (φ = {math.degrees(traj.params.steer):.1f}°) and the "
            f"heading ψ turned {turned:.1f}° since your last change.",
            hint="press 'Straight (φ = 0)' or set φ to 0°, then Play",
        )
    run = float(math.hypot(x[-1] - x[0], y[-1] - y[0])) if len(x) else 0.0
    if run < 1.0:
        return not_yet(f"the robot has driven {run:.2f} m straight (1 m needed).", "press Play")
    return yes(
        f"at φ = 0° the axle lines are parallel, so there is no C: the robot drove {run:.2f} m "
        f"and its heading ψ changed by {math.degrees(abs(psi[-1] - psi[0])):.1f}°."
    )


EXERCISES = (
    Exercise(
        "circle-2m",
        "Drive a circle of radius 2 m: set 'Steering angle φ' and 'Wheelbase l' so that "
        "'Turning radius R = l cot φ (signed)' reads about 2.00 m (or −2.00 m), press Play and "
        "let the robot drive at least half a circle.",
        _judge_circle,
        "R = l cot φ: a shorter wheelbase or a larger φ makes the circle smaller.",
    ),
    Exercise(
        "detune-slip",
        "Detune the right rear wheel: set Vehicle to tricycle and 'Right-rear detune (tricycle)' "
        "to +10 % or more (or −10 % or less), press Play and watch 'Right-rear slip "
        "r θ̇_r − v_contact' for 2 s.",
        _judge_slip,
        "The magenta arrow and the magenta dot on the chart show the slip.",
    ),
    Exercise(
        "no-icr",
        "Make C disappear: find the 'Steering angle φ' at which the status reads 'no ICR "
        "(straight line)', press Play and drive 1 m: the 'Heading ψ' must not change.",
        _judge_straight,
        "Where do two parallel axle lines meet?",
    ),
)


def equation(state: np.ndarray, p: Params) -> str:
    """R = l cot φ and ψ̇ = v / R with the present numbers (and the slip when detuned)."""
    m: Model = p.model
    r, deg = kin.bicycle_turning_radius(p.steer, p.wheelbase), math.degrees(p.steer)
    head = f"R = l cot φ = {p.wheelbase:.2f} m · cot {deg:.1f}°"
    if r is None:
        return head + " = ∞: the axle lines are parallel, there is no C, the path is straight"
    text = (
        f"{head} = {r:.2f} m, ψ̇ = v / R = {p.speed:.2f} m/s ÷ {r:.2f} m = {p.speed / r:.3f} rad/s"
    )
    s = m.slip
    if s is not None and abs(s.slip_speed) > 1e-12:
        text += (
            f"\nright rear slips: r θ̇_r − v_contact = {WHEEL_RADIUS:.2f} m · "
            f"{s.rate_commanded:.2f} rad/s − {m.speeds.v_right:.2f} m/s = {s.slip_speed:.3f} m/s"
        )
    return text


ACTIONS = (
    Action.preset("straight", "Straight (φ = 0)", "No ICR: the axle lines are parallel", steer=0.0),
    Action.preset("full_left", "Full left (φ = 60°)", steer=MAX_STEER),
    Action.preset("full_right", "Full right (φ = −60°)", steer=-MAX_STEER),
    Action.preset(
        "detune",
        "Detune right rear +20 %",
        "Tricycle: one wheel too fast",
        vehicle="tricycle",
        detune=20.0,
    ),
)

DT = 0.01
ORDER = 10
CAMERA = ((2.2, -1.4, 3.0), (2.1, 1.8, 0.0))  # the camera follows the robot from here
FOLLOW = "/robot"
