"""# The adhesion–slip curve: stable and unstable slip

One driven wheel on a road surface (slides 17–19): the tractive force μ(λ) N rises with the slip
λ up to a peak and falls after it. Push the torque past what the wheel can hold and a light
wheel spins up over the peak while a heavy one settles on the falling side; a hard brake locks
it; traction control holds it just left of the peak.

A driven wheel can only push the robot if the tyre and the ground deform, so a wheel that
transmits force always **slips** a little (slide 17). Slide 17 writes the slip ratio as

  λ = (θ̇ − ω*) / y,  ω* = v / r,  y = ω* if ω* > θ̇, y = θ̇ if θ̇ > ω*

λ = 0 is pure rolling, λ = 1 spinning in place, λ = −1 a locked wheel skidding. That is meant
for forward motion. Written with magnitudes it says the same forward and holds backwards too:

  λ = (|r θ̇| − |v|) / max(|r θ̇|, |v|)

λ > 0 (the tread runs faster than the ground) drives, λ < 0 brakes, whichever way the wheel
rolls; a wheel turning against the motion skids at λ = −1. This is the readout "Slip λ".
Driving backwards (a negative Drive torque τ or Start speed v₀), θ̇ and ω* are negative, the
slide's y picks the *smaller* speed and its formula (readout "Slide's (θ̇ − ω*)/y") gives
λ / (1 − |λ|): 0.5 for λ = 1/3, 9 for λ = 0.9, outside −1…1. The model (slide 18, along x)
uses λ_x = (θ̇ − ω*) / max(|θ̇|, |ω*|), with the sign of r θ̇ − v, so that F = μ(λ_x) N points
the right way in all four cases; "Slip λ" is λ_x times the direction of travel. Backwards the
slide's formula has the opposite sign to λ_x: in F = μ(λ) N along x it would push a wheel that
drives backwards forwards.

One wheel carrying the mass M (slide 18), with F the tractive force:

  M v̇ = F,  J θ̈ = τ − τ_b − F r,  F = μ(λ_x) N  (N = M g by default)

with the Burckhardt adhesion curve μ(λ) = c₁ (1 − e^(−c₂ λ)) − c₃ λ (slide 19's shape; the
road-surface table of Burckhardt 1993 as given by Kiencke & Nielsen), odd in λ. μ rises to its
peak μ* at the peak slip λ* and falls after it: inside ±λ* (|μ| grows with |λ|, **green**)
more slip gives more force, which resists the slip: **stable**; outside (**red**) more slip
gives *less* force: **unstable**. The wheel should run just left of the peak.

## Where the wheel is heading

Holding a constant slip needs a definite torque. With λ constant, θ̇ / ω* is constant (1 / (1 − λ)
driving, 1 + λ braking), so the wheel's spin changes in step with v̇, and slide 18 gives

  T(λ) = μ(λ) N r [1 + k θ̇/ω*],  k = J / (M r²)

and, away from a steady state, λ̇ has the sign of τ − T(λ), τ being the net torque along the
motion (drive minus brake). On the plot the **orange curve** is the adhesion that torque asks
for, μ_τ(λ) = τ / (N r [1 + k θ̇/ω*]): where it lies above μ(λ) the slip grows (the blue dot
moves right), below it the slip shrinks, and the dot comes to rest where the two cross: the
**orange dot**, readout "Heading for λ". Change the drive torque or the brake while paused and
the orange curve and dot move at once.

* **Light wheel, heavy load (small k).** The orange curve is nearly flat at τ / (N r) until it
  drops to zero at λ = 1. T rises to a maximum ≈ μ* N r just past λ* (readout "Max steady
  torque"); push the torque above it and the orange curve passes over the peak: the only
  crossing left is far out, 1 − λ ≈ k μ(1) / (τ/(N r) − μ(1)). The slip **runs away** over the
  peak, and the tractive force *drops* to μ(λ) N. At the defaults (k = 0.16) that is λ ≈ 0.95
  at three times the peak torque. Lifting off only a little does not bring it back
  (hysteresis): the torque must fall below the far branch's minimum.
* **Heavy wheel (large k).** When J is comparable with M r² (k above k_c ≈ 0.32 on dry asphalt)
  the orange curve falls steeply enough to cross μ(λ) exactly once: every torque has one steady
  slip, and a large torque **settles on the falling side** (λ > λ*) without a jump. It creeps
  there slowly, because the wheel keeps speeding up and λ̇ shrinks as it does.

It is the wheel that is heavy *relative to M r²* that settles and the light one that runs away,
because only the k θ̇/ω* term makes T keep rising past the peak.

A **brake** torque opposes the rotation and holds a stopped wheel. A hard brake asks for more
than the tyre can give: the orange curve passes under the curve's negative peak, no crossing is
left, the slip runs past −λ* to λ = −1 (the spokes stop) and the body skids to a stop at μ(1) g,
less than the peak's μ* g. The brake never turns the wheel backwards.

## Traction control

Tick **traction control** and a slip controller sets the wheel torque, never more than the
driver's (in either direction): a PI controller on the slip error toward λ_t = 0.9 λ* (on ice,
which has no peak, the slip where μ reaches 98 % of its limit), τ = τ_I + K_p J w (λ_t − λ),
τ̇_I = K_i J w (λ_t − λ) with w = max(|θ̇|, |ω*|, 5 rad/s), K_p = 80 1/s, K_i = 2000 1/s²,
clamped between zero and the driver's torque. The factor J w undoes the 1 / (J θ̇) in λ̇, so the
loop is equally fast at any speed. At three times the peak torque it holds λ ≈ 0.15 and
F ≈ 0.998 μ* N, about 50 % more than the spinning wheel gets. Switched on at reset it starts
from zero torque; switched on mid-run it starts from the driver's torque.

## What you see

- the yellow-spoked wheel and, beside it, a grey ghost wheel rolling without slip at ω* = v/r:
  their spokes drift apart at the slip rate θ̇ − ω*;
- arrows above the wheels: green the ground speed v, yellow the tread speed r θ̇; the longer
  one is drawn at a fixed length, so their ratio is 1 − |λ|;
- the view follows the wheel: the ground grid streams past at v (at high speeds it aliases;
  use the lab's speed slider for slow motion);
- the μ(λ) plot: the curve, shaded green where stable and red where unstable, dashed lines at
  ±λ*, the blue dot (now) with its dots over the last second, the orange curve and dot. Its
  λ axis spans a few times λ* and widens when the slip runs further out;
- the time plot: λ and F / (μ* N) over the last seconds.

There is no drag by default, so the wheel keeps accelerating at μ(λ) g: after a few seconds the
speeds are large, and **Reset** starts again. A drag coefficient > 0 gives a top speed, but the
orange curve and "Heading for λ" assume no drag, so they are not shown then.

The model is stepped at dt = 1/240 s with the linearly implicit (Rosenbrock) Euler step: the
slip dynamics are stiff near λ = 0.

Source: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020, slides 17–19;
Dugoff et al. 1970 (slide 19's figure).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics.slip import SURFACES, Burckhardt, brentq, burckhardt, scalable
from wmr_lab.physics.wheel import (
    G,
    WheelParams,
    max_steady_torque,
    steady_state_slip,
    wheel_slip,
    wheel_step,
)

DT = 1.0 / 240.0  # s (see the lesson text for the accuracy measured)
KP = 80.0  # 1/s, traction control proportional gain (times J w)
KI = 2000.0  # 1/s^2, traction control integral gain (times J w)
W_MIN = 5.0  # rad/s, floor of the gain-scheduling speed w
TARGET_FRACTION = 0.9  # lambda_t = 0.9 lambda*
NO_PEAK_FRACTION = 0.98  # no-peak curves (ice): mu(lambda_t) = 0.98 mu(1)
SCALABLE = "scalable"
SURFACE_CHOICES = (*SURFACES, SCALABLE)
TORQUE_MAX = 100.0  # N m
SETTLED = 0.005  # |lambda - heading| below which the wheel counts as settled

# the wheel model's state (position, speed, wheel angle and rate) and the controller's integrator
STATE = StateLayout(("wheel", ("x", "v", "theta", "theta_dot")), "tc_torque")

PARAMS = (
    number(
        "torque",
        "Drive torque τ",
        "N m",
        -TORQUE_MAX,
        TORQUE_MAX,
        0.1,
        7.0,
        "Driver's wheel torque; negative drives backwards",
    ),  # fmt: skip
    number("brake", "Brake torque τ_b", "N m", 0.0, TORQUE_MAX, 0.1, 0.0, "Opposes rotation"),
    number("mass", "Mass carried M", "kg", 1.0, 50.0, 0.5, 12.5, "Mass on this wheel"),
    toggle("load_from_mass", "N = M g", True, "Off: use the normal-load slider instead"),
    number("normal_load", "Normal load N (if N ≠ M g)", "N", 5.0, 600.0, 1.0, 122.6),
    number("radius", "Wheel radius r", "m", 0.05, 0.3, 0.005, 0.1),
    number("inertia", "Wheel inertia J", "kg m²", 0.001, 0.5, 0.001, 0.02, "Spin inertia"),
    choice("surface", "Surface", SURFACE_CHOICES, "dry_asphalt", "Burckhardt road surfaces"),
    number("mu_peak", "μ_peak (scalable curve)", "1", 0.01, 1.2, 0.01, 0.8, "Peak of 'scalable'"),
    toggle("traction", "Traction control", False, "PI slip controller on the wheel torque"),
    number("drag", "Drag coefficient", "N s²/m²", 0.0, 2.0, 0.01, 0.0, "F_drag = c v|v|"),
    number(
        "v0",
        "Start speed v₀",
        "m/s",
        -20.0,
        20.0,
        0.1,
        2.0,
        "Rolling speed at reset; negative rolls backwards",
        restarts=True,
    ),  # fmt: skip
)

READOUTS = (
    Readout("status", "Status"),
    Readout("lam", "Slip λ = (|rθ̇| − |v|)/max(|rθ̇|, |v|)", digits=4),
    Readout("lam_slide", "Slide's (θ̇ − ω*)/y", digits=4),
    Readout("mu", "μ(λ)", digits=4),
    Readout("force", "Tractive force F (+ along the motion)", "N", 2),
    Readout("traction_ratio", "F / (μ* N)"),
    Readout("v", "Ground speed v", "m/s"),
    Readout("tread", "Tread speed r θ̇", "m/s"),
    Readout("wheel_torque", "Torque at the wheel", "N m", 2),
    Readout("lam_heading", "Heading for λ", digits=4),
    Readout("max_torque", "Max steady torque", "N m", 2),
    Readout("lam_star", "Peak slip λ*", digits=4),
    Readout("mu_star", "Peak μ*", digits=4),
    Readout("k", "k = J / (M r²)"),
)


# --------------------------------------------------------------------------- model
@dataclass(frozen=True)
class Model:
    """What the parameters alone fix (``p.model``)."""

    wheel: WheelParams
    curve: Burckhardt
    target: float  # traction control's target slip
    max_torque: float  # max steady torque (inf: none)


def target_slip(curve: Burckhardt) -> float:
    """Traction-control target: 0.9 lambda*, or where mu = 98 % of mu(1) without a peak."""
    lam_star, _ = curve.peak()
    if curve.has_peak:
        return TARGET_FRACTION * lam_star
    goal = NO_PEAK_FRACTION * float(curve.mu(1.0))
    return float(brentq(lambda s: float(curve.mu(s)) - goal, 1e-9, 1.0, xtol=1e-12))


def prepare(p: Params) -> Model:
    curve = scalable(float(p.mu_peak)) if p.surface == SCALABLE else burckhardt(str(p.surface))
    load = None if p.load_from_mass else float(p.normal_load)
    wp = WheelParams(float(p.mass), float(p.radius), float(p.inertia), load, drag=float(p.drag))
    return Model(wp, curve, target_slip(curve), max_steady_torque(wp, curve))


def _sign(x: float) -> float:
    return -1.0 if x < 0.0 else 1.0


def _controller(state: np.ndarray, p: Params, dt: float) -> tuple[float, float]:
    """(torque applied over the next step, new integrator state |tau_I|). The controller works
    in the direction d of the driver's torque: slip d lambda_x, command clamped to [0, |tau|]."""
    tau_d = float(p.torque)
    if not p.traction:
        return tau_d, abs(tau_d)
    m: Model = p.model
    s = STATE.view(state)
    d = _sign(tau_d)
    err = m.target - d * wheel_slip(s.wheel, m.wheel)
    gain = m.wheel.inertia * max(abs(s.theta_dot), abs(s.v) / m.wheel.radius, W_MIN)
    cmd = min(max(s.tc_torque + KP * gain * err, 0.0), abs(tau_d))
    new_i = min(max(s.tc_torque + dt * KI * gain * err, 0.0), abs(tau_d))
    return d * cmd, new_i


def wheel_torque(state: np.ndarray, p: Params) -> float:
    """The drive torque the wheel gets now: the driver's, or traction control's command."""
    return _controller(np.asarray(state, dtype=float), p, DT)[0]


def initial(p: Params) -> np.ndarray:
    v0 = float(p.v0)
    tc0 = 0.0 if p.traction else abs(float(p.torque))
    return STATE.pack(wheel=(0.0, v0, 0.0, v0 / float(p.radius)), tc_torque=tc0)


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    m: Model = p.model
    cmd, new_i = _controller(state, p, dt)
    y = wheel_step(
        STATE.view(state).wheel, cmd, float(p.brake), m.wheel, m.curve, dt, method="rosenbrock"
    )
    return STATE.pack(wheel=y[:4], tc_torque=new_i)


# --- slip along the motion and where it is heading -------------------------------------
def slide_slip(theta_dot: float, omega_star: float) -> float | None:
    """Slide 17 as written: (theta_dot - omega*) / y, y = omega* if omega* > theta_dot, else
    theta_dot (signed, unclipped); None where y = 0 and the ratio is undefined."""
    if theta_dot == omega_star:
        return 0.0
    y = omega_star if omega_star > theta_dot else theta_dot
    return None if y == 0.0 else (theta_dot - omega_star) / y


def steady_torque(lam, wp: WheelParams, curve: Burckhardt):
    """Net torque along the motion that holds the slip at lam (drag = 0, slide 18):
    ``T = mu(lam) N r (1 + k rho)``, rho = theta_dot/omega* at constant slip: 1/(1 - lam)
    driving (lam >= 0; = wmr_lab.physics.wheel.steady_torque), 1 + lam braking. From
    M v' = mu N and J theta'' = tau - mu N r with theta'' = rho v'/r."""
    return np.asarray(curve.mu(lam)) * _lever(lam, wp)


def _lever(lam, wp: WheelParams) -> np.ndarray:
    """N r (1 + k rho(lam)): steady torque per unit mu."""
    lam = np.asarray(lam, dtype=float)
    rho = np.where(lam >= 0.0, 1.0 / np.maximum(1.0 - lam, 1e-300), 1.0 + lam)
    return wp.N * wp.radius * (1.0 + wp.k * rho)


_GRID = np.concatenate([np.linspace(-1.0, 0.999, 3000), 1.0 - np.logspace(-3, -10, 120)])


@functools.lru_cache(maxsize=256)
def _roots(wp: WheelParams, curve: Burckhardt, tau: float) -> tuple[float, ...]:
    """All roots of T(lambda) = tau on [-1, 1), ascending."""
    t = tau - steady_torque(_GRID, wp, curve)
    idx = np.nonzero(np.diff(np.signbit(t)))[0]

    def f(s: float) -> float:
        return tau - float(steady_torque(s, wp, curve))

    return tuple(brentq(f, float(_GRID[i]), float(_GRID[i + 1]), xtol=1e-13) for i in idx)


def heading_slip(lam: float, tau: float, wp: WheelParams, curve: Burckhardt) -> float:
    """The root of T(lambda) = tau that the slip moves to from lam: lambda' has the sign of
    tau - T(lambda), so the next root above lam if T(lam) <= tau, the next below otherwise;
    1 (spun up) or -1 (locked) when there is none."""
    roots = _roots(wp, curve, round(tau, 9))
    if float(steady_torque(min(lam, 1.0 - 1e-12), wp, curve)) <= tau:
        return next((r for r in roots if r >= lam - 1e-9), 1.0)
    return next((r for r in reversed(roots) if r <= lam + 1e-9), -1.0)


@dataclass(frozen=True)
class Op:
    """The operating point, seen along the direction of travel s."""

    s: float  # direction of travel, +1 or -1 (v, else theta_dot, else the drive torque)
    lam: float  # slip along the motion: s lambda_x = the magnitude formula
    against: bool  # the wheel turns against the motion (lambda = -1)
    tau_cmd: float  # torque at the wheel (along x)
    tau_net: float | None  # net torque along the motion, None where no steady state applies
    heading: float | None


def operating(state: np.ndarray, p: Params) -> Op:
    m: Model = p.model
    w = STATE.view(np.asarray(state, dtype=float))
    s = _sign(w.v if w.v != 0.0 else (w.theta_dot if w.theta_dot != 0.0 else float(p.torque)))
    lam = s * wheel_slip(w.wheel, m.wheel)
    against = s * w.theta_dot < 0.0
    tau_cmd = wheel_torque(state, p)
    tau_net = None
    if not against and p.drag == 0.0:
        held = w.v == 0.0 and w.theta_dot == 0.0 and abs(tau_cmd) <= p.brake
        tau_net = 0.0 if held else s * tau_cmd - float(p.brake)
    heading = None if tau_net is None else heading_slip(lam, tau_net, m.wheel, m.curve)
    return Op(s, lam, against, tau_cmd, tau_net, heading)


def _status(op: Op, state: np.ndarray, p: Params) -> str:
    m: Model = p.model
    curve, lam = m.curve, op.lam
    w = STATE.view(state)
    if abs(w.v) < 1e-6 and abs(w.theta_dot) < 1e-6:
        return "at rest"
    pre = "reverse: " if op.s < 0.0 else ""
    if op.against:
        return pre + "the wheel turns against the motion: skidding (λ = −1)"
    if w.theta_dot == 0.0:
        return pre + ("locked: skidding (λ = −1)" if lam <= -0.999 else "wheel held by the brake")
    if lam < 0.0:
        if curve.stable(lam):
            return pre + "braking, stable region"
        return pre + "braking past the peak: the wheel is locking up"
    if curve.stable(lam) or lam <= curve.peak()[0]:
        if p.traction and abs(op.tau_cmd) < abs(p.torque) - 1e-6:
            return pre + "traction control: holding λ just left of the peak"
        if not curve.has_peak and lam > 2.0 * m.target:
            return pre + "spinning: μ is saturated (no peak), more torque only spins the wheel"
        return pre + "rolling, stable region"
    if op.heading is None:
        return pre + "past the peak: unstable"
    if op.heading > lam + SETTLED:
        return pre + "past the peak: unstable, spinning up"
    if abs(op.heading - lam) <= SETTLED:
        if math.isfinite(m.max_torque):
            return pre + "spinning: settled far past the peak (light wheel, runaway branch)"
        return pre + "settled on the falling side (heavy wheel, k > k_c)"
    return pre + "past the peak, slip falling back"


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    state = np.asarray(state, dtype=float)
    m: Model = p.model
    wp, curve = m.wheel, m.curve
    w = STATE.view(state)
    op = operating(state, p)
    mu = float(curve.mu(op.lam))
    lam_star, mu_star = curve.peak()
    why = "T(λ) rises everywhere (k > k_c)" if curve.has_peak else "no peak on this surface"
    return {
        "status": _status(op, state, p),
        "lam": op.lam,
        "lam_slide": slide_slip(w.theta_dot, w.v / wp.radius),
        "mu": mu,
        "force": mu * wp.N,
        "traction_ratio": mu / mu_star,
        "v": w.v,
        "tread": wp.radius * w.theta_dot,
        "wheel_torque": op.tau_cmd,
        "lam_heading": op.heading,
        "max_torque": m.max_torque if math.isfinite(m.max_torque) else f"no limit: {why}",
        "lam_star": lam_star,
        "mu_star": mu_star,
        "k": wp.k,
    }


def equation(state: np.ndarray, p: Params) -> str:
    """The slip with magnitudes and the force it gives, with the present numbers."""
    m: Model = p.model
    w = STATE.view(np.asarray(state, dtype=float))
    op = operating(state, p)
    a, b = abs(m.wheel.radius * w.theta_dot), abs(w.v)
    mu = float(m.curve.mu(op.lam))
    if op.against:
        head = f"the wheel turns against the motion (|r θ̇| = {a:.2f}, |v| = {b:.2f} m/s): λ = −1"
    else:
        head = (
            f"λ = (|r θ̇| − |v|) / max(|r θ̇|, |v|) = ({a:.2f} − {b:.2f}) / {max(a, b):.2f} m/s"
            f" = {op.lam:.3f}"
        )
    return f"{head}\nF = μ(λ) N = {mu:.3f} · {m.wheel.N:.1f} N = {mu * m.wheel.N:.1f} N"


# --------------------------------------------------------------------------- view
N_RIM = 48
N_SPOKES = 4
GRID_SIZE = 12.0  # m
GRID_CELL = 0.25  # m
GRID_SECTION = 1.0  # m
ARROW_LEN = 0.4  # m, the longer of the two speed arrows
GHOST_OFFSET = 3.0  # ghost wheel centre at x = -3 r
OFF_HI, OFF_LO = 10.0, -10.0  # off-chart plot values (the plot's y range is fixed)
Y_RANGE = (-1.3, 1.3)
N_GRID = 241
X_SPAN = 3.0  # the lambda axis spans X_SPAN lambda* each side (at least X_MIN, at most 1)
X_MIN = 0.25
TRAIL_SECONDS = 1.0
N_TRAIL = 30
HISTORY_SECONDS = 6.0
STABLE_RGB = (20, 160, 70)
UNSTABLE_RGB = (210, 50, 50)
CURVE_RGB = (60, 60, 70)
OP_RGB = (40, 90, 220)
HEAD_RGB = (235, 140, 20)
FORCE_RGB = (120, 60, 200)
CURVE_PLOT = "Adhesion μ(λ): stable (green) and unstable (red)"


def _fill(rgb: tuple[int, int, int]) -> dict[str, Any]:
    return {"width": 0, "fill": f"rgba({rgb[0]},{rgb[1]},{rgb[2]},0.25)"}


def _dots(rgb: tuple[int, int, int], size: float, fill: bool = True) -> dict[str, Any]:
    """Points only (no line): solid dots, or rings."""
    inside = f"rgb({rgb[0]},{rgb[1]},{rgb[2]})" if fill else "rgba(255,255,255,0)"
    return {"width": 0, "points": {"show": True, "size": size, "width": 2, "fill": inside}}


def _set_wheel(h: dict[str, Any], key: str, cx: float, r: float, angle: float) -> None:
    """Rim and spokes of a wheel at x = cx; spokes rotated by the roll angle (about +y:
    positive rolls forward, +x)."""
    a = np.linspace(0.0, 2 * math.pi, N_RIM + 1)
    pts = np.column_stack([cx + r * np.cos(a), np.zeros(N_RIM + 1), r + r * np.sin(a)])
    h[f"{key}rim"].points = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
    spokes = angle + np.arange(N_SPOKES) * (2 * math.pi / N_SPOKES)
    seg = np.zeros((N_SPOKES, 2, 3), dtype=np.float32)
    seg[:, 0, 0], seg[:, 0, 2] = cx, r
    seg[:, 1, 0] = cx + 0.95 * r * np.sin(spokes)
    seg[:, 1, 2] = r + 0.95 * r * np.cos(spokes)
    h[f"{key}spokes"].points = seg


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h: dict[str, Any] = {"robot": sc.add_frame("/robot", show_axes=False)}
    h["rim"] = v.add_segments(sc, "/robot/rim", N_RIM, color=v.WHEEL, thickness=6.0)
    h["spokes"] = v.add_segments(sc, "/robot/spokes", N_SPOKES, color=v.SPOKE, thickness=4.0)
    h["ghost_rim"] = v.add_segments(sc, "/ghost/rim", N_RIM, color=v.GHOST, thickness=3.0)
    h["ghost_spokes"] = v.add_segments(sc, "/ghost/spokes", N_SPOKES, color=v.GHOST, thickness=2.0)
    # below the wheels, the ghost's label ends left of the gap between them and the wheel's
    # starts right of it, so the two never overlap
    h["ghost_label"] = sc.add_label(
        "/ghost/label", text="ideal rolling: θ̇ = ω*", anchor="top-right"
    )
    h["wheel_label"] = sc.add_label("/robot/label", text="the wheel", anchor="top-left")
    # The view follows the wheel, so the ground must stream past: this replaces the lab's
    # static "/ground" grid by a finer one that draw() slides backwards by x.
    h["grid"] = sc.add_grid(
        "/ground",
        width=GRID_SIZE,
        height=GRID_SIZE,
        cell_size=GRID_CELL,
        plane="xy",
        cell_color=(200, 200, 200),
        section_color=(140, 140, 150),
        section_size=GRID_SECTION,
        position=(0.0, 0.0, -0.001),
    )
    h["v_arrow"] = v.add_arrows(sc, "/arrows/v", 1, color=v.VELOCITY, radius=0.008)
    h["tread_arrow"] = v.add_arrows(sc, "/arrows/tread", 1, color=v.SPOKE, radius=0.008)
    h["v_label"] = v.add_label(sc, "/arrows/v_label", "v", (0.0, 0.0, 0.3))
    h["tread_label"] = v.add_label(sc, "/arrows/tread_label", "r θ̇", (0.0, 0.0, 0.3))
    h["slip_label"] = v.add_label(sc, "/robot/slip_label", "λ", (0.0, 0.0, 0.3))
    h["curve_plot"] = view.add_plot(
        CURVE_PLOT,
        "slip λ",
        (
            ("stable", STABLE_RGB, _fill(STABLE_RGB)),
            ("unstable", UNSTABLE_RGB, _fill(UNSTABLE_RGB)),
            ("μ(λ)", CURVE_RGB),
            ("±λ*", UNSTABLE_RGB, {"width": 1, "dash": [4, 4]}),
            ("μ the torque asks for", HEAD_RGB, {"dash": [6, 3]}),
            ("last 1 s", OP_RGB, _dots(OP_RGB, 5)),
            ("heading for", HEAD_RGB, _dots(HEAD_RGB, 17, fill=False)),
            ("now", OP_RGB, _dots(OP_RGB, 11)),
        ),
        y_label="μ",
        height=220,
        y_range=Y_RANGE,
    )
    h["time_plot"] = view.add_plot(
        "Slip and traction over time",
        "t (s)",
        (("λ", OP_RGB), ("F / (μ* N)", FORCE_RGB), ("λ*", UNSTABLE_RGB)),
        height=170,
        y_range=(-1.1, 1.1),
    )
    return h


def curve_plot_data(
    m: Model, lam: float, trail: np.ndarray, heading: float | None, tau: float | None
) -> tuple[np.ndarray, ...]:
    """Columns (x, stable fill, unstable fill, mu, ±lambda* lines, mu the torque tau asks for,
    trail dots, heading point, operating point) of the mu(lambda) plot.

    x spans ±X_SPAN lambda* (widened to show every point). A fill is mu inside its region and
    0 outside (nothing to fill); a point series is mu at its own rows and off-chart elsewhere.
    At ±lambda* two rows hold the values left and right of the edge, so fills and the dashed
    lines change there vertically. tau None: no torque curve (off-chart).
    """
    curve, wp = m.curve, m.wheel
    ls = curve.peak()[0] if curve.has_peak else math.inf
    heads = [] if heading is None else [heading]
    ref = ls if curve.has_peak else m.target
    half = min(1.0, max(X_SPAN * ref, X_MIN, *(1.08 * abs(x) for x in [lam, *trail, *heads])))
    edges = [e for e in (-ls, ls) if abs(e) < half]
    parts = (np.linspace(-half, half, N_GRID), np.repeat(edges, 2), trail, heads, [lam])
    groups: list[np.ndarray] = [np.asarray(g, dtype=float) for g in parts]
    xs = np.concatenate(groups)
    kind = np.concatenate([np.full(len(g), i) for i, g in enumerate(groups)])
    inside, order = np.abs(xs) < ls, np.ones(len(xs))
    at = np.nonzero(kind == 1)[0]
    second = np.arange(len(at)) % 2 == 1  # each edge: its first row left of it, its second right
    inside[at] = np.where(second, xs[at] < 0.0, xs[at] > 0.0)
    order[at] = 2.0 * second
    mu = np.asarray(curve.mu(xs), dtype=float)
    ask = np.full(len(xs), OFF_LO) if tau is None else np.clip(tau / _lever(xs, wp), OFF_LO, OFF_HI)
    cols = [xs, np.where(inside, mu, 0.0), np.where(inside, 0.0, mu), mu]
    cols += [np.where(inside, OFF_HI, OFF_LO), ask]
    cols += [np.where(kind == k, mu, OFF_LO) for k in (2, 3, 4)]
    idx = np.lexsort((order, xs))
    return tuple(np.ascontiguousarray(c[idx]) for c in cols)


def _recent(history: Any, seconds: float, names: tuple[str, ...], most: int) -> list[np.ndarray]:
    """[t, *readouts] over the last ``seconds`` of the history, at most ``most`` samples."""
    if history is None or len(history) < 1:
        return [np.zeros(0) for _ in range(len(names) + 1)]
    t = history.t
    keep = np.nonzero(t >= t[-1] - seconds)[0]
    if len(keep) > most:
        keep = keep[np.linspace(0, len(keep) - 1, most).astype(int)]
    return [t[keep], *(np.nan_to_num(history.readout(n)[keep]) for n in names)]


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    m: Model = p.model
    r, curve = m.wheel.radius, m.curve
    s = STATE.view(np.asarray(state, dtype=float))
    v.set_pose(h["robot"], 0.0, 0.0, 0.0)
    gx = -GHOST_OFFSET * r
    _set_wheel(h, "", 0.0, r, s.theta)
    _set_wheel(h, "ghost_", gx, r, s.x / r)
    h["ghost_label"].position = (gx + r, 0.0, -0.03)
    h["wheel_label"].position = (-r, 0.0, -0.03)

    # ground: the view follows the wheel, the grid streams backwards at v (period = section)
    h["grid"].position = (-(s.x % GRID_SECTION), 0.0, -0.001)

    # speed arrows: the longer one at a fixed length, so their ratio is 1 - |lambda|
    tread = r * s.theta_dot
    big = max(abs(s.v), abs(tread), 1e-9)
    x0 = gx - r
    for key, speed, z in (("v", s.v, 2 * r + 0.08), ("tread", tread, 2 * r + 0.15)):
        length = ARROW_LEN * speed / big
        v.set_arrows(h[f"{key}_arrow"], np.array([[x0, 0.0]]), np.array([[length, 0.0]]), z=z)
        h[f"{key}_label"].position = (x0 + length + math.copysign(0.05, length), 0.0, z)

    op = operating(state, p)
    h["slip_label"].text = f"λ = {op.lam:+.3f}"
    h["slip_label"].position = (0.0, 0.0, 2 * r + 0.24)
    trail = _recent(history, TRAIL_SECONDS, ("lam",), N_TRAIL)[1]
    h["curve_plot"].data = curve_plot_data(m, op.lam, trail, op.heading, op.tau_net)
    t, lam_h, ratio = _recent(history, HISTORY_SECONDS, ("lam", "traction_ratio"), 600)
    if len(t) < 2:
        mu_ratio = float(curve.mu(op.lam)) / curve.mu_peak
        t, lam_h, ratio = np.array([0.0, DT]), np.full(2, op.lam), np.full(2, mu_ratio)
    h["time_plot"].data = (t, lam_h, ratio, np.full(len(t), curve.peak()[0]))


# --------------------------------------------------------------------------- checks
_DRY = burckhardt("dry_asphalt")
_LAM_STAR, _MU_STAR = _DRY.peak()
_DEFAULT_WHEEL = WheelParams(12.5, 0.1, 0.02)
_PEAK_TORQUE = _MU_STAR * _DEFAULT_WHEEL.N * 0.1  # mu* N r at the defaults, ~14.3 N m
_FLOOR = round(3.0 * _PEAK_TORQUE, 1)  # "floor it"
_LIGHT_J = 0.01  # k = 0.08
_LIGHT_TMAX = max_steady_torque(WheelParams(12.5, 0.1, _LIGHT_J), _DRY)
_RUNAWAY_TORQUE = round(1.5 * _LIGHT_TMAX, 1)
_BELOW_TORQUE = round(0.95 * _LIGHT_TMAX, 1)
_HEAVY_J = 0.1  # k = 0.8 > k_c = 0.32


def _of(traj: Trajectory) -> tuple[Params, WheelParams, Burckhardt, np.ndarray, float]:
    """What every check starts from: (params, wheel, curve, slip over time, lambda*)."""
    m: Model = traj.params.model
    return traj.params, m.wheel, m.curve, traj.readouts["lam"], m.curve.peak()[0]


def _check_runaway(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p, wp, curve, lam, lam_star = _of(traj)
    far, _ = steady_state_slip(p.torque, wp, curve)
    lam_below = rerun(p.replace(torque=_BELOW_TORQUE), traj.t[-1]).readouts["lam"]
    lam_low, _ = steady_state_slip(_BELOW_TORQUE, wp, curve)
    crossed = bool(np.any(lam > lam_star))
    t_cross = float(traj.t[np.argmax(lam > lam_star)]) if crossed else math.inf
    rising = bool(np.all(np.diff(lam[1:]) >= -1e-9))
    heading = traj.readouts["lam_heading"][-1]
    force_drop = traj.readouts["traction_ratio"][-1]
    ok = (
        p.torque > max_steady_torque(wp, curve)
        and crossed
        and rising
        and lam[-1] > 0.9
        and abs(lam[-1] - far) < 0.015
        and abs(heading - far) < 1e-9
        and float(np.max(lam_below)) < lam_star
        and abs(lam_below[-1] - lam_low) < 2e-3
        and force_drop < 0.8
    )
    return CheckResult(
        ok,
        f"τ = {p.torque:.1f} N m: λ passes λ* at t = {t_cross:.3f} s and rises to {lam[-1]:.3f} "
        f"(heading for {heading:.3f}; F_t = {force_drop:.2f} μ* N); "
        f"τ = {_BELOW_TORQUE:.1f} N m: λ → {lam_below[-1]:.4f}",
        f"above {max_steady_torque(wp, curve):.2f} N m: λ past λ* = {lam_star:.3f} towards the "
        f"far root {far:.3f} (> 0.9, within 0.015), F_t < 0.8 μ* N; below: {lam_low:.4f} < λ*",
    )


def _check_heavy(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p, wp, curve, lam, lam_star = _of(traj)
    lam = lam[1:]
    lam_ss, _ = steady_state_slip(p.torque, wp, curve)
    rising = bool(np.all(np.diff(lam) >= -1e-9))
    ok = (
        math.isinf(max_steady_torque(wp, curve))
        and lam_ss > lam_star
        and abs(lam[-1] - lam_ss) < 0.01
        and float(np.max(lam)) <= lam_ss + 1e-3
        and rising
    )
    return CheckResult(
        ok,
        f"λ rises {'monotonically' if rising else 'NOT monotonically'} to {lam[-1]:.4f} at "
        f"t = {traj.t[-1]:.0f} s (max {np.max(lam):.4f})",
        f"T(λ) monotone (k = {wp.k:.2f}): steady λ = {lam_ss:.4f} > λ* = {lam_star:.3f}, "
        "approached from below within 0.01",
    )


def _check_traction(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p, _, _, lam, lam_star = _of(traj)
    ratio = traj.readouts["traction_ratio"]
    late = traj.t >= 0.5
    off = rerun(p.replace(traction=False), traj.t[-1])
    ratio_off, lam_off = off.readouts["traction_ratio"], off.readouts["lam"]
    ok = (
        float(np.max(lam)) < lam_star
        and float(np.min(ratio[late])) > 0.97
        and float(ratio_off[-1]) < 0.8
        and float(np.max(lam_off)) > 0.9
    )
    return CheckResult(
        ok,
        f"with control: max λ = {np.max(lam):.4f}, F_t ≥ {np.min(ratio[late]):.3f} μ* N after "
        f"0.5 s; without: λ → {lam_off[-1]:.3f}, F_t → {ratio_off[-1]:.3f} μ* N",
        f"max λ < λ* = {lam_star:.3f}, F_t > 0.97 μ* N; uncontrolled F_t < 0.8 μ* N",
    )


def _check_brake(traj: Trajectory, rerun: Rerun) -> CheckResult:
    _, wp, curve, lam, _ = _of(traj)
    t, vel, thd = traj.t, traj.state("v"), traj.state("theta_dot")
    locked = (thd == 0.0) & (vel > 0.05)
    decel_expected = float(curve.mu(1.0)) * wp.N / wp.mass  # M v' = -mu(1) N while skidding
    if np.count_nonzero(locked) < 10:
        return CheckResult(False, "the wheel never locked", "θ̇ = 0 while v > 0")
    slope = float(np.polyfit(t[locked], vel[locked], 1)[0])
    ok = (
        float(np.min(lam[vel > 0.05])) <= -0.999
        and float(np.min(thd)) >= 0.0
        and abs(-slope - decel_expected) < 0.01 * decel_expected
        and float(vel[-1]) == 0.0
        and decel_expected < curve.mu_peak * G
    )
    return CheckResult(
        ok,
        f"min λ = {np.min(lam):.4f}, min θ̇ = {np.min(thd):.3g} rad/s, skid deceleration "
        f"{-slope:.3f} m/s², v_end = {vel[-1]:.3f} m/s",
        f"λ = −1, θ̇ ≥ 0, deceleration μ(1) g = {decel_expected:.3f} m/s² "
        f"(< μ* g = {curve.mu_peak * G:.2f}), stops",
    )


CHECKS = (
    Check(
        "light wheel runs away",
        f"J = {_LIGHT_J} kg m² (k = 0.08): the largest torque it can hold is "
        f"{_LIGHT_TMAX:.1f} N m. At {_BELOW_TORQUE:.1f} N m the slip settles left of the peak; "
        f"at {_RUNAWAY_TORQUE:.1f} N m it passes λ* = {_LAM_STAR:.2f} and runs to λ > 0.9 "
        "(the blue dot over the peak, spokes spinning past the ghost), and F_t falls.",
        {"inertia": _LIGHT_J, "torque": _RUNAWAY_TORQUE},
        2.0,
        _check_runaway,
    ),
    Check(
        "heavy wheel settles past the peak",
        f"J = {_HEAVY_J} kg m² (k = 0.8 > k_c ≈ 0.32), from standstill at {_FLOOR:.0f} N m: "
        "no runaway; λ rises smoothly past λ* and creeps up to the orange dot, the steady "
        "slip on the falling side (≈ 0.72).",
        {"inertia": _HEAVY_J, "torque": _FLOOR, "v0": 0.0},
        4.0,
        _check_heavy,
    ),
    Check(
        "traction control holds the peak",
        f"Tick traction control and floor it ({_FLOOR:.0f} N m): λ stays below λ* and F_t "
        "stays within 3 % of μ* N; untick it and λ runs to ≈ 0.95 and F_t drops to ≈ 0.67 μ* N.",
        {"torque": _FLOOR, "traction": True},
        2.0,
        _check_traction,
    ),
    Check(
        "hard brake locks the wheel",
        "At 10 m/s press 'hard brake': the wheel locks (λ = −1, the spokes stop, θ̇ never goes "
        "negative) and skids to a stop at μ(1) g ≈ 7.5 m/s², less than μ* g.",
        {"v0": 10.0},
        2.0,
        _check_brake,
        action="hard_brake",
    ),
)


# --------------------------------------------------------------------------- exercises
_PLAY = "press Play and let it run for a second."


def _judge_runaway(traj: Trajectory) -> Verdict:
    if len(traj.t) < 10:
        return not_yet(_PLAY, hint="press Floor it, then Play")
    lam, ratio = traj.readouts["lam"], traj.readouts["traction_ratio"]
    ls = traj.params.model.curve.peak()[0]
    past = np.nonzero(lam > ls)[0]
    if not past.size:
        return not_yet(
            f"the slip stayed left of the peak (largest λ = {np.nanmax(lam):.3f}, λ* = {ls:.3f}).",
            hint="press Floor it (traction control off), then Play",
        )
    i = int(past[0])
    top, low = float(np.nanmax(lam[i:])), float(np.nanmin(ratio[i:]))
    if top < 0.5 or low > 0.8:
        return not_yet(
            f"λ passed λ* = {ls:.3f} but only reached {top:.3f} and F / (μ* N) only fell to "
            f"{low:.2f}.",
            hint="keep the torque above 'Max steady torque' and let it run 2 s",
        )
    return yes(
        f"λ passed λ* = {ls:.3f} at t = {traj.t[i]:.2f} s and ran on to {top:.3f} while the "
        f"force fell to {low:.2f} μ* N: past the peak more slip gives less force, so nothing "
        "holds the slip back."
    )


def _judge_lock(traj: Trajectory) -> Verdict:
    if len(traj.t) < 10:
        return not_yet(_PLAY, hint="set Start speed v₀ to 10 m/s, press Play, then Hard brake")
    lam, vel, thd = traj.readouts["lam"], traj.state("v"), traj.state("theta_dot")
    ls = traj.params.model.curve.peak()[0]
    past = np.nonzero(lam < -ls)[0]
    locked = np.nonzero((thd == 0.0) & (np.abs(vel) > 0.5) & (lam <= -0.999))[0]
    if not (past.size and locked.size):
        return not_yet(
            f"the wheel has not locked: the lowest slip was λ = {np.nanmin(lam):.3f} "
            "(locked: λ = −1).",
            hint="set Start speed v₀ to 10 m/s, press Play, then press Hard brake",
        )
    i, j = int(past[0]), int(locked[0])
    if abs(vel[i]) < 9.0:
        return not_yet(
            f"the wheel locked, but braking from {abs(vel[i]):.1f} m/s.",
            hint="set Start speed v₀ to 10 m/s (the run restarts) and press Hard brake",
        )
    return yes(
        f"braking at v = {vel[i]:.1f} m/s, λ passed −λ* = −{ls:.3f} at t = {traj.t[i]:.2f} s "
        f"into the unstable region and ran on to λ = −1 at t = {traj.t[j]:.2f} s: the wheel "
        f"locked and skids with F / (μ* N) = {traj.readouts['traction_ratio'][j]:.2f}, less "
        "grip than at the peak."
    )


def _judge_reverse(traj: Trajectory) -> Verdict:
    if len(traj.t) < 10:
        return not_yet(_PLAY, hint="set Drive torque τ to −40 N m and press Play")
    vel, thd, lam = traj.state("v"), traj.state("theta_dot"), traj.readouts["lam"]
    slide = traj.readouts["lam_slide"]
    back = np.nonzero((vel < -0.5) & (thd < 0.0) & (lam > 0.0) & np.isfinite(slide))[0]
    if not back.size:
        return not_yet(
            f"the robot is not driving backwards (Ground speed v = {vel[-1]:.2f} m/s).",
            hint="set Drive torque τ to −40 N m and press Play",
        )
    apart = back[np.abs(slide[back] - lam[back]) >= 0.1]
    if not apart.size:
        k = int(back[-1])
        return not_yet(
            f"it drives backwards, but with so little slip the two formulas nearly agree "
            f"(Slip λ = {lam[k]:.3f}, slide's formula {slide[k]:.3f}).",
            hint="push harder: Drive torque τ = −40 N m",
        )
    k = int(apart[-1])
    return yes(
        f"driving backwards at v = {vel[k]:.2f} m/s with r θ̇ = "
        f"{traj.readouts['tread'][k]:.2f} m/s, Slip λ = {lam[k]:.3f} but the slide's "
        f"(θ̇ − ω*)/y = {slide[k]:.3f}: in reverse it divides by the smaller speed. The tyre "
        f"drove the robot backwards (v from {vel[back[0]]:.2f} to {vel[back[-1]]:.2f} m/s), "
        "as λ > 0 says: a force along the motion."
    )


def _judge_traction(traj: Trajectory) -> Verdict:
    p, m = traj.params, traj.params.model
    peak = m.curve.mu_peak * m.wheel.N * m.wheel.radius
    if not p.traction or abs(p.torque) < 2.0 * peak:
        return not_yet(
            f"Traction control is {'on' if p.traction else 'off'} and the drive torque is "
            f"{p.torque:.1f} N m (floored: at least {2.0 * peak:.1f} N m).",
            hint="tick Traction control, press Floor it and Play",
        )
    since = traj.param_timeline[-1][0] if traj.param_timeline else 0.0
    if not len(traj.t) or traj.t[-1] - since < 1.5:
        return not_yet("let it run 1.5 s since your last change.", hint="press Play")
    late = traj.t >= traj.t[-1] - 1.0
    ls, lam, ratio = m.curve.peak()[0], traj.readouts["lam"][late], traj.readouts["traction_ratio"]
    top, low = float(np.nanmax(lam)), float(np.nanmin(ratio[late]))
    if top >= ls or low < 0.97:
        return not_yet(
            f"over the last second λ reached {top:.3f} (λ* = {ls:.3f}) and F / (μ* N) fell to "
            f"{low:.3f}.",
            hint="switch traction control on before the wheel spins up: Reset, tick it, Floor it",
        )
    return yes(
        f"with {abs(p.torque):.1f} N m asked for, the controller held λ ≤ {top:.3f} < λ* = "
        f"{ls:.3f} and the force at {low:.3f} μ* N or more: it gives the wheel only "
        f"{abs(traj.readouts['wheel_torque'][-1]):.1f} N m."
    )


EXERCISES = (
    Exercise(
        "runaway",
        "Press Floor it (three times the peak torque) and Play: the torque is above 'Max steady "
        "torque', so the blue dot runs past λ* into the red region and 'F / (μ* N)' falls.",
        _judge_runaway,
        "The orange curve lies above μ(λ) all the way past the peak: nothing stops the slip.",
    ),
    Exercise(
        "brake-lock",
        "Set Start speed v₀ to 10 m/s (the run restarts), press Play, then Hard brake: the dot "
        "runs left past −λ* and the wheel locks (Slip λ = −1, the spokes stop).",
        _judge_lock,
        "The brake asks for more than the negative peak of μ(λ) can give.",
    ),
    Exercise(
        "reverse",
        "Drive backwards: set Drive torque τ to −40 N m and press Play. Compare 'Slip λ' with "
        "\"Slide's (θ̇ − ω*)/y\" once 'Ground speed v' is negative.",
        _judge_reverse,
        "In reverse θ̇ and ω* are negative: which one does the slide's y pick?",
    ),
    Exercise(
        "traction-control",
        "Tick Traction control, press Floor it and Play for 2 s: 'Slip λ' stays below 'Peak "
        "slip λ*' and 'F / (μ* N)' above 0.97, with far less 'Torque at the wheel'.",
        _judge_traction,
        "The controller only ever lowers the driver's torque.",
    ),
)


# --------------------------------------------------------------------------- actions
def _three_peaks(p: Params) -> float:
    """3 μ* N r (at most the torque sliders' maximum)."""
    m: Model = p.model
    return min(3.0 * m.curve.mu_peak * m.wheel.N * m.wheel.radius, TORQUE_MAX)


def _floor_it(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
    return state.copy(), {"torque": _sign(float(p.torque)) * _three_peaks(p), "brake": 0.0}


def _hard_brake(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
    return state.copy(), {"torque": 0.0, "brake": _three_peaks(p)}


ACTIONS = (
    Action("floor_it", "Floor it (3× peak torque)", _floor_it, "τ = ±3 μ* N r, brake off"),
    Action("hard_brake", "Hard brake", _hard_brake, "τ = 0, τ_b = 3 μ* N r"),
    Action.preset(
        "to_ice", "Asphalt → ice", "The operating point jumps to the ice curve", surface="ice"
    ),
    Action.preset("to_asphalt", "Back to dry asphalt", surface="dry_asphalt"),
)

ORDER = 60
CAMERA = ((0.15, -1.3, 0.45), (0.15, 0.0, 0.12))
MAIN_PLOT = CURVE_PLOT
FOLLOW = "/robot"
