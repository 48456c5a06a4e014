"""Two replicas on one PostgreSQL: robust optimisation jobs posted to one server, that one
killed with SIGKILL while it runs a job; every job ends ``succeeded`` exactly once (one
record each, the killed one's job on its second attempt) on the other, with the answers
a direct in-process call gives. Skipped with the reason when no PostgreSQL is available.
"""

from __future__ import annotations

import os
import signal
import time

import httpx
import pytest
from sqlalchemy import create_engine, text

from app.services import diff
from app.services.jobs import JOBS
from app.settings import reread_environment
from tests.service.dbtest import fresh_database
from tests.service.test_crash import IPOPT_WALL_S, answer, free_port, start_server, wait_ready

pytestmark = pytest.mark.slow
JOB_COUNT = 6
FINISHED = ("succeeded", "failed", "cancelled")
START_S = 900.0
"""How long a server may take to warm up (two at once on a loaded machine)."""


def robust_requests() -> list[dict]:
    """Robust optimisations on step counts no other request uses (their functions are
    built on the spot: some seconds each, so a job is running when the kill comes)."""
    return [{"objective": "robust", "case": {"steps": 2700 + 10 * i}} for i in range(JOB_COUNT)]


def running_on(engine, pid: int) -> list[str]:
    """Ids of the jobs the server process ``pid`` holds (its runner name has the pid)."""
    with engine.connect() as connection:
        rows = connection.execute(
            text("SELECT id FROM jobs WHERE status = 'running' AND runner LIKE :who"),
            {"who": f"%:{pid}:%"},
        )
        return [row.id for row in rows]


def test_two_replicas_one_killed_mid_job_every_job_succeeds_once(tmp_path):
    with fresh_database("postgresql", tmp_path) as db:
        url = db["database_url"]
        env = {
            "LOOPBEND_DATABASE_URL": url,
            "LOOPBEND_SOLVER_PROCESSES": "1",
            "LOOPBEND_JOB_CONCURRENCY": "1",
        }
        engine = create_engine(url)
        ports = [free_port(), free_port()]
        logs = [tmp_path / "a.log", tmp_path / "b.log"]
        servers = [start_server(tmp_path / f"d{i}", ports[i], logs[i], env) for i in (0, 1)]
        clients = [httpx.Client(base_url=f"http://127.0.0.1:{p}", timeout=60) for p in ports]
        try:
            for client, server in zip(clients, servers, strict=True):
                wait_ready(client, server, timeout_s=START_S)
            a, b = clients
            requests = robust_requests()
            jobs = []
            for i, request in enumerate(requests):
                r = a.post(
                    "/v1/jobs",
                    json={"kind": "optimise", "request": request},
                    headers={"Idempotency-Key": f"r{i}"},
                )
                assert r.status_code == 202, r.text
                jobs.append(r.json()["id"])
            deadline = time.monotonic() + 600
            while not (held := running_on(engine, servers[0].pid)):
                assert time.monotonic() < deadline, "server A never ran a job"
                time.sleep(0.05)
            os.kill(servers[0].pid, signal.SIGKILL)
            servers[0].wait(30)

            deadline = time.monotonic() + 1200
            while True:
                records = [b.get(f"/v1/jobs/{j}").json() for j in jobs]
                if all(r["status"] in FINISHED for r in records):
                    break
                assert time.monotonic() < deadline, [r["status"] for r in records]
                time.sleep(0.5)
            listed = b.get("/v1/jobs", params={"limit": 100}).json()["items"]
        finally:
            for server in servers:
                if server.poll() is None:
                    server.send_signal(signal.SIGTERM)
                    server.wait(60)
            for client in clients:
                client.close()
            engine.dispose()

    assert [r["status"] for r in records] == ["succeeded"] * JOB_COUNT, logs[1].read_text()[-3000:]
    assert sorted(item["id"] for item in listed) == sorted(jobs)  # one record per job
    by_id = {r["id"]: r for r in records}
    assert all(by_id[j]["attempts"] == 2 for j in held)  # the killed one's, run again
    assert all(r["attempts"] in (1, 2) for r in records)
    os.environ["LOOPBEND_IPOPT_MAX_WALL_S"] = str(IPOPT_WALL_S)
    reread_environment()
    try:
        directs = [JOBS["optimise"](request) for request in requests]
    finally:
        os.environ.pop("LOOPBEND_IPOPT_MAX_WALL_S")
        reread_environment()
    for direct, record in zip(directs, records, strict=True):
        assert diff.differences(answer(direct), answer(record["result"])) == [], record["request"]
    print(
        f"replicas: {JOB_COUNT} robust jobs, {len(held)} running on the killed server, "
        f"attempts {[r['attempts'] for r in records]}"
    )
