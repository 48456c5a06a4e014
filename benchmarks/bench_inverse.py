"""Inverse-solve benchmark: IPOPT through the CasADi rollout against Nelder-Mead on the
NumPy reference model, in the same run, to the same residual tolerance.

    .venv/bin/python benchmarks/bench_inverse.py [--runs 30] [--nm-runs 3]

Prints the median IPOPT solve (in-process, warm, verification included and excluded),
the median Nelder-Mead time, and their ratio. Both stop once the final tip and
rotation are within TOL_DEG of zero (IPOPT goes far below it). In the same run, the
compiled rollout (the solve's cost in rollouts) and the solve's terms (final angles and
their bend Jacobian through the tangent lanes), in wall time and in the thread's CPU time
(which a loaded machine inflates less), with the load average.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time

import numpy as np
from scipy.optimize import minimize

from solver.forward import rollout as ro
from solver.forward import sensitivity
from solver.forward.reference import simulate_reference
from solver.model import parameters as prm
from solver.model.case import Case
from solver.solves import inverse

TOL_DEG = 1e-3


class _Reached(Exception):
    pass


def nelder_mead_reference(case: Case, start_deg: np.ndarray) -> tuple[np.ndarray, int]:
    """Nelder-Mead on the NumPy reference until |tip|, |rotation| <= TOL_DEG."""
    params = prm.parameter_vector(case)
    evaluations = 0
    best: list[np.ndarray] = []

    def cost(bends_deg: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        final, _ = simulate_reference(params, np.radians(bends_deg), case.steps)
        tip, rot = math.degrees(final[4]), -math.degrees(final[5])
        if max(abs(tip), abs(rot)) <= TOL_DEG:
            best.append(np.array(bends_deg))
            raise _Reached
        return tip * tip + rot * rot

    try:
        minimize(
            cost,
            start_deg,
            method="Nelder-Mead",
            options={"xatol": 1e-9, "fatol": 1e-14, "maxiter": 5000},
        )
    except _Reached:
        return best[-1], evaluations
    raise RuntimeError("Nelder-Mead did not reach the tolerance")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--nm-runs", type=int, default=3)
    args = ap.parse_args()

    case = Case()
    inverse.warm_up()
    lib = sensitivity.final_library()
    if lib is not None:
        lib.wait(600.0)
    inverse.optimise(case)
    params = prm.parameter_vector(case)
    rollout = ro.rollout_function(case.steps, True)
    q = sensitivity.augmented_constants_function()(params, np.radians([12.7, 5.05])).full()
    totals, solver_ms, cpu, roll_wall, roll_cpu, terms_cpu = [], [], [], [], [], []
    for _ in range(args.runs):  # interleaved, so that load changes hit all alike
        t, c = time.perf_counter(), time.thread_time()
        r = inverse.optimise(case)
        totals.append(1e3 * (time.perf_counter() - t))
        cpu.append(1e3 * (time.thread_time() - c))
        solver_ms.append(r.wall_ms)
        for _ in range(3):
            t, c = time.perf_counter(), time.thread_time()
            rollout(params, np.radians([12.7, 5.05]))
            roll_wall.append(1e3 * (time.perf_counter() - t))
            roll_cpu.append(1e3 * (time.thread_time() - c))
        c = time.thread_time()
        sensitivity.final_terms(q, case.steps, True, threads=1)
        terms_cpu.append(1e3 * (time.thread_time() - c))
    assert r.success and max(abs(r.verified_tip_deg), abs(r.verified_rotation_deg)) <= TOL_DEG
    start = np.array([r.beam_tip_back_deg, r.beam_toe_in_deg])
    nm_ms, nm_evals = [], 0
    for _ in range(args.nm_runs):  # --nm-runs 0: the IPOPT side alone
        t = time.perf_counter()
        x, nm_evals = nelder_mead_reference(case, start)
        nm_ms.append(1e3 * (time.perf_counter() - t))

    ipopt = statistics.median(totals)
    nm = statistics.median(nm_ms) if nm_ms else math.nan
    print(f"machine: {platform.processor() or platform.machine()}, {platform.python_version()}")
    print(
        f"IPOPT solve, default case, median of {args.runs}: {ipopt:.1f} ms total "
        f"(IPOPT alone {statistics.median(solver_ms):.1f} ms, {r.iterations} iterations), "
        f"bends {r.tip_back_deg:.3f} / {r.toe_in_deg:.3f} deg"
    )
    if nm_ms:
        print(
            f"Nelder-Mead on the NumPy reference, median of {args.nm_runs}: {nm:.0f} ms "
            f"({nm_evals} evaluations), bends {x[0]:.3f} / {x[1]:.3f} deg"
        )
        print(f"ratio Nelder-Mead / IPOPT: {nm / ipopt:.0f}x")
    med = statistics.median
    print(
        f"compiled rollout, median of {len(roll_wall)}: {med(roll_wall):.3f} ms wall, "
        f"{med(roll_cpu):.3f} ms CPU; the solve is {ipopt / med(roll_wall):.1f} rollouts (wall), "
        f"{med(cpu) / med(roll_cpu):.1f} rollouts (CPU: solve {med(cpu):.2f} ms); the terms "
        f"through the tangent lanes {med(terms_cpu):.3f} ms CPU "
        f"({med(terms_cpu) / med(roll_cpu):.2f} rollouts; lanes "
        f"{'ready' if sensitivity.final_library_ready(True) else 'not built'})"
    )
    print(f"load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
