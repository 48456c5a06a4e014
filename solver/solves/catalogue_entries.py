"""The catalogue's entries: the named physical parameters a user may fit or vary, the Case
field each sets, and their values in a case (MODEL.md 5.3, 5.4). NumPy and pydantic only, so
a request can be checked against it without loading CasADi; how each enters the rollout is
``solver.solves.catalogue`` (which re-exports these names).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel

from solver.model.case import Case, Loop, Mechanics, Molar, Pdl


@dataclass(frozen=True)
class Parameter:
    """One catalogue entry: a Case field (``path``) with its unit and meaning."""

    name: str
    path: tuple[str, ...]
    model: type[BaseModel]
    description: str
    origin: float = 0.0
    """The fit works on ``log(value - origin)``: 0 for the positive parameters."""

    @property
    def field(self) -> str:
        return self.path[-1]

    def schema_bounds(self) -> tuple[float, float, bool, bool]:
        """(low, high, low inclusive, high inclusive) from the Case schema's field limits."""
        low, high, low_in, high_in = -math.inf, math.inf, True, True
        for rule in self.model.model_fields[self.field].metadata:
            if getattr(rule, "ge", None) is not None:
                low, low_in = float(rule.ge), True
            if getattr(rule, "gt", None) is not None:
                low, low_in = float(rule.gt), False
            if getattr(rule, "le", None) is not None:
                high, high_in = float(rule.le), True
            if getattr(rule, "lt", None) is not None:
                high, high_in = float(rule.lt), False
        return low, high, low_in, high_in

    def default_bounds(self) -> tuple[float, float]:
        """Fit bounds from the schema; an exclusive limit is moved inside by 1e-6 of the span."""
        low, high, low_in, high_in = self.schema_bounds()
        nudge = 1e-6 * (high - low)
        return (low if low_in else low + nudge), (high if high_in else high - nudge)


CATALOGUE: tuple[Parameter, ...] = (
    Parameter(
        "friction_coefficient",
        ("mechanics", "friction_coefficient"),
        Mechanics,
        "wire-slot friction coefficient mu, -",
    ),
    Parameter(
        "pdl_youngs_modulus_MPa",
        ("molar", "pdl", "youngs_modulus_MPa"),
        Pdl,
        "PDL Young's modulus, MPa",
    ),
    Parameter(
        "cr_apical_mm",
        ("molar", "cr_apical_mm"),
        Molar,
        "centre of resistance apical of the bracket, mm",
    ),
    Parameter(
        "cr_lingual_mm",
        ("molar", "cr_lingual_mm"),
        Molar,
        "centre of resistance lingual of the bracket, mm",
    ),
    Parameter(
        "bend_element_length_tip_mm",
        ("mechanics", "bend_element_length_tip_mm"),
        Mechanics,
        "element length h of the tip-back moment pair, mm",
    ),
    Parameter(
        "bend_element_length_toe_mm",
        ("mechanics", "bend_element_length_toe_mm"),
        Mechanics,
        "element length h of the toe-in moment pair, mm",
    ),
    Parameter(
        "protraction_force_N",
        ("mechanics", "protraction_force_N"),
        Mechanics,
        "protraction force P, N",
    ),
    Parameter(
        "loop_inclination_deg",
        ("loop", "inclination_deg"),
        Loop,
        "loop plane's inclination about the wire axis, deg (negative: apex lingual)",
        origin=-90.0,
    ),
    Parameter(
        "crown_inclination_deg",
        ("molar", "crown_inclination_deg"),
        Molar,
        "molar long axis from the occlusal normal, deg (negative: crown lingual)",
        origin=-90.0,
    ),
)
NAMES: tuple[str, ...] = tuple(p.name for p in CATALOGUE)
INDEX = {name: k for k, name in enumerate(NAMES)}
H_TIP, H_TOE = INDEX["bend_element_length_tip_mm"], INDEX["bend_element_length_toe_mm"]
PDL_E = INDEX["pdl_youngs_modulus_MPa"]
N = len(CATALOGUE)
ORIGIN = np.array([p.origin for p in CATALOGUE], dtype=float)
"""Log-scale origin per catalogue entry (``z = log(value - origin)``)."""


def values(case: Case) -> np.ndarray:
    """The catalogue's values in ``case``, in catalogue order (per-plane h resolved)."""
    out = np.empty(N)
    for k, p in enumerate(CATALOGUE):
        if k == H_TIP:
            out[k] = case.mechanics.h_tip_mm()
        elif k == H_TOE:
            out[k] = case.mechanics.h_toe_mm()
        else:
            node: object = case
            for key in p.path:
                node = getattr(node, key)
            out[k] = float(node)  # type: ignore[arg-type]
    return out


def with_values(case: Case, new: dict[str, float]) -> Case:
    """``case`` with catalogue values replaced (validated; per-plane h written explicitly)."""
    data = case.model_dump(mode="json")
    mech = data["mechanics"]
    for plane in ("tip", "toe"):  # keep the resolved per-plane lengths explicit
        key = f"bend_element_length_{plane}_mm"
        if mech.get(key) is None:
            mech[key] = getattr(case.mechanics, f"h_{plane}_mm")()
    for name, value in new.items():
        node = data
        *head, last = CATALOGUE[INDEX[name]].path
        for key in head:
            node = node[key]
        node[last] = float(value)
    return Case.model_validate(data)


def uses_pdl_film(case: Case) -> bool:
    """False when the case brings its own 6x6 stiffness (the PDL modulus does not enter)."""
    return case.molar.substructure_stiffness is None
