"""Issue 21's options: compiled N = 1500 rollout and in-process optimise, the default case
(loop and crown not inclined) against both on (``loop.inclination_deg`` -15,
``molar.crown_inclination_deg`` -20 with the slot turned and the tooth frame read), in the same
run (interleaved, so that load changes on a shared machine hit both alike).

    .venv/bin/python benchmarks/bench_coupling.py [--rounds 10] [--runs 50]

Targets (not asserted): with both on, the rollout within 10 % of the default's and optimise
within 20 %. Prints medians over all rounds and their ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solver.engine.jit import is_compiled  # noqa: E402
from solver.forward import rollout as ro  # noqa: E402
from solver.model import parameters as prm  # noqa: E402
from solver.model.case import Case  # noqa: E402
from solver.solves import inverse  # noqa: E402

BOTH_ON = {"loop": {"inclination_deg": -15.0}, "molar": {"crown_inclination_deg": -20.0}}


def _times_ms(fn, runs: int) -> list[float]:
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append(1e3 * (time.perf_counter() - t0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--runs", type=int, default=50, help="rollouts per round and case")
    ap.add_argument("--solves", type=int, default=5, help="optimise calls per round and case")
    args = ap.parse_args()

    cases = {
        "default (not inclined)": Case(),
        "loop and crown inclined": Case.model_validate(BOTH_ON),
    }
    bends = prm.bend_vector(11.3, 1.76)  # about the paper's 200 / 60 N mm at h = 1 mm
    ro.mark_hot(1500)
    rollout = ro.rollout_function(1500)
    inverse.warm_up(1500)
    params = {name: prm.parameter_vector(case) for name, case in cases.items()}
    for name, case in cases.items():  # warm-up
        rollout(params[name], bends)
        inverse.optimise(case)
    roll = {name: [] for name in cases}
    opt = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, case in cases.items():
            p = params[name]
            roll[name] += _times_ms(lambda p=p: rollout(p, bends), args.runs)
            opt[name] += _times_ms(lambda case=case: inverse.optimise(case), args.solves)
    print(
        f"machine: {os.cpu_count()} cores, load average {os.getloadavg()}; compiled rollout: "
        f"{is_compiled(rollout)}"
    )
    base = next(iter(cases))
    for name in cases:
        r, o = statistics.median(roll[name]), statistics.median(opt[name])
        rb, ob = statistics.median(roll[base]), statistics.median(opt[base])
        print(
            f"  {name:26s} rollout N=1500 median {r:6.3f} ms (p90 "
            f"{np.percentile(roll[name], 90):.3f}, x{r / rb:.2f}), optimise median "
            f"{o:6.1f} ms (p90 {np.percentile(opt[name], 90):.1f}, x{o / ob:.2f})"
        )


if __name__ == "__main__":
    main()
