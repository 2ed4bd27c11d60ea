"""The internal viser ports are no second door: only the lab's own relay gets in.

Each lesson's viser server listens on 127.0.0.1 at an OS-assigned port that is never announced;
browsers reach it only through the relay on the lab's one port (:mod:`wmr_lab.serve.relay`),
which checks Origin, Host, cookies, message sizes and rates. But any page open in the
instructor's browser can reach 127.0.0.1, and viser's own server checks no Origin and takes
50 MiB messages. So every opening handshake on an internal port must carry the lab's relay
secret (header ``X-WMR-Relay``) or it is refused with 403 before any websocket exists, and
messages on an internal port are capped at 1 MiB.

viser 1.1.1 has no public hook for this. The pinned private hook: viser's
``WebsockServer._background_worker`` calls ``websockets.asyncio.server.serve(ws_handler, ...,
process_request=..., max_size=50 MiB)``; :func:`install` wraps that ``serve`` so that, for
viser's handler only (recognised by its qualified name), ``process_request`` first checks the
secret and ``max_size`` is capped. ``tests/test_door.py`` connects straight to every internal
port and proves the refusal, and fails loudly if viser stops calling ``serve`` this way.

The relay also tells the lab which kind of browser a connection serves (header ``X-WMR-Role``):
:func:`role_of` reads it back from viser's connection table (private too, pinned by the tests).
"""

from __future__ import annotations

import hmac
import http
import inspect
import threading
from typing import Any

RELAY_HEADER = "X-WMR-Relay"
ROLE_HEADER = "X-WMR-Role"
TAB_HEADER = "X-WMR-Tab"  # the relay's id of the browser tab (to switch its upstream)
FROM_HEADER = "X-WMR-From"  # "class" when a follower moves to a private session
INTERNAL_MAX_MESSAGE = 1 << 20  # bytes: viser's client sends small messages
VISER_HANDLER = "WebsockServer._background_worker.<locals>.ws_handler"

_secrets: set[str] = set()
_lock = threading.Lock()
_installed: list[Any] = []  # the original ``serve``, once installed
applied = 0  # viser servers started behind the door (the tests read it)


def register(secret: str) -> None:
    """Accept handshakes that carry this secret (one per running lab)."""
    with _lock:
        _secrets.add(secret)


def unregister(secret: str) -> None:
    with _lock:
        _secrets.discard(secret)


def _known(value: str | None) -> bool:
    if not value:
        return False
    with _lock:
        known = tuple(_secrets)
    # compare against every secret, timing-safe: no early exit on a match
    return sum(hmac.compare_digest(value, s) for s in known) > 0


def install() -> None:
    """Wrap ``websockets.asyncio.server.serve`` once (idempotent)."""
    import websockets.asyncio.server as ws_server

    with _lock:
        if _installed:
            return
        original = ws_server.serve
        _installed.append(original)

    def serve(handler: Any, *args: Any, **kwargs: Any) -> Any:
        global applied
        if getattr(handler, "__qualname__", "").endswith(VISER_HANDLER):
            kwargs["process_request"] = _gate(kwargs.get("process_request"))
            kwargs["max_size"] = INTERNAL_MAX_MESSAGE
            applied += 1
        return original(handler, *args, **kwargs)

    ws_server.serve = serve  # type: ignore[misc,assignment]  # the pinned hook (module docstring)
    _guard_gui_updates()


def _guard_gui_updates() -> None:
    """A control's value that viser cannot cast (a word for a slider, a list for a checkbox)
    raised inside viser's update handler: a traceback in the instructor's terminal per crafted
    message. The handler now logs one line and ignores the message (the value is unchanged).
    viser 1.1 registers ``GuiApi._handle_gui_updates`` when a server is made, so this runs
    before the lab makes any."""
    import logging

    from viser import _gui_api

    original = _gui_api.GuiApi._handle_gui_updates
    if getattr(original, "guarded", False):
        return

    async def handle(self: Any, client_id: Any, message: Any) -> None:
        try:
            await original(self, client_id, message)
        except (ValueError, TypeError, AssertionError, OverflowError) as exc:
            logging.getLogger("wmr_lab.door").warning(
                "ignored a control update from client %s: %s: %s",
                client_id,
                type(exc).__name__,
                exc,
            )

    handle.guarded = True  # type: ignore[attr-defined]
    _gui_api.GuiApi._handle_gui_updates = handle  # type: ignore[method-assign]


def _gate(inner: Any) -> Any:
    async def process_request(connection: Any, request: Any) -> Any:
        if not _known(request.headers.get(RELAY_HEADER)):
            return connection.respond(
                http.HTTPStatus.FORBIDDEN,
                "This is an internal port of WMR Lab: open the lab's own address instead.\n",
            )
        if inner is None:
            return None
        out = inner(connection, request)
        return await out if inspect.isawaitable(out) else out

    return process_request


def role_of(server: Any, client_id: int) -> str | None:
    """The role the relay gave this viser client's connection ("local" when the lab's own
    tools connect with the key but no role), or None for a connection without the key."""
    if header_of(server, client_id, RELAY_HEADER) is None:
        return None
    return header_of(server, client_id, ROLE_HEADER) or "local"


def header_of(server: Any, client_id: int, name: str) -> str | None:
    """A header of the relayed handshake of this viser client (None without the relay key)."""
    connection = server._websock_server._live_connections.get(client_id)
    if connection is None or connection.request is None:
        return None
    headers = connection.request.headers
    if not _known(headers.get(RELAY_HEADER)):
        return None
    value = headers.get(name)
    return None if value is None else str(value)
