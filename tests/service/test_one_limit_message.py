"""One limit, one message: the step bound the schema shows is the configured one, and every
step count above it answers the same error; an empty body says what to send instead."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.cli import main
from app.main import create_app
from app.settings import Settings


def _details(response) -> list[tuple[str, str]]:
    return [(d["field"], d["rule"]) for d in response.json()["details"]]


@pytest.fixture(scope="module")
def bare():
    """The app without its solver pool: every request here is refused before solver work."""
    return TestClient(create_app(Settings()), raise_server_exceptions=False)


def test_step_limit_is_the_configured_one_in_schema_and_answer():
    app = create_app(Settings(max_steps=500))
    steps = app.openapi()["components"]["schemas"]["Case"]["properties"]["steps"]
    assert steps["maximum"] == 500
    c = TestClient(app, raise_server_exceptions=False)
    for route in ("/v1/simulate", "/v1/optimise", "/v1/beam", "/v1/loop", "/v1/simulate/plot"):
        for n in (501, 999_999, 100_000_000):
            r = c.post(route, json={"case": {"steps": n}})
            assert r.status_code == 422, (route, n)
            body = r.json()
            assert (body["error"], _details(r)) == ("limit_exceeded", [("case.steps", "max_steps")])
            assert f"{n} steps is above the limit of 500 steps" in body["message"]


def test_the_committed_schema_shows_the_default_limit(bare):
    steps = bare.app.openapi()["components"]["schemas"]["Case"]["properties"]["steps"]
    assert steps["maximum"] == Settings().max_steps == 20_000


def test_the_command_line_has_the_same_limit(capsys):
    assert main(["simulate", "--steps", "100000000"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == (
        "error: case.steps: 100000000 steps is above the limit of 20000 steps (LOOPBEND_MAX_STEPS)"
    )


@pytest.mark.parametrize(
    "route", ["/v1/beam", "/v1/simulate", "/v1/loop", "/v1/optimise", "/v1/simulate/plot"]
)
@pytest.mark.parametrize("content", [b"", b"null"])
def test_an_empty_body_says_send_braces(bare, route, content):
    r = bare.post(route, content=content, headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert "send {} for the paper's case" in r.json()["message"]
    assert _details(r) == [("body", "missing")]
