"""Round trip of /v1/simulate, /v1/optimise and /v1/beam on loopback, one client.

    .venv/bin/python benchmarks/bench_http.py [--runs 200]

Starts ``loopbend serve`` on a free 127.0.0.1 port (as ./dev serve does), waits for
/readyz, times sequential requests (median, p90), prints the table and stops the server.
Nothing leaves the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from http_client import post, served
from timing import rollout_clock

CASES = [
    ("/v1/beam", {}),
    ("/v1/simulate", {"history_every": 1500}),
    ("/v1/simulate", {}),
    ("/v1/simulate", {"history_every": 1}),
    ("/v1/optimise", {}),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=200)
    args = ap.parse_args()
    env = dict(os.environ, LOOPBEND_LOG_LEVEL="warning")
    clock = rollout_clock()  # in this process, between the rows: the unit "rollouts"
    rollouts, rows = [], []
    with served(env) as base:
        print(f"N = 1500 steps, {args.runs} sequential requests per row, loopback")
        for path, body in CASES:
            rollouts += [clock() for _ in range(40)]
            for _ in range(5):
                post(base + path, body)
            times = []
            for _ in range(args.runs):
                t = time.perf_counter()
                post(base + path, body)
                times.append(1e3 * (time.perf_counter() - t))
            times.sort()
            rows.append((path, body, statistics.median(times), times[int(0.9 * (len(times) - 1))]))
        rollouts += [clock() for _ in range(40)]
        roll = statistics.median(rollouts)
        for path, body, median, p90 in rows:
            print(
                f"  POST {path:<13} {json.dumps(body):<24} median {median:7.2f} ms "
                f"({median / roll:5.1f} rollouts)  p90 {p90:7.2f} ms"
            )
        print(
            f"  the compiled rollout (default case, paper's bends) in this process, between the "
            f"rows: median {roll:.3f} ms of {len(rollouts)}"
        )


if __name__ == "__main__":
    main()
