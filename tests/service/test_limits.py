"""Limits over HTTP: steps, history rows, body size, in-flight bound, wall-clock limit."""

from __future__ import annotations

import asyncio
import time

import httpx
import pytest
from fastapi import Request

from app import limits
from app.errors import ServiceError
from app.main import create_app
from app.services.jobs import JOBS
from app.settings import Settings
from tests.service.fakes import FAKE_JOBS

SMALL = Settings(
    max_steps=20_000,
    max_history_rows=50,
    max_body_bytes=4096,
    solver_processes=2,
    request_timeout_s=0.5,
    max_inflight=2,
    retry_after_s=2,
)


# ----------------------------------------------------------------------------- the checks


def test_check_steps_names_the_field_and_the_limit():
    assert limits.check_steps(20_000, Settings()) == 20_000
    with pytest.raises(ServiceError) as info:
        limits.check_steps(20_001, Settings())
    err = info.value
    assert (err.status, err.code) == (422, "limit_exceeded")
    assert err.details == [
        {
            "field": "case.steps",
            "rule": "max_steps",
            "message": "20001 steps is above the limit of 20000 steps (LOOPBEND_MAX_STEPS)",
        }
    ]
    assert err.message.startswith("case.steps: ")


def test_check_history_counts_rows_and_suggests_the_smallest_accepted_stride():
    s = Settings()
    assert limits.history_rows(1500, 100) == 16  # 0, 100, ..., 1500
    assert limits.history_rows(1550, 100) == 17  # ... and the last step
    assert limits.check_history(20_000, None, s) == 0
    assert limits.check_history(9_999, 1, s) == 10_000
    with pytest.raises(ServiceError) as info:
        limits.check_history(20_000, 1, s)
    detail = info.value.details[0]
    assert (detail["field"], detail["rule"]) == ("history_every", "max_history_rows")
    assert "20001 history rows" in detail["message"] and "10000" in detail["message"]
    assert "history_every >= 3" in detail["message"]
    assert limits.check_history(20_000, 3, s) <= 10_000  # the suggestion is accepted


@pytest.mark.parametrize("route", ["/v1/simulate", "/v1/simulate/plot", "/v1/optimise"])
def test_the_serving_apps_settings_apply(route):
    from fastapi.testclient import TestClient

    client = TestClient(create_app(Settings(max_steps=10)))  # no lifespan: no pool at all
    r = client.post(route, json={"case": {"steps": 20}})
    assert r.status_code == 422, r.text  # the limit is checked before the pool is asked for
    assert r.json()["details"][0] == {
        "field": "case.steps",
        "rule": "max_steps",
        "message": "20 steps is above the limit of 10 steps (LOOPBEND_MAX_STEPS)",
    }
    r = client.post(route, json={"case": {"steps": 10}})
    assert (r.status_code, r.json()["error"]) == (503, "unavailable")  # within it: to the pool


# ----------------------------------------------------------------------------- over HTTP


class Service:
    """An app with its lifespan up on a private event loop, and an HTTP client for it."""

    def __init__(self, settings: Settings) -> None:
        self.app = create_app(settings, jobs={**JOBS, **FAKE_JOBS})
        for job in ("sleep", "spin"):
            self._route(job)
        self.loop = asyncio.new_event_loop()
        self._lifespan = self.app.router.lifespan_context(self.app)
        self.loop.run_until_complete(self._lifespan.__aenter__())
        transport = httpx.ASGITransport(app=self.app)
        self.client = httpx.AsyncClient(transport=transport, base_url="http://test")

    def _route(self, job: str) -> None:
        async def handler(request: Request) -> dict:
            return await request.app.state.pool.run(job, await request.json())

        self.app.add_api_route(
            f"/v1/test-{job}", handler, methods=["POST"], include_in_schema=False
        )

    def run(self, scenario):
        """Run ``scenario(client)`` once every worker is up."""

        async def main():
            assert await self.app.state.pool.wait_ready(300), self.app.state.pool.stats()
            return await scenario(self.client)

        return self.loop.run_until_complete(main())

    def close(self) -> None:
        self.loop.run_until_complete(self.client.aclose())
        self.loop.run_until_complete(self._lifespan.__aexit__(None, None, None))
        self.loop.close()


@pytest.fixture(scope="module")
def service():
    service = Service(SMALL)
    yield service
    service.close()


def test_steps_above_the_limit_answer_422_naming_case_steps(service):
    async def scenario(client):
        return await client.post("/v1/simulate", json={"case": {"steps": 20_001}})

    r = service.run(scenario)
    assert r.status_code == 422
    body = r.json()
    assert body["error"] == "limit_exceeded"
    assert body["details"][0]["field"] == "case.steps" and "20000 steps" in body["message"]


def test_history_rows_stay_within_the_limit(service):
    async def scenario(client):
        too_many = await client.post(
            "/v1/simulate", json={"case": {"steps": 300}, "history_every": 6}
        )
        fits = await client.post("/v1/simulate", json={"case": {"steps": 300}, "history_every": 7})
        return too_many, fits

    too_many, fits = service.run(scenario)
    assert too_many.status_code == 422
    assert too_many.json()["details"][0]["field"] == "history_every"
    assert "51 history rows" in too_many.json()["message"]
    assert fits.status_code == 200, fits.text
    rows = fits.json()["history"]
    assert len(rows) <= 50
    assert len(rows) <= limits.history_rows(300, 7)  # the count is an upper bound


def test_body_over_the_limit_is_413_with_or_without_content_length(service):
    big = b'{"case": {}, "pad": "' + b"x" * 5000 + b'"}'

    async def chunks():
        for i in range(0, len(big), 1000):
            yield big[i : i + 1000]

    async def scenario(client):
        sized = await client.post(
            "/v1/beam", content=big, headers={"content-type": "application/json"}
        )
        chunked = await client.post(
            "/v1/beam", content=chunks(), headers={"content-type": "application/json"}
        )
        small = await client.post("/v1/beam", json={})
        return sized, chunked, small

    sized, chunked, small = service.run(scenario)
    assert "content-length" not in chunked.request.headers
    for r in (sized, chunked):
        assert r.status_code == 413
        body = r.json()
        assert body["error"] == "payload_too_large"
        assert "4096 bytes" in body["message"]
        assert body["details"][0]["field"] == "body"
    assert small.status_code == 200


def test_in_flight_bound_answers_503_with_retry_after(service):
    async def scenario(client):
        slow = [
            asyncio.create_task(client.post("/v1/test-sleep", json={"s": 0.3})) for _ in range(2)
        ]
        await asyncio.sleep(0.1)
        refused = await client.post("/v1/test-sleep", json={"s": 0.0})
        done = await asyncio.gather(*slow)
        after = await client.post("/v1/test-sleep", json={"s": 0.0})
        return refused, done, after

    refused, done, after = service.run(scenario)
    assert refused.status_code == 503
    assert refused.headers["retry-after"] == "2"
    assert refused.json()["error"] == "busy"
    assert [r.status_code for r in done] == [200, 200]
    assert after.status_code == 200


@pytest.mark.slow  # waits out request time limits
@pytest.mark.parametrize(
    "route,body",
    [
        ("/v1/test-spin", {"s": 60}),  # a stuck numerical loop
        # slow for a real reason: IPOPT through a 20000-step rollout, its solver built first
        ("/v1/optimise", {"case": {"steps": 20_000}}),
    ],
    ids=["stuck-job", "optimise-20000-steps"],
)
def test_a_request_past_its_limit_answers_504_and_the_next_one_succeeds(service, route, body):
    async def scenario(client):
        restarts = service.app.state.pool.restarts
        started = time.monotonic()
        slow = await client.post(route, json=body)
        elapsed = time.monotonic() - started
        after = await client.post("/v1/simulate", json={"history_every": 100})
        return slow, elapsed, after, service.app.state.pool.restarts - restarts

    slow, elapsed, after, restarts = service.run(scenario)
    assert slow.status_code == 504, slow.text
    assert slow.json()["error"] == "timeout" and "0.5 s" in slow.json()["message"]
    assert elapsed < SMALL.request_timeout_s + 1.0, elapsed
    assert after.status_code == 200, after.text
    assert restarts == 1
    print(f"{route}: 504 after {elapsed:.3f} s (limit {SMALL.request_timeout_s} s)")
