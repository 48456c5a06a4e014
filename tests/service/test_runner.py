"""The job runner against a fake pool: progress is stored while a job runs, a queued job
cancelled never runs, a running one cancelled is stopped, errors end ``failed``, a job
left running by a vanished process is queued again at start, at most ``concurrency``
jobs run at once."""

from __future__ import annotations

import asyncio
import json

import pytest

from app.db import jobs as db_jobs
from app.db.ids import new_id, utcnow
from app.db.models import Job
from app.errors import ServiceError
from app.services.runner import JobRunner
from app.storage import Storage
from tests.service.dbtest import BACKENDS, fresh_database

ANSWER = None


def simulate_answer() -> dict:
    """A real /v1/simulate answer, computed once in this process (the fake pool returns it)."""
    global ANSWER
    if ANSWER is None:
        from app.services.jobs import JOBS

        ANSWER = JOBS["simulate"]({"history_every": 1500})
    return ANSWER


class FakePool:
    """Runs nothing: each call waits for the test to release it, reporting progress."""

    ready = True

    def __init__(self) -> None:
        self.jobs = {"simulate": None, "optimise": None}
        self.release: dict[str, asyncio.Event] = {}
        self.started: list[dict] = []
        self.cancelled: list[dict] = []
        self.fail_with: ServiceError | None = None
        self.running = 0
        self.most_running = 0

    async def run(self, job, payload, timeout_s=None, *, on_progress=None, background=False):
        assert background, "jobs must run as background work"
        tag = payload.get("tag", "")
        self.started.append(payload)
        self.running += 1
        self.most_running = max(self.most_running, self.running)
        try:
            if on_progress:
                on_progress(0.25)
            await self.release.setdefault(tag, asyncio.Event()).wait()
            if on_progress:
                on_progress(0.75)
            if self.fail_with is not None:
                raise self.fail_with
            return simulate_answer()
        except asyncio.CancelledError:
            self.cancelled.append(payload)
            raise
        finally:
            self.running -= 1


@pytest.fixture(params=BACKENDS)
def storage(request, tmp_path):
    from app.settings import Settings

    with fresh_database(request.param, tmp_path) as db:
        store = Storage.from_settings(Settings(**db))
        store.upgrade()
        yield store
        store.close()


def queue(storage: Storage, tag: str, client: str = "alice") -> str:
    now = utcnow()
    job = Job(
        id=new_id("jb"),
        client=client,
        kind="simulate",
        request_json=json.dumps({"history_every": 1500, "tag": tag}),
        case_sha256="0" * 64,
        status=db_jobs.QUEUED,
        progress=0.0,
        attempts=0,
        created_at=now,
        updated_at=now,
    )
    storage.run(db_jobs.insert, job, None)
    return job.id


def state(storage: Storage, job_id: str) -> Job:
    return storage.run(db_jobs.get, "alice", job_id)


async def until(predicate, timeout_s: float = 10.0) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not predicate():
        assert loop.time() < deadline, "condition not reached"
        await asyncio.sleep(0.02)


def run(coro):
    return asyncio.run(coro)


def test_progress_is_stored_while_the_job_runs_and_the_result_at_the_end(storage):
    async def scenario():
        pool = FakePool()
        runner = JobRunner(storage, pool, concurrency=1, timeout_s=60, lease_s=0.6, poll_s=0.05)
        job_id = queue(storage, "a")
        await runner.start()
        await until(lambda: state(storage, job_id).progress == 0.25)
        assert state(storage, job_id).status == "running"
        pool.release["a"].set()
        await until(lambda: state(storage, job_id).status == "succeeded")
        await runner.close()
        return state(storage, job_id)

    job = run(scenario())
    assert (
        job.progress == 1.0 and json.loads(job.result_json)["final"] == simulate_answer()["final"]
    )
    assert job.model_version and job.runner is None


def test_jobs_run_at_most_concurrency_at_once_oldest_first(storage):
    async def scenario():
        pool = FakePool()
        runner = JobRunner(storage, pool, concurrency=2, timeout_s=60, poll_s=0.05)
        ids = [queue(storage, f"t{i}") for i in range(5)]
        await runner.start()
        await until(lambda: len(pool.started) == 2)
        await asyncio.sleep(0.2)
        assert len(pool.started) == 2  # the others wait in the queue
        for i in range(5):
            pool.release.setdefault(f"t{i}", asyncio.Event()).set()
        await until(lambda: all(state(storage, j).status == "succeeded" for j in ids))
        await runner.close()
        return pool, ids

    pool, ids = run(scenario())
    assert pool.most_running == 2
    assert [p["tag"] for p in pool.started] == [f"t{i}" for i in range(5)]


def test_cancelling_queued_and_running_jobs(storage):
    async def scenario():
        pool = FakePool()
        runner = JobRunner(storage, pool, concurrency=1, timeout_s=60, lease_s=0.6, poll_s=0.05)
        running = queue(storage, "run")
        waiting = queue(storage, "wait")
        await runner.start()
        await until(lambda: len(pool.started) == 1)
        storage.run(db_jobs.cancel, "alice", waiting)  # as DELETE does
        storage.run(db_jobs.cancel, "alice", running)  # noticed at the next lease renewal
        await until(lambda: len(pool.cancelled) == 1)
        await asyncio.sleep(0.3)
        await runner.close()
        return pool, running, waiting

    pool, running, waiting = run(scenario())
    assert [p["tag"] for p in pool.started] == ["run"]  # the cancelled queued job never ran
    assert state(storage, running).status == "cancelled"
    assert state(storage, waiting).status == "cancelled"


def test_a_job_error_ends_failed_with_the_routes_error(storage):
    async def scenario():
        pool = FakePool()
        pool.fail_with = ServiceError(
            422,
            "solver_rejected",
            "space already closed",
            [{"field": "body", "rule": "solver_rejected", "message": "space already closed"}],
        )
        runner = JobRunner(storage, pool, concurrency=1, timeout_s=60, poll_s=0.05)
        job_id = queue(storage, "x")
        pool.release.setdefault("x", asyncio.Event()).set()
        await runner.start()
        await until(lambda: state(storage, job_id).status == "failed")
        await runner.close()
        return state(storage, job_id)

    job = run(scenario())
    error = json.loads(job.error_json)
    assert (error["status"], error["error"], error["message"]) == (
        422,
        "solver_rejected",
        "space already closed",
    )


def test_a_job_left_running_by_a_dead_process_is_queued_again_at_start(storage):
    job_id = queue(storage, "orphan")
    storage.run(db_jobs.claim, "ghost-host:1:dead", 3600.0, 1)  # a live lease, other host
    me_dead = db_jobs.runner_name().split(":")[0] + ":999999999:gone"  # no such pid here
    crashed = queue(storage, "crashed")
    storage.run(db_jobs.claim, me_dead, 3600.0, 1)
    assert state(storage, crashed).status == "running"

    async def scenario():
        pool = FakePool()
        for tag in ("orphan", "crashed"):
            pool.release.setdefault(tag, asyncio.Event()).set()
        runner = JobRunner(storage, pool, concurrency=1, timeout_s=60, poll_s=0.05)
        requeued = await runner.start()
        await until(lambda: state(storage, crashed).status == "succeeded")
        await runner.close()
        return requeued

    requeued = run(scenario())
    assert crashed in requeued and job_id not in requeued  # the other host's lease holds
    assert state(storage, crashed).attempts == 2


def test_shutdown_puts_running_jobs_back_in_the_queue(storage):
    async def scenario():
        pool = FakePool()
        runner = JobRunner(storage, pool, concurrency=1, timeout_s=60, poll_s=0.05)
        job_id = queue(storage, "long")
        await runner.start()
        await until(lambda: len(pool.started) == 1)
        await runner.close()
        return job_id

    job_id = run(scenario())
    job = state(storage, job_id)
    assert job.status == "queued" and job.runner is None and job.progress == 0.0
