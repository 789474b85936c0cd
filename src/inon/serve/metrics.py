"""Request counts and latency histograms in Prometheus' text format (`GET /v1/metrics`).

Each application has its own registry (no process-global state), so two services in one
process (as in the tests) count separately.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST

# Seconds: the 64x48 answers take ~2 ms, 640x480 ones a few more, bags tens.
LATENCY_BUCKETS = (
    0.001,
    0.002,
    0.003,
    0.005,
    0.0075,
    0.01,
    0.015,
    0.025,
    0.05,
    0.1,
    0.25,
    0.5,
    1.0,
    2.5,
)
CONTENT_TYPE = CONTENT_TYPE_LATEST


@dataclass
class ServiceMetrics:
    """The service's counters: requests by route and status, latency by route, answers by
    kind (scans, bag, objects) and the model it serves."""

    registry: CollectorRegistry = field(
        default_factory=lambda: CollectorRegistry(auto_describe=True)
    )

    def __post_init__(self) -> None:
        self.requests = Counter(
            "inon_requests",
            "HTTP requests answered, by route and status code.",
            ("route", "method", "status"),
            registry=self.registry,
        )
        self.latency = Histogram(
            "inon_request_duration_seconds",
            "Time from the request's arrival to the last byte of the answer, by route.",
            ("route",),
            buckets=LATENCY_BUCKETS,
            registry=self.registry,
        )
        self.answers = Counter(
            "inon_answers",
            "Predictions answered, by what they were made from (scans, bag, objects).",
            ("source",),
            registry=self.registry,
        )
        self.model = Gauge(
            "inon_model_info",
            "The model being served (always 1; its labels say which).",
            ("row", "relations", "object_data"),
            registry=self.registry,
        )

    def observe(self, route: str, method: str, status: int, seconds: float) -> None:
        self.requests.labels(route, method, str(status)).inc()
        self.latency.labels(route).observe(seconds)

    def text(self) -> bytes:
        return generate_latest(self.registry)
