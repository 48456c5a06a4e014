"""Prometheus metrics: requests, latency, solver outcomes, timeouts and the worker pool.

Every metric lives in prometheus-client's default registry (which also carries the
``process_*`` and ``python_*`` collectors) and is served by GET /metrics. With several
uvicorn workers each process keeps its own counters; scrape one process, or run with
``LOOPBEND_WORKERS=1`` (the default) and scale with solver processes.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator
from typing import Any

from prometheus_client import CONTENT_TYPE_LATEST, REGISTRY, Counter, Histogram, generate_latest
from prometheus_client.core import GaugeMetricFamily
from prometheus_client.registry import Collector

_LATENCY_BUCKETS = (
    0.001,
    0.0025,
    0.005,
    0.01,
    0.025,
    0.05,
    0.1,
    0.25,
    0.5,
    1.0,
    2.5,
    5.0,
    10.0,
    30.0,
)

HTTP_REQUESTS = Counter(
    "loopbend_http_requests_total",
    "HTTP requests answered, by route template and status.",
    ["method", "route", "status"],
)
HTTP_LATENCY = Histogram(
    "loopbend_http_request_duration_seconds",
    "Wall-clock time from request start to the end of the response, by route and status.",
    ["method", "route", "status"],
    buckets=_LATENCY_BUCKETS,
)
JOB_LATENCY = Histogram(
    "loopbend_job_duration_seconds",
    "Solver job time inside a worker process (successful jobs), by job.",
    ["job"],
    buckets=_LATENCY_BUCKETS,
)
JOB_OUTCOMES = Counter(
    "loopbend_jobs_total",
    "Solver jobs by outcome: ok, rejected (422), error (500), timeout, unavailable, busy.",
    ["job", "outcome"],
)
SOLVER_OUTCOMES = Counter(
    "loopbend_solver_runs_total", "Optimisation solves by IPOPT return status.", ["status"]
)
SOLVER_ITERATIONS = Histogram(
    "loopbend_solver_iterations",
    "IPOPT iterations per optimisation solve.",
    buckets=(1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 3000),
)
TIMEOUTS = Counter(
    "loopbend_timeouts_total", "Requests that ran past their wall-clock limit, by job.", ["job"]
)
REJECTIONS = Counter(
    "loopbend_pool_rejections_total",
    "Solver requests refused with 503: busy (in-flight bound), no_worker (none became free "
    "in time), worker_died.",
    ["reason"],
)
WORKER_RESTARTS = Counter(
    "loopbend_worker_restarts_total",
    "Solver worker processes killed and replaced, by reason.",
    ["reason"],
)

_pools: weakref.WeakSet[Any] = weakref.WeakSet()


def set_pool(pool: Any, running: bool = True) -> None:
    """Count ``pool`` in the pool gauges while it runs (one per process in production)."""
    if running:
        _pools.add(pool)
    else:
        _pools.discard(pool)


class _PoolCollector(Collector):
    def collect(self) -> Iterator[GaugeMetricFamily]:
        workers = GaugeMetricFamily(
            "loopbend_pool_workers", "Solver worker processes by state.", labels=["state"]
        )
        inflight = GaugeMetricFamily(
            "loopbend_pool_in_flight", "Solver requests admitted and not yet answered."
        )
        ready = GaugeMetricFamily("loopbend_pool_ready", "1 when the solver pool accepts work.")
        stats = [pool.stats() for pool in list(_pools)]
        for state in ("idle", "busy", "starting"):
            workers.add_metric([state], float(sum(s[state] for s in stats)))
        inflight.add_metric([], float(sum(s["in_flight"] for s in stats)))
        ready.add_metric([], 1.0 if any(s["ready"] for s in stats) else 0.0)
        yield workers
        yield inflight
        yield ready


REGISTRY.register(_PoolCollector())


def _label(value: object, limit: int = 64) -> str:
    return str(value)[:limit] or "unknown"


def observe_request(method: str, route: str, status: int, seconds: float) -> None:
    """One answered HTTP request (called by the request middleware)."""
    labels = (method, route, str(status))
    HTTP_REQUESTS.labels(*labels).inc()
    HTTP_LATENCY.labels(*labels).observe(seconds)


def observe_solver(status: str, iterations: int | float | None) -> None:
    """One optimisation solve: IPOPT's return status and iteration count.

    The optimise route calls it with ``result["solver"]["status"]`` and
    ``result["solver"]["iterations"]``.
    """
    SOLVER_OUTCOMES.labels(_label(status)).inc()
    if iterations is not None and iterations >= 0:
        SOLVER_ITERATIONS.observe(float(iterations))


def observe_job(job: str, outcome: str, seconds: float | None = None) -> None:
    """One pool job and how it ended; ``seconds`` is the worker time of a successful one."""
    JOB_OUTCOMES.labels(_label(job), outcome).inc()
    if seconds is not None:
        JOB_LATENCY.labels(_label(job)).observe(seconds)


def observe_timeout(job: str) -> None:
    TIMEOUTS.labels(_label(job)).inc()


def observe_rejection(reason: str) -> None:
    REJECTIONS.labels(reason).inc()


def observe_worker_restart(reason: str) -> None:
    WORKER_RESTARTS.labels(_label(reason, 32)).inc()


def render() -> tuple[bytes, str]:
    """The text exposition of every metric and its content type."""
    return generate_latest(REGISTRY), CONTENT_TYPE_LATEST
