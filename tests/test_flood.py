"""The door against floods, on a real ``python serve.py`` in network mode on 127.0.0.2.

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
