"""The MODEL.md 5.2 mechanisms: compiled N = 1500 rollout and in-process optimise, default
case against every mechanism on, in the same run (interleaved, so that load changes on a
shared machine hit both alike).

    .venv/bin/python benchmarks/bench_mechanisms.py [--rounds 10] [--runs 50]

Targets (not asserted): with every mechanism on, the compiled rollout at or under 1 ms and
``optimise`` at or under 30 ms median. Prints medians over all rounds and their ratio.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import times_ms  # noqa: E402

from solver.engine.jit import is_compiled  # noqa: E402
from solver.forward import rollout as ro  # noqa: E402
from solver.model import parameters as prm  # noqa: E402
from solver.model.case import Case  # noqa: E402
from solver.solves import inverse  # noqa: E402

EVERY_MECHANISM = {
    "anchorage": {"mode": "reciprocal"},
    "loop": {"helix_offset_mm": 0.635},
    "mechanics": {"bent_rest_shape": True},
    "molar": {"pdl_turns_with_tooth": True},
}


def arguments(doc: str) -> argparse.Namespace:
    """The command line of this benchmark and of those that reuse :func:`compare`."""
    ap = argparse.ArgumentParser(description=doc)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--runs", type=int, default=50, help="rollouts per round and case")
    ap.add_argument("--solves", type=int, default=5, help="optimise calls per round and case")
    return ap.parse_args()


def main() -> None:
    cases = {
        "default (mechanisms off)": Case(),
        "every mechanism on": Case.model_validate(EVERY_MECHANISM),
    }
    compare(cases, arguments(__doc__))


def compare(cases: dict[str, Case], args: argparse.Namespace) -> None:
    """Interleaved timings of the compiled rollout and of optimise, the first case the base."""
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
            roll[name] += times_ms(lambda p=p: rollout(p, bends), args.runs)
            opt[name] += times_ms(lambda case=case: inverse.optimise(case), args.solves)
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
