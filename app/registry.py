"""One entry per kind of work: its models, examples, job, limits and whether plans may hold it.

Everything the app knows about a kind is one ``Kind`` line in ``REGISTRY``; the worker's
job table (``app.services.jobs.JOBS``), the kinds a plan or background job may hold
(``PLAN_KINDS``, ``app.schemas.plans.PlanKind``, ``app.services.kinds``), the route bodies
(``app.deps``) and the limits (``app.limits.check_body``) all read it. Adding a kind is a
schemas module, a service module with its job, one line here and its router (a call of
``app.kind_routes.post_kind`` with the route's summary and description).

References are dotted names (``module:attribute``), imported on first use: this module
imports nothing of the app, so any layer may read it, and the HTTP process imports a job's
module (and so CasADi) only if it asks for the job itself.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


def load(reference: str) -> Any:
    """The attribute named by ``'module:attribute'``, its module imported."""
    module, _, attribute = reference.partition(":")
    return getattr(importlib.import_module(module), attribute)


@dataclass(frozen=True)
class Kind:
    """A kind of work; the references are ``'module:attribute'``.

    ``name`` is the job's name in the worker's table and the plan / job kind; ``limits`` is
    the kind's own check ``(body, settings) -> None`` beyond ``case.steps`` and
    ``history_every`` (which every body holds to); ``plannable``: a plan or background job
    may hold it.
    """

    name: str
    request: str
    response: str | None
    examples: str
    job: str
    limits: str | None = None
    plannable: bool = False

    def request_model(self) -> type:
        """The request body's model (a pydantic model)."""
        return load(self.request)

    def response_model(self) -> type | None:
        """The answer's model (None: the route answers something else, e.g. an image)."""
        return None if self.response is None else load(self.response)

    def openapi_examples(self) -> dict[str, Any]:
        """The route's named request examples."""
        return load(self.examples)

    def job_function(self) -> Callable[[dict], dict]:
        """The worker's job: the request as JSON in, the answer as JSON out."""
        return load(self.job)

    def limits_check(self) -> Callable[[Any, Any], None] | None:
        """The kind's own limits check ``(body, settings)``, if it has one."""
        return None if self.limits is None else load(self.limits)


REGISTRY: tuple[Kind, ...] = (
    Kind(
        "optimise",
        "app.schemas.optimise:OptimiseRequest",
        "app.schemas.optimise:OptimiseResponse",
        "app.schemas.optimise:OPTIMISE_EXAMPLES",
        "app.services.optimise:optimise_job",
        "app.limits:check_robust_scenarios",
        plannable=True,
    ),
    Kind(
        "simulate",
        "app.schemas.simulate:SimulateRequest",
        "app.schemas.simulate:SimulateResponse",
        "app.schemas.simulate:SIMULATE_EXAMPLES",
        "app.services.simulate:simulate_job",
        plannable=True,
    ),
    Kind(
        "calibrate",
        "app.schemas.calibrate:CalibrateRequest",
        "app.schemas.calibrate:CalibrateResponse",
        "app.schemas.calibrate:CALIBRATE_EXAMPLES",
        "app.services.calibrate:calibrate_job",
        "app.limits:check_calibration",
        plannable=True,
    ),
    Kind(
        "map",
        "app.schemas.map:MapRequest",
        "app.schemas.map:MapResponse",
        "app.schemas.map:MAP_EXAMPLES",
        "app.services.bendmap:map_job",
        "app.limits:check_map_grid",
        plannable=True,
    ),
    Kind(
        "sweep",
        "app.schemas.sweep:SweepSpec",
        "app.schemas.sweep:SweepResponse",
        "app.schemas.sweep:SWEEP_EXAMPLES",
        "app.services.sweep:sweep_job",
        "app.limits:check_sweep",
        plannable=True,
    ),
    # The beam estimate and the loop's force system run no steps, but their case is the
    # same Case whose schema shows the one step limit: they hold to it too.
    Kind(
        "beam",
        "app.schemas.beam:BeamRequest",
        "app.schemas.beam:BeamResponse",
        "app.schemas.common:PAPER_CASE_EXAMPLES",
        "app.services.beam:beam_job",
    ),
    Kind(
        "loop",
        "app.schemas.loop:LoopRequest",
        "app.schemas.loop:LoopResponse",
        "app.schemas.common:PAPER_CASE_EXAMPLES",
        "app.services.loop:loop_job",
    ),
    Kind(
        "plot",
        "app.schemas.simulate:PlotRequest",
        None,
        "app.schemas.simulate:PLOT_EXAMPLES",
        "app.services.plot:plot_job",
    ),
    Kind(
        "map_plot",
        "app.schemas.map:MapPlotRequest",
        None,
        "app.schemas.map:MAP_PLOT_EXAMPLES",
        "app.services.bendmap:map_plot_job",
        "app.limits:check_map_grid",
    ),
    # A tooth mesh to its anatomy record (root area, CR, 6x6 PDL stiffness), on the pool: the
    # film-law quadrature over up to LOOPBEND_MAX_MESH_FACES triangles.
    Kind(
        "anatomy",
        "app.schemas.anatomy:AnatomyRequest",
        "app.schemas.anatomy:AnatomyRecord",
        "app.schemas.anatomy:ANATOMY_EXAMPLES",
        "app.services.anatomy_mesh:anatomy_job",
    ),
)
"""Every kind, plannable ones first in the order plans and jobs list them."""

BY_NAME: dict[str, Kind] = {k.name: k for k in REGISTRY}
"""Kind by name."""

PLAN_KINDS: tuple[str, ...] = tuple(k.name for k in REGISTRY if k.plannable)
"""The kinds a plan or a background job may hold."""
