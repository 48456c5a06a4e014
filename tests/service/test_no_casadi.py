"""The HTTP process never loads CasADi; the solver workers do.

Each check runs in a fresh interpreter (this test process has long since loaded CasADi):
importing ``app.main``, every router and every schema module, the route dependencies and the
registry, building the app and its OpenAPI document, and the checks a route runs before it
hands a body to a worker (every kind's limits on its examples, the optimise answer checks),
must leave ``casadi`` out of ``sys.modules``. The second check shows the first can see
CasADi: what a worker runs (the job table and the solver functions its warm-up builds)
loads it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

HTTP_PROCESS = """
import importlib, json, pkgutil, sys
import app.main, app.deps, app.registry, app.routers, app.schemas
imported = ["app.main", "app.deps", "app.registry"]
for package in (app.routers, app.schemas):
    for info in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
        importlib.import_module(info.name)
        imported.append(info.name)
from app.main import create_app
from app.settings import Settings
built = create_app(Settings(), warm_up=None)
paths = len(built.openapi()["paths"])
# what a route checks before handing the body to a worker: every kind's limits on its
# examples, and the answer checks of /v1/optimise
from app import limits, registry
from app.services import answer_checks
checked = 0
for kind in registry.REGISTRY:
    examples = [e["value"] for e in kind.openapi_examples().values()]
    if kind.name == "optimise":
        examples.append({"uncertainty": {"friction_coefficient": {"low": 0.1, "high": 0.3}}})
    for example in examples:
        body = kind.request_model().model_validate(example)
        limits.check_body(kind.name, body, Settings())
        if kind.name == "optimise":
            answer_checks.check_request(body)
        checked += 1
print(json.dumps({"casadi": "casadi" in sys.modules, "imported": imported, "paths": paths,
                  "checked": checked}))
"""

WORKER_PROCESS = """
import json, sys
from app.services.jobs import JOBS
from solver import api
table_only = "casadi" in sys.modules
api.warm_up_simulate, api.warm_up_inverse, api.warm_up_bend_map, api.warm_up_robust
print(json.dumps({"table_only": table_only, "casadi": "casadi" in sys.modules, "jobs": len(JOBS)}))
"""


def fresh(code: str) -> dict:
    """Run ``code`` in a new interpreter at the project root; its last stdout line as JSON."""
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_http_process_imports_and_builds_the_app_without_casadi():
    seen = fresh(HTTP_PROCESS)
    assert "app.routers.simulate" in seen["imported"] and "app.schemas.sweep" in seen["imported"]
    assert seen["paths"] > 10 and seen["checked"] > 15
    assert seen["casadi"] is False, "importing the app loaded casadi"


def test_a_worker_loads_casadi():
    seen = fresh(WORKER_PROCESS)
    assert seen["jobs"] >= 9
    assert seen["table_only"] is False  # the job table alone stays light (jobs import lazily)
    assert seen["casadi"] is True  # the solver functions a worker warms up are CasADi
