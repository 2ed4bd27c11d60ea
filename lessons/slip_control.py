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
0.08). Here q = (u, v, ω) are the platform's velocities in its **own (body) frame**: u forward,
v to the left, ω = ψ̇. The slide writes them as ẋ, ẏ, ψ̇, but the term ψ̇ Q q =
(−M_p ω v, M_p ω u, 0) is the ω × v of Newton's law in a rotating frame: it belongs to
body-frame velocities (with world-frame velocities the law reads M Ẍ = Rot(ψ) r Rᵀ F, without
it). The pose follows from ẋ = u cos ψ − v sin ψ, ẏ = u sin ψ + v cos ψ.

## The two controllers (slide 21)

* **PID**: a Cartesian force F = K_v ė + K_p e + K_i ∫e, sent to the wheels as τ = R⁻ᵀ F.
  With slide 22's gains it is badly under-damped on this robot: the wheels' inertia makes the
  robot feel like m_eff = M_p + 1.5 I_i / r² = 350 kg, so ζ = K_v / (2√(K_p m_eff)) = 0.05.
* **Model-based**: τ = [α] τ′ + β with τ′ = Ẍ_d + K_v ė + K_p e and [α] = R⁻ᵀ M*,
  M* = M + Rᵀ I R, the mass matrix of **ideal rolling**. τ′ is a world-frame acceleration;
  the body-frame q̇ that produces it is Rot(−ψ) τ′ + ω (v, −u), the same ω × v again. On a
  robot that rolls ideally this cancels the dynamics exactly: ë + K_v ė + K_p e = 0,
  critically damped for K_v = 2√K_p.

The **grey ghost** is the same controller driving the same robot that rolls ideally (no slip,
the controller's own model). The **coloured robot** slips. The difference between them is what
slip costs.

## The traction limit

The contacts can push the platform with at most μ_peak N per wheel. For this wheel layout the
worst direction gives exactly

  a_max = 1.5 μ_peak N / M_p = 0.5 μ_peak g

(the wheels' inertia does not count: it loads the motors, not the ground). In the scene it is
the **ring** around the robot (0.25 m per m/s²); the **arrow** is the acceleration the
controller asks for: the platform acceleration its torques would give if the wheels rolled
(readout "Acceleration asked"). For the model-based controller that is τ′ = Ẍ_d + K_v ė + K_p e:
on the path about the path's own acceleration, but once the robot has slid off, the K_p e term
asks K_p = 15 m/s² for every metre of error, far more than any a_max: the wheels keep spinning.

A circle of radius R at speed v needs v² / R, so the fastest circle the robot can hold is

  v_max = √(a_max R) = 2.80, 1.40, 0.886 m/s on the 2 m circle for μ_peak = 0.8, 0.2, 0.08.

Below v_max the model-based controller holds the circle to a fraction of a millimetre, and the
error still grows as μ_peak falls (about 0.15 mm at 0.8, 0.74 mm at 0.2 at 1 m/s): the wheels
must slip a little to push, more on a slippery floor, and the controller's model knows no slip.
Above v_max the commanded force exceeds what the contacts can give, a wheel's slip passes λ*
(its colour turns **red**), the force falls with more slip, the wheel **spins** (λ → 1:
traction lost) and the robot slides off the circle: the error keeps growing. Find v_max
yourself: raise the reference speed until the wheels turn red. For the figure eight v_max
comes from its peak acceleration. The straight ramp needs no acceleration except at its start
and stop, where the model-based controller asks for about K_v v at once. From rest the wheels
then slip past λ* for a moment (at standstill a slow spin is already a large slip ratio), but
asking more than a_max for a moment does not lose traction for good: the heavy wheels take most
of the torque (I_i / r² = 200 kg each against the 50 kg platform), the demand decays within
about 1/√K_p s and the wheels grip again. Only from about three times a_max / K_v do they keep
spinning. On the circle the demand v²/R never lets up, and the limit is sharp.

## What the paper reported (slides 22–23)

The PID on a straight line: maximum x error ≈ 0.5 m, y error ≈ 0.2 m. The lecture's reference
"goes up in a ramp and stays at the same place", so here x_d ramps to 4 m at 0.1 m/s and then
holds (the lecture gives neither length nor speed). The under-damped PID lags 0.44 m behind
during the ramp; the stop starts a second transient that adds to the first one's ringing, and
max |e_x| reaches 0.65 m about ten seconds after the stop (other ramp lengths give between 0.44
and 0.86 m). The model-based controller on the 2 m circle gets worse as μ_peak falls from 0.8
to 0.08, up to ≈ 1.7 m radial error. The **Paper figures** button (under Actions) reruns those
cases now, live on this machine (about ten seconds; nothing is cached) and shows the
maximum errors beside the lecture's values with every modelling assumption the paper leaves
open (ramp, circle speed, start state, curve shape). Two findings: the line's y error is
exactly zero here, because the ramp runs along the wheel layout's mirror axis; and the circle
is either held (below v_max) or lost (above it), with little in between.

## Using the lab

Changing the **controller, the path or the speed** starts the run again at the path's start (the
circle and the figure eight on the path with its velocity; the ramp from rest). μ_peak, the gains
and the masses act on the running robot: switch μ_peak from 0.8 to 0.08 mid-lap and watch the
ring shrink inside the arrow and the wheels go red. Main plot: how far each robot is from the
path (on the circle |X − centre| − R, otherwise the distance to the reference point), the
slipping robot against the ghost, in millimetres. Second plot: the acceleration asked against
a_max. The simulation follows the stiff slip exactly (an exponential integrator), so even the
sub-millimetre errors are the model's, not the integrator's, to about a percent. Sources: A. Ghosal, *Robotics:
basics and advanced concepts*, NPTEL 2020, slides 20–24; R. Balakrishna and A. Ghosal,
*Modeling of slip for wheeled mobile robots*, IEEE Trans. Robotics and Automation 11(1), 1995.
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
RAMP_LENGTH = reproduce.LINE_LENGTH  # m: x_d ramps up to 4 m and stays there (as reproduce)
EIGHT_SIZE = 2.0  # m, half-width of the figure eight
L_WHEEL = 0.5  # m (slide 22)
R_WHEEL = 0.1  # m (slide 22)
MU_PRESETS = (0.8, 0.2, 0.08)
DT = 1.0 / 60.0
ORDER = 70
CAMERA = ((1.9, -2.4, 3.6), (1.3, 1.5, 0.0))
MAIN_PLOT = "Distance from the path: slipping robot and ghost"
FOLLOW = "/robot"
PLOT_POINTS = 600
TRACKING_TOL = 0.05  # m: "tracking" in the status below this radial error
SPINNING = 0.99  # |λ| at which a wheel spins (λ → 1) or locks (λ → −1): traction lost
RING_SCALE = 0.25  # m of ring radius / arrow length per m/s² in the scene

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
    "t_lost",  # first time a wheel spun or skidded, |λ| ≥ SPINNING (-1: never)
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
    a_path: float  # the path's own peak acceleration (circle v²/R; 0 on the ramp) [m/s²]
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

    v_max is the fastest reference speed whose own acceleration a_path stays within a_max;
    a_path scales with v². Circle: a_path = v² / R. Figure eight: its peak acceleration,
    sampled from the trajectory. Ramp: a_path = 0 and v_max None (a straight line at constant
    speed needs no acceleration; only its start and stop do)."""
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
    if p.trajectory == "ramp":
        path, a_path = np.array([[-0.5, 0.0], [RAMP_LENGTH + 0.5, 0.0]]), 0.0
    elif p.trajectory == "circle":
        (cx, cy), a_path = traj.center, float(p.speed) ** 2 / CIRCLE_RADIUS
        path = v.circle_points(cx, cy, CIRCLE_RADIUS, 160)
    else:
        ts = np.linspace(0.0, traj.period, 721)
        path = np.array([traj(float(t))[0][:2] for t in ts[::3]])
        a_path = max(math.hypot(*traj(float(t))[2][:2]) for t in ts)
    vm = None if a_path == 0.0 else float(p.speed) * math.sqrt(a_max / a_path)
    return Setup(plant, controller, curve, traj, curve.peak()[0], a_max, a_path, vm, path)


def _case(p: Params) -> tuple[float, float, float]:
    return CONTROLLERS.index(p.controller), TRAJECTORIES.index(p.trajectory), float(p.speed)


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


def asked(state: np.ndarray, p: Params) -> np.ndarray:
    """World-frame platform acceleration the controller's torques would give if the wheels
    rolled (slide 21's ideal-rolling model M* q̇ + ω Q q = Rᵀ τ): body frame
    (u̇ − ω v, v̇ + ω u), rotated by ψ. From the parameters now (a gain changed while paused
    shows at once)."""
    s: Setup = p.model
    sv = STATE.view(state)
    y = sv.robot
    tau = s.controller.torque(y, s.trajectory(sv.t), sv.integral)
    qd = pf.ideal_rhs(y[:6], tau, s.plant, check=False)[3:6]
    ax, ay = qd[0] - y[5] * y[4], qd[1] + y[5] * y[3]
    c, sn = math.cos(y[2]), math.sin(y[2])
    return np.array([c * ax - sn * ay, sn * ax + c * ay])


def _errors(robot: np.ndarray, ghost: np.ndarray, ref: Any, traj: Any) -> np.ndarray:
    """(e_x, e_y, radial error) of the robot and the ghost's radial error: on the circle
    |X − centre| − R, on the other paths the distance to the reference point."""
    xd, yd = float(ref[0][0]), float(ref[0][1])
    (cx, cy), r = (
        (traj.center, CIRCLE_RADIUS) if isinstance(traj, control.Circle) else ((xd, yd), 0.0)
    )
    x, y, gx, gy = float(robot[0]), float(robot[1]), float(ghost[0]), float(ghost[1])
    return np.array(
        [xd - x, yd - y, math.hypot(x - cx, y - cy) - r, math.hypot(gx - cx, gy - cy) - r]
    )


def initial(p: Params) -> np.ndarray:
    s: Setup = p.model
    y = _start(p, s)
    err = _errors(y, y, s.trajectory(0.0), s.trajectory)
    return STATE.pack(
        robot=y, ghost=y[:6], ghost_theta=0.0, integral=0.0, ghost_integral=0.0, t=0.0,
        errors=err, max_errors=np.abs(err), t_lost=-1.0, case=_case(p)
    )  # fmt: skip


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    """Both robots one step of control.closed_loop_step, each under its own copy of the
    controller, evaluated continuously: the slipping one on the slip plant (exponential
    Rosenbrock-Euler substeps: exact on the stiff slip modes), the ghost on the ideal-rolling
    plant."""
    s: Setup = p.model
    ctrl, plant, traj = s.controller, s.plant, s.trajectory
    sv = STATE.view(state)
    nz = ctrl.n_internal
    y1, z = control.closed_loop_step(ctrl, traj, plant, s.curve, sv.robot, sv.integral[:nz],
                                     sv.t, dt)  # fmt: skip
    g1, gz = control.closed_loop_step(ctrl, traj, plant, None, sv.ghost, sv.ghost_integral[:nz],
                                      sv.t, dt)  # fmt: skip
    t1 = sv.t + dt
    err = _errors(y1, g1, traj(t1), traj)
    lost = (
        sv.t_lost < 0.0
        and float(np.max(np.abs(pf.slip_ratios(y1, plant, check=False)))) >= SPINNING
    )
    return STATE.replace(
        state, robot=y1, ghost=g1, t=t1,
        integral=z if nz else sv.integral, ghost_integral=gz if nz else sv.ghost_integral,
        ghost_theta=sv.ghost_theta + dt * (plant.mats.R @ g1[3:6]),  # rolling: θ̇ = R q
        errors=err, max_errors=np.maximum(sv.max_errors, np.abs(err)),
        t_lost=t1 if lost else sv.t_lost
    )  # fmt: skip


# --------------------------------------------------------------------------- readouts
def _mm(name: str, label: str) -> Readout:
    return Readout(name, label, "m", 2, "mm", 1000.0)


READOUTS = (
    Readout("status", "Status"),
    Readout("t", "Time since the run started", "s", 1),
    _mm("err_x", "Error e_x = x_d − x"),
    _mm("err_y", "Error e_y = y_d − y"),
    _mm("err_radial", "Radial error"),
    _mm("max_err_x", "max |e_x|"),
    _mm("max_err_y", "max |e_y|"),
    _mm("max_err_radial", "max |radial error|"),
    _mm("ghost_max_err_radial", "Ghost (ideal rolling): max |radial error|"),
    Readout("lambda_1", "Slip λ₁"),
    Readout("lambda_2", "Slip λ₂"),
    Readout("lambda_3", "Slip λ₃"),
    Readout("lambda_star", "Peak slip λ*"),
    Readout("past_peak", "Wheels past the peak (|λ| > λ*)"),
    Readout("a_max", "Traction limit a_max = 0.5 μ_peak g (ring)", "m/s²"),
    Readout("a_path", "Path's acceleration (circle v²/R, eight: peak)", "m/s²"),
    Readout("asked", "Acceleration asked (arrow: if the wheels rolled)", "m/s²"),
    Readout("v_max", "Fastest reference speed v_max (circle, eight)", "m/s"),
    Readout("t_lost", "Traction lost (a wheel spins or skids) at", "s", 2),
)
_COPIED: tuple[str, ...] = ("t", "err_x", "err_y", "err_radial", "max_err_x", "max_err_y")
_COPIED += ("max_err_radial", "ghost_max_err_radial")


def _past_peak(lam: np.ndarray, lam_star: float) -> list[int]:
    return [i + 1 for i in range(3) if abs(float(lam[i])) > lam_star]


def _status(lam: np.ndarray, lam_star: float, t_lost: float, radial: float) -> str:
    lost = [f"wheel {i + 1} {'spinning' if x > 0 else 'skidding'}"
            for i, x in enumerate(lam) if abs(x) >= SPINNING]  # fmt: skip
    if lost:
        return "traction lost: " + ", ".join(lost)
    if past := _past_peak(lam, lam_star):
        return f"wheel {', '.join(map(str, past))} past the peak slip: its force falls as it slips"
    if t_lost >= 0.0:
        return f"every wheel grips again (a wheel spun at t = {t_lost:.2f} s)"
    if abs(radial) < TRACKING_TOL:
        return "tracking: every wheel grips (left of the μ(λ) peak)"
    return f"every wheel grips, but the robot is {abs(radial):.2f} m off (the controller's doing)"


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    s: Setup = p.model
    sv = STATE.view(state)
    lam = pf.slip_ratios(sv.robot, s.plant, check=False)
    past = _past_peak(lam, s.lam_star)
    return {
        "status": _status(lam, s.lam_star, sv.t_lost, sv.err_radial),
        **{name: getattr(sv, name) for name in _COPIED},
        **{f"lambda_{i + 1}": float(lam[i]) for i in range(3)},
        "lambda_star": s.lam_star,
        "past_peak": ", ".join(f"wheel {i}" for i in past) if past else "none",
        "a_max": s.a_max,
        "a_path": s.a_path,
        "asked": float(np.hypot(*asked(state, p))),
        "v_max": s.v_max,
        "t_lost": sv.t_lost if sv.t_lost >= 0.0 else None,
    }


def equation(state: np.ndarray, p: Params) -> str:
    """The path's demand against the traction limit, and what the controller asks now."""
    s: Setup = p.model
    g = s.plant.g
    lim = f"a_max = 0.5 μ_peak g = 0.5 · {p.mu_peak:.2f} · {g:.2f} m/s² = {s.a_max:.2f} m/s²"
    if s.v_max is None:
        first = f"straight ramp: Ẍ_d = 0 except at its start and stop; {lim}"
    else:
        need = f"v²/R = ({p.speed:.2f} m/s)² / {CIRCLE_RADIUS:.0f} m"
        if p.trajectory == "figure-eight":
            need = "peak |Ẍ_d|"
        cmp = "≤" if s.a_path <= s.a_max else ">"
        first = f"{need} = {s.a_path:.2f} m/s² {cmp} {lim}; v_max = {s.v_max:.2f} m/s"
    a = float(np.hypot(*asked(state, p)))
    return f"{first}  \nasked now |a| = {a:.2f} m/s² = {a / s.a_max:.0%} of a_max (arrow vs ring)"


# --------------------------------------------------------------------------- paper figures
def run_paper(params: Params, progress: Callable[[float, str], None]) -> str:
    """The **Paper figures** task: rerun the published cases now (wmr_lab.physics.reproduce,
    about ten seconds on the default robot, whatever the sliders say) and return the table."""
    progress(0.0, "rerunning the published cases (about ten seconds)")
    return reproduce.format_markdown(reproduce.run(progress))


TASKS = (
    Task("paper", "Paper figures", run_paper, "Rerun the published cases of slides 22–24 now "
         "(about ten seconds) and compare their maximum errors with the lecture's"),
)  # fmt: skip


# --------------------------------------------------------------------------- view
BODY_RADIUS = 0.38
WHEEL_WIDTH = 0.06
Z_BODY = R_WHEEL + 0.04
Z_LIMIT = Z_BODY + 0.06  # the ring and the arrow, above the body
ARROW_MAX = 2.5  # m: longer arrows are drawn this long (the readout has the number)
GRIP = (35, 35, 40)
LOST = (225, 30, 30)
REF_COLOR = (40, 120, 220)
RING_COLOR = (225, 30, 30)
ASK_COLOR = (20, 160, 70)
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
    h: dict[str, Any] = {"key": None, "ring": None}
    h["robot"] = _add_robot(sc, "/robot", ghost=False)
    h["ghost"] = _add_robot(sc, "/ghost", ghost=True)
    h["ref"] = v.add_polyline(sc, "/reference/path", color=REF_COLOR, thickness=2.5, z=0.004)
    h["ref_point"] = v.add_marker(sc, "/reference/point", color=REF_COLOR, radius=0.06)
    h["trail"] = v.add_trail(sc, "/trails/robot", color=v.TRAIL, thickness=3.0, z=0.008)
    h["ghost_trail"] = v.add_trail(sc, "/trails/ghost", color=v.GHOST, thickness=2.0, z=0.006)
    h["limit"] = sc.add_frame("/limit", show_axes=False)  # follows the slipping robot
    h["ring_line"] = v.add_polyline(sc, "/limit/ring", color=RING_COLOR, thickness=3.0)
    h["arrow"] = v.add_arrows(sc, "/limit/asked", 1, color=ASK_COLOR, radius=0.025)
    curves = (("slipping robot (mm)", v.TRAIL), ("ghost, ideal rolling (mm)", (110, 110, 110)))
    h["plot"] = view.add_plot(MAIN_PLOT, "t (s)", curves, y_label="distance (mm)", height=200)
    h["accel"] = view.add_plot(
        "Acceleration asked and the traction limit", "t (s)",
        (("asked (m/s²)", ASK_COLOR), ("a_max (m/s²)", RING_COLOR, {"dash": [6, 4]})),
        y_label="m/s²", height=160
    )  # fmt: skip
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
    past = _past_peak(pf.slip_ratios(sv.robot, s.plant), s.lam_star)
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
    # the traction limit (ring, radius ∝ a_max: μ_peak acts at once) and the demand (arrow)
    h["limit"].position = (float(sv.x), float(sv.y), 0.0)
    if h["ring"] != s.a_max:
        h["ring"] = s.a_max
        v.set_polyline(h["ring_line"], v.circle_points(0.0, 0.0, RING_SCALE * s.a_max, 72), Z_LIMIT)
    a = RING_SCALE * asked(state, p)
    n = float(np.hypot(*a))
    v.set_arrows(h["arrow"], np.zeros(2), a * min(1.0, ARROW_MAX / n) if n else a, z=Z_LIMIT)
    if history is None or len(history) < 1:
        return
    first = _since_restart(history)
    states = history.states[first:]
    xy, ghost_xy = [STATE["x"], STATE["y"]], [STATE["ghost_x"], STATE["ghost_y"]]
    h["trail"].update(history, states[:, xy])
    h["ghost_trail"].update(history, states[:, ghost_xy])
    idx = np.linspace(0, len(states) - 1, max(2, min(len(states), PLOT_POINTS))).astype(int)
    t = history.t[first:][idx]
    if t[-1] == t[0]:  # one sample (paused at the start): a level segment one second long
        t = t + (0.0, 1.0)
    dist = 1000.0 * np.abs(states[idx][:, [STATE["err_radial"], STATE["ghost_err_radial"]]])
    h["plot"].data = (t, dist[:, 0].copy(), dist[:, 1].copy())
    h["accel"].data = (t.copy(), history.readout("asked")[first:][idx], np.full(len(t), s.a_max))


# --------------------------------------------------------------------------- checks
def _last(traj: Trajectory, name: str) -> float:
    return float(traj.state(name)[-1])


def _max_radial(traj: Trajectory) -> float:
    return _last(traj, "max_err_radial")


def _lost(traj: Trajectory) -> bool:
    return _last(traj, "t_lost") >= 0.0


def _again(traj: Trajectory, rerun: Rerun, **updates: Any) -> Trajectory:
    """The check's run again, as long, with some parameters changed."""
    return rerun({**traj.params.as_dict(), **updates}, float(traj.t[-1] - traj.t[0]))


def _check_mu(traj: Trajectory, rerun: Rerun) -> CheckResult:
    errs = {mu: _max_radial(_again(traj, rerun, mu_peak=mu)) for mu in (0.8, 0.2)}
    errs[0.08] = _max_radial(traj)
    lost = _lost(traj)
    ok = 3.0 * errs[0.8] < errs[0.2] < 0.005 < 0.5 < errs[0.08] and lost
    return CheckResult(
        ok,
        "max radial error "
        + ", ".join(f"μ {mu}: {e:.4f} m" for mu, e in errs.items())
        + f"; traction {'lost' if lost else 'kept'} at 0.08",
        "grows as μ_peak falls: at 0.2 over 3× that at 0.8 and below 5 mm, > 0.5 m with the "
        "wheels spinning at 0.08",
    )


LIMIT_MU = 0.3
LIMIT_BELOW, LIMIT_ABOVE = 1.60, 1.85  # m/s, either side of √(0.5 · 0.3 · 9.81 · 2) = 1.716


def _check_limit(traj: Trajectory, rerun: Rerun) -> CheckResult:
    vm_expected = math.sqrt(0.5 * LIMIT_MU * 9.81 * CIRCLE_RADIUS)
    vm = traj.params.model.v_max
    below, lost_below = _max_radial(traj), _lost(traj)
    above_run = _again(traj, rerun, speed=LIMIT_ABOVE)
    above, lost_above = _max_radial(above_run), _lost(above_run)
    ok = vm is not None and abs(vm - vm_expected) < 1e-3 and LIMIT_BELOW < vm < LIMIT_ABOVE
    ok = ok and below < 0.03 and not lost_below and above > 0.3 and lost_above
    return CheckResult(
        ok,
        f"v_max readout {vm:.3f} m/s; at {LIMIT_BELOW} m/s max radial {below:.4f} m "
        f"({'lost' if lost_below else 'held'}), at {LIMIT_ABOVE} m/s {above:.3f} m "
        f"({'lost' if lost_above else 'held'})",
        f"v_max = √(0.5 μ g R) = {vm_expected:.3f} m/s; held (< 0.03 m) below, lost (> 0.3 m) "
        "above",
    )


def _check_ramp(traj: Trajectory, rerun: Rerun) -> CheckResult:
    pid = _last(traj, "max_err_x")
    mb = _last(_again(traj, rerun, controller="model-based"), "max_err_x")
    return CheckResult(
        mb < 0.1 * pid and pid > 0.5,
        f"max |e_x|: PID {pid:.3f} m, model-based {mb:.4f} m",
        "model-based at least 10× smaller than the PID's (≈ 4.4 s × 0.3 m/s ≈ 1.3 m)",
    )


def _check_ghost(traj: Trajectory, rerun: Rerun) -> CheckResult:
    ghost = _last(traj, "ghost_max_err_radial")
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
        "the robot stays within a few millimetres of the circle, five times farther at 0.2 "
        "(0.3 and 1.6 mm); press μ 0.08 (v_max 0.89 m/s < 1.2): the wheels turn red and spin, "
        "and the radial error grows past 0.5 m.",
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


# --------------------------------------------------------------------------- exercises
def _case_wrong(traj: Trajectory, controller: str, path: str) -> Verdict | None:
    """not_yet if the run is not (controller, path) or has not run yet; else None."""
    p = traj.params
    if p.controller != controller or p.trajectory != path:
        return not_yet(
            f"this run is the {p.controller} controller on the {p.trajectory}.",
            hint=f"choose Controller {controller} and Reference path {path}",
        )
    if len(traj.t) < 2:
        return not_yet("the run has not started.", hint="press Play and let it run")
    return None


def _judge_ghost(traj: Trajectory) -> Verdict:
    if wrong := _case_wrong(traj, "model-based", "circle"):
        return wrong
    s: Setup = traj.params.model
    rob, gh = _max_radial(traj), _last(traj, "ghost_max_err_radial")
    mu = min(pp.mu_peak for _, pp in traj.param_timeline or ((0.0, traj.params),))
    if rob > 1.0 and gh < 0.01:
        return yes(
            f"the slipping robot got {1000 * rob:.0f} mm off the circle while the ghost stayed "
            f"within {1000 * gh:.2f} mm: at μ_peak {mu:.2f} a_max = {0.5 * mu * 9.81:.2f} m/s² "
            f"is below the circle's v²/R = {s.a_path:.2f} m/s², and the controller's "
            "ideal-rolling model does not know it."
        )
    return not_yet(
        f"max |radial error| is {1000 * rob:.1f} mm (ghost {1000 * gh:.2f} mm).",
        hint=f"lower μ_peak below 2 v²/(g R) = {2 * s.a_path / 9.81:.2f} and let it run",
    )


def _judge_fastest(traj: Trajectory) -> Verdict:
    if wrong := _case_wrong(traj, "model-based", "circle"):
        return wrong
    p, s = traj.params, traj.params.model
    if len({pp.mu_peak for _, pp in traj.param_timeline} | {p.mu_peak}) > 1:
        return not_yet("μ_peak changed during this lap.", hint="set μ_peak, then the speed")
    frac, lap, t = p.speed / s.v_max, 2.0 * math.pi * CIRCLE_RADIUS / p.speed, _last(traj, "t")
    err = _max_radial(traj)
    what = f"v = {p.speed:.2f} m/s is {frac:.0%} of v_max = {s.v_max:.2f} m/s"
    if frac < 0.95:
        return not_yet(f"{what}.", hint="raise Reference speed v to at least 0.95 v_max")
    if _lost(traj) or err >= 0.01:
        return not_yet(
            f"{what}, and the circle is lost (max |radial error| {1000 * err:.0f} mm).",
            hint="above v_max no controller can hold it: come back just below v_max",
        )
    if t < lap:
        return not_yet(f"{what}; the lap takes {lap:.1f} s, t = {t:.1f} s.", hint="let it run")
    return yes(f"{what} and the robot held a whole lap within {1000 * err:.2f} mm.")


def _judge_ramp(traj: Trajectory) -> Verdict:
    if wrong := _case_wrong(traj, "model-based", "ramp"):
        return wrong
    p, s = traj.params, traj.params.model
    peak = float(np.nanmax(traj.readouts["asked"]))
    ask = f"from rest at v = {p.speed:.2f} m/s the controller asked up to {peak:.2f} m/s² "
    ask += f"(K_v v = {p.Kv * p.speed:.2f} m/s² at the start), {peak / s.a_max:.1f}× a_max"
    if _lost(traj):
        return yes(f"a wheel spun at t = {_last(traj, 't_lost'):.2f} s: {ask}.")
    if _last(traj, "t") < 2.0:
        return not_yet("the start has not played out yet.", hint="let it run 2 s")
    return not_yet(
        f"the wheels gripped again: {ask}, but only for a moment, and the heavy wheels took "
        "most of the torque.",
        hint=f"raise Reference speed v towards 3 a_max/K_v = {3 * s.a_max / p.Kv:.2f} m/s",
    )


def _judge_line(traj: Trajectory) -> Verdict:
    if wrong := _case_wrong(traj, "PID", "ramp"):
        return wrong
    p, s = traj.params, traj.params.model
    if abs(p.speed - reproduce.LINE_SPEED) > 1e-9:
        return not_yet(f"v = {p.speed:.2f} m/s.", hint="press Paper: PID, ramp 0.1 m/s")
    t, ex, stop = traj.state("t"), np.abs(traj.state("err_x")), s.trajectory.duration
    if t[-1] < stop + 12.0:
        return not_yet(
            f"t = {t[-1]:.1f} s; x_d stops at {RAMP_LENGTH:g} m at t = {stop:.0f} s and the "
            "largest error comes about ten seconds later.",
            hint=f"let it run past t = {stop + 12:.0f} s (raise the playback speed)",
        )
    during, after = float(np.max(ex[t < stop])), float(np.max(ex[t >= stop]))
    return yes(
        f"max |e_x| = {1000 * _last(traj, 'max_err_x'):.0f} mm: {1000 * during:.0f} mm during "
        f"the ramp and {1000 * after:.0f} mm after the stop, against the lecture's \"about "
        "half a meter\"; the stop's transient adds to the start's ringing."
    )


EXERCISES = (
    Exercise(
        "ghost-stays",
        "Controller model-based, Reference path circle: lower Peak adhesion μ_peak until max "
        "|radial error| passes 1000 mm while Ghost (ideal rolling): max |radial error| stays "
        "below 10 mm.",
        _judge_ghost,
        "Compare a_max (the ring) with the path's acceleration v²/R.",
    ),
    Exercise(
        "fastest-circle",
        "Controller model-based, Reference path circle: pick a Peak adhesion μ_peak, then set "
        "Reference speed v to at least 95 % of v_max and hold the circle for a whole lap with "
        "max |radial error| below 10 mm.",
        _judge_fastest,
        "v_max = √(a_max R) is in the readouts; just above it the wheels turn red.",
    ),
    Exercise(
        "ramp-start",
        "Controller model-based, Reference path ramp (it starts from rest): raise Reference "
        "speed v until Traction lost (a wheel spins or skids) at shows a time. The arrow leaves "
        "the ring long before.",
        _judge_ramp,
        "Asking more than a_max for a moment is not enough: the heavy wheels absorb it.",
    ),
    Exercise(
        "paper-line",
        "Press Paper: PID, ramp 0.1 m/s and let it run past t = 52 s (x_d stops at t = 40 s); "
        'compare max |e_x| with the lecture\'s "about half a meter".',
        _judge_line,
        "The stop starts a second transient of the under-damped PID.",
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
        _paper_case("model-based", "circle", reproduce.CIRCLE_SPEED),
        "Slide 22's circle (radius 2 m)",
    ),
    Action(
        "paper_line",
        "Paper: PID, ramp 0.1 m/s",
        _paper_case("PID", "ramp", reproduce.LINE_SPEED),
        "Slide 22's straight line (Reference path: ramp): x_d ramps to 4 m and holds",
    ),
)
