"""Sweep throughput: 2,000 random cases near the paper's, on this machine and on a
two-worker Dask LocalCluster, in the same run (needs the ``sweep`` extra).

    .venv/bin/python benchmarks/bench_sweep.py [--samples 2000] [--batch 250]

Prints cases per second for the local run (batches one after the other, each a
vectorised evaluation on two threads) and for the LocalCluster (two worker processes, one
thread each), with and without the cluster's start-up and first compilation, and checks
that the two tables are equal.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

from solver.studies import sweep, sweep_dask

SPEC = {
    "vary": {
        "mechanics.friction_coefficient": {"start": 0.1, "stop": 0.3},
        "mechanics.protraction_force_N": {"start": 1.0, "stop": 3.0},
        "loop.distance_from_molar_bracket_mm": {"start": 9.0, "stop": 12.0},
        "bends.tip_back_deg": {"start": 0.0, "stop": 20.0},
        "bends.toe_in_deg": {"start": 0.0, "stop": 15.0},
    },
    "sampling": "random",
    "seed": 1,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--batch", type=int, default=250)
    args = ap.parse_args()
    spec = sweep.SweepSpec.model_validate({**SPEC, "samples": args.samples})
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}"
    )
    sweep.run(sweep.SweepSpec.model_validate({**SPEC, "samples": 10}))  # compile once
    t = time.perf_counter()
    local = sweep.run(spec, batch_size=args.batch)
    t_local = time.perf_counter() - t
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        t_up = time.perf_counter() - t
        first = time.perf_counter()
        cold = sweep_dask.run_on(client, spec, batch_size=args.batch)
        t_cold = time.perf_counter() - first
        second = time.perf_counter()
        warm = sweep_dask.run_on(client, spec, batch_size=args.batch)
        t_warm = time.perf_counter() - second
    n = args.samples
    print(
        f"local, {n} cases in batches of {args.batch}: {t_local:.2f} s, {n / t_local:.0f} cases/s"
    )
    print(
        f"LocalCluster (2 workers): start-up {t_up:.2f} s; first sweep (workers compile) "
        f"{t_cold:.2f} s, {n / t_cold:.0f} cases/s; second {t_warm:.2f} s, "
        f"{n / t_warm:.0f} cases/s"
    )
    print(f"tables equal: local == cluster first {local == cold}, second {local == warm}")


if __name__ == "__main__":
    main()
