"""One CasADi function over many points on the system's threads, through its compiled library.

``library(function)`` compiles ``function`` (one dense column in, one dense column out)
into the shared build cache (``solver.background_build``) together with a small C driver
that evaluates it point after point with work arrays of its own. ``Library.run(inputs,
threads)`` splits the points (columns) over ``threads`` Python threads, each calling the
driver through ``ctypes``, which releases the interpreter lock, so the threads compute at
the same time. The numbers are the function's own, bit for bit (tested against CasADi's
``map``). CasADi's own ``map(..., "thread", 2)`` shared the two cores of the development
machine far worse (1.2x to 1.6x against 1.8x to 1.9x here). ``ready`` is False until the
library is built (about half a second for the batch's record steps; ``wait`` waits for
it); if the build fails, callers fall back to CasADi's virtual machine.
"""

from __future__ import annotations

import ctypes
import time
from concurrent.futures import ThreadPoolExecutor

import casadi as ca
import numpy as np

from solver.background_build import Background
from solver.jit import jit_available

_DRIVER = r"""

#include <stdlib.h>
CASADI_SYMBOL_EXPORT int loopbend_points(const casadi_real* in, casadi_real* out, int n,
                                         int n_in, int n_out) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  int flag = 0;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  NAME_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = malloc(sizeof(casadi_real*) * (sz_arg > 1 ? sz_arg : 1));
  res = malloc(sizeof(casadi_real*) * (sz_res > 1 ? sz_res : 1));
  iw = malloc(sizeof(casadi_int) * (sz_iw > 1 ? sz_iw : 1));
  w = malloc(sizeof(casadi_real) * (sz_w > 1 ? sz_w : 1));
  if (!arg || !res || !iw || !w) flag = -1;
  for (int k = 0; k < n && !flag; ++k) {
    arg[0] = in + (size_t)k * n_in;
    res[0] = out + (size_t)k * n_out;
    flag = NAME(arg, res, iw, w, 0);
  }
  free(arg); free(res); free(iw); free(w);
  return flag;
}
"""


class Library:
    """``function`` compiled with the point driver; ``run`` once ``ready``."""

    def __init__(self, function: ca.Function) -> None:
        if function.n_in() != 1 or function.n_out() != 1:
            raise ValueError("a points library takes a function of one input and one output")
        self.n_in, self.n_out = function.size1_in(0), function.size1_out(0)
        self._build = Background(function, _DRIVER.replace("NAME", function.name()))
        self._driver = None

    @property
    def ready(self) -> bool:
        """True once the compiled library is loaded (never without a C compiler)."""
        if self._driver is None and self._build.ready and self._build.path:
            if self._build.get().class_name() != "External":
                return False  # the build failed: stay on CasADi's map
            driver = ctypes.CDLL(self._build.path).loopbend_points
            driver.argtypes = [ctypes.c_void_p, ctypes.c_void_p] + [ctypes.c_int] * 3
            driver.restype = ctypes.c_int
            self._driver = driver
        return self._driver is not None

    def wait(self, timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) while the library is being built; True if ready."""
        deadline = time.monotonic() + timeout_s
        while not self.ready and not self._build.ready and time.monotonic() < deadline:
            time.sleep(0.02)
        return self.ready

    def run(self, inputs: np.ndarray, threads: int) -> np.ndarray:
        """The function at every column of ``inputs`` (n_in, n): (n_out, n)."""
        n = inputs.shape[1]
        rows = np.ascontiguousarray(np.asarray(inputs, dtype=float).T)  # a point per row
        out = np.empty((n, self.n_out))
        bounds = np.linspace(0, n, max(1, min(int(threads), n)) + 1).astype(int)
        parts = [(lo, hi) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True) if hi > lo]

        def part(span: tuple[int, int]) -> int:
            lo, hi = span
            return self._driver(
                rows[lo:hi].ctypes.data, out[lo:hi].ctypes.data, hi - lo, self.n_in, self.n_out
            )

        if len(parts) == 1:
            flags = [part(parts[0])]
        else:
            with ThreadPoolExecutor(len(parts)) as pool:
                flags = list(pool.map(part, parts))
        if any(flags):
            raise RuntimeError(f"the compiled points library failed (flags {flags})")
        return out.T


_LIBRARIES: dict[str, Library] = {}


def library(function: ca.Function) -> Library | None:
    """The points library of ``function`` (one per function name and process, built in the
    background at first use); None without a C compiler."""
    if not jit_available():
        return None
    name = function.name()
    if name not in _LIBRARIES:
        _LIBRARIES[name] = Library(function)
    return _LIBRARIES[name]
