"""Real-browser tests: the index and every lesson in headless Chromium (SwiftShader WebGL).

One lab (all registered lessons, in this process, free ports) and one browser context for the
session; one page per lesson, opened once (``?fixedDpr=1`` so canvas captures keep their size)
and shared by that lesson's tests. Scene assertions read the 3D canvas's own pixels (it keeps its
drawing buffer), never a page screenshot that includes the panel. Sliders are moved by filling
their number box (arrow keys on a focused slider step it: see the keyboard test), and the camera pose is
checked to be unchanged wherever two captures are compared. Waiting is by condition with
generous timeouts; nothing asserts on wall-clock time.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import screenshot as tools

from wmr_lab.lab import registry
from wmr_lab.lab.lesson import Lesson, Param, Params
from wmr_lab.lab.runner import LessonRun

pytestmark = pytest.mark.browser

LESSONS = registry.all_lessons()
IDS = [lesson.id for lesson in LESSONS]
WAIT_S = 40.0  # upper bound for any condition on a loaded 2-core machine
ROBOT_BOX = 28  # half-size (canvas px) of the square around the robot's projected origin


# --- helpers --------------------------------------------------------------------------------


def wait_for(
    pred: Callable[[], Any],
    what: str,
    timeout: float = WAIT_S,
    detail: Callable[[], Any] | None = None,
) -> Any:
    deadline = time.monotonic() + timeout
    while True:
        value = pred()
        if (
            value is not None
            and value is not False
            and not (isinstance(value, int | float) and value == 0)
        ):
            return value
        if time.monotonic() > deadline:
            extra = f"; last seen: {detail()}" if detail is not None else ""
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}{extra}")
        time.sleep(0.05)


@dataclass
class LessonPage:
    lesson: Lesson
    page: Any
    lab: tools.LabServer
    events: list[tuple[str, str]]
    ready_seconds: float

    @property
    def session(self) -> Any:
        sessions = self.lab.lab.sessions_of(self.lesson.id)
        assert len(sessions) == 1, f"expected one session for {self.lesson.id}, got {sessions}"
        return sessions[0]

    def click(self, name: str) -> None:
        # force: skip Playwright's wait for an animation-stable element (slow while the
        # simulation animates the page under software WebGL); the click is a real click
        self.page.get_by_role("button", name=name, exact=True).click(force=True)


def shown(p: Param, value: float) -> float:
    return float(value) * p.display_scale


def step_decimals(step: float) -> int:
    text = f"{round(step, 9):.9f}".rstrip("0")
    return len(text.split(".")[1]) if "." in text else 0


def formatted_readouts(lesson: Lesson, state: np.ndarray, params: Params) -> dict[str, str]:
    values = lesson.readouts(state, params)
    return {r.label: r.format(values.get(r.name)) for r in lesson.readout_specs}


def input_label(p: Param) -> str:
    return f"{p.label} ({p.shown_unit})" if p.shown_unit else p.label


LABEL_FOR_JS = """(text) => {
  const hits = [...document.querySelectorAll("label")].filter(l => l.textContent.trim() === text);
  return hits.length === 1 ? hits[0].htmlFor : null;
}"""

READOUTS_JS = """() => {
  const out = {};
  for (const tr of document.querySelectorAll("tr")) {
    const cells = tr.querySelectorAll("td");
    if (cells.length === 2) out[cells[0].textContent.trim()] = cells[1].textContent.trim();
  }
  return out;
}"""


def slider_parts(page: Any, label: str) -> tuple[Any, Any]:
    """(thumb, number box) of the slider whose label reads ``label``."""
    uid = wait_for(lambda: page.evaluate(LABEL_FOR_JS, label), f"the label {label!r}")
    root = page.locator(f'[id="{uid}"]')
    thumb = root.locator("[role=slider]")
    box = root.locator("xpath=..").locator("input:not([type=hidden])")
    return thumb, box


def page_readouts(page: Any, expected: dict[str, str]) -> dict[str, str | None]:
    """The readout rows the page shows, for the labels in ``expected``."""
    rows = page.evaluate(READOUTS_JS)
    return {label: rows.get(label) for label in expected}


def wait_readouts(page: Any, expected: dict[str, str], what: str) -> None:
    wait_for(
        lambda: page_readouts(page, expected) == expected,
        what,
        detail=lambda: {
            k: (v, expected[k])
            for k, v in page_readouts(page, expected).items()
            if v != expected[k]
        },
    )


def snapped(p: Param, frac: float) -> float | None:
    """A display value ``frac`` of the range away from the default, on the slider's grid."""
    lo, hi, step = shown(p, p.min), shown(p, p.max), shown(p, p.step)
    d = shown(p, float(p.default))
    target = min(max(d + frac * (hi - lo), lo), hi)
    target = lo + round((target - lo) / step) * step
    target = round(min(max(target, lo), hi), step_decimals(step))
    return None if abs(target - d) < step / 2 else target


class _Probe:
    """A stand-in scene handle: remembers the last value given to each attribute."""

    def __init__(self, log: dict | None, key: tuple[str, str]) -> None:
        object.__setattr__(self, "_log", log)
        object.__setattr__(self, "_key", key)
        object.__setattr__(self, "_values", {})

    def __setattr__(self, attr: str, value: Any) -> None:
        self._values[attr] = value
        if self._log is not None:
            self._log[(*self._key, attr)] = np.array(
                value, dtype=object if isinstance(value, str) else None
            )

    def __getattr__(self, attr: str) -> Any:
        if attr in self._values:
            return self._values[attr]
        if attr.startswith("__"):
            raise AttributeError(attr)
        return lambda *a, **k: (
            (lambda fn: fn) if attr.startswith("on_") else _Probe(None, ("", attr))
        )

    def __enter__(self) -> _Probe:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


class _ProbeScene:
    """A fake scene recording what ``draw`` assigns to WebGL nodes (labels are DOM: skipped)."""

    def __init__(self, log: dict | None) -> None:
        self.log = log

    def __getattr__(self, attr: str) -> Any:
        if attr.startswith("__"):
            raise AttributeError(attr)

        def add(*args: Any, **kwargs: Any) -> _Probe:
            name = args[0] if args and isinstance(args[0], str) else str(kwargs.get("name"))
            log = self.log if attr.startswith("add_") and attr != "add_label" else None
            return _Probe(log, (name, attr))

        return add


def scene_changes(lesson: Lesson, a: Params, b: Params) -> bool:
    """Does ``draw`` put anything different into the 3D scene for params ``b`` than for ``a``
    (same state: the simulation is paused)? Decided headless, with a recording fake scene."""
    from wmr_lab.serve.live import ViewContext

    log: dict = {}
    view = ViewContext(scene=_ProbeScene(log), gui=_ProbeScene(None))
    run = LessonRun(lesson, record_dt=1.0 / 60.0, max_records=4000)
    handles = lesson.build(view, run.params)
    lesson.draw(view, handles, run.state, a, run.history)
    first = dict(log)
    lesson.draw(view, handles, run.state, b, run.history)
    for key, value in log.items():
        old = first.get(key)
        if old is None or old.shape != value.shape:
            return True
        if value.dtype == object:
            if not np.array_equal(old, value):
                return True
        elif not np.allclose(old.astype(float), value.astype(float), atol=1e-7):
            return True
    return False


def pick_change(lesson: Lesson, state: np.ndarray, params: Params) -> tuple[Param, Any]:
    """A parameter and a new value (display units for sliders) that changes the readouts and
    the 3D scene while paused: the first such slider; a selector only if no slider does."""
    base = formatted_readouts(lesson, state, params)

    def works(p: Param, si_value: Any) -> bool:
        new = params.replace(**{p.name: si_value})
        return formatted_readouts(lesson, state, new) != base and scene_changes(lesson, params, new)

    for p in lesson.params:
        if p.kind != "float":
            continue
        for frac in (0.25, -0.25, 0.4, -0.4, 0.1, -0.1):
            target = snapped(p, frac)
            if target is not None and works(p, target / p.display_scale):
                return p, target
    for p in lesson.params:
        if p.kind == "choice":
            for option in p.choices:
                if option != p.default and works(p, option):
                    return p, option
    raise AssertionError(f"{lesson.id}: no input changes both a readout and the scene while paused")


def set_choice(lp: LessonPage, p: Param, option: str) -> None:
    """Pick an option of a selector and wait until the session has it."""
    uid = wait_for(lambda: lp.page.evaluate(LABEL_FOR_JS, input_label(p)), f"label of {p.name}")
    lp.page.locator(f'[id="{uid}"]').click(force=True)
    lp.page.get_by_role("option", name=option, exact=True).click(force=True)
    wait_for(lambda: lp.session.run.params[p.name] == option, f"the session to get {p.name}")


def set_number(lp: LessonPage, p: Param, display_value: float) -> None:
    """Type a value into the slider's number box and wait until the session has it."""
    _, box = slider_parts(lp.page, input_label(p))
    box.fill(f"{display_value:.{step_decimals(shown(p, p.step))}f}", force=True)
    want = display_value / p.display_scale
    tol = 1e-6 * (p.max - p.min)
    wait_for(
        lambda: abs(float(lp.session.run.params[p.name]) - want) <= tol,
        f"the session to receive {p.name} = {want:g}",
    )


def inputs_show_defaults(lp: LessonPage) -> None:
    """Wait until every slider (thumb and number box), selector and the speed slider on the
    page shows its default value."""
    page = lp.page
    for p in lp.lesson.params:
        if p.kind == "float":
            thumb, box = slider_parts(page, input_label(p))
            want = shown(p, float(p.default))
            tol = 10 ** -step_decimals(shown(p, p.step))
            wait_for(
                lambda thumb=thumb, box=box, want=want, tol=tol: (
                    math.isclose(float(thumb.get_attribute("aria-valuenow")), want, abs_tol=1e-6)
                    and math.isclose(float(box.input_value()), want, abs_tol=tol)
                ),
                f"slider {p.name} at its default {want:g}",
                detail=lambda thumb=thumb, box=box: (
                    thumb.get_attribute("aria-valuenow"),
                    box.input_value(),
                ),
            )
        elif p.kind == "choice":
            uid = page.evaluate(LABEL_FOR_JS, input_label(p))
            select = page.locator(f'[id="{uid}"]')
            wait_for(
                lambda select=select, p=p: select.input_value() == p.default,
                f"{p.name} at its default {p.default!r}",
            )
    speed, _ = slider_parts(page, "Playback speed (×)")
    wait_for(lambda: float(speed.get_attribute("aria-valuenow")) == 1.0, "speed slider at 1")


def pause_and_reset(lp: LessonPage) -> None:
    """Pause and Defaults through the panel; return once the session and the page agree."""
    lp.click("Pause")
    wait_for(lambda: lp.session.run.playing is False, "the session to pause")
    lp.click("Defaults")
    defaults = lp.lesson.defaults()
    wait_for(
        lambda: lp.session.run.t == 0.0 and lp.session.run.params == defaults,
        "the session to reset",
    )
    inputs_show_defaults(lp)


def stable_canvas(page: Any, keep_as: str) -> None:
    """Wait until the canvas and the camera are at rest (equal 0.3 s apart), keep a copy."""
    last: dict[str, Any] = {"digest": tools.canvas_digest(page), "cam": tools.camera_pose(page)}

    def settled() -> bool:
        time.sleep(0.3)
        digest, cam = tools.canvas_digest(page), tools.camera_pose(page)
        same = digest == last["digest"] and np.allclose(cam, last["cam"], atol=1e-9)
        last["digest"], last["cam"] = digest, cam
        return same

    wait_for(settled, "the canvas to settle")
    tools.keep_canvas(page, keep_as)


def changed_pixels(a: np.ndarray, b: np.ndarray, threshold: int = 24) -> int:
    assert a.shape == b.shape, f"region size changed {a.shape} -> {b.shape}"
    return int((np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > threshold).sum())


def robot_like(region: np.ndarray) -> int:
    """Pixels that are neither the white page, the light ground nor its grey grid lines."""
    r = region.astype(int)
    saturation = r.max(axis=-1) - r.min(axis=-1)
    lightness = r.mean(axis=-1)
    return int(((saturation > 40) | (lightness < 100)).sum())


def find_node(obj: Any, name: str, depth: int = 0) -> Any:
    """The viser handle named ``name`` inside a lesson's build() handles (dicts, lists, objects)."""
    if depth > 4 or obj is None:
        return None
    if getattr(obj, "name", None) == name and hasattr(obj, "visible"):
        return obj
    if isinstance(obj, dict):
        children = list(obj.values())
    elif isinstance(obj, list | tuple):
        children = list(obj)
    elif dataclasses.is_dataclass(obj):
        children = [getattr(obj, f.name) for f in dataclasses.fields(obj)]
    else:
        return None
    for child in children:
        found = find_node(child, name, depth + 1)
        if found is not None:
            return found
    return None


# --- fixtures -------------------------------------------------------------------------------


@dataclass
class _Opening:
    page: Any
    events: list[tuple[str, str]]
    started: float


_prefetched: dict[str, _Opening] = {}


def _open(context: Any, lab: tools.LabServer, lesson_id: str) -> _Opening:
    """Open a lesson's page and start navigating (without waiting for it to load)."""
    page = context.new_page()
    events: list[tuple[str, str]] = []
    page.on("request", lambda r: events.append(("request", r.url)))
    page.on("websocket", lambda ws: events.append(("websocket", ws.url)))
    started = time.perf_counter()
    page.goto(lab.viewer_url(lesson_id), wait_until="commit")
    return _Opening(page, events, started)


def _pause_when_connected(lab: tools.LabServer, lesson_id: str) -> None:
    """Pause a prefetched tab's simulation as soon as its session exists, so that it does not
    animate (and take CPU from the page under test) while it waits its turn."""

    def watch() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            sessions = lab.lab.sessions_of(lesson_id)
            if sessions:
                sessions[0].run.pause()
                return
            time.sleep(0.05)

    threading.Thread(target=watch, daemon=True).start()


@pytest.fixture(scope="module", params=IDS)
def lp(request: pytest.FixtureRequest, lab: tools.LabServer, context: Any) -> Iterator[LessonPage]:
    """The lesson's page, loaded and paused. While its tests run, the next lesson's page loads
    in the background (two pages at most)."""
    lesson = registry.get(request.param)
    opening = _prefetched.pop(lesson.id, None) or _open(context, lab, lesson.id)
    tools.wait_ready(opening.page)
    wait_for(lambda: len(lab.lab.sessions_of(lesson.id)) == 1, "the tab's session")
    ready = time.perf_counter() - opening.started
    prefetched = " (loaded in the background)" if lesson.id != IDS[0] else ""
    print(f"\n{lesson.id}: ready {ready:.1f} s after navigation{prefetched}")
    lp = LessonPage(lesson, opening.page, lab, opening.events, ready)

    # these tests compare canvas captures: a camera gliding after the robot would move them,
    # so the camera is freed once it has centred the robot (the tab's first frame)
    followed = (
        lesson.follow or "/robot"
    )  # the node the camera centres (uneven-terrain: both robots)

    def centred() -> bool:  # on the followed node, and the glide there is over
        before = tools.camera_pose(lp.page)
        time.sleep(0.4)
        proj = tools.project_node(lp.page, followed)
        still = np.allclose(tools.camera_pose(lp.page), before, atol=1e-6)
        return proj is not None and still and max(abs(proj["ndc"][0]), abs(proj["ndc"][1])) < 0.1

    lp.session.own_run.reset()  # at its start pose, where the tests' Defaults put it again
    wait_for(
        centred,
        "the camera to centre the robot",
        detail=lambda: tools.project_node(lp.page, followed),
    )
    lp.session.free_camera.value = True
    lp.click("Pause")
    wait_for(lambda: lp.session.run.playing is False, "the session to pause")
    k = IDS.index(lesson.id)
    if k + 1 < len(IDS) and IDS[k + 1] not in _prefetched:
        _prefetched[IDS[k + 1]] = _open(context, lab, IDS[k + 1])
        _pause_when_connected(lab, IDS[k + 1])
    yield lp
    opening.page.close()


@pytest.fixture(scope="module", autouse=True)
def _close_prefetched() -> Iterator[None]:
    yield
    while _prefetched:
        _prefetched.popitem()[1].page.close()


# --- the index ------------------------------------------------------------------------------


def test_index_lists_every_lesson(lab: tools.LabServer, context: Any) -> None:
    page = context.new_page()
    try:
        page.goto(lab.index_url)
        cards = page.locator("li.card[data-lesson]")
        wait_for(lambda: cards.count() == len(IDS), f"{len(IDS)} lesson cards")
        got = [cards.nth(k).get_attribute("data-lesson") for k in range(cards.count())]
        assert got == IDS, "one card per registered lesson, in index order"
        for k, lesson in enumerate(LESSONS):
            card = cards.nth(k)
            assert lesson.title in card.inner_text()
            assert lesson.summary.split()[0] in card.inner_text()
            link = card.locator("a.open")
            assert link.get_attribute("href") == lab.lab.viewer_url(lesson.id)
            loaded = card.locator("img").evaluate("img => img.complete && img.naturalWidth > 0")
            assert loaded, f"{lesson.id}: thumbnail did not load"
    finally:
        page.close()


# --- each lesson ----------------------------------------------------------------------------


def test_robot_is_drawn(lp: LessonPage) -> None:
    """Pixels in the /robot node's screen region are the robot's (they go when it is hidden)."""
    pause_and_reset(lp)
    page = lp.page
    stable_canvas(page, "robot")
    w, h = tools.canvas_size(page)
    css = page.evaluate("() => window.__viserMutable.canvas.getBoundingClientRect().width")
    assert w == round(css), f"canvas {w} px wide for {css} CSS px: fixedDpr=1 not honoured"
    # software WebGL here (SwiftShader): our page script turns multisampling off for speed
    soft, aa = page.evaluate(
        """() => [window.__wmrSoftwareWebGL === true,
                 window.__viserMutable.canvas.getContext("webgl2").getContextAttributes().antialias]"""
    )
    assert soft and aa is False, (
        f"software WebGL {soft}, antialias {aa}: the page script did not act"
    )
    proj = tools.project_node(page, "/robot")
    assert proj is not None, "the scene has no /robot node"
    x, y = proj["x"], proj["y"]
    assert -1 < proj["ndc"][2] < 1, f"/robot is outside the camera's depth range: {proj}"
    assert 0 <= x < w and 0 <= y < h, f"/robot projects off the canvas: {proj}"
    x0, y0 = max(int(x) - ROBOT_BOX, 0), max(int(y) - ROBOT_BOX, 0)
    box = (x0, y0, min(2 * ROBOT_BOX, w - x0), min(2 * ROBOT_BOX, h - y0))
    region = tools.canvas_region(page, *box)
    shown_px = robot_like(region)
    assert shown_px >= 40, (
        f"{lp.lesson.id}: only {shown_px} robot-coloured pixels around /robot at ({x:.0f}, {y:.0f})"
    )
    node = find_node(lp.session.handles, "/robot")
    assert node is not None, "build() handles do not include the /robot node"
    cam = tools.camera_pose(page)
    node.visible = False
    try:
        wait_for(
            lambda: changed_pixels(tools.canvas_region(page, *box), region) > 0,
            "the hidden robot to disappear",
        )
        stable_canvas(page, "hidden")
        hidden = tools.canvas_region(page, *box)
    finally:
        node.visible = True
    assert np.allclose(tools.camera_pose(page), cam, atol=1e-9), "the camera moved"
    gone = changed_pixels(region, hidden)
    assert gone >= 40, f"hiding /robot changed only {gone} pixels in its region"
    wait_for(
        lambda: changed_pixels(tools.canvas_region(page, *box), hidden) > 0,
        "the robot to come back",
    )
    print(f"{lp.lesson.id}: /robot at ({x:.0f}, {y:.0f}): {shown_px} robot pixels, {gone} gone")


def test_sliders_are_there(lp: LessonPage) -> None:
    page = lp.page
    floats = [p for p in lp.lesson.params if p.kind == "float"]
    sliders = page.locator("[role=slider]")
    assert sliders.count() == len(floats) + 1, (
        f"{sliders.count()} sliders; expected {len(floats)} parameters + the speed slider"
    )
    for p in floats:
        thumb, box = slider_parts(page, input_label(p))
        assert thumb.count() == 1 and box.count() == 1, f"slider {p.name}: thumb and number box"
        lo, hi = (
            float(thumb.get_attribute("aria-valuemin")),
            float(thumb.get_attribute("aria-valuemax")),
        )
        assert math.isclose(lo, shown(p, p.min), abs_tol=1e-6), f"{p.name}: min {lo}"
        assert math.isclose(hi, shown(p, p.max), abs_tol=1e-6), f"{p.name}: max {hi}"
    speed, _ = slider_parts(page, "Playback speed (×)")
    assert speed.count() == 1


def test_slider_changes_readouts_and_scene(lp: LessonPage) -> None:
    pause_and_reset(lp)
    page, lesson = lp.page, lp.lesson
    run = lp.session.run
    expected_before = formatted_readouts(lesson, run.state, run.params)
    wait_readouts(page, expected_before, "the readouts at the defaults")
    # control pair: nothing changed, paused: identical pixels, 1 s apart (> the 0.5 s refresh)
    stable_canvas(page, "before")
    cam = tools.camera_pose(page)
    time.sleep(1.0)
    assert tools.canvas_diff(page, "before", threshold=0) == 0, "two captures with no change differ"

    p, target = pick_change(lesson, run.state, run.params)
    if p.kind == "float":
        set_number(lp, p, target)
    else:
        set_choice(lp, p, target)
    run = lp.session.run
    expected_after = formatted_readouts(lesson, run.state, run.params)
    assert expected_after != expected_before
    wait_readouts(page, expected_after, f"the readouts after {p.name} moved")
    wait_for(lambda: tools.canvas_diff(page, "before") > 0, "the scene to change")
    stable_canvas(page, "after")
    assert np.allclose(tools.camera_pose(page), cam, atol=1e-9), "the camera moved"
    moved = tools.canvas_diff(page, "before")
    assert moved >= 30, f"moving {p.name} to {target} changed only {moved} canvas pixels"
    if p.kind == "float":
        thumb, _ = slider_parts(page, input_label(p))
        assert math.isclose(float(thumb.get_attribute("aria-valuenow")), target, abs_tol=1e-6)
    print(f"{lesson.id}: {p.name} -> {target}: {moved} pixels changed")


def test_arrow_keys_on_a_slider_step_it_and_leave_the_camera(lp: LessonPage) -> None:
    """Keyboard use: ArrowRight on a focused slider steps that slider; the camera stays where it
    was (viser's client also orbits on arrow keys: the lab's page script stops them at the
    slider). Paused, so nothing else moves."""
    page, lesson = lp.page, lp.lesson
    set_checkbox(lp, "Free camera", False)  # as a student ticks it: nothing moves the camera
    set_checkbox(lp, "Free camera", True)
    pause_and_reset(lp)
    stable_canvas(page, "keys")
    p = next(p for p in lesson.params if p.kind == "float")
    thumb, _ = slider_parts(page, input_label(p))
    before_value = float(thumb.get_attribute("aria-valuenow"))
    cam = tools.camera_pose(page)
    thumb.focus()
    for _ in range(3):  # held for a few frames, as a person presses: an orbit would show
        page.keyboard.press("ArrowRight", delay=100)
        time.sleep(0.3)
    wait_for(
        lambda: float(thumb.get_attribute("aria-valuenow")) > before_value, "the slider to step"
    )
    time.sleep(0.5)  # an orbit would have moved the camera by now
    assert np.allclose(tools.camera_pose(page), cam, atol=1e-9), "arrow keys moved the camera"
    shown = float(thumb.get_attribute("aria-valuenow"))
    want = before_value + 3 * p.step * p.display_scale
    assert math.isclose(shown, min(want, p.max * p.display_scale), rel_tol=1e-6, abs_tol=1e-6)
    wait_for(
        lambda: math.isclose(
            lp.session.run.params[p.name] * p.display_scale, shown, rel_tol=1e-6, abs_tol=1e-6
        ),
        "the session to take the stepped value",
    )


def set_checkbox(lp: LessonPage, label: str, value: bool) -> None:
    """Tick or untick the panel's checkbox ``label`` as a student does, and wait for the tab."""
    uid = wait_for(lambda: lp.page.evaluate(LABEL_FOR_JS, label), f"the label {label!r}")
    box = lp.page.locator(f'[id="{uid}"]')
    if box.is_checked() != value:
        box.click(force=True)
    wait_for(lambda: lp.session.free_camera.value is value, f"{label} = {value} in the session")


def test_reset_restores_defaults(lp: LessonPage) -> None:
    pause_and_reset(lp)
    page, lesson = lp.page, lp.lesson
    floats = [p for p in lesson.params if p.kind == "float"]
    for p in floats[:2]:
        target = snapped(p, 0.25) or snapped(p, -0.25)
        assert target is not None
        set_number(lp, p, target)
    choices = [p for p in lesson.params if p.kind == "choice"]
    for p in choices[:1]:
        set_choice(lp, p, next(c for c in p.choices if c != p.default))
    _, speed_box = slider_parts(page, "Playback speed (×)")
    speed_box.fill("2.5", force=True)
    wait_for(lambda: lp.session.run.speed == 2.5, "the session speed 2.5")
    lp.click("Play")
    wait_for(lambda: lp.session.run.t > 0.2, "the simulation to run")
    lp.click("Pause")

    lp.click("Defaults")
    defaults = lesson.defaults()
    wait_for(
        lambda: lp.session.run.params == defaults and lp.session.run.speed == 1.0,
        "the session to reset",
    )
    run = lp.session.run
    assert run.t == 0.0
    assert np.array_equal(run.state, np.asarray(lesson.initial(defaults), dtype=float))
    inputs_show_defaults(lp)
    expected = formatted_readouts(lesson, run.state, run.params)
    wait_readouts(page, expected, "the readouts at the defaults")


def test_no_request_left_the_machine(lp: LessonPage, net: Any) -> None:
    viewer = lp.lab.lab.viewer_url(lp.lesson.id)
    internal = lp.lab.lab.internal_port(lp.lesson.id)
    assert lp.events, f"{lp.lesson.id}: the page made no request at all (is the listener alive?)"
    assert ("request", viewer + "?fixedDpr=1") in lp.events, lp.events[:10]
    sockets = [url for kind, url in lp.events if kind == "websocket"]
    # one port: the page's websocket is the relay on the lab's own port, never the internal one
    relay = f"ws://127.0.0.1:{lp.lab.port}/lessons/{lp.lesson.id}"
    assert any(url.startswith(relay) for url in sockets), sockets
    assert not any(f":{internal}" in url for url in sockets), sockets
    assert net.events, "the context saw no request at all"
    assert all(tools.is_local(url) for _, url in lp.events), [
        e for e in lp.events if not tools.is_local(e[1])
    ]
    assert not net.outside, f"requests outside 127.0.0.1: {net.outside[:10]}"
