"""What keeping a plan costs: POST /v1/plans against the bare route, one client, loopback.

    .venv/bin/python benchmarks/bench_plans.py [--runs 300] [--database-url URL]

Starts ``loopbend serve`` on a free 127.0.0.1 port with its SQLite database in a
temporary directory (never ./data; or the PostgreSQL database ``--database-url`` names),
waits for /readyz, then times the two requests of each pair alternately, in the same
run: ``/v1/optimise {}`` against ``/v1/plans {"kind": "optimise", "request": {}}``, and the
same for ``/v1/simulate``. Prints the medians, the median of the paired differences and
p90s, then stops the server. Nothing leaves the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile

from http_client import post, served

PAIRS = [
    ("/v1/optimise", {}, {"kind": "optimise", "request": {}}),
    ("/v1/simulate", {}, {"kind": "simulate", "request": {}}),
]


def p90(values: list[float]) -> float:
    ordered = sorted(values)
    return ordered[int(0.9 * (len(ordered) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--database-url", help="PostgreSQL instead of a temporary SQLite file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="loopbend-bench-") as data_dir:
        env = {k: v for k, v in os.environ.items() if not k.startswith("LOOPBEND_")}
        env.update(LOOPBEND_LOG_LEVEL="warning", LOOPBEND_DATA_DIR=data_dir)
        if args.database_url:
            env["LOOPBEND_DATABASE_URL"] = args.database_url
        with served(env) as base:
            backend = "PostgreSQL" if args.database_url else "SQLite (WAL)"
            print(f"{backend}, {args.runs} alternating pairs per row, one client, loopback")
            print("| request | median (ms) | p90 (ms) | plan minus route, median of pairs (ms) |")
            print("|---|---|---|---|")
            for path, body, plan in PAIRS:
                for _ in range(10):
                    post(base + path, body)
                    post(base + "/v1/plans", plan)
                bare, kept, deltas = [], [], []
                for i in range(args.runs):
                    if i % 2:
                        b = post(base + path, body)
                        k = post(base + "/v1/plans", plan)
                    else:
                        k = post(base + "/v1/plans", plan)
                        b = post(base + path, body)
                    bare.append(b)
                    kept.append(k)
                    deltas.append(k - b)
                print(f"| POST {path} {{}} | {statistics.median(bare):.2f} | {p90(bare):.2f} | |")
                print(
                    f"| POST /v1/plans {json.dumps(plan)} | {statistics.median(kept):.2f} | "
                    f"{p90(kept):.2f} | {statistics.median(deltas):+.2f} |"
                )


if __name__ == "__main__":
    main()
