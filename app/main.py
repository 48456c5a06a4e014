"""The FastAPI application: routers, error handlers, offline docs."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline

from app import __version__, errors
from app.routers import ALL_ROUTERS

DESCRIPTION = """
Predicts how a running-loop archwire moves a protracted mandibular first molar, and
which tip-back and toe-in bends make the movement bodily.

Frame (MODEL.md section 1): origin at the molar bracket slot centre before movement,
x mesial, y buccal, z occlusal. Tip > 0 is mesial crown tip, rotation > 0 is
mesial-in; tip-back and toe-in bends are positive when they oppose those.
Every error answers `{"error", "message", "details"}`; `details` name the field
path and the rule it broke. Every request body accepts `{}` as the paper's case.
"""


def create_app() -> FastAPI:
    """Build the application (docs and their assets served locally, no CDN)."""
    app = FastAPIOffline(
        title="loopbend",
        version=__version__,
        description=DESCRIPTION,
        static_url="/static-docs",
    )
    errors.install(app)
    for router in ALL_ROUTERS:
        app.include_router(router)
    return app


app = create_app()
