"""POST /v1/calibrate: observations in, fitted parameters with their uncertainty out
(MODEL.md 5.3)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, BeforeValidator, Field, WithJsonSchema, model_validator
from pydantic_core import PydanticCustomError

from app.schemas.bends import BendAngles, BendInput
from app.schemas.catalogue import CATALOGUE_NAMES, CatalogueName
from app.schemas.caveats import ANSWER_CONFIG, Caveat, caveats_field, deprecated_notes
from app.schemas.common import CaseBody, SolverReport, StrictBody
from solver.api import Case

DEFAULT_SIGMA = {"tip_deg": 0.5, "rotation_deg": 0.5, "mesial_mm": 0.1, "net_force_N": 0.05}
"""Standard deviation of an observed value when the observation does not give one."""


class Measured(StrictBody):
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


class Observation(StrictBody):
    """Bends, the run length, and what was observed (at least one quantity)."""

    label: str = Field("", max_length=80, description="Free text shown with the residuals.")
    bends: BendInput = Field(
        default_factory=BendAngles,
        description='Bends as angles {"kind": "angles", tip_back_deg, toe_in_deg} or as '
        'moment pairs {"kind": "moments", m1_Nmm, m2_Nmm} (converted with the per-plane bend '
        "element lengths, which a fit may estimate); default none (an observation without "
        "bends is named in the caveats).",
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


class FitSpec(StrictBody):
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


class Prior(StrictBody):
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

    model_config = ANSWER_CONFIG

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
    caveats: list[Caveat] = caveats_field()
    assumptions: list[str] = deprecated_notes()


CALIBRATE_EXAMPLES = {
    "paper_fe_moments": {
        "summary": "The paper's FE runs driven by moments: fit friction and per-plane h",
        "value": {
            "observations": [
                {
                    "label": "FE 0/0",
                    "bends": {"kind": "moments", "m1_Nmm": 0.0, "m2_Nmm": 0.0},
                    "tip_deg": 9.6,
                    "rotation_deg": 5.4,
                    "mesial_mm": {"value": 4.6, "sigma": 0.2},
                },
                {
                    "label": "FE 320/50",
                    "bends": {"kind": "moments", "m1_Nmm": 320.0, "m2_Nmm": 50.0},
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
                    "bends": {"kind": "angles", "tip_back_deg": 10.0, "toe_in_deg": 4.0},
                    "tip_deg": [{"step": 500, "value": 1.9}, {"step": 1500, "value": 1.1}],
                    "mesial_mm": [{"step": 500, "value": 0.9}, {"step": 1500, "value": 2.5}],
                },
            ],
            "fit": ["friction_coefficient", {"name": "cr_apical_mm", "low": 5.0, "high": 10.0}],
            "priors": {"friction_coefficient": {"mean": 0.15, "sd": 0.05}},
        },
    },
}
