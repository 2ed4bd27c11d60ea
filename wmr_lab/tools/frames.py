"""Frame budget in a real browser: ``python -m wmr_lab.tools.frames [--seconds S] [--changes N]``.

For every lesson, at 1280×800 with ``?fixedDpr=1``, in headless Chromium (Debian's, software
WebGL) against a lab served in this process:

* **frame rate while running**: requestAnimationFrame callbacks per second over ``S`` seconds,
  set against a *reference page* measured in the same run: a bare viser server with only the
  grid and a panel (what the browser costs before any lesson draws anything);
* **typed value → scene**: with the run paused, a value typed into the first slider's number
  box (Playwright's ``fill``) until the first animation frame in which a scene node (its
  transform, visibility or geometry) differs, or a plot's pixels for a lesson whose change shows
  only in a plot: p50 / p95 over ``N`` changes.

Measured, never asserted: the machine is shared, the figures are for the benchmark report.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

VIEW = {"width": 1280, "height": 800}

FPS_JS = """(ms) => new Promise((done) => {
  let n = 0; const t0 = performance.now();
  const tick = () => { n += 1; const t = performance.now();
    if (t - t0 < ms) requestAnimationFrame(tick); else done(n / ((t - t0) / 1000)); };
  requestAnimationFrame(tick);
})"""

# Each uPlot chart's title and a strided checksum of its canvas's pixels (null: not drawn).
PLOT_SUMS_JS = """() => [...document.querySelectorAll(".uplot")].map((u) => {
  const c = u.querySelector("canvas"), t = u.querySelector(".u-title");
  if (!c || !c.width || !c.height) return [t ? t.textContent : "", null];
  const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
  let h = 0;
  for (let i = 0; i < d.length; i += 37) h = (h * 31 + d[i]) | 0;
  return [t ? t.textContent : "", h]; })"""

# A per-frame fingerprint of the scene: every node's world matrix, visibility and geometry id;
# with ``plots``, the charts' pixel checksums too (a paused change may show only there, e.g.
# slip-curve's μ_τ(λ) curve; a canvas readback, so only when needed).
WATCH_JS = (
    """(plots) => {
  const m = window.__viserMutable;
  const plotSums = """
    + PLOT_SUMS_JS
    + """;
  const print = () => {
    let s = "";
    for (const [name, o] of Object.entries(m.nodeRefFromName)) {
      if (!o) continue;
      o.updateWorldMatrix(true, false);
      s += name + (o.visible ? 1 : 0) + o.matrixWorld.elements.map((e) => e.toFixed(5)).join();
      o.traverse((c) => { if (c.geometry) s += c.geometry.uuid; });
    }
    return plots ? s + JSON.stringify(plotSums()) : s;
  };
  // one watcher per page (each call of this script replaces the last one's state and loop)
  const token = {};
  window.__wmrWatch = { base: print(), since: null, changedAt: null, token };
  const tick = () => {
    const w = window.__wmrWatch;
    if (w.token !== token) return;
    if (w.since !== null && w.changedAt === null && print() !== w.base) w.changedAt = performance.now();
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}"""
)


REFERENCE = """
import math, sys, threading, time, viser
server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
server.scene.configure_environment_map(None)
server.scene.add_grid("/grid", width=40.0, height=40.0)
server.gui.configure_theme(show_share_button=False, control_width="large")
server.gui.add_slider("A slider", min=0.0, max=1.0, step=0.1, initial_value=0.5)
server.gui.add_markdown("A panel with a slider and this text.")
if "moving" in sys.argv:  # one box moved 30 times a second: the page draws every frame
    box = server.scene.add_box("/box", dimensions=(0.5, 0.5, 0.5), color=(200, 60, 60))
    def move():
        k = 0
        while True:
            k += 1
            box.position = (math.sin(k / 30), 0.0, 0.25)
            time.sleep(1 / 30)
    threading.Thread(target=move, daemon=True).start()
print("PORT", server.get_port(), flush=True)
sys.stdin.read()
"""


def _reference_server(moving: bool = False) -> tuple[Any, int]:
    """A viser server with only the grid and a panel (the browser's baseline frame rate), in a
    process of its own: this process's viser servers sit behind the lab's door. ``moving``: with
    one box that moves (so the page draws every frame, as a running lesson does)."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-c", REFERENCE, *(["moving"] if moving else [])],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("PORT"):
            return proc, int(line.split()[1])
    raise RuntimeError("the reference viser server did not start")


def _open(context: Any, url: str, ready_js: str) -> Any:
    page = context.new_page()
    page.goto(url, wait_until="commit")
    page.wait_for_function(ready_js, timeout=60_000)
    for button in page.locator(".mantine-Notification-closeButton").all():
        button.click(force=True)
    return page


def _latencies(page: Any, session: Any, lesson: Any, changes: int) -> list[float]:
    """ms from typing a value to the first frame whose scene differs (run paused)."""
    p = next((p for p in lesson.params if p.kind == "float"), None)
    if p is None:
        return []
    label = f"{p.label} ({p.shown_unit})" if p.shown_unit else p.label
    uid = page.evaluate(
        """(t) => { const l = [...document.querySelectorAll("label")]
              .filter((l) => l.textContent.trim() === t); return l.length ? l[0].htmlFor : null; }""",
        label,
    )
    if uid is None:
        return []
    box = page.locator(f'[id="{uid}"]').locator("xpath=..").locator("input:not([type=hidden])")
    s = p.display_scale
    lo, hi = p.min * s, p.max * s
    values = [lo + (hi - lo) * f for f in (0.3, 0.7)]
    out: list[float] = []
    plots = False  # watch the scene; the plots too once a change showed nowhere in the scene
    k = 0
    while k < changes:
        session.run.pause()
        time.sleep(0.4)  # the last change has been drawn
        page.evaluate(WATCH_JS, plots)
        page.evaluate("() => { window.__wmrWatch.since = performance.now(); }")
        box.fill(f"{values[k % 2]:.3f}", force=True)
        k += 1
        try:
            page.wait_for_function("() => window.__wmrWatch.changedAt !== null", timeout=10_000)
        except Exception:  # no visible change within 10 s: reported as 10 s
            if not plots and not out:  # the first change: its effect may be in a plot
                plots, changes = True, changes + 1  # (and the next value differs from it)
                continue
            out.append(10_000.0)
            continue
        out.append(page.evaluate("() => window.__wmrWatch.changedAt - window.__wmrWatch.since"))
    return out


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, max(0, round(q * (len(xs) - 1))))] if xs else float("nan")


def measure(
    seconds: float = 5.0, changes: int = 10, only: list[str] | None = None
) -> dict[str, Any]:
    """The frame-budget table: reference fps, and per lesson fps, ratio and typed-value ms
    (for the lessons in ``only``, or every lesson)."""
    from playwright.sync_api import sync_playwright

    from wmr_lab.lab import registry
    from wmr_lab.tools.browser import launch
    from wmr_lab.tools.served import serve_lab

    lessons = [registry.get(i) for i in only] if only else registry.all_lessons()
    reference, ref_port = _reference_server()
    served = serve_lab(lessons)
    rows: list[dict[str, Any]] = []
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            context = browser.new_context(viewport=VIEW)
            ref_url = f"http://127.0.0.1:{ref_port}/?fixedDpr=1"
            ready = "() => !!window.__viserMutable && !!window.__viserMutable.canvas"
            page = _open(context, ref_url, ready)
            time.sleep(2.0)
            ref_fps = [page.evaluate(FPS_JS, seconds * 1000)]
            page.close()
            moving, moving_port = _reference_server(moving=True)
            try:
                page = _open(context, f"http://127.0.0.1:{moving_port}/?fixedDpr=1", ready)
                time.sleep(2.0)
                moving_fps = page.evaluate(FPS_JS, seconds * 1000)
                page.close()
            finally:
                moving.kill()
                moving.wait()
            for lesson in lessons:
                print(f"  {lesson.id} …", flush=True)
                url = served.lab.viewer_url(lesson.id) + "?fixedDpr=1"
                page = _open(
                    context,
                    url,
                    "() => !!window.__viserMutable && !!window.__viserMutable.nodeRefFromName"
                    " && !!window.__viserMutable.nodeRefFromName['/robot']",
                )
                deadline = time.monotonic() + 30
                while not served.lab.sessions_of(lesson.id) and time.monotonic() < deadline:
                    time.sleep(0.05)
                session = served.lab.sessions_of(lesson.id)[0]
                session.run.play()
                time.sleep(2.0)
                fps = page.evaluate(FPS_JS, seconds * 1000)
                lat = _latencies(page, session, lesson, changes)
                rows.append(
                    {
                        "lesson": lesson.id,
                        "fps": fps,
                        "p50_ms": statistics.median(lat) if lat else float("nan"),
                        "p95_ms": _pct(lat, 0.95),
                        "changes": len(lat),
                    }
                )
                page.close()
                # the reference again between lessons: the machine's load drifts
                page = _open(context, ref_url, ready)
                time.sleep(1.0)
                ref_fps.append(page.evaluate(FPS_JS, seconds * 1000))
                page.close()
            browser.close()
    finally:
        reference.kill()
        reference.wait()
        served.stop()
    ref = statistics.median(ref_fps)
    for row in rows:
        row["ratio"] = row["fps"] / ref if ref > 0 else float("nan")
    return {
        "reference_fps": ref,
        "reference_samples": ref_fps,
        "moving_box_fps": moving_fps,
        "rows": rows,
    }


def format_table(res: dict[str, Any]) -> str:
    lines = [
        f"reference page (grid + panel): {res['reference_fps']:.1f} frames/s "
        f"(median of {len(res['reference_samples'])}: "
        + ", ".join(f"{x:.1f}" for x in res["reference_samples"])
        + ")",
        f"the same page with one box moving (drawn every frame): {res['moving_box_fps']:.1f} "
        f"frames/s ({res['moving_box_fps'] / res['reference_fps']:.2f} × reference)",
        "",
        "| lesson | frames/s running | × reference (≥ 0.70) | typed → scene p50 | p95 (< 500 ms) |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in res["rows"]:
        lines.append(
            f"| {r['lesson']} | {r['fps']:.1f} | {r['ratio']:.2f} "
            f"{'✓' if r['ratio'] >= 0.7 else '✗'} | {r['p50_ms']:.0f} ms | "
            f"{r['p95_ms']:.0f} ms {'✓' if r['p95_ms'] < 500 else '✗'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="frame-rate window per page")
    parser.add_argument("--changes", type=int, default=10, help="typed values per lesson")
    parser.add_argument("--only", default="", help="comma-separated lesson ids (default: all)")
    args = parser.parse_args(argv)
    only = [i.strip() for i in args.only.split(",") if i.strip()] or None
    print(format_table(measure(args.seconds, args.changes, only)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
