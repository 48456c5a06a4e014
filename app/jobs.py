"""Solver work that runs inside worker processes: a JSON-able dict in, a dict out.

The HTTP layer validates the request, dumps it with ``model_dump(mode="json")`` and
hands it to a worker; the worker re-validates it (cheap) and calls the solver.
"""

from __future__ import annotations

from collections.abc import Callable

from app.schemas import BeamRequest


def beam_job(payload: dict) -> dict:
    """Beam-theory estimate (microseconds; also runnable inline)."""
    from app.routers.beam import beam_response

    return beam_response(BeamRequest.model_validate(payload)).model_dump(mode="json")


JOBS: dict[str, Callable[[dict], dict]] = {
    "beam": beam_job,
}


def run_job(name: str, payload: dict) -> dict:
    """Run job ``name`` on ``payload`` (called inside a worker process)."""
    return JOBS[name](payload)


def warm_up() -> None:
    """Build every cached solver function once, at worker start."""
