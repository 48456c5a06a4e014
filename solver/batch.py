"""Many forward runs as one vectorised CasADi evaluation (the bend map, sweeps, robust checks).

``final_records(params, bends_rad, n_steps)`` runs the rollout of ``solver.rollout`` for every
column of ``params`` (the ``solver.parameters.PARAMS`` layout; one column is broadcast) and
``bends_rad`` (``BENDS`` layout) with the rollout function mapped over the columns
(CasADi ``map``, ``thread`` mode: the points are shared by ``threads`` system threads). Each
point gives what ``solver.simulate.simulate`` reports as its final record: the rollout
outputs (``OUTPUTS`` layout) at the last completed step, the steps completed, whether the
space closed, and the same divergence verdict (non-finite state, an angle beyond
``MAX_ANGLE_DEG``, step overshoot factor above 1). Signs as MODEL.md 1.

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

from solver import parameters as prm
from solver import rollout as ro
from solver.jit import is_compiled, jit_available

Progress = Callable[[int, int], None]
"""``progress(points_done, points_total)``, called after every chunk."""

MAX_ANGLE_DEG = 60.0
"""Largest tip or rotation a run may reach (as ``solver.simulate``); beyond it: diverged."""

DIVERGED = (
    "the remodelling steps diverge for this case: the tooth is too compliant for the wire, so "
    "each step overshoots; stiffen the PDL (or the substructure matrix) or soften the wire"
)

_ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


def default_threads() -> int:
    """Threads of one evaluation: both cores of a two-core machine, at most 2 by default."""
    return max(1, min(2, os.cpu_count() or 1))


@lru_cache(maxsize=8)
def record_function(n_steps: int, compiled: bool) -> ca.Function:
    """``(params, bends_rad) -> (record, steps_completed, max_abs_angle_deg, checksum,
    step_jacobian)`` of one forward run.

    ``record`` is the rollout's output column (``OUTPUTS`` layout) of the last completed step,
    as ``simulate`` reports it: a step that would close the space is not taken and sets
    ``closed`` from then on, so the last completed step is the one before the first closed
    one. A run closed before its first step gives the start (zero displacement, zero angles)
    with the first step's forces. ``checksum`` is the sum of every output and state entry:
    finite exactly when the whole run is. ``step_jacobian`` (7x7) is the Jacobian of the
    untaken step map at the final state, whose eigenvalues give the overshoot factor
    (``solver.rollout.overshoot_factor``).
    """
    f = ro.rollout_function(n_steps, compiled)
    p = ca.MX.sym("params", prm.N_PARAMS)
    b = ca.MX.sym("bends_rad", prm.N_BENDS)
    final, out = f(p, b)
    closed = out[ro.OUTPUTS["closed"], :]
    if n_steps > 1:
        pick = ca.horzcat((1 - closed[:, :-1]) * closed[:, 1:], 1 - closed[:, -1])
    else:
        pick = 1 - closed
    pick[0] = pick[0] + closed[0]
    record = ca.mtimes(out, pick.T)
    done = n_steps - ca.sum2(closed)
    turned = ca.mmax(ca.fabs(out[_ANGLES, :]))
    checksum = ca.sum1(ca.sum2(out)) + ca.sum1(final)
    jac = ro.step_jacobian_function()(final, ro.derived_function()(p, b))
    return ca.Function(
        f"final_record_{n_steps}" + ("_c" if compiled else ""),
        [p, b],
        [record, done, turned, checksum, jac],
        ["params", "bends_rad"],
        ["record", "steps_completed", "turned_deg", "checksum", "step_jacobian"],
    )


@lru_cache(maxsize=32)
def _mapped(n_steps: int, compiled: bool, points: int, threads: int) -> ca.Function:
    f = record_function(n_steps, compiled)
    return f.map(points, "thread", threads) if threads > 1 else f.map(points)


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

    def __len__(self) -> int:
        return len(self.error)


def overshoot_factors(jacobians: np.ndarray) -> np.ndarray:
    """Per point, the largest ``|lambda|`` over the eigenvalues with negative real part of its
    step Jacobian (0 if none); ``jacobians`` (n, 7, 7). As ``solver.rollout.overshoot_factor``.
    """
    eig = np.linalg.eigvals(jacobians)
    return np.where(eig.real < 0.0, np.abs(eig), 0.0).max(axis=1)


def _verdicts(jacobians: np.ndarray, turned: np.ndarray, checksum: np.ndarray) -> list[str | None]:
    """simulate's divergence verdict per point (None = valid)."""
    n = len(turned)
    errors: list[str | None] = [None] * n
    finite = np.isfinite(jacobians).all(axis=(1, 2))
    overshoot = np.full(n, np.inf)
    overshoot[finite] = overshoot_factors(jacobians[finite])
    for k in range(n):
        if not math.isfinite(checksum[k]):
            errors[k] = DIVERGED + " (non-finite state)"
        elif turned[k] > MAX_ANGLE_DEG:
            errors[k] = DIVERGED + (
                f" (the molar would turn by {turned[k]:.3g} deg, beyond the "
                f"small-rotation model's {MAX_ANGLE_DEG:g} deg)"
            )
        elif overshoot[k] > 1.0:
            errors[k] = DIVERGED + f" (step overshoot factor {overshoot[k]:.3g} > 1)"
    return errors


def final_records(
    params: np.ndarray,
    bends_rad: np.ndarray,
    n_steps: int,
    *,
    threads: int | None = None,
    chunk: int | None = None,
    compiled: bool | None = None,
    progress: Progress | None = None,
) -> Records:
    """Final records of the runs ``(params[:, k], bends_rad[:, k])``, ``n_steps`` each.

    ``params`` (N_PARAMS,) or (N_PARAMS, n); ``bends_rad`` (2, n). One mapped CasADi call per
    chunk of ``chunk`` points (default: one call for all), on ``threads`` threads (default
    :func:`default_threads`), compiled whenever a C compiler is available (``compiled``).
    """
    bends = np.atleast_2d(np.asarray(bends_rad, dtype=float))
    if bends.shape[0] != prm.N_BENDS:
        raise ValueError(f"bends_rad must have {prm.N_BENDS} rows, got {bends.shape}")
    n = bends.shape[1]
    p = np.asarray(params, dtype=float)
    p = np.repeat(p.reshape(-1, 1), n, axis=1) if p.ndim == 1 else p
    if p.shape != (prm.N_PARAMS, n):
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
    for start in range(0, n, chunk):
        stop = min(n, start + chunk)
        f = _mapped(int(n_steps), compiled, stop - start, threads)
        out = f(p[:, start:stop], bends[:, start:stop])
        records[:, start:stop] = out[0].full()
        done[start:stop] = out[1].full().ravel()
        turned[start:stop] = out[2].full().ravel()
        checksum[start:stop] = out[3].full().ravel()
        jac = out[4].full()  # (7, 7 * points): point k in columns 7k .. 7k + 6
        jacobians[start:stop] = jac.reshape(ro.N_STATE, stop - start, ro.N_STATE).transpose(1, 0, 2)
        if progress is not None:
            progress(stop, n)
    errors = _verdicts(jacobians, turned, checksum)
    bad = np.array([e is not None for e in errors], dtype=bool)
    named = {name: records[ro.OUTPUTS[name]].copy() for name in FIELDS}
    for values in named.values():
        values[bad] = np.nan
    steps_done = np.rint(done).astype(int)
    return Records(
        **named,
        steps_completed=steps_done,
        closed_space=steps_done < int(n_steps),
        error=errors,
        compiled=compiled and is_compiled(ro.rollout_function(int(n_steps), True)),
        threads=threads,
    )


def warm_up(n_steps: int, points: int, threads: int | None = None) -> None:
    """Build the mapped record function for ``points`` runs of ``n_steps`` (no evaluation)."""
    threads = default_threads() if threads is None else threads
    _mapped(int(n_steps), jit_available(), int(points), threads)
