"""# Omni-wheels and invertibility

Slides 15–16: a robot on three omni-wheels (or four mecanum wheels) moves in any direction and
turns on the spot. See the wheel rates θ̇ = [R](ẋ, ẏ, ψ̇), the barrels' sliding speeds, what is
lost when L1 + L2 + L3 = 0 makes [R] singular, and why the sliding speeds alone cannot turn the
robot.

## One omni-wheel (slide 15)

An omni-wheel carries free **barrels** (small rollers) around its rim. The wheel turns about its
axle at the rate θ̇; the barrel touching the ground turns about its own axis and lets the wheel
centre **slide** with the sliding speed σ. With the barrel axis at the angle α to the wheel axis,
the wheel-centre velocity, split along the wheel's drive direction d and its axle a, is

  v_centre = (r θ̇ + σ cos α) d + (σ sin α) a.

For α = 90° (the ordinary omni-wheel) this is (r θ̇, σ): the wheel drives along d like any wheel
and slides freely along its axle. A mecanum wheel has α = ±45°. As α → 0 the free direction
becomes the drive direction and the wheel can no longer move along its axle.

The **close-up** (the larger wheel standing behind the robot) is wheel 1 magnified: it turns at θ̇₁
and each barrel turns about its own axis at σ₁ / ρ, ρ = 0.225 r the barrel radius. Its blue arrow
is r θ̇₁ d, the magenta one the sliding part σ₁ (cos α d + sin α a), the green one their sum, the
wheel-centre velocity.

## Three omni-wheels (slide 16)

Wheel i sits at the body angle βᵢ = 0°, 120°, 240°, its contact point at the signed distance Lᵢ
from the centre along the radial axle aᵢ = (cos βᵢ, sin βᵢ), and drives along
dᵢ = (−sin βᵢ, cos βᵢ). No slip at the wheels gives, for α = 90° and the body twist
(ẋ, ẏ, ψ̇) (body frame: x forward, y left),

  θ̇₁ = (ẏ + L₁ ψ̇) / r,
  θ̇₂ = (−(√3/2) ẋ − ẏ/2 + L₂ ψ̇) / r,
  θ̇₃ = ((√3/2) ẋ − ẏ/2 + L₃ ψ̇) / r,   i.e. θ̇ = [R] (ẋ, ẏ, ψ̇)ᵀ,

and det[R] = (√3/2)(L₁ + L₂ + L₃) / r³ (for any equal α, divided by sin²α). While
L₁ + L₂ + L₃ ≠ 0, [R] can be inverted: **every motion can be commanded with the wheel rates.**
The lesson never inverts [R] to move the robot: it computes each wheel's contact-point velocity
from slide 15's wheel equation (unknowns: the body twist and the three sliding speeds) and moves
the robot with the twist that makes all the wheels agree.

**Singular geometry.** At L₁ + L₂ + L₃ = 0 the matrix is singular: one motion (a rotation about
some point, shown by the red marker and arc) turns no wheel, so the wheels can neither produce
nor stop it, and the wheel rates always sum to zero. The lesson then drops the part of your
command along that motion (least squares, the pseudo-inverse of [R]) and says so in the status.
Before that, the condition number of [R] grows and the status warns: the weakest motion needs
almost no wheel motion, so small wheel-rate errors make large errors in it. The number is taken
with ψ̇ measured as a speed at the robot's characteristic length L_c (the RMS of the Lᵢ), so it
is the same in metres or millimetres (cond of [R] itself is not: its ψ̇ column has other units).

**Sliding speeds only.** The same contact equations give σ = [S] (ẋ, ẏ, ψ̇)ᵀ with
σᵢ = (ẋ cos βᵢ + ẏ sin βᵢ) / sin α: the ψ̇ column of [S] is zero (rotation slides no barrel), so
[S] has rank 2 and is not invertible: **the robot cannot be controlled by σ alone** (slide 16).
Tick *drive with sliding speeds only* (imagine the barrels driven and the wheels free): the robot
still translates as commanded, but a commanded ψ̇ produces no rotation; the red label names the
lost motion.

## Mecanum

The *mecanum* robot has four wheels at (±0.25 m, ±0.20 m) all driving along body x, rollers at
α = ∓45° (the usual "X" arrangement, Lynch & Park, *Modern Robotics*, eq. 13.10). Four wheels
for three motions: [R] is 4 × 3, so the readouts show its rank and smallest singular value; its
sliding matrix cannot produce forward motion. The L and α sliders apply to the three-wheel robot.

## What you see

- orange bars standing on each wheel: the wheel rate θ̇ᵢ (up = positive, 0.05 m per rad/s);
- magenta arrows at the contacts: the sliding velocity σᵢ along the barrel's free direction;
- grey arrow: the commanded velocity; green: the velocity the robot actually has; grey curve:
  the path its centre will take in the next 3 s. All three change as soon as you move a
  slider, even while the run is paused;
- red marker, arc or arrow: the motion that is lost (singular) or nearly lost (warning);
- the chart: the condition number κ of [R] as L3 would change it (L1, L2 and α as you set
  them), with the present L3 as a dot. κ shoots up where L1 + L2 + L3 = 0: there [R] cannot
  be inverted. The dashed line is the level above which the status warns. The drawn wheels
  all have one size; they turn so that they roll on the floor.

Source: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020, slides 15–16
(omni-wheel of Balakrishna & Ghosal, 1995).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import *  # the lesson contract: its __all__
from wmr_lab.physics import omni

THREE = "three-omni"
MECANUM = "mecanum"
MEC_HALF_LENGTH = 0.25  # m
MEC_HALF_WIDTH = 0.20  # m
BARREL_FRACTION = 0.225  # barrel radius / wheel radius
COND_WARN = 30.0  # condition number of [R] above which the status warns
MAX_SPEED = 0.5  # m/s
MAX_RATE = math.radians(90)  # rad/s

# drawing constants (m)
R_VIS = 0.06  # drawn wheel radius
BAR_BASE = 0.32  # height of the bars' zero line
BAR_SCALE = 0.05  # m of bar per rad/s
BAR_MAX = 0.3  # bars are clipped to +-BAR_MAX
SIGMA_SCALE = 0.8  # m of arrow per m/s
VEL_SCALE = 1.0  # m of arrow per m/s
ARC_N = 40
LABEL_OUT = 0.14  # wheel-rate labels sit this far outside their wheel
PREDICT_SECONDS = 3.0  # the predicted path of the centre
CLOSE_OFFSET = (0.6, 0.8)  # the close-up stands here, beside and behind the robot (world)
CLOSE_YAW = math.radians(-40)
CLOSE_K = 0.5  # size of the close-up: 1 = a wheel of radius 0.4 m
CLOSE_R = 0.40 * CLOSE_K  # outer radius of the close-up wheel
CLOSE_RHO = 0.09 * CLOSE_K  # barrel radius in the close-up
CLOSE_SCALE = 1.0  # m of arrow per m/s in the close-up
K_TOP = 60.0  # top of the condition-number chart
MAIN_PLOT = "Condition number κ of [R] against L3"
DOT = {"points": {"show": True, "size": 10}, "width": 0}
N_PER_ROW = 6  # slide 15: six barrels per row, two rows

PARAMS = (
    choice(
        "robot",
        "Robot",
        (THREE, MECANUM),
        THREE,
        "three-omni: slide 16's robot. mecanum: four wheels, rollers at ±45°.",
    ),
    toggle(
        "sliding_only",
        "Drive with sliding speeds only",
        False,
        "Command the barrels' sliding speeds σ instead of the wheel rates (slide 16)",
    ),
    number("u", "Desired ẋ (body, forward)", "m/s", -MAX_SPEED, MAX_SPEED, 0.01, 0.2),
    number("v", "Desired ẏ (body, left)", "m/s", -MAX_SPEED, MAX_SPEED, 0.01, 0.1),
    Param(
        "w",
        "Desired ψ̇ (turn rate)",
        "rad/s",
        -MAX_RATE,
        MAX_RATE,
        math.radians(1),
        math.radians(20),
        "Counter-clockwise positive",
        display_unit="°/s",
        display_scale=180 / math.pi,
    ),
    number("L1", "L1 (wheel 1 contact distance)", "m", -0.6, 0.6, 0.01, 0.30, "Signed"),
    number("L2", "L2 (wheel 2 contact distance)", "m", -0.6, 0.6, 0.01, 0.25, "Signed"),
    number("L3", "L3 (wheel 3 contact distance)", "m", -0.6, 0.6, 0.01, 0.35, "Signed"),
    number("r", "Wheel radius r", "m", 0.03, 0.12, 0.005, 0.06),
    number(
        "alpha",
        "Barrel angle α (three-omni)",
        "rad",
        math.radians(10),
        math.radians(90),
        math.radians(1),
        math.radians(90),
        "Angle of the barrel axis to the wheel axis; 90° = ordinary omni-wheel",
        degrees=True,
    ),
)

# the pose, the four wheel angles (theta_4: mecanum only) and the close-up barrel's angle
STATE = StateLayout(
    ("pose", ("x", "y", "psi")),
    ("theta", ("theta_1", "theta_2", "theta_3", "theta_4")),
    "barrel_1",
)


def _rate_readout(name: str, label: str) -> Readout:
    return Readout(name, label, "rad/s", 2, "°/s", 180 / math.pi)


READOUTS = (
    Readout("status", "Status"),
    Readout("lost", "Motion lost"),
    Readout("theta_dot_1", "θ̇1 (wheel 1)", "rad/s"),
    Readout("theta_dot_2", "θ̇2", "rad/s"),
    Readout("theta_dot_3", "θ̇3", "rad/s"),
    Readout("theta_dot_4", "θ̇4 (mecanum only)", "rad/s"),
    Readout("sigma_1", "σ1 (sliding speed)", "m/s"),
    Readout("sigma_2", "σ2", "m/s"),
    Readout("sigma_3", "σ3", "m/s"),
    Readout("sigma_4", "σ4 (mecanum only)", "m/s"),
    Readout("det_R", "det[R] (three-omni)", "1/m²", 1),
    Readout("rank_R", "rank of [R]", digits=0),
    Readout("s_min", "smallest singular value of [R]"),
    Readout("cond", "condition number of [R] (unit-free: ψ̇ at L_c)", digits=2),
    Readout("rank_S", "rank of [S] (sliding speeds)", digits=0),
    Readout("u_move", "robot moves: ẋ (body)", "m/s", 4),
    Readout("v_move", "robot moves: ẏ (body)", "m/s", 4),
    _rate_readout("w_move", "robot moves: ψ̇"),
    Readout("mismatch_lin", "commanded − achieved by wheels: |Δ(ẋ, ẏ)|", "m/s", 6, "mm/s", 1e3),
    _rate_readout("mismatch_rot", "commanded − achieved by wheels: |Δψ̇|"),
    Readout("x", "x (world)", "m"),
    Readout("y", "y (world)", "m"),
    degrees_readout("psi", "heading ψ", wrap=True),
)


# --------------------------------------------------------------------------- physics
@dataclass(frozen=True)
class Kin:
    """Everything that depends on the parameters only (not on the pose): ``p.model``."""

    geometry: omni.WheelGeometry
    axles: np.ndarray  # (N, 2) axle directions a_i = (d_y, -d_x) (omni.py's convention)
    free_dirs: np.ndarray  # (N, 2) barrel free directions cos(a) d + sin(a) a
    command: np.ndarray  # (3,) commanded body twist
    move: np.ndarray  # (3,) body twist the robot moves with
    theta_dot: np.ndarray  # (N,)
    sigma: np.ndarray  # (N,)
    achieved: np.ndarray | None  # twist from the wheels' contact kinematics (None: undetermined)
    rank_r: int
    rank_s: int
    s_min: float
    cond: float  # inf when singular
    det: float | None
    lost: np.ndarray | None  # unit twist that is lost (rank deficient), body frame
    weak: np.ndarray | None  # unit twist that is nearly lost (warning)
    reason: str | None  # omni.singular_geometry's reason (three-omni wheel mode)

    @property
    def n(self) -> int:
        return len(self.theta_dot)


def _drives_axles(g: omni.WheelGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Unit drive directions d and axles a = d turned −90° (omni.py's convention), (N, 2)."""
    d = g.drive_dirs / np.linalg.norm(g.drive_dirs, axis=1)[:, None]
    return d, np.column_stack([d[:, 1], -d[:, 0]])


def contact_twist(
    g: omni.WheelGeometry, theta_dot: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None, float]:
    """Body twist and sliding speeds the wheels produce, from each wheel's contact kinematics.

    Slide 15 per wheel (``omni.omni_wheel_centre_velocity``, linear in σᵢ) against the rigid
    body's contact-point velocity (ẋ, ẏ) + ψ̇ z × pᵢ: 2N equations in the 3 + N unknowns
    (ẋ, ẏ, ψ̇, σ₁…σ_N), solved by least squares without using [R]. Returns
    ``(twist, sigma, residual)``; twist and sigma are None when the equations do not determine
    them (singular geometry). ``residual`` (m/s) is nonzero when the wheel rates are
    inconsistent (they would need slip).
    """
    n = len(theta_dot)
    d, a = _drives_axles(g)
    m = np.zeros((2 * n, 3 + n))
    b = np.zeros(2 * n)
    for i in range(n):
        px, py = g.positions[i]
        rows = slice(2 * i, 2 * i + 2)
        m[rows, :3] = [[1.0, 0.0, -py], [0.0, 1.0, px]]
        vd0, va0 = omni.omni_wheel_centre_velocity(g.radii[i], theta_dot[i], 0.0, g.alpha[i])
        vd1, va1 = omni.omni_wheel_centre_velocity(g.radii[i], 0.0, 1.0, g.alpha[i])
        m[rows, 3 + i] = -(vd1 * d[i] + va1 * a[i])
        b[rows] = vd0 * d[i] + va0 * a[i]
    z, _res, _rank, sv = np.linalg.lstsq(m, b, rcond=None)
    residual = float(np.linalg.norm(m @ z - b))
    if sv[-1] <= 1e-9 * sv[0]:
        return None, None, residual
    return z[:3], z[3:], residual


def _null_twist(m: np.ndarray) -> np.ndarray:
    """Unit right-singular vector of the smallest singular value (sign: largest part > 0)."""
    t = np.linalg.svd(m)[2][-1].copy()
    return -t if t[np.argmax(np.abs(t))] < 0 else t


def prepare(p: Params) -> Kin:
    """The wheel rates, sliding speeds and motion for these parameters."""
    L = (float(p.L1), float(p.L2), float(p.L3))
    three = p.robot != MECANUM
    if three:
        g = omni.three_wheel_geometry(L, float(p.r), float(p.alpha))
    else:
        g = omni.mecanum_geometry(MEC_HALF_LENGTH, MEC_HALF_WIDTH, float(p.r))
    wm, sm = g.matrix(), g.sliding()
    cmd = np.array([p.u, p.v, p.w], dtype=float)
    s_sol = omni.solve_body_velocity(sm, sm @ cmd)
    if p.sliding_only:
        # the barrels are driven with sigma = [S] command; [S] has rank 2, so the robot
        # moves with the least-squares twist [S]^+ sigma (the lost part is dropped) and the
        # wheels turn freely with it
        move = s_sol.velocity
        theta_dot = wm @ move
    else:
        theta_dot = wm @ cmd
    r_sol = omni.solve_body_velocity(wm, theta_dot)
    cond, _ = omni.unit_free_condition_number(wm)  # κ of [R], ψ̇ at L_c: same in any unit
    achieved = contact_twist(g, theta_dot)[0]
    if not p.sliding_only:
        # determined: move as the wheels' contact kinematics say; singular: pseudo-inverse
        move = achieved if achieved is not None else r_sol.velocity
    lost = weak = None
    if p.sliding_only:
        if three:
            basis = omni.unreachable_motion(L, alpha=p.alpha)
            lost = basis[0] if len(basis) else None
        elif s_sol.rank < 3:
            lost = _null_twist(sm)
    elif r_sol.rank < 3:
        lost = _null_twist(wm)
    elif cond > COND_WARN:
        weak = _null_twist(wm)
    d, a = _drives_axles(g)
    return Kin(
        geometry=g,
        axles=a,
        free_dirs=np.cos(g.alpha)[:, None] * d + np.sin(g.alpha)[:, None] * a,
        command=cmd,
        move=np.asarray(move, dtype=float),
        theta_dot=np.asarray(theta_dot, dtype=float),
        sigma=np.asarray(sm @ move, dtype=float),
        achieved=achieved,
        rank_r=r_sol.rank,
        rank_s=s_sol.rank,
        s_min=r_sol.smallest_singular_value,
        cond=cond if r_sol.rank == 3 else math.inf,
        det=omni.omni_det(L, p.r, p.alpha) if three else None,
        lost=lost,
        weak=weak,
        reason=omni.singular_geometry(L, p.alpha) if three else None,
    )


# A well-conditioned reference three-wheel robot (L = 1 m, r = 1 m, alpha = 90 deg):
# omni.omni_step integrates the constant body twist R(0)^-1 theta_dot exactly on SE(2), so
# feeding it the reference robot's wheel rates for a twist integrates that twist exactly.
_REF_L = (1.0, 1.0, 1.0)
_REF_R = omni.omni_matrix(_REF_L, 1.0)


def advance_pose(pose: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
    """Pose (x, y, ψ) after dt with a constant body twist, exactly (``omni.omni_step``)."""
    return omni.omni_step(pose, _REF_R @ twist, _REF_L, 1.0, dt)


def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    k: Kin = p.model
    s = STATE.view(state)
    theta = np.array(s.theta)
    theta[: k.n] += k.theta_dot * dt
    rho = BARREL_FRACTION * float(p.r)
    return STATE.pack(
        pose=advance_pose(np.array(s.pose), k.move, dt),
        theta=theta,
        barrel_1=s.barrel_1 + k.sigma[0] / rho * dt,
    )


def describe_twist(t: np.ndarray) -> str:
    """A unit body twist in words: a rotation about a point, or a translation."""
    ux, uy, w = (float(c) for c in t)
    if abs(w) > 1e-6:
        cx, cy = -uy / w, ux / w
        if math.hypot(cx, cy) < 1e-6:
            return "rotation about the robot centre (ψ̇)"
        if math.hypot(cx, cy) < 100.0:
            return f"rotation about the point ({cx:.2f}, {cy:.2f}) m (body frame)"
    ang = math.degrees(math.atan2(uy, ux))
    if abs(ang) < 1e-6 or abs(abs(ang) - 180) < 1e-6:
        return "forward/backward translation (ẋ)"
    if abs(abs(ang) - 90) < 1e-6:
        return "sideways translation (ẏ)"
    return f"translation along {ang:.0f}° (body frame)"


def _status(k: Kin, p: Params) -> tuple[str, str]:
    """(status, lost-motion text)."""
    if p.sliding_only:
        lost = describe_twist(k.lost) if k.lost is not None else "nothing"
        return (
            f"sliding speeds only: [S] has rank {k.rank_s} of 3, σ alone cannot produce "
            f"{lost}; that part of the command is lost",
            lost,
        )
    if k.rank_r < 3:
        lost = describe_twist(k.lost) if k.lost is not None else "a motion"
        why = k.reason or f"[R] has rank {k.rank_r} of 3"
        if k.reason is None:
            why += f"; the wheels cannot produce or stop {lost}"
        return f"singular: {why}. That part of the command is dropped (pseudo-inverse)", lost
    if k.cond > COND_WARN:
        weak = describe_twist(k.weak) if k.weak is not None else "one motion"
        return (
            f"warning: close to singular (condition number {k.cond:.0f}): {weak} needs almost "
            "no wheel motion, so small wheel-rate errors cause large errors in it",
            f"nothing yet (nearly: {weak})",
        )
    what = "[R] is invertible" if p.robot != MECANUM else "[R] (4 × 3) has full rank 3"
    return f"ok: {what}; the wheel rates can produce every motion", "nothing"


def _clean(x: float) -> float:
    """Round-off (|x| < 1e-12) shown as 0 rather than "-0.000"."""
    return 0.0 if abs(x) < 1e-12 else float(x)


def readouts(state: np.ndarray, p: Params) -> dict[str, Any]:
    k: Kin = p.model
    status, lost = _status(k, p)
    out: dict[str, Any] = {"status": status, "lost": lost}
    for i in range(4):
        out[f"theta_dot_{i + 1}"] = _clean(k.theta_dot[i]) if i < k.n else None
        out[f"sigma_{i + 1}"] = _clean(k.sigma[i]) if i < k.n else None
    out["det_R"] = k.det if k.det is not None else "none (4 wheels: see the rank)"
    out["rank_R"] = float(k.rank_r)
    out["s_min"] = k.s_min
    out["cond"] = k.cond if math.isfinite(k.cond) else "infinite: [R] is singular"
    out["rank_S"] = float(k.rank_s)
    out["u_move"], out["v_move"], out["w_move"] = (_clean(c) for c in k.move)
    if k.achieved is None:
        text = "not determined: singular, the wheels do not fix the motion"
        out["mismatch_lin"] = out["mismatch_rot"] = text
    else:
        diff = k.command - k.achieved
        out["mismatch_lin"] = float(math.hypot(diff[0], diff[1]))
        out["mismatch_rot"] = float(abs(diff[2]))
    out["x"], out["y"], out["psi"] = (float(c) for c in STATE.view(state).pose)
    return out


# --------------------------------------------------------------------------- actions
def _reset_pose(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
    return STATE.replace(state, pose=0.0), {}


SPIN_RATE = math.radians(45)
DIAG = 0.3 / math.sqrt(2.0)

ACTIONS = (
    Action.preset("move_x", "Move +x", "ẋ = 0.3 m/s, no turning", u=0.3, v=0.0, w=0.0),
    Action.preset("move_y", "Move +y", "ẏ = 0.3 m/s (sideways), no turning", u=0.0, v=0.3, w=0.0),
    Action.preset("diagonal", "Move diagonally", "0.3 m/s at 45°", u=DIAG, v=DIAG, w=0.0),
    Action.preset("spin", "Turn on the spot", "ψ̇ = 45°/s, ẋ = ẏ = 0", u=0.0, v=0.0, w=SPIN_RATE),
    Action.preset("stop", "Stop", "All commands zero", u=0.0, v=0.0, w=0.0),
    Action("reset_pose", "Reset pose", _reset_pose, "Back to x = y = 0, ψ = 0"),
)


# --------------------------------------------------------------------------- checks
AGREE = {"L1": 0.42, "L2": -0.15, "L3": 0.28, "alpha": math.radians(60), "r": 0.05}
AGREE_CMD = {"u": 0.25, "v": -0.12, "w": math.radians(40)}
SINGULAR_L = {"L1": 0.30, "L2": -0.10, "L3": -0.20}


def _check_agree(traj: Trajectory, rerun: Rerun) -> CheckResult:
    lin = traj.readouts["mismatch_lin"]
    rot = traj.readouts["mismatch_rot"]
    worst = max(float(np.max(lin)), float(np.max(rot))) if np.all(np.isfinite(lin)) else math.inf
    p = traj.params
    det = omni.omni_det((p.L1, p.L2, p.L3), p.r, p.alpha)
    ok = worst < 1e-9 and abs(det) > 0
    return CheckResult(
        ok,
        f"max |commanded − achieved| = {worst:.2e} (m/s, rad/s), det[R] = {det:.1f} 1/m²",
        "< 1e-9 while det[R] ≠ 0",
    )


def _check_spin(traj: Trajectory, rerun: Rerun) -> CheckResult:
    x, y, psi = traj.state("x"), traj.state("y"), traj.state("psi")
    drift = float(np.max(np.hypot(x - x[0], y - y[0])))
    turned = float(psi[-1] - psi[0])
    want = SPIN_RATE * float(traj.t[-1] - traj.t[0])
    ok = drift < 1e-12 and abs(turned - want) < 1e-9
    return CheckResult(
        ok,
        f"(x, y) moved {drift:.1e} m; ψ turned {math.degrees(turned):.4f}°",
        f"(x, y) fixed (< 1e-12 m); ψ turned {math.degrees(want):.4f}°",
    )


def _finite_readouts(values: dict[str, Any]) -> bool:
    numbers = [float(x) for x in values.values() if x is not None and not isinstance(x, str)]
    return all(math.isfinite(x) for x in numbers)


def _check_singular(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    near = p.replace(L3=-0.18)  # L1 + L2 + L3 = 0.02 m
    r_near = readouts(traj.states[-1], near)
    r_sing = [readouts(s, p) for s in traj.states[:: max(1, len(traj.states) // 20)]]
    last = r_sing[-1]
    k: Kin = p.model
    lost_part = float(abs(np.dot(k.move, k.lost))) if k.lost is not None else math.inf
    ok = (
        str(r_near["status"]).startswith("warning")
        and str(last["status"]).startswith("singular")
        and "cannot" in str(last["status"])
        and all(_finite_readouts(r) for r in r_sing)
        and _finite_readouts(r_near)
        and lost_part < 1e-9
    )
    return CheckResult(
        ok,
        f"ΣL = 0.02 m: '{str(r_near['status'])[:40]}…'; ΣL = 0: '{str(last['status'])[:60]}…'; "
        f"cond readout '{last['cond']}'; motion along the lost twist {lost_part:.1e}",
        "a warning near, 'singular: … cannot …' at ΣL = 0, no NaN, lost part not commanded",
    )


def _check_sliding(traj: Trajectory, rerun: Rerun) -> CheckResult:
    p = traj.params
    psi = traj.state("psi")
    t = float(traj.t[-1] - traj.t[0])
    x, y = float(traj.state("x")[-1]), float(traj.state("y")[-1])
    err = math.hypot(x - p.u * t, y - p.v * t)
    lost = readouts(traj.states[-1], p)["lost"]
    ok = float(np.max(np.abs(psi))) < 1e-12 and err < 1e-9 and "rotation" in lost
    return CheckResult(
        ok,
        f"max |ψ| = {float(np.max(np.abs(psi))):.1e} rad; (x, y) off by {err:.1e} m; lost: {lost}",
        f"ψ stays 0 although ψ̇ = {math.degrees(p.w):.0f}°/s is commanded; (x, y) = (ẋ t, ẏ t)",
    )


CHECKS = (
    Check(
        "wheels-agree",
        "Set L1 = 0.42 m, L2 = −0.15 m, L3 = 0.28 m, α = 60°, r = 0.05 m and command any ẋ, ẏ, "
        "ψ̇: the velocity the wheels achieve (each wheel's contact kinematics, not [R]⁻¹) equals "
        "the command, so both 'commanded − achieved' readouts stay at 0.",
        {**AGREE, **AGREE_CMD},
        3.0,
        _check_agree,
    ),
    Check(
        "spin-on-spot",
        "Click 'Turn on the spot': the robot turns at 45°/s and its centre (x, y) does not move.",
        {"L1": 0.35, "L2": 0.2, "L3": 0.4, "u": 0.3, "v": 0.2},
        4.0,
        _check_spin,
        action="spin",
    ),
    Check(
        "singular",
        "Drag L3 down toward −0.20 m with L1 = 0.30 m, L2 = −0.10 m: the condition number "
        "grows and the status warns; at L1 + L2 + L3 = 0 it says 'singular: … cannot …', the red "
        "marker and arc show the rotation the wheels cannot control, the robot stops moving along "
        "it, and no readout shows NaN (the condition number reads 'infinite' in words).",
        {**SINGULAR_L, "u": 0.2, "v": 0.1, "w": math.radians(30)},
        2.0,
        _check_singular,
    ),
    Check(
        "sliding-only",
        "Tick 'Drive with sliding speeds only' and command ψ̇ = 60°/s with ẋ = 0.15, ẏ = 0.1 "
        "m/s: the robot translates as commanded but never turns (ψ stays 0); 'Motion lost' "
        "says rotation.",
        {
            "sliding_only": True,
            "u": 0.15,
            "v": 0.1,
            "w": math.radians(60),
            "alpha": math.radians(70),
        },
        3.0,
        _check_sliding,
    ),
)


# --------------------------------------------------------------------------- exercises
def _f(x: float, digits: int = 3) -> str:
    """x to ``digits`` decimals, never "-0.000"."""
    return f"{round(float(x), digits) + 0.0:.{digits}f}"


def _judge_sideways(traj: Trajectory) -> Verdict:
    i = traj.since_last_change()
    pose = traj.states[i:, :3]
    if len(pose) < 2:
        return not_yet("the robot has not moved since your last change.", "press Play")
    x, y, psi = (pose - pose[0]).T
    c, s = math.cos(pose[0, 2]), math.sin(pose[0, 2])
    ahead, side = x[-1] * c + y[-1] * s, -x[-1] * s + y[-1] * c  # in the starting body frame
    turned = math.degrees(float(np.max(np.abs(psi))))
    if turned > 0.5 or abs(ahead) > 0.05 or abs(side) < 0.5:
        return not_yet(
            f"since your last change the robot moved {_f(side, 2)} m sideways and {_f(ahead, 2)} m "
            f"forward, and its heading ψ changed by up to {turned:.1f}°.",
            hint="command only 'Desired ẏ (body, left)' (or press 'Move +y') and let it run",
        )
    return yes(
        f"the robot moved {_f(side, 2)} m sideways ({_f(ahead)} m forward) with its heading ψ "
        f"fixed (it changed by {turned:.3f}°): its wheel rates can make any motion."
    )


def _judge_singular(traj: Trajectory) -> Verdict:
    p, k = traj.params, traj.params.model
    total = p.L1 + p.L2 + p.L3
    if p.robot == MECANUM or k.rank_r == 3:
        return not_yet(
            f"[R] can still be inverted: L1 + L2 + L3 = {total:.2f} m, condition number "
            f"{k.cond:.1f}.",
            hint="choose the three-omni robot and watch the chart: where does κ shoot up?",
        )
    return yes(
        f"at L1 + L2 + L3 = {abs(total):.2f} m, det[R] = 0 and the condition number is infinite: "
        f"the wheels can neither make nor stop {describe_twist(k.lost)}."
    )


def _judge_slide_turn(traj: Trajectory) -> Verdict:
    i, p = traj.since_last_change(), traj.params
    psi, t = traj.state("psi")[i:], traj.t[i:]
    span = float(t[-1] - t[0]) if len(t) else 0.0
    if not p.sliding_only or abs(p.w) < math.radians(10) or span < 2.0:
        return not_yet(
            f"this run has driven {span:.1f} s with 'Drive with sliding speeds only' "
            f"{'on' if p.sliding_only else 'off'} and ψ̇ = {math.degrees(p.w):.0f}°/s.",
            hint="tick it, set 'Desired ψ̇ (turn rate)' to 20°/s or more and let it run 2 s",
        )
    turned = math.degrees(float(np.max(np.abs(psi - psi[0]))))
    return yes(
        f"in {span:.1f} s the heading ψ changed by {turned:.3f}° although ψ̇ = "
        f"{math.degrees(p.w):.0f}°/s was commanded: turning slides no barrel, so σ alone cannot "
        "turn the robot ([S] has rank 2)."
    )


EXERCISES = (
    Exercise(
        "sideways",
        "Drive sideways without turning: make the robot move at least 0.5 m to its left or "
        "right (watch 'x (world)', 'y (world)') while 'heading ψ' stays put.",
        _judge_sideways,
        "An ordinary wheel cannot do this; three omni-wheels can.",
    ),
    Exercise(
        "lose-invertibility",
        "Find the geometry where the three-wheel robot loses invertibility: move the L1, L2 and "
        "L3 sliders until 'condition number of [R] (unit-free: ψ̇ at L_c)' reads 'infinite' and "
        "the status says 'singular'.",
        _judge_singular,
        "det[R] is proportional to L1 + L2 + L3.",
    ),
    Exercise(
        "sliding-cannot-turn",
        "Tick 'Drive with sliding speeds only', set 'Desired ψ̇ (turn rate)' to 20°/s or more "
        "and press Play for 2 s: does 'heading ψ' change?",
        _judge_slide_turn,
        "Compare 'robot moves: ψ̇' with what you commanded.",
    ),
)


def equation(state: np.ndarray, p: Params) -> str:
    """Wheel 1's row of θ̇ = [R](ẋ, ẏ, ψ̇) with the twist the robot moves with, and det[R]."""
    k: Kin = p.model
    u, vv, w = (_f(c) for c in k.move)
    r, td = f"{p.r:.3f} m", _f(k.theta_dot[0], 2)
    if p.robot == MECANUM:
        arm = MEC_HALF_LENGTH + MEC_HALF_WIDTH
        return (
            f"θ̇₁ = (ẋ − ẏ − (l_x + l_y) ψ̇) / r = ({u} − {vv} − {arm:.2f} m · {w} rad/s) / {r} "
            f"= {td} rad/s\n[R] is 4 × 3 of rank {k.rank_r}; condition number κ = {k.cond:.2f}"
        )
    cot, total = _f(1.0 / math.tan(p.alpha)), _f(p.L1 + p.L2 + p.L3, 2)
    return (
        f"θ̇₁ = (ẏ + L₁ ψ̇ − ẋ cot α) / r = ({vv} + {p.L1:.2f} m · {w} rad/s − {u} · {cot}) / "
        f"{r} = {td} rad/s\ndet[R] = (√3/2)(L₁ + L₂ + L₃) / (r³ sin²α) = 0.866 · {total} m / "
        f"({r})³ / {math.sin(p.alpha) ** 2:.3f} = {_f(k.det or 0.0, 0)} 1/m²"
    )


# --------------------------------------------------------------------------- view
Quat = tuple[float, float, float, float]


def _barrels(alpha: float) -> list[tuple[tuple[float, float, float], Quat]]:
    """Close-up barrels: (position, orientation) in the wheel frame (x drive, y axle side).

    A barrel at rim angle φ has its axis b = sin α t + cos α ŷ (t the rim tangent, ŷ the
    wheel axis): the angle between b and the wheel axis is α. The cylinder's own axis (+z) is
    mapped onto b and its x axis onto the outward radial direction: a turn by −φ about ŷ takes
    x to the radial direction and z to t, then a turn by α − 90° about the radial direction
    tilts z onto b.
    """
    rc = CLOSE_R - CLOSE_RHO
    tilt = v.quat_axis("x", alpha - math.pi / 2)
    out = []
    for y_off, phase in ((-0.08 * CLOSE_K, 0.0), (0.08 * CLOSE_K, math.pi / N_PER_ROW)):
        for k in range(N_PER_ROW):
            phi = phase + 2 * math.pi * k / N_PER_ROW - math.pi / 2
            pos = (rc * math.cos(phi), y_off, rc * math.sin(phi))
            out.append((pos, v.quat_mul(v.quat_axis("y", -phi), tilt)))
    return out


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    z_body = R_VIS + 0.02
    h: dict[str, Any] = {"robot": sc.add_frame("/robot", show_axes=False), "text": {}}
    h["disc"] = sc.add_cylinder(
        "/robot/body_disc", radius=0.13, height=0.05, color=v.BODY, position=(0.0, 0.0, z_body)
    )
    width = 2 * MEC_HALF_WIDTH - 0.09
    h["box"] = v.add_body(
        sc, "/robot/body_box", 2 * MEC_HALF_LENGTH, width, 0.05, position=(0.0, 0.0, z_body)
    )
    heading = v.add_arrows(sc, "/robot/heading", 1, color=(250, 250, 250), radius=0.012)
    v.set_arrows(heading, np.zeros((1, 2)), np.array([[0.12, 0.0]]), z=R_VIS + 0.05)
    h["arms"] = v.add_segments(sc, "/robot/arms", 4, color=v.BODY, thickness=6.0)
    h["wheels"] = [
        v.add_wheel(
            sc, f"/robot/wheel_{i + 1}", R_VIS, 0.035, color=(150, 30, 40) if i == 0 else v.WHEEL
        )
        for i in range(4)
    ]
    h["bars"] = v.add_segments(sc, "/robot/rate_bars", 4, color=(245, 140, 20), thickness=9.0)
    h["bar_zero"] = v.add_segments(sc, "/robot/rate_zero", 4, color=(90, 90, 90), thickness=2.0)
    for i in range(4):
        h[f"bar_label_{i}"] = sc.add_label(
            f"/robot/rate_label_{i + 1}", text="", position=(0.0, 0.0, 0.7), font_screen_scale=0.8
        )
    h["sigma"] = [
        v.add_arrows(sc, f"/robot/sigma_{i + 1}", 1, color=v.SLIP, radius=0.01) for i in range(4)
    ]
    h["cmd"] = v.add_arrows(sc, "/robot/commanded", 1, color=v.GHOST, radius=0.014)
    h["move"] = v.add_arrows(sc, "/robot/velocity", 1, color=v.VELOCITY, radius=0.014)
    h["lost_marker"] = v.add_marker(sc, "/robot/lost_centre", radius=0.04)
    h["lost_arc"] = v.add_segments(sc, "/robot/lost_arc", ARC_N + 2, color=v.ICR, thickness=4.0)
    h["lost_dir"] = v.add_arrows(sc, "/robot/lost_direction", 2, color=v.ICR, radius=0.015)
    h["lost_label"] = sc.add_label("/robot/lost_label", text="", position=(0.0, 0.0, 0.5))
    h["plan"] = sc.add_frame("/omni/plan", show_axes=False)  # posed like the robot
    h["predicted"] = v.add_polyline(sc, "/omni/plan/predicted", color=v.GHOST, thickness=2.0)
    h["trail"] = v.add_trail(sc, "/omni/trail", color=v.TRAIL, thickness=2.5)
    curves = (("κ of [R]", v.ICR), (f"warning above {COND_WARN:.0f}", v.GHOST, {"dash": [6, 4]}))
    h["plot"] = view.add_plot(
        MAIN_PLOT, "L3 (m)", (*curves, ("present L3", v.BODY, DOT)), y_label="κ",
        y_range=(0.0, K_TOP), x_range=(-0.6, 0.6),
    )  # fmt: skip

    # close-up of wheel 1: it follows the robot's position, not its heading
    h["closeup"] = sc.add_frame("/closeup", show_axes=False, wxyz=v.quat_yaw(CLOSE_YAW))
    h["close_wheel"] = sc.add_frame("/closeup/wheel", show_axes=False, position=(0, 0, CLOSE_R))
    sc.add_cylinder(
        "/closeup/wheel/hub",
        radius=CLOSE_R - 2 * CLOSE_RHO + 0.02,
        height=0.26 * CLOSE_K,
        color=(200, 60, 70),
        wxyz=v.quat_axis("x", math.pi / 2),
    )
    spoke = (2 * (CLOSE_R - CLOSE_RHO), 0.28 * CLOSE_K, 0.05 * CLOSE_K)
    sc.add_box("/closeup/wheel/spoke", dimensions=spoke, color=v.SPOKE)
    h["barrel_frames"], h["barrel_spins"] = [], []
    for j, (pos, q) in enumerate(_barrels(float(p.alpha))):
        path = f"/closeup/wheel/barrel_{j}"
        h["barrel_frames"].append(sc.add_frame(path, show_axes=False, position=pos, wxyz=q))
        h["barrel_spins"].append(sc.add_frame(f"{path}/spin", show_axes=False))
        sc.add_cylinder(
            f"{path}/spin/roller",
            radius=CLOSE_RHO,
            height=0.2 * CLOSE_K,
            color=(175, 178, 190),
            radial_segments=16,
        )
        sc.add_box(
            f"{path}/spin/stripe",
            dimensions=(0.03 * CLOSE_K, 0.04 * CLOSE_K, 0.19 * CLOSE_K),
            color=(250, 210, 60),
            position=(CLOSE_RHO - 0.01 * CLOSE_K, 0.0, 0.0),
        )
    h["barrel_alpha"] = float(p.alpha)
    for key, path, color in (
        ("close_drive", "drive", (40, 90, 220)),
        ("close_slide", "slide", v.SLIP),
        ("close_sum", "centre_velocity", v.VELOCITY),
    ):
        h[key] = v.add_arrows(sc, f"/closeup/{path}", 1, color=color, radius=0.012)
    h["close_label"] = sc.add_label(
        "/closeup/label",
        text="",
        position=(0.0, 0.0, 2 * CLOSE_R + 0.08),
        anchor="bottom-center",
        font_screen_scale=0.8,
    )
    return h


def cond_curve(p: Params) -> tuple[np.ndarray, ...]:
    """(L3, κ, warning level, dot) for the chart: the unit-free condition number of [R] with
    L3 swept over its slider range (L1, L2, r, α as set; the mecanum's does not depend on L),
    the exact singular L3 = −(L1 + L2) among the rows, and the dot at the present L3 (drawn at
    the top edge when κ is off the chart)."""
    mec = p.robot == MECANUM
    l3 = np.sort(np.r_[np.linspace(-0.6, 0.6, 121), np.clip(-(p.L1 + p.L2), -0.6, 0.6), p.L3])
    if mec:
        kappa = np.full_like(l3, p.model.cond)
    else:
        mats = (omni.omni_matrix((p.L1, p.L2, c), p.r, alpha=p.alpha) for c in l3)
        kappa = np.array([omni.unit_free_condition_number(m)[0] for m in mats])
    kappa = np.minimum(kappa, 2 * K_TOP)  # an infinite κ leaves the chart at the top
    dot = np.full_like(l3, -K_TOP)
    at = int(np.searchsorted(l3, p.L3))
    dot[at] = min(float(p.model.cond), 0.97 * K_TOP)
    return l3, kappa, np.full_like(l3, COND_WARN), dot


def _set_text(h: dict[str, Any], key: str, text: str) -> None:
    """Set the label ``h[key]``'s text, only when it changed."""
    if h["text"].get(key) != text:
        h["text"][key] = text
        h[key].text = text


def _draw_lost(h: dict[str, Any], k: Kin) -> None:
    twist = k.lost if k.lost is not None else k.weak
    for key in ("lost_marker", "lost_arc", "lost_dir", "lost_label"):
        h[key].visible = False
    if twist is None:
        return
    ux, uy, w = (float(c) for c in twist)
    prefix = "lost" if k.lost is not None else "nearly lost"
    centre = np.array([-uy / w, ux / w]) if abs(w) > 1e-6 else None
    if centre is not None and np.linalg.norm(centre) < 3.0:
        rad = 0.32 if np.linalg.norm(centre) < 0.15 else 0.2
        sgn = 1.0 if w > 0 else -1.0
        ang = sgn * np.linspace(0.0, 1.7 * math.pi, ARC_N + 1)
        pts = centre + rad * np.column_stack([np.cos(ang), np.sin(ang)])
        tip = pts[-1]
        tangent = sgn * np.array([-math.sin(ang[-1]), math.cos(ang[-1])])
        normal = np.array([-tangent[1], tangent[0]])
        barbs = [tip - 0.07 * tangent + side * 0.04 * normal for side in (1.0, -1.0)]
        head = np.array([[tip, barb] for barb in barbs])
        segs = np.concatenate([np.stack([pts[:-1], pts[1:]], axis=1), head])
        v.set_segments(h["lost_arc"], segs, z=0.04)
        h["lost_marker"].position = (float(centre[0]), float(centre[1]), 0.04)
        h["lost_label"].position = (float(centre[0]), float(centre[1]), BAR_BASE + BAR_MAX + 0.12)
        h["lost_marker"].visible = h["lost_arc"].visible = True
        text = f"{prefix}: rotation about this point"
    else:
        d = np.array([ux, uy]) / max(math.hypot(ux, uy), 1e-12)
        v.set_arrows(h["lost_dir"], np.zeros((2, 2)), np.array([0.45 * d, -0.45 * d]), z=0.04)
        h["lost_dir"].visible = True
        h["lost_label"].position = (float(0.6 * d[0]), float(0.6 * d[1]), 0.12)
        text = f"{prefix}: translation along this line"
    h["lost_label"].visible = True
    _set_text(h, "lost_label", text)


def _draw_closeup(h: dict[str, Any], k: Kin, state: np.ndarray, p: Params) -> None:
    alpha = float(k.geometry.alpha[0])
    if abs(alpha - h["barrel_alpha"]) > 1e-9:
        h["barrel_alpha"] = alpha
        for f, (pos, q) in zip(h["barrel_frames"], _barrels(alpha), strict=True):
            f.position = pos
            f.wxyz = q
    s = STATE.view(state)
    h["close_wheel"].wxyz = v.quat_axis("y", s.theta_1)
    spin = v.quat_axis("z", s.barrel_1)
    for f in h["barrel_spins"]:
        f.wxyz = spin
    r = float(p.r)
    td, sg = _clean(k.theta_dot[0]), _clean(k.sigma[0])
    vd, va = omni.omni_wheel_centre_velocity(r, td, sg, alpha)
    # close-up frame: drive direction d = +x, axle a = -y (omni.py: a = d turned -90 deg)
    c = CLOSE_SCALE
    start = np.array([[0.0, -0.3 * CLOSE_K]])
    slide = [c * sg * math.cos(alpha), -c * sg * math.sin(alpha)]
    v.set_arrows(h["close_drive"], start, np.array([[c * r * td, 0.0]]), z=0.02)
    v.set_arrows(h["close_slide"], start, np.array([slide]), z=0.03)
    v.set_arrows(h["close_sum"], start, np.array([[c * float(vd), -c * float(va)]]), z=0.04)
    rho = BARREL_FRACTION * r
    text = f"wheel 1 close-up: θ̇₁ = {td:.2f} rad/s, σ₁ = {sg:.3f} m/s, barrels {sg / rho:.1f} rad/s"
    _set_text(h, "close_label", text)


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    k: Kin = p.model
    s = STATE.view(state)
    mec = p.robot == MECANUM
    v.set_pose(h["robot"], s.x, s.y, s.psi)
    v.set_pose(h["plan"], s.x, s.y, s.psi)
    h["closeup"].position = (s.x + CLOSE_OFFSET[0], s.y + CLOSE_OFFSET[1], 0.0)
    h["disc"].visible = not mec
    h["box"].visible = mec
    g = k.geometry
    arms = np.zeros((4, 2, 2))
    bars = np.zeros((4, 2, 3))
    zero = np.zeros((4, 2, 3))
    for i in range(4):
        shown = i < k.n
        for handle in (h["wheels"][i].frame, h[f"bar_label_{i}"], h["sigma"][i]):
            handle.visible = shown
        if not shown:
            continue
        px, py = (float(c) for c in g.positions[i])
        d = g.drive_dirs[i]
        roll = float(s.theta[i]) * float(p.r) / R_VIS
        h["wheels"][i].set(px, py, math.atan2(float(d[1]), float(d[0])), roll)
        arms[i, 1] = (px, py)
        length = float(np.clip(BAR_SCALE * k.theta_dot[i], -BAR_MAX, BAR_MAX))
        bars[i] = [(px, py, BAR_BASE), (px, py, BAR_BASE + length)]
        ax, ay = 0.05 * k.axles[i]
        zero[i] = [(px - ax, py - ay, BAR_BASE), (px + ax, py + ay, BAR_BASE)]
        dist = float(np.hypot(px, py))
        out = g.positions[i] / dist if dist > 0.05 else k.axles[i]  # away from the centre
        h[f"bar_label_{i}"].position = (
            px + LABEL_OUT * float(out[0]),
            py + LABEL_OUT * float(out[1]),
            BAR_BASE + max(length, 0.0) + 0.06,
        )
        _set_text(h, f"bar_label_{i}", f"θ̇{i + 1} {k.theta_dot[i]:+.1f}")
        sigma = SIGMA_SCALE * k.sigma[i] * k.free_dirs[i]
        v.set_arrows(h["sigma"][i], np.array([[px, py]]), sigma[None, :], z=0.03)
    v.set_segments(h["arms"], arms, z=R_VIS + 0.02)
    v.set_segments(h["bars"], bars)
    v.set_segments(h["bar_zero"], zero)
    v.set_arrows(h["cmd"], np.zeros((1, 2)), VEL_SCALE * k.command[None, :2], z=R_VIS + 0.09)
    v.set_arrows(h["move"], np.zeros((1, 2)), VEL_SCALE * k.move[None, :2], z=R_VIS + 0.1)
    _draw_lost(h, k)
    _draw_closeup(h, k, state, p)
    if h.get("drawn_for") is not k:  # what changes with a parameter only
        h["drawn_for"] = k
        t = np.linspace(0.0, PREDICT_SECONDS, 48)
        path = np.array([advance_pose(np.zeros(3), k.move, c)[:2] for c in t])
        v.set_polyline(h["predicted"], path, z=0.012)
        h["plot"].data = cond_curve(p)
    if history is not None and len(history) >= 1:
        h["trail"].update(history, history.states[:, :2])


DT = 0.01
ORDER = 50
CAMERA = ((-0.45, -1.6, 1.15), (0.1, 0.1, 0.05))
FOLLOW = "/robot"
