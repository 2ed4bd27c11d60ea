"""# Rolling without slipping

A disk rolling on the plane (slides 10–11): its contact point can never move sideways,
ẋ sin φ − ẏ cos φ = 0, yet it can reach every pose (x, y, φ). Drive it by hand or let a scripted
parking manoeuvre reach a target beside it, and see why the constraint restricts velocities, not
configurations (it is non-holonomic).

A disk (an upright wheel) rolls on the plane. Its configuration is the contact point (x, y) and
the heading φ of the disk, q = (x, y, φ). The wheel's own rotation angle θ (the yellow spoke)
follows from the distance rolled, r θ = ∫ v dt, and is not needed for the kinematics.

## The constraint

Rolling without slipping means the contact point cannot move sideways, along the axle. Its
velocity component across the heading must vanish (slide 10):

  ẋ sin φ − ẏ cos φ = 0

The disk is driven by two inputs, the forward speed v and the steering (turning) rate ω
(slide 11):

  ẋ = v cos φ,  ẏ = v sin φ,  dφ/dt = ω

and every such motion satisfies the constraint: (v cos φ) sin φ − (v sin φ) cos φ = 0.

The readout **ẋ sin φ − ẏ cos φ** is not that identity: it is measured from the *integrated
path*, with finite differences between consecutive simulation states (ẋ ≈ Δx/Δt, ẏ ≈ Δy/Δt,
φ at the middle of the step). It stays at zero (to rounding, ~1e-16 m/s) whatever you do with
the sliders: the grey axle line through the contact point is the direction the disk can never
move along.

## Why it cannot be integrated (slide 11)

Suppose the constraint could be integrated to a relation between the coordinates,
f(x, y, φ) = 0. Then only two of x, y, φ would be free: choosing x and y would fix φ. At
x = y = 0, say, only one heading φ* would be allowed. But set v = 0 and ω ≠ 0: the disk
spins about the normal through its contact point and takes **every** heading at the same
(x, y). So no such f exists: the constraint is **non-holonomic**.

It restricts the **velocities** dq/dt (at each instant the disk can only roll along its heading or
turn), not the **configurations** q: every pose (x, y, φ) can be reached. The price is that
you may need several manoeuvres, alternating v and ω, to get sideways.

## Park here

The ghost disk and arrow are a target pose (the "target" sliders). Drive there by hand with
the buttons (forward, back, turn left, turn right, stop) or the v and ω sliders (click a slider
and use the arrow keys). The readouts give the distance and the heading error; the status
says **parked!** within 2 cm and 2°.

**Scripted parallel parking** does it for you from wherever the disk is: turn on the spot
toward the target (or away from it, then reverse, whichever turn is smaller), drive straight
to it, turn on the spot to the target heading. Only pure rolling (ω = 0) and pure turning
(v = 0) are used, so the constraint holds at every instant, and yet the disk arrives beside
where it started, a move no single admissible velocity could make. While the manoeuvre runs
the v and ω sliders are ignored; any drive button cancels it.

## What you see

- orange trail: the contact point's path; blue arrow: the heading φ; green arrow: the
  velocity of the contact point (from the path);
- grey arrow and grey curve: the velocity you command (v along the heading) and the path the
  disk will roll with your v and ω (one full circle, or the next 5 s); they change as soon as
  you move a slider, even while the run is paused;
- grey line: the axle line, the forbidden direction of motion;
- the chart: the contact point's velocity split along the heading (ẋ cos φ + ẏ sin φ, the
  rolling speed v) and across it (ẋ sin φ − ẏ cos φ), against time. The first follows your v;
  the second stays flat at zero whatever you do.

Disk radius r = 0.3 m. Manoeuvre speed 0.5 m/s, turning rate 1 rad/s. Source: A. Ghosal,
*Robotics: basics and advanced concepts*, NPTEL 2020, slides 10–11.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import kinematics as kin
from wmr_lab.physics import paths

RADIUS = 0.3  # m, disk radius (only for the rolling angle and the picture)
WIDTH = 0.06  # m
PARK_SPEED = 0.5  # m/s, scripted manoeuvre: driving speed
PARK_TURN = 1.0  # rad/s, scripted manoeuvre: turning rate
DRIVE_SPEED = 0.6  # m/s, the "forward"/"back" buttons
DRIVE_TURN = 0.8  # rad/s, the "turn left"/"turn right" buttons
PARKED_DISTANCE = 0.02  # m
PARKED_HEADING = math.radians(2)
ARROW_SCALE = 1.0  # m of arrow per m/s
PLOT_WINDOW = 20.0  # s of history in the chart
PLOT_POINTS = 400
PREDICT_SECONDS = 5.0  # the predicted path: one full circle at most, or this long

DT = 0.01
ORDER = 30
CAMERA = ((0.2, -3.6, 3.4), (1.6, 1.0, 0.0))
MAIN_PLOT = "Contact-point velocity along and across the heading"
FOLLOW = "/robot"

# fmt: off
PARAMS = (
    number("v", "Forward speed v", "m/s", -1.5, 1.5, 0.05, 0.6, "Rolling speed along the heading"),
    number("omega", "Steering rate ω", "rad/s", -2.0, 2.0, 0.05, 0.4,
           "Turning rate about the normal through the contact point; positive turns left"),
    number("target_x", "Target x", "m", -5.0, 5.0, 0.05, 2.0, "Where to park: contact point x"),
    number("target_y", "Target y", "m", -5.0, 5.0, 0.05, 1.2, "Where to park: contact point y"),
    number("target_phi", "Target heading", "rad", -math.pi, math.pi, math.radians(1), 0.0,
           "Where to park: heading", degrees=True),
)
# fmt: on

STATE = StateLayout(
    ("pose", ("x", "y", "phi")),
    "roll",  # wheel rotation angle θ = distance rolled / r
    ("velocity", ("vx_fd", "vy_fd")),  # Δx/Δt, Δy/Δt over the last step
    "phi_mid",  # φ at the middle of the last step
    "mode",  # 0 driven by the sliders, 1 scripted manoeuvre
    "k",  # manoeuvre clock: steps done since the manoeuvre started
    ("start", ("sx", "sy", "sphi")),  # manoeuvre start pose
    ("goal", ("tx", "ty", "tphi")),  # manoeuvre target pose
    "leg",  # manoeuvre leg of the last step (1, 2, 3; 0 = none)
)

READOUTS = (
    Readout("status", "Status"),
    Readout("residual", "ẋ sin φ − ẏ cos φ (from the path)", "m/s", 9),
    Readout("speed", "Contact-point speed (from the path)", "m/s"),
    Readout("radius", "Turning radius v/ω", "m"),
    Readout("x", "x", "m"),
    Readout("y", "y", "m"),
    degrees_readout("phi", "Heading φ (wrapped)", 1),
    turns_readout("roll", "Wheel rotation θ"),
    Readout("distance", "Distance to target", "m"),
    degrees_readout("heading_error", "Heading error to target", 1),
)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


# --------------------------------------------------------------------------- manoeuvre
def plan(
    start: tuple[float, float, float], target: tuple[float, float, float], dt: float
) -> list[tuple[int, float, float, str]]:
    """The scripted manoeuvre as legs (steps, v, ω, description) of constant inputs.

    Turn on the spot to face the target (or to face away from it and reverse, whichever turn
    is smaller), drive straight to it, turn on the spot to the target heading. Each leg lasts a
    whole number of steps of ``dt`` (its rate scaled down slightly to fit), so inputs switch
    only between steps and the pose at the end is exact for any dt.
    """
    sx, sy, sphi = start
    tx, ty, tphi = target
    dx, dy = tx - sx, ty - sy
    dist = math.hypot(dx, dy)
    turn1, drive = 0.0, 0.0
    if dist > 1e-9:
        turn1 = _wrap(math.atan2(dy, dx) - sphi)
        drive = dist
        if abs(turn1) > 0.5 * math.pi:
            turn1 = _wrap(turn1 + math.pi)
            drive = -dist
    turn2 = _wrap(tphi - (sphi + turn1))
    legs: list[tuple[int, float, float, str]] = []
    for amount, rate, kind in (
        (turn1, PARK_TURN, "turning on the spot toward the target"),
        (drive, PARK_SPEED, "driving straight" + (" (reversing)" if drive < 0 else "")),
        (turn2, PARK_TURN, "turning on the spot to the target heading"),
    ):
        n = math.ceil(abs(amount) / rate / dt - 1e-9) if abs(amount) > 1e-12 else 0
        if n <= 0:
            continue
        u = amount / (n * dt)
        legs.append((n, 0.0, u, kind) if rate == PARK_TURN else (n, u, 0.0, kind))
    return legs


def _manoeuvre_inputs(s: Any, dt: float) -> tuple[float, float, bool, int]:
    """(v, ω, last step?, leg number from 1) of the scripted manoeuvre at the state's clock
    (``s``: a view of the state)."""
    legs = plan(s.start, s.goal, dt)
    k = int(round(s.k))
    total = sum(n for n, *_ in legs)
    start = 0
    for i, (n, vel, rate, _kind) in enumerate(legs):
        if k < start + n:
            return vel, rate, k + 1 >= total, i + 1
        start += n
    return 0.0, 0.0, True, 0


# --------------------------------------------------------------------------- physics
def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Slide-11 disk kinematics (exact arc for constant v, ω over the step)."""
    s = STATE.view(state)
    x, y, phi = (float(q) for q in s.pose)
    script: dict[str, float] = {}
    if s.mode >= 0.5:
        vel, rate, last, leg = _manoeuvre_inputs(s, dt)
        script = {"k": s.k + 1.0, "leg": float(leg), "mode": 0.0 if last else 1.0}
    else:
        vel, rate = float(p.v), float(p.omega)
    x1, y1, phi1 = kin.disk_step((x, y, phi), vel, rate, dt)
    if dt > 0.0:
        script.update(vx_fd=(x1 - x) / dt, vy_fd=(y1 - y) / dt, phi_mid=0.5 * (phi + phi1))
    return STATE.replace(state, pose=(x1, y1, phi1), roll=s.roll + vel * dt / RADIUS, **script)


def _status(s: Any, distance: float, heading_err: float) -> str:
    if s.mode >= 0.5:
        legs = plan(
            s.start, s.goal, DT
        )  # only which legs exist matters here, not their step counts
        leg = min(max(int(round(s.leg)), 1), max(len(legs), 1))
        kind = legs[leg - 1][3] if legs else "starting"
        return f"scripted, leg {leg} of {len(legs)}: {kind}"
    if distance < PARKED_DISTANCE and abs(heading_err) < PARKED_HEADING:
        return "parked!"
    return "not parked: drive to the ghost disk"


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    s = STATE.view(state)
    distance = math.hypot(p.target_x - s.x, p.target_y - s.y)
    heading_err = _wrap(p.target_phi - s.phi)
    return {
        "status": _status(s, distance, heading_err),
        "residual": float(kin.disk_constraint(s.vx_fd, s.vy_fd, s.phi_mid)),
        "speed": math.hypot(s.vx_fd, s.vy_fd),
        "radius": p.v / p.omega if abs(p.omega) > 1e-9 else None,
        "x": s.x,
        "y": s.y,
        "phi": _wrap(s.phi),
        "roll": s.roll,
        "distance": distance,
        "heading_error": heading_err,
    }


# --------------------------------------------------------------------------- view
def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h: dict[str, Any] = {"robot": sc.add_frame("/robot", show_axes=False)}
    h["wheel"] = v.add_wheel(sc, "/robot/disk", RADIUS, WIDTH, color=v.BODY)
    h["axle"] = v.add_segments(sc, "/robot/axle_line", 1, color=v.AXLE_LINE, thickness=2.0)
    h["heading"] = v.add_arrows(sc, "/disk/heading", 1, color=(40, 60, 150), radius=0.03)
    h["velocity"] = v.add_arrows(sc, "/disk/velocity", 1, color=v.VELOCITY, radius=0.04)
    h["plan"] = sc.add_frame("/disk/plan", show_axes=False)  # posed like the disk
    h["command"] = v.add_arrows(sc, "/disk/plan/commanded", 1, color=v.GHOST, radius=0.06)
    h["predicted"] = v.add_polyline(sc, "/disk/plan/predicted", color=v.GHOST, thickness=2.0)
    h["trail"] = v.add_trail(sc, "/disk/trail")
    h["target"] = sc.add_frame("/target", show_axes=False)
    sc.add_cylinder(
        "/target/disk",
        radius=RADIUS,
        height=WIDTH,
        color=v.GHOST,
        opacity=0.35,
        wxyz=v.quat_axis("x", math.pi / 2),
        position=(0.0, 0.0, RADIUS),
    )
    arrow = v.add_arrows(sc, "/target/heading", 1, color=v.GHOST, radius=0.03)
    v.set_arrows(arrow, np.zeros((1, 2)), np.array([[0.7, 0.0]]), z=0.02)
    h["target_label"] = v.add_label(sc, "/target/label", "park here", (0.0, 0.0, 0.75))
    series = (("along: ẋ cos φ + ẏ sin φ", v.VELOCITY), ("across: ẋ sin φ − ẏ cos φ", v.SLIP))
    h["plot"] = view.add_plot(MAIN_PLOT, "t (s)", series, y_label="m/s", y_range=(-1.6, 1.6))
    return h


def predicted_path(vel: float, rate: float, n: int = 64) -> np.ndarray:
    """(n, 2) points of the path from the origin, heading 0, with constant v and ω (slide 11's
    exact arc): one full circle, or PREDICT_SECONDS if that is shorter."""
    span = min(2.0 * math.pi / abs(rate), PREDICT_SECONDS) if rate else PREDICT_SECONDS
    pts, q = [(0.0, 0.0)], (0.0, 0.0, 0.0)
    for _ in range(n - 1):
        q = kin.disk_step(q, vel, rate, span / (n - 1))
        pts.append(q[:2])
    return np.array(pts)


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    s = STATE.view(state)
    v.set_pose(h["robot"], s.x, s.y, s.phi)
    v.set_pose(h["plan"], s.x, s.y, s.phi)
    h["wheel"].set(0.0, 0.0, 0.0, s.roll)
    v.set_segments(h["axle"], np.array([[[0.0, -1.2], [0.0, 1.2]]]), z=0.01)
    at, e = np.array([[s.x, s.y]]), np.array([[math.cos(s.phi), math.sin(s.phi)]])
    v.set_arrows(h["heading"], at, 0.7 * e, z=2 * RADIUS + 0.08)
    v.set_arrows(h["velocity"], at, np.array([s.velocity]) * ARROW_SCALE, z=0.06)
    v.set_pose(h["target"], p.target_x, p.target_y, p.target_phi)
    manual = s.mode < 0.5  # the sliders drive the disk (not the scripted manoeuvre)
    h["command"].visible = h["predicted"].visible = manual
    if manual and h.get("predicted_for") != (p.v, p.omega):
        h["predicted_for"] = (p.v, p.omega)
        v.set_arrows(h["command"], np.zeros((1, 2)), np.array([p.v * ARROW_SCALE, 0.0]), z=0.03)
        v.set_polyline(h["predicted"], predicted_path(p.v, p.omega), z=0.015)
    if history is not None and len(history) >= 2:
        h["trail"].update(history, history.states[:, :2])  # x, y
        t = history.t
        first = int(np.searchsorted(t, t[-1] - PLOT_WINDOW))
        idx = np.unique(np.linspace(first, len(t) - 1, PLOT_POINTS).astype(int))
        if len(idx) >= 2:
            h["plot"].data = (t[idx].copy(), *along_across(history.states[idx]))


def along_across(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The recorded contact-point velocity (Δx/Δt, Δy/Δt of each step) along the heading and
    across it (the constraint's residual), φ at the middle of the step."""
    vx, vy = states[:, STATE["vx_fd"]], states[:, STATE["vy_fd"]]
    phi = states[:, STATE["phi_mid"]]
    return vx * np.cos(phi) + vy * np.sin(phi), vx * np.sin(phi) - vy * np.cos(phi)


# --------------------------------------------------------------------------- checks
def path_residual(traj: Trajectory) -> np.ndarray:
    """ẋ sin φ − ẏ cos φ between consecutive recorded states (φ at the middle of each step).

    Pairs recorded at the same time (an action applied at t = 0 records a sample) are skipped.
    """
    dt = np.diff(traj.t)
    keep = dt > 0.0
    vx = np.diff(traj.state("x"))[keep] / dt[keep]
    vy = np.diff(traj.state("y"))[keep] / dt[keep]
    phi = traj.state("phi")
    mid = (0.5 * (phi[1:] + phi[:-1]))[keep]
    return vx * np.sin(mid) - vy * np.cos(mid)


def _check_constraint(traj: Trajectory, rerun: Rerun) -> CheckResult:
    r_path = float(np.max(np.abs(path_residual(traj))))
    r_read = float(np.max(np.abs(traj.readouts["residual"])))
    travelled = float(np.sum(np.hypot(np.diff(traj.state("x")), np.diff(traj.state("y")))))
    turned = float(traj.state("phi")[-1] - traj.state("phi")[0])
    ok = r_path < 1e-9 and r_read < 1e-9 and travelled > 4.0 and turned > 3.0
    got = f"max |residual| {r_path:.1e} (path), {r_read:.1e} (readout); "
    got += f"rolled {travelled:.2f} m, turned {turned:.2f} rad"
    return CheckResult(ok, got, "< 1e-9 m/s while rolling > 4 m and turning > 3 rad")


def _check_park(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    dist = float(traj.readouts["distance"][-1])
    err = abs(float(traj.readouts["heading_error"][-1]))
    r = float(np.max(np.abs(path_residual(traj))))
    y_max = float(np.max(np.abs(traj.state("y"))))
    done = float(traj.state("mode")[-1]) < 0.5
    ok = dist < 1e-9 and err < 1e-9 and r < 1e-9 and done
    return CheckResult(
        ok,
        f"final distance {dist:.1e} m, heading error {err:.1e} rad, max |residual| {r:.1e} m/s "
        f"(max |y| on the way {y_max:.3f} m)",
        f"target ({p.target_x:g}, {p.target_y:g}, {math.degrees(p.target_phi):g}°) "
        "reached (< 1e-9), residual < 1e-9",
    )


def _check_spin(traj: Trajectory, rerun: Rerun) -> CheckResult:
    moved = float(np.max(np.hypot(traj.state("x"), traj.state("y"))))
    turned = float(traj.state("phi")[-1] - traj.state("phi")[0])
    expected = traj.params.omega * (traj.t[-1] - traj.t[0])
    ok = moved < 1e-12 and abs(turned - expected) < 1e-9
    return CheckResult(
        ok,
        f"max |(x, y)| {moved:.1e} m, φ changed by {turned:.4f} rad",
        f"(x, y) fixed, Δφ = ω t = {expected:.4f} rad",
    )


CHECKS = (
    Check(
        "constraint holds",
        "Set v = 0.9 m/s and ω = 0.7 rad/s: the disk circles (radius v/ω ≈ 1.29 m) and the "
        "readout ẋ sin φ − ẏ cos φ, measured from the path, stays at 0 (below 1e-9 m/s).",
        {"v": 0.9, "omega": 0.7},
        6.0,
        _check_constraint,
    ),
    Check(
        "parallel parking",
        "Set the target to x = 0, y = 1.3 m, heading 0° (beside the start) and press "
        "'Scripted parallel parking': the disk turns, drives, turns and stops exactly on the "
        "ghost (status 'parked!'), while the residual stays 0: velocities are restricted, "
        "poses are not.",
        {"target_x": 0.0, "target_y": 1.3, "target_phi": 0.0},
        7.0,
        _check_park,
        action="park",
    ),
    Check(
        "spin on the spot",
        "Set v = 0 and ω = 1.2 rad/s: the disk spins about its contact point, φ turns through "
        "206° in 3 s while (x, y) does not move: every φ is possible at one (x, y), so no "
        "f(x, y, φ) = 0 exists.",
        {"v": 0.0, "omega": 1.2},
        3.0,
        _check_spin,
    ),
)


# --------------------------------------------------------------------------- exercises
def _turned(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """Since the last change: the contact point (x, y) and |φ − φ at the change|."""
    i = traj.since_last_change()
    phi = traj.state("phi")[i:]
    return traj.states[i:, :2], np.abs(phi - phi[0]) if len(phi) else np.zeros(1)


def _judge_circle(traj: Trajectory) -> Verdict:
    xy, turned = _turned(traj)
    done = float(np.degrees(turned.max()))
    if done < 358.0:
        return not_yet(
            f"the disk has turned {done:.0f}° since your last change (360° needed).",
            "press Play and let it roll",
        )
    radius = paths.fit_circle(xy)[2]
    near = (turned > 1.5 * math.pi) & (turned < 2.5 * math.pi)
    back = float(np.min(np.hypot(*(xy[near] - xy[0]).T)))
    if abs(radius - 2.0) > 0.05 or back > 0.05:
        return not_yet(
            f"the disk rolled a circle of radius {radius:.2f} m (2 m wanted).",
            hint="the radius is v/ω: e.g. v = 1.00 m/s with ω = 0.50 rad/s",
        )
    return yes(
        f"the disk rolled a circle of radius {radius:.2f} m (fitted to its path) and after "
        f"360° came back within {back:.3f} m of where it started, rolling only along φ."
    )


def _judge_spin(traj: Trajectory) -> Verdict:
    xy, turned = _turned(traj)
    moved = float(np.max(np.hypot(*(xy - xy[0]).T)))
    done = float(np.degrees(turned.max()))
    if moved > 1e-3:
        return not_yet(
            f"the contact point moved {moved:.3f} m since your last change.",
            "set Forward speed v to 0 first",
        )
    if done < 360.0:
        return not_yet(
            f"the disk has turned {done:.0f}° on the spot (360° needed).",
            "set a Steering rate ω and press Play",
        )
    return yes(
        f"the heading φ went through {done:.0f}° while (x, y) stayed within {moved:.4f} m: "
        "every heading is possible at one point, so no relation f(x, y, φ) = 0 holds."
    )


def _judge_park(traj: Trajectory) -> Verdict:
    p, ro = traj.params, traj.readouts
    start = float(np.hypot(p.target_x - traj.states[0, 0], p.target_y - traj.states[0, 1]))
    dist, err = float(ro["distance"][-1]), math.degrees(abs(float(ro["heading_error"][-1])))
    if np.any(traj.state("mode") >= 0.5):
        return not_yet(
            "the scripted manoeuvre drove part of this run.",
            "press Restart and drive with the buttons or sliders only",
        )
    if start < 0.5:
        return not_yet(
            f"the target is only {start:.2f} m from the start.",
            "move the target at least 0.5 m away, then Restart",
        )
    if dist >= PARKED_DISTANCE or err >= math.degrees(PARKED_HEADING):
        return not_yet(
            f"distance to target {dist:.3f} m, heading error {err:.1f}°.",
            "turn to face the target, roll to it, then turn to its heading",
        )
    return yes(
        f"you parked by hand {dist:.3f} m and {err:.1f}° from the target, {start:.2f} m from "
        "the start, with rolling and turning only."
    )


EXERCISES = (
    Exercise(
        "full-circle",
        "Roll a full circle of radius 2 m: set 'Forward speed v' and 'Steering rate ω' so "
        "that 'Turning radius v/ω' reads 2.00 m, press Play and let the disk come back to "
        "where it started.",
        _judge_circle,
        "The grey curve shows the path before you press Play.",
    ),
    Exercise(
        "spin-on-the-spot",
        "Turn the disk through a full turn without moving its contact point: x and y must stay "
        "put while 'Heading φ (wrapped)' goes all the way round.",
        _judge_spin,
        "v = 0 and ω ≠ 0 (or the Turn left button).",
    ),
    Exercise(
        "park-by-hand",
        "Park on the ghost disk by hand, with Forward, Back, Turn left, Turn right or the v and "
        "ω sliders (not 'Scripted parallel parking'), until the status says 'parked!' ("
        "'Distance to target' below 0.02 m, 'Heading error to target' below 2°).",
        _judge_park,
        "You can never move sideways: turn, roll, turn.",
    ),
)


def _f(x: float, digits: int = 3) -> str:
    """x to ``digits`` decimals, never "-0.000"."""
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


def equation(state: np.ndarray, p: Params) -> str:
    """The no-slip constraint and v = r θ̇ with the velocity of the last step."""
    s = STATE.view(state)
    vx, vy, deg = s.vx_fd, s.vy_fd, _f(math.degrees(_wrap(s.phi_mid)), 1)
    along = vx * math.cos(s.phi_mid) + vy * math.sin(s.phi_mid)
    res = _f(kin.disk_constraint(vx, vy, s.phi_mid))
    return (
        f"ẋ sin φ − ẏ cos φ = {_f(vx)} m/s · sin {deg}° − {_f(vy)} m/s · cos {deg}° = {res} m/s"
        f"\nv = r θ̇ = {RADIUS:.2f} m · {_f(along / RADIUS)} rad/s = {_f(along)} m/s"
    )


# --------------------------------------------------------------------------- actions
def _drive(name: str, label: str, vel: float, rate: float, hint: str) -> Action:
    """A drive button: sets v and ω and cancels the scripted manoeuvre."""

    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
        return STATE.replace(state, mode=0.0, leg=0.0), {"v": vel, "omega": rate}

    return Action(name, label, apply, hint)


def _park(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
    """Start the scripted manoeuvre from the disk's pose to the target."""
    goal = (p.target_x, p.target_y, p.target_phi)
    s = STATE.replace(state, mode=1.0, k=0.0, leg=0.0, start=STATE.view(state).pose, goal=goal)
    return s, {"v": 0.0, "omega": 0.0}


# fmt: off
ACTIONS = (
    _drive("forward", "Forward", DRIVE_SPEED, 0.0, f"v = {DRIVE_SPEED} m/s, ω = 0"),
    _drive("back", "Back", -DRIVE_SPEED, 0.0, f"v = −{DRIVE_SPEED} m/s, ω = 0"),
    _drive("left", "Turn left", 0.0, DRIVE_TURN,
           f"Turn on the spot: v = 0, ω = {DRIVE_TURN} rad/s"),
    _drive("right", "Turn right", 0.0, -DRIVE_TURN,
           f"Turn on the spot: v = 0, ω = −{DRIVE_TURN} rad/s"),
    _drive("stop", "Stop", 0.0, 0.0, "v = 0, ω = 0"),
    Action("park", "Scripted parallel parking", _park,
           "Turn, drive, turn: reach the target pose using only admissible velocities"),
)
# fmt: on
