"""Inverse solve: the bend moment pairs m1, m2 that make the molar move bodily (MODEL.md 4).

IPOPT (CasADi ``nlpsol``) over the decision ``z = (m1, m2) / M_SCALE_NMM`` with exact
first derivatives through the N-step rollout (forward-mode AD) and the Gauss-Newton
Hessian ``2 J^T J`` of the least-squares objective. Objectives, residuals in degrees:

- ``final``: ``w_tip tip_N^2 + w_rot rot_N^2`` (final tip and rotation to zero);
- ``trajectory``: the mean over all steps of ``w_tip tip_k^2 + w_rot rot_k^2``
  (upright throughout, not only at the end).

The residuals are read in the frame ``objective_frame`` names: ``occlusal`` (MODEL.md 1) or
``tooth`` (tip about the molar's buccolingual axis, rotation about its long axis, both turned
by the crown inclination about x: ``tip_t = c tip - s rot``, ``rot_t = s tip + c rot``). The
turn is orthogonal, so with equal weights and a reachable zero both frames give the same bends.

Two stages: IPOPT first without the bend bounds (at most ``FREE_ITERATIONS`` iterations and
``FREE_WALL_SHARE`` of the wall-time limit); if that converges inside the bounds, its bends
are the answer (an interior optimum of the bounded problem too, all bound multipliers
zero), else the bounded solve runs from the same start. A start that the bounds clip goes
to the bounded solve at once. The answer's ``iterations`` count
both stages' iterations.

Built once per process per (step count, objective) with the case as NLP parameters.
Bends: m1 = beta_tb E Iy / h, m2 = beta_ti E Iz / h (positive oppose tip / rotation).
Every answer is verified by an independent forward run of the returned bends.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Literal

import casadi as ca
import numpy as np

from solver.forward import batch, sensitivity
from solver.forward import rollout as ro
from solver.model import beam
from solver.model import parameters as prm
from solver.model.bends import BendAngles, BendPair, angles_from_moments, moments_from_angles
from solver.model.case import BendBounds, Case
from solver.model.layout import Entry, Layout
from solver.solves import callbacks
from solver.solves.callbacks import BufferCallback, LastPoint, Outcome, Solver, dense, nonzeros

if TYPE_CHECKING:
    from solver.forward.simulate import SimulationResult, StepRecord

M_SCALE_NMM = 100.0
"""Scale of the decision variables: z = m / 100 N mm is of order one."""

Objective = Literal["final", "trajectory"]
ObjectiveFrame = Literal["occlusal", "tooth"]

NLP_PARAMS = Layout(
    "NLP parameters",
    [
        Entry("params", prm.PARAMS.size, "(PARAMS)", "the rollout parameters, layout PARAMS"),
        Entry("bend_element_length_tip_mm", 1, "mm", "h of m1 = beta_tb E Iy / h"),
        Entry("bend_element_length_toe_mm", 1, "mm", "h of m2 = beta_ti E Iz / h"),
        Entry("weight_tip", 1, "-", "objective weight of the tip"),
        Entry("weight_rotation", 1, "-", "objective weight of the rotation"),
        Entry(
            "frame_cos_sin",
            2,
            "-",
            "cos, sin of the objective frame's turn about x (1, 0: the occlusal frame)",
        ),
    ],
)
"""Layout of the NLP parameter vector (the case and the objective's weights)."""

__doc__ = NLP_PARAMS.document(__doc__)


@dataclass(frozen=True)
class Options:
    """What to minimise and how hard to try."""

    objective: Objective = "final"
    weight_tip: float = 1.0
    weight_rotation: float = 1.0
    objective_frame: ObjectiveFrame = "occlusal"
    """Which frame's tip and rotation the objective drives to zero."""
    bounds: BendBounds = field(default_factory=BendBounds)
    initial_guess_deg: tuple[float, float] | None = None
    """(tip_back_deg, toe_in_deg); None = the beam-theory suggestion, clipped to the bounds."""
    max_wall_s: float = 5.0
    max_iterations: int = 100


@dataclass(frozen=True)
class Result(Outcome):
    """Bends, solver outcome and the verified final state."""

    tip_back_deg: float
    toe_in_deg: float
    m1_Nmm: float
    m2_Nmm: float
    verified: StepRecord
    """The last step of the independent forward run of the returned bends."""
    steps_completed: int
    """Steps the verification run completed (fewer than case.steps if the space closed)."""
    closed_space: bool
    """True when the verification run's bracket met the loop before the last step."""
    closed_at_step: int | None
    """The step at which it met the loop (not taken), else None."""
    travel_available_mm: float
    """Mesial travel the case allows before the bracket meets the loop, mm."""
    warnings: list[str]
    """What to know before acting on these bends (an early space closure)."""
    beam_tip_back_deg: float
    beam_toe_in_deg: float

    @property
    def bends(self) -> BendPair:
        """The bends found, in both forms."""
        return BendPair(self.tip_back_deg, self.toe_in_deg, self.m1_Nmm, self.m2_Nmm)

    @property
    def final(self) -> StepRecord:
        """The molar at the last step of the verification run."""
        return self.verified

    @property
    def solver(self) -> Result:
        """The solver outcome (status, iterations, ...): fields of this result."""
        return self

    @property
    def beam_theory(self) -> BendAngles:
        """The closed-form suggestion, to compare."""
        return BendAngles(self.beam_tip_back_deg, self.beam_toe_in_deg)

    @property
    def verified_tip_deg(self) -> float:
        """Final tip of the verification run, deg (positive = mesial crown tip)."""
        return self.verified.tip_deg

    @property
    def verified_rotation_deg(self) -> float:
        """Final rotation of the verification run, deg (positive = mesial-in)."""
        return self.verified.rotation_deg


def _symbols() -> tuple[ca.MX, ca.MX, ca.MX, ca.MX, ca.MX]:
    """(z, P, params, bends, d bends / d z) for the NLP."""
    z = ca.MX.sym("z", 2)
    p_nlp = ca.MX.sym("p", NLP_PARAMS.size)
    n = NLP_PARAMS.unpack(p_nlp)
    params = n.params
    v = prm.PARAMS.unpack(params)
    dbends_dz = ca.vertcat(
        M_SCALE_NMM * n.bend_element_length_tip_mm / v.eiy_Nmm2,
        M_SCALE_NMM * n.bend_element_length_toe_mm / v.eiz_Nmm2,
    )
    return z, p_nlp, params, dbends_dz * z, dbends_dz


def _in_frame(p_nlp: ca.MX, tip: ca.MX, rot: ca.MX) -> tuple[ca.MX, ca.MX]:
    """(tip, rotation) read in the objective's frame (``frame_cos_sin`` of the NLP params)."""
    cs = NLP_PARAMS.unpack(p_nlp).frame_cos_sin
    return cs[0] * tip - cs[1] * rot, cs[1] * tip + cs[0] * rot


def frame_cos_sin(
    case: Case, frame: ObjectiveFrame, params: np.ndarray | None = None
) -> tuple[float, float]:
    """(cos, sin) of the objective frame's turn about x: the tooth frame's turn
    (``solver.model.parameters.tooth_frame_rad``) for ``tooth``, (1, 0) for ``occlusal``;
    ``params``: ``parameter_vector(case)`` when the caller has it."""
    if frame == "occlusal":
        return 1.0, 0.0
    tau = float(prm.tooth_frame_rad(prm.parameter_vector(case) if params is None else params))
    return math.cos(tau), math.sin(tau)


def _weights(p_nlp: ca.MX) -> ca.MX:
    n = NLP_PARAMS.unpack(p_nlp)
    return ca.vertcat(ca.sqrt(n.weight_tip), ca.sqrt(n.weight_rotation))


def _residual_expression(
    objective: Objective, n_steps: int, compiled: bool
) -> tuple[ca.MX, ca.MX, ca.MX]:
    """(z, P, residuals in degrees weighted by sqrt(w)) from the plain rollout."""
    z, p_nlp, params, bends, _ = _symbols()
    final, outputs = ro.rollout_function(n_steps, compiled)(params, bends)
    sw = _weights(p_nlp)
    if objective == "final":
        theta = final[ro.STATE["theta_rad"]]
        angles = ca.vertcat(*_in_frame(p_nlp, theta[1], -theta[2])) * (180.0 / math.pi)
        return z, p_nlp, sw * angles
    tip, rot = _in_frame(
        p_nlp, outputs[ro.OUTPUTS["tip_deg"], :].T, outputs[ro.OUTPUTS["rotation_deg"], :].T
    )
    return z, p_nlp, ca.vertcat(sw[0] * tip, sw[1] * rot) / math.sqrt(n_steps)


@lru_cache(maxsize=8)
def _gauss_newton_terms(objective: Objective, n_steps: int, compiled: bool) -> ca.Function:
    """``(z, P) -> (f, grad f, Gauss-Newton Hessian 2 J^T J)`` from forward sensitivities."""
    z, p_nlp, params, bends, dbends_dz = _symbols()
    sw = _weights(p_nlp)
    if objective == "final":  # the final state's tangent alone
        angles, jac = sensitivity.final_angles_and_jacobian_function(n_steps, compiled)(
            params, bends
        )
        r = sw * ca.vertcat(*_in_frame(p_nlp, angles[0], angles[1]))
        jac = ca.reshape(jac, 2, 2)
        jac = ca.vertcat(*_in_frame(p_nlp, jac[0, :], jac[1, :]))
        j = ca.diag(sw) @ jac @ ca.diag(dbends_dz)
    else:
        angles, jac = sensitivity.angles_and_jacobian_function(n_steps, compiled)(params, bends)
        scale = 1.0 / math.sqrt(n_steps)
        tip, rot = _in_frame(p_nlp, angles[0, :].T, angles[1, :].T)
        r = scale * ca.vertcat(sw[0] * tip, sw[1] * rot)
        j_tip, j_rot = _in_frame(
            p_nlp,
            ca.horzcat(jac[0, :].T, jac[2, :].T),
            ca.horzcat(jac[1, :].T, jac[3, :].T),
        )
        j = scale * ca.vertcat(sw[0] * j_tip, sw[1] * j_rot) @ ca.diag(dbends_dz)
    return ca.Function(
        "gauss_newton_terms",
        [z, p_nlp],
        [ca.sumsqr(r), 2.0 * ca.mtimes(j.T, r), 2.0 * ca.mtimes(j.T, j)],
    )


class _FinalTerms:
    """``(z, P) -> (f, grad f, 2 J^T J)`` of the ``final`` objective, NumPy in and out: through
    the compiled sensitivity steps library once it is built (``solver.forward.sensitivity.
    final_terms``; about 0.8 ms a point against 1.7 ms), else :func:`_gauss_newton_terms`.

    With the bent rest shape off the constants depend on the bends through two rows only
    (``solver.forward.rollout.bends_enter_as_entries``): they are computed once per case, at zero
    bends, and only those rows set per call."""

    def __init__(self, n_steps: int, compiled: bool) -> None:
        self._casadi = _gauss_newton_terms("final", n_steps, compiled)
        self._n_steps, self._compiled = n_steps, compiled
        self._held: tuple[bytes, np.ndarray] | None = None
        self._read = LastPoint(self._unpack)  # kept while p stays (one solve)
        self._fast = False

    def fast(self) -> bool:
        """True when the terms come from the compiled steps library (which, once loaded,
        stays)."""
        if not self._fast:
            self._fast = sensitivity.final_library_ready(self._compiled)
        return self._fast

    def _constants(self, params: np.ndarray, bends: np.ndarray) -> np.ndarray:
        augmented = sensitivity.augmented_constants  # compiled once built
        if not ro.bends_enter_as_entries(params):
            return augmented(params, bends)
        key = params.tobytes()
        if self._held is None or self._held[0] != key:
            self._held = (key, augmented(params, np.zeros(prm.N_BENDS)))
        return ro.set_bend_rows(self._held[1].copy(), bends)

    @staticmethod
    def _unpack(p: np.ndarray) -> tuple[np.ndarray, ...]:
        """(params, d bends / d z, sqrt of the weights, the turn occlusal -> objective frame)
        of the NLP parameters ``p``."""
        n = NLP_PARAMS.unpack(p)
        params = np.asarray(n.params)
        v = prm.PARAMS.unpack(params)
        dbends_dz = np.array(
            [
                M_SCALE_NMM * n.bend_element_length_tip_mm / v.eiy_Nmm2,
                M_SCALE_NMM * n.bend_element_length_toe_mm / v.eiz_Nmm2,
            ]
        )
        c, s = np.asarray(n.frame_cos_sin, dtype=float)
        turn = np.array([[c, -s], [s, c]])
        return params, dbends_dz, np.sqrt([n.weight_tip, n.weight_rotation]), turn

    def __call__(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, ...]:
        if not self.fast():
            return tuple(np.asarray(v) for v in self._casadi(z, p))
        params, dbends_dz, sw, turn = self._read(np.asarray(p, dtype=float))
        bends = dbends_dz * np.asarray(z, dtype=float).ravel()
        angles, jac = sensitivity.final_terms(
            self._constants(params, bends), self._n_steps, True, threads=1
        )
        r = sw * (turn @ angles[:, 0])
        j = (sw[:, None] * (turn @ jac[:, 0].reshape(2, 2, order="F"))) * dbends_dz[None, :]
        return np.array(r @ r), 2.0 * (j.T @ r), 2.0 * (j.T @ j)


@lru_cache(maxsize=8)
def _problem(objective: Objective, n_steps: int, compiled: bool) -> tuple[dict, dict, tuple]:
    """(the NLP, CasADi's options but IPOPT's limits, the callbacks to keep alive) of one
    objective and step count, shared by its solvers (:func:`_solver`).

    ``final``: the objective too comes from :class:`_FinalTerms` (a trial point's terms are
    then at hand if IPOPT accepts it); ``trajectory``: from the plain rollout."""
    terms = _FinalTerms(n_steps, compiled) if objective == "final" else None
    shared = LastPoint(terms or _gauss_newton_terms(objective, n_steps, compiled))
    ins = [("x", dense(2)), ("p", dense(NLP_PARAMS.size))]
    # NumPy on CasADi's buffers: a DM per argument and result cost more than IPOPT itself
    grad_f = BufferCallback(
        "nlp_grad_f",
        ins,
        [("f", dense(1)), ("grad_f_x", dense(2))],
        lambda args: shared(args[0], args[1])[:2],
    )
    upper = ca.Sparsity.upper(2)
    hess = BufferCallback(  # upper triangle of lam_f * 2 J^T J
        "nlp_hess_l",
        [*ins, ("lam_f", dense(1)), ("lam_g", dense(0))],
        [("triu_hess_gamma_x_x", upper)],
        lambda args: [nonzeros(float(args[2][0]) * shared(args[0], args[1])[2], upper)],
    )
    z, p_nlp, res = _residual_expression(objective, n_steps, compiled)
    plain_f = ca.Function("nlp_plain_f", [z, p_nlp], [ca.sumsqr(res)])
    extra: tuple = ()
    if terms is not None:

        def f_of(args: list) -> list:
            if terms.fast():
                return [shared(args[0], args[1])[0]]
            return [float(plain_f(args[0], args[1]))]

        f_cb = BufferCallback("nlp_f", ins, [("f", dense(1))], f_of)
        extra = (f_cb,)
        nlp = {"x": z, "p": p_nlp, "f": f_cb(z, p_nlp)}
    else:
        nlp = {"x": z, "p": p_nlp, "f": ca.sumsqr(res)}
    options = {
        "grad_f": grad_f,
        "hess_lag": hess,
        "print_time": False,
        "error_on_fail": False,
    }
    if terms is not None:  # no multipliers of p, no nlp_grad: the callback has no derivatives
        options.update({"calc_lam_p": False, "no_nlp_grad": True})
    return nlp, options, (grad_f, hess, *extra)


@lru_cache(maxsize=16)
def _solver(
    objective: Objective, n_steps: int, max_wall_s: float, max_iterations: int, compiled: bool
) -> Solver:
    """The IPOPT solver for one objective, step count and limit pair (built once, cached)."""
    nlp, options, kept = _problem(objective, n_steps, compiled)
    ipopt = {
        "print_level": 0,
        "sb": "yes",
        "tol": 1e-10,
        "acceptable_tol": 1e-8,
        # the barrier parameter follows the iterate instead of falling from 0.1 in fixed
        # stages: 5.4 iterations on average instead of 6.5 over 60 random cases, the same
        # bends to 1.1e-10 deg (docs/PERFORMANCE.md)
        "mu_strategy": "adaptive",
        "max_iter": max_iterations,
        "max_wall_time": max_wall_s,
    }
    name = f"bends_{objective}_{n_steps}_{max_iterations}"
    solver = ca.nlpsol(name, "ipopt", nlp, {**options, "ipopt": ipopt})
    return Solver(solver, kept)


FREE_ITERATIONS = 20
"""Iteration cap of the first, unbounded attempt (:func:`optimise`)."""
FREE_WALL_SHARE = 0.25
"""Its share of ``Options.max_wall_s``."""


def _free_solver(objective: Objective, n_steps: int, options: Options, compiled: bool) -> Solver:
    """The solver of the first, unbounded attempt: at most :data:`FREE_ITERATIONS`
    iterations (fewer if ``options.max_iterations`` is lower) and :data:`FREE_WALL_SHARE` of
    the wall-time limit."""
    return _solver(
        objective,
        n_steps,
        FREE_WALL_SHARE * options.max_wall_s,
        min(FREE_ITERATIONS, options.max_iterations),
        compiled,
    )


def warm_up(n_steps: int = 1500, max_wall_s: float = 5.0) -> None:
    """Build (and compile, where possible) the default solvers, and start building the
    compiled sensitivity steps library and the compiled constants in the background."""
    ro.mark_hot(n_steps)
    if ro.should_compile(n_steps):
        sensitivity.final_library()
        sensitivity.start_constants_build()
        batch.warm_up(n_steps, 1)  # the verification run's compiled record steps
    options, compiled = Options(max_wall_s=max_wall_s), ro.should_compile(n_steps)
    for objective in ("final", "trajectory"):
        _solver(objective, n_steps, max_wall_s, Options.max_iterations, compiled)
        _free_solver(objective, n_steps, options, compiled)


def _moment_bounds(case: Case, bounds: BendBounds) -> tuple[np.ndarray, np.ndarray]:
    s, h = case.section(), (case.mechanics.h_tip_mm(), case.mechanics.h_toe_mm())
    lo = moments_from_angles(
        bounds.tip_back_min_deg, bounds.toe_in_min_deg, s.eiy_Nmm2, s.eiz_Nmm2, *h
    )
    hi = moments_from_angles(
        bounds.tip_back_max_deg, bounds.toe_in_max_deg, s.eiy_Nmm2, s.eiz_Nmm2, *h
    )
    return np.array(lo) / M_SCALE_NMM, np.array(hi) / M_SCALE_NMM


_MESSAGES = {
    "converged": "IPOPT converged; the bends below were verified by a forward run.",
    "bound_limited": "The best bends sit on a bound: {bounds}. Widen it to reach bodily movement.",
    "max_iterations": "IPOPT stopped at its iteration limit; the best point found is returned.",
    "time_limit": "IPOPT stopped at its wall-time limit; the best point found is returned.",
    "failed": "IPOPT did not converge ({ipopt}); the best point found is returned.",
}


def _active_bounds(
    z: np.ndarray, lam_x: np.ndarray, lo: np.ndarray, hi: np.ndarray, bounds: BendBounds
) -> list[str]:
    """Bounds the answer sits on with a non-zero multiplier (the bound holds it back)."""
    names = (("tip_back_min_deg", "tip_back_max_deg"), ("toe_in_min_deg", "toe_in_max_deg"))
    active = []
    for i in range(2):
        span = max(hi[i] - lo[i], 1e-12)
        if abs(lam_x[i]) <= 1e-7:
            continue
        if z[i] - lo[i] <= 1e-6 * span or lo[i] == hi[i]:
            active.append(f"{names[i][0]} = {getattr(bounds, names[i][0]):g}")
        elif hi[i] - z[i] <= 1e-6 * span:
            active.append(f"{names[i][1]} = {getattr(bounds, names[i][1]):g}")
    return active


def closure_warnings(check: SimulationResult, objective: Objective) -> list[str]:
    """Why bends from a run whose space closed early are not bends for case.steps steps.

    The rollout freezes the molar once its bracket would reach the loop, so the objective
    saw the molar at closure: IPOPT converges, but on the state at that step.
    """
    from solver.forward.simulate import closure_note

    note = closure_note(check)
    if note is None:
        return []
    held = (
        "make the molar upright when the bracket meets the loop"
        if objective == "final"
        else f"keep the molar upright over the {check.steps_completed} steps run"
    )
    return [
        f"{note}. These bends {held}, not over {check.steps_requested} steps; to use every "
        "step, place the loop further from the molar bracket."
    ]


def optimise(case: Case, options: Options | None = None) -> Result:
    """Bends that drive the objective to its minimum, verified by a forward run."""
    from solver.forward.simulate import final_run  # the independent verification run

    options = options or Options()
    s, h = case.section(), (case.mechanics.h_tip_mm(), case.mechanics.h_toe_mm())
    est = beam.estimate(case)
    lo, hi = _moment_bounds(case, options.bounds)
    guess_deg = options.initial_guess_deg or (est.suggested_tip_back_deg, est.suggested_toe_in_deg)
    z_guess = np.array(moments_from_angles(*guess_deg, s.eiy_Nmm2, s.eiz_Nmm2, *h)) / M_SCALE_NMM
    z0 = np.clip(z_guess, lo, hi)
    params = prm.parameter_vector(case)
    p_nlp = NLP_PARAMS.pack(
        params=params,
        bend_element_length_tip_mm=h[0],
        bend_element_length_toe_mm=h[1],
        weight_tip=options.weight_tip,
        weight_rotation=options.weight_rotation,
        frame_cos_sin=frame_cos_sin(case, options.objective_frame, params),
    )
    compiled = ro.should_compile(case.steps)
    start = time.perf_counter()
    # First without the bounds: the same bends when the optimum lies inside them, in about
    # two iterations fewer (no barrier to drive down); else the bounded solve from z0. A
    # start the bounds had to clip (the optimum most likely on a bound) goes there at once.
    iterations, inside, stats = 0, False, {}
    if np.array_equal(z_guess, z0):
        free = _free_solver(options.objective, case.steps, options, compiled).nlpsol
        sol = free(x0=z0, p=p_nlp, lbx=-np.inf, ubx=np.inf)
        stats = free.stats()
        iterations = int(stats.get("iter_count", 0))
        z = np.asarray(sol["x"]).ravel()
        inside = bool(np.all(np.isfinite(z)) and np.all(z >= lo) and np.all(z <= hi))
    if not (inside and str(stats.get("return_status")) in callbacks.CONVERGED):
        solver = _solver(
            options.objective, case.steps, options.max_wall_s, options.max_iterations, compiled
        ).nlpsol
        sol = solver(x0=z0, p=p_nlp, lbx=lo, ubx=hi)
        stats = solver.stats()
        iterations += int(stats.get("iter_count", 0))
        z = np.asarray(sol["x"]).ravel()
    wall_ms = 1e3 * (time.perf_counter() - start)
    lam_x = np.asarray(sol["lam_x"]).ravel()
    active = _active_bounds(z, lam_x, lo, hi, options.bounds)
    ipopt_status = str(stats.get("return_status", "unknown"))
    solved = callbacks.outcome(ipopt_status, active, iterations, wall_ms, sol["f"], _MESSAGES)
    m1, m2 = (M_SCALE_NMM * z).tolist()
    tb_deg, ti_deg = angles_from_moments(m1, m2, s.eiy_Nmm2, s.eiz_Nmm2, *h)
    check = final_run(case, tb_deg, ti_deg, params=params)
    warnings = closure_warnings(check, options.objective)
    if warnings:
        solved["message"] += (
            f" But the space closed at step {check.closed_at_step} of {case.steps}: these "
            "bends are for the molar when its bracket meets the loop (see caveats)."
        )
    return Result(
        tip_back_deg=tb_deg,
        toe_in_deg=ti_deg,
        m1_Nmm=m1,
        m2_Nmm=m2,
        **solved,
        verified=check.final,
        steps_completed=check.steps_completed,
        closed_space=check.closed_space,
        closed_at_step=check.closed_at_step,
        travel_available_mm=check.travel_available_mm,
        warnings=warnings,
        beam_tip_back_deg=est.suggested_tip_back_deg,
        beam_toe_in_deg=est.suggested_toe_in_deg,
    )
