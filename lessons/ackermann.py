"""# Ackermann steering

A four-wheel car (slide 14): the inner front wheel must steer more than the outer one so that
all four axle lines meet in one centre of rotation, cot φ_o − cot φ_i = d/l (the slide prints
the sign reversed). Blend from parallel steering to true Ackermann and watch the axle lines
miss and the tyres scrub.

The car's two front wheels are steered. For all four wheels to roll without side slip,
all four axle lines must meet in **one** instantaneous centre of rotation C. The rear wheels are
not steered, so C lies on the rear axle line; call R the signed distance from the rear-axle
midpoint to C (positive: C on the left). The steering angle φ of a *virtual centre wheel*
(the bicycle of slide 12) gives R = l cot φ (l = wheelbase, d = track).

## The relation between the inner and outer wheel

In a left turn the left front wheel is the **inner** one: it is d/2 closer to C than the
centre line, the outer (right) one d/2 farther. Both are a wheelbase l ahead of the rear axle,
so the axle line of each front wheel passes through C only if

  tan φ_i = l / (R − d/2),  tan φ_o = l / (R + d/2),

that is

  cot φ_i = (R − d/2) / l,  cot φ_o = (R + d/2) / l,

and subtracting:

  **cot φ_o − cot φ_i = d / l.**

The inner wheel is closer to C, so it must steer **more**: φ_i > φ_o, hence cot φ_i < cot φ_o
and the difference cot φ_o − cot φ_i is positive, as d/l is. This is the relation as it is
*spoken* in the lecture.

**Slide 14 prints it with the sign reversed**, cot(φ_i) − cot(φ_o) = d/l. That version would
need cot φ_i > cot φ_o, i.e. the inner wheel steering *less* than the outer one, which puts the
inner wheel's axle line beyond the outer one's: the lines could not meet on the rear axle line.
The readout "cot φ_o − cot φ_i" below equals d/l at 100 % Ackermann for every steering angle,
track and wheelbase; the printed version would give −d/l.

## Parallel steering and tyre scrub

The "Ackermann %" slider blends the front-wheel angles from **parallel steering** (0 %: both
wheels at the centre-wheel angle φ) to **true Ackermann** (100 %). Below 100 % the front axle
lines cross the rear axle line at two different points (the magenta markers; their distance is
the "gap" readout), or, at 0 %, are parallel and never meet. No single C exists; the car then
turns about the **best common C** (the red marker: on the rear axle line, chosen so the two
front wheels' side-slip angles are as small as possible in the least-squares sense), and each
front wheel moves at a **side-slip angle** to its heading: the tyres scrub sideways. The small
magenta arrows are each wheel's sideways slip velocity (magnified 5×); the green arrows the
contact-point velocities about C. Scrub grows with the steering angle and vanishes at 100 %.

## What you see

- four wheels, the front ones steered at the blended angles, rolling at their contact speeds;
- grey lines: all four axle lines, long enough to show where they meet or miss;
- red sphere **C**, the circle the rear-axle midpoint drives on and its orange trail;
- grey sphere: where the two front axle lines meet each other (on the rear axle line only at 100 %);
- the plot: cot φ_o − cot φ_i against the steering angle for the current blend, with d/l; the
  red dot is the present steering angle.

Everything but the car's motion follows the sliders at once, also while paused.

Speed v is the rear-axle midpoint's speed; wheel radius 0.2 m. Source: A. Ghosal, *Robotics:
basics and advanced concepts*, NPTEL 2020, slide 14 (and slide 12 for the bicycle model).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import kinematics as kin
from wmr_lab.physics import paths

WHEEL_RADIUS = 0.2  # m
WHEEL_WIDTH = 0.1  # m
MAX_STEER = math.radians(40)
ARROW_SCALE = 0.8  # m of arrow per m/s
SLIP_SCALE = 5.0  # the sideways slip arrows are magnified
FAR = 60.0  # m: lines are not drawn farther than this
PLOT_N = 40  # plot samples per side (steer = 0 is left out: 0/0 there)
STRAIGHT = 1e-9  # rad: smaller steering angles are shown as straight driving

# fmt: off
PARAMS = (
    number("wheelbase", "Wheelbase l", "m", 0.5, 3.0, 0.05, 1.2, "Rear axle to front axle"),
    number("track", "Track d", "m", 0.3, 2.0, 0.05, 0.8, "Distance between left and right wheels"),
    number("steer", "Steering angle φ (centre wheel)", "rad", -MAX_STEER, MAX_STEER,
           math.radians(1), math.radians(20),
           "Angle of a virtual front wheel on the centre line; positive turns left", degrees=True),
    number("ackermann", "Ackermann", "%", 0.0, 100.0, 1.0, 100.0,
           "0 % = parallel steering, 100 % = true Ackermann"),
    number("speed", "Speed v", "m/s", -2.0, 2.0, 0.05, 1.0, "Speed of the rear-axle midpoint"),
)
# fmt: on

WHEELS = ("fl", "fr", "rl", "rr")
STATE = StateLayout("x", "y", "psi", ("rolls", tuple(f"roll_{k}" for k in WHEELS)))

READOUTS = (
    Readout("status", "Status"),
    degrees_readout("phi_left", "Front-left angle φ_left"),
    degrees_readout("phi_right", "Front-right angle φ_right"),
    degrees_readout("phi_inner", "Inner angle |φ_i|"),
    degrees_readout("phi_outer", "Outer angle |φ_o|"),
    Readout("cot_diff", "cot φ_o − cot φ_i", digits=4),
    Readout("d_over_l", "d / l", digits=4),
    Readout("relation_error", "(cot φ_o − cot φ_i) − d/l", digits=6),
    Readout("rear_axle_gap", "Gap of front lines on rear axle line", "m", 4),
    Readout("front_meet_x", "Front lines meet, ahead of rear axle", "m", 4),
    degrees_readout("equiv_steer", "Best common C: centre-wheel angle"),
    Readout("radius", "Turning radius R (rear-axle midpoint)", "m"),
    Readout("yaw_rate", "Yaw rate ψ̇", "rad/s"),
    degrees_readout("slip_fl", "Side slip front-left", 3),
    degrees_readout("slip_fr", "Side slip front-right", 3),
    degrees_readout("slip_rl", "Side slip rear-left", 3),
    degrees_readout("slip_rr", "Side slip rear-right", 3),
    Readout("scrub_speed", "Largest sideways slip speed", "m/s", 4),
)


# --------------------------------------------------------------------------- physics
class Model(NamedTuple):
    """What the parameters fix: the blended front-wheel angles, the best common ICR
    (``kin.axle_mismatch``), the yaw rate, where the front axle lines meet, and per wheel (rows
    in ``WHEELS`` order, body frame: rear-axle midpoint origin, x forward, y left) its contact
    point, angle and contact velocity when the car turns about the best common C."""

    left: float
    right: float
    mismatch: kin.AxleMismatch
    yaw_rate: float
    meet: tuple[float, float] | None  # None when the front lines are parallel
    xy: np.ndarray  # (4, 2) contact points [m]
    steer: np.ndarray  # (4,) wheel angles relative to the body [rad]
    vel: np.ndarray  # (4, 2) contact velocities [m/s]
    along: np.ndarray  # (4,) their components along each wheel's heading (rolling) [m/s]
    side: np.ndarray  # (4,) and sideways (scrub) [m/s]


def prepare(p: Params) -> Model:
    left, right = kin.steering_blend(p.wheelbase, p.track, p.steer, p.ackermann)
    m = kin.axle_mismatch(p.wheelbase, p.track, left, right)
    om = p.speed * math.tan(m.equivalent_steer) / p.wheelbase
    h, l = 0.5 * p.track, p.wheelbase
    xy = np.array([[l, h], [l, -h], [0.0, h], [0.0, -h]])
    steer = np.array([left, right, 0.0, 0.0])
    vel = np.column_stack([p.speed - om * xy[:, 1], om * xy[:, 0]])  # rigid body: v_O + Ω × r
    along, side = paths.along_side(vel, steer)  # rolling, and sideways (scrub)
    for arr in (xy, steer, vel, along, side):
        arr.flags.writeable = False
    return Model(left, right, m, om, _front_meet(l, h, left, right), xy, steer, vel, along, side)


def _front_meet(l: float, h: float, left: float, right: float) -> tuple[float, float] | None:
    """Body-frame point where the two front axle lines cross (None when parallel)."""
    nl, nr = v.heading_normal(left), v.heading_normal(right)
    a = np.column_stack([nl, -nr])
    if abs(float(np.linalg.det(a))) < 1e-12:
        return None
    t = np.linalg.solve(a, np.array([0.0, -2.0 * h]))
    pt = np.array([l, h]) + t[0] * nl
    return float(pt[0]), float(pt[1])


def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """The body turns about the best common ICR (exact arc, ``car_step``); each wheel's roll
    angle integrates its contact speed along its heading divided by r."""
    m: Model = p.model
    s = STATE.view(state)
    pose = kin.car_step((s.x, s.y, s.psi), p.speed, m.mismatch.equivalent_steer, p.wheelbase, dt)
    rolls = s.rolls + m.along / WHEEL_RADIUS * dt
    return STATE.pack(x=pose[0], y=pose[1], psi=pose[2], rolls=rolls)


def _cot(a: float) -> float:
    return math.cos(a) / math.sin(a)


def _cot_diff(p: Params, steer: float) -> tuple[float, float, float | None]:
    """(|φ_i|, |φ_o|, cot φ_o − cot φ_i) of the blended angles at the centre-wheel angle
    ``steer`` (None when straight). The difference is sin(φ_i − φ_o) / (sin φ_o sin φ_i) with
    φ_i − φ_o not found by subtracting two nearly equal angles (that loses all digits at tiny
    φ): the blend is linear, so it is the blend times the Ackermann value, and
    tan φ_i,o = l / (R ∓ d/2) with R = l cot φ give
    tan(φ_i − φ_o) = d l sin²φ / (l² − (d/2)² sin²φ)."""
    inner, outer = kin.steering_blend(p.wheelbase, p.track, abs(steer), p.ackermann)
    if abs(steer) < STRAIGHT or inner <= 0.0 or outer <= 0.0:
        return abs(inner), abs(outer), None
    s2 = math.sin(steer) ** 2
    full = math.atan2(p.track * p.wheelbase * s2, p.wheelbase**2 - (0.5 * p.track) ** 2 * s2)
    toe = p.ackermann / 100.0 * full
    return inner, outer, math.sin(toe) / math.sin(outer) / math.sin(inner)


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    m: Model = p.model
    mm = m.mismatch
    # below STRAIGHT (1e-9 rad, 6e-8 °: far under the slider's resolution) the angles of the two
    # front wheels differ by less than float rounding, so the lesson calls it straight driving
    turning = abs(p.steer) >= STRAIGHT
    inner, outer, cot_diff = _cot_diff(p, p.steer)
    d_over_l = p.track / p.wheelbase
    gap = mm.rear_axle_gap if turning else None
    if not turning:
        status = "straight: no ICR, every wheel rolls"
    elif gap is not None and gap < 1e-9:
        status = "one ICR: all four axle lines meet, no scrub"
    elif m.meet is None:
        status = "no single ICR: the front axle lines are parallel, the tyres scrub"
    else:
        status = "no single ICR: the front axle lines miss the rear one, the tyres scrub"
    if turning and mm.radius is not None and abs(mm.radius) < 0.5 * p.track:
        status = (  # R < d/2: no car steers so; φ_i has passed 90° (the inner wheel points back)
            f"warning: C lies between the rear wheels (|R| = {abs(mm.radius):.2f} m < d/2 = "
            f"{0.5 * p.track:.2f} m): the inner front wheel is steered past 90° and the inner "
            f"rear wheel rolls backwards. {status}"
        )
    slips = dict(zip(("rl", "rr", "fl", "fr"), mm.slip_angles, strict=True))
    return {
        "status": status,
        "phi_left": m.left,
        "phi_right": m.right,
        "phi_inner": inner,
        "phi_outer": outer,
        "cot_diff": cot_diff,
        "d_over_l": d_over_l,
        "relation_error": None if cot_diff is None else cot_diff - d_over_l,
        "rear_axle_gap": gap,
        "front_meet_x": None if m.meet is None else m.meet[0],
        "equiv_steer": mm.equivalent_steer,
        "radius": mm.radius,
        "yaw_rate": m.yaw_rate,
        **{f"slip_{k}": slips[k] for k in WHEELS},
        "scrub_speed": float(np.max(np.abs(m.side))),
    }


# --------------------------------------------------------------------------- view
def _plot_data(p: Params) -> tuple[np.ndarray, ...]:
    """cot φ_o − cot φ_i against the centre-wheel angle (degrees) for the current blend, d/l,
    and the marker series: NaN but at the current φ (added to the samples if need be)."""
    s = np.linspace(MAX_STEER / PLOT_N, MAX_STEER, PLOT_N)
    phis = np.concatenate([-s[::-1], s])
    if abs(p.steer) >= STRAIGHT and not np.any(np.abs(phis - p.steer) < 1e-9):
        phis = np.sort(np.append(phis, p.steer))
    y = np.array([_cot_diff(p, float(a))[2] for a in phis], dtype=float)
    here = np.where(np.abs(phis - p.steer) < 1e-9, y, np.nan)
    return np.degrees(phis), y, np.full_like(phis, p.track / p.wheelbase), here


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h = v.add_vehicle(sc, WHEELS, WHEEL_RADIUS, WHEEL_WIDTH, chassis=6)
    h["seat"] = v.add_body(sc, "/robot/seat", 0.45, 0.3, 0.12, position=(0.6, 0.0, 0.32))
    a = "/robot/ackermann"  # the construction, in the body frame
    h |= v.add_icr_marks(sc, a, radius=0.11, label_z=0.4, axle_thickness=2.5)
    h["cross"] = [v.add_marker(sc, f"{a}/cross_{k}", color=v.SLIP, radius=0.07) for k in "lr"]
    h["gap_label"] = v.add_label(sc, f"{a}/gap_label", "gap", (0.0, 0.0, 0.5))
    h["meet"] = v.add_marker(sc, f"{a}/front_meet", color=v.GHOST, radius=0.08)
    h["meet_label"] = v.add_label(sc, f"{a}/front_meet_label", "front lines meet")
    h["vel"] = v.add_arrows(sc, f"{a}/velocities", 4, radius=0.025)
    h["slip"] = v.add_arrows(sc, f"{a}/slip", 4, color=v.SLIP, radius=0.025)
    h["trail"] = v.add_trail(sc, "/ackermann/trail")
    dot = {"width": 0, "points": {"show": True, "size": 11, "space": 0, "fill": f"rgb{v.ICR}"}}
    curves = (("cot φ_o − cot φ_i", v.SLIP), ("d / l", v.BODY), ("now", v.ICR, dot))
    h["plot"] = view.add_plot(MAIN_PLOT, "φ (°)", curves, height=170, y_range="data")
    h["plot_key"] = None
    return h


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    """The car and its trail move; the construction and the plot change with the parameters."""
    m: Model = p.model
    s = STATE.view(state)
    wheels = zip(WHEELS, m.xy[:, 0], m.xy[:, 1], m.steer, s.rolls, strict=True)
    v.draw_vehicle(h, (s.x, s.y, s.psi), wheels, m, lambda: _draw_construction(h, p, m), history)
    key = (p.wheelbase, p.track, p.ackermann, p.steer)  # the marker moves with φ
    if h["plot_key"] != key:
        h["plot_key"] = key
        h["plot"].data = _plot_data(p)


def _draw_construction(h: dict[str, Any], p: Params, md: Model) -> None:
    """Chassis, axle lines, C and its circle, where the front lines cross the rear one or each
    other, and the velocity and scrub arrows, in the body frame (rear-axle midpoint origin)."""
    m = md.mismatch
    l, hh = p.wheelbase, 0.5 * p.track
    axles = [[(0.0, -hh), (0.0, hh)], [(l, -hh), (l, hh)]]
    outline = np.concatenate([v.rect_segments(-0.25, l + 0.25, hh + 0.12), axles])
    v.set_segments(h["chassis"], outline, z=WHEEL_RADIUS + 0.05)

    # where each front axle line crosses the rear axle line (body y), clamped
    crossings: list[float | None] = []
    front_segs = []
    for p0, a in zip(md.xy[:2], md.steer[:2], strict=True):
        sa = math.sin(a)
        nb = np.array([-sa, math.cos(a)])
        if abs(sa) < 1e-9:  # parallel to the rear axle line
            crossings.append(None)
            lo, hi = -3.0, 3.0
        else:
            t = l / sa
            crossings.append(None if abs(t) > FAR else float(p0[1] + t * math.cos(a)))
            t = max(-FAR, min(FAR, t))
            lo, hi = min(t, 0.0) - 0.5, max(t, 0.0) + 0.5
        front_segs.append([p0 + lo * nb, p0 + hi * nb])
    ts = [-hh, hh] + [c for c in crossings if c is not None]
    icr = m.radius if m.radius is not None and abs(m.radius) < FAR else None
    if icr is not None:
        ts.append(icr)
    t0, t1 = min(ts) - 0.5, max(ts) + 0.5
    if m.radius is None:
        t0, t1 = min(t0, -3.0), max(t1, 3.0)
    v.set_segments(h["axles"], np.array([[(0.0, t0), (0.0, t1)], *front_segs]))

    h["icr"].show(None if icr is None else (0.0, icr))

    gap = m.rear_axle_gap
    show_cross = gap is not None and gap > 1e-6
    for mk, cy in zip(h["cross"], crossings, strict=True):
        mk.visible = show_cross and cy is not None
        if cy is not None:
            mk.position = (0.0, cy, 0.07)
    known = [cy for cy in crossings if cy is not None]
    h["gap_label"].visible = show_cross and len(known) == 2
    if show_cross and len(known) == 2 and gap is not None:
        h["gap_label"].position = (0.0, 0.5 * (known[0] + known[1]), 0.85)
        h["gap_label"].text = f"gap {gap:.2f} m"

    meet = md.meet
    show_meet = meet is not None and abs(meet[0]) > 1e-6 and math.hypot(*meet) < FAR
    h["meet"].visible = h["meet_label"].visible = show_meet
    if show_meet and meet is not None:
        h["meet"].position = (*meet, 0.08)
        h["meet_label"].position = (*meet, 0.45)

    normals = v.heading_normal(md.steer)
    v.set_arrows(h["vel"], md.xy, ARROW_SCALE * md.vel, z=0.06)
    v.set_arrows(h["slip"], md.xy, SLIP_SCALE * md.side[:, None] * normals, z=0.08)
    h["slip"].visible = bool(np.max(np.abs(md.side)) > 1e-6)


# --------------------------------------------------------------------------- checks
def _last(traj: Trajectory, name: str) -> float:
    return float(traj.readouts[name][-1])


def _check_meet(traj: Trajectory, rerun: Rerun) -> CheckResult:
    """From the wheel-angle readouts alone: the relation and where the axle lines meet."""
    p = traj.params
    fi, fo = _last(traj, "phi_inner"), _last(traj, "phi_outer")
    rel = _cot(fo) - _cot(fi) - p.track / p.wheelbase
    # intersect each front axle line with the rear axle line x = 0 (left turn: inner = left)
    h, l = 0.5 * p.track, p.wheelbase
    miss = abs((h + l * _cot(fi)) - (-h + l * _cot(fo)))
    worst_slip = max(float(np.max(np.abs(traj.readouts[f"slip_{k}"]))) for k in WHEELS)
    ok = abs(rel) < 1e-9 and miss < 1e-9 and worst_slip < 1e-9
    got = f"relation error {rel:.1e}, lines miss by {miss:.1e} m, max slip {worst_slip:.1e} rad"
    return CheckResult(ok, got, "cot φ_o − cot φ_i = d/l, lines meet (< 1e-9), no slip")


def _path_slip(traj: Trajectory, k: str) -> np.ndarray:
    """Side-slip angle of wheel k measured from the integrated path (central differences)."""
    m: Model = traj.params.model
    i, x, y, psi = WHEELS.index(k), traj.state("x"), traj.state("y"), traj.state("psi")
    vel = paths.central_velocity(paths.body_point_path(x, y, psi, *m.xy[i]), traj.t)
    along, side = paths.along_side(vel, psi[1:-1] + m.steer[i])
    return np.arctan2(side, along)


def _check_scrub(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    meas = {k: float(np.median(_path_slip(traj, k))) for k in WHEELS}
    read = {k: _last(traj, f"slip_{k}") for k in WHEELS}
    front, rear = max(abs(meas["fl"]), abs(meas["fr"])), max(abs(meas["rl"]), abs(meas["rr"]))
    agree = max(abs(meas[k] - read[k]) for k in WHEELS)
    bigger = readouts(traj.states[-1], p.replace(steer=2.0 * p.steer))
    front2 = max(abs(bigger["slip_fl"]), abs(bigger["slip_fr"]))
    gap = _last(traj, "rear_axle_gap")
    ok = front > math.radians(0.2) and rear < 1e-6 and agree < 1e-5 and front2 > 1.5 * front
    want = "front slip > 0.2° and matches, rear 0, grows with φ, lines miss"
    got = (
        f"front slip {math.degrees(front):.3f}° (path) vs readout, diff {agree:.1e} rad; rear "
        f"{rear:.1e}; at 2φ: {math.degrees(front2):.3f}°; gap {gap:.3f} m"
    )
    return CheckResult(ok and gap > 0.05, got, want)


def _check_mirror(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    other = rerun({**p, "steer": -p.steer}, traj.t[-1])
    dx = float(np.max(np.abs(other.state("x") - traj.state("x"))))
    dy = float(np.max(np.abs(other.state("y") + traj.state("y"))))
    dpsi = float(np.max(np.abs(other.state("psi") + traj.state("psi"))))
    ds = max(
        abs(_last(other, "slip_fl") + _last(traj, "slip_fr")),
        abs(_last(other, "phi_left") + _last(traj, "phi_right")),
    )
    worst = max(dx, dy, dpsi, ds)
    got = f"max mismatch of mirrored run {worst:.1e}"
    return CheckResult(worst < 1e-9, got, "x equal, y, ψ, angles and slips mirrored (< 1e-9)")


# fmt: off
CHECKS = (
    Check("true Ackermann: one C",
          "Set Ackermann 100 %, l = 1.7 m, d = 1.1 m, φ = 28°: all four axle lines meet at C on "
          "the rear axle line, cot φ_o − cot φ_i equals d/l = 0.647 (not the slide's printed "
          "cot φ_i − cot φ_o) and no magenta scrub arrows appear.",
          {"wheelbase": 1.7, "track": 1.1, "steer": math.radians(28), "ackermann": 100.0}, 1.0,
          _check_meet),
    Check("parallel steering scrubs",
          "Set Ackermann 0 % (parallel) at φ = 15°: the front axle lines miss each other on the "
          "rear axle line, the front wheels slip sideways (magenta arrows, about 1.4°), and the "
          "slip grows when you steer to 30°.",
          {"wheelbase": 1.4, "track": 0.9, "steer": math.radians(15), "ackermann": 0.0}, 1.0,
          _check_scrub),
    Check("right mirrors left",
          "At 60 % Ackermann steer +22° and then −22°: the path, angles and slips are mirror "
          "images (left and right wheels swap roles).",
          {"wheelbase": 1.3, "track": 0.9, "steer": math.radians(22), "ackermann": 60.0}, 3.0,
          _check_mirror),
)
# fmt: on


# --------------------------------------------------------------------------- exercises
def _recent(traj: Trajectory) -> Trajectory:
    """The part of the run since the last parameter change (the present settings)."""
    t0 = traj.param_timeline[-1][0] if traj.param_timeline else -math.inf
    m = traj.t >= t0 - 1e-9
    rs = {k: r[m] for k, r in traj.readouts.items()}
    return dataclasses.replace(traj, t=traj.t[m], states=traj.states[m], readouts=rs)


def _front_slip(traj: Trajectory) -> float | None:
    """The larger front-wheel side slip [rad] measured from the path since the last change
    (median over the samples), or None when the car has not driven a second with them."""
    run = _recent(traj)
    if len(run.t) < 30 or abs(traj.params.speed) < 0.05:
        return None
    return max(abs(float(np.median(_path_slip(run, k)))) for k in ("fl", "fr"))


DRIVE = ("drive for a second with these settings.", "press Play, Speed v ≠ 0")


def _ex_one_centre(traj: Trajectory) -> Verdict:
    p = traj.params
    gap, deg, slip = p.model.mismatch.rear_axle_gap, math.degrees(abs(p.steer)), _front_slip(traj)
    if not any(pp.ackermann < 100.0 for _, pp in traj.param_timeline):
        return not_yet("this run has not steered off Ackermann yet.", "press Parallel steering")
    if deg < 10.0 - 1e-9 or gap is None or gap > 1e-4:
        gap_text = "none" if gap is None else f"{gap:.4f} m"
        return not_yet(f"steering {deg:.0f}°, the gap is {gap_text}.", "steer ≥ 10°, blend up")
    if slip is None:
        return not_yet(*DRIVE)
    return yes(
        f"the axle lines meet at C (gap {gap:.4f} m) and the measured front-wheel slip "
        f"is {math.degrees(slip):.4f}°: every wheel rolls on a circle about C."
    )


def _ex_scrub(traj: Trajectory) -> Verdict:
    p, slip = traj.params, _front_slip(traj)
    if p.ackermann > 0.0:
        return not_yet(f"the blend is at {p.ackermann:.0f} %.", "set Ackermann to 0 % first")
    if slip is None:
        return not_yet(*DRIVE)
    if math.degrees(slip) > 5.0:
        return yes(f"the path shows a front tyre slipping sideways at {math.degrees(slip):.2f}°.")
    return not_yet(f"the front tyres slip at most {math.degrees(slip):.2f}°.", "steer harder")


def _ex_circle(traj: Trajectory) -> Verdict:
    p = traj.params
    r_set = p.model.mismatch.radius if abs(p.steer) >= STRAIGHT else None
    if r_set is None or abs(abs(r_set) - 3.0) > 0.1:  # the settings first: no waiting for that
        now = "no circle" if r_set is None else f"{abs(r_set):.3f} m"
        phi = math.degrees(math.atan(p.wheelbase / 3.0))
        return not_yet(
            f"'Turning radius R' reads {now} with these settings, not 3.0 m (± 0.1 m).",
            f"R = l cot φ at 100 %: with l = {p.wheelbase:.2f} m, φ ≈ {phi:.1f}° gives 3 m",
        )
    run = _recent(traj)
    turned = math.degrees(float(np.ptp(run.state("psi")))) if len(run.t) else 0.0
    if turned < 90.0:
        return not_yet(f"the car has turned {turned:.0f}° with these settings.", "Play, wait")
    _, _, r = paths.fit_circle(np.column_stack([run.state("x"), run.state("y")]))
    if abs(r - 3.0) <= 0.1:
        return yes(f"the rear-axle midpoint drove a circle of radius {r:.3f} m.")
    return not_yet(f"the measured circle has radius {r:.3f} m.", "R = l cot φ: change φ")


# fmt: off
EXERCISES = (
    Exercise("one-centre", "Press 'Parallel steering (0 %)' and steer at least 10°, then find "
             "the Ackermann % at which the inner and outer front wheels' circles share one "
             "centre (Gap of front lines on rear axle line 0.0000 m), and drive a second.",
             _ex_one_centre, "each front wheel rolls about where its axle line crosses the "
             "rear axle line"),
    Exercise("parallel-scrub", "With Ackermann at 0 % (parallel steering), find a Steering "
             "angle φ at which a front tyre slips sideways by more than 5° (Side slip front-left "
             "/ front-right), and drive a second.", _ex_scrub, "scrub grows with φ"),
    Exercise("circle-3m", "Drive the rear-axle midpoint on a circle of radius 3.0 m (± 0.1 m; "
             "the readout 'Turning radius R'): set φ, then Play for a quarter turn.", _ex_circle,
             "R = l cot φ at 100 %"),
)
# fmt: on


def equation(state: np.ndarray, p: Params) -> str:
    inner, outer, diff = _cot_diff(p, p.steer)
    d_l = p.track / p.wheelbase
    ref = f"d / l = {p.track:.2f} m / {p.wheelbase:.2f} m = {d_l:.3f}"
    if diff is None:
        return f"straight ahead (φ = 0): no turn, no centre C; {ref}"
    rel = "=" if abs(diff - d_l) < 5e-4 else "<" if diff < d_l else ">"
    return (
        f"cot φ_o − cot φ_i = cot {math.degrees(outer):.2f}° − cot {math.degrees(inner):.2f}° = "
        f"{_cot(outer):.3f} − {_cot(inner):.3f} = {diff:.3f}  \n{rel} {ref}"
        + ("" if rel == "=" else ": the axle lines miss, the tyres scrub")
    )


# --------------------------------------------------------------------------- actions
ACTIONS = (
    Action.preset("parallel", "Parallel steering (0 %)", "Both wheels at φ", ackermann=0.0),
    Action.preset("ackermann", "True Ackermann (100 %)", ackermann=100.0),
    Action.preset("straight", "Straight (φ = 0)", steer=0.0),
    Action.preset("full_left", "Full left (φ = 40°)", steer=MAX_STEER),
)

DT = 0.01
ORDER = 20
CAMERA = ((2.2, -1.4, 3.0), (2.1, 1.8, 0.0))  # the camera follows the robot from here
MAIN_PLOT = "cot φ_o − cot φ_i against steering"
FOLLOW = "/robot"
