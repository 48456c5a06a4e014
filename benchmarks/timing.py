"""What the in-process benchmarks share: wall-clock times of repeated calls, the CPU's
model name, a Markdown table."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any


def times_ms(fn: Callable[[], Any], runs: int) -> list[float]:
    """The wall-clock time of each of ``runs`` calls of ``fn`` (ms), one after another."""
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append(1e3 * (time.perf_counter() - t0))
    return out


def cpu_model(default: str) -> str:
    """The CPU's model name from /proc/cpuinfo; ``default`` where it does not say."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return default


def markdown_table(header: Iterable[str], rows: Iterable[Iterable[Any]]) -> str:
    """A Markdown table: the header row, the rule, then a row a line (cells as given)."""
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def rollout_clock() -> Callable[[], float]:
    """``clock() -> ms``: one compiled rollout of the default case (N = 1500) at the paper's
    bends (12.7 / 5.05 deg), timed: the unit the solve benchmarks count in ("rollouts", as
    ``bench_inverse.py`` measures it), to interleave with what they time."""
    import numpy as np

    from solver.forward import rollout as ro
    from solver.model import parameters as prm
    from solver.model.case import Case

    case = Case()
    ro.mark_hot(case.steps)
    rollout = ro.rollout_function(case.steps, True)
    params, bends = prm.parameter_vector(case), np.radians([12.7, 5.05])
    rollout(params, bends)

    def clock() -> float:
        t0 = time.perf_counter()
        rollout(params, bends)
        return 1e3 * (time.perf_counter() - t0)

    return clock
