"""The live lab's frame scheduling: charts on slow frames, and the per-tab stride under load."""

from __future__ import annotations

from typing import Any

import msgspec
import numpy as np

from wmr_lab.serve import door, live


class FakeGui:
    def __init__(self) -> None:
        self.sent: list = []

    def add_uplot(self, data, series, **kw):
        gui = self

        class Handle:
            def __setattr__(self, name, value):
                gui.sent.append((name, value))

        return Handle()


def test_chart_data_waits_for_a_slow_frame_and_the_last_value_arrives():
    gui = FakeGui()
    view = live.ViewContext(scene=None, gui=gui)
    plot = view.add_plot("t", "x", [("y", (1, 2, 3))])
    gui.sent.clear()
    view.slow_frame = False
    for k in range(3):  # fast frames: kept, not sent
        plot.data = (np.arange(3.0), np.full(3, float(k)))
    assert gui.sent == [] and view.plots_waiting
    assert float(plot.data[1][0]) == 2.0  # reads see the newest value
    view.send_plots()  # the next slow frame sends only the newest
    data = [value for name, value in gui.sent if name == "data"]
    assert len(data) == 1 and float(data[0][1][0]) == 2.0
    assert not view.plots_waiting
    view.slow_frame = True
    plot.data = (np.arange(3.0), np.zeros(3))  # slow frame: sent at once
    assert len([1 for name, _ in gui.sent if name == "data"]) == 2 and not view.plots_waiting


def test_a_chart_can_take_its_y_range_from_its_finite_values():
    """uPlot's auto range with a NaN in a series (a marker shown at one x only) draws nothing:
    Ackermann's main plot was empty. With ``y_range="data"`` the range is worked out from the
    finite values, padded, and sent again only when the values leave it; other charts keep
    uPlot's own auto range (a chart whose x grows needs it) or their fixed one."""
    gui = FakeGui()
    view = live.ViewContext(scene=None, gui=gui)
    plot = view.add_plot("t", "φ (°)", [("cot", (1, 2, 3)), ("now", (4, 5, 6))], y_range="data")
    gui.sent.clear()
    x = np.linspace(-40, 40, 9)
    marker = np.where(np.arange(9) == 6, 0.5, np.nan)
    plot.data = (x, np.linspace(0.2, 0.6, 9), marker)
    scales = [value for name, value in gui.sent if name == "scales"]
    assert len(scales) == 1
    lo, hi = scales[0]["y"]["range"]
    assert scales[0]["y"]["auto"] is False and scales[0]["x"]["auto"] is True
    assert np.isfinite([lo, hi]).all() and lo < 0.2 and hi > 0.6 and hi - lo < 0.5
    plot.data = (x, np.linspace(0.25, 0.55, 9), marker)  # inside, most of it: kept
    assert len([1 for name, _ in gui.sent if name == "scales"]) == 1
    plot.data = (x, np.full(9, 0.667), np.full(9, np.nan))  # constant: a padded range round it
    lo, hi = [value for name, value in gui.sent if name == "scales"][-1]["y"]["range"]
    assert lo < 0.667 < hi and hi - lo > 0.05
    for other in ((0.0, 1.0), None):  # a fixed range, and uPlot's own: left alone
        chart = view.add_plot("f", "t", [("y", (1, 2, 3))], y_range=other)
        gui.sent.clear()
        chart.data = (x, marker)
        assert [name for name, _ in gui.sent] == ["data"]


class FakeTicks:
    """The sim loop's measurements, made up: ``tabs`` private tabs whose runs cost ``physics``
    seconds of stepping per simulated second each, and whose turns cost ``fast`` seconds (a
    scene-only frame) or ``slow`` seconds (with readouts and charts, every SLOW_PERIOD), fed
    to ``Lab._adapt_stride`` tick by tick at whatever stride the lab chose. A tick lasts the
    frame period, or its work when that is longer (the loop falls behind). No clock, no
    threads: the timings are the model's."""

    def __init__(self, lab, tabs, physics, fast, slow, other=0.0, noise=0.0, seed=0):
        self.lab, self.tabs = lab, tabs
        self.physics, self.fast, self.slow, self.other = physics, fast, slow, other
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.tick = 0
        self.t = 0.0  # the "wall clock", in s
        self.last_turn = [0.0] * tabs
        self.last_slow = [-1.0] * tabs
        self.wall_dt = 1.0 / live.FRAME_HZ
        self.strides: list[int] = []

    def true_load(self, stride: int) -> float:
        """The frame-period fraction a tick takes at ``stride``, from the costs themselves."""
        per_tick = 1.0 / live.FRAME_HZ
        slow_rate = live._slow_share(stride)
        draws = (1 / stride - slow_rate) * self.fast + slow_rate * self.slow
        return self.tabs * (self.physics + draws / per_tick) + self.other / per_tick

    def run(self, n, scale=1.0):
        for _ in range(n):
            self.step(scale)
        return self.lab.stride

    def step(self, scale=1.0):
        k = self.lab.stride
        cost = live.TickCost(wall_dt=self.wall_dt, tabs=self.tabs)

        def jitter():
            return scale * (1.0 + self.noise * self.rng.uniform(-1.0, 1.0))

        for i in range(self.tabs):
            if (self.tick + i) % k:
                continue
            dt = min(self.t - self.last_turn[i], 0.1) if self.tick else self.wall_dt
            self.last_turn[i] = self.t
            cost.physics_s += self.physics * dt * jitter()
            if self.t - self.last_slow[i] >= live.SLOW_PERIOD - 1e-9:
                self.last_slow[i] = self.t
                cost.slow_turns += 1
                cost.slow_s += self.slow * jitter()
            else:
                cost.fast_turns += 1
                cost.fast_s += self.fast * jitter()
        cost.other_s = self.other * jitter()
        work = cost.physics_s + cost.fast_s + cost.slow_s + cost.other_s
        self.lab._adapt_stride(cost)
        self.wall_dt = max(1.0 / live.FRAME_HZ, work)
        self.t += self.wall_dt
        self.tick += 1
        self.strides.append(self.lab.stride)


def old_rule_stride(ticks: FakeTicks, stride: int) -> int:
    """Where the old rule (smoothed busy time, busy * k / (k - 1) projected) settles from
    ``stride`` for the true load of ``ticks``: the loop it replaced, on steady ticks."""
    busy = ticks.true_load(stride)
    while stride > 1 and busy * stride / (stride - 1) < live.BUSY_LOW:
        stride -= 1
        busy = ticks.true_load(stride)
    return stride


def test_stride_rises_under_load_and_falls_back_when_it_goes():
    lab = live.Lab(lessons=[])
    assert lab.stride == 1
    # drawing only: 10 tabs at 0.95 of the frame period at stride 1
    ticks = FakeTicks(lab, 10, physics=0.0, fast=1.5e-3, slow=1.7e-3)
    assert 0.9 < ticks.true_load(1) < 1.0
    assert ticks.run(200) == 2
    assert 0.4 < lab.pace.load() < live.BUSY_LOW  # about half the drawing
    heavy = FakeTicks(lab, 30, physics=0.0, fast=4e-3, slow=5e-3)  # every tab at the floor rate
    assert heavy.run(200) == live.MAX_STRIDE
    assert FakeTicks(lab, 1, physics=0.0, fast=1e-4, slow=2e-4).run(400) == 1  # the tabs leave


def test_a_light_load_returns_to_every_frame_after_a_spike():
    """The stuck case: 10 tabs, physics 0.35 and drawing 0.3 of the frame period at stride 1.
    The old rule, back at stride 4 after a spike, stopped at 2 for good (0.53 of the period
    there, "projected" 1.06 at stride 1, where the true load is 0.65)."""
    lab = live.Lab(lessons=[])
    ticks = FakeTicks(lab, 10, physics=0.035, fast=0.4e-3, slow=0.8e-3, noise=0.1)
    assert abs(ticks.true_load(1) - 0.65) < 0.01
    assert old_rule_stride(ticks, live.MAX_STRIDE) == 2  # what the old rule did
    assert ticks.run(300) == 1
    assert abs(lab.pace.load(1) - ticks.true_load(1)) < 0.05  # the model predicts it
    for stride in (2, 3, live.MAX_STRIDE):
        assert abs(lab.pace.load(stride) - ticks.true_load(stride)) < 0.05, stride
    assert ticks.run(30, scale=3.0) == live.MAX_STRIDE  # a spike: everything 3x for 1/2 s
    mark = len(ticks.strides)
    ticks.run(600)
    after = ticks.strides[mark:]
    back = after.index(1)  # back to every frame within a bounded number of ticks ...
    assert back <= 300, back
    assert set(after[back:]) == {1}  # ... and stays there


def test_a_real_overload_keeps_the_stride_up():
    lab = live.Lab(lessons=[])
    # 30 tabs of the same costs: 1.95 of the frame period at stride 1, 1.4 even at stride 4
    ticks = FakeTicks(lab, 30, physics=0.035, fast=0.4e-3, slow=0.8e-3, noise=0.1, seed=1)
    assert ticks.true_load(live.MAX_STRIDE) > 1.0
    ticks.run(100)
    assert set(ticks.strides[60:]) == {live.MAX_STRIDE}
    assert set(ticks.strides[60:] + [ticks.run(1000)]) == {live.MAX_STRIDE}
    assert set(ticks.strides[100:]) == {live.MAX_STRIDE}
    # drawing-bound: 0.94 at stride 1, 0.58 at stride 2: stays at 2, never tries 1 again
    lab = live.Lab(lessons=[])
    ticks = FakeTicks(lab, 10, physics=0.01, fast=1.2e-3, slow=2e-3, noise=0.1, seed=2)
    assert live.BUSY_HIGH < ticks.true_load(1) < 1.0 and ticks.true_load(2) < live.BUSY_LOW
    ticks.run(1000)
    assert ticks.strides.index(2) < 100
    assert set(ticks.strides[100:]) == {2}


def test_a_steady_load_near_the_thresholds_does_not_flip_the_stride():
    # 0.80 of the frame period at stride 1: between BUSY_LOW and BUSY_HIGH
    lab = live.Lab(lessons=[])
    ticks = FakeTicks(lab, 10, physics=0.05, fast=0.4e-3, slow=0.8e-3, noise=0.2, seed=3)
    assert live.BUSY_LOW < ticks.true_load(1) < live.BUSY_HIGH
    ticks.run(2000)
    assert set(ticks.strides) == {1}  # fits: kept at every frame, never backed off
    ticks.run(30, scale=3.0)  # a spike backs it off ...
    mark = len(ticks.strides)
    ticks.run(2000)
    after = ticks.strides[mark:]
    # ... and at stride 1 it would be over BUSY_LOW: it settles one stride up and stays
    changes = sum(a != b for a, b in zip(after, after[1:], strict=False))
    assert after[-1] > 1 and set(after[400:]) == {after[-1]}, set(after[400:])
    assert changes <= live.MAX_STRIDE - 1, changes  # straight down, no back and forth
    # just under BUSY_HIGH: stays at every frame
    lab = live.Lab(lessons=[])
    ticks = FakeTicks(lab, 10, physics=0.054, fast=0.4e-3, slow=0.8e-3, noise=0.2, seed=4)
    assert live.BUSY_HIGH - 0.02 < ticks.true_load(1) < live.BUSY_HIGH
    ticks.run(3000)
    assert set(ticks.strides) == {1}
    # just over BUSY_HIGH: backs off once and stays there
    lab = live.Lab(lessons=[])
    ticks = FakeTicks(lab, 10, physics=0.06, fast=0.4e-3, slow=0.8e-3, noise=0.2, seed=5)
    assert live.BUSY_HIGH < ticks.true_load(1) < live.BUSY_HIGH + 0.06
    ticks.run(3000)
    assert set(ticks.strides[300:]) == {2}
    assert sum(a != b for a, b in zip(ticks.strides, ticks.strides[1:], strict=False)) == 1


def test_only_a_runtime_error_inside_visers_transport_is_a_dropped_frame():
    """viser's message buffer, touched from the sim thread, very rarely races ("deque mutated
    during iteration"): that frame is dropped, the run goes on. Anything else pauses the run."""
    scope: dict = {}
    exec(
        compile(
            "def push():\n    raise RuntimeError('deque mutated')\n", "/x/viser/infra/b.py", "exec"
        ),
        scope,
    )
    exec(
        compile("def bad():\n    raise ValueError('bad value')\n", "/x/viser/infra/b.py", "exec"),
        scope,
    )

    def caught(fn):
        try:
            fn()
        except Exception as exc:  # the test inspects it
            return exc
        raise AssertionError("no exception")

    assert live._transport_glitch(caught(scope["push"]))
    assert not live._transport_glitch(caught(scope["bad"]))  # not a RuntimeError

    def lesson_bug():
        raise RuntimeError("a bug in the lesson")

    assert not live._transport_glitch(caught(lesson_bug))


def test_followers_cameras_ride_in_the_broadcast_until_one_orbits():
    """The class's camera goes to every follower in the frame's broadcast window (no window of
    its own per follower); a follower that orbits keeps its own offset, the others the class's."""
    import asyncio
    import contextlib
    import io
    import threading
    import time

    import viser

    from wmr_lab.lab import registry
    from wmr_lab.tools.client import SyntheticClient, camera_message

    lesson = registry.get("icr")
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    lab = live.Lab(lessons=[lesson])
    server.on_client_connect(lambda client: lab._connect_follower(lesson, client))
    view = live.ClassView(lab, lesson, server)
    run = lab.classroom[lesson.id].run
    run.play()
    loop = asyncio.new_event_loop()
    threading.Thread(target=loop.run_forever, daemon=True).start()

    def on_loop(coro, timeout=10.0):
        return asyncio.run_coroutine_threadsafe(coro, loop).result(timeout)

    url = f"ws://127.0.0.1:{server.get_port()}"
    # an earlier test in the same process may have put the lab's door on viser's servers:
    # come in as the relay does, with a secret the door knows
    secret = "test-followers-broadcast"
    door.register(secret)
    tabs = [
        SyntheticClient(url, decode=True, headers={door.RELAY_HEADER: secret}) for _ in range(2)
    ]
    now = [time.perf_counter()]

    def frames(n):
        for _ in range(n):
            now[0] += 1 / 30
            run.advance_frame(1 / 30)
            view.frame(now[0])
            time.sleep(0.005)
        time.sleep(0.3)

    try:
        for tab in tabs:
            on_loop(tab.connect())
        assert wait_for(lambda: len(server.get_clients()) == 2)
        frames(15)  # joined: each put on the class's view
        marks = [(len(t.messages), len(t.arrivals), len(t.scene_windows)) for t in tabs]
        frames(30)
        offset = np.subtract(*lesson.camera)
        for tab, (k, a, w) in zip(tabs, marks, strict=True):
            looks = [m for m in tab.messages[k:] if m["type"] == "SetCameraLookAtMessage"]
            # the camera follows the moving robot: a move each frame (the server's count is
            # checked below), of which viser may merge a few into one window on a busy machine
            # (13 of 30 arrived in one CI run), and the tab ends where the class's camera is
            assert len(looks) >= 8
            assert np.allclose(looks[-1]["look_at"], view.camera.look, atol=1e-9)
            # every window carries the scene: the camera rides in the broadcast one
            assert len(tab.arrivals) - a == len(tab.scene_windows) - w > 0
        assert view.own_views == 0 and view.camera.camera.sent >= 20
        # tab 1 orbits: its browser reports a camera with another offset at the class's look-at
        look = [float(c) for c in view.camera.look]
        report = camera_message()
        report.update(look_at=look, position=[look[0], look[1] - 3.0, look[2] + 2.0])
        on_loop(tabs[1].send(msgspec.msgpack.encode(report)))
        time.sleep(0.3)
        marks = [len(t.messages) for t in tabs]
        frames(15)
        assert view.own_views == 1
        for tab, k, want in zip(tabs, marks, (offset, (0.0, -3.0, 2.0)), strict=True):
            new = tab.messages[k:]
            pos = [m["position"] for m in new if m["type"] == "SetCameraPositionMessage"]
            looks = [m["look_at"] for m in new if m["type"] == "SetCameraLookAtMessage"]
            assert len(looks) >= 3 and len(pos) == len(looks)  # (a slow reader gets the last)
            assert np.allclose(np.subtract(pos[-1], looks[-1]), want)
    finally:
        for tab in tabs:
            with contextlib.suppress(Exception):
                on_loop(tab.close())
        loop.call_soon_threadsafe(loop.stop)
        door.unregister(secret)
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def wait_for(pred, timeout=10.0):
    import time

    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def test_the_lab_lights_its_scenes_without_shadow_maps_or_environment_map() -> None:
    """Under software WebGL the HDRI stalls the page and each of the default light's three
    shadow cascades is a render of the scene every frame: both off, the default lights on."""
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []

    class Scene:
        def __getattr__(self, name: str) -> Any:
            return lambda *a, **k: calls.append((name, a, k))

    live._light_scene(Scene())
    assert ("configure_environment_map", (None,), {}) in calls
    assert ("configure_default_lights", (True,), {"cast_shadow": False}) in calls
