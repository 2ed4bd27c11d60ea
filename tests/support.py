"""Helpers shared by test modules (test modules cannot import ``conftest``: the browser tests'
own ``conftest.py`` shadows the name): ``python serve.py`` as a real process, and an HTML
parser that lists the URLs a page refers to."""

from __future__ import annotations

import os
import queue
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from html.parser import HTMLParser
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
READY_TIMEOUT = 60.0  # a generous bound for a loaded 2-core machine, not a timing assertion


class Server:
    """``python serve.py ...`` in a subprocess, its stdout read line by line on a thread."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "serve.py", *args],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def wait_for(self, text: str, timeout: float = READY_TIMEOUT) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {text!r} within {timeout} s; stdout: {self.lines}")
            try:
                line = self._q.get(timeout=left)
            except queue.Empty:
                continue
            if line is None:
                err = self.proc.stderr.read() if self.proc.stderr else ""
                raise AssertionError(f"server exited before {text!r}: {self.lines}\n{err}")
            self.lines.append(line)

    def stop(self, sig: int) -> tuple[int, str]:
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"serve.py did not stop within 10 s of signal {sig}") from None
        err = self.proc.stderr.read() if self.proc.stderr else ""
        return rc, err

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


@contextmanager
def serving(*args: str) -> Iterator[Server]:
    server = Server(*args)
    try:
        yield server
    finally:
        server.kill()


class Refs(HTMLParser):
    """The URLs a page refers to (``src``, ``href``, ``srcset``, ``action``, ``data``)."""

    def __init__(self, attrs: tuple[str, ...] = ("src", "href", "srcset", "action", "data")):
        super().__init__()
        self.attrs = attrs
        self.refs: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if name in self.attrs and value:
                self.refs.append(value)


@contextmanager
def occupied(port: int, host: str = "127.0.0.1") -> Iterator[None]:
    """Something else listens on ``host:port`` (IPv4 or IPv6) while the block runs."""
    s = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    s.bind((host, port))
    s.listen(1)
    try:
        yield
    finally:
        s.close()
