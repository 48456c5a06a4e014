"""Which limits a computation runs under: an interactive request or a background job.

A solver worker runs each task inside ``running(background)``; the services ask
``ipopt_max_wall_s()`` for IPOPT's wall-time limit, which is
``LOOPBEND_IPOPT_MAX_WALL_S`` for a request and ``LOOPBEND_JOB_IPOPT_MAX_WALL_S`` for a
job (a job may take as long as its own timeout allows; a request must answer in seconds).
Outside a worker (the command line) the interactive limit applies.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

_background: ContextVar[bool] = ContextVar("loopbend_background", default=False)


@contextmanager
def running(background: bool) -> Iterator[None]:
    """Run the block as a background job (``background``) or as a request."""
    token = _background.set(bool(background))
    try:
        yield
    finally:
        _background.reset(token)


def in_background() -> bool:
    """True inside a background job."""
    return _background.get()


def ipopt_max_wall_s() -> float:
    """IPOPT's wall-time limit per solve for the computation running now, s."""
    from app.settings import get_settings

    settings = get_settings()
    return settings.job_ipopt_max_wall_s if in_background() else settings.ipopt_max_wall_s
