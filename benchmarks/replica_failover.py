"""Failover under load: 16 clients against two replicas on one PostgreSQL; one replica is
killed with SIGKILL mid-run and started again.

    .venv/bin/python benchmarks/replica_failover.py --database-url postgresql+psycopg://...

(default: ``LOOPBEND_TEST_DATABASE_URL``, as ``.ci/postgres start`` prints it). The script
makes a database of its own on that server (dropped at the end), starts two ``loopbend
serve`` on free 127.0.0.1 ports, and runs ``--clients`` clients for ``--duration`` s
(at most 600), each alternating between the replicas: plan writes (``POST /v1/plans`` of
a short simulate, with an Idempotency-Key) and reads of its own plans. At a third of the
run replica A gets SIGKILL; it is started again at once (it is back when ready). Every
acknowledged plan (201) is read back from replica B at the end.

A request cut mid-way by the kill (no answer) is sent once more to the other replica, a
write with the same Idempotency-Key, as a client should. It prints the counts by outcome
(2xx, 503, refused connection, cut and the retry's outcome, other) and replica, and exits
1 if an acknowledged plan is missing, a key was answered with two plan ids, a request got
neither replica's answer, or any status other than 2xx and 503 was seen.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import httpx
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchmarks.http_client import free_port  # noqa: E402

MAX_DURATION_S = 600.0
PLAN = {"kind": "simulate", "request": {"history_every": 1500}}


def start(url: str, port: int, log: Path) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if not k.startswith("LOOPBEND_")}
    env.update(
        LOOPBEND_DATABASE_URL=url,
        LOOPBEND_SOLVER_PROCESSES="1",
        LOOPBEND_LOG_LEVEL="warning",
        LOOPBEND_MAX_INFLIGHT="64",
        LOOPBEND_WORKER_STARTUP_TIMEOUT_S="900",  # a loaded machine warms up slowly
    )
    command = [sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1", "--port", str(port)]
    return subprocess.Popen(
        command, cwd=ROOT, env=env, stdout=log.open("a"), stderr=subprocess.STDOUT
    )


def wait_ready(base: str, process: subprocess.Popen, timeout_s: float = 900.0) -> float:
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        if process.poll() is not None:
            raise SystemExit(f"the server on {base} exited during start")
        try:
            if httpx.get(f"{base}/readyz", timeout=5).status_code == 200:
                return time.monotonic() - started
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise SystemExit(f"the server on {base} did not become ready")


class Tally:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.counts: Counter[tuple[str, str, str]] = Counter()
        self.acknowledged: list[str] = []
        self.by_key: dict[str, str] = {}
        self.duplicates: list[str] = []
        self.others: list[str] = []

    def add(self, replica: str, kind: str, outcome: str, detail: str = "") -> None:
        with self.lock:
            self.counts[(replica, kind, outcome)] += 1
            if outcome.endswith("other") and len(self.others) < 20:
                self.others.append(detail[:160])

    def acknowledge(self, key: str, plan_id: str) -> None:
        """Record a 201; a key answered with two different ids is a duplicate record."""
        with self.lock:
            earlier = self.by_key.setdefault(key, plan_id)
            if earlier != plan_id:
                self.duplicates.append(key)
            self.acknowledged.append(plan_id)


def _send(http: httpx.Client, base: str, kind: str, key: str, plan_id: str) -> httpx.Response:
    if kind == "write":
        return http.post(f"{base}/v1/plans", json=PLAN, headers={"Idempotency-Key": key})
    return http.get(f"{base}/v1/plans/{plan_id}")


def _outcome(r: httpx.Response) -> str:
    return "2xx" if r.status_code < 300 else "503" if r.status_code == 503 else "other"


def client_loop(number: int, bases: dict[str, str], stop_at: float, tally: Tally) -> None:
    """Alternate replicas; a request cut mid-way by the kill is sent again, once, to the
    other replica (a write with the same Idempotency-Key, as a client should)."""
    names = sorted(bases)
    mine: list[str] = []
    i = 0
    with httpx.Client(timeout=30) as http:
        while time.monotonic() < stop_at:
            replica = names[i % 2]
            i += 1
            kind = "write" if i % 3 or not mine else "read"
            key = f"c{number}-{i}-{secrets.token_hex(4)}"
            target = mine[-1] if mine else ""
            for attempt, where in enumerate((replica, names[i % 2])):
                try:
                    r = _send(http, bases[where], kind, key, target)
                except httpx.ConnectError:
                    tally.add(where, kind, "refused")
                    time.sleep(0.05)
                    break
                except httpx.TransportError as exc:  # cut mid-request by the kill
                    tally.add(where, kind, "cut", type(exc).__name__)
                    continue  # once more, on the other replica
                outcome = _outcome(r)
                tally.add(where, kind, outcome if attempt == 0 else f"retry {outcome}", r.text)
                if kind == "write" and r.status_code == 201:
                    tally.acknowledge(key, r.json()["id"])
                    mine.append(r.json()["id"])
                break
            else:
                tally.add(replica, kind, "cut twice")  # no answer from either: a failure


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database-url", default=os.environ.get("LOOPBEND_TEST_DATABASE_URL"))
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--json", help="also write the counts to this file")
    args = parser.parse_args(argv)
    if not args.database_url:
        parser.error("--database-url (or LOOPBEND_TEST_DATABASE_URL) names a PostgreSQL")
    duration_s = min(args.duration, MAX_DURATION_S)
    name = f"loopbend_failover_{secrets.token_hex(4)}"
    admin = create_engine(args.database_url, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    url = make_url(args.database_url).set(database=name).render_as_string(hide_password=False)
    logs = Path(f"/tmp/{name}")
    logs.mkdir()
    ports = {"A": free_port(), "B": free_port()}
    bases = {k: f"http://127.0.0.1:{p}" for k, p in ports.items()}
    servers = {k: start(url, ports[k], logs / f"{k}.log") for k in ports}
    tally = Tally()
    missing: list[str] = []
    try:
        for k in servers:
            wait_ready(bases[k], servers[k])
        started = time.monotonic()
        stop_at = started + duration_s
        threads = [
            threading.Thread(target=client_loop, args=(n, bases, stop_at, tally))
            for n in range(args.clients)
        ]
        for thread in threads:
            thread.start()
        time.sleep(duration_s / 3)
        killed_at = time.monotonic() - started
        servers["A"].send_signal(signal.SIGKILL)
        servers["A"].wait(30)
        servers["A"] = start(url, ports["A"], logs / "A.log")
        back_s = wait_ready(bases["A"], servers["A"])
        for thread in threads:
            thread.join(duration_s + 60)
        with httpx.Client(timeout=30) as http:
            for plan_id in tally.acknowledged:
                if http.get(f"{bases['B']}/v1/plans/{plan_id}").status_code != 200:
                    missing.append(plan_id)
    finally:
        for server in servers.values():
            if server.poll() is None:
                server.send_signal(signal.SIGTERM)
                server.wait(60)
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    total = sum(tally.counts.values())
    print(
        f"{args.clients} clients, {duration_s:g} s, replica A killed at {killed_at:.1f} s and "
        f"ready again {back_s:.1f} s later; {total} requests"
    )
    outcomes = ("2xx", "503", "refused", "cut", "retry 2xx", "retry 503", "cut twice")
    print(
        "| replica | kind | 2xx | 503 | refused | cut mid-request | its retry on the other: "
        "2xx | 503 | cut again | other |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for replica in ("A", "B"):
        for kind in ("write", "read"):
            row = [tally.counts[(replica, kind, o)] for o in outcomes]
            other = sum(
                v
                for (r, k, o), v in tally.counts.items()
                if (r, k) == (replica, kind) and o not in outcomes
            )
            print(f"| {replica} | {kind} | {' | '.join(map(str, row))} | {other} |")
    print(
        f"acknowledged plans: {len(tally.acknowledged)} ({len(tally.by_key)} keys), missing "
        f"after the run: {len(missing)}, keys answered with two ids: {len(tally.duplicates)}"
    )
    for line in tally.others:
        print(f"other: {line}")
    if args.json:
        counts = [[r, k, o, v] for (r, k, o), v in sorted(tally.counts.items())]
        report = {
            "killed_at_s": killed_at,
            "back_after_s": back_s,
            "counts": counts,  # [replica, kind, outcome, requests]
            "acknowledged": len(tally.acknowledged),
            "missing": missing,
            "duplicate_keys": tally.duplicates,
        }
        Path(args.json).write_text(json.dumps(report, indent=1))
    failures = sum(
        v for (_, _, o), v in tally.counts.items() if o not in outcomes[:-1]
    )  # other statuses and requests neither replica answered
    return 1 if missing or failures or tally.duplicates else 0


if __name__ == "__main__":
    raise SystemExit(main())
