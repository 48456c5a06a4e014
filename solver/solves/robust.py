"""Robust bends: one pair of bends for a set of scenarios (MODEL.md 5.4).

The scenarios are cases (typically the base case with another friction coefficient; by
default mu = 0.10, 0.15, 0.20, 0.25, 0.30, the paper's clinical range). One IPOPT problem
over all of them, with the sensitivity rollout (``solver.forward.sensitivity``) mapped over the
scenarios' parameter vectors for exact first derivatives:

- ``worst``: the epigraph form ``min t`` subject to ``-t <= r_s(b) <= t`` for every scenario
  and both residuals (limited-memory quasi-Newton Hessian: the problem's curvature is in
  its corners, not in its objective);
- ``mean_square``: ``min (1/S) sum_s r_s(b)^T r_s(b)`` with the Gauss-Newton Hessian.

Residuals ``r_s = (sqrt(w_tip) tip_s, sqrt(w_rot) rot_s)``, final tip and rotation in degrees
(signs as MODEL.md 1). The decision is the pair of bend ANGLES, shared by every scenario
(the wire is bent once, whatever the friction); moment pairs are reported with the base
case's ``h`` and ``E I``. Every scenario's figures are verified afterwards by an
independent forward run (``solver.forward.simulate``), at the robust bends and at the nominal bends
(the ``final`` objective solved for the base case alone).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING, Literal

import casadi as ca
import numpy as np

from solver.engine.jit import jit_available
from solver.forward import batch, sensitivity
from solver.forward import rollout as ro
from solver.model import beam
from solver.model import parameters as prm
from solver.model.bends import BendAngles, BendPair, moments_from_angles
from solver.model.case import BendBounds, Case
from solver.model.layout import Entry, Layout
from solver.model.overrides import apply
from solver.solves import callbacks, inverse
from solver.solves.callbacks import BufferCallback, LastPoint, Outcome, Solver, dense, nonzeros

if TYPE_CHECKING:
    from solver.forward.simulate import StepRecord

Measure = Literal["worst", "mean_square"]

BEND_SCALE_DEG = 10.0
"""Scale of the decision variables: z = bend / 10 deg is of order one."""

DEFAULT_FRICTIONS = (0.10, 0.15, 0.20, 0.25, 0.30)
"""The paper's clinical friction range (MODEL.md 5.4)."""

DECISION = Layout(
    "Robust decision",
    [
        Entry("tip_back_10deg", 1, "10 deg", "tip-back bend / 10 deg"),
        Entry("toe_in_10deg", 1, "10 deg", "toe-in bend / 10 deg"),
        Entry("bound_deg", 1, "deg", "epigraph bound t on every |residual| (worst only)"),
    ],
)
"""Layout of the decision vector (``mean_square`` uses the first two entries)."""


@lru_cache(maxsize=1)
def _augmented_size() -> int:
    return sensitivity.augmented_constants_function().size1_out(0)


@lru_cache(maxsize=16)
def nlp_parameters(n_scenarios: int) -> Layout:
    """Layout of the NLP parameter vector for ``n_scenarios`` scenarios (made once per count:
    its flat names alone take a millisecond)."""
    return Layout(
        "Robust NLP parameters",
        [
            Entry(
                "scenario_params",
                prm.PARAMS.size * n_scenarios,
                "(PARAMS)",
                "the scenarios' rollout parameters, PARAMS layout, one after the other",
            ),
            Entry(
                "scenario_constants",
                _augmented_size() * n_scenarios,
                "(constants)",
                "the scenarios' augmented rollout constants at zero bends "
                "(solver.forward.sensitivity.augmented_constants_function), one after the other",
            ),
            Entry("weight_tip", 1, "-", "weight of the tip residual"),
            Entry("weight_rotation", 1, "-", "weight of the rotation residual"),
        ],
    )


__doc__ = DECISION.document(nlp_parameters(1).document(__doc__))

_DEG_PER_Z_RAD = math.radians(BEND_SCALE_DEG)  # d bends_rad / d z


def default_scenarios() -> list[dict]:
    """The default scenario overrides: friction 0.10 to 0.30 in steps of 0.05."""
    return [{"mechanics": {"friction_coefficient": mu}} for mu in DEFAULT_FRICTIONS]


def scenario_case(base: Case, override: object) -> Case:
    """``base`` changed by the partial ``override`` (``solver.model.overrides``), validated."""
    return apply(base, override)


@dataclass(frozen=True)
class Options:
    """What to minimise over the scenarios and how hard to try."""

    measure: Measure = "worst"
    weight_tip: float = 1.0
    weight_rotation: float = 1.0
    bounds: BendBounds = field(default_factory=BendBounds)
    max_wall_s: float = 5.0
    max_iterations: int = 200


@dataclass(frozen=True)
class ScenarioFigures:
    """One scenario's verified final tip and rotation (deg) at one pair of bends."""

    tip_deg: float
    rotation_deg: float
    steps_completed: int
    closed_space: bool


@dataclass(frozen=True)
class Worst:
    """The worst case over the scenarios (deg): largest |tip|, |rotation| and their maximum."""

    abs_tip_deg: float
    abs_rotation_deg: float
    abs_max_deg: float

    @staticmethod
    def of(figures: list[ScenarioFigures]) -> Worst:
        tip = max(abs(f.tip_deg) for f in figures)
        rot = max(abs(f.rotation_deg) for f in figures)
        return Worst(tip, rot, max(tip, rot))


@dataclass(frozen=True)
class ScenarioReport:
    """A scenario (its changes to the base case) at the robust and at the nominal bends."""

    scenario: dict
    robust: ScenarioFigures
    nominal: ScenarioFigures


@dataclass(frozen=True)
class Report:
    """The robust answer beside the nominal one; every figure is a forward run."""

    measure: Measure
    scenarios: list[ScenarioReport]
    worst_robust: Worst
    worst_nominal: Worst
    nominal_bends: BendPair
    nominal_solver: inverse.Result
    """The nominal solve (objective ``final`` on the base case); its solver fields."""


@dataclass(frozen=True)
class Result(Outcome):
    """The robust bends, the solver outcome, the base case verified at the robust bends, and
    every scenario verified at the robust and at the nominal bends.

    The attribute names follow ``inverse.Result`` (``bends``, ``final``, ``solver``,
    ``beam_theory``) plus ``robust``; ``objective_value`` is deg for ``worst``, deg^2 for
    ``mean_square``.
    """

    tip_back_deg: float
    toe_in_deg: float
    m1_Nmm: float
    m2_Nmm: float
    final: StepRecord
    """The base case's forward run at the robust bends, last completed step."""
    beam_theory: BendAngles
    robust: Report
    steps_completed: int
    """Steps the base case's verification run completed (fewer if the space closed)."""
    closed_space: bool
    closed_at_step: int | None
    travel_available_mm: float
    warnings: list[str]
    """The base case's early space closure, if any (``inverse.closure_warnings``)."""

    @property
    def bends(self) -> BendPair:
        """The robust bends, in both forms (moments with the base case's h and E I)."""
        return BendPair(self.tip_back_deg, self.toe_in_deg, self.m1_Nmm, self.m2_Nmm)

    @property
    def solver(self) -> Result:
        """The solver outcome (status, iterations, ...): fields of this result."""
        return self


def _scenario_terms(
    n_steps: int, n_scen: int, compiled: bool, shared_constants: bool
) -> ca.Function:
    """``(z (2), P) -> (r (2S), J (2S x 2))``: the weighted final residuals (tips then
    rotations, deg) of every scenario and their exact Jacobian d r / d z, from the
    sensitivity rollout (``solver.forward.sensitivity``) mapped over the scenarios on two threads.

    ``shared_constants`` (every scenario's bent rest shape off): the scenarios' augmented
    constants are computed once per solve, at zero bends, and only their two bend rows set
    from ``z`` (``solver.forward.rollout.bends_enter_as_entries``), so an iteration runs the
    compiled steps alone; otherwise the constants are computed from the parameters."""
    layout = nlp_parameters(n_scen)
    z = ca.MX.sym("z", 2)
    p = ca.MX.sym("p", layout.size)
    v = layout.unpack(p)
    bends = ca.repmat(z * _DEG_PER_Z_RAD, 1, n_scen)
    sw_tip, sw_rot = ca.sqrt(v.weight_tip), ca.sqrt(v.weight_rotation)
    if shared_constants:
        row_tb, row_ti = ro.bend_rows()  # the same rows in the augmented constants
        assert row_ti == row_tb + 1, "the bend rows of the constants must be adjacent"
        q = ca.reshape(v.scenario_constants, _augmented_size(), n_scen)
        q = ca.vertcat(q[:row_tb, :], bends, q[row_ti + 1 :, :])
        sens = sensitivity.final_core(n_steps, compiled)
        sens = sens.map(n_scen, "thread", 2) if n_scen > 1 else sens.map(1)
        a, j = sens(q)
    else:
        params = ca.reshape(v.scenario_params, prm.PARAMS.size, n_scen)
        sens = sensitivity.final_angles_and_jacobian_function(n_steps, compiled)
        sens = sens.map(n_scen, "thread", 2) if n_scen > 1 else sens.map(1)
        a, j = sens(params, bends)
    # a (2, S); j (4, S): dtip/dtb, drot/dtb, dtip/dti, drot/dti
    r = ca.vertcat(sw_tip * a[0, :].T, sw_rot * a[1, :].T)
    j_tip = sw_tip * ca.horzcat(j[0, :].T, j[2, :].T) * _DEG_PER_Z_RAD
    j_rot = sw_rot * ca.horzcat(j[1, :].T, j[3, :].T) * _DEG_PER_Z_RAD
    return ca.Function(
        "robust_terms", [z, p], [r, ca.vertcat(j_tip, j_rot)], ["z", "p"], ["r", "jacobian"]
    )


def _scenario_residuals(n_steps: int, n_scen: int, compiled: bool) -> ca.Function:
    """``(z (2), P) -> r (2S)``: the same residuals from the plain rollout (about a quarter of
    the cost), for the objective at IPOPT's trial points."""
    layout = nlp_parameters(n_scen)
    z = ca.MX.sym("z", 2)
    p = ca.MX.sym("p", layout.size)
    v = layout.unpack(p)
    params = ca.reshape(v.scenario_params, prm.PARAMS.size, n_scen)
    bends = ca.repmat(z * _DEG_PER_Z_RAD, 1, n_scen)
    fwd = ro.rollout_function(n_steps, compiled)
    fwd = fwd.map(n_scen, "thread", 2) if n_scen > 1 else fwd.map(1)
    finals, _ = fwd(params, bends)
    theta = finals[ro.STATE["theta_rad"], :]
    tips, rots = (180.0 / math.pi) * theta[1, :].T, -(180.0 / math.pi) * theta[2, :].T
    r = ca.vertcat(ca.sqrt(v.weight_tip) * tips, ca.sqrt(v.weight_rotation) * rots)
    return ca.Function("robust_residuals", [z, p], [r], ["z", "p"], ["r"])


class _Terms:
    """``(z, P) -> (r, J)`` of :func:`_scenario_terms`, NumPy in and out: with shared
    constants through the compiled steps library of the sensitivity steps once it is built
    (``solver.forward.sensitivity.final_terms``; the same operations on the same numbers, so the
    same bits, tested), else the CasADi function."""

    def __init__(self, n_steps: int, n_scen: int, compiled: bool, shared: bool) -> None:
        self._casadi = _scenario_terms(n_steps, n_scen, compiled, shared)
        self._n_steps, self._n_scen = n_steps, n_scen
        self._compiled, self._shared = compiled, shared
        self._layout = nlp_parameters(n_scen)
        self._read = LastPoint(self._unpack)  # kept while p stays (one solve)
        self._fast = False

    def fast(self) -> bool:
        """True when the terms come from the compiled steps library (which, once loaded,
        stays)."""
        if not self._fast:
            self._fast = self._shared and sensitivity.final_library_ready(self._compiled)
        return self._fast

    def _unpack(self, p: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(the scenarios' augmented constants at zero bends as columns, sqrt of the tip and
        rotation weights) of the NLP parameters ``p``."""
        v = self._layout.unpack(p)
        q0 = v.scenario_constants.reshape(self._n_scen, _augmented_size()).T.copy()
        return q0, float(np.sqrt(v.weight_tip)), float(np.sqrt(v.weight_rotation))

    def __call__(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.fast():
            r, j = self._casadi(z, p)
            return np.asarray(r), np.asarray(j)
        q0, sw_tip, sw_rot = self._read(np.asarray(p, dtype=float))
        bends = np.asarray(z, dtype=float).ravel() * _DEG_PER_Z_RAD
        a, j = sensitivity.final_terms(ro.set_bend_rows(q0.copy(), bends), self._n_steps, True)
        r = np.concatenate([sw_tip * a[0], sw_rot * a[1]])
        j_tip = sw_tip * np.column_stack([j[0], j[2]]) * _DEG_PER_Z_RAD
        j_rot = sw_rot * np.column_stack([j[1], j[3]]) * _DEG_PER_Z_RAD
        return r.reshape(-1, 1), np.vstack([j_tip, j_rot])


class _Shared:
    """The residuals and their Jacobian at one iterate, computed once (``LastPoint``); the
    residuals alone at other points from the plain rollout (line searches try many), unless
    the compiled steps library gives both for less."""

    def __init__(self, terms: _Terms, plain: ca.Function | None = None) -> None:
        self._fast = terms.fast
        self._terms = LastPoint(terms)
        self._plain = plain

    def __call__(self, z: object, p: object) -> tuple[np.ndarray, np.ndarray]:
        r, j = self._terms(z, p)
        return r.ravel(), j

    def residuals(self, z: object, p: object) -> np.ndarray:
        """The residuals alone: from the cache if this is the iterate, else the plain rollout."""
        if self._plain is None or self._terms.holds(z, p) or self._fast():
            return self(z, p)[0]
        return np.asarray(self._plain(z, p)).ravel()


_IPOPT = {"print_level": 0, "sb": "yes"}


@lru_cache(maxsize=16)
def _solver(
    measure: Measure,
    n_steps: int,
    n_scen: int,
    max_wall_s: float,
    max_iterations: int,
    compiled: bool,
    shared_constants: bool = True,
) -> Solver:
    """The IPOPT solver for one measure, step count and scenario count (built once)."""
    plain = _scenario_residuals(n_steps, n_scen, compiled) if measure == "mean_square" else None
    shared = _Shared(_Terms(n_steps, n_scen, compiled, shared_constants), plain)
    n_p, m = nlp_parameters(n_scen).size, 2 * n_scen
    limits = {"max_iter": max_iterations, "max_wall_time": max_wall_s}
    # no multipliers of p, no nlp_grad: they would need derivatives of the callbacks
    base = {"print_time": False, "error_on_fail": False, "calc_lam_p": False, "no_nlp_grad": True}
    p = ca.MX.sym("p", n_p)
    if measure == "worst":
        # x = (z, t); g = (r - t, r + t) with r - t <= 0 <= r + t
        def g_of(args: list) -> list:
            r, _ = shared(args[0][:2], args[1])
            t = float(args[0][2])
            return [np.concatenate([r - t, r + t])]

        def jac_of(args: list) -> list:
            r, j = shared(args[0][:2], args[1])
            t = float(args[0][2])
            ones = np.ones((m, 1))
            jac = np.vstack([np.hstack([j, -ones]), np.hstack([j, ones])])
            return [np.concatenate([r - t, r + t]), jac]

        # NumPy on CasADi's buffers (no DM per argument and result)
        ins = [("x", dense(3)), ("p", dense(n_p))]
        g_cb = BufferCallback("robust_g", ins, [("g", dense(2 * m))], g_of)
        jac_cb = BufferCallback(
            "robust_jac_g", ins, [("g", dense(2 * m)), ("jac_g_x", dense(2 * m, 3))], jac_of
        )
        x = ca.MX.sym("x", 3)
        options = {
            **base,
            "jac_g": jac_cb,
            "ipopt": {
                **_IPOPT,
                **limits,
                "tol": 1e-9,
                "acceptable_tol": 1e-7,
                "hessian_approximation": "limited-memory",
                # SR1 instead of BFGS updates: 7.8 iterations on average instead of 9.9 over
                # 12 cases, the same bends to 4e-9 deg (docs/PERFORMANCE.md)
                "limited_memory_update_type": "sr1",
            },
        }
        nlp = {"x": x, "p": p, "f": x[2], "g": g_cb(x, p)}
        solver = ca.nlpsol(f"robust_worst_{n_steps}_{n_scen}", "ipopt", nlp, options)
        return Solver(solver, (g_cb, jac_cb))
    scale = 1.0 / n_scen

    upper = ca.Sparsity.upper(2)

    def f_of(args: list) -> list:  # trial points: the plain rollout (line searches try many)
        r = shared.residuals(args[0], args[1])
        return [scale * float(r @ r)]

    def grad_of(args: list) -> list:
        r, j = shared(args[0], args[1])
        return [scale * float(r @ r), 2.0 * scale * (j.T @ r)]

    def hess_of(args: list) -> list:
        _, j = shared(args[0], args[1])
        lam_f = float(args[2][0])
        return [nonzeros(lam_f * 2.0 * scale * (j.T @ j), upper)]

    ins = [("x", dense(2)), ("p", dense(n_p))]
    f_cb = BufferCallback("robust_f", ins, [("f", dense(1))], f_of)
    grad_cb = BufferCallback(
        "robust_grad_f", ins, [("f", dense(1)), ("grad_f_x", dense(2))], grad_of
    )
    hess_cb = BufferCallback(
        "robust_hess_lag",
        [*ins, ("lam_f", dense(1)), ("lam_g", dense(0))],
        [("triu_hess_gamma_x_x", upper)],
        hess_of,
    )
    z = ca.MX.sym("z", 2)
    options = {
        **base,
        "grad_f": grad_cb,
        "hess_lag": hess_cb,
        # the mean square does not vanish: a tighter tol only makes the line search back off
        # adaptive barrier (as the nominal solve): 4 or 5 iterations instead of 5
        "ipopt": {
            **_IPOPT,
            **limits,
            "tol": 1e-8,
            "acceptable_tol": 1e-6,
            "mu_strategy": "adaptive",
        },
    }
    nlp = {"x": z, "p": p, "f": f_cb(z, p)}
    solver = ca.nlpsol(f"robust_mean_square_{n_steps}_{n_scen}", "ipopt", nlp, options)
    return Solver(solver, (f_cb, grad_cb, hess_cb))


def _verify(
    cases: list[Case],
    bends_deg: list[tuple[float, float]],
    params: np.ndarray | None = None,
    constants_at_zero: np.ndarray | None = None,
) -> tuple[list[ScenarioFigures], batch.Records]:
    """Forward runs of every case at every bend pair (one vectorised evaluation), in the order
    bends_deg[0] x cases, bends_deg[1] x cases, ...; a run the model rejects raises
    ValueError naming it. ``params``: the cases' parameter vectors as columns, if known;
    ``constants_at_zero``: their rollout constants at zero bends as columns, when every
    case's bends enter the constants as entries (``ro.bends_enter_as_entries``): the runs'
    constants are then these with the bend rows set, not computed again. Also answers the
    runs' ``batch.Records``."""
    if params is None:
        params = np.column_stack([prm.parameter_vector(c) for c in cases])
    p = np.tile(params, (1, len(bends_deg)))
    b = np.radians(np.repeat(np.array(bends_deg, dtype=float), len(cases), axis=0).T)
    q = None
    if constants_at_zero is not None:
        q = ro.set_bend_rows(np.tile(constants_at_zero, (1, len(bends_deg))), b)
    rec = batch.final_records(p, b, cases[0].steps, run_constants=q)
    out = []
    for k, error in enumerate(rec.error):
        if error is not None:
            raise ValueError(f"scenario {k % len(cases)}: {error}")
        out.append(
            ScenarioFigures(
                float(rec.tip_deg[k]),
                float(rec.rotation_deg[k]),
                int(rec.steps_completed[k]),
                bool(rec.closed_space[k]),
            )
        )
    return out, rec


_MESSAGES = {
    "converged": "IPOPT converged; every scenario was verified by a forward run at these bends.",
    "bound_limited": "The robust bends sit on a bound: {bounds}. Widen it to do better over "
    "the scenarios.",
    "max_iterations": "IPOPT stopped at its iteration limit; the best point found is returned.",
    "time_limit": "IPOPT stopped at its wall-time limit; the best point found is returned.",
    "failed": "IPOPT did not converge ({ipopt}); the best point found is returned.",
}


def optimise(
    base: Case,
    scenarios: list[Case],
    options: Options | None = None,
    labels: list[dict] | None = None,
) -> Result:
    """Robust bends for ``scenarios`` (full cases with ``base.steps`` steps each).

    Starts from the nominal answer (``inverse.optimise`` on ``base``, objective ``final``).
    ``labels`` are the scenarios' changes to the base case, reported as given (default: the
    fields where each scenario differs from ``base``). Raises ValueError when a scenario's
    step count differs from the base case's or a scenario cannot be run.
    """
    from solver.forward.simulate import final_run, from_record  # the verification runs

    options = options or Options()
    if not scenarios:
        raise ValueError("at least one scenario is needed")
    n_steps, n_scen = base.steps, len(scenarios)
    for i, c in enumerate(scenarios):
        if c.steps != n_steps:
            raise ValueError(
                f"scenarios[{i}].steps ({c.steps}) must equal case.steps "
                f"({n_steps}): the scenarios share one rollout length"
            )
    if jit_available():
        # every iteration runs the sensitivity rollout of every scenario: compiled code
        # (built once per step count, then kept) is many times faster than the VM
        ro.mark_hot(n_steps)
    nominal = inverse.optimise(
        base,
        inverse.Options(
            objective="final",
            weight_tip=options.weight_tip,
            weight_rotation=options.weight_rotation,
            bounds=options.bounds,
            max_wall_s=options.max_wall_s,
        ),
    )
    params = [prm.parameter_vector(c) for c in scenarios]
    columns = np.column_stack(params)
    layout = nlp_parameters(n_scen)
    shared_constants = all(ro.bends_enter_as_entries(v) for v in params)
    # compiled once built; the rollout's constants are their first rows
    augmented = np.column_stack(
        [sensitivity.augmented_constants(v, np.zeros(prm.N_BENDS)) for v in params]
    )
    at_zero = augmented[: ro.derived_function().size1_out(0)] if shared_constants else None
    start_figures, _ = _verify(
        scenarios, [(nominal.tip_back_deg, nominal.toe_in_deg)], columns, at_zero
    )
    p = layout.pack(
        scenario_params=np.concatenate(params),
        scenario_constants=augmented.ravel(order="F"),
        weight_tip=options.weight_tip,
        weight_rotation=options.weight_rotation,
    )
    b = options.bounds
    lo = np.array([b.tip_back_min_deg, b.toe_in_min_deg]) / BEND_SCALE_DEG
    hi = np.array([b.tip_back_max_deg, b.toe_in_max_deg]) / BEND_SCALE_DEG
    z0 = np.clip(np.array([nominal.tip_back_deg, nominal.toe_in_deg]) / BEND_SCALE_DEG, lo, hi)
    solver = _solver(
        options.measure,
        n_steps,
        n_scen,
        options.max_wall_s,
        options.max_iterations,
        ro.should_compile(n_steps),
        shared_constants,
    ).nlpsol
    m = 2 * n_scen
    start = time.perf_counter()
    if options.measure == "worst":
        sw = np.sqrt([options.weight_tip, options.weight_rotation])
        t0 = max(max(sw[0] * abs(f.tip_deg), sw[1] * abs(f.rotation_deg)) for f in start_figures)
        sol = solver(
            x0=np.append(z0, t0 + 1e-3),
            p=p,
            lbx=np.append(lo, 0.0),
            ubx=np.append(hi, np.inf),
            lbg=np.concatenate([-np.inf * np.ones(m), np.zeros(m)]),
            ubg=np.concatenate([np.zeros(m), np.inf * np.ones(m)]),
        )
    else:
        sol = solver(x0=z0, p=p, lbx=lo, ubx=hi)
    wall_ms = 1e3 * (time.perf_counter() - start)
    stats = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    lam_x = np.asarray(sol["lam_x"]).ravel()
    active = inverse._active_bounds(x[:2], lam_x[:2], lo, hi, b)  # the nominal solve's rules
    ipopt_status = str(stats.get("return_status", "unknown"))
    solved = callbacks.outcome(
        ipopt_status, active, stats.get("iter_count", 0), wall_ms, sol["f"], _MESSAGES
    )
    tb_deg, ti_deg = (BEND_SCALE_DEG * x[:2]).tolist()
    s = base.section()
    m1, m2 = moments_from_angles(
        tb_deg,
        ti_deg,
        s.eiy_Nmm2,
        s.eiz_Nmm2,
        base.mechanics.h_tip_mm(),
        base.mechanics.h_toe_mm(),
    )
    robust_figures, robust_records = _verify(scenarios, [(tb_deg, ti_deg)], columns, at_zero)
    nominal_figures = start_figures  # the nominal bends' runs, made before the solve
    if labels is None:
        labels = [_differences(base, c) for c in scenarios]
    est = beam.estimate(base)
    base_params = prm.parameter_vector(base)
    twin = next((k for k, v in enumerate(params) if np.array_equal(v, base_params)), None)
    if twin is not None:  # a scenario is the base case: its run at these bends is the check
        check = from_record(base, tb_deg, ti_deg, robust_records, twin)
    else:
        check = final_run(base, tb_deg, ti_deg, params=base_params)
    report = Report(
        measure=options.measure,
        scenarios=[
            ScenarioReport(lab, r, n)
            for lab, r, n in zip(labels, robust_figures, nominal_figures, strict=True)
        ],
        worst_robust=Worst.of(robust_figures),
        worst_nominal=Worst.of(nominal_figures),
        nominal_bends=nominal.bends,
        nominal_solver=nominal,
    )
    return Result(
        tip_back_deg=tb_deg,
        toe_in_deg=ti_deg,
        m1_Nmm=m1,
        m2_Nmm=m2,
        **solved,
        final=check.final,
        beam_theory=BendAngles(est.suggested_tip_back_deg, est.suggested_toe_in_deg),
        robust=report,
        steps_completed=check.steps_completed,
        closed_space=check.closed_space,
        closed_at_step=check.closed_at_step,
        travel_available_mm=check.travel_available_mm,
        warnings=inverse.closure_warnings(check, "final"),
    )


def _differences(base: Case, case: Case) -> dict:
    """The fields (nested) where ``case`` differs from ``base``."""

    def diff(a: dict, b: dict) -> dict:
        out = {}
        for key, value in b.items():
            if isinstance(value, dict) and isinstance(a.get(key), dict):
                sub = diff(a[key], value)
                if sub:
                    out[key] = sub
            elif a.get(key) != value:
                out[key] = value
        return out

    return diff(base.model_dump(mode="json"), case.model_dump(mode="json"))


def warm_up(
    n_steps: int = 1500, n_scenarios: int = len(DEFAULT_FRICTIONS), max_wall_s: float = 5.0
) -> None:
    """Build the default robust solvers (both measures, the default scenario count) and start
    building the compiled sensitivity steps library and the compiled constants in the
    background."""
    if jit_available():
        ro.mark_hot(n_steps)
        sensitivity.final_library()
        sensitivity.start_constants_build()
    for measure in ("worst", "mean_square"):
        _solver(
            measure,
            n_steps,
            n_scenarios,
            max_wall_s,
            Options.max_iterations,
            ro.should_compile(n_steps),
        )
