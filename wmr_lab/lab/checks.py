"""Run every lesson's headless physics checks (``wmr-lab check [LESSON]`` and the test suite)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

from wmr_lab.lab import registry
from wmr_lab.lab.lesson import Check, Lesson
from wmr_lab.lab.runner import run_lesson


@dataclass(frozen=True)
class CheckRow:
    lesson: str
    check: str
    passed: bool
    measured: str
    expected: str


def run_check(lesson: Lesson, check: Check) -> CheckRow:
    try:
        traj = run_lesson(lesson, check.params, check.duration, dt=check.dt, action=check.action)
        result = check.evaluate(traj, functools.partial(run_lesson, lesson))
    except Exception as exc:  # a crashing check is a failed check, reported with its cause
        return CheckRow(lesson.id, check.name, False, f"error: {type(exc).__name__}: {exc}", "")
    return CheckRow(lesson.id, check.name, bool(result.passed), result.measured, result.expected)


def run_checks(lesson_id: str | None = None) -> list[CheckRow]:
    lessons = [registry.get(lesson_id)] if lesson_id else list(registry.all_lessons())
    return [run_check(lesson, c) for lesson in lessons for c in lesson.checks]


def format_table(rows: list[CheckRow]) -> str:
    head = ("lesson", "check", "result", "measured", "expected")
    data = [
        (r.lesson, r.check, "pass" if r.passed else "FAIL", r.measured, r.expected) for r in rows
    ]
    widths = [
        max(len(h), *(len(d[i]) for d in data)) if data else len(h) for i, h in enumerate(head)
    ]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(d, widths, strict=True)) for d in data]
    return "\n".join(lines)
