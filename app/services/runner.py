"""The job runner: takes queued jobs from the database and runs them on the solver pool.

At most ``concurrency`` jobs run at once per server process (by default one fewer than
the solver workers, at least one), each as a background call of the pool, which hands a
free worker to any waiting interactive request first: long jobs never take every worker.
While a job runs its lease is renewed and its progress (reported from inside the job
through ``app.progress``) written about once a second. At start, jobs left ``running`` by
a process that is gone (a crash) are queued again; the computations are pure, so running
one twice is safe. On shutdown the jobs this process was running are queued again.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any

from app import __version__
from app.db import jobs as db_jobs
from app.db.faults import StorageUnavailable
from app.db.models import Job
from app.errors import ServiceError
from app.services import kinds, provenance
from app.storage import Storage

log = logging.getLogger("loopbend.jobs")
RETRY_STATUSES = (503,)
MAX_ATTEMPTS = 5


class JobRunner:
    """Runs the database's queued jobs in this process, ``concurrency`` at a time."""

    def __init__(
        self,
        storage: Storage,
        pool: Any,
        *,
        concurrency: int,
        timeout_s: float,
        lease_s: float = 30.0,
        poll_s: float = 1.0,
    ) -> None:
        self.storage = storage
        self.pool = pool
        self.concurrency = concurrency
        self.timeout_s = timeout_s
        self.lease_s = lease_s
        self.poll_s = poll_s
        self.name = db_jobs.runner_name()
        self._running: dict[str, asyncio.Task] = {}
        self._progress: dict[str, float] = {}
        self._written: dict[str, float] = {}
        self._wake = asyncio.Event()
        self._tasks: list[asyncio.Task] = []
        self._closing = False

    async def start(self) -> list[str]:
        """Queue again the jobs a vanished process left running; start taking jobs."""
        orphans = await self.storage.call(db_jobs.requeue_orphans, self.name)
        if orphans:
            log.warning("queued again %d job(s) left running: %s", len(orphans), ", ".join(orphans))
        self._tasks = [
            asyncio.create_task(self._take_loop()),
            asyncio.create_task(self._lease_loop()),
        ]
        return orphans

    def wake(self) -> None:
        """A job was queued: look now rather than at the next poll."""
        self._wake.set()

    def stop_local(self, job_id: str) -> None:
        """Stop a job this process is running (it was cancelled)."""
        task = self._running.get(job_id)
        if task is not None:
            task.cancel()

    @property
    def running(self) -> int:
        return len(self._running)

    async def close(self) -> None:
        """Stop taking jobs; the ones running here go back to the queue."""
        self._closing = True
        for task in self._tasks:
            task.cancel()
        held = list(self._running)
        for task in list(self._running.values()):
            task.cancel()
        for task in [*self._tasks, *self._running.values()]:
            with contextlib.suppress(BaseException):
                await task
        with contextlib.suppress(Exception):
            await self.storage.call(db_jobs.requeue, held, self.name)

    # ---- loops

    async def _take_loop(self) -> None:
        while not self._closing:
            free = self.concurrency - len(self._running)
            if free > 0 and self.pool.ready:
                try:
                    taken = await self.storage.call(db_jobs.claim, self.name, self.lease_s, free)
                except StorageUnavailable:  # logged by the storage; try again later
                    taken = []
                except Exception:  # noqa: BLE001 - keep taking jobs after a database hiccup
                    log.exception("could not take queued jobs")
                    taken = []
                for job in taken:
                    self._running[job.id] = asyncio.create_task(self._run(job))
                if len(taken) == free:
                    continue
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), self.poll_s)

    async def _lease_loop(self) -> None:
        every = min(self.lease_s / 3.0, 1.0)
        while not self._closing:
            await asyncio.sleep(every)
            try:
                await self._heartbeat()
            except StorageUnavailable:  # logged by the storage; renewed at the next turn
                pass
            except Exception:  # noqa: BLE001
                log.exception("job lease renewal failed")

    async def _heartbeat(self) -> None:
        ids = list(self._running)
        if ids:
            held = await self.storage.call(db_jobs.renew, self.name, ids, self.lease_s)
            for job_id in ids:
                if job_id not in held:  # cancelled, or taken over after a lost lease
                    self.stop_local(job_id)
        for job_id, value in list(self._progress.items()):
            if self._written.get(job_id) != value and job_id in self._running:
                await self.storage.call(db_jobs.set_progress, self.name, job_id, value)
                self._written[job_id] = value
        orphans = await self.storage.call(db_jobs.requeue_orphans, self.name)
        if orphans:
            log.warning("queued again %d job(s) whose runner is gone", len(orphans))
            self.wake()

    # ---- one job

    async def _run(self, job: Job) -> None:
        try:
            await self._execute(job)
        except asyncio.CancelledError:
            if not self._closing:
                log.info("job %s cancelled while running", job.id)
        except Exception:  # noqa: BLE001 - a bug here must not stop the runner
            log.exception("job %s: unexpected failure", job.id)
            error = {
                "error": "internal_error",
                "message": "internal error; it was logged",
                "details": [],
                "status": 500,
            }
            with contextlib.suppress(Exception):
                await self._fail(job, error)
        finally:
            self._running.pop(job.id, None)
            self._progress.pop(job.id, None)
            self._written.pop(job.id, None)
            self.wake()

    async def _execute(self, job: Job) -> None:
        def progress(fraction: float) -> None:
            self._progress[job.id] = round(min(max(float(fraction), 0.0), 1.0), 4)

        try:
            spec = kinds.resolve(job.kind, self.pool.jobs)
            result = await self.pool.run(
                spec.name,
                json.loads(job.request_json),
                timeout_s=self.timeout_s,
                on_progress=progress,
                background=True,
            )
            response = kinds.shape(spec, result)
        except ServiceError as exc:
            if exc.status in RETRY_STATUSES and job.attempts < MAX_ATTEMPTS and not self._closing:
                log.warning("job %s: %s; queued again", job.id, exc.message)
                await asyncio.sleep(min(2.0**job.attempts, 30.0))
                await self.storage.call(db_jobs.requeue, [job.id], self.name)
                return
            error = {
                "status": exc.status,
                "error": exc.code,
                "message": exc.message,
                "details": exc.details,
            }
            await self._fail(job, error)
            return
        await self._finish(
            job,
            db_jobs.SUCCEEDED,
            result_json=provenance.canonical_json(response),
            package_version=__version__,
            model_version=provenance.model_version(),
            model_fingerprint=provenance.model_fingerprint(),
        )

    async def _fail(self, job: Job, error: dict) -> None:
        await self._finish(job, db_jobs.FAILED, error_json=provenance.canonical_json(error))

    async def _finish(self, job: Job, status: str, **outcome: str | None) -> None:
        """Record the job's outcome (ignored by the database if this runner lost it)."""
        await self.storage.call(lambda s: db_jobs.finish(s, self.name, job.id, status, **outcome))
