"""Request and response bodies shared by the routes (the Case itself lives in solver.model.case)."""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    SerializerFunctionWrapHandler,
    Tag,
    WithJsonSchema,
    model_serializer,
    model_validator,
)
from pydantic_core import PydanticCustomError

from solver.model.case import BendBounds, Case
from solver.model.overrides import CaseOverride


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class CaseBody(_Body):
    """A body carrying a case; ``{}`` means the paper's case."""

    case: Case = Field(default_factory=Case, description="The protraction case; {} = the paper's.")


PAPER_CASE_EXAMPLES = {
    "paper_default": {
        "summary": "The paper's case (all defaults)",
        "value": {},
    },
    "paper_end_of_closure": {
        "summary": "The paper's beam-theory case: C = 11.5 mm at the end of closure",
        "value": {"case": {"brackets": {"interbracket_distance_mm": 11.5}}},
    },
}


class BeamRequest(CaseBody):
    """Beam-theory estimate request."""

    net_force_N: float | None = Field(
        None,
        gt=0,
        le=10,
        description="Fix the net force F (N) instead of deriving it from P and friction.",
        examples=[None],
    )


class SuggestedBends(BaseModel):
    """Beam-theory bends: the predicted tip and rotation with play, to be bent in reverse."""

    tip_back_deg: float = Field(description="Tip-back bend, deg (positive opposes mesial tip).")
    toe_in_deg: float = Field(description="Toe-in bend, deg (positive opposes mesial-in rotation).")


class BeamResponse(BaseModel):
    """Closed-form estimate (paper equations 2 to 5; tip driven by the apical CR offset, rotation
    by the lingual one)."""

    net_force_ratio: float = Field(description="F / P, net force over protraction force.")
    net_force_N: float = Field(description="Net force F acting at the centre of resistance, N.")
    tip_deg: float = Field(description="Wire-driven tip, deg, positive = mesial crown tip.")
    rotation_deg: float = Field(description="Wire-driven rotation, deg, positive = mesial-in.")
    play_tip_deg: float = Field(description="Slot play about y, (slot_height - w) / W, deg.")
    play_rotation_deg: float = Field(description="Slot play about z, (slot_depth - b) / W, deg.")
    tip_with_play_deg: float = Field(description="tip_deg + play_tip_deg.")
    rotation_with_play_deg: float = Field(description="rotation_deg + play_rotation_deg.")
    suggested_bends: SuggestedBends = Field(description="Bends that cancel tip and rotation.")


class Health(BaseModel):
    """Liveness answer."""

    status: str = Field(description="'ok' when the process is alive.")
    version: str = Field(description="Service version.")


class Readiness(BaseModel):
    """Readiness answer with the solver pool's counts."""

    status: str = Field(description="'ready' when solver workers are built and accepting.")
    processes: int = Field(description="Configured solver worker processes.")
    idle: int = Field(description="Warmed-up workers waiting for a job.")
    busy: int = Field(description="Workers running a job.")
    starting: int = Field(description="Workers being started or warmed up.")
    in_flight: int = Field(description="Solver requests admitted and not yet answered.")
    max_in_flight: int = Field(description="Bound on in-flight solver requests (then 503).")
    restarts: int = Field(description="Workers killed and replaced since start.")


class _BendForm(_Body):
    """One form of the bends; a member left out is taken as 0 and named in the answer."""

    def taken_as_zero(self) -> list[str]:
        """The members this request did not give (taken as 0), in field order."""
        return [name for name in type(self).model_fields if name not in self.model_fields_set]

    @model_serializer(mode="wrap")
    def _only_given(self, handler: SerializerFunctionWrapHandler) -> dict[str, float]:
        # Dump only the members the client gave: a worker re-validating the dump still
        # knows which were taken as 0.
        return {k: v for k, v in handler(self).items() if k in self.model_fields_set}


class BendAngles(_BendForm):
    """Bends as angles, what a clinician bends (degrees; positive opposes tip / rotation)."""

    tip_back_deg: float = Field(
        0.0, ge=-45, le=45, description="Tip-back bend, deg.", examples=[11.5]
    )
    toe_in_deg: float = Field(0.0, ge=-45, le=45, description="Toe-in bend, deg.", examples=[9.9])


class BendMoments(_BendForm):
    """Bends as the paper's moment pairs m1 (tip-back) and m2 (toe-in), N mm."""

    m1_Nmm: float = Field(
        0.0,
        ge=-2000,
        le=2000,
        description="Tip-back moment pair m1 = beta_tb E Iy / h, N mm.",
        examples=[200.0],
    )
    m2_Nmm: float = Field(
        0.0,
        ge=-2000,
        le=2000,
        description="Toe-in moment pair m2 = beta_ti E Iz / h, N mm.",
        examples=[60.0],
    )


BOTH_FORMS_MESSAGE = (
    "give angles or moments, not both: tip_back_deg and toe_in_deg (deg), or m1_Nmm and "
    "m2_Nmm (N mm)"
)


def _bend_form(value: object) -> str | None:
    """The form a bends object is, told by its keys (None when it mixes both forms)."""
    if isinstance(value, dict):
        keys = set(value)
        angles, moments = (
            keys & BendAngles.model_fields.keys(),
            keys & BendMoments.model_fields.keys(),
        )
        if angles and moments:
            return None
        return "BendMoments" if moments else "BendAngles"
    return "BendMoments" if isinstance(value, BendMoments) else "BendAngles"


class _AnyOf:
    """JSON Schema ``anyOf`` for the choice: ``{}`` (no bends) is valid as either form."""

    def __get_pydantic_json_schema__(self, core_schema: Any, handler: Any) -> dict[str, Any]:
        schema = handler(core_schema)
        if "oneOf" in schema:
            schema["anyOf"] = schema.pop("oneOf")
        return schema


BendInput = Annotated[
    Annotated[BendAngles, Tag("BendAngles")] | Annotated[BendMoments, Tag("BendMoments")],
    Discriminator(
        _bend_form, custom_error_type="angles_or_moments", custom_error_message=BOTH_FORMS_MESSAGE
    ),
    _AnyOf(),
]
"""Bends as angles or as moment pairs, the form told by the keys given: errors name only
the form that was meant, and keys of both forms are one error, ``angles_or_moments``. A
member left out is 0 (``taken_as_zero()``). Use it wherever a request carries bends."""

BENDS_DESCRIPTION = (
    "Bends as angles {tip_back_deg, toe_in_deg} or as moment pairs {m1_Nmm, m2_Nmm}, not "
    "both. A member left out is taken as 0 and the answer says so (bends.taken_as_zero and "
    "warnings). Default: no bends."
)


def bends_note(taken_as_zero: list[str]) -> str | None:
    """The sentence that says which bend members were not given and were taken as 0."""
    if not taken_as_zero:
        return None
    return f"{' and '.join(taken_as_zero)} not given: taken as 0"


class Bends(BaseModel):
    """Bends in both forms (h per plane: case.mechanics bend_element_length_tip_mm / _toe_mm,
    default bend_element_length_mm)."""

    tip_back_deg: float = Field(description="Tip-back bend, deg (positive opposes mesial tip).")
    toe_in_deg: float = Field(description="Toe-in bend, deg (positive opposes mesial-in).")
    m1_Nmm: float = Field(description="Tip-back moment pair m1 = beta_tb E Iy / h, N mm.")
    m2_Nmm: float = Field(description="Toe-in moment pair m2 = beta_ti E Iz / h, N mm.")
    taken_as_zero: list[str] = Field(
        default_factory=list,
        description="Bend members the request did not give, taken as 0 (e.g. ['toe_in_deg']).",
    )


class ToothState(BaseModel):
    """The molar after a step; displacements are of the bracket centre (x mesial, y buccal, z
    occlusal)."""

    tip_deg: float = Field(description="Tip, deg; positive = mesial crown tip.")
    rotation_deg: float = Field(description="Rotation, deg; positive = mesial-in.")
    mesial_mm: float = Field(description="Bracket displacement along x, mm; positive = mesial.")
    extrusion_mm: float = Field(description="Bracket displacement along z, mm; + = occlusal.")
    buccal_mm: float = Field(description="Bracket displacement along y, mm; + = buccal.")
    net_force_N: float = Field(description="Mesial net force on the molar, P minus friction, N.")
    friction_N: float = Field(description="Friction between wire and slot, N.")
    anchorage_mesial_mm: float = Field(
        description="Anchorage unit's movement at the premolar bracket along x, mm; negative = "
        "distal = anchorage loss (0 with case.anchorage.mode 'fixed')."
    )
    anchorage_extrusion_mm: float = Field(
        description="Anchorage unit's movement at the premolar bracket along z, mm; + occlusal."
    )
    anchorage_tip_deg: float = Field(
        description="Anchorage unit's tip, deg; + mesial crown (towards the midline), "
        "- distal (into the space)."
    )
    molar_to_anchorage_ratio: float | None = Field(
        description="Molar's mesial movement over the anchorage's distal movement, both at "
        "their brackets; null while the anchorage has not moved distally (the fixed clamp)."
    )
    tip_tooth_deg: float = Field(
        description="Tip in the tooth's own frame, deg: about the molar's buccolingual axis "
        "(the occlusal y turned about x by minus case.molar.crown_inclination_deg); + mesial "
        "crown. Equals tip_deg when the crown is not inclined or "
        "case.molar.crown_sets_tooth_frame is false."
    )
    rotation_tooth_deg: float = Field(
        description="Rotation in the tooth's own frame, deg: about the molar's long axis; "
        "+ mesial-in. Equals rotation_deg when the crown is not inclined or "
        "case.molar.crown_sets_tooth_frame is false."
    )


class HistoryRow(ToothState):
    """The molar after step ``step``."""

    step: int = Field(description="Remodelling step.")


class SimulateRequest(CaseBody):
    """Forward simulation request."""

    bends: BendInput = Field(default_factory=BendAngles, description=BENDS_DESCRIPTION)
    history_every: int = Field(
        10,
        ge=1,
        le=1_000_000,
        description="Record every k-th step (the last completed step is always recorded); "
        "1 gives every step.",
        examples=[50],
    )


WARNINGS_DESCRIPTION = (
    "What to know before acting on this answer: the space closed before the last step, a "
    "bend member taken as 0. Empty when nothing was assumed."
)
TRAVEL_DESCRIPTION = (
    "Mesial travel the case allows before the molar bracket meets the loop, a - D/2 - W/2, "
    "mm (a = loop.distance_from_molar_bracket_mm, centre to centre)."
)


class SimulateResponse(BaseModel):
    """A forward run over case.steps remodelling steps."""

    final: ToothState = Field(description="The molar after the last completed step.")
    history: list[HistoryRow] = Field(description="The molar every history_every steps.")
    bends: Bends = Field(description="The bends used, in both forms.")
    steps_completed: int = Field(description="Steps run (fewer than asked if space closed).")
    closed_space: bool = Field(description="True when the bracket reached the loop.")
    closed_at_step: int | None = Field(description="Step at which the bracket met the loop.")
    travel_available_mm: float = Field(description=TRAVEL_DESCRIPTION)
    warnings: list[str] = Field(default_factory=list, description=WARNINGS_DESCRIPTION)
    timing_ms: float = Field(description="Solver wall time, ms.")
    model_version: str = Field(
        description="Package version + short fingerprint of the model "
        "(solver source, defaults, numerical libraries) that answered."
    )
    case_sha256: str = Field(
        description="SHA-256 of the case as canonical JSON, defaults filled in."
    )


SIMULATE_EXAMPLES = {
    "no_bends": {"summary": "The paper's case without bends", "value": {"history_every": 100}},
    "paper_bodily": {
        "summary": "The paper's bodily case, bends as angles (11.5 / 9.9 deg)",
        "value": {"bends": {"tip_back_deg": 11.5, "toe_in_deg": 9.9}, "history_every": 100},
    },
    "paper_moments": {
        "summary": "Bends as the paper's moment pairs (m1 = 200, m2 = 60 N mm)",
        "value": {"bends": {"m1_Nmm": 200.0, "m2_Nmm": 60.0}, "history_every": 100},
    },
}


class LoopRequest(CaseBody):
    """Loop force-system request."""

    bracket_position_mm: float = Field(
        0.0,
        ge=-5.0,
        le=40.0,
        description="Mesial travel of the molar bracket from its start (its x), mm.",
        examples=[0.0],
    )


class LoopResponse(BaseModel):
    """The wire's force system at the bracket."""

    bracket_position_mm: float = Field(description="Bracket position along x, mm.")
    flexibility_matrix: list[list[float]] = Field(
        description="6x6 Cw: loads (Fx,Fy,Fz,Mx,My,Mz) to (ux,uy,uz,rx,ry,rz); mm, rad, N, N mm."
    )
    stiffness_dofs: list[str] = Field(description="Dofs of stiffness_matrix, in order.")
    stiffness_matrix: list[list[float]] = Field(
        description="Inverse of the transverse and rotational block of Cw (the wire slides "
        "freely along x)."
    )
    load_deflection_rate_N_per_mm: float = Field(
        description="Occlusal force per mm of occlusal bracket activation, rotation held, N/mm."
    )
    moment_to_force_ratio_mm: float = Field(
        description="My / Fz of that activation, mm (signed: x mesial, y buccal, z occlusal)."
    )


class Weights(_Body):
    """Objective weights (dimensionless)."""

    tip: float = Field(1.0, ge=0, le=1000, description="Weight of the tip residual.")
    rotation: float = Field(1.0, ge=0, le=1000, description="Weight of the rotation residual.")

    @model_validator(mode="after")
    def _not_both_zero(self) -> Weights:
        if self.tip == 0 and self.rotation == 0:
            raise PydanticCustomError(
                "some_weight_positive",
                f"weights.tip ({self.tip}) and weights.rotation ({self.rotation}) must not both "
                "be zero: nothing would be minimised",
            )
        return self


DEFAULT_SCENARIOS = [
    {"mechanics": {"friction_coefficient": mu}} for mu in (0.10, 0.15, 0.20, 0.25, 0.30)
]
"""The default robust scenarios: the paper's clinical friction range."""


class OptimiseRequest(CaseBody):
    """Inverse-solve request."""

    objective: Literal["final", "trajectory", "robust"] = Field(
        "final",
        description="'final': final tip and rotation to zero; 'trajectory': mean square tip "
        "and rotation over all steps (upright throughout); 'robust': one pair of bends for "
        "all `scenarios` (see `robust_measure`).",
    )
    objective_frame: Literal["occlusal", "tooth"] = Field(
        "occlusal",
        description="Which frame's tip and rotation the objective drives to zero: 'occlusal' "
        "(tip_deg / rotation_deg, the occlusal-plane axes) or 'tooth' (tip_tooth_deg / "
        "rotation_tooth_deg, the molar's own axes, see case.molar.crown_inclination_deg). "
        "Objectives 'final' and 'trajectory'. The turn between them is orthogonal, so with "
        "equal weights and reachable zero angles both give the same bends.",
    )
    weights: Weights = Field(default_factory=Weights, description="Objective weights.")
    bounds: BendBounds = Field(default_factory=BendBounds, description="Bend bounds, deg.")
    initial_guess: BendAngles | None = Field(
        None, description="Start point; default the beam-theory suggestion (clipped)."
    )
    # --- objective "robust" (MODEL.md 5.4) ---
    scenarios: list[CaseOverride] | None = Field(
        None,
        min_length=1,
        description="objective 'robust': the scenarios, each a partial case that changes "
        "`case` (any field but steps); default friction 0.10, 0.15, 0.20, 0.25 and 0.30, the "
        "paper's clinical range. Each must give a valid case.",
        examples=[DEFAULT_SCENARIOS],
    )
    robust_measure: Literal["worst", "mean_square"] = Field(
        "worst",
        description="objective 'robust': 'worst' minimises the largest |final tip| or |final "
        "rotation| over the scenarios (epigraph form), 'mean_square' their mean square.",
    )

    @model_validator(mode="after")
    def _scenarios_need_robust(self) -> OptimiseRequest:
        if self.scenarios is not None and self.objective != "robust":
            raise PydanticCustomError(
                "scenarios_need_robust",
                f"scenarios are used by objective 'robust' only (objective is '{self.objective}')",
            )
        if self.objective_frame != "occlusal" and self.objective == "robust":
            raise PydanticCustomError(
                "objective_frame_not_robust",
                f"objective_frame '{self.objective_frame}' is for objectives 'final' and "
                "'trajectory' only; objective 'robust' reads the occlusal frame",
            )
        return self

    def scenario_overrides(self) -> list[dict]:
        """The scenarios as given (partial cases), or the default friction range."""
        if self.scenarios is None:
            return copy.deepcopy(DEFAULT_SCENARIOS)
        return [s.model_dump(mode="json", exclude_none=True) for s in self.scenarios]

    # answer checks (MODEL.md 5.4): see BendSensitivity and BendUncertainty
    sensitivity: bool = Field(
        False,
        description="Add d(m1, m2, tip-back, toe-in)/d(parameter) for every catalogue "
        "parameter at the optimum (implicit-function rule; objective 'final' only).",
    )
    uncertainty: dict[CatalogueName, ParameterRange] | None = Field(
        None,
        description='Ranges of catalogue parameters, e.g. {"friction_coefficient": '
        '{"low": 0.1, "high": 0.3}}: adds the linearised range of the bends and forward '
        "runs of the recommended bends at the box's corners (up to 3 parameters; else 64 "
        "sampled points). Objective 'final' only.",
    )


class SolverReport(BaseModel):
    """What IPOPT did."""

    status: Literal["converged", "bound_limited", "max_iterations", "time_limit", "failed"]
    success: bool = Field(description="True only for 'converged'.")
    iterations: int = Field(description="IPOPT iterations.")
    wall_ms: float = Field(description="IPOPT wall time, ms.")
    message: str = Field(description="What the status means for these bends.")
    active_bounds: list[str] = Field(description="Bounds that hold the answer back.")
    ipopt_status: str = Field(description="IPOPT's own return status.")
    objective_value: float = Field(description="Final objective, deg^2.")


# --- objective "robust": the answer's block (MODEL.md 5.4) ---
class ScenarioFigures(BaseModel):
    """A scenario's final tip and rotation at one pair of bends (an independent forward run)."""

    tip_deg: float = Field(description="Final tip, deg; positive = mesial crown tip.")
    rotation_deg: float = Field(description="Final rotation, deg; positive = mesial-in.")
    steps_completed: int = Field(description="Steps run (fewer if the space closed).")
    closed_space: bool = Field(description="True when the bracket reached the loop.")


class ScenarioReport(BaseModel):
    """One scenario at the robust and at the nominal bends."""

    scenario: dict = Field(description="The scenario's changes to the case, as given.")
    robust: ScenarioFigures = Field(description="At the robust bends.")
    nominal: ScenarioFigures = Field(description="At the nominal bends.")


class WorstCase(BaseModel):
    """The worst case over the scenarios."""

    abs_tip_deg: float = Field(description="Largest |final tip| over the scenarios, deg.")
    abs_rotation_deg: float = Field(description="Largest |final rotation|, deg.")
    abs_max_deg: float = Field(description="The larger of the two, deg.")


class RobustReport(BaseModel):
    """The robust bends beside the nominal ones; every figure is a forward run of the
    scenario's case at those bends, as /v1/simulate runs it."""

    measure: Literal["worst", "mean_square"] = Field(description="What was minimised.")
    scenarios: list[ScenarioReport] = Field(description="Every scenario, in request order.")
    worst_robust: WorstCase = Field(description="The worst case at the robust bends.")
    worst_nominal: WorstCase = Field(description="The worst case at the nominal bends.")
    nominal_bends: Bends = Field(
        description="The nominal bends: objective 'final' on `case` alone."
    )
    nominal_solver: SolverReport = Field(description="What IPOPT did for the nominal bends.")


class OptimiseResponse(BaseModel):
    """Optimal bends, verified by an independent forward run."""

    bends: Bends = Field(description="The bends found.")
    final: ToothState = Field(
        description="The molar after the last step of a forward run of them (the step where "
        "the bracket met the loop, when closed_space)."
    )
    steps_completed: int = Field(description="Steps the verification run completed.")
    closed_space: bool = Field(
        description="True when the verification run's bracket met the loop before the last step."
    )
    closed_at_step: int | None = Field(description="Step at which the bracket met the loop.")
    travel_available_mm: float = Field(description=TRAVEL_DESCRIPTION)
    warnings: list[str] = Field(description=WARNINGS_DESCRIPTION)
    solver: SolverReport
    beam_theory: SuggestedBends = Field(description="The closed-form suggestion, to compare.")
    model_version: str = Field(
        description="Package version + short fingerprint of the model "
        "(solver source, defaults, numerical libraries) that answered."
    )
    case_sha256: str = Field(
        description="SHA-256 of the case as canonical JSON, defaults filled in."
    )
    robust: RobustReport | None = Field(
        None,
        description="objective 'robust' only: the scenarios at the robust and the nominal "
        "bends, and the worst case of each.",
    )
    sensitivity: BendSensitivity | None = Field(
        None, description="Present when asked for with sensitivity: true."
    )
    uncertainty: BendUncertainty | None = Field(
        None, description="Present when asked for with uncertainty."
    )


OPTIMISE_EXAMPLES = {
    "paper_default": {"summary": "Optimal bends for the paper's case", "value": {}},
    "trajectory": {"summary": "Upright throughout the run", "value": {"objective": "trajectory"}},
    "narrow_bounds": {
        "summary": "Tip-back limited to 8 deg",
        "value": {"bounds": {"tip_back_max_deg": 8.0}},
    },
    "robust_friction": {
        "summary": "Robust over friction 0.10 to 0.30 (the default scenarios), worst case",
        "value": {"objective": "robust"},
    },
    "robust_mean_square": {
        "summary": "Robust over friction and force, mean square",
        "value": {
            "objective": "robust",
            "robust_measure": "mean_square",
            "scenarios": [
                {"mechanics": {"friction_coefficient": 0.1, "protraction_force_N": 1.5}},
                {"mechanics": {"friction_coefficient": 0.3, "protraction_force_N": 2.5}},
                {"mechanics": {"friction_coefficient": 0.2}},
            ],
        },
    },
}


class PlotRequest(SimulateRequest):
    """The body of /v1/simulate plus the image format and the unbent overlay."""

    format: Literal["png", "svg"] = Field(
        "png",
        description="Image format: 'png' (1000 x 750 px) or 'svg' (text kept as text).",
        examples=["png"],
    )
    compare_without_bends: bool = Field(
        False,
        description="Overlay the same case run without bends (dashed).",
        examples=[True],
    )


PLOT_EXAMPLES = {
    "paper_bodily_compare": {
        "summary": "The paper's bodily bends (11.5 / 9.9 deg) against no bends, PNG",
        "value": {
            "bends": {"tip_back_deg": 11.5, "toe_in_deg": 9.9},
            "history_every": 10,
            "compare_without_bends": True,
        },
    },
    "no_bends_svg": {
        "summary": "The paper's case without bends, SVG",
        "value": {"history_every": 10, "format": "svg"},
    },
}


# ---- plans and background jobs

PLAN_KINDS = ("optimise", "simulate", "calibrate", "map", "sweep")
PlanKind = Literal["optimise", "simulate", "calibrate", "map", "sweep"]


class PlanCreate(_Body):
    """A request to run and keep: its kind, the body its route takes, the clinic's id."""

    kind: PlanKind = Field(
        description="Which computation: the body of `request` is that of "
        "POST /v1/<kind>. A kind this version cannot run yet answers 422 "
        "`kind_unavailable`.",
        examples=["optimise"],
    )
    request: dict[str, Any] = Field(
        default_factory=dict,
        description="The body of the kind's own route ({} = the paper's "
        "case); stored with every default filled in.",
        examples=[{}],
    )
    reference: str | None = Field(
        None,
        min_length=1,
        max_length=128,
        pattern=r"^[\x21-\x7e]+$",
        description="The clinic's own opaque identifier of the case (e.g. a chart number "
        "hash). Never a name, birth date or other personal data: it is stored and listed "
        "as given (printable ASCII, no spaces).",
        examples=["case-2026-0042"],
    )


class JobCreate(_Body):
    """A computation to run in the background."""

    kind: PlanKind = Field(
        description="Which computation: `request` is the body of POST "
        "/v1/<kind>; 422 `kind_unavailable` for a kind not yet available.",
        examples=["optimise"],
    )
    request: dict[str, Any] = Field(
        default_factory=dict, examples=[{}], description="The body of the kind's own route."
    )


class PlanSummary(BaseModel):
    """A stored plan without its request and answer."""

    id: str = Field(description="The plan's id (opaque).")
    kind: str = Field(description="optimise, simulate, calibrate or map.")
    reference: str | None = Field(description="The clinic's opaque identifier, as given.")
    client: str = Field(description="The client (API key's name) that owns the plan.")
    package_version: str = Field(description="loopbend version that computed it.")
    model_version: str = Field(description="Package version + short model fingerprint.")
    model_fingerprint: str = Field(
        description="SHA-256 of the solver's source, defaults and numerical libraries."
    )
    case_sha256: str = Field(description="SHA-256 of the case as canonical JSON.")
    requested_at: str = Field(description="When the request arrived (UTC, ISO 8601).")
    created_at: str = Field(description="When the record was stored (UTC, ISO 8601).")


class PlanRecord(PlanSummary):
    """An immutable plan: what was asked (defaults filled in) and what was answered."""

    request: dict[str, Any] = Field(description="The full request, every default filled in.")
    response: dict[str, Any] = Field(description="The full answer, as the kind's route gave it.")


class PlanPage(BaseModel):
    """A page of plans, newest first."""

    items: list[PlanSummary]
    next_cursor: str | None = Field(
        description="Pass as `cursor` for the next page; null at the end."
    )


class RerunSide(BaseModel):
    package_version: str
    model_version: str
    model_fingerprint: str
    response: dict[str, Any]


class StoredSide(RerunSide):
    created_at: str = Field(description="When the plan was stored.")


class FreshSide(RerunSide):
    computed_at: str = Field(description="When the rerun was computed.")


class Difference(BaseModel):
    path: str = Field(description="Dotted path of the field, e.g. bends.tip_back_deg.")
    stored: Any = Field(description="The stored value (null if absent).")
    rerun: Any = Field(description="Today's value (null if absent).")
    abs_change: float | None = Field(None, description="|rerun - stored| for numbers.")


class Tolerance(BaseModel):
    relative: float
    absolute: float


class RerunReport(BaseModel):
    """A plan recomputed with today's model, beside the stored answer."""

    plan_id: str
    kind: str
    stored: StoredSide
    rerun: FreshSide
    same_model: bool = Field(description="True when the model fingerprint is unchanged.")
    identical: bool = Field(
        description="True when no field differs beyond the tolerance "
        "(wall-clock timings are not compared)."
    )
    exactly_equal: bool = Field(
        description="True when the answers are equal byte for byte "
        "in canonical JSON, wall-clock timings aside."
    )
    differences: list[Difference] = Field(description="Fields that differ (at most 200).")
    tolerance: Tolerance = Field(description="Numbers within this count as equal.")


JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class JobError(BaseModel):
    status: int = Field(description="The HTTP status the same request would have answered.")
    error: str
    message: str
    details: list[dict[str, Any]]


class JobSummary(BaseModel):
    """A background job's state and progress, without its request, result or error."""

    id: str
    kind: str
    client: str
    status: JobStatus
    progress: float = Field(
        ge=0, le=1, description="Fraction done (0 to 1), updated while the job runs."
    )
    attempts: int = Field(
        description="Times a server has started the job (a restart or a lost worker runs it again)."
    )
    case_sha256: str
    package_version: str | None = Field(description="Set when it succeeded.")
    model_version: str | None = Field(description="Set when it succeeded.")
    model_fingerprint: str | None = Field(description="Set when it succeeded.")
    created_at: str
    started_at: str | None
    finished_at: str | None
    updated_at: str


class JobRecord(JobSummary):
    """A background job: its state, progress and, when finished, its result or error."""

    request: dict[str, Any] = Field(description="The full request, defaults filled in.")
    result: dict[str, Any] | None = Field(description="The answer when succeeded.")
    error: JobError | None = Field(description="Why it failed.")


class JobPage(BaseModel):
    """A page of jobs, newest first."""

    items: list[JobSummary]
    next_cursor: str | None = Field(
        description="Pass as `cursor` for the next page; null at the end."
    )


# ----------------------------------------------------------------------------- calibration
# POST /v1/calibrate (MODEL.md 5.3) and the sensitivity / uncertainty of /v1/optimise
# (MODEL.md 5.4). The parameter catalogue is solver.solves.catalogue.

CatalogueName = Literal[
    "friction_coefficient",
    "pdl_youngs_modulus_MPa",
    "cr_apical_mm",
    "cr_lingual_mm",
    "bend_element_length_tip_mm",
    "bend_element_length_toe_mm",
    "protraction_force_N",
    "loop_inclination_deg",
    "crown_inclination_deg",
]
"""A fittable parameter: catalogue name = the Case field it sets (unit in the name)."""
CATALOGUE_NAMES: tuple[str, ...] = get_args(CatalogueName)

DEFAULT_SIGMA = {"tip_deg": 0.5, "rotation_deg": 0.5, "mesial_mm": 0.1, "net_force_N": 0.05}
"""Standard deviation of an observed value when the observation does not give one."""


class Measured(_Body):
    """One observed value; ``step`` None = after the observation's last step."""

    value: float = Field(ge=-1e4, le=1e4, description="Observed value (unit of the quantity).")
    sigma: float | None = Field(
        None,
        gt=0,
        le=1e4,
        description="Its standard deviation, same unit; default 0.5 deg (angles), 0.1 mm "
        "(mesial_mm), 0.05 N (net_force_N).",
    )
    step: int | None = Field(
        None,
        ge=1,
        le=1_000_000,
        description="Remodelling step after which it was observed; default the last step.",
    )


ObservedValue = float | Measured | list[Measured]


class Observation(_Body):
    """Bends, the run length, and what was observed (at least one quantity)."""

    label: str = Field("", max_length=80, description="Free text shown with the residuals.")
    bends: BendInput = Field(
        default_factory=BendAngles,
        description="Bends as angles {tip_back_deg, toe_in_deg} or as moment pairs "
        "{m1_Nmm, m2_Nmm} (converted with the per-plane bend element lengths, which a fit "
        "may estimate); default none.",
    )
    steps: int | None = Field(
        None,
        ge=1,
        le=1_000_000,
        description="Remodelling steps of this run; default case.steps.",
    )
    tip_deg: ObservedValue | None = Field(
        None,
        description="Observed tip, deg (+ mesial crown): a number (final value), "
        "{value, sigma, step} or a list of those.",
    )
    rotation_deg: ObservedValue | None = Field(
        None, description="Observed rotation, deg (+ mesial-in); forms as tip_deg."
    )
    mesial_mm: ObservedValue | None = Field(
        None, description="Observed mesial movement of the bracket, mm; forms as tip_deg."
    )
    net_force_N: ObservedValue | None = Field(
        None, description="Observed net mesial force on the molar, N; forms as tip_deg."
    )

    @model_validator(mode="after")
    def _observes_something(self) -> Observation:
        if all(getattr(self, q) in (None, []) for q in DEFAULT_SIGMA):
            raise PydanticCustomError(
                "observed_quantity_required",
                "an observation must give at least one of tip_deg, rotation_deg, mesial_mm, "
                "net_force_N",
            )
        return self


def _name_to_spec(value: object) -> object:
    """A plain catalogue name stands for {"name": name}; unknown names are rejected here."""
    if isinstance(value, str):
        if value not in CATALOGUE_NAMES:
            raise PydanticCustomError(
                "unknown_parameter",
                "unknown parameter '{name}'; the catalogue: {known}",
                {"name": value, "known": ", ".join(CATALOGUE_NAMES)},
            )
        return {"name": value}
    return value


class FitSpec(_Body):
    """A parameter to fit with its bounds and start (catalogue units)."""

    name: CatalogueName = Field(description="Catalogue name of the parameter.")
    low: float | None = Field(
        None, ge=-1e3, le=1e3, description="Lower bound; default the case schema's limit."
    )
    high: float | None = Field(
        None, ge=-1e3, le=1e3, description="Upper bound; default the case schema's limit."
    )
    start: float | None = Field(
        None,
        ge=-1e3,
        le=1e3,
        description="Start value; default the case's value. Positive, except for the signed "
        "angles loop_inclination_deg and crown_inclination_deg (above -90).",
    )


FitItem = Annotated[
    FitSpec,
    BeforeValidator(_name_to_spec),
    WithJsonSchema(
        {
            "anyOf": [
                {"type": "string", "enum": list(CATALOGUE_NAMES)},
                FitSpec.model_json_schema(),
            ]
        }
    ),
]
"""A fit entry: a catalogue name, or {name, low, high, start}."""


class Prior(_Body):
    """Gaussian prior on a fitted parameter (catalogue units)."""

    mean: float = Field(ge=0, le=1e3, description="Prior mean.")
    sd: float = Field(gt=0, le=1e3, description="Prior standard deviation.")


class CalibrateRequest(CaseBody):
    """Fit named model parameters to observations (weighted least squares, IPOPT)."""

    observations: list[Observation] = Field(
        min_length=1,
        description="What was observed (at most 50 per fit; above that 422 limit_exceeded).",
    )
    fit: list[FitItem] = Field(
        min_length=1,
        max_length=7,
        description="Parameters to fit: catalogue names, or {name, low, high, start}.",
    )
    priors: dict[CatalogueName, Prior] = Field(
        default_factory=dict, description="Optional Gaussian priors on fitted parameters."
    )
    absolute_sigma: bool = Field(
        False,
        description="Take the sigmas as exact (s = 1) instead of scaling the "
        "covariance by SSR / (n - p).",
    )


class IntervalOut(BaseModel):
    low: float = Field(description="Lower end.")
    high: float = Field(description="Upper end.")


class FittedParameterOut(BaseModel):
    """A fitted parameter (catalogue units)."""

    name: str = Field(description="Catalogue name.")
    value: float = Field(description="Fitted value.")
    start: float = Field(description="Start value.")
    low: float = Field(description="Lower bound used.")
    high: float = Field(description="Upper bound used.")
    standard_error: float | None = Field(
        description="Gauss-Newton standard error (delta method from the log scale); null "
        "when the data do not fix it at all."
    )
    interval_95: IntervalOut | None = Field(
        description="95 % interval, exp(log value +- t se) (stays positive)."
    )
    relative_standard_error: float | None = Field(description="standard_error / value.")
    at_bound: bool = Field(description="True when the fitted value sits on a bound.")


class CorrelationOut(BaseModel):
    names: list[str] = Field(description="Parameter order of the matrix.")
    matrix: list[list[float]] = Field(description="Correlation matrix of the fitted values.")


class ResidualOut(BaseModel):
    observation: int = Field(description="Index into observations.")
    label: str = Field(description="The observation's label.")
    quantity: str = Field(description="tip_deg, rotation_deg, mesial_mm or net_force_N.")
    step: int = Field(description="Step the value was compared at.")
    observed: float = Field(description="Observed value.")
    model: float = Field(description="Calibrated model's value.")
    sigma: float = Field(description="Standard deviation used.")
    weighted_residual: float = Field(description="(model - observed) / sigma.")


class ObservationRunOut(BaseModel):
    observation: int = Field(description="Index into observations.")
    label: str = Field(description="The observation's label.")
    steps: int = Field(description="Run length, steps.")
    closed_space: bool = Field(description="True when the bracket reached the loop in the run.")
    closed_at_step: int | None = Field(description="Step at which it did.")


class WeakDirectionOut(BaseModel):
    combination: dict[str, float] = Field(
        description="Unit vector over log(parameter) along which the data hardly change."
    )
    singular_value_ratio: float = Field(description="Its singular value over the largest.")
    relative_standard_error: float | None = Field(
        description="Relative standard error along it (null: not fixed at all)."
    )


class CorrelatedPairOut(BaseModel):
    parameters: list[str] = Field(description="The two parameters.")
    correlation: float = Field(description="Their correlation (|.| > 0.95 is flagged).")


class IdentifiabilityOut(BaseModel):
    """What the data cannot fix (MODEL.md 5.3)."""

    identifiable: bool = Field(description="False when anything below is flagged.")
    singular_values: list[float] = Field(
        description="Singular values of the weighted Jacobian in log parameters."
    )
    weak_directions: list[WeakDirectionOut] = Field(
        description="Combinations with a singular value under 1e-3 of the largest or a "
        "relative error over 50 %."
    )
    correlated_pairs: list[CorrelatedPairOut] = Field(description="Pairs with |corr| > 0.95.")
    poorly_determined: list[str] = Field(description="Parameters with a relative error > 50 %.")
    messages: list[str] = Field(description="The flags in words.")


class FitStatistics(BaseModel):
    n_residuals: int = Field(description="Observed values plus prior terms.")
    degrees_of_freedom: int = Field(description="n - p.")
    residual_scale: float = Field(description="s = sqrt(SSR / (n - p)), or 1 (sigmas as given).")
    scaled_by_residuals: bool = Field(description="True when the covariance is scaled by s^2.")
    sum_of_squares: float = Field(description="Weighted sum of squared residuals at the fit.")


class CalibrateResponse(BaseModel):
    """Fitted values with their uncertainty, residuals, identifiability and the calibrated
    case."""

    parameters: list[FittedParameterOut]
    correlation: CorrelationOut | None = Field(description="Null when the fit is singular.")
    residuals: list[ResidualOut]
    observations: list[ObservationRunOut]
    identifiability: IdentifiabilityOut
    statistics: FitStatistics
    solver: SolverReport
    case: Case = Field(
        description="The calibrated case: accepted by /v1/simulate and /v1/optimise unchanged."
    )
    assumptions: list[str] = Field(description="What the answer assumed.")


CALIBRATE_EXAMPLES = {
    "paper_fe_moments": {
        "summary": "The paper's FE runs driven by moments: fit friction and per-plane h",
        "value": {
            "observations": [
                {
                    "label": "FE 0/0",
                    "bends": {"m1_Nmm": 0.0, "m2_Nmm": 0.0},
                    "tip_deg": 9.6,
                    "rotation_deg": 5.4,
                    "mesial_mm": {"value": 4.6, "sigma": 0.2},
                },
                {
                    "label": "FE 320/50",
                    "bends": {"m1_Nmm": 320.0, "m2_Nmm": 50.0},
                    "tip_deg": -4.9,
                    "rotation_deg": -1.5,
                },
            ],
            "fit": [
                "friction_coefficient",
                "bend_element_length_tip_mm",
                "bend_element_length_toe_mm",
            ],
        },
    },
    "serial_scans": {
        "summary": "Serial scans of one molar at three times, friction with a prior",
        "value": {
            "observations": [
                {
                    "bends": {"tip_back_deg": 10.0, "toe_in_deg": 4.0},
                    "tip_deg": [{"step": 500, "value": 1.9}, {"step": 1500, "value": 1.1}],
                    "mesial_mm": [{"step": 500, "value": 0.9}, {"step": 1500, "value": 2.5}],
                },
            ],
            "fit": ["friction_coefficient", {"name": "cr_apical_mm", "low": 5.0, "high": 10.0}],
            "priors": {"friction_coefficient": {"mean": 0.15, "sd": 0.05}},
        },
    },
}


class ParameterRange(_Body):
    """A range of a catalogue parameter (catalogue units)."""

    low: float = Field(ge=0, le=1e3, description="Lowest value.")
    high: float = Field(ge=0, le=1e3, description="Highest value.")


class BendDerivatives(BaseModel):
    """Derivatives of the recommended bends per unit of one parameter."""

    value: float = Field(description="The parameter's value in the case.")
    m1_Nmm: float = Field(description="d m1 / d parameter, N mm per unit.")
    m2_Nmm: float = Field(description="d m2 / d parameter, N mm per unit.")
    tip_back_deg: float = Field(description="d tip-back / d parameter, deg per unit.")
    toe_in_deg: float = Field(description="d toe-in / d parameter, deg per unit.")


class BendSensitivity(BaseModel):
    """d(m1, m2, tip-back, toe-in) / d(parameter) at the optimum (implicit-function rule)."""

    available: bool = Field(
        description="False when the solve did not converge to zero "
        "residuals (the rule needs them); parameters is then empty."
    )
    message: str = Field(description="How it was computed, or why not.")
    parameters: dict[str, BendDerivatives] = Field(description="Per catalogue parameter.")


class BendRange(BaseModel):
    recommended: float = Field(description="The recommended value.")
    low: float = Field(description="Lowest over the box (linearised).")
    high: float = Field(description="Highest over the box (linearised).")


class VerifiedPoint(BaseModel):
    parameters: dict[str, float] = Field(description="Parameter values of this point.")
    final_tip_deg: float | None = Field(description="Final tip with the recommended bends, deg.")
    final_rotation_deg: float | None = Field(
        description="Final rotation with the recommended bends, deg."
    )
    closed_space: bool | None = Field(description="True when the run closed the space.")
    error: str | None = Field(description="Why the run could not be made (else null).")


class BendUncertainty(BaseModel):
    """The recommended bends over a box of parameter values (MODEL.md 5.4)."""

    available: bool = Field(description="False when the sensitivity is not available.")
    message: str = Field(description="What was computed and how.")
    box: dict[str, ParameterRange] = Field(description="The box asked for.")
    tip_back_deg: BendRange | None
    toe_in_deg: BendRange | None
    m1_Nmm: BendRange | None
    m2_Nmm: BendRange | None
    sampling: Literal["corners", "halton"] | None = Field(
        description="'corners': every corner of the box (up to 3 parameters); 'halton': the "
        "first 64 points of the Halton sequence in the box (more parameters)."
    )
    points: list[VerifiedPoint] = Field(
        description="Forward runs of the recommended angles at each point."
    )
    largest_abs_tip_deg: float | None = Field(description="Largest |final tip| over the points.")
    largest_abs_rotation_deg: float | None = Field(
        description="Largest |final rotation| over the points."
    )
