"""The pool beside background jobs: progress reported inside a job reaches the caller
while it runs, and a waiting interactive call gets the next free worker before any
waiting background call."""

from __future__ import annotations

import asyncio
import time

from app import progress
from app.pool import SolverPool
from tests.service.fakes import FAKE_JOBS


def test_progress_reaches_the_caller_while_the_job_runs():
    seen: list[tuple[float, float]] = []

    async def scenario():
        pool = SolverPool(1, timeout_s=30.0, jobs=FAKE_JOBS)
        await pool.start()
        assert await pool.wait_ready(60)
        started = time.monotonic()
        result = await pool.run(
            "steps", {"n": 5, "s": 0.15}, on_progress=lambda f: seen.append((f, time.monotonic()))
        )
        await pool.close()
        return result, started, time.monotonic()

    result, started, ended = asyncio.run(scenario())
    assert result["steps"] == 5
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(fractions) >= 4
    assert seen[0][1] < ended - 0.3  # the first report arrived well before the answer


def test_reports_outside_a_worker_go_where_they_are_sent():
    got: list[float] = []
    with progress.reporting_to(got.append):
        progress.report(0.5)
        progress.report(7)  # clipped
    progress.report(0.9)  # nobody listening: a no-op
    assert got == [0.5, 1.0]


def test_interactive_calls_go_before_waiting_background_work():
    order: list[str] = []

    async def call(tag: str, background: bool):
        await pool.run("steps", {"n": 1, "s": 0.2, "tag": tag}, background=background)
        order.append(tag)

    async def scenario():
        global pool
        pool = SolverPool(1, timeout_s=30.0, max_inflight=16, jobs=FAKE_JOBS)
        await pool.start()
        assert await pool.wait_ready(60)
        first = asyncio.create_task(call("bg-running", True))
        await asyncio.sleep(0.05)
        queued = [asyncio.create_task(call(f"bg-{i}", True)) for i in range(3)]
        await asyncio.sleep(0.05)
        interactive = asyncio.create_task(call("interactive", False))
        await asyncio.gather(first, *queued, interactive)
        await pool.close()

    asyncio.run(scenario())
    assert order[0] == "bg-running"
    assert order[1] == "interactive", order  # ahead of three background jobs queued before
