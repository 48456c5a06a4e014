"""Tangent-linear rollout: per-step outputs and their derivatives along given directions.

The step ``x+ = f(x, q)`` is carried with the tangent ``S = dx/ds`` (state x directions):
``S+ = f_x S + f_q dq``, and the outputs with ``dy = y_x S + y_q dq``, where
``dq = (dq/dparams) dparams + (dq/dbends) dbends`` is the direction of the per-evaluation
constants (computed once, outside the steps). One compiled N-step pass gives the outputs
and their exact directional derivatives (forward-mode AD, as in ``solver.sensitivity``,
but along any directions in the parameters and the bends, e.g. the columns of
``d params / d theta`` of a calibration).

``outputs_function(n, nd)``: ``(params, bends_rad, dparams (P x nd), dbends (2 x nd),
select (n x K)) -> (values (Q x K), derivatives (Q nd x K))`` for the quantities
``QUANTITIES`` at the steps the 0/1 columns of ``select`` pick (row ``k - 1`` = after step
``k``); derivatives row ``Q d + i`` = d quantity i / d direction d.

``final_function(n, nd)``: ``(params, bends_rad, dparams, dbends) -> (final state,
d final state (STATE x nd))`` without per-step outputs (cheapest, for the answer's
sensitivity).

Compilation takes 25 s to minutes per function, far too long for a request. For step
counts marked hot (``mark_hot``, ``warm_up``) the C code is generated at once and the
library comes from the machine's shared build cache (``solver.build_cache``), where one
process compiles it with the system C compiler in the background; until it is there,
calls run on CasADi's virtual machine (the same numbers, about 5 times slower), afterwards
on the compiled library. ``compiled=True`` compiles in the foreground (benchmarks, tests).
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from functools import lru_cache

import casadi as ca

from solver import build_cache, jit, steps
from solver import parameters as prm
from solver import rollout as ro
from solver.jit import build_function, jit_available

_LOG = logging.getLogger(__name__)

QUANTITIES = ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N")
"""Per-step outputs a calibration observes (``solver.rollout.OUTPUTS`` names)."""
SELECT_COLUMNS = 16
"""Steps picked per call of ``outputs_function`` (more steps: several calls)."""


_HOT: set[int] = set()


def mark_hot(n_steps: int) -> None:
    """Compile the tangent functions for ``n_steps`` from now on (in the background, where
    a compiler exists); other step counts run on CasADi's virtual machine."""
    _HOT.add(int(n_steps))


def should_compile(n_steps: int) -> bool:
    """True for step counts marked hot, with a C compiler available."""
    return jit_available() and int(n_steps) in _HOT


def warm_up(n_steps: int = 1500, build: bool = False) -> None:
    """Mark ``n_steps`` hot and start compiling, in the background, the functions a
    calibration of up to 3 parameters and the answer's sensitivity use; with ``build``,
    compile them now instead (about 3 s each)."""
    mark_hot(n_steps)
    compiled = True if build else None
    outputs_function(n_steps, 3, compiled)
    final_function(n_steps, 7, compiled)


def direction_buckets(n_directions: int) -> int:
    """Number of directions of the function to use for ``n_directions`` (3 or 7, padded)."""
    if n_directions <= 3:
        return 3
    if n_directions <= 7:
        return 7
    raise ValueError(f"at most 7 directions, got {n_directions}")


@lru_cache(maxsize=4)
def _augmented_step(nd: int, with_outputs: bool) -> ca.Function:
    step = ro.step_function()
    n_q, n_x = step.size1_in(1), ro.STATE.size
    x = ca.SX.sym("x", n_x)
    s = ca.SX.sym("s", n_x, nd)
    q = ca.SX.sym("q", n_q)
    dq = ca.SX.sym("dq", n_q, nd)
    x_next, y = step(x, q)
    z, dz = ca.vertcat(x, q), ca.vertcat(s, dq)
    out = [ca.vertcat(x_next, ca.vec(ca.jtimes(x_next, z, dz)))]
    if with_outputs:
        y = ca.vertcat(*[y[ro.OUTPUTS[name]] for name in QUANTITIES])
        out.append(ca.vertcat(y, ca.vec(ca.jtimes(y, z, dz))))
    return ca.Function(
        f"tangent_step_{nd}", [ca.vertcat(x, ca.vec(s)), ca.vertcat(q, ca.vec(dq))], out
    )


def _constants(nd: int) -> tuple[ca.MX, ...]:
    p = ca.MX.sym("params", prm.PARAMS.size)
    b = ca.MX.sym("bends_rad", prm.BENDS.size)
    dp = ca.MX.sym("dparams", prm.PARAMS.size, nd)
    db = ca.MX.sym("dbends", prm.BENDS.size, nd)
    q = ro.derived_function()(p, b)
    dq = ca.jtimes(q, ca.vertcat(p, b), ca.vertcat(dp, db))
    return p, b, dp, db, ca.vertcat(q, ca.vec(dq))


BACKGROUND_FLAGS = ["-O1", "-shared", "-fPIC"]
"""Compiler flags of the background builds. ``-O1`` builds the 4.6 MB of C of
``tangent_outputs_1500_3`` in 24 s and the 9 MB of ``tangent_final_1500_7`` in 59 s
(``-O2``: 182 s for the first alone); the first then runs in 10.7 ms, against 49 ms on the
virtual machine and 5.7 ms at ``-O2`` (quiet 2-core machine)."""


class _Background:
    """A function on CasADi's virtual machine until its compiled library, from the shared
    cache (``solver.build_cache``) or built there by the system C compiler in a background
    process, can be loaded. ``path``: the library's place in the cache ("" without one)."""

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self.path = ""
        self._process: subprocess.Popen | None = None
        self._pending = False
        self._taken_over = False
        self._compiler = shutil.which("gcc") or shutil.which("cc")
        if self._compiler is None:
            return
        try:
            directory = jit._jit_directory()
            name = function.name()
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(function)
            generator.generate(directory + os.sep)
            self._source = os.path.join(directory, f"{name}.c")
            with open(self._source, "rb") as f:
                source = f.read()
            shared = build_cache.cache_directory() or directory
            command = [os.path.basename(self._compiler), *BACKGROUND_FLAGS, "-lm"]
            self.path = build_cache.library_path(shared, name, source, command)
        except (OSError, RuntimeError) as exc:
            _LOG.warning("background compilation of %s not started: %s", function.name(), exc)
            return
        self._pending = True
        self._start()

    def _start(self) -> None:
        """Load the cached library, or compile it if no live process is doing so."""
        if os.path.exists(self.path) and self._load():
            return
        if not build_cache.try_lock(self.path):
            return  # another process compiles it: load it when it appears
        built = f"{self.path}.part-{os.getpid()}"
        try:
            self._process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "solver.compiler_process",  # lowest priority, dies with this process
                    str(os.getpid()),
                    "--install",
                    built,
                    self.path,
                    self._compiler,
                    *BACKGROUND_FLAGS,
                    self._source,
                    "-o",
                    built,
                    "-lm",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        except OSError as exc:
            build_cache.release(self.path)
            self._pending = False
            _LOG.warning("background compilation of %s not started: %s", self.path, exc)

    def _load(self) -> bool:
        self._pending = False
        try:
            self.function = ca.external(self.function.name(), self.path)
        except RuntimeError as exc:
            _LOG.warning("loading %s failed: %s", self.path, exc)
            return False
        return True

    def get(self) -> ca.Function:
        """The compiled function once it is ready, else the virtual-machine one."""
        if not self._pending:
            return self.function
        process = self._process
        if process is not None:
            if process.poll() is None:
                return self.function
            self._process = None
            if process.returncode != 0:
                _LOG.warning("compiling %s failed (exit %s)", self.path, process.returncode)
                self._pending = False
                return self.function
        if os.path.exists(self.path):
            self._load()
        elif process is None and not self._taken_over and not build_cache.holder_alive(self.path):
            self._taken_over = True  # the process that compiled it died: compile it here
            self._start()
        return self.function

    @property
    def compiling(self) -> bool:
        """True while this process's own compiler runs."""
        return self._process is not None and self._process.poll() is None

    @property
    def ready(self) -> bool:
        """True when the compiled library is in use (or none is coming)."""
        self.get()
        return not self._pending


@lru_cache(maxsize=16)
def _background(kind: str, n_steps: int, nd: int) -> _Background:
    build = _outputs if kind == "outputs" else _final
    return _Background(build(n_steps, nd, False))


_FOREGROUND: dict[tuple[str, int, int], ca.Function] = {}


def _pick(kind: str, n_steps: int, nd: int, compiled: bool | None) -> ca.Function:
    n_steps, nd = int(n_steps), int(nd)
    build = _outputs if kind == "outputs" else _final
    if compiled is None:
        if (kind, n_steps, nd) in _FOREGROUND:  # compiled already (warm_up(build=True))
            return _FOREGROUND[(kind, n_steps, nd)]
        if not should_compile(n_steps):
            return build(n_steps, nd, False)
        return _background(kind, n_steps, nd).get()
    function = build(n_steps, nd, bool(compiled) and jit_available())
    if compiled and jit.is_compiled(function):
        _FOREGROUND[(kind, n_steps, nd)] = function
    return function


def outputs_function(n_steps: int, nd: int, compiled: bool | None = None) -> ca.Function:
    """See the module docstring. ``compiled`` None: compiled in the background for hot step
    counts (VM meanwhile), VM otherwise; True: compiled now; False: VM."""
    return _pick("outputs", n_steps, nd, compiled)


@lru_cache(maxsize=8)
def _outputs(n_steps: int, nd: int, compiled: bool) -> ca.Function:
    p, b, dp, db, c = _constants(nd)
    step = _augmented_step(nd, True)
    x0 = ca.MX(ca.DM.zeros(ro.STATE.size * (1 + nd)))
    _, out = steps.roll(step, x0, c, n_steps, True)
    select = ca.MX.sym("select", n_steps, SELECT_COLUMNS)
    picked = ca.mtimes(out, select)
    n_q = len(QUANTITIES)
    name = f"tangent_outputs_{n_steps}_{nd}" + ("_c" if compiled else "")
    return build_function(
        name,
        [p, b, dp, db, select],
        [picked[:n_q, :], picked[n_q:, :]],
        (["params", "bends_rad", "dparams", "dbends", "select"], ["values", "derivatives"]),
        compiled,
    )


def final_function(n_steps: int, nd: int, compiled: bool | None = None) -> ca.Function:
    """See the module docstring; ``compiled`` as :func:`outputs_function`."""
    return _pick("final", n_steps, nd, compiled)


@lru_cache(maxsize=8)
def _final(n_steps: int, nd: int, compiled: bool) -> ca.Function:
    p, b, dp, db, c = _constants(nd)
    step = _augmented_step(nd, False)
    x0 = ca.MX(ca.DM.zeros(ro.STATE.size * (1 + nd)))
    x, _ = steps.roll(step, x0, c, n_steps, False)
    n_x = ro.STATE.size
    name = f"tangent_final_{n_steps}_{nd}" + ("_c" if compiled else "")
    return build_function(
        name,
        [p, b, dp, db],
        [x[:n_x], ca.reshape(x[n_x:], n_x, nd)],
        (["params", "bends_rad", "dparams", "dbends"], ["state", "derivatives"]),
        compiled,
    )
