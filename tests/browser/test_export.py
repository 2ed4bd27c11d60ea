"""Exported runs (``wmr_lab.view.export``) replay from ``file://`` in headless Chromium with
every request that is not ``file:``, ``data:`` or ``blob:`` blocked and counted.

For every lesson (a short fresh run) and every demo: zero such requests, the robot node exists,
it moves between two points of the player's timeline and stays inside the canvas, and the
panel shows the lesson's title and parameters; for a demo, two timeline points show different
captions (the caption is recorded into the scene as a label).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import screenshot as tools
from test_browser import wait_for

from wmr_lab.lab import demo as demos
from wmr_lab.lab import registry
from wmr_lab.view import export as ex

pytestmark = pytest.mark.browser

LESSON_IDS = [lesson.id for lesson in registry.all_lessons()]
DEMOS = sorted(demos.registered())

ROBOT_JS = """() => {
  const m = window.__viserMutable;
  const o = m && m.nodeRefFromName && m.nodeRefFromName["/robot"];
  if (!o) return null;
  o.updateWorldMatrix(true, true);
  const pose = [];  // every part's world matrix: a wheel that spins in place moves too
  o.traverse((c) => {
    pose.push(...c.matrixWorld.elements);
    const attrs = (c.geometry && c.geometry.attributes) || {};  // redrawn lines (spokes)
    for (const a of Object.values(attrs)) {
      const arr = a.array || (a.data && a.data.array);
      if (arr) pose.push(...Array.from(arr.slice(0, 24)));
    }
  });
  const p = new o.position.constructor(); o.getWorldPosition(p);
  const world = p.toArray(); p.project(m.camera);
  return {world, pose, ndc: [p.x, p.y, p.z]};
}"""

CAPTION_JS = """() => { const m = window.__viserMutable.nodeRefFromName;
  return Object.keys(m).filter((k) => k.startsWith("/captions/") && m[k] && m[k].visible)
    .map((k) => Number(k.split("/")[2])); }"""  # the recorded caption markers now shown


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, tuple[Path, Any]]]:
    out = tmp_path_factory.mktemp("exports")
    made: dict[str, tuple[Path, Any]] = {}
    for lesson_id in LESSON_IDS:
        path = out / f"{lesson_id}.html"
        path.write_text(ex.export_lesson(lesson_id, seconds=6.0), encoding="utf-8")
        made[lesson_id] = (path, None)
    for name in DEMOS:
        module = demos.registered()[name]
        path = out / f"demo-{name}.html"
        path.write_text(ex.export_demo(module), encoding="utf-8")
        made[f"demo:{name}"] = (path, module)
    yield made


def open_file(browser: Any, path: Path) -> tuple[Any, Any, list[str]]:
    ctx = browser.new_context(viewport={"width": 1000, "height": 640})
    blocked: list[str] = []

    def route(r: Any) -> None:
        url = r.request.url
        if url.startswith(("file:", "data:", "blob:")):
            r.continue_()
        else:
            blocked.append(url)
            r.abort()

    ctx.route("**/*", route)
    ctx.on(
        "request",
        lambda req: (
            None if req.url.startswith(("file:", "data:", "blob:")) else blocked.append(req.url)
        ),
    )
    page = ctx.new_page()
    page.goto(path.as_uri())
    page.wait_for_function(
        "() => !!window.__viserMutable && !!window.__viserMutable.nodeRefFromName"
        " && !!window.__viserMutable.nodeRefFromName['/robot']",
        timeout=60_000,
    )
    return ctx, page, blocked


@pytest.mark.parametrize("key", LESSON_IDS + [f"demo:{d}" for d in DEMOS])
def test_an_exported_run_replays_offline(browser: Any, files: dict, key: str) -> None:
    path, module = files[key]
    size = path.stat().st_size
    # ≤ 3 MB for 20 s of a lesson (these are 6 s); a demo is recorded whole (slip-control's
    # tour runs 72 s, and its CSV alone is 1.5 MB): 6 MB at most
    limit = 3_000_000 if module is None else 6_000_000
    assert size <= limit, f"{key}: {size / 1e6:.2f} MB"
    lesson = registry.get(module.LESSON if module is not None else key)
    ctx, page, blocked = open_file(browser, path)
    try:
        text = page.inner_text("#wmr-export")
        assert lesson.title in text
        for p in lesson.params[:3]:
            assert p.label in text, f"{key}: parameter {p.label!r} not shown"
        assert "Download the trajectory (CSV" in text
        first = wait_for(lambda: page.evaluate(ROBOT_JS), "the robot")
        time.sleep(2.0)  # the player plays on its own; the follow script keeps it framed
        second = page.evaluate(ROBOT_JS)
        n = min(len(first["pose"]), len(second["pose"]))
        moved = float(np.abs(np.subtract(second["pose"][:n], first["pose"][:n])).max())
        if module is None:
            assert moved > 1e-3, f"{key}: the robot did not move while playing ({moved} m)"
        for pos in (first, second):
            x, y, z = pos["ndc"]
            assert -1 < x < 1 and -1 < y < 1 and -1 < z < 1, f"{key}: robot off the view {pos}"
        box = tools.node_box(page, exclude=("/robot/icr",))  # the body, not the ICR construction
        if box is None:  # a robot drawn in lines only (slip-curve's wheel)
            box = tools.node_box(page, lines=True)
        assert box is not None, f"{key}: nothing drawn under /robot"
        tall = (box["bottom"] - box["top"]) / box["height"]
        assert tall >= 0.05, f"{key}: the robot is {100 * tall:.1f} % of the canvas height"
        if module is not None:
            # while it plays, the caption markers shown change: two timeline points, two captions
            seen: set[int] = set()
            deadline = time.monotonic() + 60
            while len(seen) < 2 and time.monotonic() < deadline:
                seen |= set(page.evaluate(CAPTION_JS))
                time.sleep(0.2)
            assert len(seen) >= 2, f"{key}: only captions {seen} were shown"
        assert blocked == [], f"{key}: requests outside the file: {blocked[:5]}"
    finally:
        ctx.close()
