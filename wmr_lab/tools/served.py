"""A lab served as ``python serve.py`` serves it, inside this process: the :class:`Lab`, the
FastAPI app and uvicorn on a free loopback port (the one port: index, API and the relayed
viewers). The soak test, the benchmark's in-process figures and the tests use it, so their
synthetic tabs go through the relay like a browser's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from wmr_lab.tools.ports import free_port

SOURCES = tuple(f"127.0.0.{k}" for k in range(2, 250))
"""Loopback source addresses for synthetic tabs: the relay caps the viewers per client address,
so a load test spreads its tabs over these (Linux routes all of 127/8 to loopback)."""


def source_for(k: int) -> str:
    """The source address of synthetic tab number ``k`` (round robin over :data:`SOURCES`)."""
    return SOURCES[k % len(SOURCES)]


@dataclass
class ServedLab:
    lab: Any
    app: Any
    server: Any
    thread: threading.Thread
    port: int

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def ws_url(self, lesson_id: str) -> str:
        return f"ws://127.0.0.1:{self.port}/lessons/{lesson_id}"

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)
        self.lab.stop()


def serve_lab(lessons: Sequence[Any], port: int | None = None, **app_kwargs: Any) -> ServedLab:
    """Start a lab for ``lessons`` and serve it on ``port`` (a free one by default)."""
    import uvicorn

    from wmr_lab.serve.live import Lab
    from wmr_lab.serve.web import create_app

    port = port or free_port()
    lab = Lab(lessons=tuple(lessons), base_url=f"http://127.0.0.1:{port}")
    lab.start()
    app = create_app(lab, **app_kwargs)
    config = uvicorn.Config(
        app,
        host="127.0.0.1",
        port=port,
        log_level="warning",
        timeout_graceful_shutdown=0.5,  # type: ignore[arg-type]  # uvicorn takes a float
        ws_max_size=1 << 20,
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, name="wmr-lab-uvicorn", daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            lab.stop()
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.02)
    return ServedLab(lab, app, server, thread, port)
