"""Crash test: a server killed with SIGKILL while it runs 20 background jobs loses none.

Start ``loopbend serve`` on a free 127.0.0.1 port with a temporary data directory, store
plans (with Idempotency-Keys) and submit 20 jobs, ``kill -9`` the server while the jobs
run and plans are being posted, start it again: every job ends ``succeeded`` with the
result a direct in-process run gives, every plan posted before the kill is still there,
retrying the interrupted posts with their keys makes exactly one plan per key, and the
SQLite file passes ``PRAGMA integrity_check``.
"""

from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from app.services import diff
from app.services.jobs import JOBS
from app.settings import reread_environment

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
JOB_COUNT = 20
IPOPT_WALL_S = 300.0
"""IPOPT's own wall-time limit, here and in the server: the interactive 5 s would let the
machine's load decide whether an optimisation stops early, and so what it answers."""


def job_requests() -> list[tuple[str, dict]]:
    """Twenty jobs: bend maps and sweeps (when the service has them) between trajectory
    optimisations on step counts no request has used (never compiled; a second or two)."""
    from app.services.kinds import available

    kinds = available(JOBS)
    jobs = []
    for i in range(JOB_COUNT):
        friction = round(0.1 + 0.01 * i, 3)
        if i % 3 == 0 and "map" in kinds:
            jobs.append(("map", {"case": {"mechanics": {"friction_coefficient": friction}}}))
        elif i % 3 == 1 and "sweep" in kinds:
            vary = {
                "mechanics.friction_coefficient": [0.1, 0.2, 0.3],
                "bends.tip_back_deg": {"start": 0, "stop": 20, "num": 5},
            }
            jobs.append(("sweep", {"vary": vary, "bends": {"toe_in_deg": 5.0 + 0.1 * i}}))
        else:
            jobs.append(("optimise", {"case": {"steps": 2600 + 10 * i}, "objective": "trajectory"}))
    return jobs


HOW_NOT_WHAT = ("compiled", "threads")
"""Map fields that say how the evaluation ran (compiled C or not, threads), not its answer."""


def answer(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in HOW_NOT_WHAT}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(
    data_dir: Path, port: int, log: Path, extra_env: dict[str, str] | None = None
) -> subprocess.Popen:
    """``loopbend serve`` on ``port`` with ``data_dir`` (and ``extra_env``), output to ``log``."""
    env = {
        k: v for k, v in os.environ.items() if not k.startswith("LOOPBEND_") or k == "LOOPBEND_JIT"
    }
    env.update(
        LOOPBEND_IPOPT_MAX_WALL_S=str(IPOPT_WALL_S),
        LOOPBEND_DATA_DIR=str(data_dir),
        LOOPBEND_SOLVER_PROCESSES="2",
        LOOPBEND_JOB_CONCURRENCY="2",
        LOOPBEND_LOG_LEVEL="warning",
    )
    env.update(extra_env or {})
    return subprocess.Popen(
        [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=log.open("a"),
        stderr=subprocess.STDOUT,
    )


def wait_ready(client: httpx.Client, process: subprocess.Popen, timeout_s: float = 240) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert process.poll() is None, "the server exited during start"
        try:
            if client.get("/readyz").status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise AssertionError("the server did not become ready")


def test_jobs_and_plans_survive_kill_9(tmp_path):
    port, log = free_port(), tmp_path / "server.log"
    client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60)
    server = start_server(tmp_path, port, log)
    try:
        wait_ready(client, server)
        plan_body = {"kind": "simulate", "request": {"history_every": 1500}}
        before = {}
        for i in range(10):
            r = client.post("/v1/plans", json=plan_body, headers={"Idempotency-Key": f"p{i}"})
            assert r.status_code == 201, r.text
            before[f"p{i}"] = r.json()["id"]
        requests = job_requests()
        jobs = []
        for i, (kind, request) in enumerate(requests):
            r = client.post(
                "/v1/jobs",
                json={"kind": kind, "request": request},
                headers={"Idempotency-Key": f"j{i}"},
            )
            assert r.status_code == 202, r.text
            jobs.append(r.json()["id"])
        # wait until some jobs are done and others still running, then kill mid-flight
        deadline = time.monotonic() + 300
        while True:
            states = [client.get(f"/v1/jobs/{j}").json()["status"] for j in jobs]
            if states.count("succeeded") >= 2 and "running" in states:
                break
            assert "queued" in states or "running" in states, "all finished before the kill"
            assert time.monotonic() < deadline, states
            time.sleep(0.1)
        during: dict[str, int] = {}

        def post_during(i: int) -> None:
            try:
                r = client.post(
                    "/v1/plans", json=plan_body, headers={"Idempotency-Key": f"d{i}"}, timeout=10
                )
                during[f"d{i}"] = r.status_code
            except httpx.TransportError:
                during[f"d{i}"] = 0

        posters = [threading.Thread(target=post_during, args=(i,)) for i in range(5)]
        for thread in posters:
            thread.start()
        os.kill(server.pid, signal.SIGKILL)
        server.wait(30)
        for thread in posters:
            thread.join(30)
        unfinished_at_kill = sum(s in ("queued", "running") for s in states)

        server = start_server(tmp_path, port, log)
        wait_ready(client, server)
        # the interrupted posts are retried with their keys: one plan each, whatever happened
        retried = {
            f"d{i}": client.post("/v1/plans", json=plan_body, headers={"Idempotency-Key": f"d{i}"})
            for i in range(5)
        }
        assert all(r.status_code in (200, 201) for r in retried.values())
        again = {
            k: client.post("/v1/plans", json=plan_body, headers={"Idempotency-Key": k})
            for k in before
        }
        assert {k: r.json()["id"] for k, r in again.items()} == before  # none lost
        assert all(r.status_code == 200 for r in again.values())
        listed = client.get("/v1/plans", params={"limit": 100}).json()["items"]
        assert len(listed) == 15 and len({p["id"] for p in listed}) == 15  # none duplicated

        deadline = time.monotonic() + 600
        while True:
            records = [client.get(f"/v1/jobs/{j}").json() for j in jobs]
            if all(r["status"] in ("succeeded", "failed", "cancelled") for r in records):
                break
            assert time.monotonic() < deadline, [r["status"] for r in records]
            time.sleep(0.2)
    finally:
        if server.poll() is None:
            server.send_signal(signal.SIGTERM)
            server.wait(60)
        client.close()

    assert unfinished_at_kill >= 1
    assert [r["status"] for r in records] == ["succeeded"] * JOB_COUNT, log.read_text()[-3000:]
    assert any(r["attempts"] >= 2 for r in records)  # some ran again after the restart
    exact = 0
    os.environ["LOOPBEND_IPOPT_MAX_WALL_S"] = str(IPOPT_WALL_S)
    reread_environment()
    try:
        directs = [JOBS[kind](request) for kind, request in requests]
    finally:
        os.environ.pop("LOOPBEND_IPOPT_MAX_WALL_S")
        reread_environment()
    for direct, record in zip(directs, records, strict=True):
        assert diff.differences(answer(direct), answer(record["result"])) == [], record["request"]
        exact += diff.strip_volatile(answer(direct)) == diff.strip_volatile(
            answer(record["result"])
        )
    kinds = sorted({kind for kind, _ in requests})
    print(
        f"crash test ({', '.join(kinds)}): {unfinished_at_kill} of {JOB_COUNT} jobs "
        "unfinished at the kill, "
        f"{sum(r['attempts'] >= 2 for r in records)} ran again, {exact} of {JOB_COUNT} "
        f"results bit-identical to a direct run; plans posted during the kill: {during}"
    )
    with sqlite3.connect(tmp_path / "loopbend.sqlite3") as db:
        assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
