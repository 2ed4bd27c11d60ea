"""The command line: ``wmr-lab check``, and ``python serve.py`` as a real process.

Serving runs ``serve.py`` in a subprocess on OS-assigned free ports: it prints its URLs and
"Ready", answers ``/api/lessons``, stops on SIGTERM and on SIGINT (Ctrl-C) and frees every port;
a busy port gives a one-line message naming the port and the option, exit status 2, no
traceback. No test here binds anything but loopback.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.support import occupied, serving
from wmr_lab import cli
from wmr_lab.lab import registry

REPO = Path(__file__).resolve().parent.parent
LESSONS = registry.all_lessons()
IDS = [lesson.id for lesson in LESSONS]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
READY_TIMEOUT = 60.0  # a generous bound for a loaded 2-core machine, not a timing assertion


def python(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """``python *args`` in the repository, run to its end, output captured."""
    return subprocess.run(
        [sys.executable, *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


def wmr_lab(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return python("-m", "wmr_lab.cli", *args, timeout=timeout)


# --- check ----------------------------------------------------------------------------------


def test_check_all_lessons_prints_a_table() -> None:
    proc = wmr_lab("check")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    header = lines[0].split()
    assert header == ["lesson", "check", "result", "measured", "expected"], lines[0]
    rows = [line for line in lines[2:] if line.split() and line.split()[0] in IDS]
    expected = [(lesson.id, c.name) for lesson in LESSONS for c in lesson.checks]
    assert len(rows) == len(expected), proc.stdout
    for row, (lesson_id, name) in zip(rows, expected, strict=True):
        assert row.startswith(lesson_id) and name in row and " pass " in f" {row} ", row
    assert f"{len(expected)} passed, 0 failed" in proc.stdout


def test_check_one_lesson(capsys: pytest.CaptureFixture[str]) -> None:
    lesson = LESSONS[0]
    assert cli.main(["check", lesson.id]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines()[2:] if line.startswith(lesson.id)]
    assert len(rows) == len(lesson.checks)
    assert not any(line.startswith(other) for other in IDS[1:] for line in rows)


def test_check_unknown_lesson_exits_2() -> None:
    proc = wmr_lab("check", "nope")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "'nope'" in proc.stderr
    for lesson_id in IDS:
        assert lesson_id in proc.stderr, "the message lists the known lesson ids"


def test_unknown_command_exits_2() -> None:
    assert cli.main(["frobnicate"]) == 2


# --- serve ----------------------------------------------------------------------------------


def get_json(url: str) -> object:
    with urllib.request.urlopen(url, timeout=10) as r:
        return json.loads(r.read())


def get_text(url: str) -> str:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.read().decode()


@pytest.mark.parametrize(
    ("host", "sig", "warns"),
    [("127.0.0.1", signal.SIGTERM, False), ("127.0.0.2", signal.SIGINT, True)],
)
def test_serve_answers_and_stops_cleanly(ports, host: str, sig: int, warns: bool) -> None:
    """127.0.0.2 is a loopback alias but not a default address: the CLI treats it as network
    mode (warning, token), which lets this test exercise that path without leaving the
    machine; the URLs are on that host."""
    port = ports.free(host)
    args = ["--port", str(port)]
    if host != "127.0.0.1":
        args += ["--host", host]
    with serving(*args) as server:
        server.wait_for("Ready")
        out = "\n".join(server.lines)
        assert f"http://{host}:{port}/" in out, out
        for lesson_id in IDS:  # one port: every viewer is a path of it
            assert f"http://{host}:{port}/lessons/{lesson_id}/" in out, f"{lesson_id}: {out}"
        token = next(
            (line.split(":", 1)[1].strip() for line in server.lines if "Instructor token" in line),
            None,
        )
        assert (token is not None) == warns, out
        query = f"?token={token}" if token else ""  # network mode: reads need the token too
        data = get_json(f"http://{host}:{port}/api/lessons{query}")
        assert [d["id"] for d in data] == IDS
        assert [d["viewer_url"] for d in data] == [
            f"http://{host}:{port}/lessons/{i}/" for i in IDS
        ]
        page = get_text(f"http://{host}:{port}/lessons/{IDS[0]}/{query}")
        assert "<html" in page.lower()  # a viewer answers, on the same port
        t0 = time.monotonic()
        rc, err = server.stop(sig)
        stop_seconds = time.monotonic() - t0
    assert rc == 0, f"exit status {rc} after signal {sig}; stderr:\n{err}"
    assert "Traceback" not in err, err
    if warns:
        assert "WARNING" in err and "network" in err, f"host {host} must warn: {err}"
    else:
        assert "WARNING" not in err, f"default host {host} must not warn: {err}"
    assert ports.bindable(port, host), f"port {port} still busy after the server stopped"
    print(f"serve on {host} stopped {stop_seconds:.2f} s after signal {sig}")


def assert_one_line_port_error(proc: subprocess.CompletedProcess, port: int, option: str) -> None:
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr: {proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected a one-line message, got: {proc.stderr!r}"
    assert str(port) in lines[0] and option in lines[0], lines[0]


def test_busy_index_port_is_a_one_line_message(ports) -> None:
    port = ports.free()
    with occupied(port):
        proc = python("serve.py", "--port", str(port), timeout=60)
    assert_one_line_port_error(proc, port, "--port")


def test_viser_port_is_deprecated_and_decides_nothing(ports) -> None:
    """``--viser-port`` is still accepted (old scripts), says it is ignored, and no viewer
    listens there: the viewers are paths of ``--port``."""
    port, old = ports.free(), ports.free()
    with serving("--port", str(port), "--viser-port", str(old)) as server:
        server.wait_for("Ready")
        out = "\n".join(server.lines)
        assert f"http://127.0.0.1:{port}/lessons/{IDS[0]}/" in out and f":{old}" not in out
        assert ports.bindable(old), "something listens on the deprecated --viser-port"
        rc, err = server.stop(signal.SIGTERM)
    assert rc == 0 and "deprecated" in err and "Traceback" not in err, err


def test_unknown_default_lesson_exits_2(ports) -> None:
    proc = python("serve.py", "--lesson", "nope", "--port", str(ports.free()), timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "'nope'" in proc.stderr and all(i in proc.stderr for i in IDS)


@pytest.mark.parametrize(
    ("host", "network"),
    [
        ("127.0.0.1", False),
        ("localhost", False),
        ("::1", False),
        ("127.0.0.2", True),  # a loopback alias: network mode on purpose (testable)
        ("0.0.0.0", True),
        ("192.168.1.20", True),
        ("10.0.0.1", True),
        ("::", True),
        ("lab.example.org", True),
    ],
)
def test_network_mode(host: str, network: bool) -> None:
    """Which --host values get the network warning (and the API token)."""
    assert cli._network_mode(host) is network


def test_foreign_host_address_is_refused_in_one_line(
    ports, capsys: pytest.CaptureFixture[str]
) -> None:
    """192.0.2.1 (TEST-NET-1) is no address of this machine: one line naming it and --host.
    (The network-mode warning itself is exercised on 127.0.0.2 in test_security.py.)"""
    rc = cli.serve(["--host", "192.0.2.1", "--port", str(ports.free())])
    err = capsys.readouterr().err
    assert rc == 2
    assert "192.0.2.1" in err and "--host" in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_a_typo_in_a_demo_is_one_line_naming_file_line_and_the_nearest_name(tmp_path) -> None:
    demo = tmp_path / "typo_tour.py"
    demo.write_text(
        'LESSON = "icr"\nTITLE = "typo"\n\n\ndef run(demo):\n    demo.reset()\n'
        "    demo.set(steeer=0.3)\n",
        encoding="utf-8",
    )
    proc = wmr_lab("demo", str(demo), "--headless")
    assert proc.returncode != 0
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert f"{demo.name}:7:" in lines[0] and "'steeer'" in lines[0], lines[0]
    assert "did you mean 'steer'?" in lines[0], lines[0]
    debug = wmr_lab("demo", str(demo), "--headless", "--debug")
    assert debug.returncode != 0 and "Traceback" in debug.stderr  # --debug shows it


def test_unknown_lesson_suggests_the_nearest_id() -> None:
    proc = wmr_lab("check", "ackermen")
    assert proc.returncode == 2 and "did you mean 'ackermann'?" in proc.stderr, proc.stderr


def test_export_writes_one_html_file_and_refuses_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "trailer.html"
    assert (
        cli.main(["export", "trailer", "--set", "speed=-1.5", "--seconds", "2", "--out", str(out)])
        == 0
    )
    page = out.read_text(encoding="utf-8")
    assert "Truck and trailer" in page and "-1.5 m/s" in page and 'id="wmr-export"' in page
    assert f"wrote {out}" in capsys.readouterr().out
    cases = [
        (["export", "nope"], "no lesson 'nope'"),
        (["export", "icr", "--set", "steer=9"], "out of range"),
        (["export", "icr", "--set", "stear=0.1"], "steer"),  # did you mean
        (["export", "icr", "--seconds", "500"], "--seconds must be in (0, 120]"),
        (["export", "icr", "--out", str(tmp_path / "no" / "x.html")], "cannot write"),
        (["export"], "give a lesson id or --demo FILE"),
    ]
    for argv, message in cases:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err, (argv, err)
    assert not (tmp_path / "no").exists()
