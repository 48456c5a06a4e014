"""POST /v1/simulate and POST /v1/loop: the forward model."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import post_kind

router = APIRouter(prefix="/v1", tags=["forward model"])

post_kind(
    router,
    "simulate",
    "/simulate",
    summary="Simulate the protraction step by step",
    description=(
        "Rolls the reduced-order model (wire flexibility at the bracket, slot play, smooth "
        "contact and friction, PDL stiffness) over `case.steps` remodelling steps, the "
        "paper's step rule: at each step the tooth takes its initial displacement under the "
        "current force system. Bends as angles or as the paper's moment pairs. `final` and "
        "`history` report the bracket's displacement (mesial, buccal, extrusion positive "
        "occlusal), tip (positive mesial crown) and rotation (positive mesial-in). If the "
        "bracket reaches the loop the run stops there (`closed_space`)."
    ),
)

post_kind(
    router,
    "loop",
    "/loop",
    summary="The loop's force system at the bracket",
    description=(
        "The 6x6 flexibility of the wire at the point under the bracket centre with the "
        "bracket `bracket_position_mm` mesial of its start (the clamp stays at "
        "`interbracket_distance_mm`, the loop at `distance_from_molar_bracket_mm`, both from "
        "the start). Loads (Fx, Fy, Fz, Mx, My, Mz) to displacements (ux, uy, uz, rx, ry, rz) "
        "in N, N mm, mm, rad; its inverse on the transverse and rotational block; the "
        "load-deflection rate and the moment-to-force ratio an orthodontist reads."
    ),
)
