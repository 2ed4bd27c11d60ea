"""The direct lane (wmr_lab/serve/lane.py): a private tab's own messages sent from the relay's
loop straight down the browser's websocket.

* its windows are byte for byte the windows viser 1.1's own producer sends (pinned);
* it merges and drops as viser's buffer does for one consumer: the newest message of a key
  goes last, a removal takes the pending updates of its entity with it, nothing is sent from
  inside an ``atomic()`` block, a message meant to skip this client is skipped, and a
  connection the tab has moved away from sends nothing;
* a tab through the relay gets its frames this way (viser's own buffer for it stays empty),
  and the sim loop wakes the relay's loop once per tick.
"""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

import numpy as np
import pytest
import zstandard
from viser import _messages as vm
from viser.infra import _async_message_buffer, _infra

from wmr_lab.serve import lane as lane_mod
from wmr_lab.serve.lane import DirectLane, batched_wakes, encode_window
from wmr_lab.tools.client import decode_window, run_coroutine


def _messages() -> list[Any]:
    points = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3) * 0.25
    return [
        vm.SetPositionMessage(name="/robot", position=(1.5, -2.25, 0.0)),
        vm.SetOrientationMessage(name="/robot", wxyz=(0.5, 0.5, 0.5, 0.5)),
        vm.SceneNodeUpdateMessage(name="/trail/0", updates={"points": points}),
        vm.SceneNodeUpdateMessage(name="/trail/1", updates={"colors": np.uint8([1, 2, 3])}),
    ]


def _viser_window(messages: list[Any]) -> bytes:
    """What viser's ``_message_producer`` sends for these messages (one window)."""
    sent: list[bytes] = []

    async def go() -> None:
        loop = asyncio.get_running_loop()
        buffer = _async_message_buffer.AsyncMessageBuffer(loop, persistent_messages=False)
        for m in messages:
            buffer.push(m)

        class Socket:
            async def send(self, data: bytes) -> None:
                sent.append(data)
                buffer.set_done()

        await asyncio.wait_for(_infra._message_producer(Socket(), buffer, 0), 10)  # type: ignore[arg-type]

    run_coroutine(go())  # in a thread of its own: the suite may hold a running loop
    assert len(sent) == 1
    return sent[0]


def test_a_lane_window_is_the_window_viser_sends(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(time, "perf_counter", lambda: 1234.5)  # the window's timestampSec
    ours = encode_window(_messages(), zstandard.ZstdCompressor(level=1))
    theirs = _viser_window(_messages())
    assert ours == theirs
    win = decode_window(ours)
    assert [m["type"] for m in win["messages"]] == [type(m).__name__ for m in _messages()]
    assert win["messages"][0]["position"] == [1.5, -2.25, 0.0]
    assert win["timestampSec"] == 1234.5


class Connection:
    """Just what the lane touches of viser's ``WebsockClientConnection``."""

    def __init__(self, client_id: int = 7) -> None:
        self.client_id = client_id
        self.buffer = type("Buffer", (), {"message_from_id": {}})()

    def get_message_buffer(self) -> Any:
        return self.buffer


class Harness:
    """A lane on a loop of its own thread, as in the relay; windows decoded as they are sent."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.windows: list[dict[str, Any]] = []
        self.sent = threading.Event()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

        async def send(data: bytes) -> None:
            self.windows.append(decode_window(data))
            self.sent.set()

        async def make() -> DirectLane:
            return DirectLane(asyncio.get_running_loop(), send)

        self.lane = asyncio.run_coroutine_threadsafe(make(), self.loop).result(5)
        self.task = asyncio.run_coroutine_threadsafe(self.lane.run(), self.loop)

    def settle(self) -> None:
        """Wait until the lane's loop has run what was scheduled so far (twice: wake, send)."""
        for _ in range(3):
            asyncio.run_coroutine_threadsafe(asyncio.sleep(0.01), self.loop).result(5)

    def names(self) -> list[list[tuple[str, str]]]:
        return [[(m["type"], m.get("name", "")) for m in w["messages"]] for w in self.windows]

    def close(self) -> None:
        self.lane.close()
        self.loop.call_soon_threadsafe(self.lane._wake.set)
        self.task.result(5)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


@pytest.fixture
def harness() -> Any:
    h = Harness()
    yield h
    h.close()


def test_an_attached_connection_sends_down_the_lane_and_merges_as_viser_does(harness) -> None:
    conn = Connection()
    assert harness.lane.attach(conn)
    with conn.atomic():  # one frame: nothing leaves before its end
        conn.queue_message(vm.SetPositionMessage(name="/a", position=(1.0, 0.0, 0.0)))
        conn.queue_message(vm.SetPositionMessage(name="/b", position=(2.0, 0.0, 0.0)))
        conn.queue_message(vm.SetPositionMessage(name="/a", position=(3.0, 0.0, 0.0)))
        harness.settle()
        assert harness.windows == []
    harness.settle()
    assert harness.names() == [[("SetPositionMessage", "/b"), ("SetPositionMessage", "/a")]]
    assert harness.windows[0]["messages"][1]["position"] == [3.0, 0.0, 0.0]  # the newest
    # a removal drops the pending updates of its node; other nodes' stay
    with conn.atomic():
        conn.queue_message(vm.SceneNodeUpdateMessage(name="/c", updates={"visible": False}))
        conn.queue_message(vm.SceneNodeUpdateMessage(name="/d", updates={"visible": True}))
        conn.queue_message(vm.RemoveSceneNodeMessage(name="/c"))
    harness.settle()
    assert harness.names()[1] == [
        ("SceneNodeUpdateMessage", "/d"),
        ("RemoveSceneNodeMessage", "/c"),
    ]
    # a message meant to skip this client is not sent to it
    skip = vm.SetPositionMessage(name="/e", position=(0.0, 0.0, 0.0))
    skip.excluded_self_client = conn.client_id  # type: ignore[assignment]
    conn.queue_message(skip)
    conn.queue_message(vm.SetPositionMessage(name="/f", position=(0.0, 0.0, 1.0)))
    harness.settle()
    assert ("SetPositionMessage", "/e") not in sum(harness.names(), [])
    assert ("SetPositionMessage", "/f") in sum(harness.names(), [])


def test_a_connection_the_tab_left_sends_nothing(harness) -> None:
    old, new = Connection(1), Connection(2)
    assert harness.lane.attach(old)
    asyncio.run_coroutine_threadsafe(harness.lane.finish(), harness.loop).result(5)  # switched
    old.queue_message(vm.SetPositionMessage(name="/old", position=(0.0, 0.0, 0.0)))
    harness.settle()
    assert harness.windows == []
    assert harness.lane.attach(new)
    old.queue_message(vm.SetPositionMessage(name="/old", position=(0.0, 0.0, 0.0)))
    new.queue_message(vm.SetPositionMessage(name="/new", position=(0.0, 0.0, 0.0)))
    harness.settle()
    assert harness.names() == [[("SetPositionMessage", "/new")]]
    harness.lane.close()
    new.queue_message(vm.SetPositionMessage(name="/late", position=(0.0, 0.0, 0.0)))
    harness.settle()
    assert len(harness.windows) == 1


def test_a_connection_viser_already_holds_messages_for_stays_on_vipers_path(harness) -> None:
    conn = Connection()
    conn.buffer.message_from_id = {0: object()}  # the lane could overtake it
    assert not harness.lane.attach(conn)
    assert "queue_message" not in vars(conn)


def test_the_lanes_kicked_in_a_batch_wake_their_loop_once(harness, monkeypatch) -> None:
    conns = [Connection(i) for i in range(5)]
    lanes = [harness.lane] + [
        asyncio.run_coroutine_threadsafe(_make_lane(harness), harness.loop).result(5)
        for _ in range(4)
    ]
    tasks = [asyncio.run_coroutine_threadsafe(x.run(), harness.loop) for x in lanes[1:]]
    for x, c in zip(lanes, conns, strict=True):
        assert x.attach(c)
    calls: list[Any] = []
    real = harness.loop.call_soon_threadsafe

    def counting(*args: Any) -> Any:
        calls.append(args[0])
        return real(*args)

    monkeypatch.setattr(harness.loop, "call_soon_threadsafe", counting)
    with batched_wakes():
        for c in conns:
            with c.atomic():
                c.queue_message(vm.SetPositionMessage(name=f"/{c.client_id}", position=(0, 0, 0)))
        assert calls == []  # not before the batch ends
    assert calls == [lane_mod._wake_all]
    harness.settle()
    assert len(harness.windows) == 5
    for x, t in zip(lanes[1:], tasks, strict=True):
        x.close()
        harness.loop.call_soon_threadsafe(x._wake.set)
        t.result(5)


async def _make_lane(h: Harness) -> DirectLane:
    async def send(data: bytes) -> None:
        h.windows.append(decode_window(data))

    return DirectLane(asyncio.get_running_loop(), send)


def test_a_tab_through_the_relay_gets_its_frames_down_the_lane() -> None:
    """A real lab: a private tab's GUI and frames come down the lane (viser's own buffer for
    it is never used), the tab plays, and a slider change still reaches the scene."""
    from wmr_lab.lab import registry
    from wmr_lab.tools.client import SyntheticClient, wait_until
    from wmr_lab.tools.served import serve_lab

    served = serve_lab([registry.get("icr")])
    try:
        lab = served.lab

        async def go() -> dict[str, Any]:
            stop = asyncio.Event()
            tab = SyntheticClient(served.ws_url("icr"), decode=True)
            task = asyncio.create_task(tab.run(stop))
            try:
                assert await wait_until(lambda: len(lab.sessions_of("icr")) == 1, 30)
                assert await wait_until(lambda: len(tab.scene_windows) > 20, 30)
                slider = tab.gui_element("GuiSliderMessage", "Steering angle φ (°)")
                assert slider is not None, sorted(k[1] for k in tab.gui)
                seen = len(tab.messages)
                await tab.send_gui(str(slider["uuid"]), 25.0)
                assert await wait_until(
                    lambda: lab.sessions_of("icr")[0].own_run.params.steer > 0.4, 10
                )
                return {"tab": tab, "seen": seen, "session": lab.sessions_of("icr")[0]}
            finally:
                stop.set()
                await asyncio.gather(task, return_exceptions=True)

        out = run_coroutine(go())
        tab = out["tab"]
        session = out["session"]
        assert session.direct
        # viser's per-client buffer for this tab never held a message: all went down the lane
        assert session.client._websock_connection.get_message_buffer().message_counter == 0
        names = {m.get("name") for m in tab.messages if m.get("type") == "SetPositionMessage"}
        assert "/robot" in names
        later = tab.messages[out["seen"] :]
        assert any(m.get("type") == "SetOrientationMessage" for m in later)  # it kept driving
    finally:
        served.stop()


def test_a_switch_sends_what_the_old_connection_queued_first(harness) -> None:
    """Rejoin resets the tab's page, then the relay switches its upstream: the resets still
    pending then go out before finish() returns (ahead of the new upstream's backlog), and the
    old connection's later messages are dropped."""
    conn = Connection()
    assert harness.lane.attach(conn)
    with conn.atomic():  # held open: nothing has been sent yet when the switch comes
        conn.queue_message(vm.ResetGuiMessage())
        conn.queue_message(vm.SetPositionMessage(name="/a", position=(1.0, 0.0, 0.0)))
        asyncio.run_coroutine_threadsafe(harness.lane.finish(), harness.loop).result(5)
        assert harness.names() == [[("ResetGuiMessage", ""), ("SetPositionMessage", "/a")]]
        conn.queue_message(vm.SetPositionMessage(name="/late", position=(0.0, 0.0, 0.0)))
    harness.settle()
    assert len(harness.windows) == 1
