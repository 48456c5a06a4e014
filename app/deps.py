"""Route dependencies: the serving app's settings, its solver pool, and request bodies
checked against the size limits before any work is handed to a worker.

A route declares what it needs by type::

    async def post_simulate(body: limited_body("simulate"), pool: PoolDep) -> dict: ...

(``app.kind_routes`` builds the routes of the registry's kinds so.)

(No ``from __future__ import annotations`` here: ``limited_body`` builds its dependency's
signature from the model it is given, which FastAPI reads at import time.)
"""

from typing import Annotated, Any

from fastapi import Body, Depends, Header, Query, Request
from pydantic import BaseModel

from app import limits, registry
from app.errors import ServiceError
from app.pool import SolverPool
from app.security import OPEN_CLIENT
from app.services.idempotency import KeyLocks
from app.services.runner import JobRunner
from app.settings import Settings
from app.storage import Storage


async def get_app_settings(request: Request) -> Settings:
    """The settings of the application serving this request (``async``: FastAPI would run a
    plain function in its thread pool, a hop per dependency and request)."""
    return request.app.state.settings


SettingsDep = Annotated[Settings, Depends(get_app_settings)]


async def get_pool(request: Request) -> SolverPool:
    """The app's solver pool (outside the lifespan one that is not started: its ``run``
    answers 503 ``unavailable``, after the body and the limits have been checked)."""
    return request.app.state.pool


PoolDep = Annotated[SolverPool, Depends(get_pool)]


def limited_body(kind: str) -> Any:
    """``Annotated[<kind's request model>, Depends(...)]``: the JSON body of ``kind`` (its
    ``app.registry`` entry gives the model and the docs' examples), within the limits it
    holds to (``app.limits.check_body``: 422 naming the field and the rule otherwise)."""
    entry = registry.BY_NAME[kind]
    model, examples = entry.request_model(), entry.openapi_examples()

    async def within_limits(  # async: checked on the event loop, no thread hop (cheap)
        body: Annotated[model, Body(openapi_examples=examples)],  # type: ignore[valid-type]
        settings: SettingsDep,
        request: Request,
    ) -> BaseModel:
        body = await resolve_anatomies(request, body)
        limits.check_body(kind, body, settings)
        return body

    return Annotated[model, Depends(within_limits)]


async def resolve_anatomies(request: Request, body: BaseModel) -> BaseModel:
    """``body`` with its cases' ``molar.anatomy_id`` resolved for the calling client
    (``app.services.anatomy.resolve``); untouched when the body names no anatomy."""
    if b"anatomy_id" not in await request.body():
        return body
    from app.services import anatomy

    storage = getattr(request.app.state, "storage", None)
    return await anatomy.resolve(body, storage, get_client(request))


# ---- storage, the calling client, Idempotency-Key, the job runner


def get_storage(request: Request, settings: SettingsDep) -> Storage:
    """The app's database; 503 ``unavailable`` before it is opened (no lifespan)."""
    storage = getattr(request.app.state, "storage", None)
    if storage is None:
        raise ServiceError(
            503,
            "unavailable",
            "the database is not open",
            headers={"Retry-After": str(settings.retry_after_s)},
        )
    return storage


StorageDep = Annotated[Storage, Depends(get_storage)]


def get_client(request: Request) -> str:
    """The client that sent the request (its API key's name; 'anonymous' without keys)."""
    return getattr(request.state, "client", None) or OPEN_CLIENT


ClientDep = Annotated[str, Depends(get_client)]


def get_key_locks(request: Request) -> KeyLocks:
    """The app's per-key locks: requests with the same Idempotency-Key wait for each other."""
    return request.app.state.key_locks


KeyLocksDep = Annotated[KeyLocks, Depends(get_key_locks)]


def get_runner(request: Request) -> JobRunner | None:
    """The app's job runner; None outside the lifespan (jobs then wait in the queue)."""
    return getattr(request.app.state, "runner", None)


RunnerDep = Annotated[JobRunner | None, Depends(get_runner)]

# ---- the listing routes' query parameters

CursorQuery = Annotated[
    str | None, Query(max_length=512, description="`next_cursor` of the previous page.")
]
"""A listing's ``cursor``: the previous page's ``next_cursor``."""


def page_limit_query(what: str) -> Any:
    """A listing's ``limit``: 1 to 100 ``what`` ("Jobs") per page."""
    return Annotated[int, Query(ge=1, le=100, description=f"{what} per page.")]


def printable_filter_query(max_length: int, description: str) -> Any:
    """An optional listing filter of 1 to ``max_length`` printable ASCII characters."""
    return Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=max_length,
            pattern=r"^[\x21-\x7e]+$",
            description=description,
        ),
    ]


IdempotencyKeyDep = Annotated[
    str | None,
    Header(
        alias="idempotency-key",
        min_length=1,
        max_length=200,
        pattern=r"^[\x21-\x7e]+$",
        description="Any string of 1 to 200 printable ASCII characters, chosen by the "
        "client per logical request: a repeat with the same body answers the first record, "
        "one with another body 409.",
    ),
]
