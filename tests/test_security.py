"""Classroom security: token in network mode, Host/Origin checks, size limits, no CORS."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from wmr_lab.cli import _network_mode
from wmr_lab.serve.web import create_app

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def local():
    with TestClient(create_app(None)) as c:
        yield c


TOKEN = "tok-123"


@pytest.fixture(scope="module")
def network():
    app = create_app(None, token=TOKEN, allowed_hosts=["testserver"], join_code="class-code")
    with TestClient(app) as c:
        yield c


WRITES = [
    ("post", "/api/lessons/icr/reset", None),
    ("post", "/api/lessons/icr/play", None),
    ("post", "/api/lessons/icr/pause", None),
    ("patch", "/api/lessons/icr/params", {"speed": 0.5}),
    ("put", "/api/lessons/icr/caption", {"text": "hi"}),
    ("put", "/api/lessons/icr/presenter", {"on": True}),
    ("post", "/api/demos/icr-tour/start", None),
]


@pytest.mark.parametrize(("method", "path", "body"), WRITES)
def test_foreign_origin_is_refused_and_changes_nothing(local, method, path, body) -> None:
    before = local.get("/api/lessons/icr/state").json()
    kw = {"json": body} if body is not None else {}
    r = getattr(local, method)(path, headers={"Origin": "http://evil.example"}, **kw)
    assert r.status_code == 403, r.text
    r = getattr(local, method)(path, headers={"Sec-Fetch-Site": "cross-site"}, **kw)
    assert r.status_code == 403
    after = local.get("/api/lessons/icr/state").json()
    assert after == before


def test_same_origin_write_and_reads_are_allowed(local) -> None:
    r = local.post("/api/lessons/icr/pause", headers={"Origin": "http://testserver"})
    assert r.status_code == 200
    assert local.get("/api/lessons", headers={"Origin": "http://evil.example"}).status_code == 200
    # no CORS: a cross-origin read gets no Access-Control-Allow-Origin header
    r = local.get("/api/lessons", headers={"Origin": "http://evil.example"})
    assert "access-control-allow-origin" not in {k.lower() for k in r.headers}
    r = local.options(
        "/api/lessons/icr/params",
        headers={"Origin": "http://evil.example", "Access-Control-Request-Method": "PATCH"},
    )
    assert "access-control-allow-origin" not in {k.lower() for k in r.headers}


@pytest.mark.parametrize(("method", "path", "body"), WRITES)
def test_network_mode_writes_need_the_token(network, method, path, body) -> None:
    kw = {"json": body} if body is not None else {}
    read = {"X-WMR-Token": TOKEN}  # network mode: reads need the token (or the class link) too
    before = network.get("/api/lessons/icr/params", headers=read).json()
    r = getattr(network, method)(path, **kw)
    assert r.status_code == 401 and "token" in r.json()["detail"]
    r = getattr(network, method)(path, headers={"Authorization": "Bearer wrong"}, **kw)
    assert r.status_code == 401
    assert network.get("/api/lessons/icr/params", headers=read).json() == before
    r = getattr(network, method)(path, headers={"Authorization": "Bearer tok-123"}, **kw)
    assert r.status_code in (200, 409), r.text
    network.post("/api/demos/icr-tour/stop", headers={"X-WMR-Token": "tok-123"})
    network.post("/api/lessons/icr/reset?token=tok-123")


def test_network_mode_reads_need_the_token_or_the_class_link_and_the_right_host(network) -> None:
    """Network mode: a visitor without the class link or the token reads nothing (the API says
    401, a page asks for the class link); the token or the class cookie opens it."""
    assert network.get("/api/lessons").status_code == 401
    page = network.get("/")
    assert page.status_code == 403 and "class link" in page.text
    assert network.get("/api/lessons", params={"token": TOKEN}).status_code == 200
    r = network.get("/api/lessons", params={"token": TOKEN}, headers={"Host": "attacker.example"})
    assert r.status_code == 403
    roles = network.app.state.roles
    joined = network.get(f"/join/{roles.join_code}", follow_redirects=False)
    assert joined.status_code == 303 and "wmr_role=student" in joined.headers["set-cookie"]
    assert network.get("/api/lessons").status_code == 200  # the cookie is kept by the client
    assert network.get("/join/wrong-code", follow_redirects=False).status_code == 403


def test_bodies_are_bounded(local) -> None:
    big = b'{"speed": 1, "pad": "' + b"x" * 100_000 + b'"}'
    r = local.patch(
        "/api/lessons/icr/params", content=big, headers={"content-type": "application/json"}
    )
    assert r.status_code == 413

    def chunks():
        yield b'{"pad": "'
        for _ in range(20):
            yield b"y" * 8192
        yield b'"}'

    r = local.patch(
        "/api/lessons/icr/params", content=chunks(), headers={"content-type": "application/json"}
    )
    assert r.status_code == 413


def test_write_rate_is_bounded() -> None:
    from fastapi import FastAPI

    from wmr_lab.serve.guard import Guard

    app = FastAPI()

    @app.post("/w")
    def w() -> dict:
        return {"ok": True}

    app.add_middleware(Guard, rate=1.0, burst=5.0)
    with TestClient(app) as c:
        codes = [c.post("/w").status_code for _ in range(12)]
        reads = [c.get("/docs").status_code for _ in range(12)]
    assert codes[:5] == [200] * 5 and codes.count(429) >= 6
    assert reads == [200] * 12  # reads are not rate limited


def test_network_mode_is_anything_but_the_local_defaults() -> None:
    for host in ("127.0.0.1", "localhost", "::1"):
        assert not _network_mode(host)
    for host in ("0.0.0.0", "127.0.0.2", "192.0.2.10"):
        assert _network_mode(host)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.2", 0))
        return s.getsockname()[1]


def test_serve_on_another_loopback_address_warns_and_requires_a_token() -> None:
    port, vport = _free_port(), _free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            str(ROOT / "serve.py"),
            "--host",
            "127.0.0.2",
            "--port",
            str(port),
            "--viser-port",
            str(vport + 100 if vport < 60000 else vport - 100),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        token = None
        deadline = time.monotonic() + 30
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if line.startswith("Instructor token"):
                token = line.split(":", 1)[1].strip()
            if line.startswith("Ready"):
                break
        assert token, "".join(lines)
        url = f"http://127.0.0.2:{port}/api/lessons/icr/reset"
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(urllib.request.Request(url, method="POST"), timeout=5)
        assert err.value.code == 401
        req = urllib.request.Request(
            url, method="POST", headers={"Authorization": f"Bearer {token}"}
        )
        assert urllib.request.urlopen(req, timeout=5).status == 200
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err_text = proc.communicate(timeout=10)
    assert "WARNING" in err_text and "reachable from the network" in err_text


def test_heavy_reads_are_rate_limited_per_client() -> None:
    """A whole trajectory (or an export) per request: 10 at once, then 4 a second per client;
    beyond that 429, and the lab keeps answering light reads."""
    with TestClient(create_app(None)) as c:
        codes = [c.get("/api/lessons/icr/trajectory?format=csv").status_code for _ in range(14)]
        assert codes[:10] == [200] * 10 and 429 in codes[10:], codes
        assert c.get("/api/lessons/icr/state").status_code == 200
        time.sleep(0.6)  # the bucket refills at 4 per second
        assert c.get("/api/lessons/icr/trajectory").status_code == 200
