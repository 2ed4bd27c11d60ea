"""The student's view at 1280×800 in headless Chromium: the camera keeps a runaway robot in
sight, the main plot is on screen without scrolling, Restart keeps the settings, and Check
answers.

Each runaway case runs 30 simulated seconds (at 5× playback) in the tab's own session; the robot
is then measured through the page's own camera (``window.__viserMutable.camera``): every corner
of every mesh under ``/robot`` projected to the canvas.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest
import screenshot as tools
from test_browser import slider_parts, wait_for

from wmr_lab.lab import registry
from wmr_lab.tools.frames import PLOT_SUMS_JS

pytestmark = pytest.mark.browser

VIEW = {"width": 1280, "height": 800}

RUNAWAYS = {  # lesson: parameters that drive the robot far from where it started
    "slip-control": {"mu_peak": 0.08, "speed": 2.0},  # at 1 m/s it spins on the spot
    "trailer": {"speed": -3.0},
    "icr": {"steer": 0.02, "speed": 2.0},
}


BODY_ONLY = ("/robot/icr",)  # the ICR construction hangs under the robot: measure the body


@pytest.fixture(scope="module")
def big(browser: Any, net: Any) -> Iterator[Any]:
    ctx = browser.new_context(viewport=VIEW)
    ctx.set_default_timeout(tools.READY_TIMEOUT_MS)

    def route(r: Any) -> None:
        net.add("route", r.request.url)
        r.continue_() if tools.is_local(r.request.url) else r.abort()

    ctx.route("**/*", route)
    yield ctx
    ctx.close()


def open_tab(big: Any, lab: tools.LabServer, lesson_id: str) -> tuple[Any, Any]:
    """A loaded page of the lesson and its session (the only tab of that lesson)."""
    page = big.new_page()
    page.goto(lab.viewer_url(lesson_id), wait_until="commit")  # has ?fixedDpr=1
    tools.wait_ready(page)
    sessions = wait_for(lambda: lab.lab.sessions_of(lesson_id), "the tab's session")
    tools.close_notifications(page)
    return page, sessions[0]


@pytest.mark.parametrize("lesson_id", sorted(RUNAWAYS))
def test_the_camera_keeps_a_runaway_robot_in_sight(
    big: Any, lab: tools.LabServer, lesson_id: str
) -> None:
    page, session = open_tab(big, lab, lesson_id)
    try:
        run = session.own_run
        run.pause()
        run.set(**RUNAWAYS[lesson_id])
        run.restart()
        run.set_speed(5.0)
        start = tools.node_box(page)
        wait_for(lambda: run.t >= 30.0, "30 s of simulated time", timeout=240)
        run.pause()
        x0 = run.state[:2].copy()
        time.sleep(1.5)  # the camera's glide (0.25 s time constant) has settled
        box = wait_for(lambda: tools.node_box(page, exclude=BODY_ONLY), "the robot's box")
        assert start is not None
        moved = float(abs(x0).max())
        assert moved > 5.0, f"{lesson_id}: the robot only got {moved:.1f} m away: no runaway"
        w, h = box["width"], box["height"]
        inside = box["left"] >= 0 and box["right"] <= w and box["top"] >= 0 and box["bottom"] <= h
        assert inside, f"{lesson_id}: robot outside the canvas after 30 s: {box}"
        tall = (box["bottom"] - box["top"]) / h
        assert tall >= 0.05, f"{lesson_id}: the robot is {100 * tall:.1f} % of the canvas height"
        # the canvas is the visible part of the page: the docked panel lies beside it, not over
        # it (a label drawn over the robot is part of the scene, so no elementFromPoint test)
        assert box["canvas_left"] + w <= VIEW["width"] - 300
        page.screenshot(path=f"/tmp/wmr-runaway-{lesson_id}.png")
    finally:
        page.close()


@pytest.mark.parametrize("lesson_id", [lesson.id for lesson in registry.all_lessons()])
def test_the_main_plot_is_on_screen_without_scrolling(
    big: Any, lab: tools.LabServer, lesson_id: str
) -> None:
    lesson = registry.get(lesson_id)
    page, session = open_tab(big, lab, lesson_id)
    try:
        rect = wait_for(
            lambda: page.evaluate(
                """(title) => {
                  for (const u of document.querySelectorAll(".uplot")) {
                    const t = u.querySelector(".u-title");
                    if (!t || t.textContent.trim() !== title) continue;
                    const c = u.querySelector("canvas").getBoundingClientRect();
                    return {left: c.left, top: c.top, right: c.right, bottom: c.bottom,
                            vw: innerWidth, vh: innerHeight, sy: scrollY};
                  }
                  return null; }""",
                lesson.main_plot,
            ),
            f"the main plot {lesson.main_plot!r}",
        )
        assert rect["sy"] == 0
        assert 0 <= rect["left"] and rect["right"] <= rect["vw"]
        assert 0 <= rect["top"] and rect["bottom"] <= rect["vh"], rect
        assert rect["right"] - rect["left"] >= 300 and rect["bottom"] - rect["top"] >= 200, rect
        # the run buttons and the first exercise are on the same screen
        for name in ("Restart", "Check"):
            b = page.get_by_role("button", name=name, exact=True).bounding_box()
            assert b is not None and 0 <= b["y"] and b["y"] + b["height"] <= VIEW["height"], name
        # and it draws its curves: coloured pixels on its canvas (axes and grid are grey). An
        # auto-ranged chart with a NaN in a series used to draw no curve and no y axis at all
        coloured = wait_for(
            lambda: page.evaluate(
                """(title) => {
                  for (const u of document.querySelectorAll(".uplot")) {
                    const t = u.querySelector(".u-title");
                    if (!t || t.textContent.trim() !== title) continue;
                    const c = u.querySelector("canvas");
                    const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
                    let n = 0;
                    for (let i = 0; i < d.length; i += 4) {
                      const hi = Math.max(d[i], d[i + 1], d[i + 2]);
                      const lo = Math.min(d[i], d[i + 1], d[i + 2]);
                      if (d[i + 3] > 200 && hi - lo > 80) n++;
                    }
                    return n >= 40 ? n : null;
                  }
                  return null; }""",
                lesson.main_plot,
            ),
            f"curves drawn in the main plot {lesson.main_plot!r}",
        )
        assert coloured >= 40
    finally:
        page.close()


def test_the_trailer_chart_goes_on_after_switching_tabs(big: Any, lab: tools.LabServer) -> None:
    """Issue 14, item 3: Lesson -> Controls left the trailer's whole-run chart frozen at 0-2 s.
    After two round trips through the Lesson tab, every chart on the Controls tab still changes
    while the run goes on."""
    page, session = open_tab(big, lab, "trailer")
    try:
        run = session.own_run
        run.play()
        wait_for(lambda: run.t >= 2.0, "2 s of simulated time")
        for name in ("Lesson", "Controls", "Lesson", "Controls"):
            page.get_by_role("tab", name=name, exact=True).click()
            time.sleep(0.5)
        t0 = run.t
        before = dict(page.evaluate(PLOT_SUMS_JS))
        wait_for(lambda: run.t >= t0 + 3.0, "3 more seconds")
        time.sleep(0.5)  # the next slow frame has been drawn
        after = dict(page.evaluate(PLOT_SUMS_JS))
        whole = [k for k in after if k != registry.get("trailer").main_plot]
        assert whole, f"no chart besides the main plot on the Controls tab: {list(after)}"
        for title in whole:
            assert after[title] is not None, f"{title!r} not drawn after the tab switches"
            assert after[title] != before.get(title), f"{title!r} froze after the tab switches"
    finally:
        page.close()


def test_restart_keeps_the_parameters_and_defaults_restores_them(
    big: Any, lab: tools.LabServer
) -> None:
    lesson = registry.get("ackermann")
    page, session = open_tab(big, lab, lesson.id)
    try:
        p = lesson.param("wheelbase")
        _, box = slider_parts(page, f"{p.label} ({p.shown_unit})")
        box.fill("2.3", force=True)
        box.press("Enter")
        wait_for(lambda: abs(session.run.params["wheelbase"] - 2.3) < 1e-9, "wheelbase 2.3")
        page.get_by_role("button", name="Play", exact=True).click(force=True)
        wait_for(lambda: session.run.t > 1.0, "the run to go on")
        page.get_by_role("button", name="Restart", exact=True).click(force=True)
        wait_for(lambda: session.run.t < 0.9, "t back to 0")
        assert session.run.playing and abs(session.run.params["wheelbase"] - 2.3) < 1e-9
        assert float(box.input_value()) == 2.3
        page.get_by_role("button", name="Defaults", exact=True).click(force=True)
        wait_for(lambda: session.run.params == lesson.defaults(), "the defaults")
        assert not session.run.playing
        wait_for(lambda: float(box.input_value()) == 1.2, "the box to show 1.2 m again")
    finally:
        page.close()


def test_check_says_not_yet_then_yes(big: Any, lab: tools.LabServer) -> None:
    """rolling-disk's first exercise, judged on the student's own run in the page."""
    lesson = registry.get("rolling-disk")
    page, session = open_tab(big, lab, lesson.id)
    try:
        session.own_run.reset()
        page.get_by_role("button", name="Check", exact=True).click(force=True)
        wait_for(lambda: "Not yet" in page.inner_text("body"), "a 'Not yet' verdict")
        exercise = lesson.exercises[0]
        assert exercise.prompt.split()[0] in page.inner_text("body")
        PASSING[lesson.id](session.own_run)
        page.get_by_role("button", name="Check", exact=True).click(force=True)
        wait_for(lambda: "Yes, because" in page.inner_text("body"), "a 'Yes, because' verdict")
    finally:
        page.close()


def _rolling_disk_pass(run: Any) -> None:
    """A full circle of radius v/ω = 2 m back to the start (the first exercise)."""
    run.set(v=1.0, omega=0.5)
    run.play()
    run.advance(13.0)
    run.pause()


PASSING = {"rolling-disk": _rolling_disk_pass}
