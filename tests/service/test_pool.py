"""The solver pool: results, error mapping, timeouts with worker replacement, back-pressure.

The pools here run the fake jobs of ``tests.service.fakes`` with no warm-up: they never
build CasADi.
"""

from __future__ import annotations

import asyncio
import os
import time

import pytest

from app.errors import ServiceError
from app.pool import SolverPool
from tests.service.fakes import FAKE_JOBS


@pytest.fixture(scope="module")
def loop():
    loop = asyncio.new_event_loop()
    yield loop
    loop.close()


@pytest.fixture(scope="module")
def pool(loop):
    pool = SolverPool(2, timeout_s=10.0, max_inflight=8, jobs=FAKE_JOBS)
    loop.run_until_complete(pool.start())
    assert loop.run_until_complete(pool.wait_ready(60))
    yield pool
    loop.run_until_complete(pool.close())


@pytest.fixture
def run(loop, pool):
    """Run a coroutine on the pool's loop, after every worker is back up."""
    assert loop.run_until_complete(pool.wait_ready(60)), pool.stats()

    def _run(coro):
        return loop.run_until_complete(coro)

    return _run


def _error(run, coro) -> ServiceError:
    with pytest.raises(ServiceError) as info:
        run(coro)
    return info.value


def test_beam_job_matches_the_inline_answer(run, pool):
    from app.services.beam import beam_job

    payload = {"case": {"brackets": {"interbracket_distance_mm": 11.5}}}
    assert run(pool.run("beam", payload)) == beam_job(payload)
    assert pool.ready and pool.stats()["idle"] == 2


def test_a_pool_of_fake_jobs_does_not_load_casadi(run, pool):
    run(pool.run("beam", {}))
    assert run(pool.run("pid", {}))["casadi_loaded"] is False


def test_workers_are_reused_and_single_threaded(run, pool):
    pids = {run(pool.run("pid", {}))["pid"] for _ in range(10)}
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids
    assert run(pool.run("pid", {}))["omp"] == "1"


def test_value_error_is_422_solver_rejected_with_its_message(run, pool):
    err = _error(run, pool.run("reject", {}))
    assert (err.status, err.code) == (422, "solver_rejected")
    assert "space already closed" in err.message
    assert err.details[0]["rule"] == "solver_rejected"


def test_unexpected_exception_is_500_without_the_traceback(run, pool, caplog):
    with caplog.at_level("ERROR", logger="loopbend.executor"):
        err = _error(run, pool.run("boom", {}))
    assert (err.status, err.code) == (500, "internal_error")
    assert "secret" not in err.message and "Traceback" not in err.message
    assert "RuntimeError: secret internal detail" in caplog.text  # logged, not returned
    assert run(pool.run("pid", {}))["pid"]  # the worker survives


def test_a_job_service_error_keeps_its_status(run, pool):
    err = _error(run, pool.run("service", {}))
    assert (err.status, err.code, err.details[0]["field"]) == (409, "conflict", "x")


def test_unknown_job_is_a_logged_500(run, pool):
    err = _error(run, pool.run("no_such_job", {}))
    assert err.status == 500


def test_large_results_come_back_whole(run, pool):
    rows = run(pool.run("big", {"n": 10_000}))["rows"]
    assert len(rows) == 10_000 and rows[-1]["step"] == 9_999


def test_timeout_kills_the_stuck_worker_and_the_next_request_succeeds(run, pool, loop):
    restarts = pool.restarts

    async def scenario():
        started = time.monotonic()
        stuck = asyncio.ensure_future(pool.run("spin", {"s": 60}, timeout_s=0.5))
        await asyncio.sleep(0.05)
        # another client's request runs on the other worker meanwhile
        other = await pool.run("pid", {})
        with pytest.raises(ServiceError) as info:
            await stuck
        elapsed = time.monotonic() - started
        after = await pool.run("beam", {})  # sent right after the timeout
        return info.value, elapsed, other, after

    err, elapsed, other, after = run(scenario())
    assert (err.status, err.code) == (504, "timeout")
    assert "0.5 s" in err.message
    assert elapsed < 0.5 + 1.0, elapsed
    assert other["pid"] and after["tip_deg"] > 0
    assert pool.restarts == restarts + 1
    assert loop.run_until_complete(pool.wait_ready(60))  # the replacement warms up


def test_worker_death_is_503_unavailable_and_the_worker_is_replaced(run, pool, loop):
    restarts = pool.restarts
    err = _error(run, pool.run("die", {}))
    assert (err.status, err.code) == (503, "unavailable")
    assert err.headers and "Retry-After" in err.headers
    assert pool.restarts == restarts + 1
    assert run(pool.run("pid", {}))["pid"]
    assert loop.run_until_complete(pool.wait_ready(60))
    assert pool.stats()["idle"] == 2


def test_a_worker_killed_while_idle_is_skipped_and_replaced(run, pool, loop):
    victim = run(pool.run("pid", {}))["pid"]
    os.kill(victim, 9)
    time.sleep(0.2)
    pids = {run(pool.run("pid", {}))["pid"] for _ in range(4)}  # never sent to the dead one
    assert victim not in pids
    assert loop.run_until_complete(pool.wait_ready(60))


def test_idle_workers_are_watched_without_traffic(run, pool, loop):
    victim = run(pool.run("pid", {}))["pid"]
    restarts = pool.restarts
    os.kill(victim, 9)

    async def until_replaced():
        for _ in range(100):
            if pool.restarts > restarts:
                return True
            await asyncio.sleep(0.05)
        return False

    assert loop.run_until_complete(until_replaced())
    assert loop.run_until_complete(pool.wait_ready(60))


@pytest.fixture(scope="module")
def solo(loop):
    """One worker, at most two requests in flight."""
    pool = SolverPool(1, timeout_s=5.0, max_inflight=2, jobs=FAKE_JOBS, retry_after_s=3)
    loop.run_until_complete(pool.start())
    yield pool
    loop.run_until_complete(pool.close())


def test_in_flight_bound_answers_busy_with_retry_after(loop, solo):
    async def scenario():
        assert await solo.wait_ready(60)
        first = asyncio.ensure_future(solo.run("sleep", {"s": 0.6}))
        second = asyncio.ensure_future(solo.run("sleep", {"s": 0.1}))
        await asyncio.sleep(0.05)
        with pytest.raises(ServiceError) as busy:
            await solo.run("pid", {})
        results = await asyncio.gather(first, second)
        after = await solo.run("pid", {})
        return busy.value, results, after

    err, results, after = loop.run_until_complete(scenario())
    assert (err.status, err.code) == (503, "busy")
    assert err.headers == {"Retry-After": "3"}
    assert "limit 2" in err.message
    assert [r["slept"] for r in results] == [0.6, 0.1]  # the admitted ones were unaffected
    assert after["pid"]


def test_no_free_worker_within_the_limit_is_503_busy(loop, solo):
    async def scenario():
        assert await solo.wait_ready(60)
        restarts = solo.restarts
        hog = asyncio.ensure_future(solo.run("sleep", {"s": 1.0}))
        await asyncio.sleep(0.05)
        with pytest.raises(ServiceError) as waited:
            await solo.run("pid", {}, timeout_s=0.2)
        await hog
        return waited.value, solo.restarts - restarts

    err, restarts = loop.run_until_complete(scenario())
    assert (err.status, err.code) == (503, "busy") and "0.2 s" in err.message
    assert restarts == 0  # nothing was running for it: nobody was killed


def test_closed_pool_is_unavailable_and_not_ready(loop):
    pool = SolverPool(1, jobs=FAKE_JOBS)
    assert not pool.ready

    async def scenario():
        await pool.start()
        await pool.wait_ready(60)
        ready = pool.ready
        await pool.close()
        with pytest.raises(ServiceError) as info:
            await pool.run("pid", {})
        return ready, info.value

    ready, err = loop.run_until_complete(scenario())
    assert ready and not pool.ready
    assert (err.status, err.code) == (503, "unavailable")


def test_fork_is_refused():
    with pytest.raises(ValueError, match="spawn"):
        SolverPool(1, start_method="fork", jobs=FAKE_JOBS)
