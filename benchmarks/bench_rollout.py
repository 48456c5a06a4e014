"""Rollout speed and memory: compiled CasADi, CasADi VM, NumPy reference (paper's case).

Run: ``.venv/bin/python benchmarks/bench_rollout.py [--steps 1500] [--runs 300] [--json]``.
Targets (not asserted): N = 1500 in-process median <= 1 ms, >= 50x faster than the
reference, peak memory of one rollout < 50 MB. Timings are wall-clock medians of
repeated in-process calls with NumPy inputs (the call overhead included), after warm-up.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from timing import cpu_model, times_ms  # noqa: E402

from solver.engine.jit import is_compiled, jit_available  # noqa: E402
from solver.forward import rollout as ro  # noqa: E402
from solver.forward.reference import simulate_reference  # noqa: E402
from solver.forward.simulate import simulate  # noqa: E402
from solver.model import parameters as prm  # noqa: E402
from solver.model.case import Case  # noqa: E402


def _median_ms(fn, runs: int) -> tuple[float, float, float]:
    t = np.array(times_ms(fn, runs))
    return float(np.median(t)), float(np.percentile(t, 10)), float(np.percentile(t, 90))


def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return -1


def _machine() -> dict[str, object]:
    cpu = cpu_model("unknown")
    try:
        cc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout
        cc = cc.splitlines()[0]
    except (OSError, IndexError):
        cc = "none"
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "casadi": ca.__version__,
        "compiler": cc,
        "load_average": os.getloadavg(),
    }


def memory_child(steps: int) -> dict[str, float]:
    """In a fresh process: RSS before one rollout, peak RSS after it (kB -> MB)."""
    p = prm.parameter_vector(Case())
    b = prm.bend_vector(0.0, 0.0)
    f = ro.rollout_function(steps)
    rss_first = _status_kb("VmRSS")
    f(p, b)  # first call allocates CasADi's work memory
    rss_after_first = _status_kb("VmRSS")
    hwm0, rss0 = _status_kb("VmHWM"), _status_kb("VmRSS")
    tracemalloc.start()
    f(p, b)
    _, py_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    hwm1 = _status_kb("VmHWM")
    return {
        "process_peak_rss_MB": hwm1 / 1024,
        "rss_before_call_MB": rss0 / 1024,
        "rss_increase_first_call_MB": (rss_after_first - rss_first) / 1024,
        "peak_increase_during_call_MB": max(hwm1 - hwm0, 0) / 1024,
        "python_alloc_peak_during_call_MB": py_peak / 2**20,
        "casadi_work_MB": 8 * (f.sz_w() + f.sz_arg() + f.sz_res()) / 2**20,
        "outputs_MB": 8 * (ro.N_OUTPUT + ro.N_STATE) * steps / 2**20,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--reference-runs", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--memory-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_child:
        print(json.dumps(memory_child(args.steps)))
        return

    n = args.steps
    case = Case.model_validate({"steps": n})
    p = prm.parameter_vector(case)
    b = prm.bend_vector(0.0, 0.0)
    report: dict[str, object] = {"steps": n, "machine": _machine()}

    t0 = time.perf_counter()
    f_vm = ro.rollout_function(n, False)
    report["build_vm_s"] = time.perf_counter() - t0
    f_vm(p, b)
    report["vm_ms"] = _median_ms(lambda: f_vm(p, b), max(args.runs // 3, 20))

    if jit_available():
        t0 = time.perf_counter()
        f_c = ro.rollout_function(n, True)
        report["build_compiled_s"] = time.perf_counter() - t0
        report["compiled"] = is_compiled(f_c)
        f_c(p, b)
        report["compiled_ms"] = _median_ms(lambda: f_c(p, b), args.runs)
        jac = ro.final_angles_jacobian_function(n, True)
        jac(p, b)
        report["angles_jacobian_compiled_ms"] = _median_ms(lambda: jac(p, b), 30)
    else:
        report["compiled"] = False
    jac_vm = ro.final_angles_jacobian_function(n, False)
    jac_vm(p, b)
    report["angles_jacobian_vm_ms"] = _median_ms(lambda: jac_vm(p, b), 10)

    report["reference_ms"] = _median_ms(lambda: simulate_reference(p, b, n), args.reference_runs)
    simulate(case)
    report["simulate_end_to_end_ms"] = _median_ms(lambda: simulate(case), 50)

    ref = report["reference_ms"][0]
    fast = report["compiled_ms"][0] if report["compiled"] else report["vm_ms"][0]
    report["speedup_vs_reference"] = ref / fast
    report["speedup_vm_vs_reference"] = ref / report["vm_ms"][0]

    child = subprocess.run(
        [sys.executable, __file__, "--memory-child", "--steps", str(n)],
        capture_output=True,
        text=True,
        check=True,
    )
    report["memory"] = json.loads(child.stdout)

    if args.json:
        print(json.dumps(report, indent=2))
        return
    mach = report["machine"]
    print(
        f"machine: {mach['cpu']}, {mach['cores']} cores, Python {mach['python']}, "
        f"CasADi {mach['casadi']}, {mach['compiler']}, load {mach['load_average']}"
    )
    print(f"N = {n} steps; median (p10, p90) of repeated in-process calls")
    if report["compiled"]:
        med, lo, hi = report["compiled_ms"]
        print(
            f"  compiled rollout : {med:8.3f} ms ({lo:.3f}, {hi:.3f})   "
            f"build {report['build_compiled_s']:.2f} s"
        )
    med, lo, hi = report["vm_ms"]
    print(
        f"  CasADi VM rollout: {med:8.3f} ms ({lo:.3f}, {hi:.3f})   "
        f"build {report['build_vm_s']:.2f} s"
    )
    print(f"  NumPy reference  : {report['reference_ms'][0]:8.1f} ms")
    print(
        f"  speed-up         : {report['speedup_vs_reference']:.0f}x (VM "
        f"{report['speedup_vm_vs_reference']:.0f}x)"
    )
    if report["compiled"]:
        print(
            f"  final angles + 2x2 Jacobian: compiled "
            f"{report['angles_jacobian_compiled_ms'][0]:.2f} ms, "
            f"VM {report['angles_jacobian_vm_ms'][0]:.2f} ms"
        )
    print(
        f"  simulate() end to end (1500 history rows): {report['simulate_end_to_end_ms'][0]:.2f} ms"
    )
    mem = report["memory"]
    print(
        f"  memory: process peak RSS {mem['process_peak_rss_MB']:.1f} MB (imports included), "
        f"RSS increase of the first call {mem['rss_increase_first_call_MB']:.2f} MB, "
        f"peak increase during a later call {mem['peak_increase_during_call_MB']:.2f} MB, "
        f"Python allocations {mem['python_alloc_peak_during_call_MB']:.3f} MB, "
        f"CasADi work arrays {mem['casadi_work_MB']:.2f} MB"
    )


if __name__ == "__main__":
    main()
