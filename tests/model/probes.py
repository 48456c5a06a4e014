"""Probe steps for the compiled libraries' tests (``solver.engine.points``,
``solver.engine.tangents``): a small nonlinear step and a final, what CasADi's virtual
machine makes of them, and a wait for a library's background build."""

from __future__ import annotations

import time
from typing import Any

import casadi as ca

from solver.engine import steps


def ready(lib: Any, what: str, timeout_s: float) -> Any:
    """``lib`` once its background build is done; fails after ``timeout_s`` seconds."""
    deadline = time.monotonic() + timeout_s
    while not lib.ready:
        assert time.monotonic() < deadline, f"the {what} library was never built"
        time.sleep(0.05)
    return lib


def probe(name: str, kind: type = ca.SX, smooth: bool = False) -> tuple[ca.Function, ca.Function]:
    """A small nonlinear step ``(z (3), q (2)) -> z_next`` and a final ``(z, q) -> 2 values``.

    Smooth and non-smooth operations and libm calls as the rollout's step has; ``smooth``:
    the third row differentiable in ``q`` (an ``atan2``) instead of a logical and.
    """
    z = kind.sym("z", 3)
    q = kind.sym("q", 2)
    soft = ca.log1p(ca.exp(q[0] * z[0] - 1.0))
    contact = ca.if_else(z[1] > 0.2, ca.sqrt(ca.fabs(z[1]) + q[1]), 0.0)
    if smooth:
        third = z[2] / (1.0 + z[0] ** 2) + q[1] * ca.atan2(z[1], 1.0 + q[0])
    else:
        third = ca.logic_and(z[0] > 0.3, z[1] < 1.0) + z[2] / (1.0 + z[0] ** 2)
    z_next = ca.vertcat(
        0.9 * z[0] + 0.05 * soft + q[0],
        ca.fmax(z[1], 0.1 * z[0]) - 0.01 * contact + 0.02 * ca.sin(z[2]),
        third,
    )
    step = ca.Function(f"{name}_step", [z, q], [z_next])
    final = ca.Function(f"{name}_final", [z, q], [ca.vertcat(z[0] * q[1], z[2] - z[1])])
    return step, final


def runs(step: ca.Function, final: ca.Function, n_steps: int) -> ca.Function:
    """``q -> final(z after n_steps steps from zero, q)`` as CasADi builds it (``steps.roll``,
    MX, the virtual machine)."""
    q = ca.MX.sym("q", step.size1_in(1))
    z0 = ca.MX(ca.DM.zeros(step.size1_in(0)))
    z = steps.roll(step, z0, q, n_steps)[0] if n_steps else z0
    return ca.Function("runs", [q], [final(z, q)])
