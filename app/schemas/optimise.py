"""POST /v1/optimise: the inverse solve, its robust form and its answer checks."""

from __future__ import annotations

import copy
from typing import Literal

from pydantic import BaseModel, Field, model_validator
from pydantic_core import PydanticCustomError

from app.schemas.answer_checks import BendSensitivity, BendUncertainty
from app.schemas.bends import BendAngles, Bends, SuggestedBends
from app.schemas.catalogue import CatalogueName, ParameterRange
from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field, deprecated_notes
from app.schemas.common import (
    CASE_SHA256_DESCRIPTION,
    MODEL_VERSION_DESCRIPTION,
    TRAVEL_DESCRIPTION,
    CaseBody,
    SolverReport,
    StrictBody,
)
from app.schemas.simulate import ToothState
from solver.api import BendBounds, CaseOverride


class Weights(StrictBody):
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

    model_config = ANSWER_CONFIG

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
    caveats: list[Caveat] = caveats_field()
    warnings: list[str] = deprecated_notes()
    solver: SolverReport
    beam_theory: SuggestedBends = Field(description="The closed-form suggestion, to compare.")
    model_version: str = Field(description=MODEL_VERSION_DESCRIPTION)
    case_sha256: str = Field(description=CASE_SHA256_DESCRIPTION)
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
