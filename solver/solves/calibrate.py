"""Calibration: fit catalogue parameters to a user's observations (MODEL.md 5.3).

Weighted least squares ``min sum ((y(theta) - y_obs) / sigma)^2`` (plus Gaussian prior
terms ``((theta - mean) / sd)^2``) with IPOPT, exact Jacobians from the tangent-linear
rollout (``solver.forward.tangent``; once compiled, its lane library: each observation's
run one lane group, the fitted parameters' directions as lanes) through the exact map
``theta -> params`` of ``solver.solves.catalogue``, the Gauss-Newton Hessian ``2 J^T J``,
and every parameter on a log scale: the decision is ``z = log(theta - origin)`` with the
catalogue's ``origin`` (0 for the positive parameters, below the schema's limit for the
signed angles, e.g. -90 deg for the loop's inclination); "relative" standard errors are
relative to ``theta - origin``.

Uncertainty (Gauss-Newton): ``cov_z = s^2 (J_z^T J_z)^-1`` with ``s^2 = SSR / (n - p)`` when
``n > p`` (else, or with ``absolute_sigma``, ``s^2 = 1``: the sigmas are taken as given);
standard errors ``theta se_z`` (delta method), 95 % intervals ``exp(z +- t se_z)`` (t of
``n - p`` degrees of freedom when ``s`` is estimated, else 1.96), correlations of ``cov_z``.
Identifiability from the singular values of ``J_z`` (relative sensitivities): a direction
whose singular value is below 1e-3 of the largest, or along which the relative standard
error exceeds 50 %, a pair with ``|corr| > 0.95``, a parameter with a relative standard
error above 50 %, or fewer observed values than parameters is flagged.

Units as the catalogue names say; observed angles in degrees with the signs of MODEL.md 1.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.special import stdtrit  # t quantile (scipy.stats imports for seconds)

from solver.engine import tangents
from solver.forward import batch, tangent
from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.case import Case
from solver.solves import callbacks
from solver.solves import catalogue as cat
from solver.solves.callbacks import BufferCallback, Outcome, dense, nonzeros

MAX_OBSERVATIONS = 50
"""Most observations in one fit (the HTTP layer answers 422 above)."""
CORRELATION_LIMIT = 0.95
RELATIVE_ERROR_LIMIT = 0.5
SINGULAR_RATIO_LIMIT = 1e-3
QUANTITIES = (*tangent.QUANTITIES, "tip_tooth_deg", "rotation_tooth_deg")
"""Observable quantities: the tangent rollout's, and the tip and rotation in the tooth's own
frame (``solver.forward.rollout.OUTPUTS``), turned here from the occlusal tip and rotation
by the tooth frame's angle (``solver.model.parameters.tooth_frame_rad``), derivatives
included (a fitted crown inclination turns the frame)."""
_TIP, _ROT = tangent.QUANTITIES.index("tip_deg"), tangent.QUANTITIES.index("rotation_deg")
_EXP_MAX = 700.0
"""Largest exponent of an interval end (a hopeless fit's interval stays finite: e^700)."""


@dataclass(frozen=True)
class Measurement:
    """One observed value: ``quantity`` (``QUANTITIES``) after ``step`` (None: the
    observation's last step), with its standard deviation ``sigma`` (same unit)."""

    quantity: str
    value: float
    sigma: float
    step: int | None = None


@dataclass(frozen=True)
class Observation:
    """Bends (angles in deg, or moment pairs in N mm when ``moments_Nmm`` is given), the run
    length (None: the case's steps) and what was observed."""

    measurements: tuple[Measurement, ...]
    angles_deg: tuple[float, float] = (0.0, 0.0)
    moments_Nmm: tuple[float, float] | None = None
    steps: int | None = None
    label: str = ""


@dataclass(frozen=True)
class FitParameter:
    """A catalogue parameter to fit, its bounds and its start (catalogue units)."""

    name: str
    low: float
    high: float
    start: float


@dataclass(frozen=True)
class Prior:
    """Gaussian prior ``N(mean, sd^2)`` on a fitted parameter (catalogue units)."""

    mean: float
    sd: float


@dataclass(frozen=True)
class Options:
    """Limits of the fit; ``progress(evaluations, weighted SSR)`` is called per evaluation."""

    max_iterations: int = 100
    max_wall_s: float = 5.0
    absolute_sigma: bool = False
    compiled: bool | None = None
    progress: Callable[[int, float], None] | None = None


@dataclass(frozen=True)
class FittedParameter:
    name: str
    value: float
    start: float
    low: float
    high: float
    standard_error: float | None
    interval_low: float | None
    interval_high: float | None
    relative_standard_error: float | None
    at_bound: bool


@dataclass(frozen=True)
class Residual:
    observation: int
    label: str
    quantity: str
    step: int
    observed: float
    model: float
    sigma: float
    weighted: float
    """(model - observed) / sigma."""


@dataclass(frozen=True)
class WeakDirection:
    singular_value: float
    ratio_to_largest: float
    relative_standard_error: float | None
    combination: dict[str, float]
    """Unit vector over log(parameter): the data hardly change along it."""


@dataclass(frozen=True)
class Identifiability:
    identifiable: bool
    singular_values: list[float]
    weak_directions: list[WeakDirection]
    correlated_pairs: list[tuple[str, str, float]]
    poorly_determined: list[str]
    messages: list[str]


@dataclass(frozen=True)
class ObservationRun:
    observation: int
    label: str
    steps: int
    closed_space: bool
    closed_at_step: int | None


class ClosedObservation(ValueError):
    """An observation whose run closes the space at the start values: the closure step
    jumps with the parameters, so the residual is not smooth there and no fit is made."""

    def __init__(self, run: ObservationRun) -> None:
        self.run = run
        super().__init__(
            f"observations[{run.observation}]: the run closes the space at step "
            f"{run.closed_at_step} of {run.steps} at the start values"
        )


@dataclass(frozen=True)
class Result(Outcome):
    parameters: list[FittedParameter]
    correlation: list[list[float | None]] | None
    residuals: list[Residual]
    runs: list[ObservationRun]
    identifiability: Identifiability
    n_residuals: int
    degrees_of_freedom: int
    residual_scale: float
    """``s``: sqrt(SSR / (n - p)), or 1 when the sigmas are taken as given."""
    scaled_by_residuals: bool
    case: Case
    assumptions: list[str] = field(default_factory=list)


class _Problem:
    """Residuals and their Jacobian in ``z = log theta`` for one fit (cached per point)."""

    def __init__(
        self,
        case: Case,
        observations: list[Observation],
        fit: list[FitParameter],
        priors: dict[str, Prior],
        compiled: bool | None,
        progress: Callable[[int, float], None] | None = None,
    ) -> None:
        self.progress = progress
        self.map = cat.Mapping(case)
        self.fit = fit
        self.idx = [cat.INDEX[f.name] for f in fit]
        self.priors = [(j, priors[f.name]) for j, f in enumerate(fit) if f.name in priors]
        self.observations = observations
        rows = []  # (observation, quantity row, step (1-based), value, sigma)
        for i, o in enumerate(observations):
            last = o.steps or case.steps
            for m in o.measurements:
                step = m.step or last
                if not 1 <= step <= last:
                    raise ValueError(f"observations[{i}]: step {step} outside 1..{last}")
                rows.append((i, QUANTITIES.index(m.quantity), step, m.value, m.sigma))
        if not rows:
            raise ValueError("no observed values")
        self.rows = rows
        self.y_obs = np.array([r[3] for r in rows])
        self.sigma = np.array([r[4] for r in rows])
        # one rollout length for all (the run lengths; compiled for the warmed-up counts)
        self.n_steps = max(o.steps or case.steps for o in observations)
        self.nd = tangent.direction_buckets(len(fit))
        self._fallback: tuple[ca.Function, list] | None = None
        self.compiled = compiled
        self.by_step: dict[int, list[tuple[int, int, int]]] = {}  # step -> (row, obs., quantity)
        for k, (i, quantity, step, _, _) in enumerate(rows):
            self.by_step.setdefault(step, []).append((k, i, quantity))
        self._cache: OrderedDict[bytes, tuple] = OrderedDict()
        self.evaluations = 0

    def fallback(self) -> tuple[ca.Function, list[list[tuple[ca.DM, list[tuple[int, int]]]]]]:
        """(the tangent rollout of ``tangent.outputs_function``, per observation its groups of
        (step selection matrix, (row, column) pairs)): what :meth:`model` runs when the lane
        library is not there; built at its first use (the selection matrices alone, dense
        n_steps x columns, take milliseconds)."""
        if self._fallback is None:
            function = tangent.outputs_function(self.n_steps, self.nd, self.compiled)
            rows, k_sel = self.rows, tangent.SELECT_COLUMNS
            groups_all = []
            for i in range(len(self.observations)):
                mine = [k for k, r in enumerate(rows) if r[0] == i]
                steps = sorted({rows[k][2] for k in mine})
                groups = []
                for g in range(0, len(steps), k_sel):
                    part = steps[g : g + k_sel]
                    select = np.zeros((self.n_steps, k_sel))
                    for col, s in enumerate(part):
                        select[s - 1, col] = 1.0
                    where = [(k, part.index(rows[k][2])) for k in mine if rows[k][2] in part]
                    groups.append((ca.DM(select), where))
                groups_all.append(groups)
            self._fallback = (function, groups_all)
        return self._fallback

    def theta(self, z: np.ndarray) -> np.ndarray:
        th = self.map.theta_ref.copy()
        th[self.idx] = cat.ORIGIN[self.idx] + np.exp(z)
        return th

    def _lanes(self) -> tangents.Tangents | None:
        """The compiled library of the observed quantities, when it is to be used and built."""
        lib = tangent.quantities_library() if self.compiled is not False else None
        return lib if lib is not None and lib.ready else None

    def _model_in_lanes(
        self, lib: tangents.Tangents, th: np.ndarray, params: np.ndarray, dparams: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`model` through the lane library: every observation's run one lane group
        (its value once, the fitted parameters' directions as lanes), one call per step
        observed."""
        scale = th[self.idx] - cat.ORIGIN[self.idx]  # d theta / d z
        seeds_p = dparams[:, self.idx] * scale
        turn = self._tooth_turn(params, dparams, scale)
        constants, directions = [], []
        # bent rest shape off: the constants at zero bends with the bend rows set, once
        once = ro.bends_enter_as_entries(params)
        if once:
            n_bends = len(ro.bend_rows())
            zero = np.zeros((n_bends, len(self.idx)))
            q0, dq0 = tangent.lane_inputs(params, np.zeros(n_bends), seeds_p, zero)
        for o in self.observations:
            moments = None if o.moments_Nmm is None else np.asarray(o.moments_Nmm)
            bends, dbends = self.map.bends(th, np.radians(o.angles_deg), moments)
            seeds_b = dbends[:, self.idx] * scale
            if once:
                q = ro.set_bend_rows(q0.copy(), bends)
                dq = ro.set_bend_rows(dq0.copy().T, seeds_b).T
            else:
                q, dq = tangent.lane_inputs(params, bends, seeds_p, seeds_b)
            constants.append(q)
            directions.append(dq)
        q_all, dq_all = np.column_stack(constants), np.stack(directions, axis=-1)
        y = np.zeros(len(self.rows))
        jac = np.zeros((len(self.rows), len(self.idx)))
        for step, rows in self.by_step.items():
            runs = sorted({i for _, i, _ in rows})
            values, derivs = lib.run(q_all[:, runs], dq_all[:, :, runs], step - 1)
            n_q = len(tangent.QUANTITIES)
            for k, i, quantity in rows:
                col = runs.index(i)
                if quantity < n_q:
                    y[k] = values[quantity, col]
                    jac[k, :] = derivs[:, quantity, col]
                    continue
                y[k], jac[k, :] = turn(
                    quantity,
                    values[_TIP, col],
                    values[_ROT, col],
                    derivs[:, _TIP, col],
                    derivs[:, _ROT, col],
                )
        return y, jac

    def _tooth_turn(self, params: np.ndarray, dparams: np.ndarray, scale: np.ndarray):
        """``(quantity, tip, rot, d tip / dz, d rot / dz) -> (value, d value / dz)`` of a
        tooth-frame quantity: the occlusal tip and rotation turned by the tooth frame's
        ``tau`` (rad), whose own derivative ``d tau / dz`` enters too."""
        v = prm.PARAMS.unpack(params)
        tau = float(prm.tooth_frame_rad(params))
        dtau = -v.crown_sets_tooth_frame * dparams[prm.PARAMS["crown_inclination_rad"], self.idx]
        dtau = dtau * scale
        c, s = math.cos(tau), math.sin(tau)

        def turn(q: int, tip: float, rot: float, d_tip: np.ndarray, d_rot: np.ndarray):
            if QUANTITIES[q] == "tip_tooth_deg":  # c tip - s rot
                return c * tip - s * rot, c * d_tip - s * d_rot - (s * tip + c * rot) * dtau
            # rotation_tooth_deg: s tip + c rot
            return s * tip + c * rot, s * d_tip + c * d_rot + (c * tip - s * rot) * dtau

        return turn

    def model(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Model values at the rows and d values / d z."""
        th = self.theta(z)
        params, dparams = self.map.params(th)
        lib = self._lanes()
        if lib is not None:
            return self._model_in_lanes(lib, th, params, dparams)
        nf, nd = len(self.idx), self.nd
        y = np.zeros(len(self.rows))
        jac = np.zeros((len(self.rows), nf))
        scale = th[self.idx] - cat.ORIGIN[self.idx]  # d theta / d z
        seeds_p = np.zeros((params.size, nd))
        seeds_p[:, :nf] = dparams[:, self.idx] * scale
        n_q = len(tangent.QUANTITIES)
        turn = self._tooth_turn(params, dparams, scale)
        function, groups = self.fallback()
        for i, o in enumerate(self.observations):
            angles = np.radians(o.angles_deg)
            moments = None if o.moments_Nmm is None else np.asarray(o.moments_Nmm)
            bends, dbends = self.map.bends(th, angles, moments)
            seeds_b = np.zeros((2, nd))
            seeds_b[:, :nf] = dbends[:, self.idx] * scale
            for select, where in groups[i]:
                values, derivs = function(params, bends, seeds_p, seeds_b, select)
                values, derivs = values.full(), derivs.full()
                for k, col in where:
                    q = self.rows[k][1]
                    if q < n_q:
                        y[k] = values[q, col]
                        jac[k, :] = derivs[[n_q * d + q for d in range(nf)], col]
                        continue
                    y[k], jac[k, :] = turn(
                        q,
                        values[_TIP, col],
                        values[_ROT, col],
                        derivs[[n_q * d + _TIP for d in range(nf)], col],
                        derivs[[n_q * d + _ROT for d in range(nf)], col],
                    )
        return y, jac

    def residuals(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(weighted residuals with prior rows, their Jacobian in z, model values)."""
        z = np.asarray(z, dtype=float).ravel()
        key = z.tobytes()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.evaluations += 1
        y, jac = self.model(z)
        r = (y - self.y_obs) / self.sigma
        jr = jac / self.sigma[:, None]
        if self.priors:
            origin = cat.ORIGIN[self.idx]
            th = origin + np.exp(z)
            extra_r, extra_j = [], []
            for j, prior in self.priors:
                extra_r.append((th[j] - prior.mean) / prior.sd)
                row = np.zeros(len(self.idx))
                row[j] = (th[j] - origin[j]) / prior.sd
                extra_j.append(row)
            r = np.concatenate([r, extra_r])
            jr = np.vstack([jr, extra_j])
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(jr))):
            r = np.full_like(r, np.nan)
        out = (r, jr, y)
        if self.progress is not None:
            self.progress(self.evaluations, float(r @ r))
        self._cache[key] = out
        if len(self._cache) > 4:
            self._cache.popitem(last=False)
        return out


class _Objective(ca.Callback):
    """f(z) = sum r^2 with its gradient as the Jacobian (IPOPT needs both)."""

    def __init__(self, problem: _Problem, n: int) -> None:
        ca.Callback.__init__(self)
        self._p, self._n = problem, n
        self._jac: ca.Callback | None = None
        self.construct("calibration_objective", {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1)

    def eval(self, args: list) -> list:
        r, _, _ = self._p.residuals(np.asarray(args[0]))
        return [ca.DM(float(r @ r))]

    def has_eval_buffer(self) -> bool:  # NumPy on CasADi's buffers, no DM per call
        return True

    def eval_buffer(self, arg: tuple, res: tuple) -> int:
        r, _, _ = self._p.residuals(np.frombuffer(arg[0], dtype=np.float64).copy())
        if res[0] is not None:
            np.frombuffer(res[0], dtype=np.float64)[:] = float(r @ r)
        return 0

    def has_jacobian(self) -> bool:
        return True

    def get_jacobian(self, name: str, inames: list, onames: list, opts: dict) -> ca.Callback:
        self._jac = _Gradient(self._p, self._n, name)
        return self._jac


class _Gradient(ca.Callback):
    def __init__(self, problem: _Problem, n: int, name: str) -> None:
        ca.Callback.__init__(self)
        self._p, self._n = problem, n
        self.construct(name, {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._n, 1) if i == 0 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, self._n)

    def eval(self, args: list) -> list:
        r, jr, _ = self._p.residuals(np.asarray(args[0]))
        return [ca.DM(2.0 * jr.T @ r).T]

    def has_eval_buffer(self) -> bool:
        return True

    def eval_buffer(self, arg: tuple, res: tuple) -> int:
        r, jr, _ = self._p.residuals(np.frombuffer(arg[0], dtype=np.float64).copy())
        if res[0] is not None:
            np.frombuffer(res[0], dtype=np.float64)[:] = 2.0 * jr.T @ r
        return 0


def _hessian(problem: _Problem, n: int) -> BufferCallback:
    """hess_lag: upper triangle of lam_f * 2 J^T J (Gauss-Newton)."""

    sparsity = ca.Sparsity.upper(n)

    def upper(args: list) -> list:
        _, jr, _ = problem.residuals(args[0])
        return [nonzeros(float(args[2][0]) * 2.0 * jr.T @ jr, sparsity)]

    return BufferCallback(  # NumPy on CasADi's buffers
        "calibration_hessian",
        [("x", dense(n)), ("p", dense(0)), ("lam_f", dense(1)), ("lam_g", dense(0))],
        [("triu_hess_gamma_x_x", sparsity)],
        upper,
    )


_MESSAGES = {
    "converged": "IPOPT converged; the fitted values minimise the weighted squared residuals.",
    "bound_limited": "The best fit sits on a bound ({bounds}); widen it if that bound is not a "
    "physical limit.",
    "max_iterations": "IPOPT stopped at its iteration limit; the best point found is returned.",
    "time_limit": "IPOPT stopped at its wall-time limit; the best point found is returned.",
    "failed": "IPOPT did not converge ({ipopt}); the best point found is returned.",
}


def origins(parameters: list[FitParameter]) -> np.ndarray:
    """The catalogue's log-scale origin of each fitted parameter (``z = log(theta - origin)``)."""
    return np.array([cat.ORIGIN[cat.INDEX[f.name]] for f in parameters], dtype=float)


def check_inputs(
    case: Case, observations: list[Observation], fit: list[FitParameter], priors: dict[str, Prior]
) -> None:
    """ValueError naming what is wrong (the HTTP layer checks the same rules first)."""
    if not observations:
        raise ValueError("observations: at least one observation is needed")
    if len(observations) > MAX_OBSERVATIONS:
        raise ValueError(f"observations: at most {MAX_OBSERVATIONS}, got {len(observations)}")
    if not fit:
        raise ValueError("fit: name at least one parameter")
    names = [f.name for f in fit]
    for f in fit:
        if f.name not in cat.INDEX:
            raise ValueError(f"fit: unknown parameter {f.name!r}; known: {', '.join(cat.NAMES)}")
        origin = float(cat.ORIGIN[cat.INDEX[f.name]])
        if not origin <= f.low < f.high:
            raise ValueError(f"fit.{f.name}: need {origin:g} <= low < high, got {f.low}, {f.high}")
        if not f.low <= f.start <= f.high or f.start <= origin:
            raise ValueError(
                f"fit.{f.name}: start {f.start} outside the bounds "
                f"[{f.low}, {f.high}] (or not above {origin:g})"
            )
    if len(set(names)) != len(names):
        raise ValueError("fit: a parameter is named twice")
    if "pdl_youngs_modulus_MPa" in names and not cat.uses_pdl_film(case):
        raise ValueError(
            "fit.pdl_youngs_modulus_MPa: the case brings its own "
            "molar.substructure_stiffness, so the PDL modulus does not enter"
        )
    for name in priors:
        if name not in names:
            raise ValueError(f"priors.{name}: only fitted parameters can carry a prior")


def fit(
    case: Case,
    observations: list[Observation],
    parameters: list[FitParameter],
    priors: dict[str, Prior] | None = None,
    options: Options | None = None,
) -> Result:
    """Fit ``parameters`` to ``observations`` starting from ``case`` (see the module doc)."""
    priors = priors or {}
    options = options or Options()
    check_inputs(case, observations, parameters, priors)
    start_case = cat.with_values(case, {f.name: f.start for f in parameters})
    problem = _Problem(
        start_case, observations, parameters, priors, options.compiled, options.progress
    )
    origin = origins(parameters)
    z0 = np.log([f.start for f in parameters] - origin)
    for run in _runs(start_case, problem):
        if run.closed_space:
            raise ClosedObservation(run)
    if not np.all(np.isfinite(problem.residuals(z0)[0])):
        raise ValueError(
            "the model cannot be evaluated at the start (the rollout diverges or "
            "is not finite for this case): no fit can be made"
        )
    n = len(parameters)
    objective, hessian = _Objective(problem, n), _hessian(problem, n)
    z = ca.MX.sym("z", n)
    solver = ca.nlpsol(
        "calibration",
        "ipopt",
        {"x": z, "f": objective(z)},
        {
            "hess_lag": hessian,
            "print_time": False,
            "error_on_fail": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "tol": 1e-8,
                "acceptable_tol": 1e-5,
                "acceptable_iter": 2,
                "acceptable_obj_change_tol": 1e-10,
                "max_iter": options.max_iterations,
                "max_wall_time": options.max_wall_s,
            },
        },
    )
    with np.errstate(divide="ignore"):
        lbz = np.log([f.low for f in parameters] - origin)
    ubz = np.log([f.high for f in parameters] - origin)
    t0 = time.perf_counter()
    sol = solver(x0=z0, lbx=lbz, ubx=ubz)
    wall_ms = 1e3 * (time.perf_counter() - t0)
    st = solver.stats()
    ipopt_status = str(st.get("return_status", "unknown"))
    z_hat = np.clip(np.asarray(sol["x"]).ravel(), lbz, ubz)
    r, jz, y = problem.residuals(z_hat)
    if not np.all(np.isfinite(r)):  # the best point is not evaluable: fall back to the start
        z_hat = z0
        r, jz, y = problem.residuals(z_hat)
        ipopt_status = f"{ipopt_status} (no evaluable point better than the start)"
    lam = np.asarray(sol["lam_x"]).ravel()
    return _summarise(
        case,
        problem,
        parameters,
        z_hat,
        r,
        jz,
        y,
        lam,
        lbz,
        ubz,
        options,
        ipopt_status,
        int(st.get("iter_count", 0)),
        wall_ms,
        float(r @ r),
    )


def _summarise(
    case: Case,
    problem: _Problem,
    parameters: list[FitParameter],
    z: np.ndarray,
    r: np.ndarray,
    jz: np.ndarray,
    y: np.ndarray,
    lam: np.ndarray,
    lbz: np.ndarray,
    ubz: np.ndarray,
    options: Options,
    ipopt_status: str,
    iterations: int,
    wall_ms: float,
    objective_value: float,
) -> Result:
    names = [f.name for f in parameters]
    n_par, n_res = len(parameters), r.size
    n_data = len(problem.rows)
    dof = n_res - n_par
    ssr = float(r @ r)
    scaled = dof > 0 and not options.absolute_sigma
    s2 = ssr / dof if scaled else 1.0
    origin = origins(parameters)
    theta = origin + np.exp(z)
    u, sv, vt = np.linalg.svd(jz, full_matrices=False)
    sv_max = float(sv.max()) if sv.size else 0.0
    singular = sv.size < n_par or sv_max == 0.0 or sv.min() < 1e-10 * sv_max
    cov = None if singular else s2 * np.linalg.inv(jz.T @ jz)
    active = []
    for j, f in enumerate(parameters):
        span = max(ubz[j] - lbz[j], 1e-12) if math.isfinite(lbz[j]) else 1.0
        if abs(lam[j]) > 1e-7 and (z[j] - lbz[j] <= 1e-6 * span or ubz[j] - z[j] <= 1e-6 * span):
            side = "low" if z[j] - lbz[j] <= 1e-6 * span else "high"
            active.append(f"{f.name}.{side} = {getattr(f, side):g}")
    quantile = float(stdtrit(dof, 0.975)) if scaled else 1.959963984540054
    fitted = []
    for j, f in enumerate(parameters):
        se_z = None if cov is None else math.sqrt(max(cov[j, j], 0.0))
        at = any(a.startswith(f.name + ".") for a in active) or bool(
            z[j] <= lbz[j] + 1e-9 or z[j] >= ubz[j] - 1e-9
        )
        fitted.append(
            FittedParameter(
                name=f.name,
                value=float(theta[j]),
                start=f.start,
                low=f.low,
                high=f.high,
                standard_error=None if se_z is None else float((theta[j] - origin[j]) * se_z),
                interval_low=None
                if se_z is None
                else float(origin[j] + math.exp(min(z[j] - quantile * se_z, _EXP_MAX))),
                interval_high=None
                if se_z is None
                else float(origin[j] + math.exp(min(z[j] + quantile * se_z, _EXP_MAX))),
                relative_standard_error=se_z,
                at_bound=at,
            )
        )
    corr = None
    if cov is not None:
        d = np.sqrt(np.diag(cov))
        corr = (cov / np.outer(d, d)).tolist()
    ident = _identifiability(names, sv, vt, cov, s2, n_data)
    residuals = [
        Residual(
            observation=row[0],
            label=problem.observations[row[0]].label,
            quantity=QUANTITIES[row[1]],
            step=row[2],
            observed=row[3],
            model=float(y[k]),
            sigma=row[4],
            weighted=float(r[k]),
        )
        for k, row in enumerate(problem.rows)
    ]
    calibrated = cat.with_values(case, dict(zip(names, theta.tolist(), strict=True)))
    runs = _runs(calibrated, problem)
    solved = callbacks.outcome(
        ipopt_status, active, iterations, wall_ms, objective_value, _MESSAGES
    )
    assumptions = []
    if not scaled:
        assumptions.append(
            "standard errors take the sigmas as given (s = 1): "
            + (
                "absolute_sigma was asked for"
                if options.absolute_sigma
                else f"{n_res} residuals do not exceed {n_par} parameters"
            )
        )
    else:
        assumptions.append(
            f"standard errors scaled by s = {math.sqrt(s2):.4g} "
            f"(sqrt(SSR / (n - p)), n - p = {dof})"
        )
    for run in runs:
        if run.closed_space:
            assumptions.append(
                f"observations[{run.observation}]: the space closed at step "
                f"{run.closed_at_step}; later values are the closed state"
            )
    return Result(
        parameters=fitted,
        correlation=corr,
        residuals=residuals,
        runs=runs,
        identifiability=ident,
        **solved,
        n_residuals=n_res,
        degrees_of_freedom=dof,
        residual_scale=math.sqrt(s2),
        scaled_by_residuals=scaled,
        case=calibrated,
        assumptions=assumptions,
    )


def _identifiability(
    names: list[str], sv: np.ndarray, vt: np.ndarray, cov: np.ndarray | None, s2: float, n_data: int
) -> Identifiability:
    messages: list[str] = []
    weak: list[WeakDirection] = []
    sv_max = float(sv.max()) if sv.size else 0.0
    for k in range(sv.size):
        ratio = float(sv[k] / sv_max) if sv_max > 0 else 0.0
        rel = math.sqrt(s2) / float(sv[k]) if sv[k] > 0 else None
        if ratio < SINGULAR_RATIO_LIMIT or rel is None or rel > RELATIVE_ERROR_LIMIT:
            v = vt[k] * (1.0 if vt[k][np.argmax(np.abs(vt[k]))] > 0 else -1.0)
            combo = {n: float(c) for n, c in zip(names, v, strict=True) if abs(c) >= 0.05}
            weak.append(WeakDirection(float(sv[k]), ratio, rel, combo))
            terms = " ".join(f"{c:+.2f} log {n}" for n, c in combo.items())
            rel_text = "unbounded" if rel is None else f"{100 * rel:.3g} %"
            messages.append(
                f"the data hardly fix the combination {terms} (singular value "
                f"{ratio:.2g} of the largest; relative error along it {rel_text})"
            )
    pairs: list[tuple[str, str, float]] = []
    poor: list[str] = []
    if cov is not None:
        d = np.sqrt(np.diag(cov))
        corr = cov / np.outer(d, d)
        for a in range(len(names)):
            for b in range(a + 1, len(names)):
                if abs(corr[a, b]) > CORRELATION_LIMIT:
                    pairs.append((names[a], names[b], float(corr[a, b])))
                    messages.append(
                        f"{names[a]} and {names[b]} are correlated "
                        f"({corr[a, b]:+.3f}): the data fix one given the other"
                    )
        for j, name in enumerate(names):
            if d[j] > RELATIVE_ERROR_LIMIT:
                poor.append(name)
                messages.append(f"{name} has a relative standard error of {100 * d[j]:.3g} %")
    else:
        messages.append(
            "the Gauss-Newton matrix is singular: some parameters do not change "
            "the observed values at all (no standard errors)"
        )
    if n_data < len(names):
        messages.append(f"{n_data} observed values cannot fix {len(names)} parameters")
    ok = not messages
    return Identifiability(ok, [float(v) for v in sv], weak, pairs, poor, messages)


def _runs(case: Case, problem: _Problem) -> list[ObservationRun]:
    """Space closure of each observation's run with the fitted case (plain rollout)."""
    mapping = cat.Mapping(case)
    params = mapping.params(mapping.theta_ref)[0]
    closed_row = ro.OUTPUTS["closed"]
    runs = []  # (steps, bends) per observation
    for o in problem.observations:
        moments = None if o.moments_Nmm is None else np.asarray(o.moments_Nmm)
        bends, _ = mapping.bends(mapping.theta_ref, np.radians(o.angles_deg), moments)
        runs.append((o.steps or case.steps, bends))
    done: dict[int, int] = {}  # observation -> steps completed, from the compiled record steps
    if batch.library_ready():  # the closure without the per-step outputs
        for steps in sorted({n for n, _ in runs}):
            mine = [i for i, (n, _) in enumerate(runs) if n == steps]
            rec = batch.final_records(params, np.column_stack([runs[i][1] for i in mine]), steps)
            done.update(
                (i, int(rec.steps_completed[k]))
                for k, i in enumerate(mine)
                if rec.error[k] is None  # a run it rejects: the plain rollout decides below
            )
    out = []
    for i, (o, (steps, bends)) in enumerate(zip(problem.observations, runs, strict=True)):
        if i in done:
            closed_at = done[i] + 1 if done[i] < steps else None
        else:
            _, outputs = ro.rollout_function(steps)(params, bends)
            flags = np.flatnonzero(outputs.full()[closed_row] > 0.5)
            closed_at = int(flags[0]) + 1 if flags.size else None
        out.append(ObservationRun(i, o.label, steps, closed_at is not None, closed_at))
    return out
