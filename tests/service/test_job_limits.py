"""A background job solves under the job's IPOPT limit, a request under the interactive
one: with an interactive limit far too short for IPOPT, /v1/optimise stops at the limit and
says so, while the same request as a job converges to the answer of an unhurried solve."""

from __future__ import annotations

import time

import pytest

from app.budget import ipopt_max_wall_s, running
from app.settings import Settings
from app.worker import Task, run_task


def test_a_task_runs_under_the_limit_of_its_kind(monkeypatch):
    settings = Settings(ipopt_max_wall_s=2.5, job_ipopt_max_wall_s=250.0)
    monkeypatch.setattr("app.settings.get_settings", lambda: settings)
    jobs = {"limit": lambda payload: {"s": ipopt_max_wall_s()}}
    assert run_task(jobs, Task(1, "limit", {})).value == {"s": 2.5}
    assert run_task(jobs, Task(2, "limit", {}, True)).value == {"s": 250.0}
    assert ipopt_max_wall_s() == 2.5  # and nothing leaks out of the task
    with running(True):
        assert ipopt_max_wall_s() == 250.0


@pytest.fixture(scope="module")
def hurried(tmp_path_factory):
    from fastapi.testclient import TestClient

    from app.main import create_app

    settings = Settings(
        solver_processes=1,
        request_timeout_s=60.0,
        ipopt_max_wall_s=1e-4,  # IPOPT stops after its first iteration
        job_ipopt_max_wall_s=60.0,
        data_dir=tmp_path_factory.mktemp("job-limits"),
    )
    with TestClient(create_app(settings)) as client:
        deadline = time.monotonic() + 300
        while client.get("/readyz").status_code != 200:
            assert time.monotonic() < deadline, "the solver worker did not start"
            time.sleep(0.1)
        yield client


@pytest.mark.slow  # starts a server of its own
def test_a_job_is_not_cut_short_by_the_interactive_limit(hurried):
    request = {"case": {"mechanics": {"friction_coefficient": 0.2}}}
    live = hurried.post("/v1/optimise", json=request).json()
    assert live["solver"]["status"] == "time_limit", live["solver"]
    job = hurried.post("/v1/jobs", json={"kind": "optimise", "request": request}).json()
    deadline = time.monotonic() + 120
    while (done := hurried.get(f"/v1/jobs/{job['id']}").json())["status"] in (
        "queued",
        "running",
    ):
        assert time.monotonic() < deadline, done
        time.sleep(0.05)
    assert done["status"] == "succeeded", done
    solved = done["result"]
    assert solved["solver"]["status"] == "converged", solved["solver"]
    # the converged bends leave the molar upright, the hurried ones do not
    assert abs(solved["final"]["tip_deg"]) < 1e-6 and abs(solved["final"]["rotation_deg"]) < 1e-6
    assert max(abs(live["final"]["tip_deg"]), abs(live["final"]["rotation_deg"])) > 1e-3
