"""``python serve.py`` as a real process: SIGTERM answers a pending long-poll and exits at once,
``--host ::1`` serves on IPv6 loopback, and a busy ``--port`` is one line before any output.

Only loopback addresses are bound (127.0.0.1, 127.0.0.2, ::1); the 0.0.0.0 Host check is
tested on its function in test_http_hardening.py.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Any

import pytest

from tests.support import occupied, serving

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
READY_TIMEOUT = 60.0  # a generous bound for a loaded 2-core machine, not a timing assertion


def free_port(host: str) -> int:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def post(url: str, body: dict[str, Any], timeout: float) -> tuple[int, str]:
    req = urllib.request.Request(
        url,
        data=json.dumps(body).encode(),
        method="POST",
        headers={"content-type": "application/json"},
    )
    try:
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, r.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode()


def test_sigterm_answers_a_pending_long_poll_and_exits_within_2_s() -> None:
    port = free_port("127.0.0.1")
    with serving("--port", str(port)) as server:
        server.wait_for("Ready")
        answer: dict[str, Any] = {}

        def long_poll() -> None:
            t0 = time.monotonic()
            try:
                answer["status"], answer["body"] = post(
                    f"http://127.0.0.1:{port}/api/lessons/icr/next/wait", {"timeout": 60}, 30
                )
            except OSError as exc:  # no answer at all
                answer["error"] = repr(exc)
            answer["after"] = time.monotonic() - t0

        poller = threading.Thread(target=long_poll)
        poller.start()
        time.sleep(1.0)  # the long-poll is pending
        assert poller.is_alive(), f"the long-poll returned early: {answer}"
        t0 = time.monotonic()
        server.proc.send_signal(signal.SIGTERM)
        try:
            rc = server.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            raise AssertionError("serve.py still running 10 s after SIGTERM") from None
        exit_seconds = time.monotonic() - t0
        poller.join(timeout=10)
        err = server.proc.stderr.read() if server.proc.stderr else ""
    assert exit_seconds < 2.0, f"exited {exit_seconds:.2f} s after SIGTERM; stderr:\n{err}"
    assert rc == 0, f"exit status {rc}; stderr:\n{err}"
    assert "Traceback" not in err, err
    assert answer.get("status") == 503, f"the pending long-poll got {answer}"
    assert "shutting down" in answer["body"], answer
    print(f"exit {exit_seconds:.2f} s after SIGTERM; long-poll answered {answer['status']}")


def test_ipv6_loopback_serves() -> None:
    port = free_port("::1")
    with serving("--host", "::1", "--port", str(port)) as server:
        server.wait_for("Ready")
        out = "\n".join(server.lines)
        assert f"http://[::1]:{port}/" in out, out
        with urllib.request.urlopen(f"http://[::1]:{port}/api/lessons", timeout=10) as r:
            data = json.loads(r.read())
        assert data and all(d["viewer_url"].startswith(f"http://[::1]:{port}/") for d in data)
        status, body = post(f"http://[::1]:{port}/api/lessons/icr/pause", {}, 10)
        assert status == 200, body  # loopback: no token, and Host [::1]:port is this lab's
        server.proc.send_signal(signal.SIGINT)
        assert server.proc.wait(timeout=10) == 0


@pytest.mark.parametrize(
    ("host", "held_on"),
    [("127.0.0.1", "127.0.0.1"), ("127.0.0.2", "127.0.0.2"), ("::1", "::1")],
)
def test_busy_port_is_one_line_before_anything_is_printed(host: str, held_on: str) -> None:
    port = free_port(held_on)
    with occupied(port, held_on):
        proc = subprocess.run(
            [sys.executable, "serve.py", "--host", host, "--port", str(port)],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=60,
            env=ENV,
        )
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stdout == "", f"printed before the port check: {proc.stdout!r}"
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line, got {proc.stderr!r}"
    assert str(port) in lines[0] and "--port" in lines[0] and "Traceback" not in proc.stderr
