"""One port: the lab's FastAPI app serves each lesson's viewer page and relays its websocket.

* ``GET /lessons/{id}/`` is viser's own client page (the one file its wheel ships);
* its client opens the websocket at ``/lessons/{id}`` (the page's path without the trailing
  slash), which this module relays to that lesson's internal viser server on 127.0.0.1 (an
  OS-assigned port, behind :mod:`wmr_lab.serve.door`).

The relay is the door, so it applies the HTTP side's rules to the opening handshake (Origin,
Sec-Fetch-Site, Host, and in network mode a class or instructor cookie), caps each message
(``max_message``; viser's client sends small ones) and each connection's message rate
(``max_rate`` per second over a burst of ``burst``; a connection that goes over is closed), and
caps the connections from one client address (``max_sessions``); it passes on only the
messages a viewer's browser sends (:data:`VIEWER_MESSAGES`). Each upstream connection
carries the role of its browser (``local``, ``student`` or ``instructor``), so the lab knows
which tabs may present.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect

from wmr_lab.serve import door
from wmr_lab.serve.guard import ROLE_SCOPE_KEY, carries_token
from wmr_lab.serve.lane import DirectLane

log = logging.getLogger("wmr_lab.relay")


@dataclass
class RelaySettings:
    """The door's limits (defaults: ample for a real browser, tight for a flood)."""

    max_message: int = 1 << 20  # bytes per websocket message from a browser
    max_rate: float = 200.0  # messages per second per connection, sustained
    burst: float = 400.0  # messages a connection may send at once before the rate applies
    max_sessions: int = 24  # open viewer connections per client address


PAGE_SCRIPT = b"""<script>
/* WMR Lab: under software WebGL (no GPU: SwiftShader, llvmpipe), multisampling costs about a
   quarter of every frame; the 3D view is drawn without it there (?aa=1 keeps it). */
(function () {
  if (/[?&]aa=1/.test(location.search)) return;
  var soft = false;
  try {
    var gl = document.createElement("canvas").getContext("webgl");
    var info = gl && gl.getExtension("WEBGL_debug_renderer_info");
    var name = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
    soft = /swiftshader|llvmpipe|softpipe|software/i.test(name);
    var lose = gl && gl.getExtension("WEBGL_lose_context");
    if (lose) lose.loseContext();
  } catch (err) { soft = false; }
  if (!soft) return;
  window.__wmrSoftwareWebGL = true;
  var getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (kind, attrs) {
    if (kind === "webgl2" || kind === "webgl") {
      attrs = Object.assign({}, attrs || {}, { antialias: false });
    }
    return getContext.call(this, kind, attrs);
  };
})();
/* WMR Lab: arrow and paging keys on a focused slider, input or selector move that control
   only. viser's client also orbits the camera on them, from a listener on the document: the
   key is stopped at the body, after the control (inside the page's root) has handled it. */
addEventListener("DOMContentLoaded", function () {
  var keys = ["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", "PageUp", "PageDown",
              "Home", "End"];
  document.body.addEventListener("keydown", function (e) {
    var t = e.target;
    if (keys.indexOf(e.key) >= 0 && t && t.closest &&
        t.closest('[role="slider"], input, textarea, select, [role="combobox"]')) {
      e.stopPropagation();
    }
  });
});
</script>
"""


def viewer_page() -> bytes:
    """viser's client page (one self-contained HTML file in the viser wheel), with our small
    script (:data:`PAGE_SCRIPT`) at the start of its head."""
    import viser

    page = (Path(viser.__file__).parent / "client" / "build" / "index.html").read_bytes()
    head = page.find(b"<head>")
    if head < 0:  # a page of another shape: serve it as it is
        return page
    at = head + len(b"<head>")
    return page[:at] + b"\n" + PAGE_SCRIPT + page[at:]


VIEWER_MESSAGES = frozenset({"ViewerCameraMessage", "GuiUpdateMessage", "FileTransferPartAck"})
"""What a lab viewer's browser sends: its camera, its controls' values, and the acks of a file
it downloads (measured: a browser driving every control of three lessons sent only the first
two). viser's servers also take file uploads (kept in memory until complete), share-tunnel
requests (an outside connection), command-palette and form messages; the lab uses none, and
the relay drops them before they reach viser."""


def viewer_message_problem(data: bytes) -> tuple[str, bool]:
    """``("", True)`` for a message a viewer may send; otherwise why not, and whether it is
    only dropped (a known message the lab does not use) rather than ending the connection
    (bytes that are no viser message at all)."""
    try:
        message = msgspec.msgpack.decode(data)
    except (msgspec.DecodeError, ValueError):
        return "not a viewer message", False
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        return "not a viewer message", False
    kind = message["type"]
    if kind not in VIEWER_MESSAGES:
        return f"{kind} is not taken from viewers", True
    if kind == "GuiUpdateMessage":
        updates = message.get("updates")
        if not isinstance(updates, dict) or set(updates) != {"value"}:
            return "a control's update carries only its value", True
    return "", True


class _Bucket:
    """A token bucket: ``take()`` is False once a connection sends faster than its rate."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.t = burst, time.monotonic()

    def take(self) -> bool:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.t) * self.rate)
        self.t = now
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


def make_relay_router(lab: Any, admit: Any, settings: RelaySettings | None = None) -> APIRouter:
    """The viewer routes. ``admit(request_or_websocket) -> (role | None, reason)`` decides who
    gets in (the guard's Origin/Host/cookie rules); ``lab`` is the running :class:`Lab`."""
    settings = settings or RelaySettings()
    router = APIRouter()
    page = viewer_page()
    open_by_address: dict[str, int] = {}

    def known(lesson_id: str) -> bool:
        return lesson_id in lab.servers

    @router.get("/lessons/{lesson_id}/", include_in_schema=False)
    def viewer(lesson_id: str, request: Request) -> Response:
        if not known(lesson_id):
            return Response(f"no lesson {lesson_id!r}\n", 404, media_type="text/plain")
        role, reason = admit(request)
        if role is None:
            return Response(reason, 403, media_type="text/plain")
        return HTMLResponse(page, headers={"Cache-Control": "no-store"})

    @router.get("/lessons/{lesson_id}", include_in_schema=False)
    def viewer_slash(lesson_id: str, request: Request) -> Response:
        query = f"?{request.url.query}" if request.url.query else ""
        return RedirectResponse(f"/lessons/{lesson_id}/{query}", status_code=308)

    @router.websocket("/lessons/{lesson_id}")
    async def relay(websocket: WebSocket, lesson_id: str) -> None:
        offered = websocket.headers.get("sec-websocket-protocol", "")
        subprotocol = next(
            (p.strip() for p in offered.split(",") if p.strip().startswith("viser-v")), None
        )
        if not known(lesson_id):
            await _refuse(websocket, subprotocol, 1008, "no such lesson")
            return
        role, reason = admit(websocket)
        if role is None:
            await _refuse(websocket, subprotocol, 1008, reason)
            return
        address = websocket.client.host if websocket.client else "?"
        if open_by_address.get(address, 0) >= settings.max_sessions:
            await _refuse(websocket, subprotocol, 1013, "too many viewers from this address")
            return
        open_by_address[address] = open_by_address.get(address, 0) + 1
        tab = secrets.token_urlsafe(12)
        link = TabLink(asyncio.get_running_loop(), websocket)
        lab.tabs[tab] = link
        try:
            await _pump(websocket, lab, lesson_id, role, subprotocol, settings, tab, link)
        finally:
            lab.tabs.pop(tab, None)
            link.lane.close()
            left = open_by_address.get(address, 1) - 1
            if left:
                open_by_address[address] = left
            else:
                open_by_address.pop(address, None)

    return router


class TabLink:
    """What the lab holds of one relayed browser tab (``lab.tabs[tab]``): ``link(route)``
    switches the tab's upstream (thread-safe); ``link.lane`` sends a private session's own
    messages straight to the browser (:mod:`wmr_lab.serve.lane`)."""

    def __init__(self, loop: asyncio.AbstractEventLoop, websocket: WebSocket) -> None:
        self._loop = loop
        self.switches: asyncio.Queue[str] = asyncio.Queue()
        self.lane = DirectLane(loop, websocket.send_bytes)

    def __call__(self, route: str) -> None:
        self._loop.call_soon_threadsafe(self.switches.put_nowait, route)


async def _refuse(websocket: WebSocket, subprotocol: str | None, code: int, reason: str) -> None:
    """Refuse a viewer with a close code and a reason it can read. (Closing before the handshake
    is answered makes it an HTTP 403 with no body: the reason would be lost.) Nothing is sent
    before the close."""
    await websocket.accept(subprotocol=subprotocol)
    await websocket.close(code=code, reason=reason[:120])


async def _pump(
    websocket: WebSocket,
    lab: Any,
    lesson_id: str,
    role: str,
    subprotocol: str | None,
    settings: RelaySettings,
    tab: str,
    link: TabLink,
) -> None:
    """Relay one browser tab. Its upstream is the lesson's private viser server, or its class
    server (``lab.route``); a switch (``lab.tabs[tab](route)``) moves the tab to the other
    upstream on the same browser websocket, replaying the tab's first message (its camera).
    A private session's own messages come down the tab's direct lane instead (``link.lane``,
    attached by the lab), sent by a task of this tab."""
    import websockets.asyncio.client as ws_client
    import websockets.exceptions as ws_exc
    from websockets.typing import Subprotocol

    route, came_from = lab.route(lesson_id, role), ""

    async def connect() -> Any:
        headers = {door.RELAY_HEADER: lab.relay_secret, door.ROLE_HEADER: role}
        headers[door.TAB_HEADER] = tab
        if came_from:
            headers[door.FROM_HEADER] = came_from
        return await ws_client.connect(
            f"ws://127.0.0.1:{lab.port_for(lesson_id, route)}/",
            subprotocols=[Subprotocol(subprotocol)] if subprotocol else None,
            additional_headers=headers,
            max_size=None,  # the lab's own scene messages can be large
            compression=None,
            ping_interval=None,
            open_timeout=10,
            proxy=None,
        )

    try:
        upstream = await connect()
    except (OSError, ws_exc.WebSocketException, asyncio.TimeoutError):
        log.warning("relay: the viewer of %s did not answer", lesson_id)
        await _refuse(websocket, subprotocol, 1011, "the lesson's viewer is not running")
        return
    await websocket.accept(subprotocol=subprotocol)
    bucket = _Bucket(settings.max_rate, settings.burst)
    first: list[bytes] = []  # the tab's first message (its camera), replayed after a switch

    async def down_to_up() -> None:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("bytes")
            if data is None:
                text = message.get("text")
                data = text.encode() if text is not None else b""
            if len(data) > settings.max_message:
                await websocket.close(code=1009, reason="message too big")
                return
            if not bucket.take():
                await websocket.close(code=1008, reason="too many messages")
                return
            problem, keep_open = viewer_message_problem(data)
            if problem:
                if not keep_open:
                    await websocket.close(code=1003, reason=problem)
                    return
                log.debug("relay: dropped a message from a %s viewer: %s", role, problem)
                continue
            if not first:
                first.append(data)
            try:
                await upstream.send(data)
            except ws_exc.ConnectionClosed:  # the upstream is being switched: drop it
                continue

    async def up_to_down() -> None:
        try:
            async for data in upstream:
                if isinstance(data, str):
                    await websocket.send_text(data)
                else:
                    await websocket.send_bytes(data)
        except (WebSocketDisconnect, RuntimeError):  # the browser left mid-send: the tab ends
            return

    down = asyncio.create_task(down_to_up())
    lane = asyncio.create_task(_lane_task(link.lane, websocket))
    up: asyncio.Task[None] | None = None
    try:
        while True:
            up = asyncio.create_task(up_to_down())
            switch = asyncio.create_task(link.switches.get())
            done, _ = await asyncio.wait({down, up, switch}, return_when=asyncio.FIRST_COMPLETED)
            if switch not in done:
                switch.cancel()
                return  # the browser or the upstream ended
            up.cancel()
            with contextlib.suppress(BaseException):
                await up
            await link.lane.finish()  # the old session's last messages, then no more
            with contextlib.suppress(Exception):
                await upstream.close()
            came_from, route = route, switch.result()
            upstream = await connect()
            for data in first:
                await upstream.send(data)
    except (WebSocketDisconnect, ws_exc.ConnectionClosed, OSError):
        pass
    finally:
        link.lane.close()
        for task in (down, up, lane):  # every direction ends with the tab (and its errors)
            if task is not None:
                task.cancel()
                with contextlib.suppress(BaseException):
                    await task
        with contextlib.suppress(Exception):
            await upstream.close()
        with contextlib.suppress(Exception):
            await websocket.close()


async def _lane_task(lane: DirectLane, websocket: WebSocket) -> None:
    try:
        await lane.run()
    except (WebSocketDisconnect, RuntimeError, OSError):  # the browser left mid-send
        lane.close()
    except Exception:  # the tab would get no more frames: close it (viser's page reconnects)
        log.exception("relay: a tab's direct lane failed")
        lane.close()
        with contextlib.suppress(Exception):
            await websocket.close(code=1011, reason="the lab could not send this tab's frames")


def same_origin_problem(headers: list[tuple[bytes, bytes]], allowed_hosts: set[str] | None) -> str:
    """Why a browser request or websocket handshake is refused ("" when it is not): a Host that
    is not the lab's, more than one Host or Origin header, an Origin other than the lab's own,
    or a request its browser marks cross-site."""
    values: dict[str, list[str]] = {}
    for key, value in headers:
        values.setdefault(key.decode("latin-1").lower(), []).append(value.decode("latin-1"))
    hosts, origins = values.get("host", []), values.get("origin", [])
    if len(hosts) > 1 or len(origins) > 1:
        return "more than one Host or Origin header"
    host = hosts[0].lower() if hosts else ""
    if allowed_hosts is not None and host not in allowed_hosts:
        return f"host {host!r} is not this lab's address"
    if origins:
        from urllib.parse import urlsplit

        if origins[0] == "null" or urlsplit(origins[0]).netloc.lower() != host:
            return f"cross-origin request from {origins[0]!r} refused"
    if any(v.strip().lower() == "cross-site" for v in values.get("sec-fetch-site", [])):
        return "cross-site request refused"
    return ""


# --- network mode: two kinds of browser ------------------------------------------------------
ROLE_COOKIE = "wmr_role"
XSRF_COOKIE = "wmr_xsrf"
ASK_PAGE = """<!doctype html><meta charset="utf-8"><title>WMR Lab</title>
<body style="font-family: sans-serif; max-width: 40em; margin: 4em auto">
<h1>WMR Lab</h1><p>This lab is served to a class. Open the <b>class link</b> your instructor
gave you (it ends in <code>/join/…</code>). Instructors: open the login link the lab printed when
it started.</p></body>"""


class Roles:
    """Who a browser is in network mode, from a signed cookie.

    * a **student** opened the class link ``/join/CODE``: the lab sets ``wmr_role=student…``;
    * the **instructor** opened ``/login?token=TOKEN`` once: ``wmr_role=instructor…`` and an
      ``wmr_xsrf`` cookie that the page must echo in ``X-XSRF-Token`` for HTTP writes (double
      submit, as Jupyter does);
    * anyone else gets a page that asks for the class link: no viewer, no API reads.

    The HTTP token (``Authorization: Bearer``, ``X-WMR-Token``, ``?token=``) keeps working for
    scripts. In loopback mode (``network=False``) every browser is ``local``: no login, no code.
    """

    def __init__(self, network: bool, token: str | None, join_code: str | None) -> None:
        import secrets

        self.network = network
        self.token = token
        self.join_code = join_code
        self._key = secrets.token_bytes(32)
        self.xsrf = secrets.token_urlsafe(24)

    def sign(self, role: str) -> str:
        import hashlib
        import hmac

        mac = hmac.new(self._key, role.encode(), hashlib.sha256).hexdigest()[:32]
        return f"{role}.{mac}"

    def role_of_cookie(self, value: str | None) -> str | None:
        import hmac

        if not value or "." not in value:
            return None
        role = value.split(".", 1)[0]
        if role in ("student", "instructor") and hmac.compare_digest(value, self.sign(role)):
            return role
        return None

    def role(self, cookies: dict[str, str], query_token: str | None) -> str | None:
        if not self.network:
            return "local"
        if query_token and self.token and _same(query_token, self.token):
            return "instructor"
        return self.role_of_cookie(cookies.get(ROLE_COOKIE))


def _same(a: str, b: str) -> bool:
    import hmac

    return hmac.compare_digest(a.encode(), b.encode())


def _cookies(headers: list[tuple[bytes, bytes]]) -> dict[str, str]:
    from http.cookies import SimpleCookie

    out: dict[str, str] = {}
    for key, value in headers:
        if key.lower() == b"cookie":
            jar: SimpleCookie = SimpleCookie()
            try:
                jar.load(value.decode("latin-1"))
            except Exception:  # a malformed cookie header is no cookie
                continue
            out.update({k: m.value for k, m in jar.items()})
    return out


class NetworkGate:
    """ASGI middleware in front of everything (network mode only): a browser without a class or
    instructor cookie, or the token, gets the ask-for-the-class-link page (403); an instructor's
    cookie plus the matching ``X-XSRF-Token`` header counts as the token for HTTP writes."""

    OPEN = ("/join/", "/login", "/favicon.ico")

    def __init__(self, app: Any, roles: Roles) -> None:
        self.app = app
        self.roles = roles

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not self.roles.network:
            await self.app(scope, receive, send)
            return
        path: str = scope.get("path", "")
        if path.startswith(self.OPEN):
            await self.app(scope, receive, send)
            return
        from urllib.parse import parse_qs

        headers = scope["headers"]
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        token = (query.get("token") or [None])[0]
        has_token = self.roles.token is not None and carries_token(scope, self.roles.token)
        role = self.roles.role(_cookies(headers), token)
        if role is None and not has_token:
            if path.startswith("/api/"):  # a script: say what it lacks, as the guard does
                status, kind = 401, b"application/json"
                body = (
                    b'{"detail": "this lab is on the network: requests need its token '
                    b'(or a browser the class link)"}'
                )
            else:
                status, kind, body = 403, b"text/html; charset=utf-8", ASK_PAGE.encode()
            await send(
                {
                    "type": "http.response.start",
                    "status": status,
                    "headers": [
                        (b"content-type", kind),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
            return
        scope = {**scope, ROLE_SCOPE_KEY: role}  # the guard words its refusals by it
        if role == "instructor" and self.roles.token:
            xsrf = next((v for k, v in headers if k.lower() == b"x-xsrf-token"), None)
            cookie = _cookies(headers).get(XSRF_COOKIE)
            if (
                xsrf
                and cookie
                and _same(xsrf.decode("latin-1"), cookie)
                and _same(cookie, self.roles.xsrf)
            ):
                scope = dict(scope)
                scope["headers"] = [*headers, (b"x-wmr-token", self.roles.token.encode())]
        await self.app(scope, receive, send)


def make_role_router(roles: Roles) -> APIRouter:
    """``/join/CODE`` (the class link) and ``/login?token=…`` (the instructor, once)."""
    router = APIRouter(include_in_schema=False)

    def cookie_kwargs() -> dict[str, Any]:
        return {"httponly": True, "samesite": "strict", "max_age": 12 * 3600}

    @router.get("/join/{code}")
    def join(code: str) -> Response:
        if not roles.network or not roles.join_code or not _same(code, roles.join_code):
            return HTMLResponse(ASK_PAGE, 403)
        out = RedirectResponse("/", status_code=303)
        out.set_cookie(ROLE_COOKIE, roles.sign("student"), **cookie_kwargs())
        return out

    @router.get("/login")
    def login(token: str = "") -> Response:
        if not roles.network or not roles.token or not _same(token, roles.token):
            return HTMLResponse(ASK_PAGE, 403)
        out = RedirectResponse("/", status_code=303)  # the token leaves the address bar
        out.set_cookie(ROLE_COOKIE, roles.sign("instructor"), **cookie_kwargs())
        out.set_cookie(XSRF_COOKIE, roles.xsrf, samesite="strict", max_age=12 * 3600)
        return out

    return router


def make_admit(roles: Roles, allowed_hosts: set[str] | None) -> Any:
    """``admit(request_or_websocket) -> (role | None, reason)`` for the viewer routes."""

    def admit(conn: Any) -> tuple[str | None, str]:
        headers = conn.scope["headers"]
        problem = same_origin_problem(headers, allowed_hosts)
        if problem:
            return None, problem
        role = roles.role(_cookies(headers), conn.query_params.get("token"))
        if role is None:
            return None, "open the class link your instructor gave you (…/join/…)"
        return role, ""

    return admit
