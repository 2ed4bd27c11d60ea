"""Lesson ``omni`` (slides 15-16): physics checked against independent derivations.

The expected numbers are derived here without the lesson or omni.py's matrices: slide 16's
matrix typed in, per-wheel no-slip solved with 2-D cross products, the closed-form pose of a
constant body twist, and Modern Robotics' mecanum rows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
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


# --------------------------------------------------------------------------- lesson v2 contract
def _played(seconds: float, **kw: object) -> LessonRun:
    run = LessonRun(LESSON)
    if kw:
        run.set(**kw)
    run.play()
    run.advance(seconds)
    return run


def test_sideways_exercise_judges_heading_and_sideways_travel() -> None:
    good = _played(2.0, u=0.0, v=0.3, w=0.0).check_exercise("sideways")
    assert good.passed and "0.60 m sideways" in good.message  # ẏ t = 0.3 · 2
    # the defaults turn at 20°/s: 40° in 2 s
    bad = _played(2.0).check_exercise("sideways")
    assert not bad.passed and "40.0°" in bad.message
    diagonal = _played(2.0, u=0.3, v=0.3, w=0.0).check_exercise("sideways")
    assert not diagonal.passed and "0.60 m forward" in diagonal.message
    # after a spin the robot's own left is no longer world y: judged in its body frame
    run = LessonRun(LESSON)
    run.play()
    run.apply_action("spin")
    run.advance(2.0)  # ψ = 90°
    run.set(u=0.0, v=-0.3, w=0.0)
    run.advance(2.0)
    verdict = run.check_exercise("sideways")
    assert verdict.passed and "-0.60 m sideways" in verdict.message
    assert run.state_dict()["x"] == pytest.approx(0.6)  # its right is world +x now


def test_singular_exercise() -> None:
    good = LessonRun(LESSON, {"L1": 0.3, "L2": 0.25, "L3": -0.55}).check_exercise(
        "lose-invertibility"
    )
    assert good.passed and "0.00 m" in good.message and "rotation" in good.message
    bad = LessonRun(LESSON, {"L3": -0.5}).check_exercise("lose-invertibility")
    assert not bad.passed and "0.05 m" in bad.message  # 0.30 + 0.25 − 0.50
    assert not LessonRun(LESSON, {"robot": "mecanum"}).check_exercise("lose-invertibility").passed


def test_sliding_cannot_turn_exercise() -> None:
    good = _played(2.5, sliding_only=True, w=math.radians(40)).check_exercise("sliding-cannot-turn")
    assert good.passed and "0.000°" in good.message and "40°/s" in good.message
    wheels = _played(2.5, w=math.radians(40)).check_exercise("sliding-cannot-turn")
    assert not wheels.passed and "off" in wheels.message
    short = _played(1.0, sliding_only=True).check_exercise("sliding-cannot-turn")
    assert not short.passed and "1.0 s" in short.message


def test_exercises_do_not_raise_on_an_empty_run() -> None:
    run = LessonRun(LESSON)
    for ex in LESSON.exercises:
        assert not run.check_exercise(ex.id).passed


def test_equation_row_and_determinant_have_the_live_numbers() -> None:
    L1, L2, L3, r, alpha, u, vv, w = 0.42, -0.15, 0.28, 0.05, math.radians(60), 0.25, -0.12, 0.7
    p = params(L1=L1, L2=L2, L3=L3, r=r, alpha=alpha, u=u, v=vv, w=w)
    text = LESSON.equation(LESSON.initial(p), p)
    # wheel 1 at (L1, 0), drive (0, 1), axle (1, 0): r θ̇ = c·d − cot α (c·a), c = (u, v + L1 ω)
    td = (vv + L1 * w - u / math.tan(alpha)) / r
    assert f"({vv:.3f} + {L1:.2f} m · {w:.3f} rad/s − {u:.3f} · {1 / math.tan(alpha):.3f})" in text
    assert f"= {td:.2f} rad/s" in text
    det = (math.sqrt(3) / 2) * (L1 + L2 + L3) / (r**3 * math.sin(alpha) ** 2)
    assert f"= {det:.0f} 1/m²" in text and f"{L1 + L2 + L3:.2f} m" in text
    mec = LESSON.equation(LESSON.initial(p), p.replace(robot="mecanum"))
    # Modern Robotics (13.10), front-left: (u − v − (l + w) ω) / r, l + w = 0.45 m
    assert f"= {(u - vv - 0.45 * w) / r:.2f} rad/s" in mec


def test_main_plot_is_kappa_against_L3_with_the_present_L3(fake_scene) -> None:
    from wmr_lab.view.context import ViewContext

    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    h = lesson.build(view, LESSON.defaults())
    assert LESSON.main_plot == lesson.MAIN_PLOT
    p = params(L1=0.2, L2=0.15, L3=0.1, alpha=math.radians(75))
    lesson.draw(view, h, LESSON.initial(p), p, None)  # paused: the chart follows the sliders
    l3, kappa, warn, dot = (np.asarray(a) for a in h["plot"].data)
    assert np.all(np.diff(l3) >= 0) and np.all(warn == lesson.COND_WARN)
    # κ = cond of [R] with its ψ̇ column scaled by 1/L_c (L_c: RMS of the ψ̇ column over RMS of
    # the rows' translational part), [R] built here from per-wheel no slip (cross products)
    for c, k in zip(l3[::10], kappa[::10], strict=True):
        pos, d, free = three_wheel((0.2, 0.15, float(c)), math.radians(75))
        rows = []
        for pi, di, fi in zip(pos, d, free, strict=True):  # θ̇ r = (c × f)/(d × f), c = body
            m = [cross(np.array([1.0, 0.0]), fi), cross(np.array([0.0, 1.0]), fi)]
            m.append(cross(np.array([-pi[1], pi[0]]), fi))
            rows.append(np.array(m) / cross(di, fi) / 0.06)
        wm = np.array(rows)
        lc = np.sqrt(np.mean(wm[:, 2] ** 2)) / np.sqrt(np.mean(np.sum(wm[:, :2] ** 2, axis=1)))
        s = np.linalg.svd(wm * [1, 1, 1 / lc], compute_uv=False)
        assert k == pytest.approx(min(s[0] / s[-1], 2 * lesson.K_TOP))
    # the spike: at L3 = −(L1 + L2) = −0.35 m the matrix is singular (κ off the chart)
    assert kappa[np.argmin(np.abs(l3 + 0.35))] > lesson.K_TOP
    shown = dot > 0
    assert shown.sum() == 1 and l3[shown][0] == pytest.approx(0.1)
    assert dot[shown][0] == pytest.approx(LESSON.readouts(LESSON.initial(p), p)["cond"])


def test_paused_command_change_moves_the_arrow_and_the_predicted_path(fake_scene) -> None:
    from wmr_lab.view.context import ViewContext

    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    p = LESSON.defaults()
    h = lesson.build(view, p)
    s = LESSON.initial(p)
    lesson.draw(view, h, s, p, None)
    p2 = p.replace(u=0.0, v=0.25, w=0.0)  # paused: same state, new command
    lesson.draw(view, h, s, p2, None)
    cmd = np.asarray(h["cmd"].points)
    assert cmd[0, 1, :2] - cmd[0, 0, :2] == pytest.approx([0.0, 0.25 * lesson.VEL_SCALE])
    path = np.asarray(h["predicted"].points)[:, :, :2].reshape(-1, 2)
    # straight to the left for PREDICT_SECONDS: x = 0, y up to 0.25 · 3 s
    assert np.allclose(path[:, 0], 0.0, atol=1e-12)
    assert path[:, 1].max() == pytest.approx(0.25 * lesson.PREDICT_SECONDS)


def test_framing_robot_is_followed_the_close_up_is_small_and_labels_apart(fake_scene) -> None:
    from wmr_lab.view.context import ViewContext

    assert LESSON.follow == "/robot"
    rec = fake_scene()
    view = ViewContext(scene=rec, gui=rec, client=rec)
    run = LessonRun(LESSON, {"L1": 0.1, "L2": 0.05, "L3": 0.12})
    h = lesson.build(view, run.params)
    run.advance(6.0)  # far from the start: the robot is drawn where it is (no floor tile)
    lesson.draw(view, h, run.state, run.params, run.history)
    x, y = run.state[:2]
    assert h["robot"].position[:2] == pytest.approx([x, y])
    cx, cy, _ = h["closeup"].position  # the close-up goes with the robot
    assert math.hypot(cx - x, cy - y) == pytest.approx(math.hypot(*lesson.CLOSE_OFFSET))
    assert lesson.CLOSE_R <= 0.2  # at most 3.3 × the drawn wheel's radius
    labels = np.array([h[f"bar_label_{i}"].position for i in range(3)])
    gaps = [np.linalg.norm(labels[i, :2] - labels[j, :2]) for i, j in ((0, 1), (1, 2), (0, 2))]
    # wheels only 0.09-0.21 m apart: the labels are pushed out to at least 0.3 m apart
    assert min(gaps) > 0.3
