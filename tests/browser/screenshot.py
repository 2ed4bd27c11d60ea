"""Screenshot a lesson (or the index) in headless Chromium: ``python tests/browser/screenshot.py
<lesson-id|index> <out.png> [--width W --height H --seconds S]``.

Starts a lab (FastAPI index + one viser viewer per lesson) on free ports in 8400-8499, opens the
page in Debian's Chromium through Playwright, waits until the lesson is ready (connected, its
panel built, the ``/robot`` node in the scene), lets the simulation run ``--seconds``, saves a
screenshot and stops everything.

This module is also the browser tests' toolbox (``tests/browser/conftest.py`` imports it):
launching Chromium, starting a lab in-process, waiting for a lesson, reading canvas pixels and
projecting a scene node to the screen.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

REPO = Path(__file__).resolve().parents[2]
if str(REPO) not in sys.path:  # run as a script from anywhere
    sys.path.insert(0, str(REPO))

from wmr_lab.tools.browser import CHROMIUM_ARGS, find_chromium, launch  # noqa: E402, F401
from wmr_lab.tools.ports import free_port_block  # noqa: E402  (needs REPO on sys.path)

READY_TIMEOUT_MS = 45_000


# --- the lab, in this process ---------------------------------------------------------------


@dataclass
class LabServer:
    """A running lab: ``lab`` (viewers + sim loop) and the FastAPI app under uvicorn."""

    lab: Any
    port: int
    server: Any
    thread: threading.Thread

    @property
    def index_url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"

    def viewer_url(self, lesson_id: str) -> str:
        # fixedDpr=1: the client otherwise lowers its pixel ratio while animating under load,
        # and canvas captures would change size between frames.
        return self.lab.viewer_url(lesson_id) + "?fixedDpr=1"

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)
        self.lab.stop()


def start_lab(lessons: Sequence[Any] | None = None, port_range: range | None = None) -> LabServer:
    """Start the lab as ``serve.py`` serves it (Lab + app + uvicorn, on a background thread) on a
    free loopback port: the one port for the index, the API and the viewers."""
    from wmr_lab.lab import registry
    from wmr_lab.tools.served import serve_lab

    lessons = tuple(lessons if lessons is not None else registry.all_lessons())
    served = serve_lab(lessons, free_port_block(1, within=port_range))
    return LabServer(served.lab, served.port, served.server, served.thread)


# --- the browser ----------------------------------------------------------------------------

LOCAL_HOSTS = {"127.0.0.1"}


def is_local(url: str) -> bool:
    """True for URLs served by this machine's loopback (blob:/data:/about: stay in the page)."""
    if url.startswith(("data:", "about:")):
        return True
    if url.startswith("blob:"):
        url = url[len("blob:") :]
    parts = urlsplit(url)
    return parts.scheme in ("http", "https", "ws", "wss") and parts.hostname in LOCAL_HOSTS


READY_JS = """() => {
  const m = window.__viserMutable;
  return !!m && !document.body.innerText.includes("Connecting...")
    && !!m.nodeRefFromName && !!m.nodeRefFromName["/robot"] && !!m.camera && !!m.canvas;
}"""


def wait_ready(page: Any, timeout_ms: int = READY_TIMEOUT_MS) -> None:
    """Connected, the session's panel built (its Pause button) and the robot in the scene."""
    page.wait_for_function(READY_JS, timeout=timeout_ms)
    page.get_by_role("button", name="Pause", exact=True).wait_for(timeout=timeout_ms)
    close_notifications(page)
    install_canvas_tools(page)


def close_notifications(page: Any) -> None:
    """Close viser's "Software WebGL rendering detected" toast (and any other), and keep later
    ones out of sight: they sit over the canvas in screenshots."""
    buttons = page.locator(".mantine-Notification-closeButton")
    for k in range(buttons.count()):
        with contextlib.suppress(Exception):
            buttons.nth(k).click(timeout=1000, force=True)
    page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")


CANVAS_JS = """() => {
  if (window.__wmrCanvas) return;
  const scratch = document.createElement("canvas");
  const grab = (x = 0, y = 0, w = null, h = null) => {
    const src = window.__viserMutable.canvas;
    scratch.width = src.width; scratch.height = src.height;
    const ctx = scratch.getContext("2d", {willReadFrequently: true});
    ctx.clearRect(0, 0, src.width, src.height);
    ctx.drawImage(src, 0, 0);
    return ctx.getImageData(x, y, w ?? src.width, h ?? src.height);
  };
  const refs = {};
  window.__wmrCanvas = {
    digest() {  // FNV-1a over the RGBA words, with the size
      const d = grab(); const u = new Uint32Array(d.data.buffer);
      let h = 2166136261 >>> 0;
      for (let i = 0; i < u.length; i++) h = Math.imul(h ^ u[i], 16777619) >>> 0;
      return `${d.width}x${d.height}:${h}`;
    },
    keep(name) { refs[name] = grab(); },
    diff(name, threshold) {  // pixels whose largest RGBA channel change exceeds threshold
      const a = refs[name], b = grab();
      if (a.width !== b.width || a.height !== b.height) return -1;
      let n = 0;
      for (let i = 0; i < a.data.length; i += 4) {
        const m = Math.max(Math.abs(a.data[i] - b.data[i]), Math.abs(a.data[i + 1] - b.data[i + 1]),
          Math.abs(a.data[i + 2] - b.data[i + 2]), Math.abs(a.data[i + 3] - b.data[i + 3]));
        if (m > threshold) n++;
      }
      return n;
    },
    region(x, y, w, h) {
      const d = grab(x, y, w, h);
      let s = "";
      for (let i = 0; i < d.data.length; i += 0x8000)
        s += String.fromCharCode.apply(null, d.data.subarray(i, i + 0x8000));
      return {w: d.width, h: d.height, data: btoa(s)};
    },
  };
}"""


def install_canvas_tools(page: Any) -> None:
    """Define ``window.__wmrCanvas`` (digest / keep / diff / region of the 3D canvas)."""
    page.evaluate(CANVAS_JS)


def canvas_digest(page: Any) -> str:
    """A hash of the canvas pixels and size (cheap: nothing large leaves the page)."""
    return page.evaluate("() => window.__wmrCanvas.digest()")


def keep_canvas(page: Any, name: str) -> None:
    page.evaluate("(n) => window.__wmrCanvas.keep(n)", name)


def canvas_diff(page: Any, name: str, threshold: int = 24) -> int:
    """Pixels that changed by more than ``threshold`` since ``keep_canvas(name)`` (-1: resized)."""
    return page.evaluate("([n, t]) => window.__wmrCanvas.diff(n, t)", [name, threshold])


def canvas_region(page: Any, x: int, y: int, w: int, h: int) -> np.ndarray:
    """The 3D canvas's own pixels in a box, (h, w, 3) uint8 composited over the white page
    (the canvas keeps its drawing buffer and is transparent where nothing is drawn)."""
    out = page.evaluate("([x, y, w, h]) => window.__wmrCanvas.region(x, y, w, h)", [x, y, w, h])
    rgba = np.frombuffer(base64.b64decode(out["data"]), dtype=np.uint8)
    rgba = rgba.reshape(out["h"], out["w"], 4).astype(np.float64)
    alpha = rgba[:, :, 3:4] / 255.0
    rgb = rgba[:, :, :3] * alpha + 255.0 * (1.0 - alpha)
    return np.rint(rgb).astype(np.uint8)


def canvas_size(page: Any) -> tuple[int, int]:
    w, h = page.evaluate(
        "() => [window.__viserMutable.canvas.width, window.__viserMutable.canvas.height]"
    )
    return int(w), int(h)


PROJECT_JS = """(name) => {
  const m = window.__viserMutable;
  const obj = m.nodeRefFromName[name];
  if (!obj) return null;
  obj.updateWorldMatrix(true, false);
  const p = new obj.position.constructor();
  obj.getWorldPosition(p);
  const world = [p.x, p.y, p.z];
  p.project(m.camera);
  const c = m.canvas;
  return {world, ndc: [p.x, p.y, p.z], x: (p.x + 1) / 2 * c.width, y: (1 - p.y) / 2 * c.height,
          w: c.width, h: c.height};
}"""


def project_node(page: Any, name: str = "/robot") -> dict[str, Any] | None:
    """Where the node's origin is on the canvas, in canvas pixels (None if no such node)."""
    return page.evaluate(PROJECT_JS, name)


BOX_JS = """([name, exclude, lines]) => {
  const m = window.__viserMutable;
  const root = m.nodeRefFromName[name];
  if (!root) return null;
  root.updateWorldMatrix(true, true);
  const skip = new Set(exclude.map((n) => m.nodeRefFromName[n]).filter(Boolean));
  const V = root.position.constructor;
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity, n = 0;
  const walk = (o, f) => { if (skip.has(o)) return; f(o); for (const c of o.children) walk(c, f); };
  walk(root, (o) => {
    // solid meshes only: lines (a construction line reaching the ICR) and labels are not the body
    if (!o.isMesh || (!lines && (o.isLineSegments2 || o.isLine2)) || !o.geometry || !o.visible) return;
    if (!o.geometry.boundingBox) o.geometry.computeBoundingBox();
    const b = o.geometry.boundingBox;
    if (!b || !isFinite(b.min.x)) return;
    for (const cx of [b.min.x, b.max.x]) for (const cy of [b.min.y, b.max.y])
      for (const cz of [b.min.z, b.max.z]) {
        const p = new V(cx, cy, cz).applyMatrix4(o.matrixWorld).project(m.camera);
        x0 = Math.min(x0, p.x); x1 = Math.max(x1, p.x); y0 = Math.min(y0, p.y); y1 = Math.max(y1, p.y);
        n += 1;
      }
  });
  if (!n) return null;
  const c = m.canvas, r = c.getBoundingClientRect();
  return {left: (x0 + 1) / 2 * r.width, right: (x1 + 1) / 2 * r.width,
          top: (1 - y1) / 2 * r.height, bottom: (1 - y0) / 2 * r.height,
          width: r.width, height: r.height, canvas_left: r.left, canvas_top: r.top};
}"""


def node_box(
    page: Any, name: str = "/robot", exclude: Sequence[str] = (), lines: bool = False
) -> dict[str, float] | None:
    """The node's screen box (CSS px within the canvas: left/right/top/bottom) and the canvas's
    size and place on the page: the corners of every solid mesh's bounding box under it (not
    lines or labels unless ``lines``, nor the subtrees named in ``exclude``), projected
    through the page's camera."""
    return page.evaluate(BOX_JS, [name, list(exclude), lines])


CAMERA_JS = """() => {
  const c = window.__viserMutable.camera;
  return [...c.position.toArray(), ...c.quaternion.toArray()];
}"""


def camera_pose(page: Any) -> list[float]:
    return page.evaluate(CAMERA_JS)


# --- the CLI --------------------------------------------------------------------------------


@contextlib.contextmanager
def browser_page(width: int, height: int) -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch(pw)
        try:
            context = browser.new_context(viewport={"width": width, "height": height})
            yield context.new_page()
        finally:
            browser.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("lesson", help="a lesson id, or 'index' for the lesson index page")
    parser.add_argument("out", type=Path, help="PNG file to write")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=760)
    parser.add_argument("--seconds", type=float, default=3.0, help="let the lesson run first")
    args = parser.parse_args(argv)

    from wmr_lab.lab import registry

    ids = registry.lesson_ids()
    if args.lesson != "index" and args.lesson not in ids:
        print(f"unknown lesson {args.lesson!r}; known: index, {', '.join(ids)}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    server = start_lab(port_range=range(8400, 8500))
    try:
        with browser_page(args.width, args.height) as page:
            if args.lesson == "index":
                page.goto(server.index_url)
                page.locator("li.card[data-lesson]").first.wait_for()
                page.wait_for_load_state("networkidle")
            else:
                # antialiased as on a GPU (the page turns it off under software WebGL)
                page.goto(server.viewer_url(args.lesson) + "&aa=1")
                wait_ready(page)
                ready = time.perf_counter() - t0
                print(f"ready after {ready:.1f} s")
                page.wait_for_timeout(args.seconds * 1000)
                close_notifications(page)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.out))
    finally:
        server.stop()
    print(f"wrote {args.out} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
