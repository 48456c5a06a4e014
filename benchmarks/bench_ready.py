"""Ready means fast: the first requests after /readyz turns 200, against later ones.

    .venv/bin/python benchmarks/bench_ready.py [--starts 3] [--root CHECKOUT]

Starts ``loopbend serve`` on a free 127.0.0.1 port (temporary data directory), polls
/readyz every 20 ms, then times the first ``/v1/optimise {}``, the first ``/v1/simulate
{}`` and the median of the next 20 of each; stops the server and starts again
``--starts`` times. Nothing leaves the machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request

from http_client import ROOT, free_port, post


def ready_after(base: str, started: float, timeout_s: float = 300.0) -> float:
    while time.perf_counter() - started < timeout_s:
        try:
            with urllib.request.urlopen(base + "/readyz", timeout=2) as r:
                if r.status == 200:
                    return time.perf_counter() - started
        except OSError:
            pass
        time.sleep(0.02)
    raise RuntimeError("server did not become ready")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--starts", type=int, default=3)
    ap.add_argument("--root", default=str(ROOT), help="the checkout to serve (default: this one)")
    args = ap.parse_args()
    print(
        "| start | ready after (s) | first optimise (ms) | first simulate (ms) | "
        "later optimise, median of 20 (ms) | later simulate, median of 20 (ms) |"
    )
    print("|---|---|---|---|---|---|")
    for n in range(1, args.starts + 1):
        port = free_port()
        base = f"http://127.0.0.1:{port}"
        with tempfile.TemporaryDirectory(prefix="loopbend-bench-") as data_dir:
            env = {k: v for k, v in os.environ.items() if not k.startswith("LOOPBEND_")}
            env.update(
                LOOPBEND_LOG_LEVEL="warning", LOOPBEND_DATA_DIR=data_dir, PYTHONPATH=args.root
            )
            started = time.perf_counter()
            server = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "app.cli",
                    "serve",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                ],
                cwd=args.root,
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            try:
                ready = ready_after(base, started)
                first_opt = post(base + "/v1/optimise", {})
                first_sim = post(base + "/v1/simulate", {})
                opt = statistics.median(post(base + "/v1/optimise", {}) for _ in range(20))
                sim = statistics.median(post(base + "/v1/simulate", {}) for _ in range(20))
                print(
                    f"| {n} | {ready:.1f} | {first_opt:.1f} | {first_sim:.1f} | {opt:.1f} | "
                    f"{sim:.1f} |"
                )
            finally:
                server.terminate()
                server.wait(timeout=30)


if __name__ == "__main__":
    main()
