"""One owner for a run: a student's controls never write the class session.

A following student who touches a control breaks away and writes their own run; *Rejoin the
class* switches the tab back. Both run on viser's thread pool. Leaving and the write that follows
are one step (under the tab's routing lock), so a Rejoin pressed in parallel can never turn a
student's slider into a write on the class session: only the presenter writes it.
"""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import Any

import pytest

from wmr_lab.lab import registry
from wmr_lab.serve.live import Lab, Session

STUDENT_DEG = [-30.0 + k for k in range(10)]  # what the student's slider sends
PRESENTER_DEG = [10.0, 12.0, 14.0]  # what the presenter's slider sends


@pytest.fixture
def fast_switching() -> Any:
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # hand the GIL over as often as possible: races show up
    yield
    sys.setswitchinterval(old)


def _slide(session: Session, degrees: float) -> None:
    """What a slider's callback does when the student drags 'steer' to ``degrees``."""
    p = session.lesson.param("steer")
    handle = session.inputs["steer"]
    handle.value = degrees
    session._on_input(p, handle, SimpleNamespace(client_id=1))


def test_rejoin_flood_never_lets_a_student_write_the_class(
    fake_scene: Any, fast_switching: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    lesson = registry.get("icr")
    lab = Lab(lessons=[lesson])
    cs = lab.classroom["icr"]
    monkeypatch.setattr(Session, "draw", lambda self, now, slow=None: None)  # no scene work
    presenter = Session(lab, lesson, fake_scene())
    student = Session(lab, lesson, fake_scene())
    presenter._on_presenter(SimpleNamespace(target=SimpleNamespace(value="Present")))
    assert cs.presenter and presenter.is_presenter and student.following

    seen: set[float] = set()
    stop = threading.Event()
    errors: list[BaseException] = []

    def guarded(fn: Any) -> Any:
        def run() -> None:
            try:
                fn()
            except BaseException as exc:  # reported by the test, not lost in a thread
                errors.append(exc)
                stop.set()

        return run

    def slides(session: Session, degrees: Sequence[float]) -> Callable[[], None]:
        def run() -> None:
            k = 0
            while not stop.is_set():
                _slide(session, degrees[k % len(degrees)])
                k += 1

        return run

    def student_rejoins() -> None:
        while not stop.is_set():
            student._rejoin()

    def watch_class() -> None:
        while not stop.is_set():
            seen.add(round(math.degrees(cs.run.params["steer"]), 6))

    threads = [
        threading.Thread(target=guarded(f))
        for f in (
            slides(student, STUDENT_DEG),
            student_rejoins,
            slides(presenter, PRESENTER_DEG),
            watch_class,
        )
    ]
    for t in threads:
        t.start()
    stop.wait(2.0)
    stop.set()
    for t in threads:
        t.join(5.0)
    assert not errors, errors
    default_deg = round(math.degrees(lesson.param("steer").default), 6)
    assert seen, "the watcher saw nothing"
    wrong = seen - set(PRESENTER_DEG) - {default_deg}
    assert not wrong, f"the class session was written with the student's values {sorted(wrong)}"
    assert seen & set(PRESENTER_DEG), "the presenter's writes never reached the class session"
    # and the student's writes went to their own run
    assert round(math.degrees(student.own_run.params["steer"]), 6) in set(STUDENT_DEG)


@pytest.mark.parametrize(
    ("role", "presents"), [("student", False), ("local", True), ("instructor", True)]
)
def test_only_local_and_instructor_tabs_can_present(
    fake_scene: Any, role: str, presents: bool
) -> None:
    """A student's tab (network mode) gets no presenter buttons, and a crafted 'Present', 'Stop
    presenting' or 'Next' message from it changes nothing; a loopback or instructor tab has them."""
    lesson = registry.get("icr")
    lab = Lab(lessons=[lesson])
    cs = lab.classroom["icr"]
    rec = fake_scene()
    session = Session(lab, lesson, rec, role=role)
    assert any(name == "Presenter" for _, name in rec.adds) == presents
    before = (cs.presenter, cs.next_event.is_set())
    session._on_presenter(SimpleNamespace(target=SimpleNamespace(value="Present")))
    session._on_presenter(SimpleNamespace(target=SimpleNamespace(value="Next ▶")))
    assert session.is_presenter == presents
    assert ((cs.presenter, cs.next_event.is_set()) == before) == (not presents)


def test_restart_keeps_settings_and_plays_defaults_restore_and_pause(fake_scene: Any) -> None:
    """One meaning in the viewer, the API and Python: *Restart* keeps the parameters and the
    playback speed, t = 0, a fresh recording, playing; *Defaults* restores the factory
    parameters and 1×, t = 0, paused."""
    lesson = registry.get("icr")
    lab = Lab(lessons=[lesson])
    tab = Session(lab, lesson, fake_scene())
    run = tab.own_run
    run.set(steer=0.35, speed=1.4)
    run.set_speed(2.5)
    run.advance(1.0)
    run.pause()

    def press(which: str) -> None:
        tab._on_run_button(SimpleNamespace(target=SimpleNamespace(value=which)))

    press("Restart")
    assert run.t == 0.0 and run.playing and run.speed == 2.5
    assert run.params["steer"] == 0.35 and run.params["speed"] == 1.4
    assert len(run.history) == 1  # the trail starts again
    run.advance(0.5)
    press("Defaults")
    assert run.t == 0.0 and not run.playing and run.speed == 1.0
    assert run.params == lesson.defaults()
