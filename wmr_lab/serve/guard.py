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
* **Size and rate**: bodies over ``max_body`` bytes get 413; more than ``rate`` state-changing
  requests per second from one client (burst ``burst``) get 429.
"""

from __future__ import annotations

import hmac
import json
import threading
import time
from collections.abc import Iterable
from typing import Any
from urllib.parse import parse_qs, urlsplit

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})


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
    ) -> None:
        self.app = app
        self.token = token
        self.allowed_hosts = {h.lower() for h in allowed_hosts} if allowed_hosts else None
        self.max_body = max_body
        self.rate = rate
        self.burst = burst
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

    def _allow_rate(self, client: str) -> bool:
        now = time.monotonic()
        with self._lock:
            tokens, last = self._buckets.get(client, (self.burst, now))
            tokens = min(self.burst, tokens + (now - last) * self.rate)
            if tokens < 1.0:
                self._buckets[client] = (tokens, now)
                return False
            self._buckets[client] = (tokens - 1.0, now)
            if len(self._buckets) > 10_000:  # bounded memory
                self._buckets.clear()
            return True

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "").lower()
        if self.allowed_hosts is not None and host not in self.allowed_hosts:
            await self._deny(send, 403, f"host {host!r} is not this lab's address")
            return
        method = scope["method"].upper()
        if method not in SAFE_METHODS:
            origin = headers.get("origin")
            if origin is not None:
                netloc = urlsplit(origin).netloc.lower()
                if origin == "null" or netloc != host:
                    await self._deny(send, 403, f"cross-origin request from {origin!r} refused")
                    return
            if headers.get("sec-fetch-site") == "cross-site":
                await self._deny(send, 403, "cross-site request refused")
                return
            if self.token is not None and not self._has_token(scope, headers):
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
        candidates = []
        auth = headers.get("authorization", "")
        if auth.lower().startswith("bearer "):
            candidates.append(auth[7:].strip())
        if "x-wmr-token" in headers:
            candidates.append(headers["x-wmr-token"])
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        candidates += query.get("token", [])
        return any(hmac.compare_digest(c.encode(), self.token.encode()) for c in candidates)
