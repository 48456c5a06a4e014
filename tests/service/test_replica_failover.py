"""Sixteen clients against two replicas on one PostgreSQL, one replica killed with SIGKILL
and started again mid-run (``benchmarks/replica_failover.py``): no acknowledged plan lost,
no key recorded twice, and every request answered 2xx or 503, refused while the replica
is down, or cut by the kill and then answered by the other replica. Skipped with the
reason when no PostgreSQL is available."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.service.dbtest import PG_ENV

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[2]
ALLOWED = {"2xx", "503", "refused", "cut", "retry 2xx", "retry 503"}


@pytest.mark.skipif(not os.environ.get(PG_ENV), reason=f"no PostgreSQL ({PG_ENV} unset)")
def test_sixteen_clients_one_replica_killed_and_restarted(tmp_path):
    report_path = tmp_path / "report.json"
    run = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "replica_failover.py"),
            "--database-url",
            os.environ[PG_ENV],
            "--clients",
            "16",
            "--duration",
            "30",
            "--json",
            str(report_path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=2400,
    )
    print(run.stdout)
    assert report_path.exists(), run.stdout + run.stderr
    report = json.loads(report_path.read_text())
    seen = {(r, k, o): n for r, k, o, n in report["counts"]}
    assert {o for (_, _, o) in seen} <= ALLOWED, seen
    assert report["missing"] == [] and report["duplicate_keys"] == []
    assert report["acknowledged"] > 0
    # the kill happened while clients ran: A refused or cut something, B answered throughout
    assert sum(n for (r, _, o), n in seen.items() if r == "A" and o in ("refused", "cut")) > 0
    assert sum(n for (r, _, o), n in seen.items() if r == "B" and o == "2xx") > 0
    # every cut request was answered by the other replica
    cuts = sum(n for (_, _, o), n in seen.items() if o == "cut")
    retried = sum(n for (_, _, o), n in seen.items() if o.startswith("retry"))
    assert cuts == retried
    assert run.returncode == 0, run.stdout + run.stderr
