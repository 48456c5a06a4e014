"""Tangent-linear rollout: per-step outputs and their derivatives along given directions.

The step ``x+ = f(x, q)`` is carried with the tangent ``S = dx/ds`` (state x directions):
``S+ = f_x S + f_q dq``, and the outputs with ``dy = y_x S + y_q dq``, where
``dq = (dq/dparams) dparams + (dq/dbends) dbends`` is the direction of the per-evaluation
constants (computed once, outside the steps). One compiled N-step pass gives the outputs
and their exact directional derivatives (forward-mode AD, as in ``solver.forward.sensitivity``,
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
counts marked hot (``mark_hot``, ``warm_up``) where the lane libraries below cannot be
made (they do the same work faster), the C code is generated at once and the
library comes from the machine's shared build cache (``solver.engine.build_cache``), where one
process compiles it with the system C compiler in the background; until it is there,
calls run on CasADi's virtual machine (the same numbers, about 5 times slower), afterwards
on the compiled library. ``compiled=True`` compiles in the foreground (benchmarks, tests).

Faster, for any step count: :func:`quantities_library` and :func:`final_state_library`, the
step's tangent-linear map with the directions as lanes (``solver.engine.tangents``; one
lane group per run computes the value once and four directions), which the calibration
and :func:`final_directions` (the answer's sensitivity) use once built.
"""

from __future__ import annotations

import logging
import time
from functools import lru_cache

import casadi as ca
import numpy as np

from solver.engine import jit, steps, tangents
from solver.engine.background_build import Background
from solver.engine.jit import build_function, jit_available
from solver.engine.source_key import source_key
from solver.forward import rollout as ro
from solver.model import parameters as prm

_LOG = logging.getLogger(__name__)

QUANTITIES = ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N")
"""Per-step outputs a calibration observes (``solver.forward.rollout.OUTPUTS`` names)."""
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
    calibration of up to 3 parameters and the answer's sensitivity use (the lane libraries;
    the tangent rollouts compiled only where there are none); with ``build``, compile them
    now instead (about 3 s each)."""
    mark_hot(n_steps)
    start_directions_build()
    compiled = True if build else None
    outputs_function(n_steps, 3, compiled)
    final_function(n_steps, 7, compiled)
    quantities_library(), final_state_library()  # one each for every step count
    if build:
        for lib in (quantities_library(), final_state_library()):
            if lib is not None:
                lib.wait(600.0)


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


def _constant_symbols(nd: int) -> tuple[ca.MX, ...]:
    """``(params, bends_rad, dparams, dbends, constants, their directions (n_q x nd))``, MX:
    the rollout's constants and their forward-mode derivatives along ``nd`` directions."""
    p = ca.MX.sym("params", prm.PARAMS.size)
    b = ca.MX.sym("bends_rad", prm.BENDS.size)
    dp = ca.MX.sym("dparams", prm.PARAMS.size, nd)
    db = ca.MX.sym("dbends", prm.BENDS.size, nd)
    q = ro.derived_function()(p, b)
    dq = ca.jtimes(q, ca.vertcat(p, b), ca.vertcat(dp, db))
    return p, b, dp, db, q, dq


def _constants(nd: int) -> tuple[ca.MX, ...]:
    p, b, dp, db, q, dq = _constant_symbols(nd)
    return p, b, dp, db, ca.vertcat(q, ca.vec(dq))


@lru_cache(maxsize=16)
def _background(kind: str, n_steps: int, nd: int) -> Background:
    build = _outputs if kind == "outputs" else _final
    return Background(build(n_steps, nd, False))


_FOREGROUND: dict[tuple[str, int, int], ca.Function] = {}


def _lanes(kind: str) -> tangents.Tangents | None:
    """The lane library that does the work of ``kind`` (None where there is none)."""
    return quantities_library() if kind == "outputs" else final_state_library()


def _pick(kind: str, n_steps: int, nd: int, compiled: bool | None) -> ca.Function:
    n_steps, nd = int(n_steps), int(nd)
    build = _outputs if kind == "outputs" else _final
    if compiled is None:
        if (kind, n_steps, nd) in _FOREGROUND:  # compiled already (warm_up(build=True))
            return _FOREGROUND[(kind, n_steps, nd)]
        if not should_compile(n_steps) or _lanes(kind) is not None:
            # the lane library serves hot step counts: no second compiled copy (its C code
            # alone, 5 to 11 MB, takes seconds to generate)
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


def _rolled(n_steps: int, nd: int, with_outputs: bool) -> tuple[list[ca.MX], ca.MX, ca.MX]:
    """``([params, bends_rad, dparams, dbends], final augmented state, per-step outputs)``
    of the tangent step rolled over ``n_steps`` from zero (MX)."""
    p, b, dp, db, c = _constants(nd)
    step = _augmented_step(nd, with_outputs)
    x0 = ca.MX(ca.DM.zeros(ro.STATE.size * (1 + nd)))
    x, out = steps.roll(step, x0, c, n_steps, with_outputs)
    return [p, b, dp, db], x, out


@lru_cache(maxsize=8)
def _outputs(n_steps: int, nd: int, compiled: bool) -> ca.Function:
    inputs, _, out = _rolled(n_steps, nd, True)
    select = ca.MX.sym("select", n_steps, SELECT_COLUMNS)
    picked = ca.mtimes(out, select)
    n_q = len(QUANTITIES)
    name = f"tangent_outputs_{n_steps}_{nd}" + ("_c" if compiled else "")
    return build_function(
        name,
        [*inputs, select],
        [picked[:n_q, :], picked[n_q:, :]],
        (["params", "bends_rad", "dparams", "dbends", "select"], ["values", "derivatives"]),
        compiled,
    )


def final_function(n_steps: int, nd: int, compiled: bool | None = None) -> ca.Function:
    """See the module docstring; ``compiled`` as :func:`outputs_function`."""
    return _pick("final", n_steps, nd, compiled)


@lru_cache(maxsize=8)
def _final(n_steps: int, nd: int, compiled: bool) -> ca.Function:
    inputs, x, _ = _rolled(n_steps, nd, False)
    n_x = ro.STATE.size
    name = f"tangent_final_{n_steps}_{nd}" + ("_c" if compiled else "")
    return build_function(
        name,
        inputs,
        [x[:n_x], ca.reshape(x[n_x:], n_x, nd)],
        (["params", "bends_rad", "dparams", "dbends"], ["state", "derivatives"]),
        compiled,
    )


@lru_cache(maxsize=1)
def _value_functions() -> tuple[ca.Function, ca.Function, ca.Function]:
    """(the step on its state alone, the quantities ``QUANTITIES`` of a step from the state
    before it, the state itself), SX: the value functions whose tangent directions run as
    lanes (``solver.engine.tangents``)."""
    step = ro.step_function()
    z = ca.SX.sym("state", ro.STATE.size)
    q = ca.SX.sym("constants", step.size1_in(1))
    z_next, y = step(z, q)
    quantities = ca.vertcat(*[y[ro.OUTPUTS[name]] for name in QUANTITIES])
    return (
        ca.Function("rollout_state_step", [z, q], [z_next]),
        ca.Function("rollout_step_quantities", [z, q], [quantities]),
        ca.Function("rollout_final_state", [z, q], [z]),
    )


def quantities_library() -> tangents.Tangents | None:
    """Compiled library of ``QUANTITIES`` after a step with their directions as lanes (run
    ``k - 1`` steps for the values after step ``k``); None without a C compiler. One library
    for every step count, built in the background at first use."""
    state_step, quantities, _ = _value_functions()
    return tangents.library(state_step, quantities)


def final_state_library() -> tangents.Tangents | None:
    """Compiled library of the final state with its directions as lanes (see
    :func:`quantities_library`)."""
    state_step, _, state = _value_functions()
    return tangents.library(state_step, state)


@lru_cache(maxsize=8)
def constant_directions(nd: int) -> ca.Function:
    """``(params, bends_rad, dparams (P x nd), dbends (2 x nd)) -> (constants, their
    directions (n_q x nd))``: the rollout's constants and their forward-mode derivatives,
    the inputs of the lane libraries (virtual machine)."""
    p, b, dp, db, q, dq = _constant_symbols(nd)
    return ca.Function(
        f"constant_directions_{nd}",
        [p, b, dp, db],
        [q, dq],
        ["params", "bends_rad", "dparams", "dbends"],
        ["constants", "directions"],
    )


_CONSTANT_BUILDS: dict[int, Background] = {}
"""The compiled constants' directions by width (3, 7), once :func:`start_directions_build`
has run in this process."""


def start_directions_build() -> None:
    """Load, or start compiling in the background, :func:`constant_directions` of 3 and 7
    directions, found in the build cache by the solver's source key (no C generated when
    they are there; generating it takes 1.3 s for 3 directions and 3.9 s for 7)."""
    if not jit_available():
        return
    for width in (3, 7):
        if width not in _CONSTANT_BUILDS:
            _CONSTANT_BUILDS[width] = Background(constant_directions(width), key=source_key())


def wait_directions_build(timeout_s: float) -> bool:
    """Wait (at most ``timeout_s``) until the builds :func:`start_directions_build` started are
    loaded; True if they are (False also without a compiler)."""
    deadline = time.monotonic() + timeout_s
    while not (_CONSTANT_BUILDS and all(b.loaded for b in _CONSTANT_BUILDS.values())):
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.2)
    return True


def lane_inputs(
    params: np.ndarray, bends_rad: np.ndarray, dparams: np.ndarray, dbends: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(constants (n_q,), directions (nd, n_q)) of :func:`constant_directions`, NumPy: through
    the compiled function of 3 or 7 directions (the columns padded with zeros) once it is
    loaded (:func:`start_directions_build`), else on CasADi's virtual machine. The same
    numbers bit for bit: each direction is its own column of the same operations
    (``tests/model/test_tangent_constants.py``)."""
    nd = np.shape(dparams)[1]
    build = _CONSTANT_BUILDS.get(direction_buckets(nd)) if nd <= 7 else None
    if build is not None and build.loaded:
        width = direction_buckets(nd)
        dp = np.zeros((np.shape(dparams)[0], width))
        db = np.zeros((np.shape(dbends)[0], width))
        dp[:, :nd], db[:, :nd] = dparams, dbends
        q, dq = build.get()(params, bends_rad, dp, db)
        return q.full().ravel(), dq.full()[:, :nd].T
    q, dq = constant_directions(nd)(params, bends_rad, dparams, dbends)
    return q.full().ravel(), dq.full().T


def final_directions(
    n_steps: int,
    params: np.ndarray,
    bends_rad: np.ndarray,
    dparams: np.ndarray,
    dbends: np.ndarray,
    compiled: bool | None = None,
) -> np.ndarray:
    """d final state / d direction (STATE x nd) along the columns of ``dparams`` and
    ``dbends``: through :func:`final_state_library` once it is built (unless ``compiled``
    is False), else :func:`final_function` (``compiled`` as there)."""
    lib = final_state_library() if compiled is not False else None
    if lib is not None and lib.ready:
        q, dq = lane_inputs(params, bends_rad, dparams, dbends)
        _, derivatives = lib.run(q[:, None], dq[:, :, None], int(n_steps))
        return derivatives[:, :, 0].T
    nd = np.shape(dparams)[1]
    _, d_state = final_function(n_steps, nd, compiled)(params, bends_rad, dparams, dbends)
    return d_state.full()
