"""Ids and filters with a NUL byte, and list cursors this service never made, answer 404 or
422 on both backends (PostgreSQL refuses NUL in text; a forged cursor must not reach the
database). The inputs are the ones that gave 500 before."""

from __future__ import annotations

import base64
import json

import pytest

from tests.service.conftest import AS_A


def forged(value: object) -> str:
    """A cursor as the service encodes one (base64url JSON, no padding) holding ``value``."""
    raw = json.dumps(value, separators=(",", ":")).encode()
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


NUL_IDS = [
    ("GET", "/v1/plans/pl_%00"),
    ("GET", "/v1/jobs/jb_%00abc"),
    ("DELETE", "/v1/jobs/%00"),
    ("POST", "/v1/plans/%00/rerun"),
]
BAD_QUERIES = [
    ("/v1/plans", "reference=a%00b", "query.reference"),
    ("/v1/jobs", "kind=a%00", "query.kind"),
    ("/v1/plans", "cursor=WzEsMl0", "query.cursor"),  # [1,2]
    ("/v1/jobs", "cursor=WzEsMl0", "query.cursor"),
    (
        "/v1/plans",
        "cursor=" + forged(["9999-12-31T23:59:59.999999-23:59", "pl_" + "0" * 24]),
        "query.cursor",
    ),
    (
        "/v1/jobs",
        "cursor=" + forged(["0001-01-01T00:00:00+23:59", "jb_" + "0" * 24]),
        "query.cursor",
    ),
    ("/v1/plans", "cursor=" + forged(["2026-01-01T00:00:00Z", "pl_\u0000"]), "query.cursor"),
    ("/v1/jobs", "cursor=" + forged(["2026-01-01T00:00:00Z", 7]), "query.cursor"),
]


@pytest.mark.parametrize(("method", "path"), NUL_IDS)
def test_an_id_with_a_nul_byte_is_not_found(api, method, path):
    body = {} if method == "POST" else None
    r = api.client.request(method, path, headers=AS_A, json=body)
    assert r.status_code == 404, (api.backend, r.text)
    assert r.json()["error"] == "not_found"


@pytest.mark.parametrize(("path", "query", "field"), BAD_QUERIES)
def test_a_nul_filter_or_forged_cursor_is_a_422_naming_the_field(api, path, query, field):
    r = api.client.get(f"{path}?{query}", headers=AS_A)
    assert r.status_code == 422, (api.backend, r.text)
    assert [d["field"] for d in r.json()["details"]] == [field], r.json()


def test_a_cursor_the_list_made_still_works(api):
    for _ in range(3):
        assert api.post("/v1/jobs", {"kind": "simulate", "request": {}}).status_code == 202
    first = api.get("/v1/jobs", limit=1).json()
    assert first["next_cursor"] is not None
    second = api.get("/v1/jobs", limit=1, cursor=first["next_cursor"])
    assert second.status_code == 200
    assert second.json()["items"][0]["id"] != first["items"][0]["id"]
