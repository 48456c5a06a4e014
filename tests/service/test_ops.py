"""Operations: /healthz, /readyz, /metrics, request ids, one JSON log line per request,
no stack trace to clients, every setting documented, the Docker image's shape."""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

from fastapi.testclient import TestClient

from app import metrics
from app.logs import JsonFormatter
from app.main import create_app
from app.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _sample(text: str, name: str, **labels: str) -> float | None:
    """The value of one Prometheus sample, or None."""
    for line in text.splitlines():
        if not line.startswith(name + "{") and not line.startswith(name + " "):
            continue
        if all(f'{k}="{v}"' in line for k, v in labels.items()):
            return float(line.rsplit(" ", 1)[1])
    return None


def test_healthz_is_alive_without_workers():
    r = TestClient(create_app()).get("/healthz")
    assert r.status_code == 200 and r.json()["status"] == "ok"


def test_readyz_is_503_until_workers_are_up():
    r = TestClient(create_app()).get("/readyz")  # no lifespan: no pool
    assert r.status_code == 503
    assert r.json()["error"] == "not_ready" and r.headers["retry-after"]


def test_readyz_reports_the_pool(ready_client):
    body = ready_client.get("/readyz").json()
    assert body["status"] == "ready"
    assert body["idle"] + body["busy"] >= 1 and body["processes"] >= 1


def test_metrics_count_requests_per_route_and_status(ready_client):
    """Each request adds exactly one to its (route, status) counters: compared before and
    after, since earlier tests of the session may have filled them."""
    counted = {
        ("loopbend_http_requests_total", "/v1/beam", "200"): 1,
        ("loopbend_http_requests_total", "/v1/beam", "422"): 1,
        ("loopbend_http_requests_total", "<unmatched>", "404"): 1,
        ("loopbend_http_request_duration_seconds_count", "/v1/beam", "200"): 1,
    }

    def samples(text: str) -> dict:
        return {key: _sample(text, key[0], route=key[1], status=key[2]) or 0.0 for key in counted}

    before = samples(ready_client.get("/metrics").text)
    ready_client.post("/v1/beam", json={})
    ready_client.post("/v1/beam", json={"case": {"wire": {"height_in": 1}}})
    ready_client.get("/v1/does-not-exist")
    r = ready_client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    text = r.text
    after = samples(text)
    assert {k: after[k] - before[k] for k in counted} == counted
    assert _sample(text, "loopbend_pool_ready") == 1.0
    assert _sample(text, "loopbend_pool_workers", state="idle") is not None
    assert _sample(text, "process_resident_memory_bytes") > 0


def test_metrics_record_solver_outcomes_and_iterations(ready_client):
    before = _sample(ready_client.get("/metrics").text, "loopbend_solver_iterations_count") or 0.0
    r = ready_client.post("/v1/optimise", json={})
    assert r.status_code == 200, r.text
    status = r.json()["solver"]["status"]
    text = ready_client.get("/metrics").text
    assert _sample(text, "loopbend_solver_iterations_count") == before + 1
    assert _sample(text, "loopbend_solver_runs_total", status=status) >= 1
    assert _sample(text, "loopbend_jobs_total", job="optimise", outcome="ok") >= 1
    assert _sample(text, "loopbend_job_duration_seconds_count", job="optimise") >= 1


def test_timeouts_and_rejections_are_counted():
    metrics.observe_timeout("simulate")
    metrics.observe_rejection("busy")
    metrics.observe_solver("max_iterations", 3000)
    text = metrics.render()[0].decode()
    assert _sample(text, "loopbend_timeouts_total", job="simulate") >= 1
    assert _sample(text, "loopbend_pool_rejections_total", reason="busy") >= 1
    assert _sample(text, "loopbend_solver_runs_total", status="max_iterations") >= 1


def test_request_id_is_echoed_or_generated(client):
    assert (
        client.get("/healthz", headers={"X-Request-ID": "abc-123"}).headers["x-request-id"]
        == "abc-123"
    )
    generated = client.get("/healthz", headers={"X-Request-ID": "bad id!" * 30})
    assert re.fullmatch(r"[0-9a-f]{32}", generated.headers["x-request-id"])
    assert re.fullmatch(r"[0-9a-f]{32}", client.get("/healthz").headers["x-request-id"])


def test_one_structured_log_line_per_request(client, caplog):
    with caplog.at_level(logging.INFO, logger="loopbend.access"):
        client.post("/v1/beam", json={}, headers={"X-Request-ID": "trace-me"})
    lines = [r for r in caplog.records if r.name == "loopbend.access"]
    assert len(lines) == 1
    entry = json.loads(JsonFormatter().format(lines[0]))
    assert entry["request_id"] == "trace-me"
    assert (entry["method"], entry["route"], entry["status"]) == ("POST", "/v1/beam", 200)
    assert isinstance(entry["duration_ms"], float) and entry["duration_ms"] >= 0
    assert "\n" not in JsonFormatter().format(lines[0])


def test_no_stack_trace_reaches_the_client(caplog):
    app = create_app()

    @app.get("/v1/explode", include_in_schema=False)
    def explode() -> dict:
        raise RuntimeError("secret internals /etc/passwd")

    with caplog.at_level(logging.ERROR, logger="loopbend"):
        r = TestClient(app, raise_server_exceptions=False).get(
            "/v1/explode", headers={"X-Request-ID": "boom-1"}
        )
    assert r.status_code == 500
    assert r.json() == {
        "error": "internal_error",
        "message": "internal error; the request was logged",
        "details": [],
    }
    assert "secret" not in r.text and "Traceback" not in r.text
    assert r.headers["x-request-id"] == "boom-1"
    logged = [rec for rec in caplog.records if rec.exc_info]
    assert logged and "secret internals" in JsonFormatter().format(logged[0])
    assert json.loads(JsonFormatter().format(logged[0]))["request_id"] == "boom-1"


def test_every_setting_is_documented_in_operations():
    text = (ROOT / "docs" / "OPERATIONS.md").read_text()
    section = text.split("## Configuration", 1)[1].split("\n## ", 1)[0]
    for name in Settings.model_fields:
        assert f"LOOPBEND_{name.upper()}" in section, name


def test_the_docker_image_is_multi_stage_non_root_with_a_healthcheck():
    text = (ROOT / "Dockerfile").read_text()
    assert len(re.findall(r"^FROM ", text, re.M)) >= 2
    user = re.findall(r"^USER (\S+)", text, re.M)
    assert user and user[-1] not in ("root", "0")
    assert re.search(r"^HEALTHCHECK .*", text, re.M) and "/healthz" in text
    assert "LOOPBEND_SOLVER_PROCESSES" in text and "LOOPBEND_WORKERS" in text
