"""# Truck and trailer

A tractor pulling a trailer (slide 14): steer left and a trailer hitched behind the rear axle
first moves right, a non-minimum-phase response, measured live; on the axle or ahead of it, it
does not. Reverse and watch the hitch angle run away toward jackknife.

The tractor is a bicycle-equivalent car: rear-axle midpoint P₀, heading ψ₀, wheelbase l,
steering angle φ, speed v of P₀, so its yaw rate is dψ₀/dt = v tan φ / l and it turns about its
ICR C₀ on the rear axle line at l cot φ (slides 12–14).

The trailer hangs on a hitch H a distance **a behind the tractor's rear axle** (a > 0: behind,
as on most trucks with a tow ball; a = 0: on the axle, as on a fifth wheel over the rear axle;
a < 0: ahead of it). Its single axle P₁ sits a length L_t behind the hitch, heading ψ₁. The
trailer's wheels roll without side slip, like the disk of slide 10; that gives its heading rate

  dψ₁/dt = (v sin θ − a dψ₀/dt cos θ) / L_t,  hitch angle θ = ψ₀ − ψ₁

(wmr_lab.physics.kinematics.trailer_rates, integrated with RK4).

## Non-minimum phase (slide 14)

Drive straight and steer left. The tractor turns left at once, but a hitch *behind* the rear
axle swings **right** (the tractor's rear end pivots about C₀), so the trailer first yaws the
wrong way, dψ₁/dt = −a dψ₀/dt / L_t at θ = 0, and its axle moves right, about
a dψ₀/dt v t² / (2 L_t), before it follows the tractor left: "steering front wheel to the 'left'
results in 'right' motion of wheels on third axle: non-minimum phase system" (slide 14). A
driver watching the trailer sees it go the wrong way first. With the hitch on the axle (a = 0)
the trailer follows without a wrong-way phase; ahead of it (a < 0) it swings left at once.

The plot shows the trailer axle's lateral Y₁ (world Y: the rig starts along X) as the steering
starts; the readouts give the dip's size and duration, predicted (kinematics.trailer_wrong_way)
and measured. It is small: it grows only like t² while the tractor's own turn soon dominates.

## Reversing and jackknife

With v < 0 the trailer's heading equation is unstable: the hitch angle grows. The driver can
only steer up to the steering lock; beyond the **jackknife angle** θ_jk even full lock cannot
stop θ from growing (wmr_lab.physics.kinematics.jackknife_angle):

  θ_jk = atan(a k) + asin(L_t k / √(1 + a² k²)),  k = tan(φ_lock) / l

(none if full lock can straighten any hitch angle). The status warns once |θ| > θ_jk; at
|θ| = 90° the trailer would hit the tractor and the simulation stops.

## What you see

- blue tractor and purple trailer (outlines), the hitch (yellow ball);
- grey lines: the axle lines (tractor rear and front, trailer); red sphere C₀: the tractor's ICR;
  purple sphere C₁: the trailer's, where its axle line meets the line from C₀ through the hitch (the
  hitch moves perpendicular to C₀H, and the trailer turns about a point on its axle line);
- orange trail: the tractor's rear axle; purple trail: the trailer axle;
- thin grey lines ahead: where both axles go in the next 4 s with the present settings; they
  follow every slider at once, also while paused.

Source: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020, slide 14.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import kinematics as kin
from wmr_lab.physics import paths

HITCH_LIMIT = math.radians(90)  # |θ| at which the trailer would hit the tractor: stop
WHEEL_RADIUS = 0.45  # m (picture only)
WHEEL_WIDTH = 0.3
HALF_TRACK = 0.8  # m, half the distance between the wheels of an axle (picture only)
TRAILER_COLOR = (130, 70, 190)
HITCH_COLOR = (235, 190, 30)
FAR = 80.0  # an ICR farther than this from the tractor is drawn as "at infinity"
ZOOM_POINTS = 300
WRONG_WAY_TOL = 1e-12  # m: |Y₁| below this does not decide the side yet
ZOOM_TITLE = "Zoom: trailer axle lateral Y₁ (left +) as the steering starts"
PREDICT_S, PREDICT_N = 4.0, 20  # the predicted paths: 4 s ahead in 20 steps
MERGE_ICRS = 1.5  # m: ICRs closer than this share one label
SLIP_TOL = 5e-4  # sideways speed allowed by the no-slip check, as a fraction of |v|

DT = 0.01
ORDER = 40
CAMERA = ((2.0, -10.0, 11.0), (4.5, 2.5, 0.0))
MAIN_PLOT = ZOOM_TITLE
FOLLOW = "/follow"  # the middle of the rig: the camera keeps tractor and trailer in view

# fmt: off
PARAMS = (
    number("hitch_offset", "Hitch offset a (behind rear axle)", "m", -1.5, 1.5, 0.05, 1.2,
           "a > 0: hitch behind the tractor's rear axle; a = 0: on the axle; a < 0: ahead of it"),
    number("wheelbase", "Tractor wheelbase l", "m", 1.0, 5.0, 0.05, 3.0, "Rear to front axle"),
    number("trailer_length", "Trailer length L_t", "m", 1.5, 8.0, 0.05, 4.0,
           "Hitch to the trailer axle"),
    number("speed", "Speed v", "m/s", -3.0, 4.0, 0.05, 2.0,
           "Speed of the tractor's rear axle; negative = reversing"),
    choice("profile", "Steering profile", ("step", "sine"), "step",
           "step: φ jumps to the steering angle at the step time; sine: φ = angle · sin(2π t/T)"),
    number("steer", "Steering angle φ", "rad", -math.radians(40), math.radians(40),
           math.radians(1), math.radians(25), "Step size or sine amplitude; positive turns left",
           degrees=True),
    number("step_time", "Steering starts at", "s", 0.0, 5.0, 0.1, 1.0, "Drive straight until then"),
    number("sine_period", "Sine period T", "s", 2.0, 20.0, 0.5, 8.0, "For the sine profile"),
    number("steer_lock", "Steering lock (for jackknife)", "rad", math.radians(5), math.radians(60),
           math.radians(1), math.radians(30),
           "The largest steering angle a driver may use to straighten the trailer", degrees=True),
)
# fmt: on

STATE = StateLayout(
    ("rig", ("x0", "y0", "psi0", "psi1")),  # tractor rear-axle midpoint, tractor/trailer heading
    "t",  # time since the start [s] (the steering profile depends on it)
    ("axle", ("x1", "y1")),  # trailer axle midpoint (kinematics.trailer_axle_position)
    # the wrong-way measurement of this run:
    "t_on",  # when the steering started [s]
    "ww_phase",  # a Phase
    "ww_sign",  # sign of the first steering (+1 left, -1 right)
    "ww_size",  # measured wrong-way dip so far [m]
    "ww_time",  # measured wrong-way duration [s]
    "stopped",  # 1 once |θ| reached HITCH_LIMIT
)


class Phase(IntEnum):
    """Where the wrong-way measurement is (state entry ``ww_phase``)."""

    STRAIGHT = 0  # no forward steering yet
    UNDECIDED = 1  # steering, but the trailer axle has not left its line yet
    WRONG_WAY = 2  # the trailer axle moves opposite to the steering
    DECIDED = 3  # back on the steering side, or never left it


READOUTS = (
    Readout("status", "Status"),
    degrees_readout("steer_now", "Steering angle now", 1),
    degrees_readout("hitch", "Hitch angle θ = ψ₀ − ψ₁"),
    Readout("lateral", "Trailer axle lateral Y₁", "m", 4),
    Readout("ww_size_pred", "Wrong-way dip, predicted", "m", 4),
    Readout("ww_time_pred", "Wrong-way duration, predicted", "s"),
    Readout("ww_size", "Wrong-way dip, measured", "m", 4),
    Readout("ww_time", "Wrong-way duration, measured", "s"),
    degrees_readout("jackknife", "Jackknife angle θ_jk", 1),
    Readout("icr_radius", "Tractor turning radius l cot φ", "m", 2),
)


class Model(NamedTuple):
    """What depends on the parameters only."""

    rig: kin.TrailerParams
    wrong_way: kin.TrailerWrongWay | None  # predicted for a forward steering step, else None
    jackknife: float | None  # θ_jk at the steering lock (None: full lock straightens any θ)


def prepare(p: Params) -> Model:
    rig = kin.TrailerParams(p.wheelbase, p.hitch_offset, p.trailer_length)
    pred = None
    if p.profile == "step" and p.speed > 0.0 and p.steer != 0.0:
        try:
            pred = kin.trailer_wrong_way(float(p.speed), float(p.steer), rig)
        except (RuntimeError, ValueError):  # no crossing found, or a speed too small to time it
            pred = None
    return Model(rig, pred, kin.jackknife_angle(rig, p.steer_lock))


def steer_at(t: float, p: Params) -> float:
    """The steering angle φ(t) of the chosen profile [rad]."""
    if t < p.step_time - 1e-9:
        return 0.0
    if p.profile == "sine":
        return float(p.steer) * math.sin(2.0 * math.pi * (t - p.step_time) / p.sine_period)
    return float(p.steer)


def rig_of(state: np.ndarray) -> list[float]:
    """(x0, y0, ψ₀, ψ₁), as the kinematics takes it."""
    return list(STATE.view(state).rig.tolist())


# --------------------------------------------------------------------------- physics
def initial(p: Params) -> np.ndarray:
    s = np.zeros(len(STATE))  # aligned along X at the origin, Phase.STRAIGHT
    return STATE.replace(s, axle=kin.trailer_axle_position(rig_of(s), p.model.rig))


def _measure(s: Any, y1: float, t: float, dt: float, phi: float, speed: float) -> dict[str, float]:
    """One step of the wrong-way measurement: the entries of ``s`` (the state before the step,
    a view) that change, given the trailer axle's new Y₁ and the steering φ over the step."""
    phase, out = Phase(round(s.ww_phase)), {}
    if phase == Phase.STRAIGHT:
        if phi == 0.0 or speed <= 0.0:
            return {}
        phase, out = Phase.UNDECIDED, {"t_on": t, "ww_sign": math.copysign(1.0, phi)}
    sign, t_on = out.get("ww_sign", s.ww_sign), out.get("t_on", s.t_on)
    lat, lat_old = sign * y1, sign * s.y1  # toward the steering side
    if phase == Phase.UNDECIDED and abs(lat) > WRONG_WAY_TOL:
        phase = Phase.WRONG_WAY if lat < 0.0 else Phase.DECIDED
    if phase == Phase.WRONG_WAY:
        out["ww_size"] = max(s.ww_size, -lat)
        if lat >= 0.0:  # back on the steering side: time the crossing between the steps
            out["ww_time"] = t + dt * (-lat_old) / (lat - lat_old) - t_on
            phase = Phase.DECIDED
        else:
            out["ww_time"] = t + dt - t_on
    return {**out, "ww_phase": float(phase)}


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    s = STATE.view(state)
    if s.stopped >= 0.5:
        return STATE.replace(state, t=s.t + dt)
    phi = steer_at(s.t, p)
    rig = kin.trailer_step(rig_of(state), p.speed, phi, p.model.rig, dt)
    axle = kin.trailer_axle_position(rig, p.model.rig)
    stopped = float(abs(kin.hitch_angle(rig)) >= HITCH_LIMIT)
    measure = _measure(s, axle[1], s.t, dt, phi, p.speed)
    return STATE.replace(state, rig=rig, t=s.t + dt, axle=axle, stopped=stopped, **measure)


def _status(s: Any, p: Params, theta: float) -> str:
    phase, jk = Phase(round(s.ww_phase)), p.model.jackknife
    if s.stopped >= 0.5:
        return "jackknifed: |θ| reached 90°, the trailer hits the tractor. Press Restart."
    if p.speed < 0.0 and jk is not None and abs(theta) > jk:
        return (
            f"JACKKNIFE: |θ| = {math.degrees(abs(theta)):.0f}° > θ_jk = {math.degrees(jk):.0f}°: "
            f"no steering within ±{math.degrees(p.steer_lock):.0f}° can straighten the trailer"
        )
    if p.speed < 0.0:
        return "reversing: the hitch angle is unstable and grows"
    if phase == Phase.STRAIGHT:
        if s.t < p.step_time:
            return "driving straight; the steering starts at the step time"
        return "driving straight: set a steering angle"
    if phase == Phase.WRONG_WAY:
        return "wrong way: the trailer axle moves opposite to the steering"
    if phase == Phase.DECIDED and s.ww_size > 0.0:
        return "the trailer axle went the wrong way first, now it follows"
    return "the trailer axle follows the steering (no wrong-way phase)"


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    s, pred = STATE.view(state), p.model.wrong_way
    phi, theta = steer_at(s.t, p), kin.hitch_angle(rig_of(state))
    measured = s.ww_phase >= Phase.WRONG_WAY  # under way or decided; before that: not known
    radius = kin.bicycle_turning_radius(phi, p.wheelbase)
    return {
        "status": _status(s, p, theta),
        "steer_now": phi,
        "hitch": theta,
        "lateral": s.y1,
        "ww_size_pred": None if pred is None else pred.size,
        "ww_time_pred": None if pred is None else pred.duration,
        "ww_size": s.ww_size if measured else None,
        "ww_time": s.ww_time if measured else None,
        "jackknife": p.model.jackknife,
        "icr_radius": None if radius is None or abs(radius) > 1e6 else radius,
    }


# --------------------------------------------------------------------------- view
def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h = v.add_vehicle(sc, ("rl", "rr", "fl", "fr"), WHEEL_RADIUS, WHEEL_WIDTH, chassis=6)
    h["cab"] = v.add_body(sc, "/robot/cab", 1.2, 1.7, 1.2, color=v.BODY)
    h["hitch"] = v.add_marker(sc, "/robot/hitch", color=HITCH_COLOR, radius=0.15)
    h["trailer"] = v.add_vehicle(
        sc, ("l", "r"), WHEEL_RADIUS, WHEEL_WIDTH, 5, name="/robot_trailer", color=TRAILER_COLOR
    )
    h["follow"] = sc.add_frame("/follow", show_axes=False)
    h["axles"] = v.add_segments(sc, "/icr/axle_lines", 3, thickness=2.0)
    h["construct"] = v.add_segments(sc, "/icr/hitch_line", 1, color=v.GHOST, thickness=1.5)
    h["c0"] = v.add_icr(sc, "/icr/C0", "C₀ tractor", 0.2, 0.6, circle=False)
    h["c1"] = v.add_icr(sc, "/icr/C1", "C₁ trailer", 0.2, 1.6, TRAILER_COLOR, circle=False)
    h["trail0"] = v.add_trail(sc, "/trails/tractor", color=v.TRAIL, thickness=3.0)
    h["trail1"] = v.add_trail(sc, "/trails/trailer", color=TRAILER_COLOR, thickness=3.0)
    h["pred"] = [v.add_polyline(sc, f"/trails/predicted_{k}", v.GHOST, 1.5) for k in "01"]
    zoomed = (("trailer axle Y₁ (m)", TRAILER_COLOR),)
    h["zoom"] = view.add_plot(ZOOM_TITLE, "t (s)", zoomed, y_label="m", height=170)
    both = (("tractor rear axle (m)", v.TRAIL), ("trailer axle (m)", TRAILER_COLOR))
    h["whole"] = view.add_plot("Lateral Y, whole run", "t (s)", both, y_label="m", height=150)
    return h


Point = tuple[float, float]


def icrs(state: np.ndarray, p: Params, phi: float) -> tuple[Point | None, Point | None]:
    """(C₀, C₁) world points or None: the tractor's ICR (kinematics.bicycle_icr) and the
    trailer's, where its axle line meets the line through the hitch perpendicular to the
    hitch's velocity (through C₀, or along the tractor's normal when C₀ is at infinity)."""
    x0, y0, psi0, psi1 = rig = rig_of(state)
    c0 = kin.bicycle_icr(x0, y0, psi0, phi, p.wheelbase)
    hitch = np.asarray(kin.hitch_position(rig, p.model.rig), dtype=float)
    axle = np.asarray(kin.trailer_axle_position(rig, p.model.rig), dtype=float)
    d = v.heading_normal(psi0) if c0 is None else hitch - np.asarray(c0, dtype=float)
    d, n1 = d / float(np.linalg.norm(d)), v.heading_normal(psi1)
    det = float(n1[0] * d[1] - n1[1] * d[0])  # axle + s n1 = hitch + u d
    if abs(det) < 1e-9:  # parallel: the trailer translates
        return c0, None
    s = float((hitch[0] - axle[0]) * d[1] - (hitch[1] - axle[1]) * d[0]) / det
    return c0, (float(axle[0] + s * n1[0]), float(axle[1] + s * n1[1]))


def _zoom_window(t: np.ndarray, state: np.ndarray, p: Params) -> np.ndarray | None:
    """History indices from just before the steering starts to 1.25 wrong-way durations after
    (by then the axle is back on the steering side by about twice the dip)."""
    s, pred = STATE.view(state), p.model.wrong_way
    t_on = s.t_on if s.ww_phase >= Phase.UNDECIDED else float(p.step_time)
    span = 1.25 * pred.duration if pred is not None and pred.duration > 0 else 3.0
    lo = int(np.searchsorted(t, t_on - 0.2 * span))
    hi = max(int(np.searchsorted(t, t_on + span, side="right")), lo + 2)
    return np.unique(np.linspace(lo, hi - 1, ZOOM_POINTS).astype(int)) if hi <= len(t) else None


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    x0, y0, psi0, psi1 = rig = rig_of(state)
    phi = steer_at(STATE.view(state).t, p)
    l, a, lt, zb = p.wheelbase, p.hitch_offset, p.trailer_length, WHEEL_RADIUS + 0.35

    v.set_pose(h["robot"], x0, y0, psi0)
    body = v.rect_segments(min(-0.6, -a - 0.2), l + 0.7, HALF_TRACK - 0.2)
    hitch_bar = np.array([[(0.0, 0.0), (-a, 0.0)]] * 2)
    v.set_segments(h["chassis"], np.concatenate([body, hitch_bar]), z=zb)
    h["cab"].position = (l - 0.1, 0.0, zb + 0.5)
    h["hitch"].position = (-a, 0.0, zb)
    side = {"l": HALF_TRACK, "r": -HALF_TRACK}  # a wheel name's last letter
    for k, wheel in h["wheels"].items():  # rl, rr, fl, fr: the front ones steer
        wheel.set(l if k[0] == "f" else 0.0, side[k[-1]], phi if k[0] == "f" else 0.0, 0.0)

    hitch = np.asarray(kin.hitch_position(rig, p.model.rig), dtype=float)
    trailer = h["trailer"]
    v.set_pose(trailer["robot"], float(hitch[0]), float(hitch[1]), psi1)
    tow_bar = [[(0.0, 0.0), (-lt, 0.0)]]
    body = v.rect_segments(-lt - 0.9, -min(1.0, 0.4 * lt), HALF_TRACK - 0.1)
    v.set_segments(trailer["chassis"], np.concatenate([body, tow_bar]), z=zb - 0.05)
    for k, wheel in trailer["wheels"].items():
        wheel.set(-lt, side[k], 0.0, 0.0)

    limit = FAR + math.hypot(x0, y0)  # axle lines and ICRs; a farther ICR is at infinity
    c0, c1 = (v.clamp_far(c, limit) for c in icrs(state, p, phi))
    c0a, c1a = (None if c is None else np.array(c) for c in (c0, c1))
    p0, axle1 = np.array([x0, y0]), np.asarray(STATE.view(state).axle, dtype=float)
    # the camera's target: midway between the tractor's middle and the trailer's axle
    mid = 0.5 * (p0 + 0.5 * l * np.array([math.cos(psi0), math.sin(psi0)]) + axle1)
    h["follow"].position = (float(mid[0]), float(mid[1]), zb)
    lines = ((p0, psi0, c0a), (p0 + l * v.heading_unit(psi0), psi0 + phi, c0a), (axle1, psi1, c1a))
    segs = [v.axle_segment(q, v.heading_normal(heading), c, half=3.0) for q, heading, c in lines]
    v.set_segments(h["axles"], np.array(segs))  # tractor rear and front, trailer
    far_end = c0a if c0a is not None else c1a
    h["construct"].visible = far_end is not None
    if far_end is not None:
        v.set_segments(h["construct"], np.array([[hitch, far_end]]), z=0.025)
    h["c0"].show(c0)
    h["c1"].show(c1)
    merged = c0 is not None and c1 is not None and math.dist(c0, c1) < MERGE_ICRS
    h["c0"].label.text = "C₀ ≈ C₁" if merged else "C₀ tractor"  # one label, not two on top
    h["c1"].label.visible = c1 is not None and not merged
    s, dt = STATE.view(state), PREDICT_S / PREDICT_N  # where the rig goes with these params
    n = 0 if s.stopped >= 0.5 else PREDICT_N
    ahead = kin.trailer_path(rig, p.speed, lambda u: steer_at(s.t + u, p), p.model.rig, dt, n)
    for k, line in enumerate(h["pred"]):
        v.set_polyline(line, ahead[:, 2 * k : 2 * k + 2], z=0.03)

    if history is None or len(history) < 2:
        return
    states, t, y1 = history.states, history.t, history.states[:, STATE["y1"]]
    h["trail0"].update(history, states[:, :2])  # x0, y0
    h["trail1"].update(history, states[:, STATE["axle"]])
    idx = np.unique(np.linspace(0, len(t) - 1, ZOOM_POINTS).astype(int))
    h["whole"].data = (t[idx].copy(), states[idx, STATE["y0"]].copy(), y1[idx].copy())
    zi = _zoom_window(t, state, p)
    if zi is not None:
        h["zoom"].data = (t[zi].copy(), y1[zi].copy())


# --------------------------------------------------------------------------- checks
def _lateral_after_onset(traj: Trajectory) -> np.ndarray:
    """Trailer axle Y₁, signed toward the steering side, from the steering onset on."""
    sign = 1.0 if traj.params.steer > 0 else -1.0
    return sign * traj.state("y1")[traj.t >= float(traj.params.step_time) - 1e-9]


def _dip(traj: Trajectory) -> tuple[float, float]:
    """The measured wrong-way (size, duration) at the end of the run."""
    return float(traj.readouts["ww_size"][-1]), float(traj.readouts["ww_time"][-1])


def _check_wrong_way(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    lat = _lateral_after_onset(traj)
    first = next((float(q) for q in lat if abs(q) > 1e-9), 0.0)
    (size, dur), pred = _dip(traj), p.model.wrong_way
    assert pred is not None
    size2, _ = _dip(rerun({**p, "hitch_offset": 2 * p.hitch_offset}, 4.0))
    ok = (
        first < 0.0
        and float(np.min(lat)) < -0.5 * pred.size
        and abs(size - pred.size) < 0.02 * pred.size
        and abs(dur - pred.duration) < 0.02 * pred.duration
        and size2 > 2.0 * size
    )
    got = f"first move {first:+.1e} m; dip {size * 100:.2f} cm for {dur:.3f} s "
    got += f"(predicted {pred.size * 100:.2f} cm, {pred.duration:.3f} s); "
    got += f"at a = {2 * p.hitch_offset:g} m: {size2 * 100:.2f} cm"
    want = "first move < 0 (wrong way), measured ≈ predicted (2 %), dip grows with a"
    return CheckResult(ok, got, want)


def _check_no_wrong_way(traj: Trajectory, rerun: Rerun) -> CheckResult:
    runs = (traj, rerun({**traj.params, "hitch_offset": -0.5}, 3.0))
    worst = [float(np.min(_lateral_after_onset(run))) for run in runs]
    sizes = [_dip(run)[0] for run in runs]
    ok = all(w > -1e-12 for w in worst) and sizes == [0.0, 0.0]
    got = f"min Y₁ toward the steering: a = 0: {worst[0]:.1e} m, a = −0.5: {worst[1]:.1e} m; "
    got += f"dips {sizes[0]:g}, {sizes[1]:g} m"
    return CheckResult(ok, got, "Y₁ never opposite to the steering, dip 0")


def _hitch_angles(traj: Trajectory) -> np.ndarray:
    d = traj.state("psi0") - traj.state("psi1")
    return np.arctan2(np.sin(d), np.cos(d))


def _check_jackknife(traj: Trajectory, rerun: Rerun) -> CheckResult:
    jk = traj.params.model.jackknife
    theta = np.abs(_hitch_angles(traj))
    grows = bool(np.all(np.diff(theta) >= -1e-12))
    crossed = jk is not None and float(np.max(theta)) > jk
    stopped = traj.state("stopped")[-1] >= 0.5
    got = f"|θ| grew monotonically: {grows}; max |θ| {math.degrees(float(np.max(theta))):.1f}°, "
    got += f"θ_jk {'none' if jk is None else f'{math.degrees(jk):.1f}°'}; stopped: {stopped}"
    return CheckResult(grows and crossed and stopped, got, "|θ| grows past θ_jk to 90°")


def _side_speeds(traj: Trajectory) -> tuple[float, float]:
    """The largest sideways speed [m/s] of the tractor's rear axle and of the trailer axle,
    measured from the recorded positions (central differences) across each body's heading."""
    out = []
    for x, y, psi in (("x0", "y0", "psi0"), ("x1", "y1", "psi1")):
        vel = paths.central_velocity(np.column_stack([traj.state(x), traj.state(y)]), traj.t)
        out.append(float(np.max(np.abs(paths.along_side(vel, traj.state(psi)[1:-1])[1]))))
    return out[0], out[1]


def _check_no_slip(traj: Trajectory, rerun: Rerun) -> CheckResult:
    tractor, trailer = _side_speeds(traj)
    tol = SLIP_TOL * abs(float(traj.params.speed))
    got = f"largest sideways speed: tractor rear axle {tractor:.1e} m/s, trailer axle "
    got += f"{trailer:.1e} m/s"
    return CheckResult(max(tractor, trailer) < tol, got, f"both < {tol:.0e} m/s (0.05 % of v)")


RIG = {"hitch_offset": 0.5, "wheelbase": 2.5, "trailer_length": 3.5}
LEFT_STEP = {"speed": 2.0, "steer": math.radians(20), "step_time": 0.5}

# fmt: off
CHECKS = (
    Check("wrong way first",
          "Hitch behind the axle (a = 0.5 m, l = 2.5 m, L_t = 3.5 m, v = 2 m/s, a 20° left step "
          "at 0.5 s): in the zoom plot the trailer axle first dips to the right (about 3 mm for "
          "0.73 s, as predicted) before following left; double a and the dip is more than 2× "
          "deeper.",
          {**RIG, **LEFT_STEP}, 3.0, _check_wrong_way),
    Check("no wrong way on or ahead of the axle",
          "Set a = 0 (hitch on the rear axle), then a = −0.5 m (ahead of it): the trailer axle "
          "never moves opposite to the steering and the wrong-way readouts say 0.",
          {**RIG, "hitch_offset": 0.0, **LEFT_STEP}, 3.0, _check_no_wrong_way),
    Check("jackknife when reversing",
          "Reverse (v = −1.5 m/s) with a constant 10° steer (step at 0 s): the hitch angle grows "
          "steadily, passes the jackknife angle (the status warns) and reaches 90°, where the "
          "simulation stops.",
          dict(RIG, speed=-1.5, steer=math.radians(10), step_time=0.0, steer_lock=math.radians(30)),
          20.0, _check_jackknife),
    Check("wheels roll without side slip",
          "Steer a sine (25°, period 6 s) for 12 s: measured from the path, neither the tractor's "
          "rear axle nor the trailer axle moves sideways across its own heading.",
          {**RIG, **LEFT_STEP, "profile": "sine", "steer": math.radians(25), "sine_period": 6.0},
          12.0, _check_no_slip),
)
# fmt: on


# --------------------------------------------------------------------------- exercises
def _ex_deep_dip(traj: Trajectory) -> Verdict:
    dip = float(np.max(np.nan_to_num(traj.readouts["ww_size"]), initial=0.0))
    if dip > 0.05:
        return yes(f"the trailer axle went {dip * 100:.1f} cm the wrong way first (> 5 cm).")
    why = f"the deepest wrong-way dip in this run is {dip * 100:.1f} cm."
    return not_yet(why, "a longer hitch offset, a shorter trailer or more steering, then Restart")


def _ex_no_dip(traj: Trajectory) -> Verdict:
    s = STATE.view(traj.states[-1]) if len(traj.t) else None
    if s is None or s.ww_phase < Phase.UNDECIDED:
        return not_yet("the tractor has not steered yet, driving forward.", "press Play")
    a, toward = traj.params_at(s.t_on).hitch_offset, float(np.max(s.ww_sign * traj.state("y1")))
    if a > 0.0 or s.ww_size > 0.0:
        why = f"with a = {a:.2f} m the trailer went {s.ww_size * 100:.1f} cm the wrong way."
        return not_yet(why, "set a ≤ 0, then Restart")
    if toward < 0.05:
        return not_yet(f"Y₁ has moved {toward:.3f} m toward the steering.", "let it run")
    return yes(f"at a = {a:.2f} m Y₁ moved {toward:.2f} m toward the steering, never away.")


def _ex_jackknife(traj: Trajectory) -> Verdict:
    back = np.array([traj.params_at(float(t)).speed < 0.0 for t in traj.t], dtype=bool)
    if not back.any():
        return not_yet("the truck has not reversed in this run.", "set Speed v below 0, Play")
    worst = math.degrees(float(np.max(np.abs(_hitch_angles(traj))[back])))
    if worst > 60.0:
        return yes(f"reversing, the hitch angle grew to {worst:.0f}° (> 60°): it runs away.")
    return not_yet(f"reversing, |θ| has reached {worst:.1f}° so far.", "steer a little, wait")


# fmt: off
EXERCISES = (
    Exercise("deep-dip", "Make the trailer go the wrong way by more than 5 cm ('Wrong-way dip, "
             "measured' above 0.0500 m). Which sliders matter? Does the Speed v?", _ex_deep_dip,
             "the dip depends on the distance driven, not on the time: speed does not change it"),
    Exercise("no-dip", "Put the hitch on or ahead of the rear axle (Hitch offset a ≤ 0), Restart "
             "and Play: the trailer axle lateral Y₁ follows the steering from the start.",
             _ex_no_dip, "the dip needs the hitch behind the axle"),
    Exercise("jackknife", "Reverse (Speed v below 0) with a small Steering angle φ and watch "
             "the hitch angle θ grow past 60°.", _ex_jackknife,
             "reversing, the trailer's heading is unstable"),
)
# fmt: on


def equation(state: np.ndarray, p: Params) -> str:
    phi, th = steer_at(STATE.view(state).t, p), kin.hitch_angle(rig_of(state))
    yaw0 = p.speed * math.tan(phi) / p.wheelbase
    pull, swing = p.speed * math.sin(th), p.hitch_offset * yaw0 * math.cos(th)
    rate = (pull - swing) / p.trailer_length
    text = (
        f"ψ̇₀ = v tan φ / l = {p.speed:.2f} · tan {math.degrees(phi):.1f}° / {p.wheelbase:.2f} = "
        f"{yaw0:.3f} rad/s  \ndψ₁/dt = (v sin θ − a ψ̇₀ cos θ) / L_t = ({pull:.3f} − "
        f"{f'({swing:.3f})' if swing < 0 else f'{swing:.3f}'}) / {p.trailer_length:.2f} = "
        f"{rate:.3f} rad/s"
    )
    return text + (": opposite to the tractor" if rate * yaw0 < 0.0 else "")
