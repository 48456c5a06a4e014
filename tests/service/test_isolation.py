"""Keys per client: another client's plans and jobs are 404 (never 403) for reading,
listing, rerunning and cancelling; no key or a wrong key is 401; the stored records hold
no key; a key added with ``loopbend keys add`` works without a restart."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import inspect, text

from tests.service.conftest import AS_A, AS_B, KEY_A, KEY_B
from tests.service.dbtest import run_cli


def test_another_clients_records_do_not_exist_for_it(api):
    plan = api.post(
        "/v1/plans", {"kind": "simulate", "request": {"history_every": 1500}, "reference": "iso-a"}
    ).json()
    job = api.post("/v1/jobs", {"kind": "simulate", "request": {"history_every": 1500}}).json()
    queued = api.post("/v1/jobs", {"kind": "optimise", "request": {}}).json()
    for r in (
        api.get(f"/v1/plans/{plan['id']}", AS_B),
        api.client.post(f"/v1/plans/{plan['id']}/rerun", headers=AS_B),
        api.get(f"/v1/jobs/{job['id']}", AS_B),
        api.client.delete(f"/v1/jobs/{queued['id']}", headers=AS_B),
    ):
        assert r.status_code == 404, (r.request.method, r.request.url, r.text)
        assert r.json()["error"] == "not_found"
    listed = api.get("/v1/plans", AS_B, reference="iso-a", limit=100).json()
    assert listed["items"] == []
    all_b = {p["id"] for p in api.get("/v1/plans", AS_B, limit=100).json()["items"]}
    assert plan["id"] not in all_b
    # the owner still sees everything, and B's failed cancel changed nothing
    assert api.get(f"/v1/plans/{plan['id']}").status_code == 200
    assert api.wait_job(queued["id"])["status"] == "succeeded"


def test_no_key_or_a_wrong_key_is_401(api):
    for path in ("/v1/plans", "/v1/jobs/jb_x", "/v1/plans/pl_x"):
        assert api.client.get(path).status_code == 401
        wrong = api.client.get(path, headers={"Authorization": f"Bearer {KEY_A}x"})
        assert wrong.status_code == 401 and wrong.json()["error"] == "unauthorized"
    r = api.client.post("/v1/plans", json={"kind": "optimise", "request": {}})
    assert r.status_code == 401
    assert api.client.delete("/v1/jobs/jb_x").status_code == 401


def test_no_stored_record_holds_a_key(api):
    api.post("/v1/plans", {"kind": "optimise", "request": {}}, AS_B, **{"Idempotency-Key": "k-b"})
    dump = []

    def read_everything(session):
        for table in inspect(session.get_bind()).get_table_names():
            for row in session.execute(text(f"SELECT * FROM {table}")):
                dump.append(" ".join(str(v) for v in row))

    api.storage.run(read_everything)
    everything = "\n".join(dump)
    assert "alice" in everything and "bob" in everything  # owners are named
    assert KEY_A not in everything and KEY_B not in everything
    assert "Bearer" not in everything


@pytest.mark.slow  # runs the command line in a subprocess
def test_a_key_added_on_the_command_line_works_without_a_restart(api, tmp_path):
    settings = api.client.app.state.settings
    name = f"carol{time.monotonic_ns() % 10**6}"
    out = run_cli(settings, "keys", "add", name)
    assert out.returncode == 0, out.stderr
    key = out.stdout.strip()
    assert len(key) >= 32 and "api_keys table" in out.stderr
    listed = run_cli(settings, "keys", "list")
    assert name in listed.stdout and key not in listed.stdout
    headers = {"Authorization": f"Bearer {key}"}
    deadline = time.monotonic() + 15
    while api.client.get("/v1/plans", headers=headers).status_code != 200:
        assert time.monotonic() < deadline, "the new key was not accepted"
        time.sleep(0.2)
    made = api.post(
        "/v1/plans", {"kind": "simulate", "request": {"history_every": 1500}}, headers
    ).json()
    assert made["client"] == name
    assert api.get(f"/v1/plans/{made['id']}", AS_A).status_code == 404
    removed = run_cli(settings, "keys", "remove", name)
    assert removed.returncode == 0


def test_an_idempotency_key_is_per_client(api):
    key = f"shared-{time.monotonic_ns()}"
    body = {"kind": "simulate", "request": {"history_every": 1500}}
    mine = api.post("/v1/plans", body, AS_A, **{"Idempotency-Key": key})
    theirs = api.post("/v1/plans", body, AS_B, **{"Idempotency-Key": key})
    assert (mine.status_code, theirs.status_code) == (201, 201)
    assert theirs.json()["id"] != mine.json()["id"]
    assert theirs.json()["client"] == "bob"
