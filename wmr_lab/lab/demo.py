"""Lesson demos: small narrative scripts an instructor runs the same way every year.

A demo is a file ``lessons/demos/<name>.py`` (its registered name is the file name with ``_``
replaced by ``-``) that defines ``LESSON`` (a lesson id), ``TITLE`` and ``run(demo)``::

    LESSON = "icr"
    TITLE = "The ICR moves in as the steering grows"

    def run(demo):
        demo.caption("Watch the ICR move in as the steering grows")
        demo.set(steer=math.radians(10))
        demo.play(2.0)
        demo.ramp("steer", to=math.radians(35), seconds=4.0)
        demo.wait_next("Ask: where is the ICR at 90°?")

``demo`` is a :class:`Demo`. The same script runs three ways:

* ``wmr-lab demo FILE --headless``: against a private headless run, as fast as the CPU allows
  (``play`` advances simulated time at once, ``wait_next`` returns at once). The test suite
  runs every demo this way.
* ``wmr-lab demo FILE``: against a live lab over HTTP; the lesson's class session follows it and
  every following tab shows the captions; ``wait_next`` waits for the presenter's "Next".
* ``POST /api/demos/{name}/start``: the server runs it in a thread on the class session.

Parameters are SI units and radians, as everywhere in the API. Pure: no viser, no fastapi.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import json
import math
import pkgutil
import threading
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol

from wmr_lab.lab.runner import LessonRun


class DemoStopped(Exception):
    """Raised inside a demo when it is stopped from outside."""


class Driver(Protocol):
    def set(self, updates: dict[str, Any]) -> None: ...
    def get(self, name: str) -> Any: ...
    def caption(self, text: str) -> None: ...
    def play(self, seconds: float) -> None: ...
    def pause(self) -> None: ...
    def reset(self) -> None: ...
    def action(self, name: str) -> None: ...
    def readouts(self) -> dict[str, Any]: ...
    def wait_next(self, prompt: str) -> None: ...
    def ramp(self, name: str, start: float, end: float, seconds: float) -> None: ...


@dataclass
class Demo:
    """The narrative API a demo script's ``run(demo)`` receives."""

    driver: Any
    lesson_id: str
    log: list[str] = field(default_factory=list)

    def caption(self, text: str) -> None:
        """Show a caption in every tab that follows the class."""
        self.log.append(f"caption: {text}")
        self.driver.caption(text)

    def set(self, **params: Any) -> None:
        """Set parameters (all or none; radians for angles)."""
        self.log.append(f"set: {params}")
        self.driver.set(params)

    def ramp(self, name: str, to: float, seconds: float) -> None:
        """Move one parameter linearly to ``to`` over ``seconds`` of simulated time, playing."""
        if not (math.isfinite(seconds) and seconds > 0):
            raise ValueError(f"ramp seconds must be > 0; got {seconds!r}")
        start = float(self.driver.get(name))
        self.log.append(f"ramp: {name} {start:g} -> {to:g} over {seconds:g} s")
        self.driver.ramp(name, start, float(to), float(seconds))

    def play(self, seconds: float) -> None:
        """Run the simulation for ``seconds`` of simulated time, then pause."""
        self.log.append(f"play: {seconds:g} s")
        self.driver.play(float(seconds))

    def pause(self) -> None:
        self.log.append("pause")
        self.driver.pause()

    def reset(self) -> None:
        self.log.append("reset")
        self.driver.reset()

    def action(self, name: str) -> None:
        """Press one of the lesson's buttons."""
        self.log.append(f"action: {name}")
        self.driver.action(name)

    def readouts(self) -> dict[str, Any]:
        return self.driver.readouts()

    def wait_next(self, prompt: str = "") -> None:
        """Wait for the presenter's "Next" (returns at once when headless)."""
        if prompt:
            self.caption(prompt)
        self.log.append("wait_next")
        self.driver.wait_next(prompt)


# --- drivers -------------------------------------------------------------------------------


class RunDriver:
    """Drives a :class:`LessonRun` in-process.

    ``live=False``: simulated time advances at once (headless). ``live=True``: the run plays in
    the lab's sim loop and the driver waits in wall time (scaled by the run's speed); ``wait_next``
    waits on ``next_event``; ``stop_event`` aborts the demo with :class:`DemoStopped`.
    """

    RAMP_HZ = 30.0

    def __init__(
        self,
        run: LessonRun,
        *,
        live: bool = False,
        class_session: Any = None,
        stop_event: threading.Event | None = None,
    ) -> None:
        self.run = run
        self.live = live
        self.cs = class_session
        self.stop_event = stop_event or threading.Event()
        self.captions: list[str] = []

    def _check(self) -> None:
        if self.stop_event.is_set():
            raise DemoStopped()

    def _sleep(self, wall: float) -> None:
        if self.stop_event.wait(max(wall, 0.0)):
            raise DemoStopped()

    def set(self, updates: dict[str, Any]) -> None:
        self._check()
        self.run.set_params(updates)

    def get(self, name: str) -> Any:
        return self.run.get(name)

    def caption(self, text: str) -> None:
        self._check()
        self.captions.append(text)
        if self.cs is not None:
            self.cs.set_caption(text)

    def play(self, seconds: float) -> None:
        self._check()
        if not self.live:
            self.run.advance(seconds)
            return
        t_end = self.run.t + seconds
        if not self.run.error:  # a run paused by an error stays paused: the loop ends at once
            self.run.play()
        while self.run.t < t_end - 1e-9 and not self.run.error:
            self._sleep(min(0.05, (t_end - self.run.t) / max(self.run.speed, 1e-3)))
        self.run.pause()

    def pause(self) -> None:
        self._check()
        self.run.pause()

    def reset(self) -> None:
        self._check()
        with self.run.lock:
            self.run.reset()
            self.run.pause()

    def action(self, name: str) -> None:
        self._check()
        self.run.apply_action(name)

    def readouts(self) -> dict[str, Any]:
        return self.run.readouts()

    def wait_next(self, prompt: str) -> None:
        self._check()
        if not self.live or self.cs is None:
            return
        self.cs.next_event.clear()
        while not self.cs.next_event.wait(0.05):
            self._check()

    def ramp(self, name: str, start: float, end: float, seconds: float) -> None:
        self._check()
        lesson_dt = self.run.lesson.dt
        if not self.live:
            n = max(1, round(seconds / max(lesson_dt, 1.0 / self.RAMP_HZ)))
            for k in range(1, n + 1):
                self.run.set_params({name: start + (end - start) * k / n})
                self.run.advance(seconds / n)
            return
        t0 = self.run.t
        if not self.run.error:
            self.run.play()
        while True:
            frac = min(1.0, (self.run.t - t0) / seconds)
            self.run.set_params({name: start + (end - start) * frac})
            if frac >= 1.0 or self.run.error:
                break
            self._sleep(1.0 / self.RAMP_HZ)
        self.run.pause()


class HttpDriver:
    """Drives a live lab's class session over its HTTP API (``wmr-lab demo FILE``)."""

    def __init__(self, base_url: str, lesson_id: str, token: str | None = None) -> None:
        self.base = base_url.rstrip("/")
        self.lesson = lesson_id
        self.token = token

    def _call(self, method: str, path: str, body: Any = None, timeout: float = 10.0) -> Any:
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(f"{self.base}{path}", data=data, method=method)
        req.add_header("Content-Type", "application/json")
        if self.token:
            req.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(req, timeout=timeout) as res:
                raw = res.read()
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode(errors="replace")
            raise ValueError(f"{method} {path}: HTTP {exc.code}: {detail}") from None
        return json.loads(raw) if raw else None

    def _l(self, suffix: str) -> str:
        return f"/api/lessons/{self.lesson}{suffix}"

    def set(self, updates: dict[str, Any]) -> None:
        self._call("PATCH", self._l("/params"), updates)

    def get(self, name: str) -> Any:
        return self._call("GET", self._l("/params"))[name]

    def caption(self, text: str) -> None:
        self._call("PUT", self._l("/caption"), {"text": text})

    def _state(self) -> dict[str, Any]:
        return self._call("GET", self._l("/state"))

    def play(self, seconds: float) -> None:
        t_end = self._state()["t"] + seconds
        self._call("POST", self._l("/play"))
        while True:
            st = self._state()
            if st["t"] >= t_end - 1e-9 or st["error"]:
                break
            time.sleep(min(0.05, (t_end - st["t"]) / max(st["speed"], 1e-3)))
        self._call("POST", self._l("/pause"))

    def pause(self) -> None:
        self._call("POST", self._l("/pause"))

    def reset(self) -> None:
        self._call("POST", self._l("/reset"))

    def action(self, name: str) -> None:
        self._call("POST", self._l(f"/actions/{name}"))

    def readouts(self) -> dict[str, Any]:
        return self._call("GET", self._l("/readouts"))

    def wait_next(self, prompt: str) -> None:
        body = {"timeout": 20.0, "fresh": True}  # as the in-process wait: a stale Next is dropped
        while not self._call("POST", self._l("/next/wait"), body, timeout=30.0)["next"]:
            body = {"timeout": 20.0, "fresh": False}  # the same step: keep what came meanwhile

    def ramp(self, name: str, start: float, end: float, seconds: float) -> None:
        t0 = self._state()["t"]
        self._call("POST", self._l("/play"))
        while True:
            st = self._state()
            frac = min(1.0, (st["t"] - t0) / seconds)
            self._call("PATCH", self._l("/params"), {name: start + (end - start) * frac})
            if frac >= 1.0 or st["error"]:
                break
            time.sleep(1.0 / 30.0)
        self._call("POST", self._l("/pause"))


# --- registry ------------------------------------------------------------------------------


def _check_module(module: ModuleType, where: str) -> ModuleType:
    for attr in ("LESSON", "run"):
        if not hasattr(module, attr):
            raise ValueError(f"demo {where} defines no {attr}")
    return module


@functools.cache
def registered() -> dict[str, ModuleType]:
    """Every demo in ``lessons/demos/``, by registered name."""
    import lessons.demos as pkg

    found: dict[str, ModuleType] = {}
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"lessons.demos.{info.name}")
        found[info.name.replace("_", "-")] = _check_module(module, info.name)
    return dict(sorted(found.items()))


def load_file(path: str | Path) -> ModuleType:
    """Load a demo from a file given on the command line (never from a request)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no demo file {str(path)!r}")
    spec = importlib.util.spec_from_file_location(f"wmr_demo_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise ValueError(f"cannot load demo {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return _check_module(module, str(path))


def run_headless(module: ModuleType) -> tuple[LessonRun, Demo]:
    """Run a demo against a private headless run; returns the run and the demo's log."""
    run = LessonRun(module.LESSON, playing=False)
    demo = Demo(RunDriver(run, live=False), module.LESSON)
    module.run(demo)
    return run, demo
