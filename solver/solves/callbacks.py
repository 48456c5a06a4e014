"""What the IPOPT problems of the inverse solve, the robust solve and the calibration share:
Python callbacks that hand IPOPT derivatives computed elsewhere, the cache that computes
them once per iterate, the solver together with the callbacks it must keep alive, and
what IPOPT's return status means for an answer."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

Status = Literal["converged", "bound_limited", "max_iterations", "time_limit", "failed"]
"""An answer's solver status (the API's ``solver.status``)."""

CONVERGED = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
"""IPOPT return statuses that count as converged."""


@dataclass(frozen=True)
class Outcome:
    """What an IPOPT solve says of itself: the answer's ``solver`` block (the results of the
    inverse, robust and calibration solves extend it)."""

    status: Status
    success: bool
    iterations: int
    wall_ms: float
    message: str
    ipopt_status: str
    objective_value: float
    active_bounds: list[str]


def outcome(
    ipopt_status: str,
    active_bounds: list[str],
    iterations: int,
    wall_ms: float,
    objective_value: float,
    messages: dict[str, str],
) -> dict:
    """The fields of an ``Outcome`` for IPOPT's ``ipopt_status``: the status (``status``),
    success, and the message ``messages[status]`` with ``{bounds}`` and ``{ipopt}`` filled."""
    st = status(ipopt_status, active_bounds)
    return {
        "status": st,
        "success": st == "converged",
        "iterations": int(iterations),
        "wall_ms": wall_ms,
        "message": messages[st].format(bounds=", ".join(active_bounds), ipopt=ipopt_status),
        "ipopt_status": ipopt_status,
        "objective_value": float(objective_value),
        "active_bounds": active_bounds,
    }


def status(ipopt_status: str, active_bounds: list[str]) -> Status:
    """The answer's status for IPOPT's ``ipopt_status``: converged (or bound_limited when a
    bound is active), max_iterations, time_limit, else failed."""
    if ipopt_status in CONVERGED:
        return "bound_limited" if active_bounds else "converged"
    if ipopt_status == "Maximum_Iterations_Exceeded":
        return "max_iterations"
    if ipopt_status == "Maximum_WallTime_Exceeded":
        return "time_limit"
    return "failed"


def dense(n: int, m: int = 1) -> ca.Sparsity:
    """A dense ``n`` x ``m`` sparsity."""
    return ca.Sparsity.dense(n, m)


class Callback(ca.Callback):
    """A CasADi function computed in Python: named inputs and outputs with their
    sparsities, ``fn(args) -> outputs`` (lists of DM)."""

    def __init__(
        self,
        name: str,
        ins: list[tuple[str, ca.Sparsity]],
        outs: list[tuple[str, ca.Sparsity]],
        fn: Callable[[list], list],
    ) -> None:
        ca.Callback.__init__(self)
        self._ins, self._outs, self._fn = ins, outs, fn
        self.construct(name, {})

    def get_n_in(self) -> int:
        return len(self._ins)

    def get_n_out(self) -> int:
        return len(self._outs)

    def get_name_in(self, i: int) -> str:
        return self._ins[i][0]

    def get_name_out(self, i: int) -> str:
        return self._outs[i][0]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return self._ins[i][1]

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return self._outs[i][1]

    def eval(self, args: list) -> list:
        return self._fn(args)


class BufferCallback(Callback):
    """A :class:`Callback` on CasADi's raw buffers (``eval_buffer``): ``fn(arrays) ->
    outputs`` gets each input's non-zeros (column-major) as a NumPy array of its own and
    answers each output's non-zeros (anything ``numpy.ravel`` reads, column-major for a
    matrix), which are written into CasADi's output buffers. The same numbers as through
    ``DM``s, without making one per argument and result (tens of microseconds each)."""

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: tuple, res: tuple) -> int:
        arrays = [  # a missing input is zero; a missing output is not wanted
            np.zeros(self._ins[k][1].nnz())
            if a is None or not len(a)
            else np.frombuffer(a, dtype=np.float64).copy()
            for k, a in enumerate(arg)
        ]
        for buffer, value in zip(res, self._fn(arrays), strict=True):
            if buffer is not None and len(buffer):
                np.frombuffer(buffer, dtype=np.float64)[:] = np.ravel(value, order="F")
        return 0


def nonzeros(matrix: np.ndarray, sparsity: ca.Sparsity) -> np.ndarray:
    """The entries of ``matrix`` at the non-zeros of ``sparsity``, in CasADi's order."""
    rows, cols = sparsity.get_triplet()
    return np.asarray(matrix)[rows, cols]


class LastPoint:
    """``fn``'s outputs (as NumPy arrays) at the last point it was called at: IPOPT asks
    for the objective or constraints, their derivatives and the Hessian at one iterate,
    and each would otherwise cost one rollout."""

    def __init__(self, fn: Callable[..., object]) -> None:
        self._fn = fn
        self._key: bytes | None = None
        self._value: tuple[np.ndarray, ...] = ()

    @staticmethod
    def key(*args: object) -> bytes:
        """The cache key of a point: the bytes of its arguments as float arrays."""
        return b"".join(np.asarray(a, dtype=float).ravel().tobytes() for a in args)

    def holds(self, *args: object) -> bool:
        """True when ``args`` is the point held."""
        return self.key(*args) == self._key

    def __call__(self, *args: object) -> tuple[np.ndarray, ...]:
        key = self.key(*args)
        if key != self._key:
            arrays = [np.asarray(a, dtype=float).ravel() for a in args]
            out = self._fn(*arrays)
            out = out if isinstance(out, (list, tuple)) else [out]
            self._value = tuple(np.asarray(v) for v in out)
            self._key = key
        return self._value


@dataclass(frozen=True)
class Solver:
    """An IPOPT solver and the callbacks it calls (which must live as long as it does)."""

    nlpsol: ca.Function
    callbacks: tuple
