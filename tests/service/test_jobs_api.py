"""Background jobs through the API: 202 and Location, the result equals the live answer,
bad requests are 422 at submit, Idempotency-Key, cancel."""

from __future__ import annotations

import json
import uuid

from tests.service.test_plans import canonical, without_timings


def test_a_job_runs_in_the_background_and_answers_like_the_route(api):
    request = {"objective": "trajectory"}
    r = api.post("/v1/jobs", {"kind": "optimise", "request": request})
    assert r.status_code == 202, r.text
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}"
    assert job["status"] in ("queued", "running") and job["result"] is None
    done = api.wait_job(job["id"])
    assert done["status"] == "succeeded", done
    assert done["progress"] == 1.0 and done["error"] is None and done["attempts"] == 1
    live = api.post("/v1/optimise", request).json()
    assert canonical(without_timings(done["result"])) == canonical(without_timings(live))
    assert done["model_version"] == live["model_version"]
    assert done["case_sha256"] == live["case_sha256"]
    assert done["started_at"] <= done["finished_at"]


def test_a_bad_job_is_refused_at_submit(api):
    r = api.post("/v1/jobs", {"kind": "simulate", "request": {"history_every": 0}})
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "request.history_every"
    r = api.post("/v1/jobs", {"kind": "optimise"}, **{"Idempotency-Key": "bad key"})
    assert r.status_code == 422
    assert r.json()["details"][0]["field"] == "header.idempotency-key"


def test_idempotent_job_submission(api):
    key = f"job-{uuid.uuid4().hex}"
    body = {"kind": "simulate", "request": {"history_every": 1500}}
    first = api.post("/v1/jobs", body, **{"Idempotency-Key": key}).json()
    again = api.post("/v1/jobs", body, **{"Idempotency-Key": key})
    assert again.status_code == 202 and again.json()["id"] == first["id"]
    clash = api.post("/v1/jobs", {"kind": "optimise", "request": {}}, **{"Idempotency-Key": key})
    assert clash.status_code == 409


def test_cancel_answers_the_job_and_leaves_a_finished_one_alone(api):
    job = api.post("/v1/jobs", {"kind": "simulate", "request": {"history_every": 1500}}).json()
    done = api.wait_job(job["id"])
    r = api.client.delete(f"/v1/jobs/{job['id']}", headers={"Authorization": api_auth(api)})
    assert r.status_code == 200 and r.json()["status"] == done["status"] == "succeeded"
    assert json.loads(r.content)["result"] == done["result"]
    missing = api.client.delete(
        "/v1/jobs/jb_000000000000000000000000", headers={"Authorization": api_auth(api)}
    )
    assert missing.status_code == 404


def api_auth(api) -> str:
    from tests.service.conftest import AS_A

    return AS_A["Authorization"]


def test_jobs_are_listed_newest_first_per_client_by_status_and_kind(api):
    from tests.service.conftest import AS_B

    body = {"kind": "simulate", "request": {"history_every": 1500}}
    made = [api.post("/v1/jobs", body).json()["id"] for _ in range(3)]
    for job_id in made:
        assert api.wait_job(job_id)["status"] == "succeeded"
    seen, cursor, sizes = [], None, []
    while True:
        params = {"kind": "simulate", "limit": 2, **({"cursor": cursor} if cursor else {})}
        page = api.get("/v1/jobs", **params).json()
        sizes.append(len(page["items"]))
        assert all(item["kind"] == "simulate" for item in page["items"])
        assert all("result" not in item and "request" not in item for item in page["items"])
        seen += [item["id"] for item in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert [i for i in seen if i in made] == made[::-1]  # newest first
    assert max(sizes) <= 2 and len(seen) == len(set(seen))
    succeeded = {
        i["id"] for i in api.get("/v1/jobs", status="succeeded", limit=100).json()["items"]
    }
    queued = {i["id"] for i in api.get("/v1/jobs", status="queued", limit=100).json()["items"]}
    assert set(made) <= succeeded and not set(made) & queued
    others = {i["id"] for i in api.get("/v1/jobs", who=AS_B, limit=100).json()["items"]}
    assert not set(made) & others
    bad = api.get("/v1/jobs", cursor="not-a-cursor")
    assert bad.status_code == 422 and bad.json()["details"][0]["field"] == "query.cursor"
    bad = api.get("/v1/jobs", status="done")
    assert bad.status_code == 422 and bad.json()["details"][0]["field"] == "query.status"
