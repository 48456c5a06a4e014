"""Calibration: a CalibrateRequest in, the CalibrateResponse out (MODEL.md 5.3).

``check_request`` applies the rules a JSON Schema cannot state (the observation limit, the
bounds against the case's values, priors on fitted parameters) and raises a 422
``ServiceError`` naming the field and the rule; the route checks them before any work is
handed to a worker, ``calibrate`` checks them again (it is also what other callers, the
command line or a stored job, run).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from app import budget
from app.errors import ServiceError, field_error, rule_error
from app.schemas.bends import BendMoments
from app.schemas.calibrate import DEFAULT_SIGMA, CalibrateRequest, FitSpec, Measured
from app.schemas.caveats import caveat

MAX_OBSERVATIONS = 50
"""Most observations in one fit (422 ``limit_exceeded`` above)."""
MAX_TOTAL_STEPS = 75_000
"""Most remodelling steps summed over the observations' runs (50 runs of 1500)."""


def _bounds(spec: FitSpec) -> tuple[float, float]:
    from solver import api

    default_low, default_high = api.CATALOGUE[api.CATALOGUE_INDEX[spec.name]].default_bounds()
    low = default_low if spec.low is None else spec.low
    high = default_high if spec.high is None else spec.high
    return low, high


def specs(req: CalibrateRequest) -> list[FitSpec]:
    """The ``fit`` list with plain names as specs."""
    return [FitSpec(name=f) if isinstance(f, str) else f for f in req.fit]


def check_request(req: CalibrateRequest, max_steps: int) -> None:
    """Raise a 422 ServiceError for a body no fit can be made from (see the module doc)."""
    from solver import api

    n_obs = len(req.observations)
    if n_obs > MAX_OBSERVATIONS:
        raise field_error(
            "observations",
            "max_observations",
            f"{n_obs} observations is above the limit of {MAX_OBSERVATIONS}",
            "limit_exceeded",
        )
    total = 0
    for i, o in enumerate(req.observations):
        steps = o.steps or req.case.steps
        if steps > max_steps:
            raise field_error(
                f"observations.{i}.steps",
                "max_steps",
                f"{steps} steps is above the limit of {max_steps} steps",
                "limit_exceeded",
            )
        total += steps
        for q in DEFAULT_SIGMA:
            values = getattr(o, q)
            items = values if isinstance(values, list) else [values]
            for j, item in enumerate(items):
                if isinstance(item, Measured) and item.step is not None and item.step > steps:
                    where = f"observations.{i}.{q}" + (f".{j}" if isinstance(values, list) else "")
                    raise field_error(
                        f"{where}.step",
                        "step_within_run",
                        f"step {item.step} is after the run's last step {steps}",
                    )
    if total > MAX_TOTAL_STEPS:
        raise field_error(
            "observations",
            "max_total_steps",
            f"the runs add up to {total} steps, above the limit of {MAX_TOTAL_STEPS} steps",
            "limit_exceeded",
        )
    values = api.catalogue_values(req.case)
    seen: set[str] = set()
    for j, spec in enumerate(specs(req)):
        where = f"fit.{j}"
        if spec.name in seen:
            raise field_error(where, "unique_parameters", f"{spec.name} is named twice")
        seen.add(spec.name)
        entry = api.CATALOGUE[api.CATALOGUE_INDEX[spec.name]]
        lo_lim, hi_lim, lo_in, hi_in = entry.schema_bounds()
        low, high = _bounds(spec)
        for side, v in (("low", low), ("high", high)):
            above = v >= lo_lim if lo_in else v > lo_lim
            inside = above and (v <= hi_lim if hi_in else v < hi_lim)
            if not inside:
                raise field_error(
                    f"{where}.{side}",
                    "within_case_limits",
                    f"{spec.name} {side} {v:g} is outside the case's limits "
                    f"{'[' if lo_in else '('}{lo_lim:g}, {hi_lim:g}"
                    f"{']' if hi_in else ')'}",
                )
        if not low < high:
            raise field_error(
                where, "low_below_high", f"{spec.name}: low {low:g} must be below high {high:g}"
            )
        start = values[api.CATALOGUE_INDEX[spec.name]] if spec.start is None else spec.start
        origin = "the case's value" if spec.start is None else "start"
        if not low <= start <= high:
            raise field_error(
                where,
                "bounds_contain_start",
                f"{spec.name}: the bounds [{low:g}, {high:g}] exclude the start "
                f"{start:g} ({origin})",
            )
        log_origin = float(api.CATALOGUE_ORIGIN[api.CATALOGUE_INDEX[spec.name]])
        if not start > log_origin:
            raise field_error(
                where,
                "positive_start",
                f"{spec.name}: the start {start:g} ({origin}) must be above {log_origin:g}: "
                f"the fit works on the log of {spec.name} - ({log_origin:g})",
            )
        if spec.name == "pdl_youngs_modulus_MPa" and not api.uses_pdl_film(req.case):
            raise field_error(
                f"{where}",
                "parameter_enters_model",
                "pdl_youngs_modulus_MPa does not enter a case with its own "
                "molar.substructure_stiffness",
            )
    for name in req.priors:
        if name not in seen:
            raise field_error(
                f"priors.{name}",
                "prior_on_fitted_parameter",
                f"{name} carries a prior but is not fitted",
            )


def _observations(req: CalibrateRequest) -> list:
    from solver import api

    out = []
    for o in req.observations:
        ms = []
        for q, default in DEFAULT_SIGMA.items():
            values = getattr(o, q)
            if values is None:
                continue
            for item in values if isinstance(values, list) else [values]:
                if isinstance(item, Measured):
                    ms.append(api.Measurement(q, item.value, item.sigma or default, item.step))
                else:
                    ms.append(api.Measurement(q, float(item), default))
        if isinstance(o.bends, BendMoments):
            bends = {"moments_Nmm": (o.bends.m1_Nmm, o.bends.m2_Nmm)}
        else:
            bends = {"angles_deg": (o.bends.tip_back_deg, o.bends.toe_in_deg)}
        out.append(api.CalibrationObservation(tuple(ms), steps=o.steps, label=o.label, **bends))
    return out


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def calibrate(
    req: CalibrateRequest,
    max_steps: int = 1_000_000,
    max_wall_s: float = 5.0,
    progress: Callable[[int, float], None] | None = None,
) -> dict:
    """Run the fit of ``req``; the CalibrateResponse as a JSON-able dict."""
    from solver import api

    check_request(req, max_steps)
    values = api.catalogue_values(req.case)
    fit = []
    for spec in specs(req):
        low, high = _bounds(spec)
        start = values[api.CATALOGUE_INDEX[spec.name]] if spec.start is None else spec.start
        fit.append(api.FitParameter(spec.name, low, high, float(start)))
    priors = {k: api.FitPrior(v.mean, v.sd) for k, v in req.priors.items()}
    options = api.CalibrationOptions(
        max_wall_s=max_wall_s, absolute_sigma=req.absolute_sigma, progress=progress
    )
    try:
        r = api.fit(req.case, _observations(req), fit, priors, options)
    except api.ClosedObservation as exc:
        run = exc.run
        raise field_error(
            f"observations.{run.observation}.steps",
            "run_within_space",
            f"the run closes the space at step {run.closed_at_step} of {run.steps} at the "
            "start values: the closure step jumps with the fitted parameters, so no smooth "
            f"fit exists; give steps of at most {run.closed_at_step - 1}, or place the loop "
            "further from the molar bracket (case.loop.distance_from_molar_bracket_mm, mm)",
        ) from exc
    if r.status == "time_limit":
        raise time_limit_error(max_wall_s, r.iterations)
    out = response(r)
    out["caveats"] = _bend_caveats(req) + out["caveats"]
    return out


def time_limit_error(max_wall_s: float, iterations: int) -> ServiceError:
    """422 ``fit_time_limit``: the fit stopped at IPOPT's wall-time limit, no values (not
    503: neither a client nor the job runner should retry the same fit under the same
    limit)."""
    if budget.in_background():
        hint = (
            "it ran out of the background job's limit too (LOOPBEND_JOB_IPOPT_MAX_WALL_S); "
            "fit fewer parameters or observations"
        )
    else:
        hint = (
            'submit it as a background job (POST /v1/jobs {"kind": "calibrate", "request": '
            "<this body>}), which runs under LOOPBEND_JOB_IPOPT_MAX_WALL_S"
        )
    message = (
        f"the fit stopped at the {max_wall_s:g} s time limit after {iterations} iterations, "
        f"before it converged: no fitted values; {hint}"
    )
    return rule_error(422, "fit_time_limit", "body", "time_limit", message)


def _bend_caveats(req: CalibrateRequest) -> list[dict]:
    """Observations whose bends were not given in full (taken as 0)."""
    out = []
    for i, o in enumerate(req.observations):
        missing = o.bends.taken_as_zero()
        where = f"observations.{i}.bends"
        if len(missing) == 2:
            out.append(
                caveat(
                    "observation_bends_empty",
                    f"observations[{i}] gives no bends: taken as no bends ({' = '.join(missing)}"
                    " = 0)",
                    where,
                )
            )
        else:
            out += [
                caveat(
                    "bend_taken_as_zero",
                    f"observations[{i}]: {m} not given: taken as 0",
                    f"{where}.{m}",
                )
                for m in missing
            ]
    return out


def _caveats(r: object) -> list[dict]:
    """The fit's own caveats: its statistics, closed runs, identifiability, convergence."""
    out = []
    for sentence in r.assumptions:
        if sentence.startswith("observations[") and "space closed" in sentence:
            index = sentence[len("observations[") : sentence.index("]")]
            out.append(caveat("observation_space_closed", sentence, f"observations.{index}.steps"))
        else:
            out.append(caveat("model_assumption", sentence))
    if not r.identifiability.identifiable:
        out += [caveat("parameters_not_identifiable", m, "fit") for m in r.identifiability.messages]
    if not r.success and r.status != "bound_limited":
        out.append(
            caveat(
                "fit_not_converged",
                f"the fit did not converge ({r.status}): {r.message} The values are the best "
                "point found, not a result",
                "fit",
            )
        )
    return out


def response(r: object) -> dict:
    """A ``solver.api.fit`` result as the CalibrateResponse JSON."""
    params = []
    for p in r.parameters:
        interval = None
        if _finite(p.interval_low) is not None and _finite(p.interval_high) is not None:
            interval = {"low": p.interval_low, "high": p.interval_high}
        params.append(
            {
                "name": p.name,
                "value": p.value,
                "start": p.start,
                "low": p.low,
                "high": p.high,
                "standard_error": _finite(p.standard_error),
                "interval_95": interval,
                "relative_standard_error": _finite(p.relative_standard_error),
                "at_bound": p.at_bound,
            }
        )
    corr = None
    if r.correlation is not None and all(math.isfinite(v) for row in r.correlation for v in row):
        corr = {"names": [p.name for p in r.parameters], "matrix": r.correlation}
    ident = r.identifiability
    ssr = sum(x.weighted**2 for x in r.residuals)
    return {
        "parameters": params,
        "correlation": corr,
        "residuals": [
            {
                "observation": x.observation,
                "label": x.label,
                "quantity": x.quantity,
                "step": x.step,
                "observed": x.observed,
                "model": x.model,
                "sigma": x.sigma,
                "weighted_residual": x.weighted,
            }
            for x in r.residuals
        ],
        "observations": [
            {
                "observation": x.observation,
                "label": x.label,
                "steps": x.steps,
                "closed_space": x.closed_space,
                "closed_at_step": x.closed_at_step,
            }
            for x in r.runs
        ],
        "identifiability": {
            "identifiable": ident.identifiable,
            "singular_values": ident.singular_values,
            "weak_directions": [
                {
                    "combination": w.combination,
                    "singular_value_ratio": w.ratio_to_largest,
                    "relative_standard_error": _finite(w.relative_standard_error),
                }
                for w in ident.weak_directions
            ],
            "correlated_pairs": [
                {"parameters": [a, b], "correlation": c} for a, b, c in ident.correlated_pairs
            ],
            "poorly_determined": ident.poorly_determined,
            "messages": ident.messages,
        },
        "statistics": {
            "n_residuals": r.n_residuals,
            "degrees_of_freedom": r.degrees_of_freedom,
            "residual_scale": r.residual_scale,
            "scaled_by_residuals": r.scaled_by_residuals,
            "sum_of_squares": ssr,
        },
        "solver": {
            "status": r.status,
            "success": r.success,
            "iterations": r.iterations,
            "wall_ms": r.wall_ms,
            "message": r.message,
            "active_bounds": r.active_bounds,
            "ipopt_status": r.ipopt_status,
            "objective_value": r.objective_value,
        },
        "case": r.case.model_dump(mode="json"),
        "assumptions": r.assumptions,
        "caveats": _caveats(r),
    }


def calibrate_job(payload: dict) -> dict:
    """Worker job: a CalibrateRequest as JSON in, the CalibrateResponse as JSON out."""
    from app.settings import get_settings
    from solver import api

    req = CalibrateRequest.model_validate(payload)
    settings = get_settings()
    for o in req.observations:
        api.note_request(o.steps or req.case.steps)
    return calibrate(req, settings.max_steps, budget.ipopt_max_wall_s())
