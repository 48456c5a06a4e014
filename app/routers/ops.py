"""GET /readyz (solver workers built and accepting, the database writable) and GET /metrics
(Prometheus)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from app import metrics
from app.db.faults import WORDS
from app.deps import PoolDep
from app.errors import ErrorResponse, error_json
from app.schemas.ops import Readiness

router = APIRouter(tags=["operations"])


@router.get(
    "/readyz",
    response_model=Readiness,
    responses={
        503: {
            "model": ErrorResponse,
            "description": "Solver workers not ready (`not_ready`), or the database check "
            "failed (`storage_unavailable`; the detail's field names the check, its rule the "
            "cause).",
        }
    },
    summary="Readiness",
    description=(
        "200 once every solver worker process has built its functions and run the default "
        "requests once (so the first requests are as fast as later ones), the database is "
        "migrated and the pool accepts work; 503 (error `not_ready`) while the workers start "
        "or after shutdown began. The database is checked by a write and a read back (at "
        "most 2 s, the answer reused for 3 s): 503 `storage_unavailable` if that fails, its "
        "detail naming the check (`readyz.database_file`, `readyz.database_write`) and the "
        "cause (disk_full, read_only, corrupt, file_replaced, unreachable). Needs no API key."
    ),
)
async def readyz(request: Request, pool: PoolDep) -> Readiness | JSONResponse:
    stats = pool.stats()
    counts = {k: v for k, v in stats.items() if k != "ready"}
    if not stats["ready"]:
        message = (
            f"solver workers not ready: {stats['starting']} starting, "
            f"{stats['idle'] + stats['busy']} of {stats['processes']} up"
        )
        return error_json(503, "not_ready", message, headers={"Retry-After": "1"})
    storage = getattr(request.app.state, "storage", None)
    if storage is None:
        return error_json(
            503, "not_ready", "the database is not open yet", headers={"Retry-After": "1"}
        )
    probe = await storage.probe()
    if not probe.ok:
        detail = {"field": f"readyz.{probe.check}", "rule": probe.cause, "message": probe.message}
        message = f"check {probe.check} failed: {WORDS[probe.cause]}"
        return error_json(
            503, "storage_unavailable", message, [detail], headers={"Retry-After": "1"}
        )
    return Readiness(status="ready", **counts)


@router.get(
    "/metrics",
    response_class=Response,
    responses={
        200: {
            "content": {"text/plain": {"schema": {"type": "string"}}},
            "description": "Prometheus text exposition format.",
        }
    },
    summary="Prometheus metrics",
    description=(
        "Requests and latency per route and status (`loopbend_http_*`), solver job outcomes "
        "and time (`loopbend_jobs_total`, `loopbend_job_duration_seconds`), IPOPT outcomes "
        "and iterations (`loopbend_solver_*`), timeouts, 503 rejections, worker restarts "
        "and the pool's state, plus the process collectors. Needs no API key."
    ),
)
def get_metrics() -> Response:
    body, content_type = metrics.render()
    return Response(content=body, media_type=content_type)
