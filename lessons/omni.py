"""# Omni-wheels and invertibility (slides 15–16)

## One omni-wheel (slide 15)

An omni-wheel carries free **barrels** (small rollers) around its rim. The wheel turns about its
axle at the rate θ̇; the barrel touching the ground turns about its own axis and lets the wheel
centre **slide** with the sliding speed σ. With the barrel axis at the angle α to the wheel axis,
the wheel-centre velocity, split along the wheel's drive direction d and its axle a, is

  v_centre = (r θ̇ + σ cos α) d + (σ sin α) a.

For α = 90° (the ordinary omni-wheel) this is (r θ̇, σ): the wheel drives along d like any wheel
and slides freely along its axle. A mecanum wheel has α = ±45°. As α → 0 the free direction
becomes the drive direction and the wheel can no longer move along its axle.

The **close-up** (the big wheel standing beside the robot) is wheel 1 magnified: it turns at θ̇₁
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
almost no wheel motion, so small wheel-rate errors make large errors in it.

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
- grey arrow: the commanded velocity; green: the velocity the robot actually has;
- red marker, arc or arrow: the motion that is lost (singular) or nearly lost (warning);
- the robot drives on a 2.5 m × 2.5 m tile (grey square): leaving one side it comes back on the
  other (x, y in the
  readouts are the true position). The wheels are drawn at one size; they turn so that they
  roll on the floor.

Source: A. Ghosal, *Robotics: basics and advanced concepts*, NPTEL 2020, slides 15–16
(omni-wheel of Balakrishna & Ghosal, 1995).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wmr_lab import view as v
from wmr_lab.lab.lesson import (
    Action,
    Check,
    CheckResult,
    Lesson,
    Param,
    Params,
    Readout,
    Trajectory,
    choice,
    degrees_readout,
    number,
    toggle,
)
from wmr_lab.physics import omni

THREE = "three-omni"
MECANUM = "mecanum"
MEC_HALF_LENGTH = 0.25  # m
MEC_HALF_WIDTH = 0.20  # m
BARREL_FRACTION = 0.225  # barrel radius / wheel radius
COND_WARN = 30.0  # condition number of [R] above which the status warns
TILE = 1.25  # the floor tile is [-TILE, TILE]^2 for drawing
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
CLOSE_POS = (-2.0, 0.7)  # world position of the close-up wheel
CLOSE_YAW = math.radians(-40)
CLOSE_R = 0.40  # outer radius of the close-up wheel
CLOSE_RHO = 0.09  # barrel radius in the close-up
CLOSE_SCALE = 1.0  # m of arrow per m/s in the close-up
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
        "float",
        (),
        "°/s",
        180 / math.pi,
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

STATE_NAMES = ("x", "y", "psi", "theta_1", "theta_2", "theta_3", "theta_4", "barrel_1")


def _rate_readout(name: str, label: str) -> Readout:
    return Readout(name, label, "rad/s", 2, "°/s", 180 / math.pi)


READOUTS = (
    Readout("status", "Status"),
    Readout("lost", "Motion lost"),
    Readout("theta_dot_1", "θ̇1 (wheel 1)", "rad/s", 3),
    Readout("theta_dot_2", "θ̇2", "rad/s", 3),
    Readout("theta_dot_3", "θ̇3", "rad/s", 3),
    Readout("theta_dot_4", "θ̇4 (mecanum only)", "rad/s", 3),
    Readout("sigma_1", "σ1 (sliding speed)", "m/s", 3),
    Readout("sigma_2", "σ2", "m/s", 3),
    Readout("sigma_3", "σ3", "m/s", 3),
    Readout("sigma_4", "σ4 (mecanum only)", "m/s", 3),
    Readout("det_R", "det[R] (three-omni)", "1/m²", 1),
    Readout("rank_R", "rank of [R]", "", 0),
    Readout("s_min", "smallest singular value of [R]", "", 3),
    Readout("cond", "condition number of [R]", "", 2),
    Readout("rank_S", "rank of [S] (sliding speeds)", "", 0),
    Readout("u_move", "robot moves: ẋ (body)", "m/s", 4),
    Readout("v_move", "robot moves: ẏ (body)", "m/s", 4),
    _rate_readout("w_move", "robot moves: ψ̇"),
    Readout("mismatch_lin", "commanded − achieved by wheels: |Δ(ẋ, ẏ)|", "m/s", 6, "mm/s", 1e3),
    _rate_readout("mismatch_rot", "commanded − achieved by wheels: |Δψ̇|"),
    Readout("x", "x (world)", "m", 3),
    Readout("y", "y (world)", "m", 3),
    degrees_readout("psi", "heading ψ"),
)


# --------------------------------------------------------------------------- physics
@dataclass(frozen=True)
class Kin:
    """Everything that depends on the parameters only (not on the pose)."""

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


def _geometry(p: Params) -> omni.WheelGeometry:
    if p.robot == MECANUM:
        return omni.mecanum_geometry(MEC_HALF_LENGTH, MEC_HALF_WIDTH, float(p.r))
    return omni.three_wheel_geometry((p.L1, p.L2, p.L3), float(p.r), float(p.alpha))


def _axles(g: omni.WheelGeometry) -> np.ndarray:
    d = g.drive_dirs / np.linalg.norm(g.drive_dirs, axis=1)[:, None]
    return np.column_stack([d[:, 1], -d[:, 0]])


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
    d = g.drive_dirs / np.linalg.norm(g.drive_dirs, axis=1)[:, None]
    a = _axles(g)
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
    vt = np.linalg.svd(m)[2]
    t = vt[-1].copy()
    if t[np.argmax(np.abs(t))] < 0:
        t = -t
    return t


@functools.lru_cache(maxsize=256)
def _kin_cached(key: tuple[tuple[str, Any], ...]) -> Kin:
    p = Params(dict(key))
    g = _geometry(p)
    wm = g.matrix()
    sm = g.sliding()
    cmd = np.array([p.u, p.v, p.w], dtype=float)
    three = p.robot != MECANUM
    reason = omni.singular_geometry((p.L1, p.L2, p.L3), p.alpha) if three else None
    s_sol = omni.solve_body_velocity(sm, sm @ cmd)
    achieved = None
    if p.sliding_only:
        # the barrels are driven with sigma = [S] command; [S] has rank 2, so the robot
        # moves with the least-squares twist [S]^+ sigma (the lost part is dropped) and the
        # wheels turn freely with it
        move = s_sol.velocity
        theta_dot = wm @ move
        achieved, _sig, _res = contact_twist(g, theta_dot)
        r_sol = omni.solve_body_velocity(wm, theta_dot)
    else:
        theta_dot = wm @ cmd
        r_sol = omni.solve_body_velocity(wm, theta_dot)
        achieved, _sig, _res = contact_twist(g, theta_dot)
        # determined: move as the wheels' contact kinematics say; singular: pseudo-inverse
        move = achieved if achieved is not None else r_sol.velocity
    sigma = sm @ move
    lost = weak = None
    if p.sliding_only:
        if three:
            basis = omni.unreachable_motion((p.L1, p.L2, p.L3), alpha=p.alpha)
            lost = basis[0] if len(basis) else None
        elif s_sol.rank < 3:
            lost = _null_twist(sm)
    elif r_sol.rank < 3:
        lost = _null_twist(wm)
    elif r_sol.condition_number > COND_WARN:
        weak = _null_twist(wm)
    a = _axles(g)
    d = g.drive_dirs / np.linalg.norm(g.drive_dirs, axis=1)[:, None]
    free = np.cos(g.alpha)[:, None] * d + np.sin(g.alpha)[:, None] * a
    return Kin(
        geometry=g,
        axles=a,
        free_dirs=free,
        command=cmd,
        move=np.asarray(move, dtype=float),
        theta_dot=np.asarray(theta_dot, dtype=float),
        sigma=np.asarray(sigma, dtype=float),
        achieved=achieved,
        rank_r=r_sol.rank,
        rank_s=s_sol.rank,
        s_min=r_sol.smallest_singular_value,
        cond=r_sol.condition_number,
        det=omni.omni_det((p.L1, p.L2, p.L3), p.r, p.alpha) if three else None,
        lost=lost,
        weak=weak,
        reason=reason,
    )


def kinematics(p: Params) -> Kin:
    """The wheel rates, sliding speeds and motion for these parameters (cached)."""
    return _kin_cached(tuple(sorted(p.items())))


# A well-conditioned reference three-wheel robot (L = 1 m, r = 1 m, alpha = 90 deg):
# omni.omni_step integrates the constant body twist R(0)^-1 theta_dot exactly on SE(2), so
# feeding it the reference robot's wheel rates for a twist integrates that twist exactly.
_REF_L = (1.0, 1.0, 1.0)
_REF_R = omni.omni_matrix(_REF_L, 1.0)


def advance_pose(pose: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
    """Pose (x, y, ψ) after dt with a constant body twist, exactly (``omni.omni_step``)."""
    return omni.omni_step(pose, _REF_R @ twist, _REF_L, 1.0, dt)


def initial(p: Params) -> np.ndarray:
    return np.zeros(len(STATE_NAMES))


def step(state: np.ndarray, p: Params, dt: float) -> np.ndarray:
    k = kinematics(p)
    new = np.array(state, dtype=float)
    new[:3] = advance_pose(np.asarray(state[:3], dtype=float), k.move, dt)
    new[3 : 3 + k.n] = state[3 : 3 + k.n] + k.theta_dot * dt
    rho = BARREL_FRACTION * float(p.r)
    new[7] = state[7] + k.sigma[0] / rho * dt
    return new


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
    k = kinematics(p)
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
    out["x"], out["y"], out["psi"] = float(state[0]), float(state[1]), float(state[2])
    return out


# --------------------------------------------------------------------------- actions
def _command(u: float, vv: float, w: float) -> Any:
    def apply(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
        return np.array(state, dtype=float), {"u": u, "v": vv, "w": w}

    return apply


def _reset_pose(state: np.ndarray, p: Params) -> tuple[np.ndarray, dict[str, Any]]:
    new = np.array(state, dtype=float)
    new[:3] = 0.0
    return new, {}


SPIN_RATE = math.radians(45)
DIAG = 0.3 / math.sqrt(2.0)

ACTIONS = (
    Action("move_x", "Move +x", _command(0.3, 0.0, 0.0), "ẋ = 0.3 m/s, no turning"),
    Action("move_y", "Move +y", _command(0.0, 0.3, 0.0), "ẏ = 0.3 m/s (sideways), no turning"),
    Action("diagonal", "Move diagonally", _command(DIAG, DIAG, 0.0), "0.3 m/s at 45°"),
    Action("spin", "Turn on the spot", _command(0.0, 0.0, SPIN_RATE), "ψ̇ = 45°/s, ẋ = ẏ = 0"),
    Action("stop", "Stop", _command(0.0, 0.0, 0.0), "All commands zero"),
    Action("reset_pose", "Reset pose", _reset_pose, "Back to x = y = 0, ψ = 0"),
)


# --------------------------------------------------------------------------- checks
AGREE = {"L1": 0.42, "L2": -0.15, "L3": 0.28, "alpha": math.radians(60), "r": 0.05}
AGREE_CMD = {"u": 0.25, "v": -0.12, "w": math.radians(40)}
SINGULAR_L = {"L1": 0.30, "L2": -0.10, "L3": -0.20}


def _check_agree(traj: Trajectory) -> CheckResult:
    lin = traj.readouts["mismatch_lin"]
    rot = traj.readouts["mismatch_rot"]
    worst = max(float(np.max(lin)), float(np.max(rot))) if np.all(np.isfinite(lin)) else math.inf
    det = omni.omni_det(
        (traj.params.L1, traj.params.L2, traj.params.L3), traj.params.r, traj.params.alpha
    )
    ok = worst < 1e-9 and abs(det) > 0
    return CheckResult(
        ok,
        f"max |commanded − achieved| = {worst:.2e} (m/s, rad/s), det[R] = {det:.1f} 1/m²",
        "< 1e-9 while det[R] ≠ 0",
    )


def _check_spin(traj: Trajectory) -> CheckResult:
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
    for value in values.values():
        if value is None or isinstance(value, str):
            continue
        if not math.isfinite(float(value)):
            return False
    return True


def _check_singular(traj: Trajectory) -> CheckResult:
    p = traj.params
    near = p.replace(L3=-0.18)  # L1 + L2 + L3 = 0.02 m
    r_near = readouts(traj.states[-1], near)
    r_sing = [readouts(s, p) for s in traj.states[:: max(1, len(traj.states) // 20)]]
    last = r_sing[-1]
    k = kinematics(p)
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


def _check_sliding(traj: Trajectory) -> CheckResult:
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


# --------------------------------------------------------------------------- view
def _wrap(c: float) -> float:
    return (c + TILE) % (2 * TILE) - TILE


def _quat_from_matrix(m: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s)
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _barrels(alpha: float) -> list[tuple[tuple[float, float, float], tuple[float, ...]]]:
    """Close-up barrels: (position, orientation) in the wheel frame (x drive, y axle side).

    A barrel at rim angle φ has its axis b = sin α t + cos α ŷ (t the rim tangent, ŷ the
    wheel axis): the angle between b and the wheel axis is α. The cylinder's own axis (+z)
    is mapped onto b, its x axis onto the outward radial direction.
    """
    out = []
    rc = CLOSE_R - CLOSE_RHO
    for y_off, phase in ((-0.08, 0.0), (0.08, math.pi / N_PER_ROW)):
        for k in range(N_PER_ROW):
            phi = phase + 2 * math.pi * k / N_PER_ROW - math.pi / 2
            radial = np.array([math.cos(phi), 0.0, math.sin(phi)])
            tangent = np.array([-math.sin(phi), 0.0, math.cos(phi)])
            b = math.sin(alpha) * tangent + math.cos(alpha) * np.array([0.0, 1.0, 0.0])
            b /= np.linalg.norm(b)
            yax = np.cross(b, radial)
            rot = np.column_stack([radial, yax, b])
            pos = (rc * radial[0], y_off, rc * radial[2])
            out.append((pos, _quat_from_matrix(rot)))
    return out


def build(view: Any, p: Params) -> dict[str, Any]:
    sc = view.scene
    h: dict[str, Any] = {"robot": sc.add_frame("/robot", show_axes=False)}
    h["disc"] = sc.add_cylinder(
        "/robot/body_disc",
        radius=0.13,
        height=0.05,
        color=v.BODY,
        wxyz=(1.0, 0.0, 0.0, 0.0),
        position=(0.0, 0.0, R_VIS + 0.02),
    )
    h["box"] = v.add_body(
        sc,
        "/robot/body_box",
        2 * MEC_HALF_LENGTH,
        2 * MEC_HALF_WIDTH - 0.09,
        0.05,
        position=(0.0, 0.0, R_VIS + 0.02),
    )
    heading = v.add_arrows(sc, "/robot/heading", 1, color=(250, 250, 250), radius=0.012)
    v.set_arrows(heading, np.zeros((1, 2)), np.array([[0.12, 0.0]]), z=R_VIS + 0.05)
    h["arms"] = v.add_segments(sc, "/robot/arms", 4, color=v.BODY, thickness=6.0)
    h["wheels"] = [
        v.add_wheel(
            sc,
            f"/robot/wheel_{i + 1}",
            R_VIS,
            0.035,
            color=(150, 30, 40) if i == 0 else v.WHEEL,
        )
        for i in range(4)
    ]
    h["bars"] = v.add_segments(sc, "/robot/rate_bars", 4, color=(245, 140, 20), thickness=9.0)
    h["bar_zero"] = v.add_segments(sc, "/robot/rate_zero", 4, color=(90, 90, 90), thickness=2.0)
    h["bar_labels"] = [
        sc.add_label(
            f"/robot/rate_label_{i + 1}", text="", position=(0.0, 0.0, 0.7), font_screen_scale=0.8
        )
        for i in range(4)
    ]
    h["label_text"] = [""] * 4
    h["sigma"] = [
        v.add_arrows(sc, f"/robot/sigma_{i + 1}", 1, color=v.SLIP, radius=0.01) for i in range(4)
    ]
    h["cmd"] = v.add_arrows(sc, "/robot/commanded", 1, color=v.GHOST, radius=0.014)
    h["move"] = v.add_arrows(sc, "/robot/velocity", 1, color=v.VELOCITY, radius=0.014)
    h["lost_marker"] = v.add_marker(sc, "/robot/lost_centre", radius=0.04)
    h["lost_arc"] = v.add_segments(sc, "/robot/lost_arc", ARC_N + 2, color=v.ICR, thickness=4.0)
    h["lost_dir"] = v.add_arrows(sc, "/robot/lost_direction", 2, color=v.ICR, radius=0.015)
    h["lost_label"] = sc.add_label("/robot/lost_label", text="", position=(0.0, 0.0, 0.5))
    h["lost_text"] = ""
    h["trail"] = v.add_trail(
        sc, "/omni/trail", color=v.TRAIL, thickness=2.5, wrap=TILE, max_jump=0.5
    )
    tile = v.add_polyline(sc, "/omni/tile", color=(150, 150, 160), thickness=2.0, z=0.004)
    corners = TILE * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], dtype=float)
    v.set_polyline(tile, corners, z=0.004)

    # close-up of wheel 1
    cx, cy = CLOSE_POS
    h["close"] = sc.add_frame(
        "/closeup", show_axes=False, position=(cx, cy, 0.0), wxyz=v.quat_yaw(CLOSE_YAW)
    )
    h["close_wheel"] = sc.add_frame("/closeup/wheel", show_axes=False, position=(0, 0, CLOSE_R))
    sc.add_cylinder(
        "/closeup/wheel/hub",
        radius=CLOSE_R - 2 * CLOSE_RHO + 0.02,
        height=0.26,
        color=(200, 60, 70),
        wxyz=v.quat_axis("x", math.pi / 2),
    )
    sc.add_box(
        "/closeup/wheel/spoke",
        dimensions=(2 * (CLOSE_R - CLOSE_RHO), 0.28, 0.05),
        color=v.SPOKE,
    )
    h["barrel_frames"] = []
    h["barrel_spins"] = []
    for j, (pos, q) in enumerate(_barrels(float(p.alpha))):
        f = sc.add_frame(f"/closeup/wheel/barrel_{j}", show_axes=False, position=pos, wxyz=q)
        s = sc.add_frame(f"/closeup/wheel/barrel_{j}/spin", show_axes=False)
        sc.add_cylinder(
            f"/closeup/wheel/barrel_{j}/spin/roller",
            radius=CLOSE_RHO,
            height=0.2,
            color=(175, 178, 190),
            radial_segments=16,
        )
        sc.add_box(
            f"/closeup/wheel/barrel_{j}/spin/stripe",
            dimensions=(0.03, 0.04, 0.19),
            color=(250, 210, 60),
            position=(CLOSE_RHO - 0.01, 0.0, 0.0),
        )
        h["barrel_frames"].append(f)
        h["barrel_spins"].append(s)
    h["barrel_alpha"] = float(p.alpha)
    h["close_drive"] = v.add_arrows(sc, "/closeup/drive", 1, color=(40, 90, 220), radius=0.018)
    h["close_slide"] = v.add_arrows(sc, "/closeup/slide", 1, color=v.SLIP, radius=0.018)
    h["close_sum"] = v.add_arrows(sc, "/closeup/centre_velocity", 1, color=v.VELOCITY, radius=0.018)
    sc.add_label(
        "/closeup/title",
        text="wheel 1, close-up",
        position=(0.0, 0.0, 2 * CLOSE_R + 0.22),
        anchor="bottom-center",
    )
    h["close_label"] = sc.add_label(
        "/closeup/label",
        text="",
        position=(0.0, 0.0, 2 * CLOSE_R + 0.12),
        anchor="bottom-center",
        font_screen_scale=0.85,
    )
    h["close_text"] = ""
    return h


def _set_text(h: dict[str, Any], key: str, handle: Any, text: str) -> None:
    if h[key] != text:
        h[key] = text
        handle.text = text


def _draw_lost(h: dict[str, Any], k: Kin) -> None:
    twist = k.lost if k.lost is not None else k.weak
    show = twist is not None
    for key in ("lost_marker", "lost_arc", "lost_dir", "lost_label"):
        h[key].visible = False
    if not show:
        return
    ux, uy, w = (float(c) for c in twist)
    prefix = "lost" if k.lost is not None else "nearly lost"
    centre = None
    if abs(w) > 1e-6:
        c = np.array([-uy / w, ux / w])
        if np.linalg.norm(c) < 3.0:
            centre = c
    if centre is not None:
        rad = 0.32 if np.linalg.norm(centre) < 0.15 else 0.2
        ang = np.linspace(0.0, 1.7 * math.pi, ARC_N + 1)
        sgn = 1.0 if w > 0 else -1.0
        pts = centre + rad * np.column_stack([np.cos(sgn * ang), np.sin(sgn * ang)])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        tip = pts[-1]
        tangent = sgn * np.array([-math.sin(sgn * ang[-1]), math.cos(sgn * ang[-1])])
        normal = np.array([-tangent[1], tangent[0]])
        head = np.array(
            [
                [tip, tip - 0.07 * tangent + 0.04 * normal],
                [tip, tip - 0.07 * tangent - 0.04 * normal],
            ]
        )
        v.set_segments(h["lost_arc"], np.concatenate([segs, head]), z=0.04)
        h["lost_marker"].position = (float(centre[0]), float(centre[1]), 0.04)
        h["lost_label"].position = (float(centre[0]), float(centre[1]), 0.45)
        h["lost_marker"].visible = h["lost_arc"].visible = True
        text = f"{prefix}: rotation about this point"
    else:
        d = np.array([ux, uy]) / max(math.hypot(ux, uy), 1e-12)
        v.set_arrows(h["lost_dir"], np.zeros((2, 2)), np.array([0.45 * d, -0.45 * d]), z=0.04)
        h["lost_dir"].visible = True
        h["lost_label"].position = (float(0.6 * d[0]), float(0.6 * d[1]), 0.12)
        text = f"{prefix}: translation along this line"
    h["lost_label"].visible = True
    _set_text(h, "lost_text", h["lost_label"], text)


def _draw_closeup(h: dict[str, Any], k: Kin, state: np.ndarray, p: Params) -> None:
    alpha = float(k.geometry.alpha[0])
    if abs(alpha - h["barrel_alpha"]) > 1e-9:
        h["barrel_alpha"] = alpha
        for f, (pos, q) in zip(h["barrel_frames"], _barrels(alpha), strict=True):
            f.position = pos
            f.wxyz = q
    h["close_wheel"].wxyz = v.quat_axis("y", float(state[3]))
    spin = v.quat_axis("z", float(state[7]))
    for s in h["barrel_spins"]:
        s.wxyz = spin
    r = float(p.r)
    td, sg = _clean(k.theta_dot[0]), _clean(k.sigma[0])
    vd, va = omni.omni_wheel_centre_velocity(r, td, sg, alpha)
    # close-up frame: drive direction d = +x, axle a = -y (omni.py: a = d turned -90 deg)
    c = CLOSE_SCALE
    start = np.array([[0.0, -0.3]])
    v.set_arrows(h["close_drive"], start, np.array([[c * r * td, 0.0]]), z=0.02)
    v.set_arrows(
        h["close_slide"],
        start,
        np.array([[c * sg * math.cos(alpha), -c * sg * math.sin(alpha)]]),
        z=0.03,
    )
    v.set_arrows(h["close_sum"], start, np.array([[c * float(vd), -c * float(va)]]), z=0.04)
    rho = BARREL_FRACTION * r
    text = f"θ̇₁ = {td:.2f} rad/s · σ₁ = {sg:.3f} m/s · barrels turn at σ₁/ρ = {sg / rho:.1f} rad/s"
    _set_text(h, "close_text", h["close_label"], text)


def _draw_trail(h: dict[str, Any], history: Any) -> None:
    if history is not None and len(history) >= 1:
        h["trail"].update(history, history.states[:, :2])  # folded onto the floor tile


def draw(view: Any, h: dict[str, Any], state: np.ndarray, p: Params, history: Any) -> None:
    k = kinematics(p)
    mec = p.robot == MECANUM
    v.set_pose(h["robot"], _wrap(float(state[0])), _wrap(float(state[1])), float(state[2]))
    h["disc"].visible = not mec
    h["box"].visible = mec
    g = k.geometry
    arms = np.zeros((4, 2, 2))
    bars = np.zeros((4, 2, 3))
    zero = np.zeros((4, 2, 3))
    for i in range(4):
        shown = i < k.n
        h["wheels"][i].frame.visible = shown
        h["bar_labels"][i].visible = shown
        h["sigma"][i].visible = shown
        if not shown:
            continue
        px, py = (float(c) for c in g.positions[i])
        d = g.drive_dirs[i]
        roll = float(state[3 + i]) * float(p.r) / R_VIS
        h["wheels"][i].set(px, py, math.atan2(float(d[1]), float(d[0])), roll)
        arms[i, 1] = (px, py)
        length = float(np.clip(BAR_SCALE * k.theta_dot[i], -BAR_MAX, BAR_MAX))
        bars[i] = [(px, py, BAR_BASE), (px, py, BAR_BASE + length)]
        a = k.axles[i]
        zero[i] = [
            (px - 0.05 * a[0], py - 0.05 * a[1], BAR_BASE),
            (px + 0.05 * a[0], py + 0.05 * a[1], BAR_BASE),
        ]
        lab = h["bar_labels"][i]
        lab.position = (px, py, BAR_BASE + max(length, 0.0) + 0.08)
        _set_text_list(h, i, lab, f"θ̇{i + 1} {k.theta_dot[i]:+.1f}")
        v.set_arrows(
            h["sigma"][i],
            np.array([[px, py]]),
            (SIGMA_SCALE * k.sigma[i] * k.free_dirs[i])[None, :],
            z=0.03,
        )
    v.set_segments(h["arms"], arms, z=R_VIS + 0.02)
    v.set_segments(h["bars"], bars)
    v.set_segments(h["bar_zero"], zero)
    v.set_arrows(h["cmd"], np.zeros((1, 2)), VEL_SCALE * k.command[None, :2], z=R_VIS + 0.09)
    v.set_arrows(h["move"], np.zeros((1, 2)), VEL_SCALE * k.move[None, :2], z=R_VIS + 0.1)
    _draw_lost(h, k)
    _draw_closeup(h, k, state, p)
    _draw_trail(h, history)


def _set_text_list(h: dict[str, Any], i: int, handle: Any, text: str) -> None:
    if h["label_text"][i] != text:
        h["label_text"][i] = text
        handle.text = text


LESSON = Lesson(
    id="omni",
    title="Omni-wheels and invertibility",
    summary=(
        "Slides 15–16: a robot on three omni-wheels (or four mecanum wheels) moves in any "
        "direction and turns on the spot. See the wheel rates θ̇ = [R](ẋ, ẏ, ψ̇), the barrels' "
        "sliding speeds, what is lost when L1 + L2 + L3 = 0 makes [R] singular, and why the "
        "sliding speeds alone cannot turn the robot."
    ),
    text=__doc__ or "",
    params=PARAMS,
    state_names=STATE_NAMES,
    initial=initial,
    step=step,
    readouts=readouts,
    readout_specs=READOUTS,
    dt=0.01,
    checks=CHECKS,
    actions=ACTIONS,
    build=build,
    draw=draw,
    order=50,
    camera=((-0.45, -2.45, 2.1), (0.35, 0.35, 0.0)),
)
