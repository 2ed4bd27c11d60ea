"""Nothing leaves the machine at run time: the server side (the lab, its viewers and the API)
makes no connection outside the loopback range.

Every ``socket.connect`` in this process is intercepted: a loopback destination goes through,
anything else is recorded and refused *before* a packet is sent. A positive control proves the
detector sees (and blocks) an outside connection. The browser side has its own detector in
tests/browser (every request of every page, websockets and workers included)."""

from __future__ import annotations

import asyncio
import ipaddress
import json
import socket
import threading
import time
import urllib.request

import pytest

from wmr_lab.lab import registry
from wmr_lab.tools.client import SyntheticClient, run_coroutine
from wmr_lab.tools.ports import free_port


def _is_loopback(address) -> bool:
    host = address[0] if isinstance(address, tuple) else address
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name to resolve would mean a lookup outside: count it


@pytest.fixture
def outside(monkeypatch: pytest.MonkeyPatch) -> list:
    seen: list = []
    real = socket.socket.connect
    real_ex = socket.socket.connect_ex

    def connect(self, address):
        if self.family in (socket.AF_INET, socket.AF_INET6) and not _is_loopback(address):
            seen.append(address)
            raise OSError(f"test: connection to {address!r} refused before it was sent")
        return real(self, address)

    def connect_ex(self, address):
        if self.family in (socket.AF_INET, socket.AF_INET6) and not _is_loopback(address):
            seen.append(address)
            return 111
        return real_ex(self, address)

    monkeypatch.setattr(socket.socket, "connect", connect)
    monkeypatch.setattr(socket.socket, "connect_ex", connect_ex)
    return seen


def test_detector_sees_an_outside_connection(outside: list) -> None:
    with pytest.raises(OSError):
        socket.create_connection(("192.0.2.1", 80), timeout=0.1)  # TEST-NET-1, never sent
    assert ("192.0.2.1", 80) in outside


def test_the_lab_connects_to_nothing_outside(outside: list) -> None:
    import uvicorn

    from wmr_lab.serve.live import Lab
    from wmr_lab.serve.web import create_app

    lesson = registry.get("icr")
    api_port = free_port()
    lab = Lab(lessons=[lesson], base_url=f"http://127.0.0.1:{api_port}")
    server = uvicorn.Server(
        uvicorn.Config(create_app(lab), host="127.0.0.1", port=api_port, log_level="warning")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 30
        while not server.started:
            assert time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.02)
        base = f"http://127.0.0.1:{api_port}"

        def call(method: str, path: str, body=None):
            data = None if body is None else json.dumps(body).encode()
            req = urllib.request.Request(
                base + path, data=data, method=method, headers={"Content-Type": "application/json"}
            )
            with urllib.request.urlopen(req, timeout=10) as res:
                return res.read()

        for path in ("/", "/api/lessons", "/static/index.js", "/docs", "/openapi.json"):
            call("GET", path)
        call("PATCH", "/api/lessons/icr/params", {"steer": 0.3})
        call("POST", "/api/lessons/icr/advance", {"seconds": 1.0})
        call("GET", "/api/lessons/icr/trajectory?format=csv")

        async def tab() -> int:
            c = SyntheticClient(f"ws://127.0.0.1:{api_port}/lessons/icr")  # through the relay
            await c.connect()
            await asyncio.sleep(2.0)
            await c.close()
            return len(c.arrivals)

        assert run_coroutine(tab()) > 0, "the synthetic tab received no frame"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
        lab.stop()
    assert outside == [], f"the lab tried to reach outside the machine: {outside}"
