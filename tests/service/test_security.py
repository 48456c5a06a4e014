"""Optional API key on /v1 (constant-time compare), open health and docs, CORS allow-list."""

from __future__ import annotations

import hmac

import pytest
from fastapi.testclient import TestClient

from app import security
from app.main import create_app
from app.settings import Settings

KEY = "s3cret-key"
ORIGIN = "https://planner.clinic.example"


def _client(**settings) -> TestClient:
    # no lifespan: these checks all happen before any solver work
    return TestClient(create_app(Settings(**settings)), raise_server_exceptions=False)


@pytest.fixture(scope="module")
def keyed():
    return _client(api_key=KEY)


@pytest.mark.parametrize("path", ["/v1/beam", "/v1/simulate", "/v1/optimise", "/v1/loop"])
def test_every_v1_post_needs_the_key(keyed, path):
    assert keyed.post(path, json={}).status_code == 401
    assert keyed.post(path, json={}, headers={"Authorization": "Bearer nope"}).status_code == 401


def test_v1_get_needs_the_key_too(keyed):
    assert keyed.get("/v1/cases/default").status_code == 401
    r = keyed.get("/v1/cases/default", headers={"Authorization": f"Bearer {KEY}"})
    assert r.status_code == 200


def test_the_scheme_is_case_insensitive_and_the_key_exact(keyed):
    ok = keyed.post("/v1/beam", json={}, headers={"Authorization": f"bearer {KEY}"})
    assert ok.status_code == 200
    for wrong in (KEY.upper(), KEY + " x", KEY[:-1], "", f"{KEY}x"):
        r = keyed.post("/v1/beam", json={}, headers={"Authorization": f"Bearer {wrong}"})
        assert r.status_code == 401, wrong


def test_unauthorised_requests_are_refused_before_the_body_is_read(keyed):
    r = keyed.post("/v1/beam", content="{not json", headers={"content-type": "application/json"})
    assert r.status_code == 401  # not 400: nothing is parsed for a stranger


@pytest.mark.parametrize(
    "path", ["/healthz", "/readyz", "/metrics", "/docs", "/redoc", "/openapi.json"]
)
def test_health_metrics_and_docs_stay_open(keyed, path):
    assert keyed.get(path).status_code != 401


def test_without_a_key_nothing_is_checked():
    assert _client().post("/v1/beam", json={}).status_code == 200
    assert _client(api_key="  ").post("/v1/beam", json={}).status_code == 200  # blank = unset


def test_the_comparison_is_constant_time(monkeypatch):
    calls = []
    real = hmac.compare_digest

    def spy(a, b):
        calls.append((len(a), len(b)))
        return real(a, b)

    monkeypatch.setattr(security.hmac, "compare_digest", spy)
    assert security.key_matches(KEY, KEY)
    assert not security.key_matches("x", KEY)
    # digests of equal length are compared, whatever the lengths of the keys
    assert calls == [(32, 32), (32, 32)]


def test_the_key_comes_from_the_environment_and_is_never_printed(monkeypatch):
    monkeypatch.setenv("LOOPBEND_API_KEY", KEY)
    settings = Settings()
    assert settings.api_key is not None and settings.api_key.get_secret_value() == KEY
    assert KEY not in repr(settings) and KEY not in str(settings.model_dump())


def test_cors_is_off_by_default():
    r = _client().get("/healthz", headers={"Origin": ORIGIN})
    assert "access-control-allow-origin" not in r.headers
    pre = _client().options(
        "/v1/beam", headers={"Origin": ORIGIN, "Access-Control-Request-Method": "POST"}
    )
    assert "access-control-allow-origin" not in pre.headers


def test_cors_answers_only_listed_origins(monkeypatch):
    monkeypatch.setenv("LOOPBEND_CORS_ORIGINS", f'["{ORIGIN}"]')
    monkeypatch.setenv("LOOPBEND_API_KEY", KEY)
    client = TestClient(create_app(Settings()))
    r = client.post(
        "/v1/beam", json={}, headers={"Origin": ORIGIN, "Authorization": f"Bearer {KEY}"}
    )
    assert r.status_code == 200
    assert r.headers["access-control-allow-origin"] == ORIGIN
    assert "x-request-id" in r.headers["access-control-expose-headers"].lower()
    # a browser's preflight carries no key; it is answered by CORS, not refused with 401
    pre = client.options(
        "/v1/beam",
        headers={
            "Origin": ORIGIN,
            "Access-Control-Request-Method": "POST",
            "Access-Control-Request-Headers": "authorization,content-type",
        },
    )
    assert pre.status_code == 200
    assert "authorization" in pre.headers["access-control-allow-headers"].lower()
    # a 401 still carries the CORS header, so the page can read the error
    denied = client.post("/v1/beam", json={}, headers={"Origin": ORIGIN})
    assert denied.status_code == 401
    assert denied.headers["access-control-allow-origin"] == ORIGIN
    other = client.get("/healthz", headers={"Origin": "https://elsewhere.example"})
    assert "access-control-allow-origin" not in other.headers
