"""Many runs of one step function from rest, compiled, on the system's threads.

``library(step, final)``: ``step`` is ``(carry, constants) -> carry_next`` and ``final`` is
``(carry, constants) -> out`` (dense columns). A run of ``n_steps`` for one point (a column
of constants) starts from a zero carry, takes ``n_steps`` steps, and answers
``final(carry, constants)``: what ``solver.engine.steps.roll`` followed by ``final`` gives, with
the same operations in the same order.

Both functions are compiled into the machine's shared build cache
(``solver.engine.background_build``, ``-O3``) together with a small C driver that loops over the
steps and the points. Where the step is a straight-line SX function, the driver runs the
points in groups of ``solver.engine.lanes.LANES`` through a lane copy of the step (vector
instructions; the numbers stay those of the scalar step, bit for bit); the points left
over run one by one. ``Steps.run(constants, n_steps, threads)`` splits the points over
``threads`` Python threads, each calling the driver through ``ctypes``, which releases
the interpreter lock. ``ready`` is False until the library is built (about 3 s for the
batch's record step, 10 s for the sensitivity step, at the lowest priority; ``wait`` waits
for it); without a C compiler or after a failed build callers use CasADi's own functions.

Users: ``solver.forward.batch`` (the bend map, sweeps, robust verification runs) and
``solver.engine.tangents`` (a step's tangent directions as lanes, whose lane groups share
the value part: ``shared``), which the solves' sensitivities run through.
"""

from __future__ import annotations

import ctypes
import logging
import os
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TypeVar

import casadi as ca
import numpy as np

from solver.engine import lanes as lane_code
from solver.engine.background_build import Background
from solver.engine.jit import jit_available

_LOG = logging.getLogger(__name__)
_L = TypeVar("_L")
"""A compiled library kind (:class:`Steps`, ``solver.engine.tangents.Tangents``)."""

FLAGS = [
    "-O3",
    "-ffp-contract=off",
    "-fno-math-errno",
    "-fno-semantic-interposition",
    "-shared",
    "-fPIC",
]
"""Compiler flags of a steps library: no fused multiply-adds, so the lane copy and the
scalar step give the same bits (and those of CasADi's own compiled or virtual machine);
CasADi's small helpers (``casadi_sq``, ``casadi_fmax``, ...) inlined, not called through
the library's symbol table."""

_DRIVER_FILE = Path(__file__).with_name("steps_driver.c")
_DRIVER = "\n" + _DRIVER_FILE.read_text().split("*/\n", 1)[1]
"""The driver's C source (``steps_driver.c`` beside this module; its header comment is not
part of the library, so the library's hash is that of the code alone)."""


def _check(step: ca.Function, final: ca.Function) -> None:
    if step.n_in() != 2 or step.n_out() != 1 or final.n_in() != 2 or final.n_out() != 1:
        raise ValueError("a steps library takes (carry, constants) -> one output functions")
    if step.size_in(0) != step.size_out(0) or step.size1_in(0) != final.size1_in(0):
        raise ValueError("the step must map the carry to itself and final must take it")
    if step.size1_in(1) != final.size1_in(1):
        raise ValueError("step and final must take the same constants")
    for f in (step, final):
        for k in range(2):
            if not f.sparsity_in(k).is_dense() or f.size2_in(k) != 1:
                raise ValueError(f"{f.name()}: inputs must be dense columns")
        if not f.sparsity_out(0).is_dense() or f.size2_out(0) != 1:
            raise ValueError(f"{f.name()}: its output must be a dense column")


class Steps:
    """``step`` and ``final`` compiled with the steps driver; ``run`` once ``ready``."""

    def __init__(
        self,
        step: ca.Function,
        final: ca.Function,
        extra_flags: tuple[str, ...] = (),
        shared: tuple[int, int] = (0, 0),
    ) -> None:
        """``shared=(n_carry, n_in)``: the first entries of the carry and of the constants that
        the caller keeps the same in every point of a lane group (``solver.engine.lanes``);
        the lane copy computes what depends on them alone once per group."""
        _check(step, final)
        self.n_carry, self.n_in, self.n_out = step.size1_in(0), step.size1_in(1), final.size1_out(0)
        if not (0 <= shared[0] <= self.n_carry and 0 <= shared[1] <= self.n_in):
            raise ValueError(f"shared entries {shared} outside the carry and the constants")
        self.step, self.final, self.shared = step, final, (int(shared[0]), int(shared[1]))
        self.lanes = 0  # the driver's lane count once loaded (1: no lane copy was made)
        self._flags = [*FLAGS, *extra_flags]
        self._with_lanes = step.is_a("SXFunction")
        self._build = Background(step, self._source, also=(final,), flags=self._flags)
        self._driver = None

    def _source(self, generated: str) -> str:
        """The driver (with the step's lane copy where it can be made) for ``generated``."""
        defines = {
            "LB_N_CARRY": self.n_carry,
            "LB_N_IN": self.n_in,
            "LB_N_OUT": self.n_out,
            "LB_STEP": self.step.name(),
            "LB_FINAL": self.final.name(),
            "LB_LANE_STEP": "loopbend_lane_step",
        }
        lanes, code = 1, ""
        if self._with_lanes:
            try:
                code = lane_code.lane_function(
                    generated, self.step.name(), lane_code.LANES, "loopbend_lane_step", self.shared
                )
                lanes = lane_code.LANES
            except lane_code.Unsupported as exc:
                # Known CasADi: an expected case (e.g. a step with calls). Another CasADi: the
                # parser may no longer read its code; say so loudly (the tests fail on it).
                tested = lane_code.tested_casadi(ca.__version__)
                log = _LOG.info if tested else _LOG.warning
                log(
                    "%s runs point by point: %s%s",
                    self.step.name(),
                    exc,
                    ""
                    if tested
                    else f" (CasADi {ca.__version__} is not one the lane rewrite "
                    f"was tested on: {', '.join(lane_code.TESTED_CASADI)})",
                )
        head = "".join(f"#define {k} {v}\n" for k, v in {**defines, "LB_LANES": lanes}.items())
        driver = _DRIVER.replace("LB_STEP_work", f"{self.step.name()}_work")
        driver = driver.replace("LB_FINAL_work", f"{self.final.name()}_work")
        return "\n" + head + code + driver

    @property
    def ready(self) -> bool:
        """True once the compiled library is loaded (never without a C compiler)."""
        if self._driver is None and self._build.ready and self._build.path:
            if self._build.get().class_name() != "External":
                if self._with_lanes:  # the build with the lane copy failed: build without
                    _LOG.warning("%s: building without the lane copy", self.step.name())
                    self._with_lanes = False
                    self._build = Background(
                        self.step, self._source, also=(self.final,), flags=self._flags
                    )
                return False  # until then, or if that failed too, callers use CasADi's
            lib = ctypes.CDLL(self._build.path)
            driver = lib.loopbend_steps
            driver.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
            driver.restype = ctypes.c_int
            self.lanes = int(lib.loopbend_lanes())
            self._driver = driver
        return self._driver is not None

    def wait(self, timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) while the library is being built; True if ready."""
        deadline = time.monotonic() + timeout_s
        while not self.ready and not self._build.ready and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.ready

    def run(self, constants: np.ndarray, n_steps: int, threads: int) -> np.ndarray:
        """``final`` after ``n_steps`` steps for every column of ``constants`` (n_in, n):
        (n_out, n)."""
        if n_steps < 0:
            raise ValueError(f"n_steps must be >= 0, got {n_steps}")
        q = np.asarray(constants, dtype=float)
        if q.ndim != 2 or q.shape[0] != self.n_in:
            raise ValueError(f"constants must be ({self.n_in}, n), got {q.shape}")
        n = q.shape[1]
        rows = np.ascontiguousarray(q.T)  # a point per row
        out = np.empty((n, self.n_out))

        def part(span: tuple[int, int]) -> int:
            lo, hi = span
            return self._driver(rows[lo:hi].ctypes.data, out[lo:hi].ctypes.data, hi - lo, n_steps)

        spans = parts(n, self.lanes, threads)
        # the other spans to the pool first, then the first (at least its share of the cost:
        # see parts) in this thread: a sleeping pool thread's wake-up (0.5 ms and more on a
        # virtual machine) then overlaps with work instead of adding to it
        others = [_executor().submit(part, span) for span in spans[1:]]
        flags = [part(spans[0])] + [f.result() for f in others]
        if any(flags):
            raise RuntimeError(f"the compiled steps library failed (flags {flags})")
        return out.T


GROUP_COST = 3.0
"""Cost of one lane group against one point run alone (about 2.9 for the batch's record
step on the development machine: 0.97 ms against 0.34 ms)."""


def parts(n: int, lanes: int, threads: int) -> list[tuple[int, int]]:
    """Contiguous ``(lo, hi)`` spans of ``n`` points for at most ``threads`` threads, of
    near-equal cost: whole lane groups first (``GROUP_COST`` each), then the points left
    over (cost 1 each), so that every span starts on a lane group."""
    lanes, threads = max(1, int(lanes)), max(1, int(threads))
    groups, rest = divmod(n, lanes) if lanes > 1 else (0, n)
    blocks = [(lanes, GROUP_COST)] * groups + [(1, 1.0)] * rest
    total = sum(cost for _, cost in blocks)
    spans, lo, hi, spent = [], 0, 0, 0.0
    for size, cost in blocks:
        hi += size
        spent += cost
        if spent >= total * (len(spans) + 1) / threads - 1e-9 and len(spans) < threads - 1:
            spans.append((lo, hi))
            lo = hi
    if hi > lo or not spans:
        spans.append((lo, hi))
    return [span for span in spans if span[1] > span[0]] or [(0, 0)]


_POOL: tuple[int, ThreadPoolExecutor] | None = None


def _executor() -> ThreadPoolExecutor:
    """This process's threads for ``run`` (made again in a forked child)."""
    global _POOL
    if _POOL is None or _POOL[0] != os.getpid():
        _POOL = (os.getpid(), ThreadPoolExecutor(8, thread_name_prefix="loopbend-points"))
    return _POOL[1]


_LIBRARIES: dict[tuple[str, str], Steps] = {}


def one_per_pair(
    libraries: dict[tuple[str, str], _L],
    make: Callable[[ca.Function, ca.Function], _L],
    step: ca.Function,
    final: ca.Function,
) -> _L | None:
    """The library ``make(step, final)`` kept in ``libraries`` (one per pair of function
    names and process, made at first use); None without a C compiler."""
    if not jit_available():
        return None
    key = (step.name(), final.name())
    if key not in libraries:
        libraries[key] = make(step, final)
    return libraries[key]


def library(step: ca.Function, final: ca.Function) -> Steps | None:
    """The steps library of ``(step, final)`` (built in the background at first use; see
    :func:`one_per_pair`)."""
    return one_per_pair(_LIBRARIES, Steps, step, final)
