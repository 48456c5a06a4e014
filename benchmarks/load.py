"""Load test: concurrent clients mixing beam, simulate, optimise and plan-write calls on 127.0.0.1.

    .venv/bin/python benchmarks/load.py --start            # starts `./dev serve`, then stops it
    .venv/bin/python benchmarks/load.py --server-pid PID   # against a service already running

The run is bounded in time (``--duration``, at most 600 s) and in requests
(``--max-requests``), talks to loopback only, and starts nothing but, with ``--start``,
the service itself on 127.0.0.1 as the README's Quick start does. It prints one row per
route (requests, errors, p50 / p99 latency, throughput) as a Markdown table, and the
server's memory (resident set of the server process and its solver workers) after
warm-up and at the end. The exit status is 1 when any request failed or memory grew by
10 % or more. By default 10 % of the requests are plan writes (``POST /v1/plans`` of a
simulate or an optimise; ``--plan-share``), stored in a temporary data directory when the
script starts the service.
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import os
import platform
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from urllib.parse import urlsplit

import httpx
from timing import cpu_model, markdown_table

ROOT = Path(__file__).resolve().parents[1]
MAX_DURATION_S = 600.0
MIX = (("beam", 0.4), ("simulate", 0.4), ("optimise", 0.2))
PLAN_SHARE = 0.1
"""Share of requests that are plan writes (POST /v1/plans of a simulate or optimise)."""


def mix(plan_share: float) -> tuple[tuple[str, float], ...]:
    """The route mix with ``plan_share`` of plan writes, the rest in MIX's proportions."""
    return (*((route, weight * (1.0 - plan_share)) for route, weight in MIX), ("plans", plan_share))


# ----------------------------------------------------------------------------- requests


def _case(rng: random.Random) -> dict:
    """A plausible case near the paper's: force, friction, loop position and span vary."""
    return {
        "mechanics": {
            "protraction_force_N": round(rng.uniform(1.0, 3.0), 3),
            "friction_coefficient": round(rng.uniform(0.05, 0.3), 3),
        },
        "loop": {"distance_from_molar_bracket_mm": round(rng.uniform(9.0, 11.5), 2)},
        "brackets": {"interbracket_distance_mm": round(rng.uniform(14.0, 18.0), 2)},
    }


def make_request(route: str, rng: random.Random) -> dict:
    if route == "plans":
        kind = rng.choice(["simulate", "optimise"])
        return {
            "kind": kind,
            "request": make_request(kind, rng),
            "reference": f"load-{rng.randrange(10**6)}",
        }
    if route == "beam":
        return {"case": _case(rng)}
    if route == "simulate":
        return {
            "case": _case(rng),
            "history_every": 50,
            "bends": {
                "tip_back_deg": round(rng.uniform(0, 15), 2),
                "toe_in_deg": round(rng.uniform(0, 12), 2),
            },
        }
    return {"case": _case(rng), "objective": rng.choice(["final", "final", "trajectory"])}


# ----------------------------------------------------------------------------- the server


def require_loopback(url: str) -> None:
    host = urlsplit(url).hostname or ""
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except socket.gaierror as exc:
        raise SystemExit(f"load: cannot resolve {host!r}: {exc}") from None
    if not addresses or not all(
        ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addresses
    ):
        raise SystemExit(f"load: {url} is not a loopback address; refusing to run")


def process_tree(pid: int) -> list[int]:
    """``pid`` and all its descendants (Linux /proc)."""
    found, todo = [], [pid]
    while todo:
        current = todo.pop()
        found.append(current)
        for task in Path(f"/proc/{current}/task").glob("*"):
            try:
                todo.extend(int(c) for c in (task / "children").read_text().split())
            except OSError:
                pass
    return found


def memory_mib(pid: int) -> tuple[float, int]:
    """Total resident set (MiB) of ``pid``'s process tree and the number of processes."""
    total_kib, count = 0, 0
    for member in process_tree(pid):
        try:
            for line in Path(f"/proc/{member}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total_kib += int(line.split()[1])
                    count += 1
        except OSError:
            pass
    return total_kib / 1024.0, count


def start_service(port: int) -> subprocess.Popen:
    """``./dev serve`` on 127.0.0.1:port, in its own process group."""
    with socket.socket() as probe:
        if probe.connect_ex(("127.0.0.1", port)) == 0:
            raise SystemExit(f"load: 127.0.0.1:{port} is already in use")
    log_path = Path(tempfile.gettempdir()) / f"loopbend-load-server-{port}.log"
    print(f"load: starting ./dev serve on 127.0.0.1:{port} (log: {log_path})", file=sys.stderr)
    log = open(log_path, "w")  # noqa: SIM115 - the child keeps it open
    # the plans it writes go to a temporary database, never the repository's ./data
    data_dir = tempfile.mkdtemp(prefix="loopbend-load-data-")
    env = {k: v for k, v in os.environ.items() if k != "LOOPBEND_DATABASE_URL"}
    env["LOOPBEND_DATA_DIR"] = data_dir
    print(f"load: plans are stored under {data_dir}", file=sys.stderr)
    return subprocess.Popen(
        ["./dev", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def stop_service(process: subprocess.Popen) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


async def wait_ready(client: httpx.AsyncClient, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if (await client.get("/readyz")).status_code == 200:
                return
        except httpx.TransportError:
            pass
        await asyncio.sleep(0.25)
    raise SystemExit(f"load: the service was not ready within {timeout_s:g} s")


# ----------------------------------------------------------------------------- the run


class Tally:
    def __init__(self) -> None:
        self.latency: dict[str, list[float]] = defaultdict(list)
        self.errors: dict[str, list[str]] = defaultdict(list)
        self.sent = 0


async def client_loop(
    client: httpx.AsyncClient,
    seed: int,
    stop_at: float,
    budget: Tally,
    tally: Tally,
    max_requests: int,
    plan_share: float,
) -> None:
    rng = random.Random(seed)
    routes, weights = zip(*mix(plan_share), strict=True)
    while time.monotonic() < stop_at and budget.sent < max_requests:
        budget.sent += 1
        route = rng.choices(routes, weights)[0]
        body = make_request(route, rng)
        started = time.perf_counter()
        try:
            r = await client.post(f"/v1/{route}", json=body)
            ok = r.status_code == (201 if route == "plans" else 200)
            problem = "" if ok else f"{r.status_code} {r.text[:200]}"
        except httpx.HTTPError as exc:
            ok, problem = False, f"{type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - started
        tally.latency[route].append(elapsed)
        if not ok:
            tally.errors[route].append(problem)


async def drive(
    client: httpx.AsyncClient,
    clients: int,
    seconds: float,
    max_requests: int,
    seed: int,
    plan_share: float,
) -> tuple[Tally, float]:
    tally, started = Tally(), time.monotonic()
    stop_at = started + seconds
    await asyncio.gather(
        *(
            client_loop(client, seed + i, stop_at, tally, tally, max_requests, plan_share)
            for i in range(clients)
        )
    )
    return tally, time.monotonic() - started


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    rank = min(len(ordered) - 1, max(0, round(q / 100.0 * (len(ordered) - 1))))
    return ordered[rank]


def report(tally: Tally, wall_s: float, plan_share: float) -> tuple[str, int]:
    def row(name: str, values: list[float], n_errors: int) -> tuple:
        p50_ms, p99_ms = percentile(values, 50) * 1e3, percentile(values, 99) * 1e3
        return (
            name,
            len(values),
            n_errors,
            f"{p50_ms:.1f}",
            f"{p99_ms:.1f}",
            f"{len(values) / wall_s:.1f}",
        )

    rows = []
    every: list[float] = []
    errors = 0
    for route, _ in mix(plan_share):
        values = tally.latency.get(route, [])
        route_errors = len(tally.errors.get(route, []))
        every.extend(values)
        errors += route_errors
        rows.append(row(f"POST /v1/{route}", values, route_errors))
    rows.append(row("all", every, errors))
    header = ("route", "requests", "errors", "p50 (ms)", "p99 (ms)", "throughput (req/s)")
    return markdown_table(header, rows), errors


def machine() -> str:
    return (
        f"{os.cpu_count()} CPUs (nproc {len(os.sched_getaffinity(0))}), {cpu_model('')}, "
        f"Python {platform.python_version()}, {platform.system()} {platform.release()}"
    )


async def main_async(args: argparse.Namespace) -> int:
    url = args.url or f"http://127.0.0.1:{args.port}"
    require_loopback(url)
    process = start_service(args.port) if args.start else None
    pid = process.pid if process else args.server_pid
    limits = httpx.Limits(max_connections=args.clients, max_keepalive_connections=args.clients)
    try:
        async with httpx.AsyncClient(
            base_url=url, timeout=args.request_timeout, limits=limits, trust_env=False
        ) as client:
            await wait_ready(client, 300.0)
            cold = memory_mib(pid) if pid else None

            def run(duration_s: float, seed: int):  # the warm-up, then the measured run
                return drive(
                    client,
                    args.clients,
                    duration_s,
                    args.max_requests,
                    seed=seed,
                    plan_share=args.plan_share,
                )

            warm_tally, _ = await run(args.warmup, 10_000)
            warm_errors = sum(len(v) for v in warm_tally.errors.values())
            start_mem = memory_mib(pid) if pid else None
            tally, wall = await run(args.duration, args.seed)
            end_mem = memory_mib(pid) if pid else None
    finally:
        if process is not None:
            stop_service(process)
    table, errors = report(tally, wall, args.plan_share)
    print(f"machine: {machine()}")
    print(
        f"service: {url} ({'started by this script with ./dev serve' if process else 'running'})"
        f", {args.clients} clients, {wall:.1f} s measured after {args.warmup:g} s of warm-up "
        f"({warm_errors} errors during warm-up)\n"
    )
    print(table)
    growth = 0.0
    if start_mem and end_mem:
        growth = (end_mem[0] - start_mem[0]) / start_mem[0] * 100.0
        print(
            f"\nserver memory (RSS of {end_mem[1]} processes): ready {cold[0]:.1f} MiB, "
            f"after warm-up {start_mem[0]:.1f} MiB, end {end_mem[0]:.1f} MiB "
            f"({growth:+.1f} % over the run)"
        )
    for route, problems in tally.errors.items():
        for problem in problems[:5]:
            print(f"error on {route}: {problem}", file=sys.stderr)
    return 1 if errors or warm_errors or growth >= 10.0 else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", help="service URL (loopback only; default 127.0.0.1:PORT)")
    parser.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    parser.add_argument("--start", action="store_true", help="start ./dev serve and stop it")
    parser.add_argument("--server-pid", type=int, help="PID of a running server, for memory")
    parser.add_argument("--clients", type=int, default=16, help="concurrent clients (16)")
    parser.add_argument("--duration", type=float, default=60.0, help="measured seconds (60)")
    parser.add_argument("--warmup", type=float, default=5.0, help="unmeasured seconds (5)")
    parser.add_argument(
        "--max-requests",
        type=int,
        default=200_000,
        help="stop after this many requests per phase (200000)",
    )
    parser.add_argument("--request-timeout", type=float, default=30.0, help="client timeout, s")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument(
        "--plan-share",
        type=float,
        default=PLAN_SHARE,
        help="share of plan writes, POST /v1/plans (0.1; 0 for none)",
    )
    args = parser.parse_args(argv)
    if not 0 < args.duration <= MAX_DURATION_S or not 0 <= args.warmup <= 60:
        parser.error(f"--duration must be in (0, {MAX_DURATION_S:g}] s, --warmup in [0, 60] s")
    if not 0 <= args.plan_share < 1:
        parser.error("--plan-share must be in [0, 1)")
    if not 1 <= args.clients <= 256 or args.max_requests < 1:
        parser.error("--clients must be 1..256 and --max-requests positive")
    return asyncio.run(main_async(args))


if __name__ == "__main__":
    raise SystemExit(main())
