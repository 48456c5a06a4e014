"""GET /healthz: the process is alive."""

from __future__ import annotations

from fastapi import APIRouter

from app import __version__
from app.schemas.ops import Health

router = APIRouter(tags=["operations"])


@router.get(
    "/healthz",
    response_model=Health,
    summary="Liveness",
    description="Answers 200 while the process runs. Needs no API key.",
)
def healthz() -> Health:
    return Health(status="ok", version=__version__)
