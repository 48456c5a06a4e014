"""Robust-solve benchmark: bends for the 5 default friction scenarios (0.10 to 0.30).

    .venv/bin/python benchmarks/bench_robust.py [--runs 20]

Prints, per measure (``worst`` epigraph, ``mean_square``), the median of the whole solve
(the nominal solve it starts from, the robust IPOPT solve, and the verification runs of
every scenario at both bend pairs) and of the robust IPOPT solve alone; and, in the same
run, the median of one nominal solve (``inverse.optimise``) for scale.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

from timing import rollout_clock

from solver.forward import rollout as ro
from solver.forward import sensitivity
from solver.model.case import Case
from solver.solves import inverse, robust


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()

    case = Case()
    ro.mark_hot(case.steps)
    inverse.warm_up(case.steps)
    robust.warm_up(case.steps)
    lib = sensitivity.final_library()
    if lib is not None:
        lib.wait(600.0)  # the tangent lanes, as in a warmed-up worker
    scenarios = [robust.scenario_case(case, o) for o in robust.default_scenarios()]
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, load average {os.getloadavg()[0]:.2f}"
    )
    nominal, rollouts = [], []
    clock = rollout_clock()
    for measure in ("worst", "mean_square"):
        options = robust.Options(measure=measure)
        r = robust.optimise(case, scenarios, options)
        totals, ipopt = [], []
        for _ in range(args.runs):
            t = time.perf_counter()
            r = robust.optimise(case, scenarios, options)
            totals.append(1e3 * (time.perf_counter() - t))
            ipopt.append(r.wall_ms)
            t = time.perf_counter()
            inverse.optimise(case)
            nominal.append(1e3 * (time.perf_counter() - t))
            rollouts += [clock() for _ in range(3)]
        roll = statistics.median(rollouts)
        print(
            f"{measure}: median of {args.runs}: {statistics.median(totals):.1f} ms in all "
            f"({statistics.median(totals) / roll:.1f} rollouts), "
            f"robust IPOPT alone {statistics.median(ipopt):.1f} ms ({r.iterations} "
            f"iterations, {r.status}); bends {r.tip_back_deg:.2f} / {r.toe_in_deg:.2f} deg; "
            f"worst |angle| {r.robust.worst_robust.abs_max_deg:.3f} deg robust against "
            f"{r.robust.worst_nominal.abs_max_deg:.3f} deg nominal"
        )
    print(
        f"one nominal solve (objective final, verified), median of {len(nominal)}: "
        f"{statistics.median(nominal):.1f} ms; the compiled rollout (default case, paper's "
        f"bends), median of {len(rollouts)} in the same run: {statistics.median(rollouts):.3f} ms"
    )


if __name__ == "__main__":
    main()
