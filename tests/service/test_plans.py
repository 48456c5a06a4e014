"""Plans on SQLite and PostgreSQL: the stored answer is the live one, byte for byte;
defaults are filled in; lists page newest first; rerun on an unchanged model finds
nothing; Idempotency-Key retries make one plan each; the database refuses to edit one."""

from __future__ import annotations

import hashlib
import json
import uuid
from concurrent.futures import ThreadPoolExecutor

import pytest
from sqlalchemy import func, select, text

from app.db.models import Plan
from app.schemas import OptimiseRequest, SimulateRequest
from app.services import diff
from tests.service.conftest import OWNER_A


def canonical(value) -> bytes:
    return json.dumps(
        value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    ).encode()


def without_timings(value):
    if isinstance(value, dict):
        return {
            k: without_timings(v) for k, v in value.items() if k not in ("timing_ms", "wall_ms")
        }
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def stored_row(api, plan_id: str) -> Plan:
    return api.storage.run(lambda s: s.get(Plan, plan_id))


CASE = {"mechanics": {"friction_coefficient": 0.2}, "steps": 1500}


def test_simulate_and_optimise_answers_name_the_model_and_the_case(api):
    sim = api.post("/v1/simulate", {"case": CASE, "history_every": 500}).json()
    opt = api.post("/v1/optimise", {"case": CASE}).json()
    full_case = SimulateRequest.model_validate({"case": CASE}).case.model_dump(mode="json")
    expected = hashlib.sha256(canonical(full_case)).hexdigest()
    assert sim["case_sha256"] == opt["case_sha256"] == expected
    other = api.post("/v1/simulate", {"history_every": 500}).json()
    assert other["case_sha256"] != expected  # friction 0.15, not 0.2
    assert sim["model_version"] == opt["model_version"] == other["model_version"]
    version, _, short = sim["model_version"].partition("+")
    assert version == api.client.get("/healthz").json()["version"]
    assert len(short) == 12 and int(short, 16) >= 0


def test_a_plan_keeps_the_full_request_and_the_live_answer(api):
    body = {"kind": "optimise", "request": {"case": CASE}, "reference": "case-0001"}
    created = api.post("/v1/plans", body)
    assert created.status_code == 201, created.text
    record = created.json()
    assert created.headers["location"] == f"/v1/plans/{record['id']}"
    # every default filled in: the request validates to itself and names every field
    assert record["request"] == OptimiseRequest.model_validate(body["request"]).model_dump(
        mode="json"
    )
    assert record["request"]["objective"] == "final"
    assert record["request"]["bounds"]["tip_back_max_deg"] == 30.0
    # what the plan answered is what /v1/optimise answers, wall-clock timings aside
    live = api.post("/v1/optimise", {"case": CASE}).json()
    assert canonical(without_timings(record["response"])) == canonical(without_timings(live))
    # and what is stored, and read back, is that answer byte for byte
    read = api.get(f"/v1/plans/{record['id']}")
    assert read.status_code == 200
    assert read.content == created.content
    row = stored_row(api, record["id"])
    assert row.response_json.encode() == canonical(record["response"])
    # the request keeps its key order (it can matter: a sweep's columns follow its vary)
    assert row.request_json == json.dumps(record["request"], separators=(",", ":"))
    assert record["case_sha256"] == record["response"]["case_sha256"]
    assert record["model_version"] == record["response"]["model_version"]
    assert record["reference"] == "case-0001" and record["client"] == OWNER_A
    assert record["requested_at"] <= record["created_at"]


def test_rerun_on_the_same_model_finds_no_difference(api):
    for body in (
        {"kind": "optimise", "request": {}},
        {
            "kind": "simulate",
            "request": {"bends": {"tip_back_deg": 11.5, "toe_in_deg": 9.9}, "history_every": 100},
        },
    ):
        plan = api.post("/v1/plans", body).json()
        report = api.post(f"/v1/plans/{plan['id']}/rerun", {}).json()
        assert report["same_model"] is True
        assert report["differences"] == [] and report["identical"] is True, report
        assert report["exactly_equal"] is True
        assert report["stored"]["response"] == plan["response"]


def _insert_older_plan(api, plan, older, *, kind, version, model_version, fingerprint, case_sha256):
    """Store ``older`` as the answer of a copy of ``plan`` made by another model version."""
    from app.db.ids import new_id, utcnow

    row = Plan(
        id=new_id("pl"),
        client=plan["client"],
        kind=kind,
        reference=None,
        request_json=canonical(plan["request"]).decode(),
        response_json=canonical(older).decode(),
        package_version=version,
        model_version=model_version,
        model_fingerprint=fingerprint,
        case_sha256=case_sha256,
        requested_at=utcnow(),
        created_at=utcnow(),
    )

    def insert(session):
        with session.begin():
            session.add(row)

    api.storage.run(insert)
    return row


def test_rerun_shows_what_changed_against_an_older_answer(api):
    """A plan stored by 'another model' (its answer edited before storing): the rerun
    names the changed field and the fingerprint change."""

    plan = api.post("/v1/plans", {"kind": "optimise", "request": {}}).json()
    older = json.loads(stored_row(api, plan["id"]).response_json)
    older["bends"]["tip_back_deg"] += 0.5
    row = _insert_older_plan(
        api,
        plan,
        older,
        kind="optimise",
        version="0.0.1",
        model_version="0.0.1+000000000000",
        fingerprint="0" * 64,
        case_sha256=plan["case_sha256"],
    )
    report = api.post(f"/v1/plans/{row.id}/rerun", {}).json()
    assert report["same_model"] is False and report["identical"] is False
    paths = [d["path"] for d in report["differences"]]
    assert paths == ["bends.tip_back_deg"], paths
    assert report["differences"][0]["abs_change"] == pytest.approx(0.5)


def test_a_plan_from_before_a_file_move_still_reruns_identical(api):
    """A model whose files moved (another fingerprint in the stored answer's stamps) and whose
    answer gained fields since: the numbers are the same, so the rerun says identical, names
    the added fields and that the model changed."""

    plan = api.post("/v1/plans", {"kind": "simulate", "request": {}}).json()
    older = json.loads(stored_row(api, plan["id"]).response_json)
    older["model_version"] = "0.1.0+1b177b8ed669"
    older["case_sha256"] = "f" * 64
    del older["final"]["tip_tooth_deg"]
    row = _insert_older_plan(
        api,
        plan,
        older,
        kind="simulate",
        version="0.1.0",
        model_version="0.1.0+1b177b8ed669",
        fingerprint="1" * 64,
        case_sha256="f" * 64,
    )
    report = api.post(f"/v1/plans/{row.id}/rerun", {}).json()
    assert report["same_model"] is False and report["identical"] is True, report
    assert [d["path"] for d in report["differences"]] == ["final.tip_tooth_deg"]
    assert report["differences"][0].get("added") is True, report["differences"]
    older["final"]["tip_deg"] += 1e-6  # a real change still shows
    assert [
        d["path"] for d in diff.changed(diff.differences(older, report["rerun"]["response"]))
    ] == ["final.tip_deg"]


def test_plans_are_listed_newest_first_a_page_at_a_time(api):
    reference = f"page-{uuid.uuid4().hex[:8]}"
    made = [
        api.post(
            "/v1/plans",
            {"kind": "simulate", "request": {"history_every": 1500}, "reference": reference},
        ).json()["id"]
        for _ in range(5)
    ]
    seen, cursor, pages = [], None, 0
    while True:
        params = {"reference": reference, "limit": 2}
        if cursor:
            params["cursor"] = cursor
        page = api.get("/v1/plans", **params).json()
        seen += [item["id"] for item in page["items"]]
        pages += 1
        assert all("response" not in item for item in page["items"])
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == made[::-1] and pages == 3
    everything = api.get("/v1/plans", limit=100).json()["items"]
    assert set(made) <= {item["id"] for item in everything}
    bad = api.get("/v1/plans", cursor="not-a-cursor")
    assert bad.status_code == 422 and bad.json()["details"][0]["field"] == "query.cursor"


def test_bad_plans_are_named_422s(api):
    r = api.post("/v1/plans", {"kind": "optimise", "request": {"objective": "bogus"}})
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "request.objective"
    r = api.post("/v1/plans", {"kind": "simulate", "request": {"case": {"steps": 10**7}}})
    assert r.status_code == 422
    assert r.json()["details"][0]["field"].startswith("request.case.steps")
    r = api.post("/v1/plans", {"kind": "optimise", "request": {}, "reference": "has space"})
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "reference"
    r = api.post("/v1/plans", {"kind": "fit", "request": {}})
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "kind"
    # the route's own rules beyond the schema name their fields under request. as well
    scenarios = [{"mechanics": {"friction_coefficient": 0.1}}] * (
        api.client.app.state.settings.max_scenarios + 1
    )
    r = api.post(
        "/v1/plans",
        {"kind": "optimise", "request": {"objective": "robust", "scenarios": scenarios}},
    )
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "request.scenarios"
    assert r.json()["message"].startswith("request.scenarios: ")
    r = api.post(
        "/v1/plans",
        {
            "kind": "optimise",
            "request": {"objective": "robust", "scenarios": [{"loop": {"diameter_mm": 11.0}}]},
        },
    )
    assert r.status_code == 422
    assert r.json()["details"][0]["field"].startswith("request.scenarios.0.loop")
    from app.schemas import CALIBRATE_EXAMPLES

    twice = dict(next(iter(CALIBRATE_EXAMPLES.values()))["value"])
    twice["fit"] = ["friction_coefficient", "friction_coefficient"]
    r = api.post("/v1/plans", {"kind": "calibrate", "request": twice})
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "request.fit.1"
    assert r.json()["details"][0]["rule"] == "unique_parameters"
    assert api.get("/v1/plans/pl_000000000000000000000000").status_code == 404


def test_a_kind_without_its_job_is_a_clear_422(api):
    from app.errors import ServiceError
    from app.services.kinds import KINDS, resolve

    jobs = {"optimise": None, "simulate": None}
    missing = [k for k in KINDS if k not in jobs]
    for kind in missing:
        with pytest.raises(ServiceError) as info:
            resolve(kind, jobs)
        assert info.value.code == "kind_unavailable" and kind in info.value.message
        assert "optimise, simulate" in info.value.message


def test_an_idempotency_key_returns_the_first_plan(api):
    key = f"retry-{uuid.uuid4().hex}"
    body = {"kind": "simulate", "request": {"history_every": 1500}}
    first = api.post("/v1/plans", body, **{"Idempotency-Key": key})
    again = api.post("/v1/plans", body, **{"Idempotency-Key": key})
    assert (first.status_code, again.status_code) == (201, 200)
    assert again.content == first.content
    other = api.post("/v1/plans", {**body, "reference": "x"}, **{"Idempotency-Key": key})
    assert other.status_code == 409 and other.json()["error"] == "idempotency_conflict"


def test_an_idempotency_key_older_than_its_lifetime_starts_afresh(api):
    from datetime import timedelta

    from app.db.models import IdempotencyKey

    key = f"old-{uuid.uuid4().hex}"
    body = {"kind": "simulate", "request": {"history_every": 1500}}
    first = api.post("/v1/plans", body, **{"Idempotency-Key": key}).json()
    hours = api.client.app.state.settings.idempotency_ttl_h

    def age(session, by_hours: float) -> None:
        with session.begin():
            row = session.get(IdempotencyKey, (OWNER_A, "plans", key))
            row.created_at = row.created_at - timedelta(hours=by_hours)

    api.storage.run(lambda s: age(s, 0.9 * hours))  # still within its lifetime: the first
    other = api.post("/v1/plans", {**body, "reference": "x"}, **{"Idempotency-Key": key})
    assert other.status_code == 409
    api.storage.run(lambda s: age(s, 0.2 * hours))  # now 1.1 lifetimes old: a new key
    fresh = api.post("/v1/plans", {**body, "reference": "x"}, **{"Idempotency-Key": key})
    assert fresh.status_code == 201 and fresh.json()["id"] != first["id"]
    assert fresh.json()["reference"] == "x"
    again = api.post("/v1/plans", {**body, "reference": "x"}, **{"Idempotency-Key": key})
    assert again.status_code == 200 and again.json()["id"] == fresh.json()["id"]
    assert api.get(f"/v1/plans/{first['id']}").status_code == 200  # the old plan stays


def test_fifty_concurrent_retries_with_ten_keys_make_ten_plans(api):
    reference = f"burst-{uuid.uuid4().hex[:8]}"
    keys = [f"{reference}-{i}" for i in range(10)]
    body = {"kind": "optimise", "request": {}, "reference": reference}

    def post(i: int):
        r = api.post("/v1/plans", body, **{"Idempotency-Key": keys[i % 10]})
        return keys[i % 10], r.status_code, r.json().get("id")

    with ThreadPoolExecutor(max_workers=50) as threads:
        results = list(threads.map(post, range(50)))
    assert sorted(status for _, status, _ in results) == [200] * 40 + [201] * 10, results
    ids_per_key = {key: {pid for k, _, pid in results if k == key} for key in keys}
    assert all(len(ids) == 1 for ids in ids_per_key.values()), ids_per_key
    count = api.storage.run(
        lambda s: s.scalar(
            select(func.count()).select_from(Plan).where(Plan.reference == reference)
        )
    )
    assert count == 10


def test_the_database_refuses_to_change_a_plan(api):
    plan = api.post("/v1/plans", {"kind": "simulate", "request": {"history_every": 1500}}).json()

    def tamper(session):
        with session.begin():
            session.execute(
                text("UPDATE plans SET response_json = '{}' WHERE id = :id"), {"id": plan["id"]}
            )

    with pytest.raises(Exception, match="immutable"):
        api.storage.run(tamper)
    assert api.get(f"/v1/plans/{plan['id']}").json() == plan


def test_a_map_plan_keeps_the_live_map(api):
    request = {
        "grid": {
            "tip_back_deg": {"start": 0, "stop": 20, "step": 5},
            "toe_in_deg": {"start": 0, "stop": 10, "step": 5},
        }
    }
    live = api.post("/v1/map", request)
    assert live.status_code == 200, live.text
    plan = api.post("/v1/plans", {"kind": "map", "request": request})
    assert plan.status_code == 201, plan.text
    stored = plan.json()["response"]
    assert canonical(without_timings(stored)) == canonical(without_timings(live.json()))
    assert api.post(f"/v1/plans/{plan.json()['id']}/rerun", {}).json()["identical"] is True


def test_a_sweep_plan_keeps_the_live_table(api):
    request = {
        "vary": {"mechanics.friction_coefficient": [0.1, 0.3]},
        "bends": {"tip_back_deg": 10.0},
    }
    live = api.post("/v1/sweep", request)
    assert live.status_code == 200, live.text
    plan = api.post("/v1/plans", {"kind": "sweep", "request": request})
    assert plan.status_code == 201, plan.text
    assert canonical(plan.json()["response"]) == canonical(live.json())
    assert plan.json()["request"]["vary"] == request["vary"]
    # two varied fields, the second sorting before the first: their order is kept, and so
    # are the columns and rows of a rerun
    request["vary"] = {"mechanics.friction_coefficient": [0.1, 0.3], "bends.toe_in_deg": [2, 4]}
    plan = api.post("/v1/plans", {"kind": "sweep", "request": request}).json()
    assert list(plan["request"]["vary"]) == list(request["vary"])
    assert plan["response"]["columns"][1:3] == list(request["vary"])
    report = api.post(f"/v1/plans/{plan['id']}/rerun", {}).json()
    assert report["identical"] is True and report["exactly_equal"] is True


def test_a_calibration_plan_keeps_the_live_fit(api):
    from app.schemas import CALIBRATE_EXAMPLES

    request = next(iter(CALIBRATE_EXAMPLES.values()))["value"]
    live = api.post("/v1/calibrate", request)
    assert live.status_code == 200, live.text
    plan = api.post("/v1/plans", {"kind": "calibrate", "request": request})
    assert plan.status_code == 201, plan.text
    stored = plan.json()["response"]
    # IPOPT stops within its tolerance: a second fit, in another worker, may differ in the
    # last bits; the plan holds it if it passes the rerun's own test of "identical"
    assert stored["solver"]["status"] == live.json()["solver"]["status"] == "converged"
    assert diff.differences(stored, live.json()) == []
    bad = api.post("/v1/plans", {"kind": "calibrate", "request": {**request, "observations": []}})
    assert bad.status_code == 422 and bad.json()["details"][0]["field"].startswith("request")
