"""The parent side of the solver pool: worker processes, admission, timeouts, replacement.

``SolverPool(processes, ..., jobs=JOBS, warm_up=warm_up)`` keeps ``processes`` workers
(``app.worker``) alive; each calls ``warm_up()`` once, then runs the jobs of ``jobs`` (a
name to function table; functions and table must pickle by reference, that is be defined
at module level). ``SolverPool.run(job, payload)`` is the only thing a route needs::

    result = await pool.run("simulate", body.model_dump(mode="json"))

It raises ``app.errors.ServiceError``:

- 504 ``timeout``: the job ran past the wall-clock limit; its worker is killed and replaced.
- 503 ``busy`` (with ``Retry-After``): too many solves in flight, or no worker became free
  within the limit.
- 503 ``unavailable`` (with ``Retry-After``): the worker died during the job, or the pool is
  starting or shutting down.
- 422 ``solver_rejected``: the job raised ``ValueError`` (a physically impossible request);
  the message is the exception's.
- 500 ``internal_error``: any other exception in the job; the worker's traceback is logged,
  never sent to the client.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import itertools
import logging
import multiprocessing
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.connection import Connection
from typing import Any

from app import metrics
from app.errors import ServiceError, rule_error
from app.inbox import Inbox
from app.worker import Hello, Job, Progress, Reply, Task, worker_main

log = logging.getLogger("loopbend.executor")


class _Worker:
    """One worker process and the parent's end of its pipe."""

    def __init__(
        self, process: multiprocessing.process.BaseProcess, conn: Connection, slot: int
    ) -> None:
        self.process = process
        self.conn = conn
        self.slot = slot
        self.pid = process.pid
        self.tasks = 0
        self.inbox = Inbox(conn)  # every read of the pipe, on the event loop
        self.pending: asyncio.Future | None = None  # the inbox's receive, if any

    def alive(self) -> bool:
        try:
            return self.process.is_alive()
        except ValueError:  # already closed
            return False

    def kill(self) -> None:
        with contextlib.suppress(Exception):
            self.process.kill()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.inbox.close()
        with contextlib.suppress(Exception):
            self.conn.close()
        with contextlib.suppress(Exception):
            self.process.close()


class SolverPool:
    """A fixed number of solver worker processes, one job per worker at a time.

    ``processes`` workers are kept alive (a dead or killed one is replaced); at most
    ``max_inflight`` calls of ``run`` are admitted at once (waiting for a worker or
    running), the next get 503 'busy'. ``timeout_s`` is the default wall-clock limit of
    one call, from its start (waiting included). ``jobs`` is the table the workers run,
    ``warm_up`` what each calls once before its first job (None: nothing).
    """

    def __init__(
        self,
        processes: int = 2,
        timeout_s: float = 10.0,
        max_inflight: int = 8,
        *,
        start_method: str = "spawn",
        startup_timeout_s: float = 120.0,
        retry_after_s: int = 1,
        jobs: Mapping[str, Job],
        warm_up: Callable[[], None] | None = None,
    ) -> None:
        if start_method not in ("spawn", "forkserver"):
            raise ValueError("start_method must be 'spawn' or 'forkserver'")
        self.processes = processes
        self.timeout_s = timeout_s
        self.max_inflight = max_inflight
        self.startup_timeout_s = startup_timeout_s
        self.retry_after_s = retry_after_s
        self.jobs = dict(jobs)
        self.warm_up = warm_up
        self._ctx = multiprocessing.get_context(start_method)
        self._idle: collections.deque[_Worker] = collections.deque()
        self._waiters: collections.deque[asyncio.Future[_Worker]] = collections.deque()
        self._background_waiters: collections.deque[asyncio.Future[_Worker]] = collections.deque()
        self._warmed_slots: set[int] = set()
        self._busy: set[_Worker] = set()
        self._starting = 0
        self._inflight = 0
        self._seq = itertools.count(1)
        self._closed = False
        self._started = False
        self._tasks: set[asyncio.Task] = set()
        self._threads: ThreadPoolExecutor | None = None
        self.restarts = 0

    # ---- state

    @property
    def ready(self) -> bool:
        """True when the pool accepts work, every worker has warmed up once (so the first
        requests are as fast as the later ones) and at least one is up now (a replaced
        worker takes no request before its own warm-up)."""
        return (
            self._started
            and not self._closed
            and len(self._warmed_slots) >= self.processes
            and (len(self._idle) + len(self._busy)) > 0
        )

    def stats(self) -> dict[str, int | bool]:
        """Counts for /readyz and /metrics."""
        return {
            "ready": self.ready,
            "processes": self.processes,
            "idle": len(self._idle),
            "busy": len(self._busy),
            "starting": self._starting,
            "in_flight": self._inflight,
            "max_in_flight": self.max_inflight,
            "restarts": self.restarts,
        }

    # ---- lifecycle

    async def start(self) -> None:
        """Launch the workers in the background (returns at once; see ``wait_ready``)."""
        if self._started:
            return
        self._started = True
        self._threads = ThreadPoolExecutor(
            max_workers=2 * self.processes + 2, thread_name_prefix="loopbend-pool"
        )
        for slot in range(self.processes):
            self._spawn_task(self._launch(slot))
        self._spawn_task(self._watch_idle())
        metrics.set_pool(self)

    async def wait_ready(self, timeout_s: float | None = None, all_workers: bool = True) -> bool:
        """Wait until every worker (or one, if not ``all_workers``) has warmed up."""
        deadline = time.monotonic() + (
            timeout_s if timeout_s is not None else self.startup_timeout_s
        )
        while time.monotonic() < deadline and not self._closed:
            live = len(self._idle) + len(self._busy)
            if live >= (self.processes if all_workers else 1):
                return True
            await asyncio.sleep(0.02)
        return False

    async def close(self) -> None:
        """Stop every worker: idle ones are asked to exit, busy ones are killed."""
        if self._closed:
            return
        self._closed = True
        for waiters in (self._waiters, self._background_waiters):
            while waiters:
                waiter = waiters.popleft()
                if not waiter.done():
                    waiter.set_exception(self._unavailable("the service is shutting down"))
        for task in list(self._tasks):
            task.cancel()
        workers = list(self._idle) + list(self._busy)
        self._idle.clear()
        for worker in workers:
            if worker in self._busy:
                worker.kill()
            else:
                with contextlib.suppress(Exception):
                    worker.conn.send(None)
        for worker in workers:
            await self._reap(worker, 2.0)
        if self._threads is not None:
            self._threads.shutdown(wait=False, cancel_futures=True)
        metrics.set_pool(self, running=False)

    # ---- the API

    async def run(
        self,
        job: str,
        payload: dict,
        timeout_s: float | None = None,
        *,
        on_progress: Callable[[float], None] | None = None,
        background: bool = False,
    ) -> dict:
        """Run ``jobs[job](payload)`` in a worker; raise ServiceError on failure.

        ``on_progress(fraction)`` is called (on the event loop) with each fraction the job
        reports through ``app.progress.report``. A ``background`` call gets a free worker
        only when no interactive call is waiting for one.
        """
        limit = self.timeout_s if timeout_s is None else timeout_s
        if self._closed or not self._started:
            raise self._unavailable("the solver pool is not running")
        # background calls are bounded by the job runner's concurrency, not admitted here
        if not background and self._inflight >= self.max_inflight:
            metrics.observe_rejection("busy")
            metrics.observe_job(job, "busy")
            raise ServiceError(
                503,
                "busy",
                f"too many solves in flight (limit {self.max_inflight}); retry shortly",
                headers={"Retry-After": str(self.retry_after_s)},
            )
        self._inflight += 1
        loop = asyncio.get_running_loop()
        deadline = loop.time() + limit
        try:
            try:
                worker = await self._acquire(deadline, limit, background)
            except ServiceError:
                metrics.observe_job(job, "busy")
                raise
            return await self._execute(
                worker, job, payload, deadline, limit, on_progress, background
            )
        finally:
            self._inflight -= 1

    # ---- internals

    def _unavailable(self, message: str) -> ServiceError:
        return ServiceError(
            503, "unavailable", message, headers={"Retry-After": str(self.retry_after_s)}
        )

    async def _acquire(self, deadline: float, limit: float, background: bool = False) -> _Worker:
        """An idle, live worker, marked busy; 503 if none frees up before the deadline."""
        loop = asyncio.get_running_loop()
        while True:
            worker: _Worker | None = None
            while self._idle:
                candidate = self._idle.popleft()
                if candidate.alive():
                    worker = candidate
                    break
                self._retire(candidate, "died", "died while idle")
            if worker is None:
                waiter: asyncio.Future[_Worker] = loop.create_future()
                waiters = self._background_waiters if background else self._waiters
                waiters.append(waiter)
                try:
                    worker = await asyncio.wait_for(waiter, max(deadline - loop.time(), 0))
                except TimeoutError:
                    with contextlib.suppress(ValueError):
                        waiters.remove(waiter)
                    metrics.observe_rejection("no_worker")
                    if not (self._idle or self._busy):
                        raise self._unavailable(
                            f"no solver worker was ready within the {limit:g} s limit"
                        ) from None
                    raise ServiceError(
                        503,
                        "busy",
                        f"every solver worker stayed busy for the {limit:g} s limit; retry shortly",
                        headers={"Retry-After": str(self.retry_after_s)},
                    ) from None
                except asyncio.CancelledError:
                    with contextlib.suppress(ValueError):
                        waiters.remove(waiter)
                    if waiter.done() and not waiter.cancelled() and waiter.exception() is None:
                        self._release(waiter.result())
                    raise
                if not worker.alive():
                    self._retire(worker, "died", "died while idle")
                    continue
            self._busy.add(worker)
            return worker

    async def _execute(
        self,
        worker: _Worker,
        job: str,
        payload: dict,
        deadline: float,
        limit: float,
        on_progress: Callable[[float], None] | None = None,
        background: bool = False,
    ) -> dict:
        loop = asyncio.get_running_loop()
        seq = next(self._seq)
        try:
            worker.conn.send(Task(seq, job, payload, background))
        except (OSError, EOFError):
            self._retire(worker, "died", "pipe broken")
            raise self._unavailable("a solver worker stopped; retry the request") from None
        except Exception:  # the payload would not pickle: nothing sensible reached the worker
            self._retire(worker, "protocol", "payload could not be sent")
            log.exception("job %r: payload could not be sent", job)
            raise ServiceError(
                500, "internal_error", "internal error; the request was logged"
            ) from None
        worker.tasks += 1
        try:
            while True:
                reply_future = worker.inbox.receive()
                worker.pending = reply_future
                reply = await asyncio.wait_for(
                    asyncio.shield(reply_future), max(deadline - loop.time(), 0)
                )
                if not isinstance(reply, Progress):
                    break
                if on_progress is not None and reply.seq == seq:
                    try:
                        on_progress(reply.fraction)
                    except Exception:  # noqa: BLE001 - a progress sink must not fail the job
                        log.exception("job %r: progress callback failed", job)
        except TimeoutError:
            _discard(reply_future)
            self._retire(worker, "timeout", f"job {job!r} ran past {limit:g} s")
            metrics.observe_timeout(job)
            metrics.observe_job(job, "timeout")
            raise ServiceError(
                504,
                "timeout",
                f"the {job} computation did not finish within the {limit:g} s limit",
            ) from None
        except (EOFError, OSError):
            self._retire(worker, "died", f"died during job {job!r}")
            metrics.observe_rejection("worker_died")
            metrics.observe_job(job, "unavailable")
            raise self._unavailable(
                f"the solver worker stopped during the {job} computation; retry the request"
            ) from None
        except asyncio.CancelledError:
            _discard(reply_future)
            self._retire(worker, "cancelled", "request cancelled")
            raise
        worker.pending = None
        reply = Reply(*reply)
        if reply.seq != seq:
            self._retire(worker, "protocol", "answered out of turn")
            raise self._unavailable("a solver worker answered out of turn; retry the request")
        self._release(worker)
        if reply.kind == "ok":
            metrics.observe_job(job, "ok", reply.seconds)
            return reply.value
        if reply.kind == "rejected":
            metrics.observe_job(job, "rejected")
            raise rule_error(422, "solver_rejected", "body", "solver_rejected", reply.value)
        if reply.kind == "service":
            failure = reply.value
            metrics.observe_job(job, "rejected" if failure.status < 500 else "error")
            raise ServiceError(*failure)
        metrics.observe_job(job, "error")
        log.error("job %r failed in worker %s:\n%s", job, worker.pid, reply.value)
        raise ServiceError(500, "internal_error", "internal error; the request was logged")

    def _release(self, worker: _Worker) -> None:
        """Hand a free worker to the longest waiting interactive request, else to the
        longest waiting background one, else make it idle."""
        self._busy.discard(worker)
        if self._closed:
            worker.kill()
            return
        for waiters in (self._waiters, self._background_waiters):
            while waiters:
                waiter = waiters.popleft()
                if not waiter.done():
                    self._busy.add(worker)  # promised to that request; it counts as busy
                    waiter.set_result(worker)
                    return
        self._idle.append(worker)

    def _retire(self, worker: _Worker, reason: str, detail: str) -> None:
        """Kill ``worker`` now; reap it and start its replacement in the background."""
        self._busy.discard(worker)
        with contextlib.suppress(ValueError):
            self._idle.remove(worker)
        worker.kill()
        if self._closed:  # shutting down: close() reaps it, nothing replaces it
            return
        log.warning("solver worker %s replaced: %s", worker.pid, detail)
        self.restarts += 1
        metrics.observe_worker_restart(reason)
        self._spawn_task(self._replace(worker))

    async def _reap(self, worker: _Worker, wait_s: float) -> None:
        """Wait for ``worker`` to exit (kill it if it does not) and close its pipe."""
        loop = asyncio.get_running_loop()
        await loop.run_in_executor(self._threads, _join, worker, wait_s)
        if worker.pending is not None:  # let the inbox see EOF before the pipe closes
            await asyncio.wait([worker.pending], timeout=5.0)
        worker.close()

    async def _replace(self, worker: _Worker) -> None:
        await self._reap(worker, 5.0)
        await self._launch(worker.slot)

    async def _watch_idle(self, every_s: float = 1.0) -> None:
        """Replace idle workers that died (killed from outside, out of memory, ...)."""
        while not self._closed:
            await asyncio.sleep(every_s)
            for worker in [w for w in self._idle if not w.alive()]:
                self._retire(worker, "died", "died while idle")

    def _spawn_task(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _launch(self, slot: int) -> None:
        """Start a worker for ``slot`` and wait for its warm-up; retry with back-off."""
        loop = asyncio.get_running_loop()
        backoff = 0.5
        while not self._closed:
            self._starting += 1
            worker: _Worker | None = None
            try:
                worker = await loop.run_in_executor(self._threads, self._start_process, slot)
                worker.pending = worker.inbox.receive()
                hello = await asyncio.wait_for(
                    asyncio.shield(worker.pending), self.startup_timeout_s
                )
            except asyncio.CancelledError:
                if worker is not None:
                    worker.kill()
                    if worker.pending is not None:
                        _discard(worker.pending)
                raise
            except Exception as exc:  # start failed, timed out, or died during warm-up
                hello = Hello("failed", f"{type(exc).__name__}: {exc}")
            finally:
                self._starting -= 1
            if worker is not None and worker.pending is not None:
                if worker.pending.done():
                    worker.pending = None
                else:
                    _discard(worker.pending)
            hello = Hello(*hello)
            if hello.status == "ready" and worker is not None and not self._closed:
                log.info("solver worker %s ready (slot %d)", worker.pid, slot)
                self._warmed_slots.add(slot)
                self._release(worker)
                return
            if worker is not None:
                worker.kill()
                await self._reap(worker, 5.0)
            if self._closed:
                return
            log.error("solver worker for slot %d failed to start:\n%s", slot, hello.detail)
            await asyncio.sleep(backoff)
            backoff = min(backoff * 2, 30.0)

    def _start_process(self, slot: int) -> _Worker:
        parent_conn, child_conn = self._ctx.Pipe(duplex=True)
        process = self._ctx.Process(
            target=worker_main,
            args=(child_conn, self.jobs, self.warm_up),
            name=f"loopbend-solver-{slot}",
            daemon=True,
        )
        process.start()
        child_conn.close()  # the child holds the only other end: its death means EOF here
        return _Worker(process, parent_conn, slot)


def _join(worker: _Worker, wait_s: float) -> None:
    """Wait for the worker process to exit, killing it after ``wait_s``."""
    worker.process.join(wait_s)
    if worker.process.is_alive():
        worker.kill()
        worker.process.join(1.0)


def _discard(future: asyncio.Future) -> None:
    """Swallow the eventual result or error of a future nobody awaits any more."""
    future.add_done_callback(lambda f: f.cancelled() or f.exception())
