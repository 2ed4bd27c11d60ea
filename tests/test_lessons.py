"""The battery every registered lesson must pass (headless; no viser server, no browser).

Parametrised over ``registry.all_lessons()``: a new file in ``lessons/`` is tested with no edit
here. Covers parameter specs, finite states and readouts (defaults and random in-range
parameters), determinism, step-size convergence, purity of ``step`` and actions, every lesson
check, readout specs, and ``build``/``draw`` against a recording fake scene (``draw`` creates no
nodes and only assigns finite, well-shaped values).
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wmr_lab.lab import registry
from wmr_lab.lab.checks import run_check
from wmr_lab.lab.lesson import Lesson, Param
from wmr_lab.lab.runner import LessonRun, run_lesson
from wmr_lab.serve.live import ViewContext

LESSONS = registry.all_lessons()
IDS = [lesson.id for lesson in LESSONS]
CHECKS = [(lesson.id, c.name) for lesson in LESSONS for c in lesson.checks]
ACTIONS = [(lesson.id, a.name) for lesson in LESSONS for a in lesson.actions]

RUN_SECONDS = 3.0  # simulated seconds for the finite-state runs


def lesson_of(lesson_id: str) -> Lesson:
    return registry.get(lesson_id)


def assert_readouts_ok(lesson: Lesson, values: dict[str, Any], where: str) -> None:
    for name, value in values.items():
        if value is None or isinstance(value, str | bool):
            continue
        assert isinstance(value, int | float | np.floating | np.integer), (
            f"{lesson.id}: readout {name!r} {where} is {type(value).__name__} {value!r}; "
            "expected a finite float, a string or None"
        )
        assert math.isfinite(float(value)), (
            f"{lesson.id}: readout {name!r} {where} is {value!r}: readouts must never be "
            "NaN/inf (use None or a status string for singular cases)"
        )


def run_checked(lesson: Lesson, params: dict[str, Any] | None, seconds: float) -> LessonRun:
    """Step a run for ``seconds``, asserting finite states and readouts at every step."""
    run = LessonRun(lesson, params)
    n = round(seconds / lesson.dt)
    assert_readouts_ok(lesson, run.readouts(), "at t = 0")
    for k in range(n):
        run.step_once()
        assert np.all(np.isfinite(run.state)), f"{lesson.id}: state not finite at step {k}"
        assert_readouts_ok(lesson, lesson.readouts(run.state, run.params), f"at step {k + 1}")
    return run


def param_strategy(p: Param) -> st.SearchStrategy:
    if p.kind == "choice":
        return st.sampled_from(p.choices)
    if p.kind == "bool":
        return st.booleans()
    return st.floats(min_value=p.min, max_value=p.max, allow_nan=False, allow_infinity=False)


def params_strategy(lesson: Lesson) -> st.SearchStrategy:
    return st.fixed_dictionaries({p.name: param_strategy(p) for p in lesson.params})


def non_default_params(lesson: Lesson) -> dict[str, Any]:
    """A fixed, non-trivial in-range parameter set (about a third of the way from each default)."""
    out: dict[str, Any] = {}
    for p in lesson.params:
        if p.kind == "float":
            d = float(p.default)
            target = d + 0.37 * (p.max - d) if p.max - d >= d - p.min else d - 0.37 * (d - p.min)
            out[p.name] = min(max(target, p.min), p.max)
        elif p.kind == "choice":
            others = [c for c in p.choices if c != p.default]
            out[p.name] = others[0] if others else p.default
        else:
            out[p.name] = p.default
    return out


def initial_states(lesson: Lesson) -> Iterator[tuple[Any, np.ndarray]]:
    """(params, initial state) at the defaults and at :func:`non_default_params`."""
    for params in (
        lesson.defaults(),
        lesson.make_params({**lesson.defaults(), **non_default_params(lesson)}),
    ):
        yield params, np.asarray(lesson.initial(params), dtype=float)


def wrapped_abs(d: np.ndarray) -> np.ndarray:
    """|d|, treating a difference by a whole number of turns as zero (wrapped angles)."""
    turns = d - 2 * math.pi * np.round(d / (2 * math.pi))
    return np.minimum(np.abs(d), np.abs(turns))


# --- specs ----------------------------------------------------------------------------------


def test_registry_is_not_empty() -> None:
    assert LESSONS, "no lessons registered (lessons/<name>.py defining LESSON)"


@pytest.mark.parametrize("lesson_id", IDS)
def test_param_specs(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)
    names = [p.name for p in lesson.params]
    assert len(names) == len(set(names)), f"{lesson_id}: duplicate parameter names {names}"
    assert lesson.params, f"{lesson_id}: a lesson needs parameters (sliders)"
    for p in lesson.params:
        where = f"{lesson_id}.{p.name}"
        assert p.name.isidentifier(), f"{where}: name must be an identifier"
        assert p.label.strip(), f"{where}: empty label"
        assert p.kind in ("float", "choice", "bool"), f"{where}: unknown kind {p.kind!r}"
        if p.kind == "float":
            # Every slider shows a unit (SI, or a display unit such as °); dimensionless
            # quantities still say so ("1", "%", "×").
            assert p.unit.strip(), f"{where}: float parameter without a unit"
            assert p.shown_unit.strip(), f"{where}: float parameter shows no unit"
            assert math.isfinite(p.min) and math.isfinite(p.max), f"{where}: infinite bound"
            assert p.min < p.max, f"{where}: min {p.min} >= max {p.max}"
            assert 0 < p.step <= p.max - p.min, f"{where}: step {p.step} not in (0, max-min]"
            assert isinstance(p.default, float | int) and not isinstance(p.default, bool)
            assert p.min <= p.default <= p.max, f"{where}: default {p.default} outside range"
            assert p.choices == (), f"{where}: a float parameter has choices"
            assert p.display_scale > 0 and math.isfinite(p.display_scale)
            if p.display_unit == "°":
                assert p.unit == "rad", f"{where}: shown in degrees but not radians in SI"
                for bound in (p.min, p.max):
                    deg = math.degrees(bound)
                    assert abs(deg - round(deg)) < 1e-6, (
                        f"{where}: bound {deg}° is not a round number of degrees"
                    )
        elif p.kind == "choice":
            assert len(p.choices) >= 2, f"{where}: a choice needs at least two options"
            assert len(set(p.choices)) == len(p.choices), f"{where}: duplicate choices"
            assert all(isinstance(c, str) and c for c in p.choices)
            assert p.default in p.choices, f"{where}: default {p.default!r} not a choice"
        else:
            assert isinstance(p.default, bool), f"{where}: bool parameter default not a bool"
            assert p.choices == ()
        p.validate(p.default)  # the default passes its own validation


@pytest.mark.parametrize("lesson_id", IDS)
def test_lesson_declaration(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)
    assert lesson.title.strip() and lesson.summary.strip() and lesson.text.strip()
    assert lesson.dt > 0 and math.isfinite(lesson.dt)
    assert len(set(lesson.state_names)) == len(lesson.state_names), "duplicate state names"
    initial = np.asarray(lesson.initial(lesson.defaults()), dtype=float)
    assert initial.shape == (len(lesson.state_names),), (
        f"initial state shape {initial.shape} vs {len(lesson.state_names)} state_names"
    )
    specs = [r.name for r in lesson.readout_specs]
    assert len(specs) == len(set(specs)), f"duplicate readout names {specs}"
    for r in lesson.readout_specs:
        assert r.label.strip(), f"{lesson_id}: readout {r.name} has no label"
    assert lesson.build is not None and lesson.draw is not None, "a lesson needs build and draw"
    (pos, look) = lesson.camera
    assert len(pos) == 3 and len(look) == 3 and all(math.isfinite(c) for c in (*pos, *look))
    checks = [c.name for c in lesson.checks]
    assert 2 <= len(checks) <= 6, f"{lesson_id}: expected 2-4 checks, has {len(checks)}"
    assert len(set(checks)) == len(checks), f"duplicate check names {checks}"
    for c in lesson.checks:
        assert c.claim.strip(), f"check {c.name} has no claim (the 'try this' prompt)"
        lesson.validate(c.params)  # a check's parameters are in range
        assert c.duration > 0
    defaults = lesson.defaults()
    assert any(any(defaults[k] != val for k, val in c.params.items()) for c in lesson.checks), (
        f"{lesson_id}: no check runs at non-default parameter values"
    )
    actions = [a.name for a in lesson.actions]
    assert len(set(actions)) == len(actions), f"duplicate action names {actions}"


@pytest.mark.parametrize("lesson_id", IDS)
def test_student_view_declarations(lesson_id: str) -> None:
    """Every lesson has a main plot, an equation with numbers, a followed node and at least
    three exercises whose judges answer an empty run with "Not yet" (never an exception)."""
    from wmr_lab.lab.runner import LessonRun

    lesson = lesson_of(lesson_id)
    assert lesson.main_plot, f"{lesson_id}: no MAIN_PLOT"
    assert lesson.follow, f"{lesson_id}: no FOLLOW node"
    assert lesson.equation is not None, f"{lesson_id}: no equation()"
    params = lesson.defaults()
    text = lesson.equation(np.asarray(lesson.initial(params), dtype=float), params)
    assert isinstance(text, str) and "=" in text and any(ch.isdigit() for ch in text)
    ids = [e.id for e in lesson.exercises]
    assert len(ids) >= 3 and len(set(ids)) == len(ids), f"{lesson_id}: exercises {ids}"
    run = LessonRun(lesson_id)
    for e in lesson.exercises:
        assert re.fullmatch(r"[a-z0-9]+(-[a-z0-9]+)*", e.id), f"exercise id {e.id!r}"
        assert e.prompt.strip()
        verdict = run.check_exercise(e.id)  # nothing run yet
        assert not verdict.passed and verdict.message.startswith("Not yet: "), (e.id, verdict)


@pytest.mark.parametrize("lesson_id", IDS)
def test_readout_specs_match_readouts(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)
    for params, state in initial_states(lesson):
        keys = set(lesson.readouts(state, params))
        assert keys == {r.name for r in lesson.readout_specs}, (
            f"{lesson_id}: readouts() keys {sorted(keys)} != readout_specs "
            f"{sorted(r.name for r in lesson.readout_specs)}"
        )


# --- running --------------------------------------------------------------------------------


@pytest.mark.parametrize("lesson_id", IDS)
def test_finite_at_defaults(lesson_id: str) -> None:
    run_checked(lesson_of(lesson_id), None, RUN_SECONDS)


@pytest.mark.parametrize("lesson_id", IDS)
def test_finite_at_random_params(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)

    @settings(
        max_examples=12,
        deadline=None,
        database=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.too_slow],
    )
    @given(params_strategy(lesson))
    def check(params: dict[str, Any]) -> None:
        run_checked(lesson, params, 1.5)

    check()


@pytest.mark.parametrize("lesson_id", IDS)
def test_extreme_params_stay_finite(lesson_id: str) -> None:
    """Every float parameter at its min and at its max (others at defaults), every choice."""
    lesson = lesson_of(lesson_id)
    for p in lesson.params:
        values = [p.min, p.max] if p.kind == "float" else list(p.choices or (True, False))
        for value in values:
            run_checked(lesson, {p.name: value}, 1.0)


@pytest.mark.parametrize("lesson_id", IDS)
def test_deterministic(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)
    params = non_default_params(lesson)
    a = run_lesson(lesson, params, 2.0)
    b = run_lesson(lesson, params, 2.0)
    assert np.array_equal(a.t, b.t)
    assert np.array_equal(a.states, b.states), "two runs with the same parameters differ"
    for name in a.readouts:
        assert np.array_equal(a.readouts[name], b.readouts[name], equal_nan=True), name


@pytest.mark.parametrize("lesson_id", IDS)
def test_step_size_convergence(lesson_id: str) -> None:
    """Final state at dt, dt/2, dt/4 over the same time: the differences shrink."""
    lesson = lesson_of(lesson_id)
    params = non_default_params(lesson)
    dt = lesson.dt
    duration = 200 * dt
    finals = [run_lesson(lesson, params, duration, dt=dt / k).states[-1] for k in (1, 2, 4)]
    e1 = wrapped_abs(finals[0] - finals[1])
    e2 = wrapped_abs(finals[1] - finals[2])
    scale = 1.0 + np.abs(finals[2])
    atol = 1e-9 * scale  # exact (closed-form) steps: both differences are round-off
    bad = [
        f"{n}: |s(dt)-s(dt/2)| = {a:.3e}, |s(dt/2)-s(dt/4)| = {b:.3e}"
        for n, a, b, tol in zip(lesson.state_names, e1, e2, atol, strict=True)
        if not (b <= 0.8 * a + tol)
    ]
    assert not bad, f"{lesson_id}: no step-size convergence: " + "; ".join(bad)


@pytest.mark.parametrize("lesson_id", IDS)
def test_step_does_not_mutate_state(lesson_id: str) -> None:
    lesson = lesson_of(lesson_id)
    for params, state in initial_states(lesson):
        for _ in range(25):
            frozen = state.copy()
            frozen.setflags(write=False)
            new = np.asarray(lesson.step(frozen, params, lesson.dt), dtype=float)
            assert np.array_equal(frozen, state), "step changed its input"
            assert new is not frozen
            lesson.readouts(frozen, params)  # readouts must not write either
            state = new


@pytest.mark.parametrize(("lesson_id", "check_name"), CHECKS)
def test_lesson_check_passes(lesson_id: str, check_name: str) -> None:
    lesson = lesson_of(lesson_id)
    check = next(c for c in lesson.checks if c.name == check_name)
    row = run_check(lesson, check)
    assert row.passed, (
        f"{lesson_id} / {check_name}: measured {row.measured}; expected {row.expected}"
    )
    assert row.measured.strip() and row.expected.strip(), "a check reports measured and expected"


@pytest.mark.parametrize(("lesson_id", "action_name"), ACTIONS)
def test_action_applies(lesson_id: str, action_name: str) -> None:
    lesson = lesson_of(lesson_id)
    run = LessonRun(lesson, non_default_params(lesson))
    run.advance(0.5)
    frozen = run.state.copy()
    frozen.setflags(write=False)
    new_state, updates = lesson.action(action_name).apply(frozen, run.params)
    assert np.all(np.isfinite(np.asarray(new_state, dtype=float)))
    lesson.validate(dict(updates))  # the parameters an action sets are in range
    run.apply_action(action_name)
    assert np.all(np.isfinite(run.state))
    assert_readouts_ok(lesson, run.readouts(), f"after action {action_name}")
    run.advance(1.0)
    assert np.all(np.isfinite(run.state))
    assert_readouts_ok(lesson, run.readouts(), f"1 s after action {action_name}")


# --- view against a recording fake scene ----------------------------------------------------


def fake_view(fake_scene: Any) -> tuple[ViewContext, Any]:
    rec = fake_scene()
    return ViewContext(scene=rec, gui=rec, client=rec), rec


@pytest.mark.parametrize("lesson_id", IDS)
def test_build_and_draw_with_fake_scene(lesson_id: str, fake_scene: Any) -> None:
    lesson = lesson_of(lesson_id)
    view, rec = fake_view(fake_scene)
    run = LessonRun(lesson, record_dt=1.0 / 60.0, max_records=4000)
    handles = lesson.build(view, run.params)
    names = [name for _, name in rec.adds]
    assert "/robot" in names, f"{lesson_id}: build must create the scene node '/robot'"
    assert rec.adds, "build created nothing"
    created = len(rec.adds)

    lesson.draw(view, handles, run.state, run.params, run.history)  # at t = 0 (one sample)
    for _ in range(5):
        run.advance(0.3)
        lesson.draw(view, handles, run.state, run.params, run.history)
    # a live session builds once at the defaults and then draws whatever the sliders say
    for p in lesson.params:
        values = [p.min, p.max] if p.kind == "float" else list(p.choices or (True, False))
        for value in values:
            run.reset({p.name: value})
            run.advance(0.2)
            lesson.draw(view, handles, run.state, run.params, run.history)
    run.reset(non_default_params(lesson))
    run.advance(1.0)
    lesson.draw(view, handles, run.state, run.params, run.history)
    extra = rec.adds[created:]
    assert not extra, f"{lesson_id}: draw created nodes (draw may only move them): {extra[:5]}"
    assert rec.assignments > 0, "draw assigned nothing"


def test_lessons_are_frozen_values() -> None:
    """``dataclasses.replace`` (used for dt studies) works on every lesson."""
    for lesson in LESSONS:
        half = dataclasses.replace(lesson, dt=lesson.dt / 2)
        assert half.dt == lesson.dt / 2 and half.id == lesson.id


def test_headings_are_shown_wrapped_and_wheel_rolls_as_turns() -> None:
    """Readouts a student can read: a heading of 636° shows as −84.00 °, −180° as 180.00 °; a
    wheel that rolled 11 009° shows 30.58 turns. The values themselves (API, CSV) are not
    changed."""
    from wmr_lab.lab.lesson import degrees_readout, turns_readout

    heading = degrees_readout("psi", "Heading ψ", wrap=True)
    assert heading.format(math.radians(636.0)) == "-84.00 °"
    assert heading.format(math.radians(-180.0)) == "180.00 °"
    assert heading.format(math.radians(3122.0)) == "-118.00 °"
    assert degrees_readout("psi", "ψ").format(math.radians(636.0)) == "636.00 °"  # unwrapped
    assert turns_readout("roll", "Wheel rotation θ").format(math.radians(11009.0)) == "30.58 turns"
    wrapped = {r.name for lesson in registry.all_lessons() for r in lesson.readout_specs if r.wrap}
    assert {"psi"} <= wrapped
