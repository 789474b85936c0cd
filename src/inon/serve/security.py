"""What stands in front of every request: timing and counting, the access token, and the
upload size limit. One pure ASGI middleware (cheaper per request than Starlette's
BaseHTTPMiddleware; the service answers in milliseconds).

The token is checked on every request except `GET /v1/health` and the review page's static
files (`PUBLIC_PATHS`). It is accepted as
`Authorization: Bearer TOKEN` (programs) or as the password of HTTP Basic (`user:TOKEN`; a
browser asks for it once and then sends it with the page's own requests).
"""

from __future__ import annotations

import base64
import binascii
import hmac
import ipaddress
import json
import logging
import time
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from fastapi import HTTPException
from starlette.requests import ClientDisconnect

from inon.serve.errors import ServeError
from inon.serve.metrics import ServiceMetrics

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

HEALTH_PATH = "/v1/health"
# Paths answered without the token: liveness, and the review page's own static files (they
# hold no data; the page then asks for the token and sends it with every /v1 request).
PUBLIC_PATHS = frozenset({HEALTH_PATH, "/review", "/review/review.js", "/review/review.css"})
LOG = logging.getLogger("inon.serve")
# Routes whose body is a small JSON document: refused past this size before it is parsed.
SMALL_BODY_PATHS = ("/v1/predict/objects",)
SMALL_BODY_BYTES = 16 * 1024
# The status counted (never sent) for a request whose client closed the connection before
# its answer: apart from the 5xx, as nginx counts it.
CLIENT_CLOSED = 499


def is_loopback(host: str) -> bool:
    """Whether binding to `host` keeps the service on this machine (127.0.0.0/8, ::1,
    localhost)."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything


def check_binding(host: str, token: str | None) -> None:
    """Refuse to listen beyond loopback without an access token."""
    if token is not None and len(token) < 16:
        raise ServeError("the access token must be at least 16 characters", status=500)
    if token is None and not is_loopback(host):
        raise ServeError(
            f"binding to {host} (beyond this machine) needs an access token: give "
            "--token-file FILE or set INON_SERVE_TOKEN",
            status=500,
        )


class PayloadTooLarge(HTTPException):
    """Raised from `receive` when a body grows past the limit (no Content-Length given).
    An HTTPException, so the framework answers it as such wherever the body is read."""

    def __init__(self, limit: int) -> None:
        super().__init__(413, too_large_message(limit))


def too_large_message(limit: int) -> str:
    return f"request body larger than the upload limit of {limit} bytes"


class ServiceMiddleware:
    """Counts and times every request (Prometheus), checks the token, limits body size."""

    def __init__(
        self,
        app: ASGIApp,
        *,
        metrics: ServiceMetrics,
        token: str | None,
        max_body_bytes: int,
        route_of: Callable[[Scope], str],
    ) -> None:
        self.app = app
        self.metrics = metrics
        self.token = token
        self.max_body_bytes = max_body_bytes
        self.route_of = route_of

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status = 500
        response_started = observed = False

        def observe() -> None:
            nonlocal observed
            if not observed:
                observed = True
                self.metrics.observe(
                    self.route_of(scope), scope["method"], status, time.perf_counter() - started
                )

        async def send_counted(message: Message) -> None:
            nonlocal status, response_started
            if message["type"] == "http.response.start":
                status = int(message["status"])
                response_started = True
            elif message["type"] == "http.response.body" and not message.get("more_body"):
                # Counted before the last byte leaves: a client that has its answer and then
                # asks /v1/metrics (of any worker) finds the request counted.
                observe()
            await send(message)

        limit = self._body_limit(scope)
        try:
            refusal = self._refusal(scope, limit)
            if refusal is not None:
                await _send_error(send_counted, *refusal)
                return
            await self.app(scope, self._limited(receive, limit), send_counted)
        except PayloadTooLarge:
            if not response_started:
                await _send_error(send_counted, 413, too_large_message(limit))
        except ClientDisconnect:
            if not response_started:
                status = CLIENT_CLOSED
            LOG.warning(
                "client closed the connection before its request was answered: %s %s",
                scope["method"],
                scope["path"],
            )
        except Exception:  # noqa: BLE001 - the service keeps serving whatever a request does
            LOG.exception("unexpected error answering %s %s", scope["method"], scope["path"])
            if not response_started:
                await _send_error(send_counted, 500, "internal error; the service logged it")
        finally:
            observe()  # a request that ended without a whole response

    def _body_limit(self, scope: Scope) -> int:
        if scope["path"] in SMALL_BODY_PATHS:
            return min(SMALL_BODY_BYTES, self.max_body_bytes)
        return self.max_body_bytes

    def _refusal(self, scope: Scope, limit: int) -> tuple[int, str, dict[str, str]] | None:
        headers = dict(scope["headers"])
        checked = self.token is not None and scope["path"] not in PUBLIC_PATHS
        if checked and not self._authorized(headers.get(b"authorization", b"")):
            api = scope["path"].startswith("/v1/")
            # Browsers answer a Basic challenge with a login box; programs use Bearer.
            challenge = "Bearer" if api else 'Basic realm="inon", charset="UTF-8"'
            return (
                401,
                "missing or wrong access token (send Authorization: Bearer TOKEN)",
                {"www-authenticate": challenge},
            )
        length = headers.get(b"content-length")
        if length is not None:
            try:
                size = int(length)
            except ValueError:
                return 400, "Content-Length is not a number", {}
            if size > limit:
                return 413, too_large_message(limit), {}
        return None

    def _authorized(self, header: bytes) -> bool:
        assert self.token is not None
        scheme, _, value = header.decode("latin-1").strip().partition(" ")
        value = value.strip()
        if scheme.lower() == "basic":
            try:
                value = base64.b64decode(value, validate=True).decode("utf-8").partition(":")[2]
            except (binascii.Error, UnicodeDecodeError):
                return False
        elif scheme.lower() != "bearer":
            return False
        return hmac.compare_digest(value.encode("utf-8"), self.token.encode("utf-8"))

    def _limited(self, receive: Receive, limit: int) -> Receive:
        received = 0

        async def limited_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise PayloadTooLarge(limit)
            return message

        return limited_receive


async def _send_error(
    send: Send,
    status: int,
    message: str,
    extra_headers: dict[str, str] | None = None,
) -> None:
    body = json.dumps({"error": message, "status": status}).encode("utf-8")
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode("ascii")),
    ]
    headers += [
        (k.encode("latin-1"), v.encode("latin-1")) for k, v in (extra_headers or {}).items()
    ]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
