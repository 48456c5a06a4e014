"""Hold-out validation on the paper's three FE cases (MODEL.md 3.7, 5.1, 5.3).

The FE applied moment pairs (0/0, 200/60, 320/50 N mm) and reported the final tip, rotation
and distance; the model is driven by the same moments. For each case in turn the other two
are fitted (``solver.solves.calibrate``) and the held-out one is predicted with the fitted case,
with the standard error of the prediction from the fit's covariance (delta method).

Fitted by default: the per-plane bend element lengths (how a moment pair becomes a kink in
each plane: the quantity the paper's own angle/moment pairs leave undetermined, MODEL.md
3.2 and 5.2) and the friction coefficient (the clinically uncertain input that sets the
distance travelled). "Under 1 deg" is read as 0 with sigma 0.5 deg; printed angles carry
sigma 0.5 deg and distances 0.2 mm (the fit's s rescales them together).

The coupling hold-out (``coupling_holdout``, issue 21): fitted are the two element lengths and
the loop's inclination (``loop.inclination_deg``, the kinks about the inclined loop's axes),
read either in the occlusal frame or in the molar's own frame at the normative crown
inclination ``CROWN_INCLINATION_DEG`` (the reading only: the slot is not turned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from solver.model.case import DEFAULT_CASE, Case
from solver.solves import calibrate as cal
from solver.solves import catalogue as cat

ANGLE_SIGMA_DEG = 0.5
DISTANCE_SIGMA_MM = 0.2
FE_CASES: tuple[tuple[str, tuple[float, float], dict[str, float]], ...] = (
    ("m1/m2 0/0 N mm", (0.0, 0.0), {"tip_deg": 9.6, "rotation_deg": 5.4, "mesial_mm": 4.6}),
    ("m1/m2 200/60 N mm", (200.0, 60.0), {"tip_deg": 0.0, "rotation_deg": 0.0, "mesial_mm": 2.0}),
    ("m1/m2 320/50 N mm", (320.0, 50.0), {"tip_deg": -4.9, "rotation_deg": -1.5}),
)
"""(label, moments, FE final values); 200/60 is the paper's 'bodily: under 1 deg'."""
DEFAULT_FIT = ("bend_element_length_tip_mm", "bend_element_length_toe_mm", "friction_coefficient")
COUPLING_FIT = ("bend_element_length_tip_mm", "bend_element_length_toe_mm", "loop_inclination_deg")
"""Issue 21's fit: the per-plane element lengths and the loop's inclination."""
CROWN_INCLINATION_DEG = -20.0
"""Buccolingual crown inclination of a mandibular first molar, deg (crown lingual): the two
mandibular first molars of the open CBCT set Open-Full-Jaw, patient 26, lean 24 and 12 deg
lingually (MODEL.md 5.5; mean 18 deg); -20 deg is also the lower-first-molar tube torque
commonly quoted for the MBT prescription (docs/VALIDATION.md says what was and was not
checked)."""
COUPLING_WALL_S = 120.0
"""IPOPT's wall-time limit per coupling fit, s (the service's 5 s stops some of them early)."""
_TOOTH_QUANTITY = {"tip_deg": "tip_tooth_deg", "rotation_deg": "rotation_tooth_deg"}


def fe_observation(index: int, frame: str = "occlusal") -> cal.Observation:
    """FE case ``index`` as a calibration observation (final values at the case's steps);
    ``frame`` "tooth": the FE's angles compared with the model's tooth-frame angles."""
    label, moments, values = FE_CASES[index]
    rename = _TOOTH_QUANTITY if frame == "tooth" else {}
    ms = tuple(
        cal.Measurement(
            rename.get(q, q), v, DISTANCE_SIGMA_MM if q == "mesial_mm" else ANGLE_SIGMA_DEG
        )
        for q, v in values.items()
    )
    return cal.Observation(ms, moments_Nmm=moments, label=label)


def reading_case(case: Case = DEFAULT_CASE, frame: str = "occlusal") -> Case:
    """``case`` for a variant: "tooth" sets the crown inclination ``CROWN_INCLINATION_DEG``
    with the tooth-frame reading only (the slot not turned); "slot" the same inclination
    with the slot turned and the occlusal reading; "occlusal" returns ``case``."""
    if frame == "occlusal":
        return case
    data = case.model_dump(mode="json")
    data["molar"].update(
        crown_inclination_deg=CROWN_INCLINATION_DEG,
        crown_turns_slot=frame == "slot",
        crown_sets_tooth_frame=frame == "tooth",
    )
    return Case.model_validate(data)


@dataclass(frozen=True)
class Prediction:
    quantity: str
    fe: float
    model: float
    standard_error: float | None
    error: float
    """model - FE."""


@dataclass(frozen=True)
class Fold:
    held_out: str
    fitted_on: list[str]
    parameters: list[cal.FittedParameter]
    status: str
    identifiable: bool
    predictions: list[Prediction]
    before: list[Prediction]
    """The same held-out values with the uncalibrated case (no fit)."""


def _predict(case: Case, obs: cal.Observation, result: cal.Result | None) -> list[Prediction]:
    names = [p.name for p in result.parameters] if result else ["friction_coefficient"]
    fit = [cal.FitParameter(n, 0.0, math.inf, float(cat.values(case)[cat.INDEX[n]])) for n in names]
    problem = cal._Problem(case, [obs], fit, {}, None)
    z = np.log(np.array([f.start for f in fit]) - cal.origins(fit))
    y, jac = problem.model(z)
    cov = None
    if result is not None and result.correlation is not None:
        rel = np.array([p.relative_standard_error for p in result.parameters], dtype=float)
        cov = np.asarray(result.correlation) * np.outer(rel, rel)
    out = []
    for k, row in enumerate(problem.rows):
        se = None if cov is None else float(math.sqrt(max(jac[k] @ cov @ jac[k], 0.0)))
        quantity = problem.observations[0].measurements[k].quantity
        out.append(Prediction(quantity, row[3], float(y[k]), se, float(y[k] - row[3])))
    return out


def holdout(
    case: Case = DEFAULT_CASE,
    names: tuple[str, ...] = DEFAULT_FIT,
    progress: object = None,
    frame: str = "occlusal",
    options: cal.Options | None = None,
) -> list[Fold]:
    """Fit on two FE cases, predict the third, for each choice of the held-out case
    (``frame``: which of the model's angles the FE's are compared with)."""
    folds = []
    for k in range(len(FE_CASES)):
        train = [i for i in range(len(FE_CASES)) if i != k]
        fit = [
            cal.FitParameter(
                n,
                *cat.CATALOGUE[cat.INDEX[n]].default_bounds(),
                float(cat.values(case)[cat.INDEX[n]]),
            )
            for n in names
        ]
        result = cal.fit(case, [fe_observation(i, frame) for i in train], fit, options=options)
        held = fe_observation(k, frame)
        folds.append(
            Fold(
                held_out=FE_CASES[k][0],
                fitted_on=[FE_CASES[i][0] for i in train],
                parameters=result.parameters,
                status=result.status,
                identifiable=result.identifiability.identifiable,
                predictions=_predict(result.case, held, result),
                before=_predict(case, held, None),
            )
        )
        if callable(progress):
            progress(k + 1, len(FE_CASES))
    return folds


def coupling_holdout(
    progress: object = None, variants: tuple[str, ...] = ("occlusal", "tooth")
) -> dict[str, list[Fold]]:
    """Issue 21's hold-out: ``COUPLING_FIT`` on two FE cases, the third predicted, per variant
    of :func:`reading_case` (default: the occlusal frame and the tooth frame at
    ``CROWN_INCLINATION_DEG``; "slot": the slot turned by it, read in the occlusal frame)."""
    options = cal.Options(max_iterations=300, max_wall_s=COUPLING_WALL_S)
    return {
        v: holdout(
            reading_case(DEFAULT_CASE, v),
            COUPLING_FIT,
            progress,
            "tooth" if v == "tooth" else "occlusal",
            options,
        )
        for v in variants
    }


def table(folds: list[Fold]) -> str:
    """Markdown table of the hold-out predictions (deg, mm)."""
    lines = [
        "| held out | fitted values (fit on the other two) | quantity | FE | "
        "uncalibrated model | calibrated prediction (+- SE) | error |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in folds:
        fitted = ", ".join(
            f"{p.name} = {p.value:.3g}"
            + ("" if p.standard_error is None else f" +- {p.standard_error:.2g}")
            for p in f.parameters
        )
        fitted += f" ({f.status}{'' if f.identifiable else ', flagged'})"
        for before, pred in zip(f.before, f.predictions, strict=True):
            se = "" if pred.standard_error is None else f" +- {pred.standard_error:.2f}"
            lines.append(
                f"| {f.held_out} | {fitted} | {pred.quantity} | {pred.fe:+.2f} | "
                f"{before.model:+.2f} | {pred.model:+.2f}{se} | {pred.error:+.2f} |"
            )
            fitted = ""
    return "\n".join(lines)
