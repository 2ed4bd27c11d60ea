"""The one port and its door, against a real lab served by uvicorn on loopback.

* every internal viser port refuses a direct connection (no relay key: 403 before any
  websocket exists), and the pinned hook still meets viser's own ``serve`` call;
* the relay is the door: a foreign Origin is refused, a big message or a flood closes the
  connection, too many viewers from one address are refused, and a well-behaved viewer gets
  the lesson's scene;
* network mode: without the class link or the token a visitor gets no viewer; a student's
  websocket gets a session that cannot present; the instructor's (login cookie) can.
"""

from __future__ import annotations

import asyncio
import inspect
import threading
import time
from collections.abc import Iterator
from typing import Any

import msgspec
import pytest
import websockets
import websockets.asyncio.client as ws_client

from wmr_lab.lab import registry
from wmr_lab.serve import door
from wmr_lab.serve.live import Lab
from wmr_lab.serve.relay import RelaySettings
from wmr_lab.serve.web import create_app
from wmr_lab.tools.client import camera_message, run_coroutine

LESSON = "icr"


class Served:
    def __init__(self, lab: Lab, app: Any, server: Any, thread: threading.Thread, port: int):
        self.lab, self.app, self.server, self.thread, self.port = lab, app, server, thread, port

    def ws_url(self, lesson_id: str = LESSON) -> str:
        return f"ws://127.0.0.1:{self.port}/lessons/{lesson_id}"


def _serve(ports: Any, **app_kwargs: Any) -> Served:
    import uvicorn

    port = ports.free()
    lab = Lab(lessons=[registry.get(LESSON)], base_url=f"http://127.0.0.1:{port}")
    app = create_app(lab, **app_kwargs)
    config = uvicorn.Config(
        app, host="127.0.0.1", port=port, log_level="warning", ws_max_size=1 << 20
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
        time.sleep(0.02)
    return Served(lab, app, server, thread, port)


@pytest.fixture(scope="module")
def served(ports: Any) -> Iterator[Served]:
    s = _serve(ports, relay_settings=RelaySettings(max_rate=50.0, burst=100.0, max_sessions=3))
    yield s
    s.server.should_exit = True
    s.thread.join(10)


def _run(coro: Any) -> Any:
    return run_coroutine(coro)  # in a thread of its own: the suite may hold a running loop


SUBPROTOCOL = [websockets.Subprotocol(f"viser-v{__import__('viser').__version__}")]


async def _open(url: str, **kwargs: Any) -> ws_client.ClientConnection:
    return await ws_client.connect(
        url, subprotocols=SUBPROTOCOL, proxy=None, max_size=None, open_timeout=15, **kwargs
    )


async def _first_frames(ws: ws_client.ClientConnection, n: int = 3) -> int:
    await ws.send(msgspec.msgpack.encode(camera_message()))
    got = 0
    while got < n:
        await asyncio.wait_for(ws.recv(), 15)
        got += 1
    return got


def _sessions(lab: Lab) -> list[Any]:
    return lab.sessions_of(LESSON)


def _wait(pred: Any, timeout: float = 15.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return False


# --- the internal ports ----------------------------------------------------------------------
def test_the_hook_still_meets_vipers_serve_call() -> None:
    """Pinned to viser 1.1.1: its websocket server is started with ``serve(ws_handler, ...,
    process_request=..., max_size=...)`` from ``WebsockServer._background_worker``."""
    from viser.infra import _infra

    source = inspect.getsource(_infra.WebsockServer._background_worker)
    assert "websockets.asyncio.server.serve(" in source and "ws_handler" in source
    assert "process_request=" in source and "max_size=" in source


def test_internal_ports_refuse_direct_connections(served: Served) -> None:
    assert door.applied >= 1
    port = served.lab.internal_port(LESSON)
    before = len(_sessions(served.lab))

    async def attempt(headers: dict[str, str] | None) -> int:
        try:
            ws = await _open(f"ws://127.0.0.1:{port}/", additional_headers=headers)
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response.status_code
        await ws.close()
        return 101

    assert _run(attempt(None)) == 403
    assert _run(attempt({door.RELAY_HEADER: "a-guess"})) == 403
    assert _run(attempt({"Origin": f"http://127.0.0.1:{served.port}"})) == 403
    import urllib.error
    import urllib.request

    with pytest.raises(urllib.error.HTTPError) as err:  # not even the page
        urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5)
    assert err.value.code == 403
    assert len(_sessions(served.lab)) == before, "a refused connection made a session"
    # the positive control: with the lab's key the same port answers
    assert _run(attempt({door.RELAY_HEADER: served.lab.relay_secret})) == 101


# --- the relay -------------------------------------------------------------------------------
def test_a_viewer_through_the_relay_gets_the_lesson(served: Served) -> None:
    async def go() -> int:
        ws = await _open(served.ws_url(), origin=f"http://127.0.0.1:{served.port}")  # type: ignore[arg-type]
        try:
            n = await _first_frames(ws)
            assert _wait(lambda: len(_sessions(served.lab)) >= 1)
            return n
        finally:
            await ws.close()

    assert _run(go()) == 3
    assert all(s.role == "local" and s.can_present for s in _sessions(served.lab))


def test_a_foreign_origin_websocket_is_refused(served: Served) -> None:
    async def go() -> str:
        try:
            ws = await _open(served.ws_url(), origin="http://evil.example")  # type: ignore[arg-type]
        except websockets.exceptions.InvalidStatus as exc:
            return f"status {exc.response.status_code}"
        try:
            await asyncio.wait_for(ws.recv(), 5)
        except websockets.exceptions.ConnectionClosed as exc:
            return f"closed {exc.rcvd.code if exc.rcvd else None}"
        return "open"

    assert _run(go()) == "closed 1008"  # accepted, then closed with the reason (no data)


def test_big_messages_and_floods_close_the_connection(served: Served) -> None:
    async def big() -> int | None:
        ws = await _open(served.ws_url())
        await ws.send(b"x" * (2 << 20))
        try:
            while True:
                await asyncio.wait_for(ws.recv(), 10)
        except websockets.exceptions.ConnectionClosed as exc:
            return exc.rcvd.code if exc.rcvd else None

    assert _run(big()) == 1009

    async def flood() -> int | None:
        ws = await _open(served.ws_url())
        await ws.send(msgspec.msgpack.encode(camera_message()))
        try:
            for _ in range(2000):
                await ws.send(msgspec.msgpack.encode(camera_message()))
            while True:
                await asyncio.wait_for(ws.recv(), 10)
        except websockets.exceptions.ConnectionClosed as exc:
            return exc.rcvd.code if exc.rcvd else None

    assert _run(flood()) == 1008


def test_the_relay_passes_only_what_a_viewer_sends(served: Served) -> None:
    """A viewer's browser sends its camera and its controls' values. viser's server also takes
    file uploads (held in memory until complete: a tab could fill the server's memory), share
    tunnel requests and updates of any field of a control's state; the relay drops
    those, a value viser cannot cast is ignored, and bytes that are no viser message end the
    connection with 1003 and a reason."""
    from wmr_lab.serve.relay import viewer_message_problem  # XX
    from wmr_lab.tools.client import SyntheticClient, encode_message, wait_until

    for kind in ("ShareUrlRequest", "ShareUrlDisconnect", "FileTransferPart", "NoSuchMessage"):
        problem, keep_open = viewer_message_problem(encode_message(kind))
        assert problem and keep_open, kind

    async def go() -> int | None:
        tab = SyntheticClient(served.ws_url(), decode=True)
        await tab.connect()
        try:
            assert await wait_until(lambda: len(tab.scene_windows) > 3, 15.0)

            def slider() -> str | None:
                return next(
                    (m["uuid"] for (t, _), m in tab.gui.items() if t == "GuiSliderMessage"), None
                )

            def its_gui() -> Any:
                return next(
                    (
                        x.client.gui
                        for x in _sessions(served.lab)
                        if slider() in x.client.gui._gui_input_handle_from_uuid
                    ),
                    None,
                )

            assert await wait_until(lambda: its_gui() is not None, 15.0)
            uuid, gui = slider(), its_gui()
            handle = gui._gui_input_handle_from_uuid[uuid]._impl
            await tab.send(
                encode_message(
                    "FileTransferStartUpload",
                    source_component_uuid=uuid,
                    transfer_uuid="t-1",
                    filename="big.bin",
                    mime_type="application/octet-stream",
                    part_count=10**9,
                    size_bytes=10**12,
                )
            )
            # viser sets any field of its handle state that a message names: {"removed": true}
            # would kill the control (on a class server, for every follower)
            await tab.send(encode_message("GuiUpdateMessage", uuid=uuid, updates={"removed": True}))
            await tab.send_gui(uuid, "not a number")
            await asyncio.sleep(1.0)
            assert not gui._current_file_upload_states  # the upload never reached viser
            assert not handle.removed  # nor the crafted update
            assert not tab.closed_by_server
            seen = len(tab.scene_windows)
            assert await wait_until(lambda: len(tab.scene_windows) > seen + 3, 10.0)
            await tab.send(b"\xc1" * 64)  # no msgpack at all
            assert await wait_until(lambda: tab.closed_by_server, 10.0)
            assert tab._ws is not None
            return tab._ws.close_code
        finally:
            await tab.close()

    assert _run(go()) == 1003


def test_long_work_from_the_tabs_is_capped_lab_wide(served: Served) -> None:
    """A tab's Download (and a reproduction) runs on a thread of its own; at most HEAVY_JOBS
    run at once across the lab. With every slot taken, a press is answered "busy" and starts
    nothing; once a slot is free, the same press prepares the file."""
    from wmr_lab.serve import live
    from wmr_lab.tools.client import SyntheticClient, wait_until

    lab = served.lab
    for _ in range(live.HEAVY_JOBS):
        assert lab.heavy.acquire(blocking=False)
    held = live.HEAVY_JOBS

    async def go() -> None:
        nonlocal held
        tab = SyntheticClient(served.ws_url(), decode=True)
        await tab.connect()
        try:
            assert await wait_until(
                lambda: tab.gui_uuid("GuiButtonMessage", "Download this run") is not None, 15
            )
            await tab.press("GuiButtonMessage", "Download this run", True)
            assert await wait_until(lambda: tab.saw_text("The lab is busy"), 10.0)
            assert not any(t.name == "export" for t in threading.enumerate())
            lab.heavy.release()
            held -= 1
            await tab.press("GuiButtonMessage", "Download this run", True)
            assert await wait_until(
                lambda: any(m.get("type") == "FileTransferStartDownload" for m in tab.messages),
                30.0,
            )
        finally:
            await tab.close()

    try:
        _run(go())
    finally:
        for _ in range(held):
            lab.heavy.release()
    assert _wait(lambda: lab.heavy.acquire(blocking=False))  # every slot came back
    lab.heavy.release()


def test_too_many_viewers_from_one_address_are_refused(served: Served) -> None:
    assert _wait(lambda: not _sessions(served.lab), 45.0), (
        f"the earlier tests' viewers did not leave: {len(_sessions(served.lab))} sessions"
    )
    time.sleep(0.5)  # and their relays have counted them out

    async def go() -> list[str]:
        opened, results = [], []
        try:
            for _ in range(5):
                ws = await _open(served.ws_url())
                opened.append(ws)
                try:  # a viewer let in gets its page's first window
                    await asyncio.wait_for(ws.recv(), 10)
                    results.append("open")
                except websockets.exceptions.ConnectionClosed as exc:  # refused, with a reason
                    results.append(
                        f"closed {exc.rcvd.code}: {exc.rcvd.reason}" if exc.rcvd else "?"
                    )
        finally:
            for ws in opened:
                await ws.close()
        return results

    results = _run(go())  # the fixture's cap is 3 viewers per address
    refused = "closed 1013: too many viewers from this address"
    assert results == ["open"] * 3 + [refused] * 2, results


# --- network mode ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def network(ports: Any) -> Iterator[Served]:
    s = _serve(ports, token="tok-door", join_code="join-door")
    yield s
    s.server.should_exit = True
    s.thread.join(10)


def _cookie(served: Served, path: str) -> str:
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", served.port, timeout=5)
    conn.request("GET", path)
    resp = conn.getresponse()
    assert resp.status == 303, resp.status
    cookies = [v.split(";", 1)[0] for k, v in resp.getheaders() if k.lower() == "set-cookie"]
    return "; ".join(cookies)


def _instructor_call(served: Served, method: str, path: str, body: bytes = b"") -> None:
    """An API call on the lesson's class session with the network fixture's token."""
    import urllib.request

    req = urllib.request.Request(
        f"http://127.0.0.1:{served.port}/api/lessons/{LESSON}/{path}?token=tok-door",
        data=body,
        method=method,
        headers={"Content-Type": "application/json"},
    )
    urllib.request.urlopen(req, timeout=5).close()


def test_network_viewers_need_the_class_link(network: Served) -> None:
    import urllib.error
    import urllib.request

    with pytest.raises(urllib.error.HTTPError) as err:
        urllib.request.urlopen(f"http://127.0.0.1:{network.port}/lessons/{LESSON}/", timeout=5)
    assert err.value.code == 403 and b"class link" in err.value.read()

    async def bare() -> str:
        try:
            ws = await _open(network.ws_url())
            await asyncio.wait_for(ws.recv(), 5)
        except websockets.exceptions.InvalidStatus as exc:
            return f"status {exc.response.status_code}"
        except websockets.exceptions.ConnectionClosed as exc:
            return f"closed {exc.rcvd.code if exc.rcvd else None}"
        return "open"

    assert _run(bare()) == "closed 1008"


@pytest.mark.parametrize(
    "how",
    [
        {"headers": {"Authorization": "Bearer nope"}},
        {"headers": {"X-WMR-Token": "nope"}},
        {"headers": {"Authorization": "x"}},
        {"query": "?token=wrong"},
    ],
)
@pytest.mark.parametrize("path", ["/api/lessons", f"/api/lessons/{LESSON}/state", "/"])
def test_a_wrong_token_reads_nothing_in_network_mode(network: Served, how: dict, path: str):
    """The gate in front of everything checks the token's value, not only that one is there:
    a visitor without the class link who sends any Authorization header or ?token= gets the
    same refusal as one who sends none (the right token reads, for comparison)."""
    import urllib.error
    import urllib.request

    def get(query: str, headers: dict[str, str]) -> int:
        url = f"http://127.0.0.1:{network.port}{path}{query}"
        try:
            with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=5):
                return 200
        except urllib.error.HTTPError as exc:
            return exc.code

    want = 401 if path.startswith("/api/") else 403
    assert get(how.get("query", ""), how.get("headers", {})) == want
    assert get("?token=tok-door", {}) == 200
    assert get("", {"Authorization": "Bearer tok-door"}) == 200


def test_a_students_api_write_is_refused_as_a_students(network: Served) -> None:
    """A student's browser (class cookie) that tries an API write gets 403 saying students
    cannot change the class; a stranger without cookie or token gets 401 asking for the token;
    the state is unchanged either way."""
    import json
    import urllib.error
    import urllib.request

    base = f"http://127.0.0.1:{network.port}/api/lessons/{LESSON}"
    student = _cookie(network, "/join/join-door")
    before = network.lab.classroom[LESSON].run.playing

    def post(headers: dict[str, str]) -> tuple[int, str]:
        req = urllib.request.Request(f"{base}/play", data=b"", method="POST", headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status, ""
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())["detail"]

    code, detail = post({"Cookie": student})
    assert code == 403 and "student" in detail, detail
    code, detail = post({})
    assert code == 401 and "token" in detail, detail
    assert network.lab.classroom[LESSON].run.playing == before


def test_a_student_cannot_present_and_the_instructor_can(network: Served) -> None:
    student = _cookie(network, "/join/join-door")
    instructor = _cookie(network, "/login?token=tok-door")
    assert "wmr_role=student" in student and "wmr_role=instructor" in instructor

    async def visit(cookie: str) -> Any:
        ws = await _open(network.ws_url(), additional_headers={"Cookie": cookie})
        await _first_frames(ws)
        return ws

    async def go() -> dict[str, Any]:
        before = {id(s) for s in _sessions(network.lab)}
        ws_s = await visit(student)
        ws_i = await visit(instructor)
        try:
            assert _wait(lambda: len({id(s) for s in _sessions(network.lab)} - before) == 2)
            new = [s for s in _sessions(network.lab) if id(s) not in before]
            return {s.role: s for s in new}
        finally:
            await ws_s.close()
            await ws_i.close()

    by_role = _run(go())
    assert set(by_role) == {"student", "instructor"}
    assert not by_role["student"].can_present and by_role["instructor"].can_present


def test_a_student_rejoining_never_pauses_the_class(network: Served) -> None:
    """A student's private tab opened before the instructor presents follows the class run in
    its own session; its *Rejoin the class* clears that page and moves the tab to the class
    server. The cleared page used to be drawn once more, and that failed draw paused the class
    run for everyone ("drawing failed ... on a removed LineSegmentsHandle")."""
    from wmr_lab.tools.client import SyntheticClient, wait_until

    lab = network.lab
    run = lab.classroom[LESSON].run

    def call(method: str, path: str, body: bytes = b"") -> None:
        _instructor_call(network, method, path, body)

    call("PUT", "presenter", b'{"on": false}')
    student = _cookie(network, "/join/join-door")

    async def go() -> None:
        tab = SyntheticClient(network.ws_url(), decode=True, headers={"Cookie": student})
        await tab.connect()
        try:
            assert await wait_until(lambda: any(s.role == "student" for s in _sessions(lab)), 15.0)
            call("PUT", "presenter", b'{"on": true}')  # the instructor presents: it follows
            call("POST", "play")
            assert await wait_until(
                lambda: tab.gui_uuid("GuiButtonMessage", "Rejoin the class") is not None, 10
            )
            await asyncio.sleep(0.5)
            t0 = run.t
            await tab.press("GuiButtonMessage", "Rejoin the class", True)
            follow = lab.class_servers[LESSON]
            assert await wait_until(lambda: len(follow.get_clients()) == 1, 15.0)
            await asyncio.sleep(1.0)
            assert run.error is None, run.error
            assert run.playing and run.t > t0 + 0.5  # the class kept going
        finally:
            await tab.close()

    try:
        _run(go())
    finally:
        call("PUT", "presenter", b'{"on": false}')
        call("POST", "pause")


def test_followers_share_one_broadcast_server_and_can_leave_and_rejoin(network: Served) -> None:
    """Presenter mode on: a student's tab is relayed to the lesson's class server (its scene is
    drawn once for every follower); *Explore on my own* moves the same browser websocket to a
    private session that continues from the class's state; *Rejoin the class* moves it back."""
    from wmr_lab.tools.client import SyntheticClient, wait_until

    def presenter(on: bool) -> None:
        _instructor_call(network, "PUT", "presenter", b'{"on": true}' if on else b'{"on": false}')

    presenter(True)
    _instructor_call(network, "POST", "play")  # the class runs: its scene moves
    student = _cookie(network, "/join/join-door")
    lab = network.lab
    follow = lab.class_servers[LESSON]

    async def go() -> None:
        tabs = [
            SyntheticClient(network.ws_url(), decode=True, headers={"Cookie": student})
            for _ in range(3)
        ]
        for c in tabs:
            await c.connect()
        try:
            assert await wait_until(lambda: len(follow.get_clients()) == 3, 15.0)
            assert await wait_until(lambda: all(len(c.scene_windows) > 5 for c in tabs), 15.0)
            private_before = len(_sessions(lab))
            frames_before = lab.class_views[LESSON].frames
            await asyncio.sleep(1.0)
            assert lab.class_views[LESSON].frames > frames_before  # drawn once per frame
            assert len(_sessions(lab)) == private_before  # followers make no private session
            # one tab leaves the class
            assert await wait_until(
                lambda: tabs[0].gui_uuid("GuiButtonMessage", "Explore on my own") is not None, 10
            )
            await tabs[0].press("GuiButtonMessage", "Explore on my own", True)
            assert await wait_until(lambda: len(_sessions(lab)) == private_before + 1, 15.0)
            mine = [s for s in _sessions(lab) if s.role == "student"][-1]
            assert mine.broke_away and not mine.can_present
            assert mine.own_run.params == lab.classroom[LESSON].run.params
            assert await wait_until(lambda: len(follow.get_clients()) == 2, 15.0)
            seen = len(tabs[0].scene_windows)
            assert await wait_until(lambda: len(tabs[0].scene_windows) > seen + 5, 15.0)
            # and rejoins
            assert await wait_until(
                lambda: tabs[0].gui_uuid("GuiButtonMessage", "Rejoin the class") is not None, 10
            )
            await tabs[0].press("GuiButtonMessage", "Rejoin the class", True)
            assert await wait_until(lambda: len(follow.get_clients()) == 3, 15.0)
            assert not tabs[0].closed_by_server
        finally:
            for c in tabs:
                await c.close()

    try:
        _run(go())
    finally:
        presenter(False)
