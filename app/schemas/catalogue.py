"""The fittable parameters by name (the catalogue is ``solver.api.CATALOGUE``) and a range
of one; used by calibration and by the answer checks of /v1/optimise."""

from __future__ import annotations

from typing import Literal, get_args

from pydantic import Field

from app.schemas.common import StrictBody

CatalogueName = Literal[
    "friction_coefficient",
    "pdl_youngs_modulus_MPa",
    "cr_apical_mm",
    "cr_lingual_mm",
    "bend_element_length_tip_mm",
    "bend_element_length_toe_mm",
    "protraction_force_N",
    "loop_inclination_deg",
    "crown_inclination_deg",
]
"""A fittable parameter: catalogue name = the Case field it sets (unit in the name)."""


CATALOGUE_NAMES: tuple[str, ...] = get_args(CatalogueName)


class ParameterRange(StrictBody):
    """A range of a catalogue parameter (catalogue units)."""

    low: float = Field(ge=0, le=1e3, description="Lowest value.")
    high: float = Field(ge=0, le=1e3, description="Highest value.")
