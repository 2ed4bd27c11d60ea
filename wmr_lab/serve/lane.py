"""A private tab's own messages, sent straight down its browser's websocket (the direct lane).

Without it, every frame of a private tab travels: viser's per-client message buffer, viser's
window loop and encoder on viser's event loop, a websocket to the relay, the relay's decode of
that websocket, and the relay's websocket to the browser. On two cores that path cost about
0.8 ms of the lab's CPU per frame, more than drawing the frame, and it is what kept 30 private
tabs from 30 frames/s (the classroom issue's scale target).

The lane takes a tab's messages where viser queues them (the connection's ``queue_message``)
and sends them on the browser's websocket, from the relay's event loop, as the same wire
windows viser's ``_message_producer`` makes (:func:`encode_window`: zstd-compressed msgpack plus
aligned binary buffers). The sim loop's frames are encoded on the relay's loop; a panel being
built or a control's answer on the thread that made it (see :meth:`DirectLane.kick`). What viser's buffer does for a single consumer, the lane
does too: a message replaces a pending one with the same redundancy key (a busy socket sends
only the newest pose), a removal drops the pending updates of its entity, and no window is cut
inside an ``atomic()`` block. Everything of that connection goes this way from the moment it is
attached (its GUI build included), so the two lanes never carry updates of the same element.
The broadcast buffer (messages for every tab of a server) and what the browser sends still go
through viser and the relay as before.

The hooks are viser 1.1's ``WebsockClientConnection.queue_message`` and ``atomic`` (instance
attributes set on one connection; the lane counts its own atomic blocks) and the buffer's
``message_from_id`` (empty when the lane attaches); ``tests/test_lane.py`` compares
:func:`encode_window` with viser's own producer byte for byte and runs a tab through the relay.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Awaitable, Callable, Iterator, Sequence
from typing import Any

import msgspec

log = logging.getLogger("wmr_lab.lane")

_PADDING = tuple(b"\x00" * i for i in range(8))


def encode_window(messages: Sequence[Any], compressor: Any) -> bytes:
    """One window of viser 1.1 messages on the wire, as viser's ``_message_producer`` sends it.

    Layout (little-endian): 8 bytes msgpack size, 8 bytes compressed size, the zstd-compressed
    msgpack of ``{"messages", "timestampSec", "binaryBufferLengths"}``, then each binary buffer
    (numpy arrays the messages carry) 8-byte aligned."""
    buffers: list[memoryview] = []
    dicts = tuple(m.as_serializable_dict(buffers) for m in messages)
    inner = msgspec.msgpack.encode(
        {
            "messages": dicts,
            "timestampSec": time.perf_counter(),
            "binaryBufferLengths": tuple(b.nbytes for b in buffers),
        }
    )
    packed = compressor.compress(inner)
    parts: list[bytes | memoryview] = [
        len(inner).to_bytes(8, "little"),
        len(packed).to_bytes(8, "little"),
        packed,
    ]
    offset = 16 + len(packed)
    for b in buffers:
        pad = -offset % 8
        if pad:
            parts.append(_PADDING[pad])
            offset += pad
        parts.append(b)
        offset += b.nbytes
    return b"".join(parts)


_batch = threading.local()


@contextlib.contextmanager
def batched_wakes() -> Iterator[None]:
    """Wake the lanes kicked in this block once, at its end (per event loop).

    Waking an event loop from another thread writes to its self-pipe, and that system call
    hands the GIL to another thread: the caller then waits for it back (up to the switch
    interval). The sim loop draws many tabs per tick, so it wakes the relay's loop once per
    tick instead of once per tab."""
    if getattr(_batch, "lanes", None) is not None:  # nested: the outer block wakes
        yield
        return
    lanes: list[DirectLane] = []
    _batch.lanes = lanes
    try:
        yield
    finally:
        _batch.lanes = None
        by_loop: dict[Any, list[DirectLane]] = {}
        for lane in lanes:
            by_loop.setdefault(lane._loop, []).append(lane)
        for loop, group in by_loop.items():
            try:
                loop.call_soon_threadsafe(_wake_all, group)
            except RuntimeError:  # that loop has closed
                for lane in group:
                    lane.closed = True


def _wake_all(lanes: list[DirectLane]) -> None:
    for lane in lanes:
        lane._wake.set()


class DirectLane:
    """The direct lane of one browser tab (see the module docstring).

    Made by the relay for each tab, on its event loop, with ``send`` (the browser websocket's
    ``send_bytes``); :meth:`attach` is called by the lab from any thread when a private session
    for this tab opens, :meth:`finish` by the relay when the tab's upstream is switched."""

    def __init__(self, loop: asyncio.AbstractEventLoop, send: Callable[[bytes], Awaitable[None]]):
        import zstandard

        self._loop = loop
        self._send = send
        self._compressor = zstandard.ZstdCompressor(level=1)  # as viser's producer
        self._lock = threading.Lock()
        self._pending: dict[Any, Any] = {}  # redundancy key -> message, oldest first
        self._owner: object | None = None  # the attached connection's token
        self._atomic = 0  # open atomic() blocks of the attached connection
        self._client_id: Any = None  # that connection's viser client id
        self._wake = asyncio.Event()
        self._inflight = False  # a window is encoded or on its way: new messages wait and merge
        # for the sender, in order: encoded windows, batches to encode, finish()'s futures
        self._ready: list[bytes | list[Any] | asyncio.Future[None]] = []
        self.closed = False

    # --- the lab's side (any thread) ------------------------------------------------------
    def attach(self, connection: Any) -> bool:
        """Route this viser connection's own messages through the lane (True), or leave it on
        viser's path (False: the lane is closed, or viser already holds messages for it that
        the lane could overtake)."""
        buffer = connection.get_message_buffer()
        if self.closed or buffer.message_from_id:
            return False
        token = object()
        with self._lock:
            self._owner, self._atomic = token, 0
            self._client_id = connection.client_id
            self._pending.clear()

        def queue_message(message: Any) -> None:
            self.push(message, token)

        @contextlib.contextmanager
        def atomic() -> Iterator[None]:
            # the lane's own counter: viser's (atomic_end) would wake viser's loop for nothing,
            # and a wake from another thread costs the caller a GIL hand-over. Only the attached
            # connection counts: a block of a connection the tab has left changes nothing.
            with self._lock:
                mine = token is self._owner
                if mine:
                    self._atomic += 1
            try:
                yield
            finally:
                done = False
                if mine:
                    with self._lock:
                        if token is self._owner:
                            self._atomic = max(self._atomic - 1, 0)
                            done = self._atomic == 0
                if done:
                    self.kick()

        connection.queue_message = queue_message
        connection.atomic = atomic
        return True

    def push(self, message: Any, token: object) -> None:
        key = message.redundancy_key()
        with self._lock:
            if token is not self._owner or self.closed:
                return  # a connection the tab has moved away from
            pending = self._pending
            if (
                message.lifecycle_phase == "remove"
                and message.entity_type is not None
                and message.entity_id_field is not None
            ):
                gone = (message.entity_type, getattr(message, message.entity_id_field))
                for k in [
                    k
                    for k, m in pending.items()
                    if m.lifecycle_phase is not None and m.entity_state_key() == gone
                ]:
                    del pending[k]
            if key is None:
                key = object()  # no redundancy: never replaced
            else:
                pending.pop(key, None)  # the newest goes last, as in viser's buffer
            pending[key] = message
            idle = self._atomic == 0
        if idle:
            self.kick()

    def kick(self) -> None:
        """Send what is pending, if the lane is idle. Outside :func:`batched_wakes` (a control's
        callback, a session being built: a panel is hundreds of messages) the window is encoded
        here, on the caller's thread, so the relay's loop, which serves every tab, only writes
        bytes. Inside it (the sim loop's frames) the relay's loop encodes, after one wake at the
        end of the batch. While a window is on its way, messages wait and merge; the relay's
        loop sends them after it."""
        lanes = getattr(_batch, "lanes", None)
        if lanes is not None:  # the sim loop's frames: encoded on the relay's loop (the sim
            with self._lock:  # thread's time is the budget of every tab's frame rate)
                if self._inflight or self._atomic or self.closed or not self._pending:
                    return
                self._inflight = True
            lanes.append(self)
            return
        while True:
            with self._lock:
                if self._inflight or self._atomic or self.closed or not self._pending:
                    return
                self._inflight = True
                batch = self._take_locked()
            data = self._encode(batch)
            if data is not None:
                break
            with self._lock:  # nothing to send after all; look again (more may have come)
                self._inflight = False
        with self._lock:
            self._ready.append(data)
        try:
            self._loop.call_soon_threadsafe(self._wake.set)
        except RuntimeError:  # the relay's loop has closed
            self.closed = True

    def _take_locked(self) -> list[Any]:
        me = self._client_id
        batch = [m for m in self._pending.values() if m.excluded_self_client != me]
        self._pending.clear()
        return batch

    def _encode(self, batch: list[Any]) -> bytes | None:
        if not batch:
            return None
        try:
            return encode_window(batch, self._compressor)
        except Exception as exc:  # a message viser cannot encode: this window only
            log.error("the direct lane dropped a window it could not encode: %r", exc)
            return None

    # --- the relay's side (its event loop) ------------------------------------------------
    async def finish(self) -> None:
        """The tab's upstream is about to be switched: what the old connection queued (its
        page's reset) goes out now, ahead of the new upstream's first window; after that the old
        connection's messages are dropped. Returns once the sender has sent it."""
        done = asyncio.get_running_loop().create_future()
        with self._lock:
            batch = self._take_locked()
            self._owner, self._atomic = None, 0
            if batch:
                self._ready.append(batch)  # encoded by the sender, in turn
            self._ready.append(done)
        self._wake.set()
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(asyncio.shield(done), 2.0)

    def close(self) -> None:
        with self._lock:
            self.closed = True
            self._owner, self._atomic = None, 0
            self._pending.clear()
            self._ready.clear()

    async def run(self) -> None:
        """Send windows until the tab closes (a task of the relay, one per tab)."""
        while not self.closed:
            await self._wake.wait()
            self._wake.clear()
            while not self.closed:
                with self._lock:
                    if self._ready:
                        item = self._ready.pop(0)
                    elif self._pending and not self._atomic:  # merged while a window was sent
                        item = self._take_locked()
                    else:
                        self._inflight = False  # the next kick encodes and sends at once
                        break
                if isinstance(item, asyncio.Future):  # finish() waits for what came before
                    if not item.done():
                        item.set_result(None)
                    continue
                data = item if isinstance(item, bytes) else self._encode(item)
                if data is None:
                    continue
                await self._send(data)  # waits while the browser's socket is full
