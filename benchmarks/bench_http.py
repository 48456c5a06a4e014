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
    with served(env) as base:
        print(f"N = 1500 steps, {args.runs} sequential requests per row, loopback")
        for path, body in CASES:
            for _ in range(5):
                post(base + path, body)
            times = []
            for _ in range(args.runs):
                t = time.perf_counter()
                post(base + path, body)
                times.append(1e3 * (time.perf_counter() - t))
            times.sort()
            p90 = times[int(0.9 * (len(times) - 1))]
            print(
                f"  POST {path:<13} {json.dumps(body):<24} median {statistics.median(times):7.2f}"
                f" ms  p90 {p90:7.2f} ms"
            )


if __name__ == "__main__":
    main()
