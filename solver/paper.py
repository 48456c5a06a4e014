"""The paper's three FE cases (MODEL.md 3.7) beside this model's final values."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from solver.case import DEFAULT_CASE, Case
from solver.simulate import simulate


@dataclass(frozen=True)
class PaperComparison:
    """One FE case of the paper (MODEL.md 3.7) beside this model, final values at N steps."""

    label: str
    tip_back_deg: float
    toe_in_deg: float
    paper_tip_deg: float | None
    paper_rotation_deg: float | None
    paper_mesial_mm: float | None
    paper_net_force_N: float | None
    paper_note: str
    model_tip_deg: float
    model_rotation_deg: float
    model_mesial_mm: float
    model_net_force_N: float
    model_closed_space: bool

    def as_dict(self) -> dict[str, object]:
        """Plain dict (JSON-able)."""
        return asdict(self)


# MODEL.md 3.7: the paper's FE results at N = 1500 (bend ANGLES as the paper prints them).
PAPER_CASES = (
    ("no bends", 0.0, 0.0, 9.6, 5.4, 4.6, 0.8, "tip +9.6 deg, rotation +5.4 deg, 4.6 mm"),
    (
        "tip-back 11.5 / toe-in 9.9 deg",
        11.5,
        9.9,
        None,
        None,
        2.0,
        0.8,
        "bodily: tip and rotation under 1 deg, about 2.0 mm",
    ),
    (
        "tip-back 14.2 / toe-in 18.7 deg",
        14.2,
        18.7,
        -4.9,
        -1.5,
        None,
        0.8,
        "tip -4.9 deg (distal), rotation -1.5 deg",
    ),
)
"""(label, tip-back, toe-in, tip, rotation, mesial mm, net force N, note); None = not given.
The net force is the paper's 'about 0.8 N in the translation phase whatever the bends'."""


def validate_against_paper(case: Case = DEFAULT_CASE) -> list[PaperComparison]:
    """The three FE cases of the paper beside this model's final values (default case)."""
    rows = []
    for label, tb, ti, tip, rot, dist, force, note in PAPER_CASES:
        result = simulate(case, tb, ti, history_every=max(case.steps, 1))
        f = result.final
        rows.append(
            PaperComparison(
                label=label,
                tip_back_deg=tb,
                toe_in_deg=ti,
                paper_tip_deg=tip,
                paper_rotation_deg=rot,
                paper_mesial_mm=dist,
                paper_net_force_N=force,
                paper_note=note,
                model_tip_deg=f.tip_deg,
                model_rotation_deg=f.rotation_deg,
                model_mesial_mm=f.mesial_mm,
                model_net_force_N=f.net_force_N,
                model_closed_space=result.closed_space,
            )
        )
    return rows
