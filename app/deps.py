"""Route dependencies: the serving app's settings, its solver pool, and request bodies
checked against the size limits before any work is handed to a worker.

A route declares what it needs by type::

    async def post_simulate(body: SimulateBody, pool: PoolDep) -> dict: ...

(No ``from __future__ import annotations`` here: ``limited_body`` builds its dependency's
signature from the model it is given, which FastAPI reads at import time.)
"""

from typing import Annotated, Any

from fastapi import Body, Depends, Header, Request
from pydantic import BaseModel

from app import limits
from app.errors import ServiceError
from app.map_schemas import MAP_EXAMPLES, MAP_PLOT_EXAMPLES, MapPlotRequest, MapRequest
from app.pool import SolverPool
from app.schemas import (
    CALIBRATE_EXAMPLES,
    OPTIMISE_EXAMPLES,
    PAPER_CASE_EXAMPLES,
    PLOT_EXAMPLES,
    SIMULATE_EXAMPLES,
    BeamRequest,
    CalibrateRequest,
    LoopRequest,
    OptimiseRequest,
    PlotRequest,
    SimulateRequest,
)
from app.security import OPEN_CLIENT
from app.services.idempotency import KeyLocks
from app.services.runner import JobRunner
from app.settings import Settings
from app.storage import Storage
from app.sweep_schemas import SWEEP_EXAMPLES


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


def limited_body(model: type[BaseModel], examples: dict[str, Any], kind: str) -> Any:
    """``Annotated[model, Depends(...)]``: the JSON body as ``model``, within the limits a
    request of ``kind`` holds to (``app.limits.check_body``: 422 naming the field and the
    rule otherwise)."""

    async def within_limits(  # async: checked on the event loop, no thread hop (cheap)
        body: Annotated[model, Body(openapi_examples=examples)],  # type: ignore[valid-type]
        settings: SettingsDep,
    ) -> BaseModel:
        limits.check_body(kind, body, settings)
        return body

    return Annotated[model, Depends(within_limits)]


SimulateBody = limited_body(SimulateRequest, SIMULATE_EXAMPLES, "simulate")
PlotBody = limited_body(PlotRequest, PLOT_EXAMPLES, "plot")
# The beam estimate and the loop's force system run no steps, but their case is the same
# Case whose schema shows the one step limit: they hold to it too.
BeamBody = limited_body(BeamRequest, PAPER_CASE_EXAMPLES, "beam")
LoopBody = limited_body(LoopRequest, PAPER_CASE_EXAMPLES, "loop")
# objective 'robust': every scenario a valid case (422 naming ``scenarios.<i>.<field>``),
# at most LOOPBEND_MAX_SCENARIOS of them
OptimiseBody = limited_body(OptimiseRequest, OPTIMISE_EXAMPLES, "optimise")
# the grid's points, and points times steps
MapBody = limited_body(MapRequest, MAP_EXAMPLES, "map")
MapPlotBody = limited_body(MapPlotRequest, MAP_PLOT_EXAMPLES, "map_plot")
# the rules of ``app.services.calibrate.check_request``
CalibrateBody = limited_body(CalibrateRequest, CALIBRATE_EXAMPLES, "calibrate")


def sweep_body() -> Any:
    """``Annotated[SweepSpec, Depends(...)]``: a sweep within the request limits (rows, steps,
    rows times steps; 422 ``limit_exceeded`` with the largest allowed)."""
    from solver.studies.sweep import SweepSpec

    return limited_body(SweepSpec, SWEEP_EXAMPLES, "sweep")


SweepBody = sweep_body()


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
