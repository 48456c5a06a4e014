"""Bend-map benchmark: the 676-point map (0 to 25 deg at 1 deg) as one vectorised CasADi
evaluation against 676 single rollouts called from Python, in the same run.

    .venv/bin/python benchmarks/bench_map.py [--runs 15] [--loop-runs 3]

Prints the median of the map (``solver.studies.bendmap.bend_map``, two threads and one thread), of
the Python loop of single compiled rollouts (``solver.forward.rollout.rollout_function(n)``, the
call ``simulate`` makes) and of the loop of ``simulate`` calls, and the ratios. The
baselines are timed between the map runs, so that load from other processes hits both.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics

import numpy as np
from timing import times_ms

from solver.engine.jit import is_compiled
from solver.forward import rollout as ro
from solver.forward.simulate import simulate
from solver.model import parameters as prm
from solver.model.case import Case
from solver.studies.bendmap import bend_map

GRID = (0.0, 25.0, 1.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--loop-runs", type=int, default=5)
    args = ap.parse_args()

    case = Case()
    ro.mark_hot(case.steps)
    params = prm.parameter_vector(case)
    values = np.arange(GRID[0], GRID[1] + 0.5, GRID[2])
    tb, ti = np.meshgrid(values, values, indexing="ij")
    bends = np.radians(np.vstack([tb.ravel(), ti.ravel()]))
    single = ro.rollout_function(case.steps)
    assert is_compiled(single)

    def rollout_loop() -> None:
        for k in range(bends.shape[1]):
            single(params, bends[:, k])[1].full()

    def simulate_loop() -> None:
        for k in range(bends.shape[1]):
            simulate(case, float(tb.ravel()[k]), float(ti.ravel()[k]), history_every=case.steps)

    result = bend_map(case, GRID, GRID)  # build and compile once
    bend_map(case, GRID, GRID, threads=1)
    two, one, loop, sims = [], [], [], []
    every = max(1, args.runs // args.loop_runs)
    for i in range(args.runs):
        two += times_ms(lambda: bend_map(case, GRID, GRID), 1)
        one += times_ms(lambda: bend_map(case, GRID, GRID, threads=1), 1)
        if i % every == 0 and len(loop) < args.loop_runs:
            loop += times_ms(rollout_loop, 1)
            sims += times_ms(simulate_loop, 1)
    m2, m1 = statistics.median(two), statistics.median(one)
    ml, ms = statistics.median(loop), statistics.median(sims)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}"
    )
    print(
        f"map of {result.points} points, {case.steps} steps each (median of {args.runs}): "
        f"{m2:.1f} ms on 2 threads, {m1:.1f} ms on 1 thread (compiled: {result.compiled})"
    )
    print(
        f"Python loop of {result.points} single rollouts (median of {len(loop)}): "
        f"{ml:.1f} ms; of {result.points} simulate() calls: {ms:.1f} ms"
    )
    print(
        f"ratio loop of rollouts / map: {ml / m2:.1f}x (1 thread: {ml / m1:.1f}x); "
        f"loop of simulate() / map: {ms / m2:.1f}x"
    )


if __name__ == "__main__":
    main()
