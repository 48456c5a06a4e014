"""Property-based run of every documented operation against the app, in process.

Schemathesis reads the app's own OpenAPI document and generates valid and invalid
requests for every operation there is (whatever routes exist when it runs). Every
response must be free of 5xx, have a documented status code and content type, and match
its documented schema (the error shape included). The run sends at least 300 requests;
an operation that is slow per request stops after about 12 s of requests.

Left out: ``positive_data_acceptance`` expects a 2xx for any schema-valid body, but the
case has cross-field rules a JSON Schema cannot state (the wire must fit the slot, the
loop must lie inside the span), which answer a documented 422.
"""

from __future__ import annotations

import time
from collections import Counter

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import load_all_checks
from schemathesis.python import asgi

from app.main import create_app
from app.settings import Settings

MIN_REQUESTS = 300
EXAMPLES_PER_OPERATION = 60
BUDGET_PER_OPERATION_S = 12.0
SENT: Counter[str] = Counter()
SPENT: Counter[str] = Counter()

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    # its database in a temporary directory, never the repository's ./data
    app = create_app(
        Settings(
            solver_processes=2,
            request_timeout_s=30.0,
            max_inflight=64,
            data_dir=tmp_path_factory.mktemp("schemathesis-data"),
        )
    )
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)  # starts the lifespan
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        pool = app.state.pool
        if pool is not None and pool.stats()["idle"] == pool.processes:
            break
        time.sleep(0.05)
    assert app.state.pool.ready, "solver workers did not start"
    yield schema
    asgi.shutdown_lifespans()


schema = schemathesis.pytest.from_fixture("api_schema")


@pytest.fixture(autouse=True)
def _node_id_for_lazy_schemas(request):
    """The lazy loader reads ``item._nodeid``, which pytest 9 no longer keeps."""
    if not hasattr(request.node, "_nodeid"):
        request.node._nodeid = request.node.nodeid


def _without_kind(body: object) -> bool:
    """True when a bends or grid object of ``body`` has no ``kind``: the published schema
    requires it, the server still tells such a body by its keys (docs/API.md)."""
    if not isinstance(body, dict):
        return False
    objects = [body.get("bends"), body.get("grid")]
    objects += [o.get("bends") for o in body.get("observations") or [] if isinstance(o, dict)]
    return any(isinstance(o, dict) and "kind" not in o for o in objects)


def _excluded_checks(body: object = None) -> list:
    load_all_checks()
    from schemathesis.specs.openapi.checks import (
        negative_data_rejection,
        positive_data_acceptance,
    )

    excluded = [positive_data_acceptance]
    if _without_kind(body):  # accepted on purpose: every body valid before kind stays valid
        excluded.append(negative_data_rejection)
    return excluded


@schema.parametrize()
@settings(
    max_examples=EXAMPLES_PER_OPERATION,
    deadline=None,
    derandomize=True,
    suppress_health_check=list(HealthCheck),
    database=None,
)
def test_every_operation_holds_its_contract(case):
    label = f"{case.method} {case.operation.path}"
    # an operation that is slow per request (a rendered plot, say) stops at its time budget
    if SPENT[case.operation.label] >= BUDGET_PER_OPERATION_S:
        return
    SENT[label] += 1
    started = time.perf_counter()
    try:
        case.call_and_validate(excluded_checks=_excluded_checks(case.body))
    finally:
        SPENT[case.operation.label] += time.perf_counter() - started


def test_enough_requests_across_all_routes(api_schema):
    operations = {
        f"{op.method.upper()} {op.path}"
        for op in (result.ok() for result in api_schema.get_all_operations())
    }
    if not SENT:
        pytest.fail("the property-based test did not run before this one")
    assert set(SENT) >= operations, sorted(operations - set(SENT))
    assert sum(SENT.values()) >= MIN_REQUESTS, SENT
    print(f"schemathesis sent {sum(SENT.values())} requests: {dict(SENT)}")
    print("seconds per operation:", {k: round(v, 1) for k, v in SPENT.items() if v > 0.5})
