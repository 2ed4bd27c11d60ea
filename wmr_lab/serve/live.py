"""The live lab: one viser server per lesson, one session per browser tab, one sim loop.

viser 1.1.1 gives the server no public way to read a page's URL, so each lesson runs its own
``ViserServer``, on 127.0.0.1 at an OS-assigned port that is never announced: browsers reach it
through the relay on the lab's one port (``/lessons/{id}/``, :mod:`wmr_lab.serve.relay`), and
the door (:mod:`wmr_lab.serve.door`) refuses every other connection. Each tab that connects
gets a :class:`Session`: its own :class:`~wmr_lab.lab.runner.LessonRun` (parameters, state,
history), its own GUI (``client.gui``) and scene (``client.scene``), so two students never fight
over a slider. One sim thread steps every session at the lesson's fixed dt (independent of the
frame rate, capped catch-up) and, per frame and per tab, applies the lesson's ``draw`` and the
readouts inside ``client.atomic()`` and flushes.

This is wiring: it is the only module besides ``view`` helpers that touches viser objects.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import logging
import secrets
import socket
import threading
import time
import warnings
import weakref
from collections.abc import Sequence
from typing import Any

from wmr_lab import view as v
from wmr_lab.lab import registry
from wmr_lab.lab.classroom import Classroom
from wmr_lab.lab.lesson import Lesson, Param, Task
from wmr_lab.lab.runner import LIVE_RECORD_DT, LessonRun
from wmr_lab.physics.errors import LabError, ParamError, SimulationError
from wmr_lab.serve import door
from wmr_lab.serve.camera import BroadcastCamera, FollowCamera
from wmr_lab.serve.lane import batched_wakes
from wmr_lab.serve.text import caption_markdown, plain_text
from wmr_lab.view.context import ViewContext

log = logging.getLogger("wmr_lab.serve.live")

FRAME_HZ = 60.0
READOUT_HZ = 15.0  # readouts and charts (the "slow frames")
SLOW_PERIOD = 1.0 / READOUT_HZ
SWITCH_INTERVAL = 0.0005  # s, see Lab.start
MAX_STRIDE = 4  # a busy lab draws each tab at no less than FRAME_HZ / MAX_STRIDE
BUSY_HIGH = 0.85  # fraction of the frame period: above it, draw tabs less often
BUSY_LOW = 0.75  # below it (predicted at the faster rate), draw them more often again
BUSY_SMOOTHING = 0.05  # weight of one tick in the stride control's running costs (~1/3 s)
CALM_TICKS = 30  # ticks the faster rate must be predicted to fit before the stride falls
PRESENTER_ROLES = frozenset({"local", "instructor"})
CLASS_HZ = 30.0  # frames a second of the followers' broadcast scene (one draw for all of them)  # the tabs that get Present / Stop / Next


class PortInUseError(OSError):
    def __init__(self, port: int, what: str, option: str) -> None:
        super().__init__(f"port {port} ({what}) is already in use; choose another with {option}")
        self.port = port


def address_is_local(host: str) -> bool:
    """True when ``host`` can be bound on this machine at all (any free port)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind((host, 0))
    except OSError:
        return False
    return True


def port_is_free(host: str, port: int) -> bool:
    """True when ``host:port`` can be bound now (as the servers will bind it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _shown(x: float) -> float:
    """A number as a slider shows it: without float noise (29.999999999… is 30)."""
    return float(f"{float(x):.10g}")


def _slider_value(param: Param, value: Any) -> float:
    """The value the slider shows (degrees for angles), without float noise."""
    return _shown(float(value) * param.display_scale)


class Session:
    """One browser tab's private lesson session."""

    alive: weakref.WeakSet[Session] = weakref.WeakSet()  # every Session not yet freed (leak checks)

    def __init__(
        self, lab: Lab, lesson: Lesson, client: Any, role: str = "local", direct: bool = False
    ) -> None:
        self.lab = lab
        self.direct = direct  # its messages go down the relay's direct lane (serve/lane.py)
        self.lesson = lesson
        self.client = client
        self.role = role  # "local" (loopback), "student" or "instructor" (network mode)
        self.can_present = role in PRESENTER_ROLES
        self.own_run = LessonRun(lesson, record_dt=LIVE_RECORD_DT, max_records=4000)
        self.cs = lab.classroom[lesson.id]
        self.broke_away = False  # left the class while presenter mode is on
        self.follow_pick = False  # the student ticked "Follow the class"
        self.is_presenter = False  # this tab drives the class session
        self._shown: LessonRun | None = None
        self._shown_params: Any = None
        self._cs_version = -1
        self._draw_lock = threading.Lock()
        # Which run this tab writes (own or class) changes only under this lock, and a control's
        # write happens under it too: leaving the class and the write that follows are one step.
        self._route = threading.RLock()
        self._tasks_running: set[str] = set()
        self._syncing = False
        self._drawn_version = -1
        self._last_readout_time = 0.0
        self._last_readout_text = ""
        self._status_text = ""
        self.retired = False  # its page was cleared for a move to the class server: no more frames
        self._draw_error_logged = False
        self.frames = 0
        self.last_frame = 0.0  # perf_counter time of this tab's last frame from the sim loop
        # the sim loop's last turn of this tab, for the stride control (see TickCost)
        self.step_s = 0.0  # s spent stepping its run
        self.turn_slow = False  # that turn sent readouts and charts too
        self._slow_due = False  # readouts and charts owed after a scene-only draw
        self.inputs: dict[str, Any] = {}
        self._build()
        Session.alive.add(self)

    # --- which session this tab shows ---------------------------------------------------
    @property
    def following(self) -> bool:
        """True while this tab shows (and, as presenter, drives) the class session."""
        if self.is_presenter:
            return True
        return (self.cs.presenter and not self.broke_away) or self.follow_pick

    @property
    def run(self) -> LessonRun:
        return self.cs.run if self.following else self.own_run

    @contextlib.contextmanager
    def _writing(self) -> Any:
        """The run a control of this tab writes: a following student first breaks away (with
        the class's current state), and no *Rejoin* can switch the tab until the write is done."""
        with self._route:
            self._leave_class()
            yield self.run

    def _leave_class(self) -> None:
        """A following student touched a control: break away with the class's current state."""
        if self.following and not self.is_presenter:
            self.own_run.adopt(self.cs.run)
            if self.cs.presenter:
                self.broke_away = True
            self.follow_pick = False
            self._syncing = True
            try:
                self.follow_box.value = False
            finally:
                self._syncing = False
            self.client.add_notification(
                "You left the class session",
                "You are exploring on your own now; press Rejoin to follow the class again.",
                auto_close_seconds=5.0,
            )

    # --- GUI --------------------------------------------------------------------------
    def _build(self) -> None:
        client, lesson = self.client, self.lesson
        gui = client.gui
        gui.configure_theme(show_share_button=False, control_width="large", show_logo=False)
        _light_scene(client.scene)
        # without the environment map, vertical faces go nearly black: a shared fill light
        client.scene.add_light_hemisphere(
            "/fill_light", sky_color=(255, 255, 255), ground_color=(120, 120, 130)
        )
        try:
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = lesson.camera[0]
            client.camera.look_at = lesson.camera[1]
        except Exception:  # camera may not be ready on very old clients; harmless
            log.debug("camera not set", exc_info=True)

        # the panel's header already shows the title (the server's label): no second copy
        with gui.add_folder("Other lessons", expand_by_default=False):
            gui.add_markdown(self.lab.picker_markdown(lesson.id))
        self.caption_md = gui.add_markdown("", visible=False)
        self.status = gui.add_markdown("")
        row = gui.add_button_group("Run", ("Pause", "Play", "Restart", "Defaults"))

        async def on_run(event: Any) -> None:
            # on viser's event loop, in the order the clicks arrived: a plain callback goes to
            # a thread pool, where a Play clicked before Defaults could run after it
            self._on_run_button(event)

        row.on_click(on_run)
        # the chart that carries the lesson, and its equation, at the top: always on screen
        main_box = _main_plot_panel(gui, lesson)
        tabs = gui.add_tab_group()
        controls = tabs.add_tab("Controls", icon=None)
        text_tab = tabs.add_tab("Lesson")
        with text_tab:
            gui.add_markdown(lesson.text)
        with controls:
            self._build_exercises(gui)
            self.free_camera = gui.add_checkbox(
                "Free camera",
                initial_value=False,
                hint="Off: the camera follows the robot. On: orbit and pan as you like.",
            )
            self.speed = gui.add_slider(
                "Playback speed (×)",
                min=0.1,
                max=5.0,
                step=0.1,
                initial_value=1.0,
                hint="How fast simulated time runs: slow motion below 1, fast-forward above",
            )

            async def on_speed(event: Any) -> None:  # in order with the run buttons
                self._on_speed(event)

            self.speed.on_update(on_speed)
            with gui.add_folder("Parameters"):
                for p in lesson.params:
                    self.inputs[p.name] = self._add_input(gui, p)
            if lesson.actions or lesson.tasks:
                with gui.add_folder("Actions"):
                    for a in lesson.actions:
                        b = gui.add_button(a.label, hint=a.hint or None)
                        b.on_click(lambda _e, name=a.name: self._on_action(name))
                    for task in lesson.tasks:
                        b = gui.add_button(task.label, hint=task.hint or None)
                        md = gui.add_markdown("", visible=False)
                        b.on_click(lambda _e, task=task, md=md: self._on_task(task, md))
            with gui.add_folder("Readouts"):
                self.readout_md = gui.add_markdown("")
            download = gui.add_button(
                "Download this run",
                hint="One HTML file that replays your last 60 s in any browser, no server needed",
            )
            download.on_click(lambda _e: self._download())
            with gui.add_folder("Class"):
                self.follow_box = gui.add_checkbox(
                    "Follow the class",
                    initial_value=False,
                    hint="Show the class session the instructor drives",
                )
                self.follow_box.on_update(self._on_follow)
                rejoin = gui.add_button("Rejoin the class")
                rejoin.on_click(lambda _e: self._rejoin())
                if self.can_present:  # never for a student
                    present = gui.add_button_group(
                        "Presenter", ("Present", "Stop presenting", "Next ▶")
                    )
                    present.on_click(self._on_presenter)
            self.view = ViewContext(
                scene=v.QuietScene(client.scene),
                gui=gui,
                client=client,
                main_plot=lesson.main_plot,
                main_box=main_box,
            )
            self.ground = v.add_ground(self.view.scene, visible=lesson.ground)
            self.handles = (
                lesson.build(self.view, self.run.params) if lesson.build is not None else None
            )
        self.equation_md = _add_equation(gui, main_box)
        self.camera = FollowCamera(client.camera)
        self._camera_started = False
        self._follow_due = 0.0  # perf_counter time of the follow's next step
        self._update_status()

    def _build_exercises(self, gui: Any) -> None:
        """The current exercise next to the controls: its prompt, ◀ / Check / ▶ and the verdict."""
        self._exercise = 0
        exercises = self.lesson.exercises
        self.exercise_md = gui.add_markdown(self._exercise_text(), visible=bool(exercises))
        self.exercise_row = gui.add_button_group(
            "Try this", ("◀", "Check", "▶"), visible=bool(exercises)
        )
        self.exercise_row.on_click(self._on_exercise_button)
        self.verdict_md = gui.add_markdown("", visible=False)

    def _exercise_text(self) -> str:
        exercises = self.lesson.exercises
        if not exercises:
            return ""
        e = exercises[self._exercise]
        return f"**Try this ({self._exercise + 1}/{len(exercises)}):** {plain_text(e.prompt)}"

    def _on_exercise_button(self, event: Any) -> None:
        which = event.target.value
        n = len(self.lesson.exercises)
        if not n:
            return
        if which == "Check":
            self.check_current_exercise()
            return
        self._exercise = (self._exercise + (1 if which == "▶" else -1)) % n
        self.exercise_md.content = self._exercise_text()
        self.verdict_md.visible = False

    def check_current_exercise(self) -> Any:
        """Judge this tab's run against the exercise shown, and show the verdict."""
        exercise = self.lesson.exercises[self._exercise]
        try:
            verdict = self.run.check_exercise(exercise.id)
        except Exception as exc:  # a judge that fails says so; the tab goes on
            log.error("exercise %s failed in lesson %s: %r", exercise.id, self.lesson.id, exc)
            self.verdict_md.content = f"**Could not check:** {type(exc).__name__}: {exc}"
            self.verdict_md.visible = True
            return None
        mark = "✅" if verdict.passed else "⏳"
        self.verdict_md.content = f"{mark} {plain_text(verdict.message)}"
        self.verdict_md.visible = True
        return verdict

    def _add_input(self, gui: Any, p: Param) -> Any:
        label = f"{p.label} ({p.shown_unit})" if p.shown_unit else p.label
        hint = p.hint or None
        if p.kind == "choice":
            h = gui.add_dropdown(label, options=p.choices, initial_value=p.default, hint=hint)
        elif p.kind == "bool":
            h = gui.add_checkbox(label, initial_value=bool(p.default), hint=hint)
        else:
            s = p.display_scale
            h = gui.add_slider(
                label,
                min=_shown(p.min * s),  # 60, not 59.99999999999999
                max=_shown(p.max * s),
                step=_shown(p.step * s),
                initial_value=_slider_value(p, p.default),
                hint=hint,
            )

        async def on_update(event: Any, p: Param = p, h: Any = h) -> None:
            # a coroutine: viser runs it on its event loop as the message arrives, so the
            # change is drawn and sent from that one thread (a plain callback would wait for a
            # pool thread, and the send for the loop thread: two hand-overs of the GIL)
            self._on_input(p, h, event)

        h.on_update(on_update)
        return h

    def _on_input(self, p: Param, handle: Any, event: Any) -> None:
        if self._syncing or getattr(event, "client_id", 0) is None:
            return
        value = handle.value
        if p.kind == "float":
            value = float(value) / p.display_scale
        try:
            with self._writing() as run:
                params = run.set_params({p.name: value})
        except ParamError as exc:
            self.client.add_notification(
                "Value rejected", str(exc), color="red", auto_close_seconds=6.0
            )
            self._sync_inputs()
            return
        self._shown_params = params
        # the scene goes on the wire now, not next tick; readouts and charts follow on the
        # next tick, so they do not delay it
        self.draw(time.perf_counter(), slow=False)
        self._slow_due = True

    def _sync_inputs(self) -> None:
        """Make every input show the session's parameters (after reset, rejection or a demo)."""
        self._syncing = True
        try:
            params = self.run.params
            for p in self.lesson.params:
                h = self.inputs[p.name]
                value = params[p.name]
                if p.kind == "float":
                    shown = _slider_value(p, value)
                    if abs(float(h.value) - shown) <= 1e-9 * max(1.0, abs(shown)):
                        continue
                    h.value = shown
                elif h.value != value:
                    h.value = value
        finally:
            self._syncing = False

    def _on_follow(self, event: Any) -> None:
        if self._syncing or getattr(event, "client_id", 0) is None:
            return
        if self.follow_box.value:
            self._rejoin()
        else:
            with self._route:
                self._leave_class()

    def _rejoin(self) -> None:
        if self.role == "student" and self.lab.rejoin_class_view(self):
            return  # the relay moves this tab to the broadcast class server
        with self._route:
            self.broke_away = False
            self.follow_pick = True
            self._syncing = True
            try:
                self.follow_box.value = True
            finally:
                self._syncing = False

    def _on_presenter(self, event: Any) -> None:
        if not self.can_present:  # a message crafted by a student's browser
            return
        which = event.target.value
        with self._route:
            if which == "Present":
                if not self.is_presenter:
                    self.cs.run.adopt(self.own_run)
                self.is_presenter = True
                self.cs.set_presenter(True)
            elif which == "Stop presenting":
                if self.is_presenter:
                    self.own_run.adopt(self.cs.run)
                self.is_presenter = False
                self.cs.set_presenter(False)
            else:
                self.cs.next()

    def _on_run_button(self, event: Any) -> None:
        which = event.target.value
        with self._writing() as run:
            if which == "Pause":
                run.pause()
            elif which == "Play":
                try:
                    run.play()
                except SimulationError as exc:
                    self.client.add_notification("Paused after an error", str(exc), color="red")
            elif which == "Restart":
                run.restart()
            elif which == "Defaults":
                run.reset()
        if which == "Defaults":
            self._syncing = True
            try:
                self.speed.value = 1.0
            finally:
                self._syncing = False
            self._sync_inputs()
        self._update_status()

    def _on_speed(self, event: Any) -> None:
        if self._syncing or getattr(event, "client_id", 0) is None:
            return
        try:
            with self._writing() as run:
                run.set_speed(float(self.speed.value))
        except ParamError as exc:
            self.client.add_notification("Speed rejected", str(exc), color="red")

    def _on_action(self, name: str) -> None:
        try:
            with self._writing() as run:
                run.apply_action(name)
        except LabError as exc:
            self.client.add_notification("Action failed", str(exc), color="red")
        self._sync_inputs()

    def _lab_is_busy(self, what: str) -> bool:
        """Take one of the lab's HEAVY_JOBS slots, or tell the student it is busy (True)."""
        if self.lab.heavy.acquire(blocking=False):
            return False
        self.client.add_notification(
            what,
            "The lab is busy with other tabs' downloads and reproductions; try again in a "
            "few seconds.",
            auto_close_seconds=5.0,
        )
        return True

    def _on_task(self, task: Task, md: Any) -> None:
        """Long work (a reproduction) on a thread of its own, its progress shown in the tab."""
        if task.name in self._tasks_running:
            self.client.add_notification(task.label, "Already running; please wait.")
            return
        if self._lab_is_busy(task.label):
            return
        self._tasks_running.add(task.name)
        params = self.run.params
        md.visible = True
        md.content = f"*{task.label}: starting…*"

        def progress(fraction: float, text: str) -> None:
            md.content = f"*{task.label}: {100 * fraction:.0f} % · {text}*"

        def work() -> None:
            try:
                md.content = task.run(params, progress)
            except Exception as exc:  # reported in the tab; the lab goes on
                log.exception("task %s failed in lesson %s", task.name, self.lesson.id)
                md.content = f"**{task.label} failed:** {type(exc).__name__}: {exc}"
            finally:
                self._tasks_running.discard(task.name)
                self.lab.heavy.release()

        threading.Thread(target=work, name=f"task-{task.name}", daemon=True).start()

    def _download(self) -> None:
        """This tab's run (its last 60 s, with its parameter changes) as one HTML file."""
        if "download" in self._tasks_running:
            self.client.add_notification("Download this run", "Already preparing it; please wait.")
            return
        if self._lab_is_busy("Download this run"):
            return
        self._tasks_running.add("download")
        run = self.run

        def work() -> None:
            from wmr_lab.view import export

            try:
                page = export.export_run(run, min(60.0, max(run.t, 1.0 / export.EXPORT_HZ)))
                self.client.send_file_download(f"{self.lesson.id}-run.html", page.encode())
            except Exception as exc:  # reported in the tab; the lab goes on
                log.exception("export failed in lesson %s", self.lesson.id)
                self.client.add_notification("Download failed", str(exc), color="red")
            finally:
                self._tasks_running.discard("download")
                self.lab.heavy.release()

        threading.Thread(target=work, name="export", daemon=True).start()

    def _update_status(self) -> None:
        run = self.run
        if run.error:
            text = f"**Paused: {run.error}**"
        else:
            mode = "running" if run.playing else "paused"
            text = f"{'▶' if run.playing else '‖'} {mode} · t = {run.t:.2f} s · {run.speed:g}×"
            if self.is_presenter:
                text += " · presenting to the class"
            elif self.following:
                text += " · following the class"
        if text != self._status_text:
            self._status_text = text
            self.status.content = text

    # --- per frame --------------------------------------------------------------------
    def frame(self, wall_dt: float, now: float) -> None:
        if self.retired:
            return
        run = self.run
        self.step_s, self.turn_slow = 0.0, False
        if run is self.own_run:  # the class run is stepped once by the classroom
            t0 = time.perf_counter()
            try:
                run.advance_frame(wall_dt)
            except SimulationError:
                pass  # run.error is set and the run paused; shown below
            self.step_s = time.perf_counter() - t0
        if run is not self._shown:
            self._shown = run
            self._drawn_version = -1
        if run.params is not self._shown_params:
            self._shown_params = run.params
            self._sync_inputs()
        if self.cs.version != self._cs_version:
            self._cs_version = self.cs.version
            self.caption_md.content = caption_markdown(self.cs.caption)  # plain text, never HTML
            self._drawn_version = -1
        show_caption = bool(self.following and self.cs.caption)
        if self.caption_md.visible != show_caption:
            self.caption_md.visible = show_caption
        if self._slow_due:
            self._slow_due = False
            self.turn_slow = self.draw(now, slow=True)
            return
        if (
            run.version == self._drawn_version
            and now - self._last_readout_time < 0.5
            and not (self.view.plots_waiting and now - self._last_readout_time >= SLOW_PERIOD)
        ):
            if self.lesson.follow is not None:  # nothing to draw; the camera may still glide
                with self._draw_lock:  # (a move is one window by itself: see move_camera)
                    self._follow(now)
            return
        self.turn_slow = self.draw(now)

    def _follow(self, now: float) -> None:
        """Keep the lesson's followed node centred, unless the student chose the free camera.

        Called with the draw lock held; on a drawn frame inside the tab's atomic block, after
        the lesson's draw: the camera follows the pose just drawn, and its messages ride in
        that frame's window instead of a window of their own."""
        if self.lesson.follow is None or now < self._follow_due:
            return  # the camera moves at most HZ times a second: nothing to work out before
        self._follow_due = now + self.camera.period - 1e-6  # (as FollowCamera.update)
        target = self.view.scene.world_position(self.lesson.follow)
        if target is None:
            return
        v.recentre_ground(self.ground, target)  # the floor stays under a robot that drives far
        if self.free_camera.value:
            return
        if not self._camera_started:
            self._camera_started = True
            self.camera.jump(target)
            return
        self.camera.update(target, now)

    def draw(self, now: float, slow: bool | None = None) -> bool:
        """Send this tab one frame: the lesson's draw, and on slow frames readouts and charts.

        Called by the sim loop every frame, and at once from a slider callback so a change is
        on the wire without waiting for the next tick (serialised by the draw lock). ``slow``:
        None = readouts and charts at READOUT_HZ, True = now, False = not in this frame.
        Returns True when this frame was a slow one.
        """
        run = self.run
        with self._draw_lock:
            if self.retired:
                return False
            with run.lock:
                state, params, version = run.state, run.params, run.version
                show = now - self._last_readout_time >= SLOW_PERIOD if slow is None else slow
                try:
                    readouts = run.lesson.readouts(state, params) if show else None
                except Exception as exc:  # a broken readout must not freeze this tab silently
                    # no exc_info: a kept traceback would keep this tab's session alive
                    log.error("readouts failed in lesson %s: %r", self.lesson.id, exc)
                    run.fail(f"the readouts failed ({type(exc).__name__}: {exc})")
                    readouts = {}
            with self.client.atomic():
                self.view.slow_frame = show
                if self.lesson.draw is not None and self.handles is not None:
                    try:
                        self.lesson.draw(self.view, self.handles, state, params, run.history)
                    except Exception as exc:  # a broken view must not take the loop down
                        if _transport_glitch(exc):  # viser's buffer, not the lesson: next frame
                            log.debug("viser's message buffer raced: %r", exc)
                        elif run is self.own_run:
                            log.error("draw failed in lesson %s: %r", self.lesson.id, exc)
                            run.fail(f"drawing failed ({type(exc).__name__}: {exc})")
                        elif not self._draw_error_logged:  # one tab's view: the class goes on
                            self._draw_error_logged = True
                            log.error(
                                "draw failed in lesson %s (a class tab): %r", self.lesson.id, exc
                            )
                if show:
                    self.view.send_plots()  # data set on fast frames since the last slow one
                if readouts is not None:
                    self._last_readout_time = now
                    self._show_readouts(readouts)
                    show_equation(self.lesson, self.equation_md, state, params)
                    self._update_status()
                self._follow(now)
            if not self.direct:  # (the lane sends as the atomic block ends)
                self.client.flush()
            self._drawn_version = version
            self.frames += 1
        return show

    def _show_readouts(self, readouts: dict[str, Any]) -> None:
        text = readout_table(self.lesson, readouts)
        if text != self._last_readout_text:
            self._last_readout_text = text
            self.readout_md.content = text


HEAVY_JOBS = 2  # downloads and reproductions running at once, lab-wide
MAIN_PANEL_HEIGHT = 390  # px: the main plot's panel when floating (docked, it is half the column)


def _main_plot_panel(gui: Any, lesson: Lesson) -> Any:
    """Dock the panel as a sidebar on the right (the canvas is then exactly the visible part)
    and, above it, a panel of its own for the lesson's main plot: the controls scroll under it
    and the plot stays on screen. Returns the container for the plot (None without one)."""
    gui.main_panel.dock_right()
    if not lesson.main_plot:
        return None
    panel = gui.add_panel()
    box = panel.add_tab("Main plot")
    panel.dock_above(gui.main_panel)
    panel.set_height(MAIN_PANEL_HEIGHT)
    return box


def _add_equation(gui: Any, main_box: Any) -> Any:
    """The markdown that shows the lesson's equation with live numbers (above the main plot)."""
    if main_box is None:
        return gui.add_markdown("", visible=False, order=-1.0)
    with main_box:  # above the plot: the panel is half the column, and the legend can scroll
        return gui.add_markdown("", visible=False, order=-1.0)


@functools.lru_cache(maxsize=256)
def _equation_markdown(text: str) -> str:
    """:func:`plain_text` of an equation: the same few texts come back 15 times a second in
    every tab (most equations change only with a parameter)."""
    return plain_text(text)


def show_equation(lesson: Lesson, md: Any, state: Any, params: Any) -> None:
    """Put the lesson's equation with the current numbers into ``md`` (if it has one)."""
    if lesson.equation is None:
        return
    try:
        text = _equation_markdown(lesson.equation(state, params))
    except Exception as exc:  # an equation that cannot be written is left out, with the cause
        log.error("equation failed in lesson %s: %r", lesson.id, exc)
        text = ""
    if md.content != text:
        md.content = text
    if md.visible != bool(text):
        md.visible = bool(text)


def _light_scene(scene: Any) -> None:
    """viser's lights without what costs most under software WebGL: no HDRI environment map
    (it stalls the page for seconds) and no shadow maps (three cascades, each a render of the
    scene every frame; the lab's floor is flat and the robots sit on it)."""
    scene.configure_environment_map(None)
    scene.configure_default_lights(True, cast_shadow=False)


class ClassView:
    """The class session of one lesson, drawn once per frame into the lesson's class server.

    In network mode a student's tab that follows the class is relayed to this second viser
    server of the lesson: its scene and panel are broadcast (``server.scene``, ``server.gui``),
    so 60 following tabs cost one draw and one readout update per frame, not 60. A follower has
    no controls of its own (a broadcast slider would move in every tab): *Explore on my own*
    moves the tab to a private session that continues from the class's state.
    """

    def __init__(self, lab: Lab, lesson: Lesson, server: Any) -> None:
        self.lab, self.lesson, self.server = lab, lesson, server
        self.cs = lab.classroom[lesson.id]
        gui = server.gui
        gui.configure_theme(show_share_button=False, control_width="large", show_logo=False)
        _light_scene(server.scene)
        server.scene.add_light_hemisphere(
            "/fill_light", sky_color=(255, 255, 255), ground_color=(120, 120, 130)
        )
        self.caption_md = gui.add_markdown("")  # the header shows the title (the label)
        self.status = gui.add_markdown("")
        leave = gui.add_button(
            "Explore on my own", hint="Leave the class and continue from here in your own session"
        )
        leave.on_click(lambda event: lab.leave_class_view(lesson.id, event.client_id))
        main_box = _main_plot_panel(gui, lesson)
        with gui.add_folder("Readouts"):
            self.readout_md = gui.add_markdown("")
        self.view = ViewContext(
            scene=v.QuietScene(server.scene),
            gui=gui,
            client=None,
            main_plot=lesson.main_plot,
            main_box=main_box,
        )
        self.ground = v.add_ground(self.view.scene, visible=lesson.ground)
        run = self.cs.run
        self.handles = lesson.build(self.view, run.params) if lesson.build is not None else None
        self.equation_md = _add_equation(gui, main_box)
        # the class's view, broadcast to every follower while each keeps it; a follower that
        # orbits or zooms has a camera of its own (then each is moved apart, see _follow)
        self.camera = FollowCamera(BroadcastCamera(server, *lesson.camera))
        self.cameras: dict[int, FollowCamera] = {}  # each follower's camera, by client id
        self._camera_started = False
        self.own_views = 0  # followers with a view of their own (the last frame's count)
        self._drawn = (-1, -1)
        self._last_slow = 0.0
        self._last_frame = 0.0
        self.frames = 0

    def frame(self, now: float) -> None:
        if not self.server.get_clients():
            return
        if now - self._last_frame < 1.0 / CLASS_HZ - 1e-4:
            return  # a follower's scene at CLASS_HZ: smooth, at half the cost of 60 Hz
        run = self.cs.run
        key = (run.version, self.cs.version)
        slow = now - self._last_slow >= SLOW_PERIOD
        if key == self._drawn and not slow:
            return
        self._last_frame = now
        with run.lock:
            state, params, history = run.state, run.params, run.history
            readouts = run.lesson.readouts(state, params) if slow else None
        with self.server.atomic():
            self.view.slow_frame = slow
            if self.lesson.draw is not None and self.handles is not None:
                self.lesson.draw(self.view, self.handles, state, params, history)
            if slow:
                self.view.send_plots()
            if readouts is not None:
                self._last_slow = now
                self.caption_md.content = caption_markdown(self.cs.caption)
                mode = "running" if run.playing else "paused"
                self.status.content = f"following the class · {mode} · t = {run.t:.2f} s"
                self.readout_md.content = readout_table(self.lesson, readouts)
                show_equation(self.lesson, self.equation_md, state, params)
            self._follow(now)  # the class's camera rides in this frame's broadcast window
        self.server.flush()
        self._drawn = key
        self.frames += 1

    def _follow(self, now: float) -> None:
        """Every follower's camera follows the robot, each keeping its own offset.

        The look-at glide is the class's (one :class:`FollowCamera`). While every follower
        keeps the class's view, that camera is broadcast (in the frame's window, for all); when
        one orbits or zooms, each follower's camera is moved apart (its own offset, a window of
        its own per follower: the cost the broadcast avoids). A follower that joins is put on
        the class's view at once."""
        target = self.view.scene.world_position(self.lesson.follow) if self.lesson.follow else None
        if target is None:
            return
        v.recentre_ground(self.ground, target)
        shared = self.camera
        if not self._camera_started:
            self._camera_started = True
            shared.jump(target)
        clients = self.server.get_clients()
        for gone in set(self.cameras) - set(clients):
            del self.cameras[gone]
        joined = []
        for cid, client in clients.items():
            if cid not in self.cameras:
                cam = self.cameras[cid] = FollowCamera(client.camera)
                cam.share(shared)
                joined.append(cam)
        self.own_views = own = sum(cam.observe(shared) for cam in self.cameras.values())
        if own:  # each follower's camera apart, the class's glide with each one's offset
            moved = shared.glide(target, now)
            for cam in self.cameras.values() if moved else joined:
                cam.move_to(shared.look)
            return
        for cam in joined:  # on the class's view now, not at the next move of the broadcast
            cam.move_to(shared.look)
        shared.update(target, now)


def _transport_glitch(exc: BaseException) -> bool:
    """True for a RuntimeError raised inside viser's message transport (its asyncio buffer is
    touched from the sim thread, as viser's own setters do, and very rarely races: "deque
    mutated during iteration"). That frame is dropped and the next one draws again; an error
    in the lesson's own code still pauses the run with its cause."""
    if not isinstance(exc, RuntimeError):
        return False
    tb = exc.__traceback__
    while tb is not None:
        name = tb.tb_frame.f_code.co_filename
        if "viser/infra/" in name.replace("\\", "/"):
            return True
        tb = tb.tb_next
    return False


def readout_table(lesson: Lesson, readouts: dict[str, Any]) -> str:
    """The readouts as the panel's markdown table."""
    rows = ["| | |", "|---|---:|"]
    for spec in lesson.readout_specs:
        label = spec.label.replace("|", "\\|")  # a bare | would split the table cell
        value = spec.format(readouts.get(spec.name)).replace("|", "\\|")
        rows.append(f"| {label} | {value} |")
    return "\n".join(rows)


@dataclasses.dataclass
class TickCost:
    """What one tick of the sim loop took (wall seconds), split the way the costs scale.

    Stepping the runs costs in proportion to the simulated time: a tab drawn every k-th tick
    steps k ticks of physics at once, so the physics of a tick does not depend on the stride.
    A turn's drawing and sending costs the same whatever the stride, so the drawing of a tick
    goes as the number of turns; slow turns (readouts and charts) are counted apart, as they
    come at READOUT_HZ whatever the stride (up to the tab's own rate).
    """

    wall_dt: float  # s since the previous tick began: the wall time this tick's physics covers
    tabs: int  # private sessions in the loop
    physics_s: float = 0.0  # stepping runs: the class runs and the tabs that had a turn
    fast_turns: int = 0  # turns that sent no readouts (or nothing: an unchanged, paused tab)
    fast_s: float = 0.0  # those turns, their physics left out
    slow_turns: int = 0  # turns that sent readouts and charts too
    slow_s: float = 0.0
    other_s: float = 0.0  # the rest: the class views, the loop itself


def _slow_share(stride: int) -> float:
    """Slow frames per tick of one tab drawn every ``stride``-th tick: a turn is slow when
    SLOW_PERIOD has passed since the last slow one (stride 3: every other turn, 10 Hz)."""
    per_slow = max(round(FRAME_HZ / READOUT_HZ), 1)  # ticks between slow frames at stride 1
    return 1.0 / (stride * -(-per_slow // stride))


class StrideControl:
    """Chooses the stride (see :meth:`Lab._adapt_stride`) from the measured costs of ticks.

    The model: a tick at stride k takes ``steady + tabs * (fast * f(k) + slow * s(k))`` of the
    frame period, where ``steady`` is physics per wall second plus the class views (neither
    changes with the stride), ``fast`` and ``slow`` the mean cost of a turn of each kind, and
    f(k), s(k) the turns of each kind a tab gets per tick at stride k. All are running means of
    measured ticks, so the load at a stride not in use is predicted, not extrapolated from the
    whole busy time: that scaling (busy * k / (k - 1)) counted the physics, which does not
    shrink with the stride, as if it did, and a lab that had once backed off stayed backed off.
    The stride rises when the load at the current stride is over BUSY_HIGH, and falls when the
    load predicted at the next faster one has stayed under BUSY_LOW for CALM_TICKS ticks (the
    gap between the two and that wait keep a steady load from flipping between strides).
    """

    def __init__(self) -> None:
        self.stride = 1
        self.tabs = 0
        self.steady = 0.0  # fraction of the frame period whatever the stride
        self.fast: float | None = None  # s, a turn without readouts (physics left out)
        self.slow: float | None = None  # s, a turn with readouts (None: none seen yet)
        self.slow_seen = 1.0  # slow turns seen / predicted by _slow_share (paused tabs: < 1)
        self._calm = 0

    def load(self, stride: int | None = None) -> float:
        """The predicted fraction of the frame period a tick takes at ``stride`` (default: the
        current one)."""
        k = self.stride if stride is None else stride
        slow_rate = min(self.slow_seen * _slow_share(k), 1.0 / k)  # per tab and tick
        # a turn without readouts is never dearer than one with them (at stride 4, where every
        # turn is slow, the cost of a fast one may not have been seen: the slow cost bounds it)
        slow = self.slow if self.slow is not None else (self.fast or 0.0)
        fast = slow if self.fast is None else min(self.fast, slow)
        draws = self.tabs * ((1.0 / k - slow_rate) * fast + slow_rate * slow)
        return self.steady + draws * FRAME_HZ

    def update(self, cost: TickCost) -> int:
        """Fold in one tick's costs; returns the stride for the next tick."""
        a = BUSY_SMOOTHING
        period = 1.0 / FRAME_HZ
        steady = cost.physics_s / max(cost.wall_dt, 1e-3) + cost.other_s / period
        self.steady += a * (steady - self.steady)
        self.tabs = cost.tabs
        if cost.fast_turns:
            mean = cost.fast_s / cost.fast_turns
            self.fast = mean if self.fast is None else self.fast + a * (mean - self.fast)
        if cost.slow_turns:
            mean = cost.slow_s / cost.slow_turns
            self.slow = mean if self.slow is None else self.slow + a * (mean - self.slow)
        if cost.tabs:
            seen = cost.slow_turns / (cost.tabs * _slow_share(self.stride))
            self.slow_seen += a * (min(seen, 2.0) - self.slow_seen)
        k = self.stride
        if k < MAX_STRIDE and self.load(k) > BUSY_HIGH:
            self.stride, self._calm = k + 1, 0
        elif k > 1 and self.load(k - 1) < BUSY_LOW:
            self._calm += 1
            if self._calm >= CALM_TICKS:
                self.stride, self._calm = k - 1, 0
        else:
            self._calm = 0
        return self.stride


class Lab:
    """All lessons' viser servers and the sim loop that drives every session."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        viser_port: int | None = None,
        lessons: Sequence[Lesson] | None = None,
        public_host: str | None = None,
        base_url: str | None = None,
    ) -> None:
        self.host = host
        if viser_port is not None:  # deprecated: the viewers are behind the lab's one port now
            log.info(
                "viser_port=%s is ignored: the viewers use OS-assigned internal ports", viser_port
            )
        self.lessons = tuple(lessons if lessons is not None else registry.all_lessons())
        self.public_host = public_host or ("127.0.0.1" if host in ("0.0.0.0", "") else host)
        # where browsers reach the lab's one port, e.g. "http://127.0.0.1:8000" (set by whoever
        # serves the app); viewer URLs are made from it
        self.base_url = base_url
        self.relay_secret = secrets.token_urlsafe(32)  # the relay's key to the internal ports
        # long work a tab's button starts (a download, a reproduction) runs at most HEAVY_JOBS at
        # once lab-wide: twenty tabs pressing Download every 50 ms took a neighbour to 3 fps
        self.heavy = threading.BoundedSemaphore(HEAVY_JOBS)
        self.classroom = Classroom(self.lessons)
        self.servers: dict[str, Any] = {}
        self.class_servers: dict[str, Any] = {}  # the followers' broadcast servers
        self.class_views: dict[str, ClassView] = {}
        self.tabs: dict[str, Any] = {}  # relay tab id -> its switch(route) (thread-safe)
        self.sessions: dict[tuple[str, int], Session] = {}
        self._sessions_lock = threading.Lock()
        self._left_early: set[tuple[str, int]] = set()  # closed before _connect registered them
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frame_times: list[float] = []
        self.pace = StrideControl()  # how often each tab is drawn (see _adapt_stride)

    @property
    def stride(self) -> int:
        """Every tab is drawn every ``stride``-th tick (see :meth:`_adapt_stride`)."""
        return self.pace.stride

    @stride.setter
    def stride(self, value: int) -> None:
        self.pace.stride = value

    def internal_port(self, lesson_id: str) -> int:
        """The lesson's internal viser port (127.0.0.1; only the relay may connect)."""
        if lesson_id not in self.servers:
            raise KeyError(lesson_id)
        return int(self.servers[lesson_id].get_port())

    port_of = internal_port  # the name the tools used

    def route(self, lesson_id: str, role: str) -> str:
        """Where a new viewer connection goes: ``class`` (the broadcast class server) for a
        network student while presenter mode is on, else ``private`` (its own session)."""
        if role == "student" and self.classroom[lesson_id].presenter:
            return "class"
        return "private"

    def port_for(self, lesson_id: str, route: str) -> int:
        servers = self.class_servers if route == "class" else self.servers
        return int(servers[lesson_id].get_port())

    def _connect_follower(self, lesson: Lesson, client: Any) -> None:
        try:
            client.camera.up_direction = (0.0, 0.0, 1.0)
            client.camera.position = lesson.camera[0]
            client.camera.look_at = lesson.camera[1]
        except Exception:  # a client that left at once
            log.debug("follower camera not set", exc_info=True)

    def leave_class_view(self, lesson_id: str, client_id: int) -> None:
        """A follower pressed *Explore on my own*: clear its page, move it to a private session
        that continues from the class's state (the relay switches its upstream)."""
        server = self.class_servers[lesson_id]
        tab = door.header_of(server, client_id, door.TAB_HEADER)
        client = server.get_clients().get(client_id)
        switch = self.tabs.get(tab or "")
        if client is None or switch is None:
            return
        client.scene.reset()
        client.gui.reset()
        client.flush()
        threading.Timer(0.2, switch, args=("private",)).start()  # after the resets arrive

    def rejoin_class_view(self, session: Session) -> bool:
        """A network student's private tab presses *Rejoin*: back to the broadcast class server
        (True), or False when this tab is not relayed (then it follows in its own session)."""
        server = self.servers[session.lesson.id]
        tab = door.header_of(server, session.client.client_id, door.TAB_HEADER)
        switch = self.tabs.get(tab or "")
        if session.role != "student" or switch is None:
            return False
        with session._draw_lock:  # no frame of this tab is being drawn, and none will be
            session.retired = True
        session.client.scene.reset()
        session.client.gui.reset()
        session.client.flush()
        threading.Timer(0.2, switch, args=("class",)).start()
        return True

    def viewer_url(self, lesson_id: str) -> str:
        """The lesson's viewer page on the lab's one port (absolute when ``base_url`` is set)."""
        if lesson_id not in {lesson.id for lesson in self.lessons}:
            raise KeyError(lesson_id)
        return f"{(self.base_url or '').rstrip('/')}/lessons/{lesson_id}/"

    def picker_markdown(self, current: str) -> str:
        parts = []
        for lesson in self.lessons:
            if lesson.id == current:
                parts.append(f"- **{lesson.title}** (this one)")
            else:
                parts.append(f"- [{lesson.title}](/lessons/{lesson.id}/)")
        return "\n".join(parts)

    def check_ports(self) -> None:
        """Nothing to check any more: the viewers bind OS-assigned ports on 127.0.0.1."""

    def start(self) -> None:
        import sys

        import viser

        door.install()
        door.register(self.relay_secret)
        # Python hands the GIL to a waiting thread only every switch interval (5 ms by
        # default). While the sim thread draws other tabs, a slider's callback thread and
        # viser's sending thread wait that long for each hand-over; 0.5 ms keeps a change's
        # path short at a small cost in switches.
        sys.setswitchinterval(SWITCH_INTERVAL)
        # a tab that closes while the sim loop draws it: viser warns once for that tab's buffer
        # ("Queued a ... on a closed connection"); harmless here, and a classroom closes many
        warnings.filterwarnings("ignore", message=r"Queued a \w+ on a closed connection")
        for lesson in self.lessons:
            with contextlib.redirect_stdout(io.StringIO()):  # viser prints a URL box regardless
                server = viser.ViserServer(
                    host="127.0.0.1", port=0, label=lesson.title, verbose=False
                )
            server.gui.configure_theme(show_share_button=False)
            _light_scene(server.scene)
            server.on_client_connect(functools.partial(self._connect, lesson, server))
            server.on_client_disconnect(functools.partial(self._disconnect, lesson))
            self.servers[lesson.id] = server
            with contextlib.redirect_stdout(io.StringIO()):
                follow = viser.ViserServer(host="127.0.0.1", port=0, label=lesson.title)
            follow.on_client_connect(functools.partial(self._connect_follower, lesson))
            self.class_servers[lesson.id] = follow
            self.class_views[lesson.id] = ClassView(self, lesson, follow)
        self._thread = threading.Thread(target=self._loop, name="wmr-lab-sim", daemon=True)
        self._thread.start()

    def _connect(self, lesson: Lesson, server: Any, client: Any) -> None:
        role = door.role_of(server, client.client_id)
        if role is None:
            if client.client_id not in server._websock_server._live_connections:
                log.debug(
                    "client %s of %s left before its session opened", client.client_id, lesson.id
                )
            else:  # cannot happen behind the door; refuse to build anything for it
                log.warning(
                    "client %s of %s came without the relay's key", client.client_id, lesson.id
                )
            return
        link = self.tabs.get(door.header_of(server, client.client_id, door.TAB_HEADER) or "")
        lane = getattr(link, "lane", None)
        direct = lane is not None and lane.attach(client._websock_connection)
        try:
            # on the lane, the panel and scene go out in one window when built, not a window
            # (and a wake of the relay's loop) per element
            with client.atomic() if direct else contextlib.nullcontext():
                session = Session(self, lesson, client, role=role, direct=direct)
            if door.header_of(server, client.client_id, door.FROM_HEADER) == "class":
                session.own_run.adopt(session.cs.run)  # continue from where the class is
                session.broke_away = True
        except Exception:
            log.exception("could not open lesson %s for client %s", lesson.id, client.client_id)
            return
        key = (lesson.id, client.client_id)
        with self._sessions_lock:
            if key in self._left_early:  # it closed while its session was being built
                self._left_early.discard(key)
                return
            self.sessions[key] = session

    def _disconnect(self, lesson: Lesson, client: Any) -> None:
        key = (lesson.id, client.client_id)
        with self._sessions_lock:
            if self.sessions.pop(key, None) is None:
                self._left_early.add(key)  # _connect is still building it: drop it there

    def sessions_of(self, lesson_id: str) -> list[Session]:
        with self._sessions_lock:
            return [s for (lid, _), s in self.sessions.items() if lid == lesson_id]

    def _loop(self) -> None:
        period = 1.0 / FRAME_HZ
        last = time.perf_counter()
        next_tick = last
        tick = 0
        while not self._stop.is_set():
            now = time.perf_counter()
            wall_dt = min(now - last, 0.1)
            last = now
            self.classroom.step_all(wall_dt)
            cost = TickCost(wall_dt=wall_dt, tabs=0)
            cost.physics_s = time.perf_counter() - now
            for view in self.class_views.values():
                try:
                    view.frame(now)
                except Exception:  # a closed follower, a broken lesson: the loop goes on
                    log.debug("class view frame failed", exc_info=True)
            with self._sessions_lock:
                sessions = list(self.sessions.values())
            cost.tabs = len(sessions)
            stride = self.stride
            with batched_wakes():  # the relay's loop is woken once for all the tick's frames
                for i, s in enumerate(sessions):
                    if (tick + i) % stride:
                        continue  # this tab's turn is on another tick (the lab is busy)
                    t0 = time.perf_counter()
                    try:
                        s.frame(min(now - s.last_frame, 0.1) if s.last_frame else wall_dt, now)
                    except Exception:  # a disconnected client or a broken lesson: skip it
                        log.debug("frame failed", exc_info=True)
                    s.last_frame = now
                    turn = time.perf_counter() - t0
                    cost.physics_s += s.step_s
                    if s.turn_slow:
                        cost.slow_turns += 1
                        cost.slow_s += turn - s.step_s
                    else:
                        cost.fast_turns += 1
                        cost.fast_s += turn - s.step_s
            work = time.perf_counter() - now
            self.frame_times.append(work)
            cost.other_s = max(work - cost.physics_s - cost.fast_s - cost.slow_s, 0.0)
            self._adapt_stride(cost)
            tick += 1
            if len(self.frame_times) > 600:
                del self.frame_times[:300]
            next_tick += period
            delay = next_tick - time.perf_counter()
            if delay < -period:  # fell behind: do not try to catch up frames
                next_tick = time.perf_counter()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))

    def _adapt_stride(self, cost: TickCost) -> None:
        """Draw each tab every ``stride``-th tick when the ticks are busy (many tabs).

        At stride 1 every tab gets 60 frames/s. When a tick is predicted to take more than
        BUSY_HIGH of the frame period, every tab gets one frame in two (30/s), and so on down to
        60 / MAX_STRIDE: the loop slows every tab evenly instead of falling behind, and the
        server keeps time for input. It steps back up when the load predicted at the faster
        rate stays under BUSY_LOW (:class:`StrideControl`: the physics, which a larger stride
        does not save, is counted apart from the drawing, which it does). Simulated time is
        unaffected (each tab steps by the wall time since its own last frame).
        """
        self.pace.update(cost)

    def stop(self) -> None:
        door.unregister(self.relay_secret)
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        for server in [*self.servers.values(), *self.class_servers.values()]:
            try:
                with contextlib.redirect_stdout(io.StringIO()):  # viser prints "Server stopped"
                    server.stop()
            except Exception:
                log.debug("viser stop failed", exc_info=True)
        self.servers.clear()
        self.class_servers.clear()
        self.class_views.clear()
