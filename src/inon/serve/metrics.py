"""Request counts and latency histograms in Prometheus' text format (`GET /v1/metrics`).

Each application has its own registry (no process-global state), so two services in one
process (as in the tests) count separately. A service of several worker processes
(`inon serve --workers N`) runs in prometheus_client's multiprocess mode: every worker writes
its counts to files in one folder ($PROMETHEUS_MULTIPROC_DIR, set before the workers start),
and /v1/metrics, whichever worker answers it, adds up all the workers' files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from prometheus_client.exposition import CONTENT_TYPE_LATEST
from prometheus_client.multiprocess import MultiProcessCollector

from inon.serve.errors import ServeError

MULTIPROCESS_ENV = "PROMETHEUS_MULTIPROC_DIR"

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
    kind (scans, bag, objects) and the model it serves.

    multiprocess_dir: the folder all workers of one service count into (multiprocess mode);
    it must be $PROMETHEUS_MULTIPROC_DIR of this process, read by prometheus_client when it
    was first imported.
    """

    registry: CollectorRegistry = field(
        default_factory=lambda: CollectorRegistry(auto_describe=True)
    )
    multiprocess_dir: Path | None = None

    def __post_init__(self) -> None:
        if self.multiprocess_dir is not None:
            from prometheus_client import values

            if os.environ.get(MULTIPROCESS_ENV) != str(self.multiprocess_dir) or not (
                self.multiprocess_dir.is_dir()
            ):
                raise ServeError(
                    f"multiprocess metrics need ${MULTIPROCESS_ENV}={self.multiprocess_dir} "
                    "(an existing folder) before prometheus_client is imported",
                    status=500,
                )
            if "Mmap" not in values.ValueClass.__name__:
                raise ServeError(
                    f"prometheus_client was imported before ${MULTIPROCESS_ENV} was set",
                    status=500,
                )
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
            multiprocess_mode="max",  # every worker serves the same model
        )

    def observe(self, route: str, method: str, status: int, seconds: float) -> None:
        self.requests.labels(route, method, str(status)).inc()
        self.latency.labels(route).observe(seconds)

    def text(self) -> bytes:
        if self.multiprocess_dir is None:
            return generate_latest(self.registry)
        merged = CollectorRegistry()
        MultiProcessCollector(merged, path=str(self.multiprocess_dir))
        return generate_latest(merged)
