"""Sensitivity and uncertainty of the recommended bends for /v1/optimise (MODEL.md 5.4).

``check_request`` raises a 422 ``ServiceError`` for an uncertainty box outside the case's
limits or for a ``trajectory`` objective (the implicit-function rule needs the zero
residuals of ``final``); ``blocks`` adds the ``sensitivity`` and ``uncertainty`` answers.
"""

from __future__ import annotations

from app.errors import field_error


def check_request(req: object) -> None:
    """The rules of ``sensitivity`` and ``uncertainty`` a JSON Schema cannot state."""
    from solver import api

    asked = [f for f in ("sensitivity", "uncertainty") if getattr(req, f)]
    if asked and req.objective != "final":
        raise field_error(
            asked[0],
            "needs_final_objective",
            f"{asked[0]} needs objective 'final' (the implicit-function rule "
            f"holds where the final tip and rotation vanish), got '{req.objective}'",
        )
    for name, rng in (req.uncertainty or {}).items():
        where = f"uncertainty.{name}"
        if not rng.low <= rng.high:
            raise field_error(
                where, "low_not_above_high", f"low {rng.low:g} must not exceed high {rng.high:g}"
            )
        lo, hi, lo_in, hi_in = api.CATALOGUE[api.CATALOGUE_INDEX[name]].schema_bounds()
        for side, v in (("low", rng.low), ("high", rng.high)):
            inside = (v >= lo if lo_in else v > lo) and (v <= hi if hi_in else v < hi)
            if not inside:
                raise field_error(
                    f"{where}.{side}",
                    "within_case_limits",
                    f"{name} {side} {v:g} is outside the case's limits "
                    f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}",
                )


def blocks(req: object, result: object) -> dict:
    """``{"sensitivity": ..., "uncertainty": ...}`` for an optimise ``result`` (as asked)."""
    from solver import api

    out: dict = {}
    if not (req.sensitivity or req.uncertainty):
        return out
    ok = result.status == "converged"
    derivs = api.bend_derivatives(req.case, (result.m1_Nmm, result.m2_Nmm)) if ok else None
    why = (
        "the solve did not converge to zero final tip and rotation "
        f"(status {result.status}); the implicit-function rule does not apply"
    )
    if req.sensitivity:
        if derivs is None:
            out["sensitivity"] = {"available": False, "message": why, "parameters": {}}
        else:
            out["sensitivity"] = {
                "available": True,
                "message": "dm/dtheta = -(dr/dm)^-1 dr/dtheta at the optimum (r: final tip "
                "and rotation), exact by forward-mode AD through the rollout; per unit of "
                "each parameter, the others held at the case's values",
                "parameters": {
                    name: {
                        "value": derivs.values[name],
                        "m1_Nmm": derivs.m1_Nmm[name],
                        "m2_Nmm": derivs.m2_Nmm[name],
                        "tip_back_deg": derivs.tip_back_deg[name],
                        "toe_in_deg": derivs.toe_in_deg[name],
                    }
                    for name in derivs.values
                },
            }
    if req.uncertainty:
        box = {k: (v.low, v.high) for k, v in req.uncertainty.items()}
        box_json = {k: {"low": lo, "high": hi} for k, (lo, hi) in box.items()}
        if derivs is None:
            out["uncertainty"] = {
                "available": False,
                "message": why,
                "box": box_json,
                "tip_back_deg": None,
                "toe_in_deg": None,
                "m1_Nmm": None,
                "m2_Nmm": None,
                "sampling": None,
                "points": [],
                "largest_abs_tip_deg": None,
                "largest_abs_rotation_deg": None,
            }
        else:
            u = api.bend_uncertainty(
                req.case,
                derivs,
                result.tip_back_deg,
                result.toe_in_deg,
                (result.m1_Nmm, result.m2_Nmm),
                box,
            )
            how = (
                "every corner of the box"
                if u.sampling == "corners"
                else f"the first {len(u.points)} Halton points of the box (more than "
                f"{api.MAX_CORNER_PARAMETERS} parameters)"
            )
            out["uncertainty"] = {
                "available": True,
                "message": "ranges: the optimal bends linearised over the box (from the "
                "sensitivity); points: forward runs of the recommended angles at " + how,
                "box": box_json,
                **{
                    k: vars(getattr(u, k))
                    for k in ("tip_back_deg", "toe_in_deg", "m1_Nmm", "m2_Nmm")
                },
                "sampling": u.sampling,
                "points": [vars(p) for p in u.points],
                "largest_abs_tip_deg": u.largest_abs_tip_deg,
                "largest_abs_rotation_deg": u.largest_abs_rotation_deg,
            }
    return out
