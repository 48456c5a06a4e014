"""POST /v1/optimise: the bends that make the movement bodily."""

from __future__ import annotations

from fastapi import APIRouter

from app.kind_routes import post_kind
from app.services import answer_checks

router = APIRouter(prefix="/v1", tags=["inverse solve"])

post_kind(
    router,
    "optimise",
    "/optimise",
    check=answer_checks.check_request,
    observe_solver=True,
    summary="Find the tip-back and toe-in bends for bodily movement",
    description=(
        "IPOPT chooses the bend moment pairs m1, m2 (and so the angles) with exact "
        "derivatives through the whole rollout. `objective` 'final' drives the final tip and "
        "rotation to zero; 'trajectory' keeps them small over the whole run. Bounds default "
        "to 0-30 deg each; the start is the beam-theory suggestion unless `initial_guess` "
        "is given. The answer is verified by an independent forward run: `final` is that "
        "run's state, not the optimiser's. A solve that does not converge answers 200 with "
        "`solver.success` false, a status (`bound_limited` naming the bound, "
        "`max_iterations`, `time_limit`, `failed`), a message and the best point found."
    ),
)
