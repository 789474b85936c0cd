"""A request is counted before its last byte is sent: a client that has its answer and then
asks /v1/metrics (of any worker of `inon serve --workers N`) finds it counted."""

from __future__ import annotations

import asyncio
from typing import Any

from prometheus_client.parser import text_string_to_metric_families

from inon.serve.metrics import ServiceMetrics
from inon.serve.security import ServiceMiddleware


def _count(metrics: ServiceMetrics, status: str) -> float:
    for family in text_string_to_metric_families(metrics.text().decode()):
        for sample in family.samples:
            if sample.name == "inon_requests_total" and sample.labels["status"] == status:
                return sample.value
    return 0.0


async def _answer(scope: Any, receive: Any, send: Any) -> None:
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"part", "more_body": True})
    await send({"type": "http.response.body", "body": b"end"})


async def _fail(scope: Any, receive: Any, send: Any) -> None:
    raise RuntimeError("the app broke before answering")


def _call(app: Any, metrics: ServiceMetrics) -> list[tuple[str, float]]:
    """Run one GET through the middleware; per message sent, its type and the count then."""
    middleware = ServiceMiddleware(
        app, metrics=metrics, token=None, max_body_bytes=1024, route_of=lambda _: "/v1/x"
    )
    seen: list[tuple[str, float]] = []

    async def send(message: Any) -> None:
        seen.append((message["type"], _count(metrics, "200") + _count(metrics, "500")))

    async def receive() -> Any:
        return {"type": "http.request", "body": b"", "more_body": False}

    scope = {"type": "http", "method": "GET", "path": "/v1/x", "headers": []}
    asyncio.run(middleware(scope, receive, send))
    return seen


def test_the_request_is_counted_before_its_last_body_message_once() -> None:
    metrics = ServiceMetrics()
    seen = _call(_answer, metrics)
    # Not yet while the answer is still streaming; counted by the time the last part goes out.
    assert seen == [
        ("http.response.start", 0),
        ("http.response.body", 0),
        ("http.response.body", 1),
    ]
    assert _count(metrics, "200") == 1  # once, not again when the request ends


def test_a_request_that_fails_before_answering_is_counted_as_its_error() -> None:
    metrics = ServiceMetrics()
    seen = _call(_fail, metrics)
    assert [kind for kind, _ in seen] == ["http.response.start", "http.response.body"]
    assert seen[-1][1] == 1  # the 500 it answered was counted before its body went out
    assert _count(metrics, "500") == 1 and _count(metrics, "200") == 0
