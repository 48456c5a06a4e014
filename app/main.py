"""The FastAPI application: routers, error handlers, middleware, the solver pool, docs."""

from __future__ import annotations

import functools
from collections.abc import AsyncIterator, Callable, Mapping
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI

from app import __version__, docs_pages, errors, security
from app.logs import configure_logging
from app.middleware import BodyLimitMiddleware, RequestContextMiddleware
from app.pool import SolverPool
from app.routers import ALL_ROUTERS
from app.services import jobs as service_jobs
from app.services.idempotency import KeyLocks
from app.services.lifespan import storage_lifespan
from app.settings import Settings, get_settings, install
from app.worker import Job

DESCRIPTION = """
Predicts how a running-loop archwire moves a protracted mandibular first molar, and
which tip-back and toe-in bends make the movement bodily.

Frame: origin at the molar bracket slot centre before movement,
x mesial, y buccal, z occlusal. Tip > 0 is mesial crown tip, rotation > 0 is
mesial-in; tip-back and toe-in bends are positive when they oppose those.
Every error answers `{"error", "message", "details"}`; `details` name the field
path and the rule it broke. Every request body accepts `{}` as the paper's case.

When the service has API keys (`LOOPBEND_API_KEY`, `LOOPBEND_API_KEYS` or keys added
with `loopbend keys add`), every `/v1` route needs `Authorization: Bearer <key>` (else
401) and plans and jobs belong to the key's client (another client's id is 404);
`/healthz`, `/readyz`, `/metrics` and the docs stay open. Bodies over 64 KiB answer 413;
solver work past its wall-clock limit answers 504, and 503 with `Retry-After` when too
many solves are in flight.
"""


def start_worker(settings: Settings, warm_up: Callable[[], None] | None) -> None:
    """A solver worker's start: the application's settings (not the worker's environment)
    become the worker's, then ``warm_up`` runs."""
    install(settings)
    if warm_up is not None:
        warm_up()


def create_app(
    settings: Settings | None = None,
    *,
    jobs: Mapping[str, Job] | None = None,
    warm_up: Callable[[], None] | None = service_jobs.warm_up,
) -> FastAPI:
    """Build the application (docs and their assets served locally, no CDN).

    ``settings`` default to the LOOPBEND_* environment. ``jobs`` (default the service's
    ``app.services.jobs.JOBS``) and ``warm_up`` are what the solver workers run; tests pass
    their own (deliberately slow or failing jobs, no warm-up).
    """
    settings = settings or get_settings()
    configure_logging(settings.log_level)

    def new_pool() -> SolverPool:
        return SolverPool(
            settings.solver_processes,
            settings.request_timeout_s,
            settings.max_inflight,
            start_method=settings.solver_start_method,
            startup_timeout_s=settings.worker_startup_timeout_s,
            retry_after_s=settings.retry_after_s,
            jobs=service_jobs.JOBS if jobs is None else jobs,
            warm_up=functools.partial(start_worker, settings, warm_up),
        )

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        configure_logging(settings.log_level)
        pool = new_pool()
        app.state.pool = pool
        await pool.start()
        try:
            async with storage_lifespan(app, settings, pool):
                yield
        finally:
            await pool.close()

    app = FastAPI(
        title="loopbend",
        version=__version__,
        description=DESCRIPTION,
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
    )
    docs_pages.install(app)  # /docs and /redoc, every asset local
    app.state.settings = settings
    app.state.pool = new_pool()  # not started: 503 until the lifespan starts a fresh one
    app.state.storage = None  # opened by the lifespan
    app.state.runner = None
    app.state.key_locks = KeyLocks()
    errors.install(app)
    for router in ALL_ROUTERS:
        app.include_router(router)
    # add_middleware puts each new layer outside the previous ones: the request context
    # (id, log line, metrics, last-resort 500) is outermost, then CORS, then the API key,
    # then the body limit.
    app.add_middleware(
        BodyLimitMiddleware,
        max_bytes=settings.max_body_bytes,
        by_path={"/v1/anatomy": (settings.max_mesh_bytes, "max_mesh_bytes")},
    )
    security.install(app, settings)
    app.add_middleware(RequestContextMiddleware)
    _document_common_errors(app)
    return app


def _show_step_limit(schemas: dict[str, Any], max_steps: int) -> None:
    """The case's bound on ``steps`` is the configured one (LOOPBEND_MAX_STEPS), so that one
    limit has one message: ``app.limits.check_steps`` answers it (the Case has no other)."""
    for name, schema in schemas.items():
        steps = schema.get("properties", {}).get("steps") if name.startswith("Case") else None
        if steps is not None:
            steps["maximum"] = max_steps


def _document_common_errors(app: FastAPI) -> None:
    """Add the answers every route can give (401, 413, 500) to the OpenAPI document."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = build()
        components = schema.setdefault("components", {})
        components.setdefault("securitySchemes", {})[security.BEARER_SCHEME] = {
            "type": "http",
            "scheme": "bearer",
            "description": "Required on /v1 routes only when the service has API keys "
            "(LOOPBEND_API_KEY, LOOPBEND_API_KEYS, loopbend keys add); the token is the "
            "client's key.",
        }
        _show_step_limit(components.get("schemas", {}), app.state.settings.max_steps)
        ref = {"$ref": "#/components/schemas/ErrorResponse"}
        content = {"application/json": {"schema": ref}}
        for path, operations in schema.get("paths", {}).items():
            for operation in operations.values():
                responses = operation.setdefault("responses", {})
                if security.is_protected(path):
                    responses.setdefault(
                        "401",
                        {
                            "description": "Missing or wrong API key (only when one is set).",
                            "content": content,
                        },
                    )
                    operation["security"] = [{}, {security.BEARER_SCHEME: []}]
                if "requestBody" in operation:
                    responses.setdefault(
                        "413",
                        {
                            "description": "The body is larger than the limit (64 KiB).",
                            "content": content,
                        },
                    )
                    responses.setdefault(
                        "415",
                        {
                            "description": "The body was not sent as application/json.",
                            "content": content,
                        },
                    )
                responses.setdefault(
                    "500",
                    {
                        "description": "Unexpected failure; logged, no details returned.",
                        "content": content,
                    },
                )
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


app = create_app()
