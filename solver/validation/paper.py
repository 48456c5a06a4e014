"""The paper's three FE cases (MODEL.md 3.7) beside this model's final values."""

from __future__ import annotations

from dataclasses import dataclass

from solver.forward.simulate import simulate
from solver.model.case import DEFAULT_CASE, Case
from solver.model.plain import PlainDict


@dataclass(frozen=True)
class PaperComparison(PlainDict):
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


COMPARED = ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N")
"""Final-step quantities (``solver.forward.simulate.StepRecord`` names) the paper prints and
a comparison holds as ``paper_<name>`` and ``model_<name>``: tip, rotation (deg), mesial
movement (mm), net force (N)."""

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
"""(label, tip-back, toe-in, the :data:`COMPARED` values, note); None = not given.
The net force is the paper's 'about 0.8 N in the translation phase whatever the bends'."""

PAPER_FE_POINTS = (
    ("paper FE, no bends", 0.0, 0.0, 0.0, 0.0),
    ("paper FE, bodily", 11.5, 9.9, 200.0, 60.0),
    ("paper FE, distal tip", 14.2, 18.7, 320.0, 50.0),
)
"""The FE runs as points on a bend map (MODEL.md 3.7): (label, tip-back deg, toe-in deg,
m1 N mm, m2 N mm). The FE applied the moment pairs and printed the angles that resulted;
the two are not related by one element length h, so a map in angles marks the printed
angles and a map in moments the applied moments."""


def validate_against_paper(case: Case = DEFAULT_CASE) -> list[PaperComparison]:
    """The three FE cases of the paper beside this model's final values (default case)."""
    rows = []
    for label, tb, ti, *printed, note in PAPER_CASES:
        result = simulate(case, tb, ti, history_every=max(case.steps, 1))
        paper = {f"paper_{q}": v for q, v in zip(COMPARED, printed, strict=True)}
        model = {f"model_{q}": getattr(result.final, q) for q in COMPARED}
        rows.append(
            PaperComparison(
                label=label,
                tip_back_deg=tb,
                toe_in_deg=ti,
                paper_note=note,
                model_closed_space=result.closed_space,
                **paper,
                **model,
            )
        )
    return rows


# ----------------------------------------------------------------------------- moment-driven

MOMENT_CASES = (
    ("none", 0.0, 0.0, 9.6, 5.4, 4.6, 0.8),
    ("200 / 60", 200.0, 60.0, None, None, 2.0, 0.8),
    ("320 / 50", 320.0, 50.0, -4.9, -1.5, None, 0.8),
)
"""The FE's own controls (m1, m2 in N mm, MODEL.md 5.1) and its results at N = 1500: (label,
m1, m2, tip deg, rotation deg, mesial mm, net force N); None = not given. At 200 / 60 the FE
reports tip and rotation 'under 1 deg'."""

FE_BODILY_LIMIT_DEG = 1.0
FE_OPTIMUM_NMM = (200.0, 60.0)
"""The FE's bodily moment pair."""
FE_LEG_ANGLES_DEG = {(200.0, 60.0): (11.5, 9.9), (320.0, 50.0): (14.2, 18.7)}
"""The FE's reported 'tip-back and toe-in angles' for its two moment pairs."""

MECHANISMS: dict[str, dict] = {
    "today": {},
    "moving anchorage": {"anchorage": {"mode": "reciprocal"}},
    "helix": {"loop": {"helix_offset_mm": 0.635}},
    "bent rest shape": {"mechanics": {"bent_rest_shape": True}},
    "PDL turned with tooth": {"molar": {"pdl_turns_with_tooth": True}},
}
"""Each mechanism of MODEL.md 5.2 alone, as case overrides (the helix offset is one 0.025 in
wire width)."""
KEPT: tuple[str, ...] = ()
"""Mechanisms switched on by default (none: see docs/VALIDATION.md for the verdicts)."""


def _merge(base: dict, extra: dict) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for key, value in extra.items():
        if isinstance(value, dict):
            out[key] = {**out.get(key, {}), **value}
        else:
            out[key] = value
    return out


def mechanism_columns() -> dict[str, dict]:
    """Column name -> case overrides: each mechanism alone, all kept, all together."""
    columns = dict(MECHANISMS)
    kept: dict = {}
    for name in KEPT:
        kept = _merge(kept, MECHANISMS[name])
    columns["all kept (default)"] = kept
    together: dict = {}
    for name, overrides in MECHANISMS.items():
        if name != "today":
            together = _merge(together, overrides)
    columns["all five"] = together
    return columns


@dataclass(frozen=True)
class MomentRow:
    """One FE case driven by its moment pair, one model column (deg, mm, N)."""

    label: str
    m1_Nmm: float
    m2_Nmm: float
    fe_tip_deg: float | None
    fe_rotation_deg: float | None
    fe_mesial_mm: float | None
    fe_net_force_N: float | None
    tip_deg: float
    rotation_deg: float
    mesial_mm: float
    net_force_N: float
    anchorage_mesial_mm: float
    anchorage_tip_deg: float
    closed_space: bool


@dataclass(frozen=True)
class MechanismColumn(PlainDict):
    """A model variant on the three moment-driven FE cases, its optimum and angle readings."""

    name: str
    overrides: dict
    rows: list[MomentRow]
    optimal_m1_Nmm: float | None
    optimal_m2_Nmm: float | None
    optimal_status: str
    leg_angles: list[dict]


def moment_driven_column(
    name: str, overrides: dict, base: Case = DEFAULT_CASE, optimum: bool = True
) -> MechanismColumn:
    """Run the three FE moment pairs (h = the case's element length) with ``overrides``."""
    from solver.solves import inverse
    from solver.validation.reading import leg_angles

    case = Case.model_validate(_merge(base.model_dump(), overrides))
    rows = []
    for label, m1, m2, tip, rot, dist, force in MOMENT_CASES:
        result = simulate(case, history_every=max(case.steps, 1), m1_Nmm=m1, m2_Nmm=m2)
        f = result.final
        rows.append(
            MomentRow(
                label,
                m1,
                m2,
                tip,
                rot,
                dist,
                force,
                f.tip_deg,
                f.rotation_deg,
                f.mesial_mm,
                f.net_force_N,
                f.anchorage_mesial_mm,
                f.anchorage_tip_deg,
                result.closed_space,
            )
        )
    m1_opt = m2_opt = None
    status = "not run"
    if optimum:
        best = inverse.optimise(case)
        m1_opt, m2_opt, status = best.m1_Nmm, best.m2_Nmm, str(best.status)
    readings = [leg_angles(case, m1, m2).as_dict() for (m1, m2) in FE_LEG_ANGLES_DEG]
    return MechanismColumn(name, overrides, rows, m1_opt, m2_opt, status, readings)


def moment_driven_table(
    base: Case = DEFAULT_CASE, optimum: bool = True, progress=None
) -> list[MechanismColumn]:
    """Every column of :func:`mechanism_columns` (``progress(done, total)`` after each)."""
    columns = mechanism_columns()
    out = []
    for k, (name, overrides) in enumerate(columns.items()):
        out.append(moment_driven_column(name, overrides, base, optimum))
        if progress is not None:
            progress(k + 1, len(columns))
    return out
