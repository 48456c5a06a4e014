"""The named case fitted on all three of the paper's FE cases (issue 21).

``COUPLING_FIT`` of ``solver.validation.holdout`` (the per-plane bend element lengths and the
loop's inclination) fitted by ``solver.solves.calibrate`` to the FE's three moment-driven
cases at once (0/0, 200/60, 320/50 N mm; tip, rotation and distance as the hold-out reads
them), read in the occlusal frame. ``build()`` makes the record; it is stored in
``data/fe_fitted_case.json`` (``python -m solver.validation.fitted_case OUT``) and served by
``GET /v1/cases/fe-fitted`` with its provenance: the fitted values and standard errors, the
data, the forward runs at the FE's controls and the optimal bends of the fitted case beside
the default's. The default case stays the paper's geometry (inclination 0).
"""

from __future__ import annotations

import json
import sys
from functools import lru_cache
from pathlib import Path

from solver.model.case import DEFAULT_CASE, Case

NAME = "fe-fitted"
PATH = Path(__file__).with_name("data") / "fe_fitted_case.json"


def _runs(case: Case) -> list[dict]:
    from solver.forward.simulate import simulate
    from solver.validation.holdout import FE_CASES

    out = []
    for label, (m1, m2), fe in FE_CASES:
        run = simulate(case, history_every=case.steps, m1_Nmm=m1, m2_Nmm=m2)
        out.append(
            {
                "label": label,
                "fe": fe,
                "tip_deg": run.final.tip_deg,
                "rotation_deg": run.final.rotation_deg,
                "mesial_mm": run.final.mesial_mm,
                "tip_tooth_deg": run.final.tip_tooth_deg,
                "rotation_tooth_deg": run.final.rotation_tooth_deg,
            }
        )
    return out


def _optimum(case: Case) -> dict:
    from solver.solves import inverse

    r = inverse.optimise(case)
    return {
        "status": r.status,
        "m1_Nmm": r.m1_Nmm,
        "m2_Nmm": r.m2_Nmm,
        "tip_back_deg": r.tip_back_deg,
        "toe_in_deg": r.toe_in_deg,
        "verified_tip_deg": r.verified.tip_deg,
        "verified_rotation_deg": r.verified.rotation_deg,
    }


def build() -> dict:
    """Fit on all three FE cases and describe the result (about a minute)."""
    from solver.solves import calibrate as cal
    from solver.solves import catalogue as cat
    from solver.validation.holdout import COUPLING_FIT, COUPLING_WALL_S, FE_CASES, fe_observation

    fit = [
        cal.FitParameter(
            n,
            *cat.CATALOGUE[cat.INDEX[n]].default_bounds(),
            float(cat.values(DEFAULT_CASE)[cat.INDEX[n]]),
        )
        for n in COUPLING_FIT
    ]
    options = cal.Options(max_iterations=300, max_wall_s=COUPLING_WALL_S)
    observations = [fe_observation(i) for i in range(len(FE_CASES))]
    result = cal.fit(DEFAULT_CASE, observations, fit, options=options)
    case = result.case
    return {
        "name": NAME,
        "description": "The paper's case with the per-plane bend element lengths and the loop's "
        "inclination fitted (calibration, weighted least squares) to the paper's three FE "
        "cases driven by their moment pairs; read in the occlusal frame.",
        "case": case.model_dump(mode="json"),
        "provenance": {
            "method": "solver.solves.calibrate.fit on solver.validation.holdout.fe_observation "
            "0, 1, 2 (angles sigma 0.5 deg, distance 0.2 mm; 'under 1 deg' read as 0)",
            "status": result.status,
            "identifiable": result.identifiability.identifiable,
            "fitted": [
                {
                    "name": p.name,
                    "value": p.value,
                    "standard_error": p.standard_error,
                    "interval_low": p.interval_low,
                    "interval_high": p.interval_high,
                }
                for p in result.parameters
            ],
            "correlation": result.correlation,
            "data": [{"label": lab, "m1_m2_Nmm": list(m), "fe": fe} for lab, m, fe in FE_CASES],
            "runs": _runs(case),
            "optimum": _optimum(case),
            "default_runs": _runs(DEFAULT_CASE),
            "default_optimum": _optimum(DEFAULT_CASE),
        },
    }


@lru_cache(maxsize=1)
def load() -> dict:
    """The stored record (``data/fe_fitted_case.json``)."""
    return json.loads(PATH.read_text())


def fitted_case() -> Case:
    """The stored fitted case."""
    return Case.model_validate(load()["case"])


if __name__ == "__main__":
    Path(sys.argv[1] if len(sys.argv) > 1 else PATH).write_text(
        json.dumps(build(), indent=1) + "\n"
    )
