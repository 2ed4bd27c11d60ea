"""Lesson ``omni`` (slides 15-16): physics checked against independent derivations.

The expected numbers are derived here without the lesson or omni.py's matrices: slide 16's
matrix typed in, per-wheel no-slip solved with 2-D cross products, the closed-form pose of a
constant body twist, and Modern Robotics' mecanum rows.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lessons import omni as lesson
from wmr_lab.lab import registry
from wmr_lab.lab.lesson import Params
from wmr_lab.lab.runner import LessonRun, run_lesson

LESSON = registry.get("omni")
BETA = np.radians([0.0, 120.0, 240.0])


def params(**kw: object) -> Params:
    return LESSON.defaults().replace(**kw)


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def per_wheel_rates(
    positions: np.ndarray, drives: np.ndarray, frees: np.ndarray, r: float, twist: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """No slip at each wheel: c = r θ̇ d + s f, solved with cross products.

    c is the contact point's velocity (u − ω p_y, v + ω p_x); f the barrel's unit free
    direction; s the speed along f. Returns (θ̇, s).
    """
    u, v, w = twist
    rates, slides = [], []
    for p, d, f in zip(positions, drives, frees, strict=True):
        c = np.array([u - w * p[1], v + w * p[0]])
        rates.append(cross(c, f) / cross(d, f) / r)
        slides.append(cross(d, c) / cross(d, f))
    return np.array(rates), np.array(slides)


def three_wheel(L: tuple[float, float, float], alpha: float):
    a = np.column_stack([np.cos(BETA), np.sin(BETA)])
    d = np.column_stack([-np.sin(BETA), np.cos(BETA)])
    pos = np.array(L)[:, None] * a
    free = math.cos(alpha) * d + math.sin(alpha) * a
    return pos, d, free


def rates_of(r: dict, n: int) -> np.ndarray:
    return np.array([r[f"theta_dot_{i + 1}"] for i in range(n)])


def sigmas_of(r: dict, n: int) -> np.ndarray:
    return np.array([r[f"sigma_{i + 1}"] for i in range(n)])


def assert_no_nan(values: dict) -> None:
    for name, value in values.items():
        if value is None or isinstance(value, str):
            continue
        assert math.isfinite(float(value)), f"{name} = {value!r}"


# --------------------------------------------------------------------------- wheel rates


def test_wheel_rates_are_slide_16_matrix() -> None:
    L1, L2, L3, r = 0.42, -0.15, 0.28, 0.05
    q = np.array([0.25, -0.12, 0.7])
    s3 = math.sqrt(3.0) / 2.0
    slide = np.array([[0.0, 1.0, L1], [-s3, -0.5, L2], [s3, -0.5, L3]]) / r
    p = params(L1=L1, L2=L2, L3=L3, r=r, u=q[0], v=q[1], w=q[2], alpha=math.pi / 2)
    out = LESSON.readouts(LESSON.initial(p), p)
    assert np.allclose(rates_of(out, 3), slide @ q, rtol=1e-12, atol=1e-12)
    assert out["theta_dot_4"] is None and out["sigma_4"] is None
    # det[R] = (√3/2)(L1 + L2 + L3) / r³ (slide 16 expanded by hand)
    assert math.isclose(out["det_R"], s3 * (L1 + L2 + L3) / r**3, rel_tol=1e-12)
    # alpha = 90°: the sliding speed is the contact velocity along the radial axle
    c = [
        (q[0] - q[2] * Lk * math.sin(b), q[1] + q[2] * Lk * math.cos(b))
        for Lk, b in zip((L1, L2, L3), BETA, strict=True)
    ]
    radial = [cx * math.cos(b) + cy * math.sin(b) for (cx, cy), b in zip(c, BETA, strict=True)]
    assert np.allclose(sigmas_of(out, 3), radial, atol=1e-12)


def test_wheel_rates_general_barrel_angle() -> None:
    L, r, alpha = (0.33, 0.21, -0.12), 0.07, math.radians(55)
    q = np.array([-0.18, 0.31, -0.9])
    p = params(L1=L[0], L2=L[1], L3=L[2], r=r, alpha=alpha, u=q[0], v=q[1], w=q[2])
    out = LESSON.readouts(LESSON.initial(p), p)
    pos, d, f = three_wheel(L, alpha)
    rates, slide = per_wheel_rates(pos, d, f, r, q)
    assert np.allclose(rates_of(out, 3), rates, rtol=1e-12, atol=1e-12)
    # slide 15: the centre slides by σ along cos α d + sin α a, so s = σ
    assert np.allclose(sigmas_of(out, 3), slide, rtol=1e-12, atol=1e-12)


def test_mecanum_rates_match_modern_robotics_rows() -> None:
    r, lx, ly = 0.045, lesson.MEC_HALF_LENGTH, lesson.MEC_HALF_WIDTH
    q = np.array([0.17, -0.22, 0.8])
    p = params(robot="mecanum", r=r, u=q[0], v=q[1], w=q[2])
    out = LESSON.readouts(LESSON.initial(p), p)
    k = lx + ly
    # FL, FR, RR, RL rows of Lynch & Park (2017) eq. 13.10 rearranged to this wheel order
    rows = np.array([[1, -1, -k], [1, 1, k], [1, -1, k], [1, 1, -k]]) / r
    assert np.allclose(rates_of(out, 4), rows @ q, rtol=1e-12, atol=1e-12)
    # the same from the roller directions (X arrangement) and cross products
    pos = np.array([[lx, ly], [lx, -ly], [-lx, -ly], [-lx, ly]])
    drives = np.tile([1.0, 0.0], (4, 1))
    frees = np.array([[1, 1], [1, -1], [1, 1], [1, -1]]) / math.sqrt(2.0)
    rates, _ = per_wheel_rates(pos, drives, frees, r, q)
    assert np.allclose(rates_of(out, 4), rates, rtol=1e-12, atol=1e-12)
    assert out["rank_R"] == 3.0 and out["s_min"] > 0 and out["status"].startswith("ok")
    assert isinstance(out["det_R"], str)


# --------------------------------------------------------------------------- commanded = achieved


@settings(max_examples=80, deadline=None, database=None)
@given(
    L=st.tuples(*(st.floats(-0.6, 0.6) for _ in range(3))).filter(lambda L: abs(sum(L)) > 0.05),
    alpha_deg=st.floats(15.0, 90.0),
    r=st.floats(0.03, 0.12),
    q=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-1.5, 1.5)),
)
def test_wheels_achieve_the_command_when_det_nonzero(L, alpha_deg, r, q) -> None:
    p = params(
        L1=L[0], L2=L[1], L3=L[2], alpha=math.radians(alpha_deg), r=r, u=q[0], v=q[1], w=q[2]
    )
    out = LESSON.readouts(LESSON.initial(p), p)
    assert out["rank_R"] == 3.0
    assert out["mismatch_lin"] < 1e-9 and out["mismatch_rot"] < 1e-9
    assert np.allclose([out["u_move"], out["v_move"], out["w_move"]], q, atol=1e-9)
    # the contact-kinematics solution, fed back, reproduces each wheel's rate
    k = p.model
    twist, sig, residual = lesson.contact_twist(k.geometry, k.theta_dot)
    assert twist is not None and residual < 1e-9
    assert np.allclose(sig, k.sigma, atol=1e-9)


def test_pose_matches_closed_form_arc() -> None:
    u, vv, w, T = 0.23, -0.11, math.radians(35), 3.0
    traj = run_lesson(LESSON, {"u": u, "v": vv, "w": w, "L1": 0.2, "L3": 0.41}, T)
    x, y, psi = traj.states[-1, :3]
    s, c = math.sin(w * T), math.cos(w * T)
    assert math.isclose(psi, w * T, rel_tol=1e-12)
    assert math.isclose(x, (u * s - vv * (1 - c)) / w, rel_tol=1e-9)
    assert math.isclose(y, (u * (1 - c) + vv * s) / w, rel_tol=1e-9)


def test_wheel_and_barrel_angles_integrate_the_rates() -> None:
    p = {"u": 0.12, "v": 0.2, "w": -0.4, "r": 0.08, "alpha": math.radians(70)}
    traj = run_lesson(LESSON, p, 2.0)
    out = LESSON.readouts(traj.states[-1], traj.params)
    assert np.allclose(traj.states[-1, 3:6], 2.0 * rates_of(out, 3), rtol=1e-9)
    rho = 0.225 * 0.08
    assert math.isclose(traj.states[-1, 7], 2.0 * out["sigma_1"] / rho, rel_tol=1e-9)


# --------------------------------------------------------------------------- actions


def test_turn_on_the_spot_keeps_centre_and_turns_each_wheel_by_L() -> None:
    run = LessonRun(
        LESSON,
        {"L1": 0.38, "L2": -0.07, "L3": 0.26, "alpha": math.radians(50), "r": 0.04, "u": 0.3},
    )
    run.advance(1.0)
    x0, y0 = run.state[0], run.state[1]
    run.apply_action("spin")
    psi0 = run.state[2]
    run.advance(2.5)
    assert math.hypot(run.state[0] - x0, run.state[1] - y0) < 1e-12
    assert math.isclose(run.state[2] - psi0, math.radians(45) * 2.5, rel_tol=1e-12)
    # pure rotation: the contact point moves with ψ̇ Lᵢ along dᵢ, so θ̇ᵢ = Lᵢ ψ̇ / r for any α
    out = run.readouts()
    assert np.allclose(rates_of(out, 3), np.array([0.38, -0.07, 0.26]) * math.radians(45) / 0.04)


def test_actions_set_commands_and_are_pure() -> None:
    state = np.arange(8, dtype=float) + 0.5
    state.setflags(write=False)
    p = LESSON.defaults()
    expect = {
        "move_x": (0.3, 0.0, 0.0),
        "move_y": (0.0, 0.3, 0.0),
        "diagonal": (0.3 / math.sqrt(2), 0.3 / math.sqrt(2), 0.0),
        "spin": (0.0, 0.0, math.radians(45)),
        "stop": (0.0, 0.0, 0.0),
    }
    for name, (u, vv, w) in expect.items():
        new, upd = LESSON.action(name).apply(state, p)  # a preset: the (read-only) state as is
        assert np.array_equal(new, state) and new is not state
        assert (upd["u"], upd["v"], upd["w"]) == (u, vv, w)
    new, upd = LESSON.action("reset_pose").apply(state, p)
    assert upd == {} and np.all(new[:3] == 0) and np.array_equal(new[3:], state[3:])


def test_move_diagonally_does_not_turn() -> None:
    run = LessonRun(LESSON, {"L1": 0.5, "L2": 0.1, "L3": -0.3, "alpha": math.radians(40)})
    run.apply_action("reset_pose")
    run.apply_action("diagonal")
    run.advance(2.0)
    x, y, psi = run.state[:3]
    assert abs(psi) < 1e-12
    assert math.isclose(x, 0.6 / math.sqrt(2), rel_tol=1e-9)
    assert math.isclose(y, 0.6 / math.sqrt(2), rel_tol=1e-9)


# --------------------------------------------------------------------------- singular geometry


def test_singular_geometry_words_no_nan_and_lost_part_dropped() -> None:
    L1, L2, L3, r = 0.3, -0.1, -0.2, 0.06
    p = params(L1=L1, L2=L2, L3=L3, r=r, u=0.2, v=0.1, w=0.5)
    run = LessonRun(LESSON, dict(p))
    run.advance(1.0)
    out = run.readouts()
    assert_no_nan(out)
    assert out["status"].startswith("singular") and "cannot" in out["status"]
    assert isinstance(out["cond"], str) and "singular" in out["cond"]
    assert isinstance(out["mismatch_lin"], str)
    assert out["rank_R"] == 2.0 and "rotation" in out["lost"]
    # slide 16 at L1+L2+L3 = 0: the rows of [R] sum to zero, so the wheel rates sum to zero
    assert abs(sum(rates_of(out, 3))) < 1e-12
    # the twist that turns no wheel, from slide 16's matrix typed in
    s3 = math.sqrt(3.0) / 2.0
    slide = np.array([[0.0, 1.0, L1], [-s3, -0.5, L2], [s3, -0.5, L3]]) / r
    n = np.linalg.svd(slide)[2][-1]
    assert np.allclose(slide @ n, 0.0, atol=1e-9)
    move = np.array([out["u_move"], out["v_move"], out["w_move"]])
    assert abs(move @ n) < 1e-12  # the robot does not move along the lost motion
    cmd = np.array([0.2, 0.1, 0.5])
    assert np.allclose(move, cmd - (cmd @ n) * n, atol=1e-12)  # only that part is dropped
    assert np.allclose(slide @ move, slide @ cmd, atol=1e-9)  # the wheels still turn as told


def test_all_contact_distances_zero_loses_rotation_about_centre() -> None:
    p = params(L1=0.0, L2=0.0, L3=0.0, w=0.6)
    out = LESSON.readouts(LESSON.initial(p), p)
    assert_no_nan(out)
    assert out["status"].startswith("singular")
    assert out["lost"] == "rotation about the robot centre (ψ̇)"
    assert out["w_move"] == 0.0 and math.isclose(out["u_move"], 0.2)


def test_status_warns_as_sum_of_L_approaches_zero() -> None:
    base = {"L1": 0.3, "L2": -0.1}
    statuses = {}
    conds = []
    for L3 in (0.35, -0.05, -0.15, -0.18, -0.199):
        p = params(**base, L3=L3)
        out = LESSON.readouts(LESSON.initial(p), p)
        assert_no_nan(out)
        statuses[L3] = out["status"]
        conds.append(out["cond"])
    assert statuses[0.35].startswith("ok")
    assert statuses[-0.18].startswith("warning") and statuses[-0.199].startswith("warning")
    assert all(b > a for a, b in zip(conds, conds[1:], strict=False))  # cond grows


# --------------------------------------------------------------------------- sliding only


def test_sliding_only_cannot_rotate_three_omni() -> None:
    alpha, u, vv = math.radians(65), 0.14, -0.09
    traj = run_lesson(
        LESSON,
        {"sliding_only": True, "alpha": alpha, "u": u, "v": vv, "w": math.radians(60), "L2": -0.2},
        2.0,
    )
    assert float(np.max(np.abs(traj.state("psi")))) < 1e-12
    assert math.isclose(traj.state("x")[-1], 2 * u, rel_tol=1e-9)
    assert math.isclose(traj.state("y")[-1], 2 * vv, rel_tol=1e-9)
    out = LESSON.readouts(traj.states[-1], traj.params)
    assert out["rank_S"] == 2.0 and "rotation" in out["lost"]
    assert out["status"].startswith("sliding speeds only") and "cannot" in out["status"]
    # σᵢ = (ẋ cos βᵢ + ẏ sin βᵢ) / sin α (slide 16: the ψ̇ column of [S] is zero)
    assert np.allclose(sigmas_of(out, 3), (u * np.cos(BETA) + vv * np.sin(BETA)) / math.sin(alpha))
    assert math.isclose(out["mismatch_rot"], math.radians(60), rel_tol=1e-9)


def test_sliding_only_mecanum_cannot_drive_forward() -> None:
    p = params(robot="mecanum", sliding_only=True, u=0.3, v=0.12, w=0.4)
    out = LESSON.readouts(LESSON.initial(p), p)
    assert out["u_move"] == 0.0
    assert math.isclose(out["v_move"], 0.12) and math.isclose(out["w_move"], 0.4)
    assert "forward" in out["lost"] and out["rank_S"] == 2.0


def test_the_condition_readout_is_the_unit_free_kappa() -> None:
    """The status warning and the readout use κ (ψ̇ measured at L_c), not cond([R]), whose value
    would change with the length unit."""
    import numpy as np

    from wmr_lab.physics.omni import omni_matrix, unit_free_condition_number

    p = params(L1=0.3, L2=-0.1, L3=-0.15)
    out = LESSON.readouts(LESSON.initial(p), p)
    wm = omni_matrix((0.3, -0.1, -0.15), p.r, alpha=p.alpha)
    kappa, _ = unit_free_condition_number(wm)
    assert math.isclose(out["cond"], kappa, rel_tol=1e-9)
    assert not math.isclose(out["cond"], float(np.linalg.cond(wm)), rel_tol=1e-3)
