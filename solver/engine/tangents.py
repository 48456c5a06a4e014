"""Runs of one step function and their tangent directions, the directions as lanes.

``Tangents(step, final)``: ``step`` is ``(carry, constants) -> carry_next`` and ``final`` is
``(carry, constants) -> out``, SX functions of dense columns (as ``solver.engine.points``).
Their tangent-linear maps (CasADi's forward mode, ``jtimes``) make a second pair,

    step':  ((z; dz), (q; dq)) -> (step(z, q); d step(z, q) [dz; dq])
    final': ((z; dz), (q; dq)) -> (final(z, q); d final(z, q) [dz; dq]),

compiled into a steps library (``solver.engine.points``) in which every lane group holds one
point and up to ``LANES`` of its directions: the lanes share the value part ``(z, q)``, so
the lane copy computes the step's value (with its ``libm`` calls) once per group and only the
directions' arithmetic lane by lane (``solver.engine.lanes``, ``shared``). A value and four
directions then cost little more than one run of the step. Each direction's numbers are
those of CasADi's own forward mode, bit for bit (tested against ``Function.forward`` on the
virtual machine).

``run(constants (n_in, n), seeds (nd, n_in, n), n_steps, threads)`` answers ``final`` after
``n_steps`` steps from a zero carry, ``(values (n_out, n), derivatives (nd, n_out, n))``:
derivative ``d`` is along the constants' direction ``seeds[d]`` (the carry starts at zero,
so its tangent does too). ``ready`` is False until the library is built (in the background,
``solver.engine.background_build``); without a C compiler :func:`library` answers None and
callers use their CasADi functions. Generated code the lane rewrite does not know runs
point by point, every direction with its own value (the same numbers).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from solver.engine import points
from solver.engine.jit import jit_available


def tangent_functions(step: ca.Function, final: ca.Function) -> tuple[ca.Function, ca.Function]:
    """(step', final') of the module docstring, SX: carry ``(z; dz)``, constants ``(q; dq)``."""
    for f in (step, final):
        if not f.is_a("SXFunction"):
            raise ValueError(f"{f.name()}: the tangent lanes need an SX function")
    n_carry, n_in = step.size1_in(0), step.size1_in(1)
    z, dz = ca.SX.sym("z", n_carry), ca.SX.sym("dz", n_carry)
    q, dq = ca.SX.sym("q", n_in), ca.SX.sym("dq", n_in)
    args, seeds = ca.vertcat(z, q), ca.vertcat(dz, dq)
    pair = []
    for f, suffix in ((step, "tangent_step"), (final, "tangent_final")):
        value = f(z, q)
        pair.append(
            ca.Function(  # named after both: the library's files are named after its step
                f"{step.name()}_{final.name()}_{suffix}",
                [ca.vertcat(z, dz), ca.vertcat(q, dq)],
                [ca.vertcat(value, ca.jtimes(value, args, seeds))],
                ["carry", "constants"],
                ["out"],
            )
        )
    return pair[0], pair[1]


class Tangents:
    """``step`` and ``final`` with their tangent directions as lanes; ``run`` once ``ready``."""

    def __init__(self, step: ca.Function, final: ca.Function) -> None:
        self.n_carry, self.n_in, self.n_out = step.size1_in(0), step.size1_in(1), final.size1_out(0)
        self.step, self.final = tangent_functions(step, final)
        self.steps = points.Steps(self.step, self.final, shared=(self.n_carry, self.n_in))

    @property
    def ready(self) -> bool:
        """True once the compiled library is loaded."""
        return self.steps.ready

    @property
    def lanes(self) -> int:
        """Directions per lane group (1: the lane copy could not be made; 0: not loaded)."""
        return self.steps.lanes

    def wait(self, timeout_s: float) -> bool:
        """Wait (at most ``timeout_s``) while the library is being built; True if ready."""
        return self.steps.wait(timeout_s)

    def columns(self, constants: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, int]:
        """(the library's columns ``(q; dq)``, directions per point ``w``): point ``j``'s
        direction ``d`` in column ``j w + d``, ``w`` = ``nd`` rounded up to whole lane groups
        (the extra lanes have zero directions)."""
        q = np.asarray(constants, dtype=float)
        s = np.asarray(seeds, dtype=float)
        if q.ndim != 2 or q.shape[0] != self.n_in:
            raise ValueError(f"constants must be ({self.n_in}, n), got {q.shape}")
        if s.ndim != 3 or s.shape[1:] != q.shape:
            raise ValueError(f"seeds must be (nd, {self.n_in}, {q.shape[1]}), got {s.shape}")
        nd, n = s.shape[0], q.shape[1]
        lanes = max(1, self.steps.lanes)
        w = max(1, -(-nd // lanes) * lanes)
        cols = np.zeros((2 * self.n_in, n, w))
        cols[: self.n_in] = q[:, :, None]
        cols[self.n_in :, :, :nd] = s.transpose(1, 2, 0)
        return cols.reshape(2 * self.n_in, n * w), w

    def run(
        self, constants: np.ndarray, seeds: np.ndarray, n_steps: int, threads: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        """(values (n_out, n), derivatives (nd, n_out, n)) of ``final`` after ``n_steps``
        steps (see the module docstring); the library must be ``ready``."""
        if not self.ready:
            raise RuntimeError("the tangent steps library is not built yet")
        nd = np.shape(seeds)[0]
        cols, w = self.columns(constants, seeds)
        out = self.steps.run(cols, n_steps, threads).reshape(2 * self.n_out, -1, w)
        values = out[: self.n_out, :, 0]
        derivatives = out[self.n_out :, :, :nd].transpose(2, 0, 1)
        return values, derivatives


_LIBRARIES: dict[tuple[str, str], Tangents] = {}


def library(step: ca.Function, final: ca.Function) -> Tangents | None:
    """The tangent library of ``(step, final)`` (one per pair of names and process, built in
    the background at first use); None without a C compiler."""
    if not jit_available():
        return None
    key = (step.name(), final.name())
    if key not in _LIBRARIES:
        _LIBRARIES[key] = Tangents(step, final)
    return _LIBRARIES[key]
