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

Compilation takes 2 to 4 s per function, too long to happen inside a request. For step
counts marked hot (``mark_hot``, ``warm_up``) the C code is generated at once and compiled
by the system C compiler in a background process; until that process has finished, calls
run on CasADi's virtual machine (same results, several times slower), afterwards on the
compiled library. ``compiled=True`` compiles in the foreground (benchmarks, tests).
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from functools import lru_cache

import casadi as ca

from solver import jit
from solver import parameters as prm
from solver import rollout as ro
from solver.jit import build_function, jit_available

_LOG = logging.getLogger(__name__)

QUANTITIES = ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N")
"""Per-step outputs a calibration observes (``solver.rollout.OUTPUTS`` names)."""
SELECT_COLUMNS = 16
"""Steps picked per call of ``outputs_function`` (more steps: several calls)."""
CHUNK_STEPS = 100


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


def _roll(step: ca.Function, x0: ca.MX, c: ca.MX, n: int, with_outputs: bool) -> tuple:
    """Chunked ``mapaccum`` (constants broadcast per chunk): final augmented state, outputs."""
    chunk = min(n, CHUNK_STEPS)
    n_chunks, rest = divmod(n, chunk)
    xs = ca.MX.sym("xs", x0.shape[0])
    cs = ca.MX.sym("cs", c.shape[0])
    res = step.mapaccum(f"{step.name()}_chunk_steps", chunk)(xs, cs)
    res = res if isinstance(res, (list, tuple)) else [res]
    outs = [res[0][:, -1]] + ([ca.vec(res[1])] if with_outputs else [])
    chunk_f = ca.Function(f"{step.name()}_chunk", [xs, cs], outs)
    x, pieces = x0, []
    n_y = step.size1_out(1) if with_outputs else 0
    if n_chunks:
        res = chunk_f.mapaccum(f"{step.name()}_chunks", n_chunks)(x, c)
        res = res if isinstance(res, (list, tuple)) else [res]
        x = res[0][:, -1]
        if with_outputs:
            pieces.append(ca.reshape(res[1], n_y, chunk * n_chunks))
    if rest:
        res = step.mapaccum(f"{step.name()}_tail", rest)(x, c)
        res = res if isinstance(res, (list, tuple)) else [res]
        x = res[0][:, -1]
        if with_outputs:
            pieces.append(res[1])
    return x, (ca.horzcat(*pieces) if with_outputs else None)


class _Background:
    """A function on CasADi's virtual machine until its C code, compiled by the system C
    compiler in a background process, can be loaded (then the compiled library)."""

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self._process: subprocess.Popen | None = None
        self._library = ""
        compiler = shutil.which("gcc") or shutil.which("cc")
        if compiler is None:
            return
        try:
            directory = jit._jit_directory()
            name = function.name()
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            generator.add(function)
            generator.generate(directory + os.sep)
            self._library = os.path.join(directory, f"{name}.so")
            self._process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "solver.compiler_process",  # lowest priority, dies with this process
                    str(os.getpid()),
                    compiler,
                    "-O2",
                    "-shared",
                    "-fPIC",
                    os.path.join(directory, f"{name}.c"),
                    "-o",
                    self._library,
                    "-lm",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        except (OSError, RuntimeError) as exc:
            _LOG.warning("background compilation of %s not started: %s", function.name(), exc)
            self._process = None

    def get(self) -> ca.Function:
        """The compiled function once it is ready, else the virtual-machine one."""
        process = self._process
        if process is not None and process.poll() is not None:
            self._process = None
            if process.returncode == 0:
                try:
                    self.function = ca.external(self.function.name(), self._library)
                except RuntimeError as exc:
                    _LOG.warning("loading %s failed: %s", self._library, exc)
            else:
                _LOG.warning("compiling %s failed (exit %s)", self._library, process.returncode)
        return self.function

    @property
    def ready(self) -> bool:
        """True when the compiled library is in use (or no compilation is pending)."""
        self.get()
        return self._process is None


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
    _, out = _roll(step, x0, c, n_steps, True)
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
    x, _ = _roll(step, x0, c, n_steps, False)
    n_x = ro.STATE.size
    name = f"tangent_final_{n_steps}_{nd}" + ("_c" if compiled else "")
    return build_function(
        name,
        [p, b, dp, db],
        [x[:n_x], ca.reshape(x[n_x:], n_x, nd)],
        (["params", "bends_rad", "dparams", "dbends"], ["state", "derivatives"]),
        compiled,
    )
