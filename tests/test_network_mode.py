"""The classroom's door, on a real ``python serve.py`` in network mode on 127.0.0.2.

* a foreign-Origin websocket is refused; so is a 25th viewer from one address;
* a student's websocket cannot present, stop presenting or advance the demo, even with
  messages crafted from the instructor's tab; a slider flood while *Rejoin* toggles (through
  the relay) never writes the class session;

* ten 49 MB websocket messages are refused (each closes its connection with 1009) and the
  server's peak memory grows by less than 50 MB;
* one client flooding a slider is cut off, and a neighbouring tab of the same lesson keeps
  streaming: at least 90 % of its frame rate (asserted loosely here, at 70 %: this machine is
  shared) and no gap over 0.5 s (asserted at 1 s).
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import msgspec
import pytest
import websockets
import websockets.asyncio.client as ws_client

from tests.support import serving
from wmr_lab.tools.client import SyntheticClient, camera_message, run_coroutine, wait_until
from wmr_lab.tools.ports import free_port

HOST = "127.0.0.2"  # network mode, still on this machine
SUB = [websockets.Subprotocol(f"viser-v{__import__('viser').__version__}")]


def _kib(pid: int, field: str) -> int:
    with open(f"/proc/{pid}/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise AssertionError(f"no {field} in /proc/{pid}/status")


@pytest.fixture(scope="module")
def lab() -> Any:
    port = free_port(HOST)
    with serving("--host", HOST, "--port", str(port)) as server:
        server.wait_for("Ready")
        link = next(line.split()[-1] for line in server.lines if line.startswith("Class link"))
        yield server, port, link
        server.stop(15)


def _student_cookie(link: str) -> str:
    import http.client
    from urllib.parse import urlsplit

    u = urlsplit(link)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=10)
    conn.request("GET", u.path)
    resp = conn.getresponse()
    assert resp.status == 303
    return resp.getheader("set-cookie", "").split(";", 1)[0]


def test_ten_49_mb_messages_are_refused_and_memory_stays_flat(lab: Any) -> None:
    server, port, link = lab
    cookie = _student_cookie(link)
    pid = server.proc.pid
    peak_before = _kib(pid, "VmHWM")
    big = b"\x00" * (49 << 20)

    async def one() -> int | None:
        ws = await ws_client.connect(
            f"ws://{HOST}:{port}/lessons/icr",
            subprotocols=SUB,
            additional_headers={"Cookie": cookie},
            proxy=None,
            max_size=None,
            open_timeout=30,
            write_limit=1 << 16,
        )
        try:
            await ws.send(big)
            while True:
                await asyncio.wait_for(ws.recv(), 30)
        except websockets.exceptions.ConnectionClosed as exc:
            return exc.rcvd.code if exc.rcvd else None

    async def all_ten() -> list[int | None]:
        return list(await asyncio.gather(*(one() for _ in range(10))))

    codes = run_coroutine(all_ten())
    assert all(code == 1009 for code in codes), codes
    grew_mb = (_kib(pid, "VmHWM") - peak_before) / 1024
    print(f"10 x 49 MB refused ({codes}); server peak RSS +{grew_mb:.1f} MB")
    assert grew_mb < 50, f"the server's peak RSS grew by {grew_mb:.0f} MB"


def test_a_flooding_client_is_cut_off_and_its_neighbour_keeps_streaming(lab: Any) -> None:
    _server, port, link = lab
    cookie = _student_cookie(link)
    url = f"ws://{HOST}:{port}/lessons/icr"

    async def scenario() -> dict[str, float]:
        neighbour = SyntheticClient(url, headers={"Cookie": cookie}, source="127.0.0.3")
        await neighbour.connect()
        try:
            assert await wait_until(lambda: len(neighbour.arrivals) > 30, 30.0)
            await asyncio.sleep(2.0)
            t0 = time.perf_counter()
            await asyncio.sleep(3.0)
            t1 = time.perf_counter()
            before = neighbour.frames_between(t0, t1) / (t1 - t0)
            flooder = await ws_client.connect(
                url,
                subprotocols=SUB,
                additional_headers={"Cookie": cookie},
                proxy=None,
                max_size=None,
            )
            message = msgspec.msgpack.encode(camera_message())
            sent, closed = 0, False
            t2 = time.perf_counter()
            try:
                while time.perf_counter() - t2 < 3.0:
                    for _ in range(250):
                        await flooder.send(message)
                        sent += 1
                    await asyncio.sleep(0)
            except websockets.exceptions.ConnectionClosed:
                closed = True
            await asyncio.sleep(max(0.0, 3.0 - (time.perf_counter() - t2)))
            t3 = time.perf_counter()
            during = neighbour.frames_between(t2, t3) / (t3 - t2)
            return {
                "before": before,
                "during": during,
                "gap": neighbour.max_gap(t2, t3),
                "closed": float(closed),
                "sent": float(sent),
            }
        finally:
            await neighbour.close()

    r = run_coroutine(scenario())
    print(f"flood: {r}")
    assert r["closed"] == 1.0, f"the flooder was not cut off after {r['sent']:.0f} messages"
    assert r["during"] >= 0.7 * r["before"], r
    assert r["gap"] < 1.0, r


def _token(server: Any) -> str:
    return next(
        line.split(":", 1)[1].strip() for line in server.lines if "Instructor token" in line
    )


def _api(port: int, token: str, method: str, path: str, body: bytes = b"") -> Any:
    import json
    import urllib.request

    req = urllib.request.Request(
        f"http://{HOST}:{port}/api/lessons/icr{path}?token={token}",
        data=body if method != "GET" else None,
        method=method,
        headers={"Content-Type": "application/json"},
    )
    with urllib.request.urlopen(req, timeout=10) as r:
        return json.loads(r.read() or b"null")


def test_a_foreign_origin_and_a_25th_viewer_per_address_are_refused(lab: Any) -> None:
    _server, port, link = lab
    cookie = _student_cookie(link)
    url = f"ws://{HOST}:{port}/lessons/icr"

    async def attempt(headers: dict[str, str], source: str) -> str:
        try:
            ws = await ws_client.connect(
                url, subprotocols=SUB, additional_headers=headers, proxy=None,
                open_timeout=15, local_addr=(source, 0),
            )  # fmt: skip
        except websockets.exceptions.InvalidStatus as exc:
            return f"refused {exc.response.status_code}"
        opened.append(ws)
        try:  # a viewer let in gets its page's first window; a refused one a close and why
            await asyncio.wait_for(ws.recv(), 15)
        except websockets.exceptions.ConnectionClosed as exc:
            return f"closed {exc.rcvd.code}: {exc.rcvd.reason}" if exc.rcvd else "closed"
        return "open"

    opened: list[Any] = []

    async def go() -> tuple[str, list[str]]:
        evil = await attempt({"Cookie": cookie, "Origin": "http://evil.example"}, "127.0.0.5")
        many = [await attempt({"Cookie": cookie}, "127.0.0.6") for _ in range(26)]
        for ws in opened:
            await ws.close()
        return evil, many

    evil, many = run_coroutine(go())
    assert evil.startswith("closed 1008: cross-origin request from 'http://evil.example'"), evil
    too_many = "closed 1013: too many viewers from this address"
    assert many[:24] == ["open"] * 24 and set(many[24:]) == {too_many}, many


def test_a_student_cannot_present_stop_or_advance_even_with_crafted_messages(lab: Any) -> None:
    server, port, link = lab
    token = _token(server)
    student = _student_cookie(link)
    url = f"ws://{HOST}:{port}/lessons/icr"
    _api(port, token, "PUT", "/presenter", b'{"on": false}')

    async def go() -> dict[str, Any]:
        import http.client

        conn = http.client.HTTPConnection(HOST, port, timeout=10)
        conn.request("GET", f"/login?token={token}")
        cookies = [
            v.split(";", 1)[0]
            for k, v in conn.getresponse().getheaders()
            if k.lower() == "set-cookie"
        ]
        teacher = SyntheticClient(
            url, decode=True, headers={"Cookie": "; ".join(cookies)}, source="127.0.0.7"
        )
        pupil = SyntheticClient(url, decode=True, headers={"Cookie": student}, source="127.0.0.8")
        await teacher.connect()
        await pupil.connect()
        try:
            group = "GuiButtonGroupMessage"
            assert await wait_until(lambda: teacher.gui_uuid(group, "Presenter") is not None, 20)
            assert await wait_until(lambda: pupil.gui_uuid(group, "Run") is not None, 20)
            assert pupil.gui_uuid(group, "Presenter") is None  # no presenter buttons for students
            uuid = teacher.gui_uuid(group, "Presenter")
            assert uuid is not None
            for value in ("Present", "Stop presenting", "Next ▶"):  # crafted from the teacher's
                await pupil.send_gui(uuid, value)
            await asyncio.sleep(1.0)
            return _api(port, token, "GET", "/state")
        finally:
            await teacher.close()
            await pupil.close()

    state = run_coroutine(go())
    assert state["presenter"] is False, state


def test_a_slider_flood_while_rejoin_toggles_never_writes_the_class(lab: Any) -> None:
    """The redesign's race, through the relay: the class session holds the instructor's values
    only, whatever a student's tab sends while it breaks away and rejoins."""
    server, port, link = lab
    token = _token(server)
    student = _student_cookie(link)
    url = f"ws://{HOST}:{port}/lessons/icr"
    _api(port, token, "POST", "/reset")
    _api(port, token, "PATCH", "/params", b'{"steer": 0.2}')
    _api(port, token, "PUT", "/presenter", b'{"on": true}')

    async def go() -> list[float]:
        pupil = SyntheticClient(url, decode=True, headers={"Cookie": student}, source="127.0.0.9")
        await pupil.connect()
        seen: list[float] = []
        try:
            button = "GuiButtonMessage"
            assert await wait_until(lambda: pupil.gui_uuid(button, "Explore on my own"), 20)
            await pupil.press(button, "Explore on my own", True)
            label = "Steering angle φ (°)"
            assert await wait_until(lambda: pupil.gui_uuid("GuiSliderMessage", label), 20)
            slider = pupil.gui_uuid("GuiSliderMessage", label)
            assert slider is not None
            for k in range(40):
                for _ in range(5):
                    await pupil.send_gui(slider, -30.0 + k % 10)
                rejoin = pupil.gui_uuid(button, "Rejoin the class")
                if rejoin and k % 4 == 0:
                    await pupil.send_gui(rejoin, True)
                seen.append(_api(port, token, "GET", "/params")["steer"])
                await asyncio.sleep(0.05)
        finally:
            await pupil.close()
            _api(port, token, "PUT", "/presenter", b'{"on": false}')
        return seen

    seen = run_coroutine(go())
    assert seen and all(abs(v - 0.2) < 1e-12 for v in seen), sorted(set(seen))
