"""# Trajectory control with wheel slip

The three-omni-wheel platform of Balakrishna & Ghosal (slides 20–24) tracks a circle, a ramp or
a figure eight with a PID or a model-based controller while its wheels slip. A grey ghost rolls
ideally under the same controller. Lower μ_peak or raise the speed past the traction limit
v_max = √(0.5 μ_peak g R) and the wheels spin and the robot slides off the path; the paper's
figures rerun on demand.

The platform of slide 22 (L₁ = L₂ = L₃ = 0.5 m, r = 0.1 m, M_p = 50 kg,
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
**Paper figures** button (under Actions) reruns those cases now, live on this machine (about
ten seconds; nothing is cached) and shows the maximum errors beside the lecture's values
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
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import control, reproduce
from wmr_lab.physics import platform as pf
from wmr_lab.physics.omni import three_wheel_geometry, world_to_body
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
ORDER = 70
CAMERA = ((1.9, -2.4, 3.6), (1.3, 1.5, 0.0))
MAIN_PLOT = "Tracking errors (slipping robot) and the ghost's radial error"
FOLLOW = "/robot"
PLOT_POINTS = 600
TRACKING_TOL = 0.05  # m: "tracking" in the status below this radial error

# fmt: off
PARAMS = (
    choice("controller", "Controller", CONTROLLERS, "model-based",
           "Slide 21: model-based (ideal-rolling model) or Cartesian PID", restarts=True),
    choice("trajectory", "Reference path", TRAJECTORIES, "circle",
           "Circle of radius 2 m (slide 22), a 4 m straight ramp from rest, or a figure eight",
           restarts=True),
    number("mu_peak", "Peak adhesion μ_peak", "1", 0.01, 1.0, 0.01, 0.8,
           "Peak of the μ(λ) curve; slide 22 uses 0.8, 0.2 and 0.08"),
    number("speed", "Reference speed v", "m/s", 0.05, 3.5, 0.01, 1.0,
           "Speed along the path (the figure eight's peak speed); changing it restarts the run",
           restarts=True),
    number("Kp", "Position gain K_p", "N/m (PID), 1/s² (model-based)", 0.0, 60.0, 0.1,
           control.KP_DEFAULT, "Slide 22: 15 on every axis"),
    number("Kv", "Velocity gain K_v", "N s/m (PID), 1/s (model-based)", 0.0, 25.0, 0.01,
           control.KV_DEFAULT, "Slide 22: 2√K_p = 7.75"),
    number("Ki", "Integral gain K_i (PID only)", "N/(m s)", 0.0, 2.0, 0.01, control.KI_DEFAULT,
           "Slide 22: 0.1"),
    number("M_p", "Platform mass M_p", "kg", 10.0, 150.0, 1.0, 50.0, "Slide 22: 50 kg"),
    number("I_p", "Platform inertia I_p", "kg m²", 0.5, 20.0, 0.1, 5.0, "Yaw inertia; slide 22: 5"),
    number("I_w", "Wheel inertia I_i", "kg m²", 0.05, 5.0, 0.01, 2.0,
           "Each wheel about its axle; slide 22: 2"),
)
# fmt: on

STATE = StateLayout(
    ("robot", pf.STATE_NAMES),  # the slipping robot: pose, body velocities, wheel angles and rates
    ("ghost", tuple(f"ghost_{n}" for n in pf.STATE_NAMES[:6])),  # the ideally rolling ghost
    ("ghost_theta", ("ghost_theta_1", "ghost_theta_2", "ghost_theta_3")),
    ("integral", ("int_x", "int_y", "int_psi")),  # PID error integrals, slipping robot
    ("ghost_integral", ("ghost_int_x", "ghost_int_y", "ghost_int_psi")),
    "t",  # time since the run (re)started
    # errors at t (X_d - X, world frame) and the ghost's radial error, and their running maxima
    ("errors", ("err_x", "err_y", "err_radial", "ghost_err_radial")),
    ("max_errors", ("max_err_x", "max_err_y", "max_err_radial", "ghost_max_err_radial")),
    ("lam", ("lambda_1", "lambda_2", "lambda_3")),  # slip ratios at t
    "accel_asked",  # platform acceleration the last step's torques asked for [m/s^2]
    "t_lost",  # first time a wheel passed the peak slip (-1: never)
    # what the run was started with (recorded; the lab restarts the run when they change)
    ("case", ("case_controller", "case_trajectory", "case_speed")),
)


# --------------------------------------------------------------------------- model set-up
class Setup(NamedTuple):
    plant: pf.PlatformParams
    controller: Any
    curve: Any
    trajectory: Any
    lam_star: float
    a_max: float
    v_max: float | None  # fastest reference speed within a_max (None: the ramp)
    path: np.ndarray  # the reference path's points (x, y) for the view


def _trajectory(kind: str, speed: float) -> Any:
    if kind == "circle":
        return control.Circle(radius=CIRCLE_RADIUS, speed=speed)
    if kind == "ramp":
        # the ramp stops after a whole number of frames (1/60 s), so that its kink falls on a
        # sample at dt = 1/60, 1/120, 1/240 s and the recorded maximum error is the true one
        return control.Ramp(speed=speed, duration=math.ceil(RAMP_LENGTH / speed / DT - 1e-6) * DT)
    if kind == "figure-eight":
        return control.FigureEight(size=EIGHT_SIZE, period=2.0 * math.pi * EIGHT_SIZE / speed)
    raise ValueError(f"trajectory must be one of {TRAJECTORIES}, got {kind!r}")


def prepare(p: Params) -> Setup:
    """The plant, controller, adhesion curve, reference and traction limit of a parameter set.

    v_max is the fastest reference speed whose own acceleration stays within a_max. Circle:
    v² / R ≤ a_max. Figure eight: its peak acceleration (sampled from the trajectory itself)
    scales with v². Ramp: None (a straight line at constant speed needs no acceleration; only
    its start and stop do, see the readout "acceleration asked")."""
    plant = pf.PlatformParams(L=(L_WHEEL,) * 3, r=R_WHEEL, M_p=p.M_p, I_p=p.I_p, I_w=p.I_w)
    if p.controller == "PID":
        controller: Any = control.PIDController(plant, Kp=p.Kp, Kv=p.Kv, Ki=p.Ki)
    elif p.controller == "model-based":
        controller = control.ModelBasedController(plant, Kp=p.Kp, Kv=p.Kv)
    else:
        raise ValueError(f"controller must be one of {CONTROLLERS}, got {p.controller!r}")
    curve = scalable(float(p.mu_peak))
    traj = _trajectory(p.trajectory, float(p.speed))
    a_max = float(pf.traction_limit(plant, float(p.mu_peak))["a_max"])
    vm: float | None = None
    if p.trajectory == "circle":
        vm = math.sqrt(a_max * CIRCLE_RADIUS)
        cx, cy = traj.center
        path = v.circle_points(cx, cy, CIRCLE_RADIUS, 160)
    elif p.trajectory == "ramp":
        path = np.array([[-0.5, 0.0], [RAMP_LENGTH + 0.5, 0.0]])
    else:
        peak = max(math.hypot(*traj(float(t))[2][:2]) for t in np.linspace(0, traj.period, 721))
        vm = float(p.speed) * math.sqrt(a_max / peak)
        path = np.array([traj(float(t))[0][:2] for t in np.linspace(0.0, traj.period, 200)])
    return Setup(plant, controller, curve, traj, curve.peak()[0], a_max, vm, path)


def _case(p: Params) -> tuple[float, float, float]:
    return (
        float(CONTROLLERS.index(p.controller)),
        float(TRAJECTORIES.index(p.trajectory)),
        float(p.speed),
    )


# --------------------------------------------------------------------------- dynamics
def _start(p: Params, s: Setup) -> np.ndarray:
    """Slipping robot's start: circle and eight on the path with its velocity, ramp at rest."""
    X, Xd, _ = s.trajectory(0.0)
    if p.trajectory == "ramp":
        qb = np.zeros(3)
    else:
        u, vv = world_to_body(float(X[2]), float(Xd[0]), float(Xd[1]))
        qb = np.array([float(u), float(vv), float(Xd[2])])
    return pf.rolling_state(X, qb, s.plant)


def _accel_asked(y: np.ndarray, tau: np.ndarray, plant: pf.PlatformParams) -> float:
    """|platform acceleration| the torques would give if the wheels rolled (ideal model):
    (u̇ − ω v, v̇ + ω u) in the body frame (slide 20's rotating-frame Newton law)."""
    qd = pf.ideal_rhs(y[:6], tau, plant)[3:6]
    return math.hypot(qd[0] - y[5] * y[4], qd[1] + y[5] * y[3])


def _errors(robot: np.ndarray, ghost: np.ndarray, ref: Any, traj: Any) -> np.ndarray:
    """(e_x, e_y, radial error) of the robot and the ghost's radial error."""
    X, Xd = robot[:3], ref[0]
    radial = (traj.radial_error(X, Xd), traj.radial_error(ghost[:3], Xd))
    return np.array([Xd[0] - X[0], Xd[1] - X[1], radial[0], radial[1]], dtype=float)


def initial(p: Params) -> np.ndarray:
    s: Setup = p.model
    y = _start(p, s)
    ref = s.trajectory(0.0)
    err = _errors(y, y, ref, s.trajectory)
    return STATE.pack(
        robot=y, ghost=y[:6], ghost_theta=0.0, integral=0.0, ghost_integral=0.0, t=0.0,
        errors=err, max_errors=np.abs(err), lam=pf.slip_ratios(y, s.plant),
        accel_asked=_accel_asked(y, s.controller.torque(y, ref, np.zeros(3)), s.plant),
        t_lost=-1.0, case=_case(p)
    )  # fmt: skip


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Both robots one step: the slipping one with platform_step (linearly implicit Euler,
    stable on the stiff slip modes at the frame period), the ghost with ideal_step (RK4);
    each under its own copy of the controller, sampled at t and held over the step."""
    s: Setup = p.model
    ctrl, plant, traj = s.controller, s.plant, s.trajectory
    sv = STATE.view(state)
    ref = traj(sv.t)
    y, g, z, gz = sv.robot, sv.ghost, sv.integral, sv.ghost_integral
    tau = ctrl.torque(y, ref, z)
    y1 = pf.platform_step(y, tau, plant, s.curve, dt)
    g1 = pf.ideal_step(g, ctrl.torque(g, ref, gz), plant, dt)  # RK4
    if p.controller == "PID":
        z, gz = z + dt * ctrl.internal_rate(y, ref), gz + dt * ctrl.internal_rate(g, ref)
    t1 = sv.t + dt
    err = _errors(y1, g1, traj(t1), traj)
    lam = pf.slip_ratios(y1, plant)
    lost = sv.t_lost < 0.0 and float(np.max(np.abs(lam))) > s.lam_star
    return STATE.replace(
        state, robot=y1, ghost=g1, integral=z, ghost_integral=gz, t=t1, lam=lam,
        ghost_theta=sv.ghost_theta + dt * (plant.mats.R @ g1[3:6]),  # rolling: θ̇ = R q
        errors=err, max_errors=np.maximum(sv.max_errors, np.abs(err)),
        accel_asked=_accel_asked(y, tau, plant), t_lost=t1 if lost else sv.t_lost
    )  # fmt: skip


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
    Readout("lambda_1", "Slip λ₁"),
    Readout("lambda_2", "Slip λ₂"),
    Readout("lambda_3", "Slip λ₃"),
    Readout("lambda_star", "Peak slip λ*"),
    Readout("past_peak", "Wheels past the peak (|λ| > λ*)"),
    Readout("a_max", "Traction limit a_max = 0.5 μ_peak g", "m/s²"),
    Readout("accel_asked", "Acceleration the controller asks for (if rolling)", "m/s²"),
    Readout("v_max", "Fastest reference speed v_max (circle, eight)", "m/s"),
    Readout("t_lost", "Traction first lost at", "s", 2),
)
_COPIED: tuple[str, ...] = ("err_x", "err_y", "err_radial", "max_err_x", "max_err_y")
_COPIED += ("max_err_radial", "ghost_max_err_radial", "lambda_1", "lambda_2", "lambda_3")


def _past_peak(lam: np.ndarray, lam_star: float) -> list[int]:
    return [i + 1 for i in range(3) if abs(float(lam[i])) > lam_star]


def _status(lam: np.ndarray, past: list[int], t_lost: float, radial: float) -> str:
    if past:
        spin = [str(i) for i in past if lam[i - 1] > 0]
        skid = [str(i) for i in past if lam[i - 1] < 0]
        words = [
            f"wheel {', '.join(w)} {verb}"
            for w, verb in ((spin, "spinning"), (skid, "skidding"))
            if w
        ]
        return "traction lost: " + " and ".join(words)
    if t_lost >= 0.0:
        return f"wheels grip again (traction was lost at t = {t_lost:.2f} s)"
    if abs(radial) < TRACKING_TOL:
        return "tracking: every wheel grips (left of the μ(λ) peak)"
    return (
        f"every wheel grips, but the robot is {abs(radial):.2f} m off the reference (the "
        "controller, not the traction)"
    )


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    s: Setup = p.model
    sv = STATE.view(state)
    past = _past_peak(sv.lam, s.lam_star)
    return {
        "status": _status(sv.lam, past, sv.t_lost, sv.err_radial),
        **{name: getattr(sv, name) for name in _COPIED},
        "lambda_star": s.lam_star,
        "past_peak": ", ".join(f"wheel {i}" for i in past) if past else "none",
        "a_max": s.a_max,
        "accel_asked": sv.accel_asked,
        "v_max": s.v_max,
        "t_lost": sv.t_lost if sv.t_lost >= 0.0 else None,
    }


# --------------------------------------------------------------------------- paper figures
def paper_markdown(results: dict) -> str:
    """Markdown of :func:`wmr_lab.physics.reproduce.run` results: the paper's cases beside the
    lecture's numbers, the traction limits and the modelling assumptions."""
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


def run_paper(params: Params, progress: Callable[[float, str], None]) -> str:
    """The **Paper figures** task: rerun the published cases now (wmr_lab.physics.reproduce,
    about ten seconds on the default robot, whatever the sliders say) and return the table."""
    progress(0.0, "rerunning the published cases (about ten seconds)")
    return paper_markdown(reproduce.run(progress))


TASKS = (
    Task(
        "paper",
        "Paper figures",
        run_paper,
        "Rerun the published cases of slides 22–24 now (about ten seconds) and compare their "
        "maximum errors with the lecture's",
    ),
)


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
    """The platform, its heading mark, three struts and wheels; the slipping robot's wheels
    also get a red disc, shown when the wheel is past the peak slip."""
    op = GHOST_OPACITY if ghost else None
    body_col = v.GHOST if ghost else v.BODY
    frame = sc.add_frame(root, show_axes=False)
    sc.add_cylinder(
        f"{root}/body", radius=BODY_RADIUS, height=0.05, color=body_col, opacity=op,
        position=(0.0, 0.0, Z_BODY)
    )  # fmt: skip
    sc.add_box(
        f"{root}/heading", color=v.GHOST if ghost else (240, 240, 240),
        dimensions=(0.3, 0.06, 0.02), opacity=op, position=(0.17, 0.0, Z_BODY + 0.035)
    )  # fmt: skip
    wheels, grip, lost = [], [], []
    for i, (sx, sy) in enumerate(WHEEL_POS):
        name = f"{root}/wheel_{i + 1}"
        wf = sc.add_frame(name, show_axes=False)
        disc = sc.add_cylinder(
            f"{name}/disc", radius=R_WHEEL, height=WHEEL_WIDTH, color=v.GHOST if ghost else GRIP,
            opacity=op, wxyz=_AXLE_Y
        )  # fmt: skip
        grip.append(disc)
        if not ghost:
            red = sc.add_cylinder(
                f"{name}/disc_past_peak", radius=R_WHEEL * 1.02, height=WHEEL_WIDTH * 1.05,
                color=LOST, wxyz=_AXLE_Y, visible=False
            )  # fmt: skip
            lost.append(red)
        sc.add_box(
            f"{name}/spoke", color=(200, 200, 200) if ghost else v.SPOKE,
            dimensions=(1.9 * R_WHEEL, WHEEL_WIDTH * 1.15, 0.22 * R_WHEEL), opacity=op
        )  # fmt: skip
        wheels.append(v.Wheel(wf, R_WHEEL))
        sc.add_line_segments(
            f"{root}/strut_{i + 1}",
            points=np.array([[[0.0, 0.0, Z_BODY], [sx * 0.9, sy * 0.9, R_WHEEL]]], np.float32),
            colors=body_col, thickness=2.0 if ghost else 4.0, thickness_units="screen"
        )  # fmt: skip
    return {"frame": frame, "wheels": wheels, "grip": grip, "lost": lost}


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h: dict[str, Any] = {"key": None}
    h["robot"] = _add_robot(sc, "/robot", ghost=False)
    h["ghost"] = _add_robot(sc, "/ghost", ghost=True)
    h["ref"] = v.add_polyline(sc, "/reference/path", color=REF_COLOR, thickness=2.5, z=0.004)
    h["ref_point"] = v.add_marker(sc, "/reference/point", color=REF_COLOR, radius=0.06)
    h["trail"] = v.add_trail(sc, "/trails/robot", color=v.TRAIL, thickness=3.0, z=0.008)
    h["ghost_trail"] = v.add_trail(sc, "/trails/ghost", color=v.GHOST, thickness=2.0, z=0.006)
    curves = (
        ("e_x (m)", (220, 60, 60)), ("e_y (m)", (40, 150, 60)), ("radial (m)", (40, 90, 220)),
        ("ghost radial (m)", (150, 150, 150))
    )  # fmt: skip
    h["plot"] = view.add_plot(MAIN_PLOT, "t (s)", curves, y_label="error (m)", height=200)
    return h


def _since_restart(history: Any) -> int:
    """Index of the first history sample of the current run (the state's t restarts at 0 when
    an action starts the run again)."""
    drops = np.nonzero(np.diff(history.states[:, STATE["t"]]) < 0.0)[0]
    return int(drops[-1]) + 1 if len(drops) else 0


def _pose_robot(hr: dict[str, Any], pose: np.ndarray, thetas: np.ndarray) -> None:
    v.set_pose(hr["frame"], pose[0], pose[1], pose[2])
    for i, w in enumerate(hr["wheels"]):
        w.set(float(WHEEL_POS[i][0]), float(WHEEL_POS[i][1]), WHEEL_YAW[i], float(thetas[i]))


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    s: Setup = p.model
    sv = STATE.view(state)
    _pose_robot(h["robot"], sv.robot[0:3], sv.robot[6:9])  # (x, y, ψ), wheel angles
    _pose_robot(h["ghost"], sv.ghost[0:3], sv.ghost_theta)
    past = _past_peak(sv.lam, s.lam_star)
    for i, (red, disc) in enumerate(zip(h["robot"]["lost"], h["robot"]["grip"], strict=True)):
        lost = (i + 1) in past
        if red.visible != lost:
            red.visible, disc.visible = lost, not lost
    key = (p.trajectory, float(p.speed))
    if h["key"] != key:
        h["key"] = key
        v.set_polyline(h["ref"], s.path, z=0.004)
    X = s.trajectory(sv.t)[0]
    h["ref_point"].position = (float(X[0]), float(X[1]), 0.06)
    if history is None or len(history) < 1:
        return
    states = history.states[_since_restart(history) :]
    xy, ghost_xy = [STATE["x"], STATE["y"]], [STATE["ghost_x"], STATE["ghost_y"]]
    h["trail"].update(history, states[:, xy])
    h["ghost_trail"].update(history, states[:, ghost_xy])
    t = history.t[len(history.t) - len(states) :]
    if len(t) < 2:
        return
    idx = np.linspace(0, len(t) - 1, min(len(t), PLOT_POINTS)).astype(int)
    errors = states[idx, STATE["errors"]]
    h["plot"].data = (t[idx].copy(), *(errors[:, k].copy() for k in range(4)))


# --------------------------------------------------------------------------- checks
def _max_radial(traj: Trajectory) -> float:
    return float(traj.state("max_err_radial")[-1])


def _lost(traj: Trajectory) -> bool:
    return bool(traj.state("t_lost")[-1] >= 0.0)


def _again(traj: Trajectory, rerun: Rerun, **updates: Any) -> Trajectory:
    """The check's run again, as long, with some parameters changed."""
    return rerun({**traj.params.as_dict(), **updates}, float(traj.t[-1] - traj.t[0]))


def _check_mu(traj: Trajectory, rerun: Rerun) -> CheckResult:
    errs = {mu: _max_radial(_again(traj, rerun, mu_peak=mu)) for mu in (0.8, 0.2)}
    errs[0.08] = _max_radial(traj)
    lost = _lost(traj)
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


def _check_limit(traj: Trajectory, rerun: Rerun) -> CheckResult:
    vm_expected = math.sqrt(0.5 * LIMIT_MU * 9.81 * CIRCLE_RADIUS)
    vm = traj.params.model.v_max
    below, lost_below = _max_radial(traj), _lost(traj)
    above_run = _again(traj, rerun, speed=LIMIT_ABOVE)
    above, lost_above = _max_radial(above_run), _lost(above_run)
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


def _check_ramp(traj: Trajectory, rerun: Rerun) -> CheckResult:
    pid = float(traj.state("max_err_x")[-1])
    mb = float(_again(traj, rerun, controller="model-based").state("max_err_x")[-1])
    return CheckResult(
        mb < 0.1 * pid and pid > 0.5,
        f"max |e_x|: PID {pid:.3f} m, model-based {mb:.4f} m",
        "model-based at least 10× smaller than the PID's (≈ 4.4 s × 0.3 m/s ≈ 1.3 m)",
    )


def _check_ghost(traj: Trajectory, rerun: Rerun) -> CheckResult:
    ghost = float(traj.state("ghost_max_err_radial")[-1])
    robot = _max_radial(traj)
    return CheckResult(
        ghost < 0.01 and robot > 1.0,
        f"max radial error: ghost {ghost:.4f} m, slipping robot {robot:.3f} m",
        "ghost < 0.01 m (ideal rolling is the controller's model); slipping robot > 1 m",
    )


def _circle(speed: float, mu: float) -> dict[str, Any]:
    return {"controller": "model-based", "trajectory": "circle", "speed": speed, "mu_peak": mu}


CHECKS = (
    Check(
        "μ_peak falls, the circle is lost",
        "Model-based, circle, speed 1.2 m/s: at μ_peak 0.8 and 0.2 (v_max 2.80 and 1.40 m/s) "
        "the robot stays within millimetres of the circle; press μ 0.08 (v_max 0.89 m/s < "
        "1.2): the wheels turn red and spin, and the radial error grows past 0.5 m.",
        _circle(1.2, 0.08),
        2.0 * math.pi * CIRCLE_RADIUS / 1.2,
        _check_mu,
    ),
    Check(
        "the traction limit v_max",
        f"Set μ_peak = {LIMIT_MU}: the readout v_max is √(0.5 μ g R) = 1.72 m/s. At "
        f"{LIMIT_BELOW} m/s the circle is held within a few cm; at {LIMIT_ABOVE} m/s the "
        "wheels pass the peak slip and the error grows past 0.3 m.",
        _circle(LIMIT_BELOW, LIMIT_MU),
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
        _circle(1.5, 0.05),
        8.0,
        _check_ghost,
    ),
)


# --------------------------------------------------------------------------- actions
ActionFn = Callable[[np.ndarray, Params], tuple[np.ndarray, dict[str, Any]]]


def _restart_with(updates: Callable[[Params], dict[str, Any]]) -> ActionFn:
    """An action that changes the case and starts the run again with it."""

    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
        new = updates(p)
        return (initial(p.replace(**new)), new) if new else (state.copy(), {})

    return apply


def _near_limit(factor: float) -> ActionFn:
    def speed(p: Params) -> dict[str, Any]:
        vm = p.model.v_max
        return {} if vm is None else {"speed": min(max(factor * vm, 0.05), 3.5)}

    return _restart_with(speed)


def _paper_case(controller: str, trajectory: str, speed: float) -> ActionFn:
    return _restart_with(
        lambda p: {"controller": controller, "trajectory": trajectory, "speed": speed}
    )


ACTIONS = (
    *(
        Action.preset(
            f"mu_{mu:g}".replace(".", "_"),
            f"μ_peak = {mu:g}",
            "Slide 22's surfaces; acts on the running robot",
            mu_peak=mu,
        )
        for mu in MU_PRESETS
    ),
    Action("below_limit", "Speed 0.95 v_max", _near_limit(0.95), "Just below the limit"),
    Action("above_limit", "Speed 1.05 v_max", _near_limit(1.05), "Just above the limit"),
    Action(
        "paper_circle",
        "Paper: model-based, circle 1 m/s",
        _paper_case("model-based", "circle", 1.0),
        "Slide 22's circle (radius 2 m)",
    ),
    Action(
        "paper_line",
        "Paper: PID, line 0.1 m/s",
        _paper_case("PID", "ramp", 0.1),
        "Slide 22's straight line",
    ),
)
