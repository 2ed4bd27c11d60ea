"""HTTP routes on each lesson's class session, and on demos (mounted by ``web.create_app``).

All routes read or write the **class session** of a lesson (``wmr_lab.lab.classroom``): the one the
presenter and demos drive and that following tabs show. Parameters are SI units and radians.
Validation is all-or-none: a rejected request is a 422 whose ``detail`` names the parameter and
its range, and changes nothing. Only named validation failures are 4xx.
"""

from __future__ import annotations

import asyncio
import threading
from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Query
from fastapi.responses import PlainTextResponse, Response
from pydantic import BaseModel, ConfigDict, Field

from wmr_lab.lab import demo as demos
from wmr_lab.lab.classroom import Classroom, ClassSession
from wmr_lab.lab.lesson import ParamError
from wmr_lab.lab.runner import SimulationError
from wmr_lab.physics._validate import finite_or_none
from wmr_lab.physics.errors import BusyError, UnknownNameError

WAIT_POLL = 0.05  # s: how often a pending /next/wait looks for Next or a shutdown


class StrictBody(BaseModel):
    """A request body taken as written: a number is a JSON number (not true, not "2"), finite;
    a switch is true or false; an unknown field is an error, not ignored (a typo would
    otherwise fall back to the default silently)."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")


class SpeedBody(StrictBody):
    speed: float = Field(..., description="simulation speed factor, in (0, 100]")


class CaptionBody(StrictBody):
    text: str = Field("", max_length=2000)


class PresenterBody(StrictBody):
    on: bool


class AdvanceBody(StrictBody):
    seconds: float = Field(..., ge=0, le=60, description="simulated seconds to advance (≤ 60)")


class WaitBody(StrictBody):
    timeout: float = Field(20.0, ge=0, le=60)
    fresh: bool = Field(
        False, description="forget a Next pressed before this wait (a demo's first poll of a step)"
    )


class DemoRunner:
    """One demo thread per lesson at a time, on that lesson's class session."""

    def __init__(self) -> None:
        self.threads: dict[str, threading.Thread] = {}
        self.stops: dict[str, threading.Event] = {}
        self.status: dict[str, dict[str, Any]] = {}

    def start(self, name: str, module: Any, cs: ClassSession) -> None:
        lesson_id = module.LESSON
        old = self.threads.get(lesson_id)
        if old is not None and old.is_alive():
            raise BusyError(f"a demo is already running on lesson '{lesson_id}'")
        stop = threading.Event()
        driver = demos.RunDriver(cs.run, live=True, class_session=cs, stop_event=stop)
        demo = demos.Demo(driver, lesson_id)
        status: dict[str, Any] = {
            "name": name,
            "lesson": lesson_id,
            "state": "running",
            "error": None,
        }

        def target() -> None:
            cs.demo_name = name
            cs.set_presenter(True)
            try:
                module.run(demo)
                status["state"] = "finished"
            except demos.DemoStopped:
                status["state"] = "stopped"
            except Exception as exc:  # reported through the status route
                status["state"] = "failed"
                status["error"] = f"{type(exc).__name__}: {exc}"
            finally:
                cs.demo_name = None
                cs.run.pause()

        status["log"] = demo.log
        thread = threading.Thread(target=target, name=f"demo-{name}", daemon=True)
        self.threads[lesson_id] = thread
        self.stops[lesson_id] = stop
        self.status[name] = status
        thread.start()

    def stop(self, lesson_id: str) -> None:
        ev = self.stops.get(lesson_id)
        if ev is not None:
            ev.set()
        t = self.threads.get(lesson_id)
        if t is not None:
            t.join(timeout=2.0)

    def stop_all(self) -> None:
        for lesson_id in list(self.stops):
            self.stop(lesson_id)


def make_router(
    classroom: Classroom, runner: DemoRunner, shutting_down: threading.Event | None = None
) -> APIRouter:
    """The routes; ``shutting_down``, once set, makes pending long-polls answer 503."""
    router = APIRouter(prefix="/api")
    if shutting_down is None:
        shutting_down = threading.Event()

    def cs_of(lesson_id: str) -> ClassSession:
        if lesson_id not in classroom:
            known = ", ".join(classroom.sessions)
            raise HTTPException(404, f"no lesson {lesson_id!r}; known: {known}")
        return classroom[lesson_id]

    def state_of(cs: ClassSession) -> dict[str, Any]:
        run = cs.run
        with run.lock:
            return {
                "lesson": cs.lesson.id,
                "t": run.t,
                "playing": run.playing,
                "speed": run.speed,
                "error": run.error,
                "caption": cs.caption,
                "presenter": cs.presenter,
                "demo": cs.demo_name,
                "state": {k: finite_or_none(v) for k, v in run.state_dict().items()},
            }

    @router.get("/lessons/{lesson_id}/params")
    def get_params(lesson_id: str) -> dict[str, Any]:
        """The class session's parameters ``{name: value}`` (SI units, radians)."""
        return cs_of(lesson_id).run.params.as_dict()

    @router.patch("/lessons/{lesson_id}/params")
    def patch_params(lesson_id: str, updates: Annotated[dict[str, Any], Body()]) -> dict[str, Any]:
        """Apply all of the updates or none (422 naming the parameter and its range)."""
        cs = cs_of(lesson_id)
        try:
            return cs.run.set_params(updates).as_dict()
        except ParamError as exc:
            raise HTTPException(422, str(exc)) from None

    @router.get("/lessons/{lesson_id}/readouts")
    def get_readouts(lesson_id: str) -> dict[str, Any]:
        """The class session's readouts (``null`` where a quantity does not exist)."""
        try:
            values = cs_of(lesson_id).run.readouts()
        except SimulationError as exc:
            raise HTTPException(409, str(exc)) from None
        return {k: finite_or_none(v) for k, v in values.items()}

    @router.get("/lessons/{lesson_id}/state")
    def get_state(lesson_id: str) -> dict[str, Any]:
        """Time, play state, speed, caption, presenter flag and the physics state."""
        return state_of(cs_of(lesson_id))

    @router.post("/lessons/{lesson_id}/reset")
    def reset(lesson_id: str) -> dict[str, Any]:
        """**Defaults**: the factory parameters, 1× playback, t = 0, trails cleared, paused (the
        viewer's *Defaults* button)."""
        cs = cs_of(lesson_id)
        cs.run.reset()
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/restart")
    def restart(lesson_id: str) -> dict[str, Any]:
        """**Restart**: the same parameters and playback speed, t = 0, trails cleared, playing
        (the viewer's *Restart* button)."""
        cs = cs_of(lesson_id)
        try:
            cs.run.restart()
        except SimulationError as exc:  # the initial state itself is not valid
            raise HTTPException(409, str(exc)) from None
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/play")
    def play(lesson_id: str) -> dict[str, Any]:
        cs = cs_of(lesson_id)
        try:
            cs.run.play()
        except SimulationError as exc:
            raise HTTPException(409, str(exc)) from None
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/pause")
    def pause(lesson_id: str) -> dict[str, Any]:
        cs = cs_of(lesson_id)
        cs.run.pause()
        return state_of(cs)

    @router.put("/lessons/{lesson_id}/speed")
    def set_speed(lesson_id: str, body: SpeedBody) -> dict[str, Any]:
        cs = cs_of(lesson_id)
        try:
            cs.run.set_speed(body.speed)
        except ParamError as exc:
            raise HTTPException(422, str(exc)) from None
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/advance")
    def advance(lesson_id: str, body: AdvanceBody) -> dict[str, Any]:
        """Advance simulated time at once (headless stepping for scripts)."""
        cs = cs_of(lesson_id)
        try:
            cs.run.advance(body.seconds)
        except Exception as exc:  # SimulationError: the run is paused with its message
            raise HTTPException(409, str(exc)) from None
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/actions/{action}")
    def do_action(lesson_id: str, action: str) -> dict[str, Any]:
        """Press one of the lesson's buttons."""
        cs = cs_of(lesson_id)
        names = [a.name for a in cs.lesson.actions]
        if action not in names:
            raise HTTPException(
                404, f"lesson '{lesson_id}' has no action {action!r}; known: {names}"
            )
        try:
            cs.run.apply_action(action)
        except ParamError as exc:
            raise HTTPException(422, str(exc)) from None
        return state_of(cs)

    @router.get("/lessons/{lesson_id}/exercises")
    def list_exercises(lesson_id: str) -> list[dict[str, str]]:
        """The lesson's "try this" exercises: ``[{"id", "prompt"}]``."""
        return cs_of(lesson_id).run.exercises()

    @router.post("/lessons/{lesson_id}/exercises/{exercise_id}/check")
    def check_exercise(lesson_id: str, exercise_id: str) -> dict[str, Any]:
        """Judge the class session's run (its parameters and trajectory) against one exercise:
        ``{"passed": bool, "message": "Yes, because …" | "Not yet: … Hint: …"}``."""
        cs = cs_of(lesson_id)
        try:
            verdict = cs.run.check_exercise(exercise_id)
        except UnknownNameError as exc:
            raise HTTPException(404, str(exc)) from None
        except Exception as exc:  # a judge that breaks is the lab's fault: say so, go on
            raise HTTPException(500, f"checking {exercise_id!r} failed: {exc}") from None
        return {"id": exercise_id, "passed": bool(verdict.passed), "message": verdict.message}

    @router.get("/lessons/{lesson_id}/trajectory")
    def trajectory(lesson_id: str, format: str = Query("json", pattern="^(json|csv)$")) -> Response:
        """The recorded trajectory of the class session, as JSON or CSV."""
        run = cs_of(lesson_id).run
        if format == "csv":
            return PlainTextResponse(run.to_csv(), media_type="text/csv")
        return Response(run.to_json(), media_type="application/json")

    @router.get("/lessons/{lesson_id}/export")
    def export(lesson_id: str, seconds: float = Query(60.0, gt=0, le=60)) -> Response:
        """The class session's run (its last ``seconds``, at most 60, with its parameter
        changes) as one self-contained HTML file that replays it in any browser."""
        from wmr_lab.view import export as ex

        run = cs_of(lesson_id).run
        body = ex.export_run(run, seconds)
        return Response(
            body,
            media_type="text/html; charset=utf-8",
            headers={"Content-Disposition": f'attachment; filename="{lesson_id}-run.html"'},
        )

    @router.put("/lessons/{lesson_id}/caption")
    def set_caption(lesson_id: str, body: CaptionBody) -> dict[str, Any]:
        """The caption every following tab shows."""
        cs = cs_of(lesson_id)
        cs.set_caption(body.text)
        return state_of(cs)

    @router.put("/lessons/{lesson_id}/presenter")
    def set_presenter(lesson_id: str, body: PresenterBody) -> dict[str, Any]:
        """Presenter mode: every tab that has not broken away follows the class session."""
        cs = cs_of(lesson_id)
        cs.set_presenter(body.on)
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/next")
    def press_next(lesson_id: str) -> dict[str, Any]:
        """The presenter's "Next": releases a demo waiting for it."""
        cs = cs_of(lesson_id)
        cs.next()
        return state_of(cs)

    @router.post("/lessons/{lesson_id}/next/wait")
    async def wait_next(lesson_id: str, body: WaitBody) -> dict[str, bool]:
        """Wait (up to ``timeout`` s) for the presenter's "Next"; used by ``wmr-lab demo``.

        A lab shutting down answers a pending wait with 503 at once. (Async and polling: a
        waiting request holds no worker thread, so it can neither starve the other routes nor
        keep the process alive after the server stopped.)"""
        cs = cs_of(lesson_id)
        if body.fresh:  # a Next pressed while nobody waited does not skip this step
            cs.next_event.clear()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + body.timeout
        while True:
            if cs.next_event.is_set():
                cs.next_event.clear()
                return {"next": True}
            if shutting_down.is_set():
                raise HTTPException(503, "the lab is shutting down; no Next will come")
            left = deadline - loop.time()
            if left <= 0:
                return {"next": False}
            await asyncio.sleep(min(WAIT_POLL, left))

    @router.get("/demos")
    def list_demos() -> list[dict[str, Any]]:
        """Every registered demo (``lessons/demos/``) by name."""
        return [
            {
                "name": name,
                "lesson": m.LESSON,
                "title": getattr(m, "TITLE", name),
                "status": runner.status.get(name, {}).get("state", "idle"),
            }
            for name, m in demos.registered().items()
        ]

    def demo_of(name: str) -> Any:
        reg = demos.registered()
        if name not in reg:
            raise HTTPException(404, f"no demo {name!r}; known: {', '.join(reg)}")
        return reg[name]

    @router.get("/demos/{name}")
    def demo_status(name: str) -> dict[str, Any]:
        demo_of(name)
        st = runner.status.get(name, {"name": name, "state": "idle", "error": None, "log": []})
        return {k: (list(v) if k == "log" else v) for k, v in st.items()}

    @router.post("/demos/{name}/start")
    def start_demo(name: str) -> dict[str, Any]:
        """Run a registered demo on its lesson's class session (presenter mode on)."""
        module = demo_of(name)
        try:
            runner.start(name, module, cs_of(module.LESSON))
        except BusyError as exc:
            raise HTTPException(409, str(exc)) from None
        return demo_status(name)

    @router.post("/demos/{name}/step")
    def step_demo(name: str) -> dict[str, Any]:
        """Advance a demo waiting at ``wait_next`` (the presenter's "Next")."""
        module = demo_of(name)
        cs_of(module.LESSON).next()
        return demo_status(name)

    @router.post("/demos/{name}/stop")
    def stop_demo(name: str) -> dict[str, Any]:
        module = demo_of(name)
        runner.stop(module.LESSON)
        return demo_status(name)

    return router
