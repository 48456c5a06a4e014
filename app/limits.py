"""Size limits the routes check before handing work to a solver worker.

``check_steps(case, settings)`` and ``check_history(steps, history_every, settings)`` raise
a 422 ``ServiceError`` (code ``limit_exceeded``) whose detail names the field and the limit.
``check_body`` applies every limit of a kind of request: routes through the dependencies
of ``app.deps``, plans and jobs through ``app.services.kinds``, with the app's settings.
"""

from __future__ import annotations

import math

from app import registry
from app.errors import ServiceError, field_error
from app.settings import Settings


def _limit_error(field: str, rule: str, message: str) -> ServiceError:
    return field_error(field, rule, message, "limit_exceeded")


def _check_batch(
    field: str,
    count: int,
    unit: str,
    steps: int,
    limit: int,
    settings: Settings,
    *,
    of: str,
    per: str,
) -> None:
    """Reject ``count`` runs (points, rows) of ``steps`` steps above LOOPBEND_MAX_BATCH_STEPS;
    the message gives the most runs allowed (at most ``limit``) at that many steps."""
    budget = settings.max_batch_steps
    if count * steps > budget:
        largest = min(limit, max(1, budget // max(steps, 1)))
        raise _limit_error(
            field,
            "max_batch_steps",
            f"{count} {unit} {of} {steps} steps ({count * steps} steps in all) is above the "
            f"limit of {budget} steps per request: at {steps} steps {per} may have at most "
            f"{largest} {unit}",
        )


def check_steps(case: object, settings: Settings, field: str = "case.steps") -> int:
    """Reject ``case.steps`` (or an int) above LOOPBEND_MAX_STEPS; return the steps."""
    steps = int(getattr(case, "steps", case))
    limit = settings.max_steps
    if steps > limit:
        message = f"{steps} steps is above the limit of {limit} steps (LOOPBEND_MAX_STEPS)"
        raise _limit_error(field, "max_steps", message)
    return steps


def history_rows(steps: int, history_every: int) -> int:
    """Most rows of a history sampled every ``history_every`` steps, counting step 0, every
    ``history_every``-th step and the last step (an upper bound of what a run returns)."""
    return math.ceil(steps / history_every) + 1


def check_history(
    steps: int,
    history_every: int | None,
    settings: Settings,
    field: str = "history_every",
) -> int:
    """Reject a ``history_every`` that would return more than LOOPBEND_MAX_HISTORY_ROWS rows.

    Returns the number of rows (0 when ``history_every`` is None: no history).
    """
    if history_every is None:
        return 0
    if history_every < 1:
        raise _limit_error(field, "greater_than_equal", f"must be at least 1, got {history_every}")
    limit = settings.max_history_rows
    rows = history_rows(steps, history_every)
    if rows > limit:
        smallest = math.ceil(steps / (limit - 1))
        raise _limit_error(
            field,
            "max_history_rows",
            f"{steps} steps sampled every {history_every} give {rows} history rows, above the "
            f"limit of {limit} rows; use history_every >= {smallest}",
        )
    return rows


def check_map_points(points: int, steps: int, settings: Settings, field: str = "grid") -> int:
    """Reject a map of more than LOOPBEND_MAX_MAP_POINTS points, or whose points times steps
    exceed LOOPBEND_MAX_BATCH_STEPS; return the points. The message gives the largest map
    allowed."""
    limit = settings.max_map_points
    if points > limit:
        raise _limit_error(
            field, "max_map_points", f"{points} points is above the limit of {limit} points per map"
        )
    _check_batch(field, points, "points", steps, limit, settings, of="of", per="a map")
    return points


def check_scenarios(case: object, scenarios: list[dict], settings: Settings) -> list[object]:
    """The robust scenarios as full cases: at most LOOPBEND_MAX_SCENARIOS of them (422
    ``limit_exceeded``), each a valid case once merged into ``case`` (422 ``validation_error``
    naming ``scenarios.<i>.<field>`` and the rule)."""
    from pydantic import ValidationError

    from app.errors import validation_details
    from solver.api import apply_override

    limit = settings.max_scenarios
    if len(scenarios) > limit:
        raise _limit_error(
            "scenarios",
            "max_scenarios",
            f"{len(scenarios)} scenarios is above the limit of {limit} scenarios",
        )
    cases, details = [], []
    for i, override in enumerate(scenarios):
        try:
            cases.append(apply_override(case, override))
        except ValidationError as exc:
            for d in validation_details(exc.errors()):
                field = d["field"] if d["field"] != "body" else ""
                details.append({**d, "field": f"scenarios.{i}" + (f".{field}" if field else "")})
    if details:
        message = "; ".join(f"{d['field']}: {d['message']}" for d in details)
        raise ServiceError(422, "validation_error", message, details)
    return cases


def check_sweep(spec: object, settings: Settings) -> int:
    """Reject a sweep request of more than LOOPBEND_MAX_SWEEP_ROWS rows, with a run longer
    than LOOPBEND_MAX_STEPS, or whose rows times their longest run exceed
    LOOPBEND_MAX_BATCH_STEPS; return the rows. The message gives the largest allowed."""
    rows, steps = spec.row_count(), spec.longest_run()
    field = "samples" if spec.sampling == "random" else "vary"
    limit = settings.max_sweep_rows
    if rows > limit:
        raise _limit_error(
            field,
            "max_sweep_rows",
            f"{rows} rows is above the limit of {limit} rows per sweep request (larger "
            "sweeps: `loopbend sweep`, locally or on Dask)",
        )
    check_steps(steps, settings, "vary.steps" if "steps" in spec.vary else "case.steps")
    _check_batch(field, rows, "rows", steps, limit, settings, of="of up to", per="a sweep request")
    return rows


def check_robust_scenarios(body: object, settings: Settings) -> None:
    """Objective 'robust' (kind 'optimise'): the scenarios, see ``check_scenarios``."""
    if getattr(body, "objective", None) == "robust":
        check_scenarios(body.case, body.scenario_overrides(), settings)


def check_map_grid(body: object, settings: Settings) -> None:
    """Kinds 'map' and 'map_plot': the grid's points, and points times steps."""
    check_map_points(body.point_count(), body.case.steps, settings, field="grid")


def check_calibration(body: object, settings: Settings) -> None:
    """Kind 'calibrate': the rules of ``app.services.calibrate.check_request``."""
    from app.services.calibrate import check_request

    check_request(body, settings.max_steps)


def check_body(kind: str, body: object, settings: Settings) -> None:
    """Every limit a request of ``kind`` (its name in ``app.registry``) holds to, in one
    place for its route (``app.deps``) and for plans and jobs (``app.services.kinds``, which
    puts the fields under ``request.``): ``case.steps`` and ``history_every``, if the body
    has them, then the kind's own check (its registry entry's ``limits``)."""
    case = getattr(body, "case", None)
    if case is not None and hasattr(case, "steps"):
        check_steps(case, settings, field="case.steps")
        every = getattr(body, "history_every", None)
        if every is not None:
            check_history(case.steps, every, settings, field="history_every")
    own = registry.BY_NAME[kind].limits_check()
    if own is not None:
        own(body, settings)
