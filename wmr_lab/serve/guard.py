"""Request guard for the HTTP API (an ASGI middleware), for a lab on a classroom network.

* **Host**: when the app knows its own addresses (``allowed_hosts``), a request whose ``Host``
  header names another host is refused with 403 (DNS-rebinding defence).
* **Origin**: a state-changing request (anything but GET/HEAD/OPTIONS), bodiless POSTs
  included, whose ``Origin`` is not this server's own origin, or that a browser marks
  ``Sec-Fetch-Site: cross-site``, is refused with 403. There is no CORS middleware at all, so no
  wildcard.
* **Token**: when the lab is bound to a network address it has an access token; every
  state-changing request must carry it (``Authorization: Bearer TOKEN``, ``X-WMR-Token`` or
  ``?token=``) or is refused with 401.
* **One of each**: a request with two ``Host``, ``Origin`` or ``Sec-Fetch-Site`` headers is
  refused with 403 (which one counts would differ between layers); ``Sec-Fetch-Site`` is
  compared case-insensitively.
* **Text**: a JSON body holding a lone UTF-16 surrogate (``"\\ud800"``, in a key or a string) is
  refused with 422 naming the parameter: it is no character and could not be sent back.
* **Size and rate**: bodies over ``max_body`` bytes get 413; more than ``rate`` state-changing
  requests per second from one client (burst ``burst``) get 429.
"""

from __future__ import annotations

import hmac
import json
import re
import threading
import time
from collections.abc import Iterable
from typing import Any
from urllib.parse import parse_qs, urlsplit

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
HEAVY_READS = ("/trajectory", "/export")  # GETs that build a whole run: rate-limited per client
# headers a request may carry once: two Origin (or Host) headers are refused with 403
ROLE_SCOPE_KEY = "wmr.role"  # set by the network gate: the browser's role from its cookie
SINGLE_HEADERS = frozenset({"host", "origin", "sec-fetch-site"})
_SURROGATE_ESCAPE = re.compile(rb"\\u[dD][89a-fA-F]")


def _first_surrogate(text: str) -> str | None:
    for ch in text:
        if "\ud800" <= ch <= "\udfff":
            return ch
    return None


def lone_surrogate_in_json(body: bytes) -> str | None:
    """A message naming where a JSON body holds a lone UTF-16 surrogate (``"\\ud800"``, which
    is no character and cannot be stored, shown or sent back), or None.

    Bodies that are not JSON are left to the route (which answers them with its own 4xx)."""
    if not _SURROGATE_ESCAPE.search(body):
        return None  # raw UTF-8 cannot carry a surrogate: only a \\u escape can
    try:
        data = json.loads(body)
    except (ValueError, RecursionError):
        return None

    def where(value: Any, name: str | None) -> str | None:
        if isinstance(value, str):
            ch = _first_surrogate(value)
            if ch is not None:
                what = "the body" if name is None else f"the value of {name!r}"
                return f"{what} holds a lone UTF-16 surrogate ({ch!r}), which is not a character"
        elif isinstance(value, dict):
            for key, item in value.items():
                ch = _first_surrogate(key)
                if ch is not None:
                    return (
                        f"parameter {key!r}: the name holds a lone UTF-16 surrogate ({ch!r}), "
                        "which is not a character"
                    )
                found = where(item, key if name is None else name)
                if found is not None:
                    return found
        elif isinstance(value, list):
            for item in value:
                found = where(item, name)
                if found is not None:
                    return found
        return None

    try:
        return where(data, None)
    except RecursionError:
        return "the JSON body is nested too deeply"


class Guard:
    def __init__(
        self,
        app: Any,
        *,
        token: str | None = None,
        allowed_hosts: Iterable[str] | None = None,
        max_body: int = 64 * 1024,
        rate: float = 100.0,
        burst: float = 200.0,
        heavy_rate: float = 4.0,
        heavy_burst: float = 10.0,
    ) -> None:
        self.app = app
        self.token = token
        self.allowed_hosts = {h.lower() for h in allowed_hosts} if allowed_hosts else None
        self.max_body = max_body
        self.rate = rate
        self.burst = burst
        # heavy reads (a whole trajectory, an export): their own, tighter bucket per client
        self.heavy_rate, self.heavy_burst = heavy_rate, heavy_burst
        self._heavy: dict[str, tuple[float, float]] = {}
        self._buckets: dict[str, tuple[float, float]] = {}
        self._lock = threading.Lock()

    async def _deny(self, send: Any, status: int, message: str) -> None:
        body = json.dumps({"detail": message}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    def _allow_rate(self, client: str, heavy: bool = False) -> bool:
        buckets = self._heavy if heavy else self._buckets
        rate, burst = (self.heavy_rate, self.heavy_burst) if heavy else (self.rate, self.burst)
        now = time.monotonic()
        with self._lock:
            tokens, last = buckets.get(client, (burst, now))
            tokens = min(burst, tokens + (now - last) * rate)
            if tokens < 1.0:
                buckets[client] = (tokens, now)
                return False
            buckets[client] = (tokens - 1.0, now)
            if len(buckets) > 10_000:  # bounded memory
                buckets.clear()
            return True

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers: dict[str, str] = {}
        for k, v in scope["headers"]:
            name = k.decode("latin-1").lower()
            if name in headers and name in SINGLE_HEADERS:
                # which one would count is up to each layer: refuse instead of guessing
                await self._deny(send, 403, f"more than one {name!r} header; refused")
                return
            headers[name] = v.decode("latin-1")
        host = headers.get("host", "").lower()
        if self.allowed_hosts is not None and host not in self.allowed_hosts:
            await self._deny(send, 403, f"host {host!r} is not this lab's address")
            return
        method = scope["method"].upper()
        path = scope.get("path", "")
        if method == "GET" and path.endswith(HEAVY_READS):
            client = (scope.get("client") or ("?", 0))[0]
            if not self._allow_rate(client, heavy=True):
                await self._deny(send, 429, "too many heavy reads (trajectory, export); slow down")
                return
        if method not in SAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None:
                netloc = urlsplit(origin).netloc.lower()
                if origin == "null" or netloc != host:
                    await self._deny(send, 403, f"cross-origin request from {origin!r} refused")
                    return
            if headers.get("sec-fetch-site", "").strip().lower() == "cross-site":
                await self._deny(send, 403, "cross-site request refused")
                return
            if self.token is not None and not self._has_token(scope, headers):
                if scope.get(ROLE_SCOPE_KEY) == "student":  # a class member, not a stranger
                    await self._deny(
                        send,
                        403,
                        "a student's browser cannot change the class session: the instructor's "
                        "browser (logged in) or a script with the lab's token can",
                    )
                    return
                await self._deny(
                    send, 401, "this lab is on the network: state-changing requests need its token"
                )
                return
            client = (scope.get("client") or ("?", 0))[0]
            if not self._allow_rate(client):
                await self._deny(send, 429, "too many requests; slow down")
                return
        length = headers.get("content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_body
            except ValueError:
                await self._deny(send, 400, "bad Content-Length")
                return
            if too_big:
                await self._deny(send, 413, f"request body over {self.max_body} bytes")
                return
        # read the whole (bounded) body first, so an oversized chunked body is a 413 too
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_body:
                await self._deny(send, 413, f"request body over {self.max_body} bytes")
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        if method not in SAFE_METHODS and body:
            problem = lone_surrogate_in_json(body)
            if problem is not None:
                await self._deny(send, 422, problem)
                return
        sent = False

        async def replay() -> Any:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    def _has_token(self, scope: Any, headers: dict[str, str]) -> bool:
        assert self.token is not None
        return carries_token(scope, self.token)


def carries_token(scope: Any, token: str) -> bool:
    """True if an HTTP request carries ``token`` (``Authorization: Bearer``, ``X-WMR-Token`` or
    ``?token=``), compared timing-safe: a header that is present but wrong does not count."""
    candidates = []
    for key, value in scope.get("headers", []):
        name = key.decode("latin-1").lower()
        text = value.decode("latin-1")
        if name == "authorization" and text.lower().startswith("bearer "):
            candidates.append(text[7:].strip())
        elif name == "x-wmr-token":
            candidates.append(text)
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    candidates += query.get("token", [])
    return any(hmac.compare_digest(c.encode(), token.encode()) for c in candidates)
