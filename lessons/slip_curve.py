"""# The adhesion–slip curve: stable and unstable slip

One driven wheel on a road surface (slides 17–19): the tractive force μ(λ) N rises with the slip
λ up to a peak and falls after it. Push the torque past what the wheel can hold and a light
wheel spins up over the peak while a heavy one settles on the falling side; a hard brake locks
it; traction control holds it just left of the peak.

A driven wheel can only push the robot forward if the tyre and the ground deform, so a wheel
that transmits force always **slips** a little (slide 17). The slip ratio is

  λ = (θ̇ − ω*) / max(θ̇, ω*),  ω* = v / r

so λ = 0 is pure rolling, λ = 1 spinning in place and λ = −1 a locked wheel skidding. One wheel
carrying the mass M (slide 18):

  M v̇ = F_t,  J θ̈ = τ − τ_b − F_t r,  F_t = μ(λ) N  (N = M g by default)

with the Burckhardt adhesion curve μ(λ) = c₁ (1 − e^(−c₂ λ)) − c₃ λ (slide 19's shape; the
road-surface table of Burckhardt 1993 as given by Kiencke & Nielsen). μ rises to its peak μ* at
the peak slip λ* and falls after it: left of the peak (dμ/dλ > 0, **green**) more slip gives more
force, which resists the slip: **stable**; right of it (**red**) more slip gives *less* force:
**unstable**. The wheel should run just left of the peak.

## Where the wheel is heading

Holding a constant slip needs a definite torque. With λ constant the wheel must spin up at the
rate the body speeds up, θ̈ = v̇ / (r (1 − λ)), and slide 18 gives

  T(λ) = μ(λ) N r [1 + k / (1 − λ)],  k = J / (M r²)

and, away from a steady state, λ̇ = (1 − λ) (τ − T(λ)) / (J θ̇): the slip simply moves towards
the nearest root of T(λ) = τ. That root is the **orange** marker on the plot (readout "heading
for λ"; "steady λ from rolling" is the root reached from λ = 0).

* **Light wheel, heavy load (small k).** T rises to a maximum ≈ μ* N r just past λ* (readout
  "max steady torque"). Push the torque above it and there is no root left near the peak: the
  slip **runs away** over the peak towards λ = 1, to the far root 1 − λ ≈ k μ(1) / (τ/(N r) −
  μ(1)), and the tractive force *drops* to μ(λ) N. At the defaults (k = 0.16) that is λ ≈ 0.95
  at three times the peak torque. Lifting off only a little does not bring it back (hysteresis):
  the torque must fall below the far branch's minimum.
* **Heavy wheel (large k).** When J is comparable with M r² (k above k_c ≈ 0.32 on dry asphalt)
  the wheel's own inertia term keeps T rising everywhere: every torque has one steady slip, and
  a large torque **settles on the falling side** (λ > λ*) without a jump. It creeps up to that
  point slowly, because λ̇ ∝ 1 / θ̇ and the wheel keeps speeding up.

It is the wheel that is heavy *relative to M r²* that settles and the light one that runs away,
because only the k / (1 − λ) term can make T keep rising past the peak.

A **brake** torque opposes the rotation and holds a stopped wheel; a hard brake locks it
(λ = −1, the spokes stop) and the body skids to a stop at μ(1) g, less than the peak's μ* g.
The brake never turns the wheel backwards.

## Traction control

Tick **traction control** and a slip controller sets the wheel torque, never more than the
driver's: a PI controller on the slip error toward λ_t = 0.9 λ* (on ice, which has no peak, the
slip where μ reaches 98 % of its limit), τ = τ_I + K_p J w (λ_t − λ), τ̇_I = K_i J w (λ_t − λ)
with w = max(θ̇, ω*, 5 rad/s), K_p = 80 1/s, K_i = 2000 1/s², clamped to [0, driver torque].
The factor J w undoes the 1/(J θ̇) in λ̇, so the loop is equally fast at any speed. It acts only
through the torque, like a real one, and at three times the peak torque it holds λ ≈ 0.15 and
F_t ≈ 0.998 μ* N, about 50 % more than the spinning wheel gets. Switched on at reset it starts
from zero torque; switched on mid-run it starts from the driver's torque.

## What you see

- the yellow-spoked wheel and, behind it, a grey ghost wheel rolling without slip at ω* = v/r:
  their spokes drift apart at the slip rate θ̇ − ω*;
- arrows above the wheel: green the ground speed v, yellow the tread speed r θ̇; the longer one
  is drawn at a fixed length, so their ratio is 1 − |λ|;
- the view follows the wheel: the ground grid streams past at v (at high speeds it aliases;
  use the lab's speed slider for slow motion);
- plot 1: μ(λ), green stable and red unstable, split by vertical lines at ±λ*; the blue line
  rises from the axis to the operating point (λ, μ); the orange one drops from the top to where
  the wheel is heading;
- plot 2: λ and F_t / (μ* N) over the last seconds.

There is no drag by default, so the wheel keeps accelerating at μ(λ) g: after a few seconds
the speeds are large, and **Reset** starts again. A drag coefficient > 0 gives a top speed, but
the steady-state readouts assume no drag and forward driving, so they read "none" then.

Numbers: fixed step dt = 1/240 s with the linearly implicit (Rosenbrock) Euler step of the wheel
model (the slip dynamics are stiff near λ = 0); against dt = 1/7680 s the slip differs by < 5e-3
after the first 0.25 s and the speed by < 0.6 % over 2 s (dt = 1/60 s: 2e-2 and 3.5 %).

Source: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020, slides 17–19;
Dugoff et al. 1970 (slide 19's figure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics.slip import (
    SURFACES,
    Burckhardt,
    brentq,  # scipy loaded on first use
    burckhardt,
    scalable,
)
from wmr_lab.physics.wheel import (
    G,
    WheelParams,
    max_steady_torque,
    steady_state_slip,
    steady_torque,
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
    number("torque", "Drive torque τ", "N m", 0.0, TORQUE_MAX, 0.1, 7.0, "Driver's wheel torque"),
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
        "v0", "Start speed v₀", "m/s", 0.0, 20.0, 0.1, 2.0, "Rolling speed at reset", restarts=True
    ),
)

READOUTS = (
    Readout("status", "Status"),
    Readout("lam", "Slip λ", digits=4),
    Readout("mu", "μ(λ)", digits=4),
    Readout("force", "Tractive force F_t", "N", 2),
    Readout("traction_ratio", "F_t / (μ* N)"),
    Readout("omega_star", "ω* = v/r", "rad/s", 2),
    Readout("theta_dot", "Wheel rate θ̇", "rad/s", 2),
    Readout("v", "Ground speed v", "m/s"),
    Readout("wheel_torque", "Torque at the wheel", "N m", 2),
    Readout("lam_heading", "Heading for λ", digits=4),
    Readout("lam_steady", "Steady λ from rolling", digits=4),
    Readout("max_torque", "Max steady torque", "N m", 2),
    Readout("peak_torque", "μ* N r", "N m", 2),
    Readout("lam_star", "Peak slip λ*", digits=4),
    Readout("mu_star", "Peak μ*", digits=4),
    Readout("lam_target", "Traction control target λ_t", digits=4),
    Readout("k", "k = J / (M r²)"),
    Readout("normal", "Normal load N", "N", 1),
)


# --------------------------------------------------------------------------- model
# --- steady states (T(lambda) = tau, from the wheel model) --------------------------------
_GRID = np.concatenate([np.linspace(0.0, 0.999, 1500), 1.0 - np.logspace(-3, -10, 120)])


def _roots(wp: WheelParams, curve: Burckhardt, tau: float) -> tuple[float, ...]:
    """All roots of T(lambda) = tau on [0, 1), ascending
    (T = wmr_lab.physics.wheel.steady_torque)."""
    t = steady_torque(_GRID, wp, curve) - tau
    idx = np.nonzero(np.diff(np.signbit(t)))[0]
    out = []
    for i in idx:
        a, b = float(_GRID[i]), float(_GRID[i + 1])
        out.append(brentq(lambda s: float(steady_torque(s, wp, curve)) - tau, a, b, xtol=1e-13))
    return tuple(out)


@dataclass(frozen=True)
class Steady:
    """The steady states of one net drive torque: roots of T(lambda) = tau, the one from rolling."""

    tau: float  # rounded to 1e-9 N m
    roots: tuple[float, ...]
    from_rolling: float | None  # None: no steady state (the slip runs to 1)

    @classmethod
    def of(cls, wp: WheelParams, curve: Burckhardt, tau: float) -> Steady:
        tau = round(tau, 9)
        lam_ss, ok = steady_state_slip(tau, wp, curve)
        return cls(tau, _roots(wp, curve, tau), lam_ss if ok else None)


@dataclass(frozen=True)
class Model:
    """What the parameters alone fix (``p.model``)."""

    wheel: WheelParams
    curve: Burckhardt
    target: float  # traction control's target slip
    max_torque: float  # max steady torque (inf: none)
    plot_rows: np.ndarray  # the mu(lambda) plot without markers (curve_rows)
    steady: Steady | None  # for the driver's net torque, when the steady readouts cover it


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
    tau_net = float(p.torque) - float(p.brake)
    steady = Steady.of(wp, curve, tau_net) if p.drag == 0.0 and tau_net > 0.0 else None
    return Model(
        wp, curve, target_slip(curve), max_steady_torque(wp, curve), curve_rows(curve), steady
    )


def _controller(state: np.ndarray, p: Params, dt: float) -> tuple[float, float]:
    """(torque applied over the next step, new integrator state)."""
    tau_d = float(p.torque)
    if not p.traction:
        return tau_d, tau_d
    m: Model = p.model
    s = STATE.view(state)
    err = m.target - wheel_slip(s.wheel, m.wheel)
    w = max(abs(s.theta_dot), abs(s.v) / m.wheel.radius, W_MIN)
    gain = m.wheel.inertia * w
    cmd = min(max(s.tc_torque + KP * gain * err, 0.0), tau_d)
    new_i = min(max(s.tc_torque + dt * KI * gain * err, 0.0), tau_d)
    return cmd, new_i


def wheel_torque(state: np.ndarray, p: Params) -> float:
    """The drive torque the wheel gets now: the driver's, or traction control's command."""
    return _controller(np.asarray(state, dtype=float), p, DT)[0]


def initial(p: Params) -> np.ndarray:
    v0 = float(p.v0)
    tc0 = 0.0 if p.traction else float(p.torque)
    return STATE.pack(wheel=(0.0, v0, 0.0, v0 / float(p.radius)), tc_torque=tc0)


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    m: Model = p.model
    cmd, new_i = _controller(state, p, dt)
    y = wheel_step(
        STATE.view(state).wheel, cmd, float(p.brake), m.wheel, m.curve, dt, method="rosenbrock"
    )
    return STATE.pack(wheel=y[:4], tc_torque=new_i)


def heading_slip(
    lam: float, tau: float, steady: Steady, wp: WheelParams, curve: Burckhardt
) -> float | None:
    """Root of T(lambda) = tau that the slip flow lambda' ∝ (tau - T(lambda)) moves to from lam.

    Up to the next root above lam when tau > T(lam), down to the next root below otherwise;
    None if there is none (no steady state: the slip runs to 1) or for braking (lam < 0).
    ``steady`` holds the roots for tau.
    """
    if lam < 0.0 or tau <= 0.0:
        return None
    if float(steady_torque(min(lam, 1.0 - 1e-12), wp, curve)) <= tau:
        up = [r for r in steady.roots if r >= lam - 1e-9]
        return up[0] if up else None
    down = [r for r in steady.roots if r <= lam + 1e-9]
    return down[-1] if down else 0.0


def _steady_info(state: np.ndarray, p: Params, tau_cmd: float) -> tuple[float | None, ...]:
    """(heading root, steady slip from rolling), or Nones where the readouts do not cover it."""
    m: Model = p.model
    tau_net = tau_cmd - float(p.brake)
    lam = wheel_slip(STATE.view(state).wheel, m.wheel)
    if not (p.drag == 0.0 and tau_net > 0.0 and lam >= 0.0 and STATE.view(state).v >= 0.0):
        return None, None
    steady = m.steady
    if steady is None or steady.tau != round(tau_net, 9):  # traction control cut the torque
        steady = Steady.of(m.wheel, m.curve, tau_net)
    return heading_slip(lam, tau_net, steady, m.wheel, m.curve), steady.from_rolling


def _status(state: np.ndarray, p: Params, lam: float, tau_cmd: float, heading: float | None) -> str:
    m: Model = p.model
    curve = m.curve
    v_, thd = STATE.view(state).v, STATE.view(state).theta_dot
    if abs(v_) < 1e-6 and abs(thd) < 1e-6:
        return "at rest"
    if thd == 0.0 and v_ > 0.0:
        return "locked: skidding (λ = −1)" if lam <= -0.999 else "wheel held by the brake"
    if lam < 0.0:
        if curve.stable(lam):
            return "braking, stable region"
        return "braking past the peak: the wheel is locking up"
    if curve.stable(lam) or lam <= curve.peak()[0]:
        if p.traction and tau_cmd < float(p.torque) - 1e-6:
            return "traction control: holding λ just left of the peak"
        if not curve.has_peak and lam > 2.0 * m.target:
            return "spinning: μ is saturated (no peak), more torque only spins the wheel"
        return "rolling, stable region"
    if heading is None:
        return "past the peak: unstable (steady states not shown)"
    if heading > lam + SETTLED:
        return "past the peak: unstable, spinning up"
    if abs(heading - lam) <= SETTLED:
        if math.isfinite(m.max_torque):
            return "spinning: settled far past the peak (light wheel, runaway branch)"
        return "settled on the falling side (heavy wheel, k > k_c)"
    return "past the peak, slip falling back"


_NO_LIMIT = {
    True: "no limit: T(λ) rises everywhere (k > k_c)",
    False: "no limit: no peak on this surface",
}


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    state = np.asarray(state, dtype=float)
    m: Model = p.model
    wp, curve = m.wheel, m.curve
    s = STATE.view(state)
    lam = wheel_slip(s.wheel, wp)
    mu = float(curve.mu(lam))
    lam_star, mu_star = curve.peak()
    n = wp.N
    tau_cmd = _controller(state, p, DT)[0]
    heading, lam_ss = _steady_info(state, p, tau_cmd)
    return {
        "status": _status(state, p, lam, tau_cmd, heading),
        "lam": lam,
        "mu": mu,
        "force": mu * n,
        "traction_ratio": mu / mu_star,
        "omega_star": s.v / wp.radius,
        "theta_dot": s.theta_dot,
        "v": s.v,
        "wheel_torque": tau_cmd,
        "lam_heading": heading,
        "lam_steady": lam_ss,
        "max_torque": m.max_torque if math.isfinite(m.max_torque) else _NO_LIMIT[curve.has_peak],
        "peak_torque": mu_star * n * wp.radius,
        "lam_star": lam_star,
        "mu_star": mu_star,
        "lam_target": m.target,
        "k": wp.k,
        "normal": n,
    }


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
HISTORY_SECONDS = 6.0
STABLE_RGB = (20, 160, 70)
UNSTABLE_RGB = (210, 50, 50)
OP_RGB = (40, 90, 220)
HEAD_RGB = (235, 140, 20)
FORCE_RGB = (120, 60, 200)
CURVE_PLOT = "Adhesion μ(λ): stable (green) and unstable (red)"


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
    h["ghost_label"] = v.add_label(sc, "/ghost/label", "ideal rolling: θ̇ = ω*", (0.0, 0.0, 0.3))
    h["wheel_label"] = v.add_label(sc, "/robot/label", "the wheel", (0.0, 0.0, -0.05))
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
            ("stable: dμ/dλ > 0", STABLE_RGB),
            ("unstable: past the peak", UNSTABLE_RGB),
            ("operating point", OP_RGB),
            ("heading for", HEAD_RGB),
        ),
        y_label="μ",
        height=220,
        y_range=Y_RANGE,
        x_range=(-1.0, 1.0),
    )
    h["time_plot"] = view.add_plot(
        "Slip and traction over time",
        "t (s)",
        (("λ", OP_RGB), ("F_t / (μ* N)", FORCE_RGB), ("λ*", UNSTABLE_RGB)),
        height=170,
        y_range=(-1.1, 1.1),
    )
    return h


def _split(curve: Burckhardt, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stable and unstable series at x: mu where they apply, off-chart elsewhere."""
    mu = np.asarray(curve.mu(x), dtype=float)
    if not curve.has_peak:
        return mu, np.full_like(mu, OFF_LO)
    inside = np.abs(x) < curve.peak()[0]
    return np.where(inside, mu, np.where(x > 0, OFF_HI, OFF_LO)), np.where(inside, OFF_LO, mu)


def curve_rows(curve: Burckhardt) -> np.ndarray:
    """Rows (x, stable, unstable) of the mu(lambda) plot without markers, sorted by x.

    NaN-free split: outside its region a series sits off-chart (the plot's y range is fixed),
    so at ±lambda* it leaves and enters the chart along vertical lines through the peaks.
    """
    x = np.linspace(-1.0, 1.0, N_GRID)
    rows = np.column_stack([x, *_split(curve, x)])
    if curve.has_peak:
        ls, ms = curve.peak()
        extra = [[-ls, OFF_LO, -ms], [-ls, -ms, OFF_LO], [ls, ms, OFF_LO], [ls, OFF_HI, ms]]
        rows = np.vstack([rows, extra])
    return rows[np.argsort(rows[:, 0], kind="stable")]


def curve_plot_data(m: Model, lam: float, heading: float | None) -> tuple[np.ndarray, ...]:
    """(x, stable, unstable, operating point, heading) arrays for the mu(lambda) plot.

    Markers are vertical needles: the operating point rises from below the chart to (lam, mu),
    the heading point drops from above the chart to (heading, mu(heading)): three rows at its
    x, the curve series at their values there and the needle off-on-off.
    """
    base = m.plot_rows
    x_op = float(np.clip(lam, -1.0, 1.0))
    x_hd = 0.0 if heading is None else float(np.clip(heading, -1.0, 1.0))
    n = len(base)
    rows = np.zeros((n + 6, 6))
    rows[:n, :3] = base
    rows[:, 3], rows[:, 4] = OFF_LO, OFF_HI
    rows[n : n + 3, 0], rows[n + 3 :, 0] = x_op, x_hd
    stable, unstable = _split(m.curve, rows[n:, 0])
    rows[n:, 1], rows[n:, 2] = stable, unstable
    rows[n + 1, 3] = float(m.curve.mu(x_op))
    if heading is not None:
        rows[n + 4, 4] = float(m.curve.mu(x_hd))
    rows[:, 5] = np.arange(n + 6)
    rows = rows[np.lexsort((rows[:, 5], rows[:, 0]))]
    return tuple(np.ascontiguousarray(rows[:, j]) for j in range(5))


def _recent(history: Any, lam: float, mu_ratio: float) -> tuple[np.ndarray, ...]:
    """(t, lambda, F_t / (mu* N)) over the last HISTORY_SECONDS, at most 600 points (two at
    least)."""
    if history is None or len(history) < 2:
        return np.array([0.0, DT]), np.full(2, lam), np.full(2, mu_ratio)
    t = history.t
    keep = np.nonzero(t >= t[-1] - HISTORY_SECONDS)[0]
    if len(keep) > 600:
        keep = keep[np.linspace(0, len(keep) - 1, 600).astype(int)]
    t, lam_h, ratio = t[keep], history.readout("lam")[keep], history.readout("traction_ratio")[keep]
    if len(t) < 2:
        t, lam_h, ratio = np.r_[t, t + DT], np.r_[lam_h, lam_h], np.r_[ratio, ratio]
    return t, lam_h, ratio


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    m: Model = p.model
    r, curve = m.wheel.radius, m.curve
    s = STATE.view(np.asarray(state, dtype=float))
    v.set_pose(h["robot"], 0.0, 0.0, 0.0)
    gx = -GHOST_OFFSET * r
    _set_wheel(h, "", 0.0, r, s.theta)
    _set_wheel(h, "ghost_", gx, r, s.x / r)
    h["ghost_label"].position = (gx, 0.0, -0.05)
    h["wheel_label"].position = (0.0, 0.0, -0.05)

    # ground: the view follows the wheel, the grid streams backwards at v (period = section)
    h["grid"].position = (-(s.x % GRID_SECTION), 0.0, -0.001)

    # speed arrows: the longer one at a fixed length, so their ratio is 1 - |lambda|
    tread = r * s.theta_dot
    big = max(abs(s.v), abs(tread), 1e-9)
    x0 = gx - r
    for key, speed, z in (("v", s.v, 2 * r + 0.08), ("tread", tread, 2 * r + 0.15)):
        length = ARROW_LEN * speed / big
        v.set_arrows(h[f"{key}_arrow"], np.array([[x0, 0.0]]), np.array([[length, 0.0]]), z=z)
        h[f"{key}_label"].position = (x0 + length + 0.05, 0.0, z)

    lam = wheel_slip(s.wheel, m.wheel)
    heading, _ = _steady_info(np.asarray(state, dtype=float), p, wheel_torque(state, p))
    h["slip_label"].text = f"λ = {lam:+.3f}"
    h["slip_label"].position = (0.0, 0.0, 2 * r + 0.24)
    h["curve_plot"].data = curve_plot_data(m, lam, heading)
    t, lam_h, ratio = _recent(history, lam, float(curve.mu(lam)) / curve.mu_peak)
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
        "(blue needle over the peak, spokes spinning past the ghost), and F_t falls.",
        {"inertia": _LIGHT_J, "torque": _RUNAWAY_TORQUE},
        2.0,
        _check_runaway,
    ),
    Check(
        "heavy wheel settles past the peak",
        f"J = {_HEAVY_J} kg m² (k = 0.8 > k_c ≈ 0.32), from standstill at {_FLOOR:.0f} N m: "
        "no runaway; λ rises smoothly past λ* and creeps up to the orange marker, the steady "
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


# --------------------------------------------------------------------------- actions
def _three_peaks(p: Params) -> float:
    """3 μ* N r (at most the torque sliders' maximum)."""
    m: Model = p.model
    return min(3.0 * m.curve.mu_peak * m.wheel.N * m.wheel.radius, TORQUE_MAX)


def _floor_it(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
    return state.copy(), {"torque": _three_peaks(p), "brake": 0.0}


def _hard_brake(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, float]]:
    return state.copy(), {"torque": 0.0, "brake": _three_peaks(p)}


ACTIONS = (
    Action("floor_it", "Floor it (3× peak torque)", _floor_it, "τ = 3 μ* N r, brake off"),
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
