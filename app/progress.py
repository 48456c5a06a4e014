"""Progress of a long computation, reported from inside the job (a fraction 0 to 1).

A job that loops (a map, a sweep, a fit) calls ``report(done / total)`` now and then.
Inside a solver worker the fraction goes to the parent over the worker's pipe (at most
ten messages a second) and from there to the ``on_progress`` callback of
``SolverPool.run``; a background job stores it as its ``progress``. Run inline (the
command line) it goes to whatever ``reporting_to`` installed, e.g. a progress bar, and
with nothing installed it costs a function call.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

Reporter = Callable[[float], None]
_reporter: ContextVar[Reporter | None] = ContextVar("loopbend_progress", default=None)


def report(fraction: float) -> None:
    """Report that ``fraction`` (0 to 1, clipped) of the current job is done."""
    reporter = _reporter.get()
    if reporter is not None:
        reporter(min(max(float(fraction), 0.0), 1.0))


@contextmanager
def reporting_to(reporter: Reporter | None) -> Iterator[None]:
    """Send the ``report`` calls made inside the block to ``reporter``."""
    token = _reporter.set(reporter)
    try:
        yield
    finally:
        _reporter.reset(token)
