"""Archwire cross-section properties (mm, MPa).

Section axes follow MODEL.md section 1: height ``w`` along z, width ``b`` along y.
In-plane (xz) bending uses ``Iy = b w^3 / 12``, out-of-plane bending
``Iz = w b^3 / 12``, twisting ``G J``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

MM_PER_IN = 25.4

TorsionConstant = Literal["paper", "saint_venant"]


def saint_venant_beta(long_side_mm: float, short_side_mm: float) -> float:
    """Saint-Venant torsion factor beta with J = beta * long * short^3 (series fit, < 1 % error)."""
    r = short_side_mm / long_side_mm
    return (1.0 - 0.630 * r + 0.052 * r**5) / 3.0


@dataclass(frozen=True)
class Section:
    """Rectangular wire section; lengths in mm, moduli in MPa (N/mm^2)."""

    height_mm: float
    width_mm: float
    youngs_modulus_MPa: float
    poisson_ratio: float
    torsion_constant: TorsionConstant = "paper"

    @classmethod
    def from_inches(
        cls,
        height_in: float,
        width_in: float,
        youngs_modulus_GPa: float,
        poisson_ratio: float,
        torsion_constant: TorsionConstant = "paper",
    ) -> Section:
        return cls(
            height_in * MM_PER_IN,
            width_in * MM_PER_IN,
            youngs_modulus_GPa * 1e3,
            poisson_ratio,
            torsion_constant,
        )

    @property
    def shear_modulus_MPa(self) -> float:
        return self.youngs_modulus_MPa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def area_mm2(self) -> float:
        return self.height_mm * self.width_mm

    @property
    def iy_mm4(self) -> float:
        """Second moment for bending in the xz plane (about y): b w^3 / 12."""
        return self.width_mm * self.height_mm**3 / 12.0

    @property
    def iz_mm4(self) -> float:
        """Second moment for bending in the xy plane (about z): w b^3 / 12."""
        return self.height_mm * self.width_mm**3 / 12.0

    @property
    def ip_paper_mm4(self) -> float:
        """The paper's polar constant, equation 5: 0.181 w b^3."""
        return 0.181 * self.height_mm * self.width_mm**3

    @property
    def j_mm4(self) -> float:
        """Torsion constant in use: paper 0.181 w b^3, or Saint-Venant beta long short^3."""
        if self.torsion_constant == "paper":
            return self.ip_paper_mm4
        long_mm = max(self.height_mm, self.width_mm)
        short_mm = min(self.height_mm, self.width_mm)
        return saint_venant_beta(long_mm, short_mm) * long_mm * short_mm**3

    @property
    def eiy_Nmm2(self) -> float:
        return self.youngs_modulus_MPa * self.iy_mm4

    @property
    def eiz_Nmm2(self) -> float:
        return self.youngs_modulus_MPa * self.iz_mm4

    @property
    def gj_Nmm2(self) -> float:
        return self.shear_modulus_MPa * self.j_mm4

    @property
    def ea_N(self) -> float:
        return self.youngs_modulus_MPa * self.area_mm2
