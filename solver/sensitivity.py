"""Forward sensitivities of the rollout with respect to the two bends.

The step ``x+ = f(x, q)`` is augmented with the tangent ``S = dx/d(bends)`` (7x2):
``S+ = f_x S + f_q dq/d(bends)``, and the per-step tip and rotation (degrees) with their
derivatives ``dy/d(bends) = y_x S + y_q dq/d(bends)``. One compiled N-step pass then
gives the residuals and their exact Jacobian, which is what the inverse solve needs at
every IPOPT iteration (CasADi's generic forward mode through ``mapaccum`` costs several
times more).
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from solver import parameters as prm
from solver import rollout as ro
from solver.jit import build_function

_ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


@lru_cache(maxsize=1)
def _augmented_step() -> ca.Function:
    """The step augmented with its tangent (the bends enter the constants linearly)."""
    derived, step = ro.derived_function(), ro.step_function()
    p = ca.SX.sym("params", prm.PARAMS.size)
    bends = ca.SX.sym("bends_rad", prm.BENDS.size)
    dq_db = ca.jacobian(derived(p, bends), bends)
    if not dq_db.is_constant():
        raise RuntimeError("rollout constants are expected to be linear in the bends")
    dq_db = ca.DM(ca.evalf(dq_db))

    n_q = derived.size1_out(0)
    x = ca.SX.sym("x", ro.STATE.size)
    s = ca.SX.sym("s", ro.STATE.size, prm.BENDS.size)
    q = ca.SX.sym("q", n_q)
    x_next, y = step(x, q)
    y_angles = y[_ANGLES]
    s_next = ca.mtimes(ca.jacobian(x_next, x), s) + ca.mtimes(ca.jacobian(x_next, q), dq_db)
    dy = ca.mtimes(ca.jacobian(y_angles, x), s) + ca.mtimes(ca.jacobian(y_angles, q), dq_db)
    aug = ca.Function(
        "sensitivity_step",
        [ca.vertcat(x, ca.vec(s)), q],
        [ca.vertcat(x_next, ca.vec(s_next)), ca.vertcat(y_angles, ca.vec(dy))],
        ["state", "constants"],
        ["state_next", "outputs"],
    )
    return aug


def angles_and_jacobian_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (angles (2, N), jacobian (4, N))``.

    Row 0/1 of ``angles``: tip and rotation (degrees, reported signs) after each step.
    Column k of ``jacobian`` holds d(tip_k, rotation_k)/d(tip_back, toe_in) in the
    column-major order (dtip/dtb, drot/dtb, dtip/dti, drot/dti), degrees per radian.
    """
    if compiled is None:
        compiled = ro.should_compile(n_steps)
    return _angles_and_jacobian(int(n_steps), bool(compiled))


@lru_cache(maxsize=16)
def _angles_and_jacobian(n_steps: int, compiled: bool) -> ca.Function:
    aug = _augmented_step()
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    q = ro.derived_function()(p, bends)
    steps = aug.mapaccum("sensitivity_steps", n_steps)
    x0 = ca.DM.zeros(ro.STATE.size * (1 + prm.BENDS.size))
    _, outputs = steps(x0, ca.repmat(q, 1, n_steps))
    name = f"angles_jacobian_{n_steps}" + ("_c" if compiled else "")
    return build_function(
        name,
        [p, bends],
        [outputs[0:2, :], outputs[2:6, :]],
        (["params", "bends_rad"], ["angles", "jacobian"]),
        compiled,
    )
