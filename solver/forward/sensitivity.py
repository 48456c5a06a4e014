"""Forward sensitivities of the rollout with respect to the two bends.

The step ``x+ = f(x, q)`` is augmented with the tangent ``S = dx/d(bends)``:
``S+ = f_x S + f_q dq/d(bends)``, and the per-step tip and rotation (degrees) with their
derivatives ``dy/d(bends) = y_x S + y_q dq/d(bends)``. ``dq/d(bends)`` is evaluated once per
call outside the steps (it is constant but for the wire's cubic coefficients, which depend on
the bends through the bent rest shape). One compiled N-step pass then
gives the residuals and their exact Jacobian, which is what the inverse solve needs at
every IPOPT iteration (CasADi's generic forward mode through ``mapaccum`` costs several
times more).

Once compiled (``final_library``, in the background), :func:`final_terms` runs the plain
step's tangent-linear map instead, the bend directions as lanes that share the value
(``solver.engine.tangents``): one run's value and both directions in one lane group.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from solver.engine import buffers, steps, tangents
from solver.engine.background_build import Background
from solver.engine.jit import build_function, is_compiled, jit_available, mark_compiled
from solver.forward import rollout as ro
from solver.model import parameters as prm

_ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


@lru_cache(maxsize=1)
def _augmented_step() -> tuple[ca.Function, ca.Function]:
    """(the step augmented with its tangent, ``(params, bends) -> dq/d(bends)`` non-zeros)."""
    derived, step = ro.derived_function(), ro.step_function()
    p = ca.SX.sym("params", prm.PARAMS.size)
    bends = ca.SX.sym("bends_rad", prm.BENDS.size)
    dq_db_expr = ca.jacobian(derived(p, bends), bends)
    pattern = dq_db_expr.sparsity()
    dq_db_nz = ca.Function(
        "constants_bends_jacobian",
        [p, bends],
        [dq_db_expr.nz[:]],
        ["params", "bends_rad"],
        ["nonzeros"],
    )

    n_q = derived.size1_out(0)
    x = ca.SX.sym("x", ro.STATE.size)
    s = ca.SX.sym("s", ro.STATE.size, prm.BENDS.size)
    q = ca.SX.sym("q", n_q)
    nz = ca.SX.sym("dq_db", pattern.nnz())
    dq_db = ca.SX(pattern, nz)
    x_next, y = step(x, q)
    y_angles = y[_ANGLES]
    # Forward-mode directional derivatives along (S, dq/db), one per bend.
    args, seeds = ca.vertcat(x, q), ca.vertcat(s, dq_db)
    s_next = ca.jtimes(x_next, args, seeds)
    dy = ca.jtimes(y_angles, args, seeds)
    aug = ca.Function(
        "sensitivity_step",
        [ca.vertcat(x, ca.vec(s)), ca.vertcat(q, nz)],
        [ca.vertcat(x_next, ca.vec(s_next)), ca.vertcat(y_angles, ca.vec(dy))],
        ["state", "constants"],
        ["state_next", "outputs"],
    )
    return aug, dq_db_nz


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
    aug, dq_db_nz = _augmented_step()
    steps = aug.mapaccum("sensitivity_steps", n_steps)
    x0 = ca.DM.zeros(ro.STATE.size * (1 + prm.BENDS.size))
    # The steps compiled on their own; the constants and their bend derivatives (large
    # expressions, once per call) on the virtual machine.
    q = ca.MX.sym("constants", aug.size1_in(1))
    _, outputs = steps(x0, ca.repmat(q, 1, n_steps))
    name = f"angles_jacobian_{n_steps}" + ("_c" if compiled else "")
    core = build_function(
        name + "_steps",
        [q],
        [outputs[0:2, :], outputs[2:6, :]],
        (["constants"], ["angles", "jacobian"]),
        compiled,
    )
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    angles, jac = core(ca.vertcat(ro.derived_function()(p, bends), dq_db_nz(p, bends)))
    function = ca.Function(
        name, [p, bends], [angles, jac], ["params", "bends_rad"], ["angles", "jacobian"]
    )
    if is_compiled(core):
        mark_compiled(function)
    return function


_DEG = 180.0 / math.pi


def final_angles_and_jacobian_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (angles (2,), jacobian (4,))``: the last column of
    :func:`angles_and_jacobian_function` (final tip and rotation, deg, and their derivatives
    in the same order), from the final state and its tangent alone: no per-step outputs are
    kept and the constants are broadcast per chunk of steps (``solver.engine.steps.roll``)."""
    if compiled is None:
        compiled = ro.should_compile(n_steps)
    return _final_angles_and_jacobian(int(n_steps), bool(compiled))


def _final_read(x: ca.SX | ca.MX) -> tuple:
    """(angles (2,), jacobian (4,)) from the augmented carry ``x`` (state, then the tangent
    column-major): final tip and rotation (deg) and d(tip, rotation)/d(tip_back, toe_in)."""
    n_x = ro.STATE.size
    theta = ro.STATE["theta_rad"]
    i_tip, i_rot = theta.start + 1, theta.start + 2
    s = ca.reshape(x[n_x:], n_x, prm.BENDS.size)
    angles = ca.vertcat(_DEG * x[i_tip], -_DEG * x[i_rot])
    jac = ca.vertcat(
        _DEG * s[i_tip, 0], -_DEG * s[i_rot, 0], _DEG * s[i_tip, 1], -_DEG * s[i_rot, 1]
    )
    return angles, jac


@lru_cache(maxsize=16)
def final_core(n_steps: int, compiled: bool) -> ca.Function:
    """``augmented constants -> (angles (2,), jacobian (4,))``: the steps of
    :func:`final_angles_and_jacobian_function` on ``augmented_constants(params, bends)``
    (compiled when ``compiled``; map it directly over runs, it shares threads well)."""
    aug, _ = _augmented_step()
    q = ca.MX.sym("constants", aug.size1_in(1))
    x, _ = steps.roll(aug, ca.MX(ca.DM.zeros(aug.size1_in(0))), q, n_steps)
    angles, jac = _final_read(x)
    name = f"final_angles_jacobian_{n_steps}" + ("_c" if compiled else "")
    return build_function(
        name + "_steps", [q], [angles, jac], (["constants"], ["angles", "jacobian"]), compiled
    )


@lru_cache(maxsize=1)
def _value_functions() -> tuple[ca.Function, ca.Function]:
    """(the rollout's step on its state alone, the read of the final angles (deg)), SX: the
    value pair whose tangent directions run as lanes (``solver.engine.tangents``)."""
    step = ro.step_function()
    z = ca.SX.sym("state", ro.STATE.size)
    q = ca.SX.sym("constants", step.size1_in(1))
    theta = ro.STATE["theta_rad"]
    carry = ca.Function("rollout_state_step", [z, q], [step(z, q)[0]])
    angles = ca.vertcat(_DEG * z[theta.start + 1], -_DEG * z[theta.start + 2])
    return carry, ca.Function("rollout_final_angles", [z, q], [angles])


def _library_functions() -> tuple[ca.Function, ca.Function]:
    """The tangent-linear step and final read that the compiled library runs
    (``solver.engine.tangents.tangent_functions`` of :func:`_value_functions`)."""
    lib = final_library()
    return (lib.step, lib.final) if lib else tangents.tangent_functions(*_value_functions())


def final_library() -> tangents.Tangents | None:
    """The compiled library of the final angles with their bend directions as lanes
    (``solver.engine.tangents``; built in the background at first use); None without a C
    compiler."""
    return tangents.library(*_value_functions())


def final_library_ready(compiled: bool) -> bool:
    """True when ``compiled`` and the library of :func:`final_library` is loaded, so that
    :func:`final_terms` runs through it."""
    lib = final_library() if compiled else None
    return lib is not None and lib.ready


@lru_cache(maxsize=1)
def _bend_pattern() -> tuple[np.ndarray, np.ndarray]:
    """(row, bend) of each non-zero of d constants / d bends, in the order of the augmented
    constants (``augmented_constants_function``)."""
    p = ca.SX.sym("params", prm.PARAMS.size)
    bends = ca.SX.sym("bends_rad", prm.BENDS.size)
    rows, cols = ca.jacobian(ro.derived_function()(p, bends), bends).sparsity().get_triplet()
    return np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)


def bend_seeds(constants: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(constants (n_q, n), their bend directions (2, n_q, n)) of augmented constants
    ``constants`` (n_aug, n): the rollout's constants and, dense, their derivatives with
    respect to the tip-back and the toe-in bends (rad)."""
    q = np.asarray(constants, dtype=float)
    rows, cols = _bend_pattern()
    n_q = q.shape[0] - rows.size
    seeds = np.zeros((prm.BENDS.size, n_q, q.shape[1]))
    seeds[cols, rows] = q[n_q:]
    return q[:n_q], seeds


@lru_cache(maxsize=32)
def _mapped_core(n_steps: int, compiled: bool, n: int, threads: int) -> ca.Function:
    core = final_core(n_steps, compiled)
    return core.map(n, "thread", threads) if n > 1 and threads > 1 else core.map(n)


def final_terms(
    constants: np.ndarray, n_steps: int, compiled: bool, threads: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """(angles (2, n), jacobian (4, n)) of :func:`final_core` for the augmented constants
    ``constants`` (n_aug, n): through the compiled library of :func:`final_library` once it
    is built (each run's value once and its two bend directions as lanes; the same numbers,
    bit for bit, tested), else ``final_core`` mapped on ``threads`` threads."""
    q = np.asarray(constants, dtype=float)
    lib = final_library() if compiled else None
    if lib is not None and lib.ready:
        angles, jac = lib.run(*bend_seeds(q), n_steps, threads)
        return angles, jac.reshape(2 * prm.BENDS.size, -1)
    else:
        angles, jac = _mapped_core(n_steps, compiled, q.shape[1], threads)(q)
        out = np.vstack([angles.full(), jac.full()])
    return out[:2], out[2:]


def augmented_constants_function() -> ca.Function:
    """``(params, bends_rad) -> augmented constants``: the rollout's constants
    (``solver.forward.rollout.derived_function``) followed by the non-zeros of their bend
    derivatives, the input of :func:`final_core` (on CasADi's virtual machine)."""
    return _augmented_constants()


@lru_cache(maxsize=1)
def _augmented_constants_build() -> Background | None:
    """:func:`augmented_constants_function` compiled in the background (shared build cache),
    None without a C compiler."""
    return Background(_augmented_constants()) if jit_available() else None


def start_constants_build() -> None:
    """Start compiling :func:`augmented_constants` (in the background; no wait)."""
    _augmented_constants_build()


def augmented_constants(params: np.ndarray, bends_rad: np.ndarray) -> np.ndarray:
    """:func:`augmented_constants_function` at one point, (n_aug, 1): compiled once its
    library is built (:func:`start_constants_build`; about 1.4 ms a call on the virtual
    machine), else on the virtual machine. The same numbers either way (tested)."""
    build = _augmented_constants_build()
    function = build.get() if build is not None else _augmented_constants()
    return buffers.call(function, params, bends_rad)[0]


def compiled_run_constants(params: np.ndarray, bends_rad: np.ndarray) -> np.ndarray | None:
    """The rollout's constants (``solver.forward.rollout.derived_function``) at one point,
    (n_q, 1), from the compiled :func:`augmented_constants` (its leading rows); None until
    that is built (callers then compute them their own way)."""
    build = _augmented_constants_build()
    if build is None or not build.ready:
        return None
    function = build.get()
    if function.class_name() != "External":
        return None
    return buffers.call(function, params, bends_rad)[0][: ro.derived_function().size1_out(0)]


@lru_cache(maxsize=1)
def _augmented_constants() -> ca.Function:
    _, dq_db_nz = _augmented_step()
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    q = ca.vertcat(ro.derived_function()(p, bends), dq_db_nz(p, bends))
    return ca.Function("augmented_constants", [p, bends], [q], ["params", "bends_rad"], ["q"])


@lru_cache(maxsize=16)
def _final_angles_and_jacobian(n_steps: int, compiled: bool) -> ca.Function:
    core = final_core(n_steps, compiled)
    name = f"final_angles_jacobian_{n_steps}" + ("_c" if compiled else "")
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    angles, jac = core(_augmented_constants()(p, bends))
    function = ca.Function(
        name, [p, bends], [angles, jac], ["params", "bends_rad"], ["angles", "jacobian"]
    )
    if is_compiled(core):
        mark_compiled(function)
    return function
