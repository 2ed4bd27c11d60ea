"""Class sessions: the one session per lesson that the HTTP API, demos and the presenter drive.

Each browser tab has a private session (``live.Session``). Each lesson also has one
:class:`ClassSession`, a :class:`~wmr_lab.lab.runner.LessonRun` plus a caption and a presenter flag.
A tab shows the class session while it *follows* the class: always while presenter mode is on
(until its student breaks away, and again after "Rejoin"), or when its student ticks
"Follow the class". The sim loop steps every class session once per frame, so an HTTP change
shows in every following tab within a frame or two.

Pure: no viser, no fastapi.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

from wmr_lab.lab import registry
from wmr_lab.lab.lesson import Lesson
from wmr_lab.lab.runner import LIVE_RECORD_DT, LessonRun


class ClassSession:
    """The shared session of one lesson."""

    def __init__(self, lesson: Lesson) -> None:
        self.lesson = lesson
        # a class session starts paused: the instructor starts it
        self.run = LessonRun(lesson, record_dt=LIVE_RECORD_DT, max_records=4000, playing=False)
        self.caption = ""
        self.presenter = False
        self.next_event = threading.Event()
        self.demo_name: str | None = None
        self.version = 0  # bumped when caption or presenter change

    def set_caption(self, text: str) -> None:
        self.caption = str(text)
        self.version += 1
        self.run.mark_changed()

    def set_presenter(self, on: bool) -> None:
        self.presenter = bool(on)
        self.version += 1
        self.run.mark_changed()

    def next(self) -> None:
        """The presenter's "next": releases a demo waiting in ``wait_next``."""
        self.next_event.set()


class Classroom:
    """The class sessions of all lessons."""

    def __init__(self, lessons: Sequence[Lesson] | None = None) -> None:
        lessons = tuple(lessons if lessons is not None else registry.all_lessons())
        self.sessions = {lesson.id: ClassSession(lesson) for lesson in lessons}

    def __getitem__(self, lesson_id: str) -> ClassSession:
        return self.sessions[lesson_id]

    def __contains__(self, lesson_id: str) -> bool:
        return lesson_id in self.sessions

    def step_all(self, wall_dt: float) -> None:
        for cs in self.sessions.values():
            try:
                cs.run.advance_frame(wall_dt)
            except Exception:  # the run records its error and pauses itself
                pass

    def start_loop(self, hz: float = 60.0) -> None:
        """Step the class sessions in a thread (when no live lab's sim loop does it)."""
        self._stop = threading.Event()

        def loop() -> None:
            last = time.perf_counter()
            while not self._stop.wait(1.0 / hz):
                now = time.perf_counter()
                self.step_all(min(now - last, 0.1))
                last = now

        self._thread = threading.Thread(target=loop, name="wmr-lab-classroom", daemon=True)
        self._thread.start()

    def stop_loop(self) -> None:
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
            self._thread.join(timeout=1.0)
