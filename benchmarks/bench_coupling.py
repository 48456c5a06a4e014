"""Issue 21's options: compiled N = 1500 rollout and in-process optimise, the default case
(loop and crown not inclined) against both on (``loop.inclination_deg`` -15,
``molar.crown_inclination_deg`` -20 with the slot turned and the tooth frame read), in the same
run (interleaved, so that load changes on a shared machine hit both alike).

    .venv/bin/python benchmarks/bench_coupling.py [--rounds 10] [--runs 50]

Targets (not asserted): with both on, the rollout within 10 % of the default's and optimise
within 20 %. Prints medians over all rounds and their ratio.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_mechanisms import arguments, compare  # noqa: E402

from solver.model.case import Case  # noqa: E402

BOTH_ON = {"loop": {"inclination_deg": -15.0}, "molar": {"crown_inclination_deg": -20.0}}


def main() -> None:
    cases = {
        "default (not inclined)": Case(),
        "loop and crown inclined": Case.model_validate(BOTH_ON),
    }
    compare(cases, arguments(__doc__))


if __name__ == "__main__":
    main()
