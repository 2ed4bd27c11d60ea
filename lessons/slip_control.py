"""# Tracking a path when the wheels slip (slides 20–24)

The three-omni-wheel platform of slide 22 (L₁ = L₂ = L₃ = 0.5 m, r = 0.1 m, M_p = 50 kg,
I_p = 5 kg m², I_i = 2 kg m²) follows a reference path X_d(t) = (x_d, y_d, ψ_d). The wheels do
not roll ideally: each wheel pushes the platform with the tractive force F_i = μ(λ_i) N_i of its
slip ratio λ_i (slide 20's six equations of motion)

  M q̇ + ψ̇ Q q = r Rᵀ F,  I θ̈ + r F = τ,

with N_i = M_p g / 3 and a μ(λ) curve whose peak is μ_peak at the peak slip λ* = 0.170 (the
Burckhardt dry-asphalt shape scaled to μ_peak; the lecture's surfaces are μ_peak = 0.8, 0.2 and
0.08).

## The two controllers (slide 21)

* **PID**: a Cartesian force F = K_v ė + K_p e + K_i ∫e, sent to the wheels as τ = R⁻ᵀ F.
  With slide 22's gains it is badly under-damped on this robot: the wheels' inertia makes the
  robot feel like m_eff = M_p + 1.5 I_i / r² = 350 kg, so ζ = K_v / (2√(K_p m_eff)) = 0.05.
* **Model-based**: τ = [α] τ′ + β with τ′ = Ẍ_d + K_v ė + K_p e and [α] = R⁻ᵀ M*,
  M* = M + Rᵀ I R, the mass matrix of **ideal rolling**. On a robot that rolls ideally this
  cancels the dynamics exactly: ë + K_v ė + K_p e = 0, critically damped for K_v = 2√K_p.

The **grey ghost** is the same controller driving the same robot that rolls ideally (no slip,
the controller's own model). The **coloured robot** slips. The difference between them is what
slip costs.

## The traction limit

The contacts can push the platform with at most μ_peak N per wheel. For this wheel layout the
worst direction gives exactly

  a_max = 1.5 μ_peak N / M_p = 0.5 μ_peak g

(readout "a_max"; the wheels' inertia does not count: it loads the motors, not the ground). A
circle of radius R at speed v needs v² / R, so the fastest circle the robot can hold is

  v_max = √(a_max R) = 2.80, 1.40, 0.886 m/s on the 2 m circle for μ_peak = 0.8, 0.2, 0.08.

Below v_max the model-based controller holds the circle to millimetres. Above it the commanded
force exceeds what the contacts can give, a wheel's slip passes λ* (its colour turns **red**),
the force falls with more slip, the wheel **spins** (λ → 1) and the robot slides off the circle:
the error keeps growing. Find v_max yourself: raise the reference speed until the wheels turn
red. For the figure eight v_max comes from its peak acceleration. The straight ramp needs no
acceleration except at its start and stop, where the model-based controller asks for about
K_v v at once (readout "acceleration asked": what the torques would give if the wheels rolled).
Asking for more than a_max for a moment is not enough to lose traction: the heavy wheels take
most of the torque (I_i / r² = 200 kg each against the 50 kg platform) and the demand decays
within about 1/√K_p s, before the slip reaches λ*. On the ramp (slide 22's start from rest) the
wheels give way only at roughly two to three times a_max / K_v; on the circle the demand v²/R
never lets up, and the limit is sharp.

## What the paper reported (slides 22–23)

The PID on a straight line: maximum x error ≈ 0.5 m, y error ≈ 0.2 m. The model-based controller
on the 2 m circle gets worse as μ_peak falls from 0.8 to 0.08, up to ≈ 1.7 m radial error. The
**Paper figures** button (Controls tab, bottom) reruns those cases now, live on this machine
(about ten seconds; nothing is cached) and shows the maximum errors beside the lecture's values
with every modelling assumption the paper leaves open (ramp speed, circle speed, start state,
curve shape). Two findings: the line's y error is exactly zero here, because the ramp runs along
the wheel layout's mirror axis; and the circle is either held (below v_max) or lost (above it),
with little in between.

## Using the lab

Changing the **controller, the path or the speed** starts the run again at the path's start (the
circle and the figure eight on the path with its velocity; the ramp from rest). μ_peak, the gains
and the masses act on the running robot: switch μ_peak from 0.8 to 0.08 mid-lap and watch the
wheels go red. Plot: the slipping robot's tracking errors e_x, e_y and the radial error (for the
circle |X − centre| − R, otherwise the distance to the reference point) against time, and the
ghost's radial error. Sources: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020,
slides 20–24; R. Balakrishna and A. Ghosal, *Modeling of slip for wheeled mobile robots*, IEEE
Trans. Robotics and Automation 11(1), 1995.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, NamedTuple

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
from wmr_lab.physics import reproduce
from wmr_lab.physics.control import (
    KI_DEFAULT,
    KP_DEFAULT,
    KV_DEFAULT,
    Circle,
    FigureEight,
    ModelBasedController,
    PIDController,
    Ramp,
)
from wmr_lab.physics.omni import three_wheel_geometry, world_to_body
from wmr_lab.physics.platform import (
    STATE_NAMES as PLANT_NAMES,
)
from wmr_lab.physics.platform import (
    PlatformParams,
    ideal_rhs,
    ideal_step,
    platform_step,
    rolling_state,
    slip_ratios,
    traction_limit,
)
from wmr_lab.physics.slip import scalable

CONTROLLERS = ("model-based", "PID")
TRAJECTORIES = ("circle", "ramp", "figure-eight")
CIRCLE_RADIUS = 2.0  # m (slide 22)
RAMP_LENGTH = 4.0  # m: x_d ramps up to 4 m and stays there
EIGHT_SIZE = 2.0  # m, half-width of the figure eight
L_WHEEL = 0.5  # m (slide 22)
R_WHEEL = 0.1  # m (slide 22)
MU_PRESETS = (0.8, 0.2, 0.08)
DT = 1.0 / 60.0
PLOT_POINTS = 600
TRACKING_TOL = 0.05  # m: "tracking" in the status below this radial error

PARAMS = (
    choice(
        "controller",
        "Controller",
        CONTROLLERS,
        "model-based",
        "Slide 21: model-based (ideal-rolling model) or Cartesian PID",
    ),
    choice(
        "trajectory",
        "Reference path",
        TRAJECTORIES,
        "circle",
        "Circle of radius 2 m (slide 22), a 4 m straight ramp from rest, or a figure eight",
    ),
    number(
        "mu_peak",
        "Peak adhesion μ_peak",
        "1",
        0.01,
        1.0,
        0.01,
        0.8,
        "Peak of the μ(λ) curve; slide 22 uses 0.8, 0.2 and 0.08",
    ),
    number(
        "speed",
        "Reference speed v",
        "m/s",
        0.05,
        3.5,
        0.01,
        1.0,
        "Speed along the path (the figure eight's peak speed); changing it restarts the run",
    ),
    number(
        "Kp",
        "Position gain K_p",
        "N/m (PID), 1/s² (model-based)",
        0.0,
        60.0,
        0.1,
        KP_DEFAULT,
        "Slide 22: 15 on every axis",
    ),
    number(
        "Kv",
        "Velocity gain K_v",
        "N s/m (PID), 1/s (model-based)",
        0.0,
        25.0,
        0.01,
        KV_DEFAULT,
        "Slide 22: 2√K_p = 7.75",
    ),
    number(
        "Ki",
        "Integral gain K_i (PID only)",
        "N/(m s)",
        0.0,
        2.0,
        0.01,
        KI_DEFAULT,
        "Slide 22: 0.1",
    ),
    number("M_p", "Platform mass M_p", "kg", 10.0, 150.0, 1.0, 50.0, "Slide 22: 50 kg"),
    number("I_p", "Platform inertia I_p", "kg m²", 0.5, 20.0, 0.1, 5.0, "Yaw inertia; slide 22: 5"),
    number(
        "I_w",
        "Wheel inertia I_i",
        "kg m²",
        0.05,
        5.0,
        0.01,
        2.0,
        "Each wheel about its axle; slide 22: 2",
    ),
)

GHOST_NAMES = tuple(f"ghost_{n}" for n in PLANT_NAMES[:6]) + (
    "ghost_theta_1",
    "ghost_theta_2",
    "ghost_theta_3",
)
STATE_NAMES = (
    *PLANT_NAMES,  # 0..11 the slipping robot
    *GHOST_NAMES,  # 12..20 the ideally rolling ghost (pose, velocities, wheel angles)
    "int_x",  # 21..23 PID error integrals, slipping robot
    "int_y",
    "int_psi",
    "ghost_int_x",  # 24..26 PID error integrals, ghost
    "ghost_int_y",
    "ghost_int_psi",
    "t",  # 27 time since the run (re)started
    "err_x",  # 28..31 errors at t (X_d - X, world frame) and the ghost's radial error
    "err_y",
    "err_radial",
    "ghost_err_radial",
    "max_err_x",  # 32..35 running maxima of |error|
    "max_err_y",
    "max_err_radial",
    "ghost_max_err_radial",
    "lambda_1",  # 36..38 slip ratios at t
    "lambda_2",
    "lambda_3",
    "accel_asked",  # 39 platform acceleration the last step's torques asked for [m/s^2]
    "t_lost",  # 40 first time a wheel passed the peak slip (-1: never)
    "case_controller",  # 41..43 what the run was started with (a change restarts it)
    "case_trajectory",
    "case_speed",
)
I_SLIP = slice(0, 12)
I_GHOST = slice(12, 18)
I_GTHETA = slice(18, 21)
I_INT = slice(21, 24)
I_GINT = slice(24, 27)
IT = 27
I_ERR = slice(28, 32)
I_MAX = slice(32, 36)
I_LAM = slice(36, 39)
I_ACC = 39
I_TLOST = 40
I_CASE = slice(41, 44)


# --------------------------------------------------------------------------- model set-up
class Setup(NamedTuple):
    plant: PlatformParams
    controller: Any
    curve: Any
    trajectory: Any
    lam_star: float
    a_max: float


@lru_cache(maxsize=64)
def _plant(M_p: float, I_p: float, I_w: float) -> PlatformParams:
    return PlatformParams(L=(L_WHEEL,) * 3, r=R_WHEEL, M_p=M_p, I_p=I_p, I_w=I_w)


@lru_cache(maxsize=64)
def _curve(mu_peak: float):
    return scalable(mu_peak)


@lru_cache(maxsize=256)
def _a_max(M_p: float, I_p: float, I_w: float, mu_peak: float) -> float:
    return traction_limit(_plant(M_p, I_p, I_w), mu_peak)["a_max"]


@lru_cache(maxsize=64)
def _trajectory(kind: str, speed: float):
    if kind == "circle":
        return Circle(radius=CIRCLE_RADIUS, speed=speed)
    if kind == "ramp":
        # the ramp stops after a whole number of frames (1/60 s), so that its kink falls on a
        # sample at dt = 1/60, 1/120, 1/240 s and the recorded maximum error is the true one
        return Ramp(speed=speed, duration=math.ceil(RAMP_LENGTH / speed / DT - 1e-6) * DT)
    if kind == "figure-eight":
        return FigureEight(size=EIGHT_SIZE, period=2.0 * math.pi * EIGHT_SIZE / speed)
    raise ValueError(f"trajectory must be one of {TRAJECTORIES}, got {kind!r}")


@lru_cache(maxsize=256)
def _setup(key: tuple) -> Setup:
    ctrl, traj, mu, speed, kp, kv, ki, mp, ip, iw = key
    plant = _plant(mp, ip, iw)
    if ctrl == "PID":
        controller: Any = PIDController(plant, Kp=kp, Kv=kv, Ki=ki)
    elif ctrl == "model-based":
        controller = ModelBasedController(plant, Kp=kp, Kv=kv)
    else:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {ctrl!r}")
    curve = _curve(mu)
    return Setup(
        plant, controller, curve, _trajectory(traj, speed), curve.peak()[0], _a_max(mp, ip, iw, mu)
    )


_last: tuple[Any, Any] = (None, None)  # (params, setup) of the last call; swapped atomically


def setup(p: Params) -> Setup:
    """The plant, controller, adhesion curve and reference for a parameter set (cached)."""
    global _last
    last = _last
    if last[0] is p:  # Params are immutable: the same object has the same setup
        return last[1]
    key = (
        p.controller,
        p.trajectory,
        float(p.mu_peak),
        float(p.speed),
        float(p.Kp),
        float(p.Kv),
        float(p.Ki),
        float(p.M_p),
        float(p.I_p),
        float(p.I_w),
    )
    out = _setup(key)
    _last = (p, out)
    return out


def _case(p: Params) -> tuple[float, float, float]:
    return (
        float(CONTROLLERS.index(p.controller)),
        float(TRAJECTORIES.index(p.trajectory)),
        float(p.speed),
    )


# --------------------------------------------------------------------------- traction limit
@lru_cache(maxsize=64)
def _eight_peak_accel(speed: float) -> float:
    """Peak |Ẍ_d| of the figure eight at this speed (sampled from the trajectory itself)."""
    traj = _trajectory("figure-eight", speed)
    ts = np.linspace(0.0, traj.period, 721)
    return max(math.hypot(*traj(float(t))[2][:2]) for t in ts)


def v_max(p: Params) -> float | None:
    """The fastest reference speed whose own acceleration stays within a_max.

    Circle: v² / R ≤ a_max. Figure eight: its peak acceleration scales with v². Ramp: None
    (a straight line at constant speed needs no acceleration; only its start and stop do,
    see the readout "acceleration asked").
    """
    s = setup(p)
    if p.trajectory == "circle":
        return math.sqrt(s.a_max * CIRCLE_RADIUS)
    if p.trajectory == "figure-eight":
        return float(p.speed) * math.sqrt(s.a_max / _eight_peak_accel(float(p.speed)))
    return None


# --------------------------------------------------------------------------- dynamics
def _start(p: Params, s: Setup) -> np.ndarray:
    """Slipping robot's start: circle and eight on the path with its velocity, ramp at rest."""
    X, Xd, _ = s.trajectory(0.0)
    if p.trajectory == "ramp":
        qb = np.zeros(3)
    else:
        u, vv = world_to_body(float(X[2]), float(Xd[0]), float(Xd[1]))
        qb = np.array([float(u), float(vv), float(Xd[2])])
    return rolling_state(X, qb, s.plant)


def _accel_asked(y: np.ndarray, tau: np.ndarray, plant: PlatformParams) -> float:
    """|platform acceleration| the torques would give if the wheels rolled (ideal model):
    (u̇ − ω v, v̇ + ω u) in the body frame (slide 20's rotating-frame Newton law)."""
    qd = ideal_rhs(y[:6], tau, plant)[3:6]
    return math.hypot(qd[0] - y[5] * y[4], qd[1] + y[5] * y[3])


def _errors(y: np.ndarray, ref, traj) -> tuple[float, float, float]:
    X = y[:3]
    rad = float(traj.radial_error(X, ref[0]))
    return float(ref[0][0] - X[0]), float(ref[0][1] - X[1]), rad


def initial(p: Params) -> np.ndarray:
    s = setup(p)
    y = _start(p, s)
    state = np.zeros(len(STATE_NAMES))
    state[I_SLIP] = y
    state[I_GHOST] = y[:6]
    ref = s.trajectory(0.0)
    ex, ey, er = _errors(y, ref, s.trajectory)
    state[I_ERR] = (ex, ey, er, er)
    state[I_MAX] = (abs(ex), abs(ey), abs(er), abs(er))
    state[I_LAM] = slip_ratios(y, s.plant)
    z = np.zeros(3)
    state[I_ACC] = _accel_asked(y, s.controller.torque(y, ref, z), s.plant)
    state[I_TLOST] = -1.0
    state[I_CASE] = _case(p)
    return state


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Both robots one step: the slipping one with platform_step (linearly implicit Euler,
    stable on the stiff slip modes at the frame period), the ghost with ideal_step (RK4);
    each under its own copy of the controller, sampled at t and held over the step."""
    if tuple(state[I_CASE]) != _case(p):
        return initial(p)  # a new controller, path or speed: start the run again
    s = setup(p)
    ctrl, plant, traj = s.controller, s.plant, s.trajectory
    t = float(state[IT])
    ref = traj(t)
    y = state[I_SLIP]
    g = state[I_GHOST]
    pid = p.controller == "PID"
    z = state[I_INT]
    gz = state[I_GINT]
    tau = ctrl.torque(y, ref, z)
    gtau = ctrl.torque(g, ref, gz)
    y1 = platform_step(y, tau, plant, s.curve, dt)
    g1 = ideal_step(g, gtau, plant, dt)  # RK4
    out = np.empty_like(state)
    out[I_SLIP] = y1
    out[I_GHOST] = g1
    out[I_GTHETA] = state[I_GTHETA] + dt * (plant.mats.R @ g1[3:6])  # rolling: θ̇ = R q
    if pid:
        out[I_INT] = z + dt * ctrl.internal_rate(y, ref)
        out[I_GINT] = gz + dt * ctrl.internal_rate(g, ref)
    else:
        out[I_INT] = z
        out[I_GINT] = gz
    t1 = t + dt
    out[IT] = t1
    ref1 = traj(t1)
    ex, ey, er = _errors(y1, ref1, traj)
    ger = float(traj.radial_error(g1[:3], ref1[0]))
    out[I_ERR] = (ex, ey, er, ger)
    out[I_MAX] = np.maximum(state[I_MAX], np.abs(out[I_ERR]))
    lam = slip_ratios(y1, plant)
    out[I_LAM] = lam
    out[I_ACC] = _accel_asked(y, tau, plant)
    lost = float(np.max(np.abs(lam))) > s.lam_star
    out[I_TLOST] = t1 if (state[I_TLOST] < 0.0 and lost) else state[I_TLOST]
    out[I_CASE] = state[I_CASE]
    return out


# --------------------------------------------------------------------------- readouts
READOUTS = (
    Readout("status", "Status"),
    Readout("err_x", "Error e_x = x_d − x", "m", 4),
    Readout("err_y", "Error e_y = y_d − y", "m", 4),
    Readout("err_radial", "Radial error", "m", 4),
    Readout("max_err_x", "max |e_x|", "m", 4),
    Readout("max_err_y", "max |e_y|", "m", 4),
    Readout("max_err_radial", "max |radial error|", "m", 4),
    Readout("ghost_max_err_radial", "Ghost (ideal rolling): max |radial error|", "m", 4),
    Readout("lambda_1", "Slip λ₁", "", 3),
    Readout("lambda_2", "Slip λ₂", "", 3),
    Readout("lambda_3", "Slip λ₃", "", 3),
    Readout("lambda_star", "Peak slip λ*", "", 3),
    Readout("past_peak", "Wheels past the peak (|λ| > λ*)"),
    Readout("a_max", "Traction limit a_max = 0.5 μ_peak g", "m/s²", 3),
    Readout("accel_asked", "Acceleration the controller asks for (if rolling)", "m/s²", 3),
    Readout("v_max", "Fastest reference speed v_max (circle, eight)", "m/s", 3),
    Readout("t_lost", "Traction first lost at", "s", 2),
)


def _past_peak(lam: np.ndarray, lam_star: float) -> list[int]:
    return [i + 1 for i in range(3) if abs(float(lam[i])) > lam_star]


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    s = setup(p)
    lam = state[I_LAM]
    past = _past_peak(lam, s.lam_star)
    t_lost = float(state[I_TLOST])
    if past:
        spin = [i for i in past if lam[i - 1] > 0]
        skid = [i for i in past if lam[i - 1] < 0]
        words = []
        if spin:
            words.append(f"wheel {', '.join(map(str, spin))} spinning")
        if skid:
            words.append(f"wheel {', '.join(map(str, skid))} skidding")
        status = "traction lost: " + " and ".join(words)
    elif t_lost >= 0.0:
        status = f"wheels grip again (traction was lost at t = {t_lost:.2f} s)"
    elif abs(float(state[30])) < TRACKING_TOL:
        status = "tracking: every wheel grips (left of the μ(λ) peak)"
    else:
        status = (
            f"every wheel grips, but the robot is {abs(float(state[30])):.2f} m off the "
            "reference (the controller, not the traction)"
        )
    vm = v_max(p)
    return {
        "status": status,
        "err_x": float(state[28]),
        "err_y": float(state[29]),
        "err_radial": float(state[30]),
        "max_err_x": float(state[32]),
        "max_err_y": float(state[33]),
        "max_err_radial": float(state[34]),
        "ghost_max_err_radial": float(state[35]),
        "lambda_1": float(lam[0]),
        "lambda_2": float(lam[1]),
        "lambda_3": float(lam[2]),
        "lambda_star": s.lam_star,
        "past_peak": ", ".join(f"wheel {i}" for i in past) if past else "none",
        "a_max": s.a_max,
        "accel_asked": float(state[I_ACC]),
        "v_max": vm,
        "t_lost": t_lost if t_lost >= 0.0 else None,
    }


# --------------------------------------------------------------------------- paper figures
def paper_markdown(results: dict) -> str:
    """Markdown of :func:`wmr_lab.physics.reproduce.run` results: the paper's cases beside the lecture's
    numbers, the traction limits and the modelling assumptions."""
    by = {c["name"]: c for c in results["cases"]}
    mus = reproduce.MU_PEAKS
    lines = [
        "**Paper figures, rerun now** (Balakrishna & Ghosal 1995, slides 22–23; "
        f"{results.get('total_wall_time_s', 0.0):.1f} s on this machine, nothing cached). "
        "PID line: slide 22's straight line; MB circle: the model-based controller on the "
        "2 m circle.",
        "",
        "Maximum absolute errors in m over each run, and the largest |λ| of any wheel "
        "(λ* = 0.17; 1 = spinning):",
        "",
        "| case | μ | e_x | e_y | radial | λ | lecture |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]

    def row(name: str, label: str, paper: str) -> None:
        c = by[name]
        lines.append(
            f"| {label} | {c['mu_peak']:g} | {c['max_error_x']:.4f} | {c['max_error_y']:.1g} | "
            f"{c['max_error_radial']:.4f} | {c['max_abs_slip']:.2f} | {paper} |"
        )

    for mu in mus:
        row(f"pid_line_mu{mu}", "PID line", "x ≈ 0.5, y ≈ 0.2")
    for mu in mus:
        c = by[f"model_based_circle_mu{mu}"]
        paper = "radial ≈ 1.7" if mu == min(mus) else "close"
        row(f"model_based_circle_mu{mu}", "MB circle (lost)" if c["lost"] else "MB circle", paper)
    lines += ["", "**Traction limit** a_max = 0.5 μ_peak g, v_max = √(a_max · 2 m):", ""]
    for mu, tl in results["traction_limit"].items():
        chk = tl["checks"]
        lines.append(
            f"- μ_peak {mu}: a_max = {tl['a_max']:.3f} m/s², v_max = {tl['v_max_circle']:.3f} "
            f"m/s; at 0.95 v_max {'lost' if chk['0.95_vmax']['lost'] else 'held'}, at 1.05 "
            f"v_max {'lost' if chk['1.05_vmax']['lost'] else 'held'}"
        )
    lines += ["", "**Assumptions** (what the paper leaves open):", ""]
    lines += [f"- {k.replace('_', ' ')}: {text}" for k, text in results["assumptions"].items()]
    lines += ["", "**Notes:**", ""]
    lines += [f"- {n}" for n in results.get("notes", [])]
    return "\n".join(lines)


def paper_table() -> str:
    """Run the published cases now (:func:`wmr_lab.physics.reproduce.run`, a few seconds) and return
    the Markdown table the lesson shows."""
    return paper_markdown(reproduce.run())


# --------------------------------------------------------------------------- view
BODY_RADIUS = 0.38
WHEEL_WIDTH = 0.06
Z_BODY = R_WHEEL + 0.04
GRIP = (35, 35, 40)
LOST = (225, 30, 30)
REF_COLOR = (40, 120, 220)
GHOST_OPACITY = 0.35
_GEO = three_wheel_geometry((L_WHEEL,) * 3, R_WHEEL)
WHEEL_POS = _GEO.positions
WHEEL_YAW = tuple(math.atan2(d[1], d[0]) for d in _GEO.drive_dirs)
_AXLE_Y = v.quat_axis("x", math.pi / 2)


def _add_robot(sc: Any, root: str, ghost: bool) -> dict[str, Any]:
    op = GHOST_OPACITY if ghost else None
    body_col = v.GHOST if ghost else v.BODY
    frame = sc.add_frame(root, show_axes=False)
    sc.add_cylinder(
        f"{root}/body",
        radius=BODY_RADIUS,
        height=0.05,
        color=body_col,
        opacity=op,
        position=(0.0, 0.0, Z_BODY),
    )
    sc.add_box(
        f"{root}/heading",
        color=(240, 240, 240) if not ghost else v.GHOST,
        dimensions=(0.3, 0.06, 0.02),
        opacity=op,
        position=(0.17, 0.0, Z_BODY + 0.035),
    )
    wheels, grip, lost = [], [], []
    for i in range(3):
        name = f"{root}/wheel_{i + 1}"
        wf = sc.add_frame(name, show_axes=False)
        grip.append(
            sc.add_cylinder(
                f"{name}/disc",
                radius=R_WHEEL,
                height=WHEEL_WIDTH,
                color=v.GHOST if ghost else GRIP,
                opacity=op,
                wxyz=_AXLE_Y,
            )
        )
        if not ghost:
            lost.append(
                sc.add_cylinder(
                    f"{name}/disc_past_peak",
                    radius=R_WHEEL * 1.02,
                    height=WHEEL_WIDTH * 1.05,
                    color=LOST,
                    wxyz=_AXLE_Y,
                    visible=False,
                )
            )
        sc.add_box(
            f"{name}/spoke",
            color=(200, 200, 200) if ghost else v.SPOKE,
            dimensions=(1.9 * R_WHEEL, WHEEL_WIDTH * 1.15, 0.22 * R_WHEEL),
            opacity=op,
        )
        wheels.append(v.Wheel(wf, R_WHEEL))
        sx, sy = WHEEL_POS[i]
        sc.add_line_segments(
            f"{root}/strut_{i + 1}",
            points=np.array([[[0.0, 0.0, Z_BODY], [sx * 0.9, sy * 0.9, R_WHEEL]]], np.float32),
            colors=body_col,
            thickness=4.0 if not ghost else 2.0,
            thickness_units="screen",
        )
    return {"frame": frame, "wheels": wheels, "grip": grip, "lost": lost}


@lru_cache(maxsize=32)
def _reference_points(kind: str, speed: float) -> np.ndarray:
    traj = _trajectory(kind, speed)
    if kind == "circle":
        cx, cy = traj.center
        return v.circle_points(cx, cy, CIRCLE_RADIUS, 160)
    if kind == "ramp":
        return np.array([[-0.5, 0.0], [RAMP_LENGTH + 0.5, 0.0]])
    ts = np.linspace(0.0, traj.period, 200)
    return np.array([traj(float(t))[0][:2] for t in ts])


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h: dict[str, Any] = {"key": None}
    h["robot"] = _add_robot(sc, "/robot", ghost=False)
    h["ghost"] = _add_robot(sc, "/ghost", ghost=True)
    h["ref"] = v.add_polyline(sc, "/reference/path", color=REF_COLOR, thickness=2.5, z=0.004)
    h["ref_point"] = v.add_marker(sc, "/reference/point", color=REF_COLOR, radius=0.06)
    h["trail"] = v.add_trail(sc, "/trails/robot", color=v.TRAIL, thickness=3.0, z=0.008)
    h["ghost_trail"] = v.add_trail(sc, "/trails/ghost", color=v.GHOST, thickness=2.0, z=0.006)
    h["plot"] = view.add_plot(
        "Tracking errors (slipping robot) and the ghost's radial error",
        "t (s)",
        (
            ("e_x (m)", (220, 60, 60)),
            ("e_y (m)", (40, 150, 60)),
            ("radial (m)", (40, 90, 220)),
            ("ghost radial (m)", (150, 150, 150)),
        ),
        y_label="error (m)",
        height=200,
    )
    gui = view.gui
    with gui.add_folder("Paper figures (slides 22–24)", expand_by_default=False):
        button = gui.add_button(
            "Paper figures", hint="Rerun the published cases now (about ten seconds)"
        )
        md = gui.add_markdown(
            "Press **Paper figures** to rerun the published cases (wmr_lab.physics.reproduce) and "
            "compare their maximum errors with the lecture's."
        )

    def on_paper(_event: Any) -> None:
        md.content = "Running the published cases… (about ten seconds)"
        try:
            md.content = paper_table()
        except Exception as exc:  # show the failure instead of losing it in a thread
            md.content = f"The reproduction failed: {type(exc).__name__}: {exc}"

    button.on_click(on_paper)
    h["paper_md"] = md
    h["paper_callback"] = on_paper
    return h


def _since_restart(history: Any) -> int:
    """Index of the first history sample of the current run (the state's t restarts at 0)."""
    ts = history.states[:, IT]
    drops = np.nonzero(np.diff(ts) < 0.0)[0]
    return int(drops[-1]) + 1 if len(drops) else 0


def _pose_robot(hr: dict[str, Any], pose: np.ndarray, thetas: np.ndarray) -> None:
    v.set_pose(hr["frame"], pose[0], pose[1], pose[2])
    for i, w in enumerate(hr["wheels"]):
        w.set(float(WHEEL_POS[i][0]), float(WHEEL_POS[i][1]), WHEEL_YAW[i], float(thetas[i]))


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    s = setup(p)
    _pose_robot(h["robot"], state[0:3], state[6:9])
    _pose_robot(h["ghost"], state[12:15], state[I_GTHETA])
    past = set(_past_peak(state[I_LAM], s.lam_star))
    for i in range(3):
        lost = (i + 1) in past
        if h["robot"]["lost"][i].visible != lost:
            h["robot"]["lost"][i].visible = lost
            h["robot"]["grip"][i].visible = not lost
    key = (p.trajectory, float(p.speed))
    if h["key"] != key:
        h["key"] = key
        v.set_polyline(h["ref"], _reference_points(*key), z=0.004)
    X = s.trajectory(float(state[IT]))[0]
    h["ref_point"].position = (float(X[0]), float(X[1]), 0.06)
    if history is None or len(history) < 1:
        return
    k0 = _since_restart(history)
    states = history.states[k0:]
    h["trail"].update(history, states[:, 0:2])
    h["ghost_trail"].update(history, states[:, 12:14])
    t = history.t[k0:]
    n = len(t)
    if n < 2:
        return
    idx = np.linspace(0, n - 1, min(n, PLOT_POINTS)).astype(int)
    h["plot"].data = (
        t[idx].copy(),
        states[idx, 28].copy(),
        states[idx, 29].copy(),
        states[idx, 30].copy(),
        states[idx, 31].copy(),
    )


# --------------------------------------------------------------------------- checks
def _max_radial(traj: Trajectory) -> float:
    return float(traj.state("max_err_radial")[-1])


def _rerun(traj: Trajectory, **updates: Any) -> Trajectory:
    from wmr_lab.lab.runner import run_lesson  # the same headless runner the check uses

    duration = float(traj.t[-1] - traj.t[0])
    return run_lesson(LESSON, {**traj.params.as_dict(), **updates}, duration)


def _check_mu(traj: Trajectory) -> CheckResult:
    errs = {mu: _max_radial(_rerun(traj, mu_peak=mu)) for mu in (0.8, 0.2)}
    errs[0.08] = _max_radial(traj)
    lost = traj.state("t_lost")[-1] >= 0.0
    ok = errs[0.8] <= errs[0.2] < 0.02 < 0.5 < errs[0.08] and lost
    return CheckResult(
        ok,
        "max radial error "
        + ", ".join(f"μ {mu}: {e:.4f} m" for mu, e in errs.items())
        + f"; traction {'lost' if lost else 'kept'} at 0.08",
        "grows as μ_peak falls: < 0.02 m at 0.8 and 0.2, > 0.5 m with the wheels spinning at 0.08",
    )


LIMIT_MU = 0.3
LIMIT_BELOW, LIMIT_ABOVE = 1.60, 1.85  # m/s, either side of √(0.5 · 0.3 · 9.81 · 2) = 1.716


def _check_limit(traj: Trajectory) -> CheckResult:
    vm_expected = math.sqrt(0.5 * LIMIT_MU * 9.81 * CIRCLE_RADIUS)
    vm = v_max(traj.params)
    below = _max_radial(traj)
    above_run = _rerun(traj, speed=LIMIT_ABOVE)
    above = _max_radial(above_run)
    lost_above = above_run.state("t_lost")[-1] >= 0.0
    lost_below = traj.state("t_lost")[-1] >= 0.0
    ok = (
        vm is not None
        and abs(vm - vm_expected) < 1e-3
        and LIMIT_BELOW < vm < LIMIT_ABOVE
        and below < 0.03
        and not lost_below
        and above > 0.3
        and lost_above
    )
    return CheckResult(
        ok,
        f"v_max readout {vm:.3f} m/s; at {LIMIT_BELOW} m/s max radial {below:.4f} m "
        f"({'lost' if lost_below else 'held'}), at {LIMIT_ABOVE} m/s {above:.3f} m "
        f"({'lost' if lost_above else 'held'})",
        f"v_max = √(0.5 μ g R) = {vm_expected:.3f} m/s; held (< 0.03 m) below, lost (> 0.3 m) "
        "above",
    )


def _check_ramp(traj: Trajectory) -> CheckResult:
    pid = float(traj.state("max_err_x")[-1])
    mb = float(_rerun(traj, controller="model-based").state("max_err_x")[-1])
    ok = mb < 0.1 * pid and pid > 0.5
    return CheckResult(
        ok,
        f"max |e_x|: PID {pid:.3f} m, model-based {mb:.4f} m",
        "model-based at least 10× smaller than the PID's (≈ 4.4 s × 0.3 m/s ≈ 1.3 m)",
    )


def _check_ghost(traj: Trajectory) -> CheckResult:
    ghost = float(traj.state("ghost_max_err_radial")[-1])
    robot = _max_radial(traj)
    ok = ghost < 0.01 and robot > 1.0
    return CheckResult(
        ok,
        f"max radial error: ghost {ghost:.4f} m, slipping robot {robot:.3f} m",
        "ghost < 0.01 m (ideal rolling is the controller's model); slipping robot > 1 m",
    )


CHECKS = (
    Check(
        "μ_peak falls, the circle is lost",
        "Model-based, circle, speed 1.2 m/s: at μ_peak 0.8 and 0.2 (v_max 2.80 and 1.40 m/s) "
        "the robot stays within millimetres of the circle; press μ 0.08 (v_max 0.89 m/s < "
        "1.2): the wheels turn red and spin, and the radial error grows past 0.5 m.",
        {"controller": "model-based", "trajectory": "circle", "speed": 1.2, "mu_peak": 0.08},
        2.0 * math.pi * CIRCLE_RADIUS / 1.2,
        _check_mu,
    ),
    Check(
        "the traction limit v_max",
        f"Set μ_peak = {LIMIT_MU}: the readout v_max is √(0.5 μ g R) = 1.72 m/s. At "
        f"{LIMIT_BELOW} m/s the circle is held within a few cm; at {LIMIT_ABOVE} m/s the "
        "wheels pass the peak slip and the error grows past 0.3 m.",
        {
            "controller": "model-based",
            "trajectory": "circle",
            "speed": LIMIT_BELOW,
            "mu_peak": LIMIT_MU,
        },
        2.0 * math.pi * CIRCLE_RADIUS / LIMIT_BELOW,
        _check_limit,
    ),
    Check(
        "PID against model-based on the ramp",
        "Ramp at 0.3 m/s, μ_peak 0.8: the PID lags behind x_d by up to about 1.3 m "
        "(under-damped on the 350 kg the wheels make the robot feel like); switch to "
        "model-based: the x error stays at a few cm. Both keep e_y = 0 (mirror symmetry).",
        {"controller": "PID", "trajectory": "ramp", "speed": 0.3, "mu_peak": 0.8},
        15.0,
        _check_ramp,
    ),
    Check(
        "the ghost rolls ideally",
        "μ_peak 0.05 and 1.5 m/s on the circle: the slipping robot is thrown off, while the "
        "grey ghost (ideal rolling, the same controller) stays on the circle within 1 cm: "
        "the controller's model has no slip in it.",
        {"controller": "model-based", "trajectory": "circle", "speed": 1.5, "mu_peak": 0.05},
        8.0,
        _check_ghost,
    ),
)


# --------------------------------------------------------------------------- actions
def _mu_preset(mu: float):
    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
        return state.copy(), {"mu_peak": mu}

    return apply


def _paper_case(updates: dict[str, Any]):
    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
        return initial(p.replace(**updates)), dict(updates)

    return apply


def _near_limit(factor: float):
    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
        vm = v_max(p)
        if vm is None:
            return state.copy(), {}
        speed = min(max(factor * vm, 0.05), 3.5)
        new = p.replace(speed=speed)
        return initial(new), {"speed": speed}

    return apply


ACTIONS = (
    *(
        Action(
            f"mu_{mu:g}".replace(".", "_"),
            f"μ_peak = {mu:g}",
            _mu_preset(mu),
            "Slide 22's surfaces; acts on the running robot",
        )
        for mu in MU_PRESETS
    ),
    Action("below_limit", "Speed 0.95 v_max", _near_limit(0.95), "Just below the limit"),
    Action("above_limit", "Speed 1.05 v_max", _near_limit(1.05), "Just above the limit"),
    Action(
        "paper_circle",
        "Paper: model-based, circle 1 m/s",
        _paper_case({"controller": "model-based", "trajectory": "circle", "speed": 1.0}),
        "Slide 22's circle (radius 2 m)",
    ),
    Action(
        "paper_line",
        "Paper: PID, line 0.1 m/s",
        _paper_case({"controller": "PID", "trajectory": "ramp", "speed": 0.1}),
        "Slide 22's straight line",
    ),
)


LESSON = Lesson(
    id="slip-control",
    title="Trajectory control with wheel slip",
    summary=(
        "The three-omni-wheel platform of Balakrishna & Ghosal (slides 20–24) tracks a circle, "
        "a ramp or a figure eight with a PID or a model-based controller while its wheels slip. "
        "A grey ghost rolls ideally under the same controller. Lower μ_peak or raise the speed "
        "past the traction limit v_max = √(0.5 μ_peak g R) and the wheels spin and the robot "
        "slides off the path; the paper's figures rerun on demand."
    ),
    text=__doc__,
    params=PARAMS,
    state_names=STATE_NAMES,
    initial=initial,
    step=step,
    readouts=readouts,
    readout_specs=READOUTS,
    dt=DT,
    checks=CHECKS,
    actions=ACTIONS,
    build=build,
    draw=draw,
    order=70,
    camera=((1.9, -2.4, 3.6), (1.3, 1.5, 0.0)),
)
