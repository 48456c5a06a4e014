"""The worker side of the solver pool: one process, one job at a time over its pipe.

A worker is started by ``app.pool.SolverPool`` with the 'spawn' (or 'forkserver') method,
never 'fork' after CasADi is loaded. It calls its warm-up callable once (so that its CasADi
functions are built once), answers ``Hello``, then serves ``Task`` messages until it
receives ``None`` or its pipe closes. Every message is a named tuple defined here.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
import traceback
from collections.abc import Callable, Mapping
from multiprocessing.connection import Connection
from typing import Any, Literal, NamedTuple

from app import budget, progress
from app.errors import ServiceError

Job = Callable[[dict], dict]
"""A job: a JSON-able payload dict in, a JSON-able result dict out."""

# Numerical libraries in a worker use one thread each: the pool is the parallelism.
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


class Hello(NamedTuple):
    """The worker's first message: warmed up (``detail`` = its pid) or failed (traceback)."""

    status: Literal["ready", "failed"]
    detail: int | str


class Task(NamedTuple):
    """Parent to worker: run ``job`` on ``payload``; ``seq`` pairs it with its reply;
    ``background``: a background job's limits (``app.budget``)."""

    seq: int
    job: str
    payload: dict
    background: bool = False


class Failure(NamedTuple):
    """A ``ServiceError`` raised by a job, taken apart to cross the pipe."""

    status: int
    code: str
    message: str
    details: list[dict]
    headers: dict[str, str] | None


class Progress(NamedTuple):
    """Worker to parent while task ``seq`` runs: ``fraction`` (0 to 1) of it is done."""

    seq: int
    fraction: float


PROGRESS_EVERY_S = 0.1
"""Least time between two progress messages of one task."""


class Reply(NamedTuple):
    """Worker to parent, one per task.

    ``kind`` 'ok': ``value`` is the result, ``seconds`` the job's wall time; 'service': a
    ``Failure``; 'rejected': the ``ValueError``'s message; 'error': the traceback.
    """

    seq: int
    kind: Literal["ok", "service", "rejected", "error"]
    value: Any
    seconds: float = 0.0


def worker_main(
    conn: Connection, jobs: Mapping[str, Job], warm_up: Callable[[], None] | None
) -> None:
    """Entry point of a worker process: warm up once, then serve jobs until told to stop."""
    for key, value in THREAD_ENV.items():
        os.environ.setdefault(key, value)
    # Ctrl-C in a terminal reaches the whole process group; the parent shuts workers down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        if warm_up is not None:
            warm_up()
    except BaseException:  # noqa: BLE001 - report any start failure to the parent
        with contextlib.suppress(Exception):
            conn.send(Hello("failed", traceback.format_exc()))
        return
    conn.send(Hello("ready", os.getpid()))
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError, KeyboardInterrupt):
            return
        if message is None:
            return
        task = Task(*message)
        reply = run_task(jobs, task, progress_sender(conn, task.seq))
        try:
            conn.send(reply)
        except (EOFError, OSError):
            return
        except Exception:  # the result would not pickle
            conn.send(Reply(task.seq, "error", traceback.format_exc()))


def progress_sender(conn: Connection, seq: int) -> Callable[[float], None]:
    """An ``app.progress`` reporter that sends ``Progress`` messages for task ``seq``, at
    most one per ``PROGRESS_EVERY_S``."""
    last = -PROGRESS_EVERY_S

    def send(fraction: float) -> None:
        nonlocal last
        now = time.monotonic()
        if now - last < PROGRESS_EVERY_S:
            return
        last = now
        with contextlib.suppress(Exception):
            conn.send(Progress(seq, fraction))

    return send


def run_task(
    jobs: Mapping[str, Job], task: Task, reporter: Callable[[float], None] | None = None
) -> Reply:
    """Run one task and turn its outcome (result or exception) into a ``Reply``; the job's
    ``app.progress.report`` calls go to ``reporter``."""
    started = time.perf_counter()
    try:
        with progress.reporting_to(reporter), budget.running(task.background):
            result = jobs[task.job](task.payload)
    except ServiceError as exc:
        failure = Failure(exc.status, exc.code, exc.message, exc.details, exc.headers)
        return Reply(task.seq, "service", failure)
    except (ValueError, ArithmeticError) as exc:  # a physically impossible request
        return Reply(task.seq, "rejected", str(exc) or type(exc).__name__)
    except Exception:
        return Reply(task.seq, "error", traceback.format_exc())
    return Reply(task.seq, "ok", result, time.perf_counter() - started)
