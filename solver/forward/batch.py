"""Many forward runs as one vectorised CasADi evaluation (the bend map, sweeps, robust checks).

``final_records(params, bends_rad, n_steps)`` runs the rollout of ``solver.forward.rollout`` for
every
column of ``params`` (the ``solver.model.parameters.PARAMS`` layout; one column is broadcast) and
``bends_rad`` (``BENDS`` layout): the compiled record steps over all columns at once,
through the steps library of ``solver.engine.points`` (four points at a time in vector
instructions, on ``threads`` threads; CasADi's virtual machine, mapped, without a C
compiler). Each point gives what ``solver.forward.simulate.simulate`` reports as its final
record: the rollout outputs (``OUTPUTS`` layout) at the last completed step, the steps
completed, whether the space closed, and the same divergence verdict
(``solver.forward.divergence``). Signs as MODEL.md 1. The steps carry the record instead of keeping
every step's outputs, and run compiled.

Evaluation is in chunks of ``chunk`` points (default all in one) so that a long batch can
report progress through ``progress(done, total)``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from solver.engine import steps
from solver.engine.jit import jit_available
from solver.engine.points import library as points_library
from solver.forward import divergence
from solver.forward import rollout as ro
from solver.model import parameters as prm

Progress = Callable[[int, int], None]
"""``progress(points_done, points_total)``, called after every chunk."""

_ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


def default_threads() -> int:
    """Threads of one evaluation: both cores of a two-core machine, at most 2 by default."""
    return max(1, min(2, os.cpu_count() or 1))


_EXTRA = ("started", "closed_steps", "turned_deg", "total", "tip_prev", "rotation_prev")
_EXTRA += ("tip_change_prev", "rotation_change_prev", "tip_reversals", "rotation_reversals")
"""Carry entries after the state and the record (``_record_step``)."""
_AT = {name: k for k, name in enumerate(_EXTRA)}


@lru_cache(maxsize=2)
def _record_step() -> ca.Function:
    """One rollout step that also carries the record (``(state, carry), constants ->
    (state, carry)``), so that a run keeps no per-step outputs.

    Carry (``_EXTRA``): the outputs of the last completed step (``OUTPUTS`` layout; the
    first step's when the space closed before it), a started flag, the count of closed
    steps, the largest |tip| or |rotation| so far (deg), the sum of every output so far,
    and what ``solver.forward.divergence.reversals`` counts: the previous tip and rotation, their
    previous changes and the counts of reversed changes.
    """
    step = ro.step_function()
    n_x, n_y = ro.N_STATE, ro.N_OUTPUT
    z = ca.SX.sym("z", n_x + n_y + len(_EXTRA))
    q = ca.SX.sym("constants", step.size1_in(1))
    x, y_rec = z[:n_x], z[n_x : n_x + n_y]
    e = {name: z[n_x + n_y + k] for name, k in _AT.items()}
    x_next, y = step(x, q)
    closed = y[ro.OUTPUTS["closed"]]
    keep = ca.logic_and(closed, e["started"])  # a closed step after the first keeps it
    y_next = ca.vertcat(*[ca.if_else(keep, y_rec[k], y[k]) for k in range(n_y)])
    tip, rotation = y[_ANGLES[0]], y[_ANGLES[1]]
    nxt = {
        "started": 1.0,
        "closed_steps": e["closed_steps"] + closed,
        "turned_deg": ca.fmax(e["turned_deg"], ca.fmax(ca.fabs(tip), ca.fabs(rotation))),
        "total": e["total"] + ca.sum1(y),
        "tip_prev": tip,
        "rotation_prev": rotation,
    }
    floor = divergence.REVERSAL_FLOOR_DEG
    for name, value in (("tip", tip), ("rotation", rotation)):
        change, before = value - e[f"{name}_prev"], e[f"{name}_change_prev"]
        reversed_ = ca.logic_and(
            change * before < 0, ca.logic_and(ca.fabs(change) > floor, ca.fabs(before) > floor)
        )
        nxt[f"{name}_change_prev"] = change
        nxt[f"{name}_reversals"] = e[f"{name}_reversals"] + reversed_
    z_next = ca.vertcat(x_next, y_next, *[nxt[name] for name in _EXTRA])
    return ca.Function("record_step", [z, q], [z_next], ["carry", "constants"], ["carry_next"])


@lru_cache(maxsize=1)
def _record_final() -> ca.Function:
    """``(carry, constants) -> (carry, step Jacobian)``: the carry after the last step
    followed by the step Jacobian at its state (7 x 7, column-major, dense)."""
    step = _record_step()
    z = ca.MX.sym("carry", step.size1_in(0))
    q = ca.MX.sym("constants", step.size1_in(1))
    jac = ro.step_jacobian_function()(z[: ro.N_STATE], q)
    return ca.Function("record_final", [z, q], [ca.vertcat(z, ca.densify(ca.vec(jac)))])


@lru_cache(maxsize=8)
def _record_steps(n_steps: int) -> ca.Function:
    """``constants -> final carry`` of ``n_steps`` record steps from the unloaded start
    (``solver.engine.steps.roll``), on CasADi's virtual machine: the fallback of the compiled
    steps library (``solver.engine.points``, which runs ``_record_step`` and ``_record_final``).

    The record is the rollout's output column (``OUTPUTS`` layout) of the last completed
    step, as ``simulate`` reports it: a step that would close the space is not taken and
    sets ``closed`` from then on, so the last completed step is the one before the first
    closed one. A run closed before its first step gives the start (zero displacement, zero
    angles) with the first step's forces. The checksum (sum of every output, plus the final
    state) is finite exactly when the whole run is. After the carry: the step Jacobian at
    the final state (7 x 7, column-major), for the overshoot factor (``_record_final``).
    """
    step = _record_step()
    q = ca.MX.sym("constants", step.size1_in(1))
    z, _ = steps.roll(step, ca.MX(ca.DM.zeros(step.size1_in(0))), q, n_steps)
    return ca.Function(
        f"record_steps_{n_steps}", [q], [_record_final()(z, q)], ["constants"], ["carry"]
    )


LIBRARY_WAIT_S = 120.0
"""Longest wait for the compiled steps library while it is being built (it takes about
two seconds; a loaded machine is slower)."""


@lru_cache(maxsize=32)
def _mapped(n_steps: int, points: int, threads: int) -> ca.Function:
    """``_record_steps`` on CasADi's virtual machine, mapped over ``points`` runs (without a
    C compiler, or when the compiled library could not be built)."""
    f = _record_steps(n_steps)
    return f.map(points, "thread", threads) if threads > 1 else f.map(points)


def _run_steps(
    n_steps: int, compiled: bool, q: np.ndarray, threads: int
) -> tuple[np.ndarray, bool]:
    """The final carry of every run (columns of ``q``) and whether it ran compiled: through
    the compiled steps library on ``threads`` threads (``solver.engine.points``, waited for while
    it is built), else CasADi's virtual machine."""
    lib = points_library(_record_step(), _record_final()) if compiled else None
    if lib is not None and lib.wait(LIBRARY_WAIT_S):
        return lib.run(q, n_steps, threads), True
    return _mapped(n_steps, q.shape[1], threads)(q).full(), False


@lru_cache(maxsize=32)
def _mapped_constants(points: int, threads: int) -> ca.Function:
    f = ro.derived_function()
    return f.map(points, "thread", threads) if threads > 1 else f.map(points)


def constants(params: np.ndarray, bends: np.ndarray, threads: int) -> np.ndarray:
    """The per-evaluation constants of every run, (constants, n), from ``params`` (one
    column, broadcast, or n columns) and ``bends`` (2, n).

    One parameter column with the bent rest shape off
    (``solver.forward.rollout.bends_enter_as_entries``): computed once, the two bend rows set per
    run.
    Otherwise: ``derived_function`` mapped over the columns.
    """
    n = bends.shape[1]
    if params.ndim == 1 and ro.bends_enter_as_entries(params):
        q0 = ro.derived_function()(params, np.zeros(prm.N_BENDS)).full()
        return ro.set_bend_rows(np.repeat(q0, n, axis=1), bends)
    p = np.repeat(params.reshape(-1, 1), n, axis=1) if params.ndim == 1 else params
    return _mapped_constants(n, threads)(p, bends).full()


FIELDS = (
    "tip_deg",
    "rotation_deg",
    "mesial_mm",
    "buccal_mm",
    "extrusion_mm",
    "net_force_N",
    "friction_N",
)
"""The ``OUTPUTS`` entries a record reports, in this order."""


@dataclass(frozen=True)
class Records:
    """Final records of ``n`` runs; arrays of shape (n,), signs as MODEL.md 1."""

    tip_deg: np.ndarray
    rotation_deg: np.ndarray
    mesial_mm: np.ndarray
    buccal_mm: np.ndarray
    extrusion_mm: np.ndarray
    net_force_N: np.ndarray
    friction_N: np.ndarray
    steps_completed: np.ndarray
    closed_space: np.ndarray
    error: list[str | None]
    """None for a valid run, else why the run has no physical meaning (values then NaN)."""
    compiled: bool
    threads: int
    outputs: np.ndarray
    """(N_OUTPUT, n): every rollout output (``OUTPUTS`` layout) at each run's last completed
    step, NaN for an invalid run."""

    def __len__(self) -> int:
        return len(self.error)


def overshoot_factors(jacobians: np.ndarray) -> np.ndarray:
    """Per point, the largest ``|lambda|`` over the eigenvalues with negative real part of
    its step Jacobian (0 if none); ``jacobians`` (n, 7, 7). As
    ``solver.forward.rollout.overshoot_factor``.
    """
    eig = np.linalg.eigvals(jacobians)
    return np.where(eig.real < 0.0, np.abs(eig), 0.0).max(axis=1)


def _verdicts(
    jacobians: np.ndarray,
    turned: np.ndarray,
    checksum: np.ndarray,
    flips: np.ndarray,
    done: np.ndarray,
) -> list[str | None]:
    """``solver.forward.divergence.verdict`` per point (None = valid)."""
    n = len(turned)
    finite = np.isfinite(jacobians).all(axis=(1, 2))
    overshoot = np.full(n, np.inf)
    overshoot[finite] = overshoot_factors(jacobians[finite])
    return [
        divergence.verdict(
            math.isfinite(checksum[k]),
            float(turned[k]),
            int(round(flips[k])),
            int(round(done[k])),
            float(overshoot[k]),
        )
        for k in range(n)
    ]


def final_records(
    params: np.ndarray,
    bends_rad: np.ndarray,
    n_steps: int,
    *,
    threads: int | None = None,
    chunk: int | None = None,
    compiled: bool | None = None,
    progress: Progress | None = None,
    run_constants: np.ndarray | None = None,
) -> Records:
    """Final records of the runs ``(params[:, k], bends_rad[:, k])``, ``n_steps`` each.
    ``run_constants``: the runs' constants ``constants(params, bends_rad)``, (constants, n),
    when the caller has them already (they are not computed again).

    ``params`` (N_PARAMS,) or (N_PARAMS, n); ``bends_rad`` (2, n). One mapped CasADi call per
    chunk of ``chunk`` points (default: one call for all), on ``threads`` threads (default
    :func:`default_threads`), compiled whenever a C compiler is available (``compiled``).
    """
    bends = np.atleast_2d(np.asarray(bends_rad, dtype=float))
    if bends.shape[0] != prm.N_BENDS:
        raise ValueError(f"bends_rad must have {prm.N_BENDS} rows, got {bends.shape}")
    n = bends.shape[1]
    p = np.asarray(params, dtype=float)
    if p.shape not in ((prm.N_PARAMS,), (prm.N_PARAMS, n)):
        raise ValueError(
            f"params must be ({prm.N_PARAMS},) or ({prm.N_PARAMS}, {n}), got {p.shape}"
        )
    threads = default_threads() if threads is None else max(1, int(threads))
    compiled = jit_available() if compiled is None else bool(compiled)
    chunk = n if not chunk else max(1, int(chunk))
    records = np.empty((ro.N_OUTPUT, n))
    done = np.empty(n)
    jacobians = np.empty((n, ro.N_STATE, ro.N_STATE))
    turned = np.empty(n)
    checksum = np.empty(n)
    flips = np.empty(n)
    n_x, n_y, at = (
        ro.N_STATE,
        ro.N_OUTPUT,
        {k: ro.N_STATE + ro.N_OUTPUT + v for k, v in _AT.items()},
    )
    ran_compiled = compiled
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        piece = p if p.ndim == 1 else p[:, start:stop]
        if run_constants is None:
            q = constants(piece, bends[:, start:stop], threads)
        else:
            q = np.asarray(run_constants, dtype=float)[:, start:stop]
        z, ran = _run_steps(int(n_steps), compiled, q, threads)
        ran_compiled = ran_compiled and ran
        final = z[:n_x]
        records[:, start:stop] = z[n_x : n_x + n_y]
        done[start:stop] = n_steps - z[at["closed_steps"]]
        turned[start:stop] = z[at["turned_deg"]]
        checksum[start:stop] = z[at["total"]] + final.sum(axis=0)
        flips[start:stop] = np.maximum(z[at["tip_reversals"]], z[at["rotation_reversals"]])
        # the step Jacobian at each final state, column-major after the carry
        jac = z[n_x + n_y + len(_EXTRA) :]
        jacobians[start:stop] = jac.T.reshape(stop - start, n_x, n_x).transpose(0, 2, 1)
        if progress is not None:
            progress(stop, n)
    errors = _verdicts(jacobians, turned, checksum, flips, done)
    bad = np.array([e is not None for e in errors], dtype=bool)
    records[:, bad] = np.nan
    named = {name: records[ro.OUTPUTS[name]].copy() for name in FIELDS}
    steps_done = np.rint(done).astype(int)
    return Records(
        **named,
        steps_completed=steps_done,
        closed_space=steps_done < int(n_steps),
        error=errors,
        compiled=ran_compiled,
        threads=threads,
        outputs=records,
    )


def library_ready() -> bool:
    """True when the compiled record steps are loaded, so that :func:`final_records` runs
    without waiting for their build or falling back on the virtual machine."""
    lib = points_library(_record_step(), _record_final()) if jit_available() else None
    return lib is not None and lib.ready


def warm_up(n_steps: int, points: int, threads: int | None = None) -> None:
    """Start building the compiled record steps of ``n_steps`` in the background (or, without
    a C compiler, build their mapped form for ``points`` runs); nothing is evaluated."""
    threads = default_threads() if threads is None else threads
    if points_library(_record_step(), _record_final()) is None:
        _mapped(int(n_steps), int(points), threads)
