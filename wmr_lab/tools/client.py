"""A synthetic viser client: the fake browser tab the benchmark and the soak connect.

It speaks viser 1.1.1's protocol (see ``docs``: the wire format): websocket subprotocol
``viser-v<version>``; client -> server messages are plain msgpack maps with a ``type`` (here
``ViewerCameraMessage``, which makes viser fire ``on_client_connect``, and ``GuiUpdateMessage``
for a slider move or a button press); every server frame (a window of messages) is
``[u64 LE msgpack length][u64 LE compressed length][zstd(msgpack {"messages": [...]})]``
followed by raw binary buffers.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import math
import time
from collections.abc import Callable, Coroutine, Iterator
from typing import Any, TypeVar

import msgspec
import websockets
import zstandard
from websockets.asyncio.client import ClientConnection

T = TypeVar("T")

# message types that carry a ``name`` but are not scene messages
SCENE_PREFIXES = ("Gui", "Notification", "RunJavascript", "Theme", "ShareUrl", "SetGuiPanel")

# --------------------------------------------------------------------------- wire format


def encode_message(type_name: str, **fields: Any) -> bytes:
    """A client -> server viser message: a msgpack map with its ``type``."""
    return msgspec.msgpack.encode({"type": type_name, **fields})


def camera_message(width: int = 640, height: int = 360) -> dict[str, Any]:
    """A ``ViewerCameraMessage`` as the browser sends it first (fields of viser's
    ``_messages.py``; viser then fires ``on_client_connect``)."""
    return {
        "type": "ViewerCameraMessage",
        "wxyz": (1.0, 0.0, 0.0, 0.0),
        "position": (3.0, -3.0, 3.0),
        "fov": 1.0,
        "near": 0.01,
        "far": 1000.0,
        "image_height": height,
        "image_width": width,
        "look_at": (0.0, 0.0, 0.0),
        "up_direction": (0.0, 0.0, 1.0),
    }


def decode_window(data: bytes, dctx: zstandard.ZstdDecompressor | None = None) -> dict[str, Any]:
    """One server frame decoded: ``{"messages": [...], "timestampSec": ..., ...}``."""
    if len(data) < 16:
        raise ValueError(f"a viser frame has a 16-byte header; got {len(data)} bytes")
    inner_len = int.from_bytes(data[0:8], "little")
    comp_len = int.from_bytes(data[8:16], "little")
    dctx = dctx or zstandard.ZstdDecompressor()
    inner = dctx.decompress(data[16 : 16 + comp_len], max_output_size=inner_len)
    payload: dict[str, Any] = msgspec.msgpack.decode(inner)
    return payload


def is_scene(msg: dict[str, Any]) -> bool:
    """True for a scene message (one that names a scene node), not GUI or notification."""
    t = msg.get("type", "")
    return "name" in msg and not t.startswith(SCENE_PREFIXES)


def iter_strings(obj: Any) -> Iterator[str]:
    """Every string inside a decoded message (for "does the user see this text")."""
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from iter_strings(v)
    elif isinstance(obj, list | tuple):
        for v in obj:
            yield from iter_strings(v)


# --------------------------------------------------------------------------- helpers


def run_coroutine(coro: Coroutine[Any, Any, T]) -> T:
    """``asyncio.run`` in a fresh thread: works even when the caller's thread already runs an
    event loop (Playwright's sync API leaves one running in pytest's main thread)."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result()


async def wait_until(pred: Callable[[], bool], timeout: float, poll: float = 0.02) -> bool:
    """Poll ``pred`` until it holds or ``timeout`` seconds passed; its last value."""
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if pred():
            return True
        await asyncio.sleep(poll)
    return pred()


# --------------------------------------------------------------------------- client


class SyntheticClient:
    """One fake browser tab: connects, sends a camera message, records the frames it gets.

    Every frame's arrival time and size is kept. With ``decode=True`` every frame is decoded:
    the GUI elements the server created are indexed (first of each type and label: see
    :meth:`gui_element`), windows with scene messages are timed (``scene_windows``, ``stamps``
    with the server's ``timestampSec``, ``scene_event`` set on each) and, with
    ``keep_messages``, every decoded message is kept in ``messages`` (for :meth:`saw_text`).
    """

    def __init__(
        self,
        url: str,
        decode: bool = False,
        keep_messages: bool = True,
        *,
        headers: dict[str, str] | None = None,
        source: str | None = None,
    ) -> None:
        self.url = url
        self.headers = headers  # e.g. a Cookie (network mode) or an Origin
        self.source = source  # the local address to connect from (the relay caps per address)
        self.decode = decode
        self.keep_messages = keep_messages
        self.arrivals: list[float] = []
        self.bytes_received = 0
        self.messages: list[dict[str, Any]] = []
        self.gui: dict[tuple[str, str], dict[str, Any]] = {}
        self.scene_windows: list[float] = []  # receive times of windows with scene messages
        self.stamps: list[tuple[float, float]] = []  # (server timestampSec, received)
        self.scene_event = asyncio.Event()
        self.closed_by_server = False
        self._ws: ClientConnection | None = None
        self._task: asyncio.Task[None] | None = None
        self._dctx = zstandard.ZstdDecompressor()

    async def connect(self) -> None:
        import viser

        # websockets hands extra keywords to loop.create_connection: bind the source address
        extra: dict[str, Any] = {"local_addr": (self.source, 0)} if self.source else {}
        self._ws = await websockets.connect(
            self.url,
            subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")],
            compression=None,
            max_size=None,
            proxy=None,
            open_timeout=30,
            ping_interval=None,
            additional_headers=self.headers,
            **extra,
        )
        await self._ws.send(msgspec.msgpack.encode(camera_message()))
        self._task = asyncio.create_task(self._receive(self._ws))

    async def run(self, stop: asyncio.Event) -> None:
        """Connect, stay until ``stop`` is set, then close cleanly."""
        await self.connect()
        try:
            await stop.wait()
        finally:
            await self.close()

    async def _receive(self, ws: ClientConnection) -> None:
        try:
            async for data in ws:
                now = time.perf_counter()
                self.arrivals.append(now)
                self.bytes_received += len(data)
                if self.decode and isinstance(data, bytes):
                    self._on_window(decode_window(data, self._dctx), now)
        except websockets.ConnectionClosed:
            self.closed_by_server = True

    def _on_window(self, win: dict[str, Any], now: float) -> None:
        messages = win.get("messages", ())
        if self.keep_messages:
            self.messages.extend(messages)
        scene = False
        for m in messages:
            t = m.get("type", "")
            label = (m.get("props") or {}).get("label")
            if t.startswith("Gui") and "uuid" in m and isinstance(label, str):
                self.gui.setdefault((t, label), m)
            elif is_scene(m):
                scene = True
        if scene:
            self.scene_windows.append(now)
            self.stamps.append((float(win.get("timestampSec", math.nan)), now))
            self.scene_event.set()

    async def send(self, data: bytes) -> None:
        if self._ws is None:
            raise RuntimeError("not connected")
        await self._ws.send(data)

    async def send_gui(self, uuid: str, value: Any) -> float:
        """Set a GUI element's value like the browser does; the time just before sending."""
        t = time.perf_counter()
        await self.send(encode_message("GuiUpdateMessage", uuid=uuid, updates={"value": value}))
        return t

    def gui_element(self, type_name: str, label: str) -> dict[str, Any] | None:
        """The message that created a GUI element for this tab (needs ``decode``)."""
        return self.gui.get((type_name, label))

    def gui_uuid(self, type_name: str, label: str) -> str | None:
        """The uuid of a GUI element the server created for this tab (needs ``decode``)."""
        m = self.gui_element(type_name, label)
        return None if m is None else str(m["uuid"])

    async def press(self, type_name: str, label: str, value: Any) -> float:
        """Press a button (of a button group: ``value`` is the option) like the browser does."""
        uuid = self.gui_uuid(type_name, label)
        if uuid is None:
            raise LookupError(f"no {type_name} labelled {label!r} received")
        return await self.send_gui(uuid, value)

    def saw_text(self, *needles: str) -> bool:
        """True if some string the tab received contains every needle."""
        return any(all(n in s for n in needles) for m in self.messages for s in iter_strings(m))

    def frames_between(self, t0: float, t1: float) -> int:
        return sum(1 for t in self.arrivals if t0 <= t <= t1)

    def max_gap(self, t0: float, t1: float) -> float:
        """Largest gap between frames in [t0, t1], counting the window edges."""
        times = [t0] + [t for t in self.arrivals if t0 <= t <= t1] + [t1]
        return max(b - a for a, b in zip(times, times[1:], strict=False))

    async def close(self, abrupt: bool = False) -> None:
        if self._ws is not None:
            if abrupt:  # a killed tab: the TCP connection just goes away
                self._ws.transport.abort()
            else:
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self._ws.close(), 5.0)
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(BaseException):
                await self._task
