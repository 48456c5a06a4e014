"""The anchorage unit: first premolar and anterior teeth of the modelled side (MODEL.md 5.2).

In the paper's FE the premolar and the anterior teeth sit on their own PDL, tied by the
archwire, and move ("the first premolar moved almost bodily, and the incisors tipped
slightly lingually"). ``anchorage.mode = "reciprocal"`` models them as one rigid unit that
carries the wire's clamp at the premolar bracket and moves by the paper's step rule under
the reactions of the molar's force system (minus the protraction force, plus the wire's loads
carried to the clamp).

**Held motions.** The unit is the whole anterior block of the modelled side, and the FE
closes it with symmetry at the median end of the archwire: a symmetric deformation has no
transverse displacement and no rotation about the two axes lying in the midsagittal plane.
The unit therefore moves in the sagittal plane only: mesiodistal and vertical translation
and tipping about ``y`` are free, buccolingual translation and the rotations about ``x`` and
``z`` are held (their reactions go to the arch). Its stiffness is the sagittal ``3 x 3`` block
of the summed 6x6 PDL stiffness, about the clamp point.

**Teeth.** Each tooth is a single root, an elliptic paraboloid of circular section (the
shape of ``solver.model.root``'s molar roots) whose length is the root length and whose radius
gives the tooth's root surface area, on the case's PDL film (``molar.pdl``). Defaults, one
row per tooth, mandibular, from premolar to midline:

========  =========================  ===============  ================  ==============
tooth     root surface area (mm^2)   root length (mm)  crown length (mm) crown width (mm)
========  =========================  ===============  ================  ==============
P1        180                        14.0             8.5               7.0
C         268                        16.0             11.0              7.0
I2        168                        14.0             9.5               5.5
I1        154                        12.5             9.0               5.0
========  =========================  ===============  ================  ==============

Root surface areas: Jepsen A., Root surface measurement and a method for x-ray determination
of root surface area, Acta Odontol Scand 1963;21:35-46 (a later image-analysis study, Mowry
et al., J Periodontol 2002;73:1095-1100, found larger values for the canine and premolars:
276 and 251 mm^2). Root and crown lengths and mesiodistal crown widths: the standard table of
Wheeler's Dental Anatomy (Ash and Nelson). The unrolled arrangement places each tooth's root
axis on the wire's line, spaced along ``x`` by half the sum of neighbouring crown widths (the
premolar under the clamp), with its cervical line half a crown length below the slot (the
bracket on the facial-axis point at mid-crown, Andrews' straight-wire rule). Unrolling the
arch overstates the incisors' lever arm about the premolar; ``spread`` scales it (0 puts every
root under the clamp).

Check, not input: each root's film-law centre of resistance lies 37 to 38 % of the root length
below the cervical line, inside the 33-42 % range reviewed for single-rooted teeth
(Papageorgiou, Hellenic Orthod Rev 2005;8:1-15).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from solver.model.pdl import film_stiffness_N_per_mm3, surface_stiffness
from solver.model.root import SurfaceQuadrature, elliptic_paraboloid_quadrature

SAGITTAL_DOFS = (0, 2, 4)
"""Free motions of the unit: ux, uz, ry (the others are held by the midline symmetry)."""
RESOLUTION = 24


@dataclass(frozen=True)
class ToothRoot:
    """One anchorage tooth (mm, mm^2)."""

    name: str
    root_surface_area_mm2: float
    root_length_mm: float
    crown_length_mm: float
    crown_width_mm: float


def paraboloid_area_mm2(radius_mm: float, length_mm: float) -> float:
    """Lateral area of a circular paraboloid of base radius ``radius`` and length ``length``."""
    r, h = radius_mm, length_mm
    return float(np.pi * r / (6.0 * h * h) * ((r * r + 4.0 * h * h) ** 1.5 - r**3))


def paraboloid_radius_mm(area_mm2: float, length_mm: float) -> float:
    """Base radius that gives a paraboloid of ``length`` the lateral ``area``."""
    from scipy.optimize import brentq  # imported here: scipy.optimize is slow to import

    if not (area_mm2 > 0.0 and length_mm > 0.0):
        raise ValueError("root surface area and root length must be positive")
    hi = 1.0
    while paraboloid_area_mm2(hi, length_mm) < area_mm2:
        hi *= 2.0
    return float(brentq(lambda r: paraboloid_area_mm2(r, length_mm) - area_mm2, 1e-9, hi))


def tooth_quadrature(tooth: ToothRoot, cervical_mm: np.ndarray) -> SurfaceQuadrature:
    """Root surface of ``tooth`` with its cervical line centre at ``cervical_mm`` (case frame)."""
    radius = paraboloid_radius_mm(tooth.root_surface_area_mm2, tooth.root_length_mm)
    q = elliptic_paraboloid_quadrature(
        radius, radius, tooth.root_length_mm, 0.0, -tooth.root_length_mm, RESOLUTION, 2 * RESOLUTION
    )
    return SurfaceQuadrature(
        q.points_mm + np.asarray(cervical_mm, dtype=float), q.normals, q.weights_mm2
    )


def cervical_positions_mm(
    teeth: list[ToothRoot], clamp_mm: np.ndarray, spread: float = 1.0
) -> np.ndarray:
    """Cervical line centres (n, 3): unrolled along ``x`` from the clamp, half a crown below."""
    out, x, previous = [], 0.0, None
    for tooth in teeth:
        if previous is not None:
            x += 0.5 * (previous + tooth.crown_width_mm)
        previous = tooth.crown_width_mm
        out.append(
            np.asarray(clamp_mm, dtype=float)
            + np.array([spread * x, 0.0, -0.5 * tooth.crown_length_mm])
        )
    return np.array(out)


def unit_stiffness(
    teeth: list[ToothRoot],
    clamp_mm: np.ndarray,
    youngs_modulus_MPa: float,
    poisson_ratio: float,
    thickness_mm: float,
    spread: float = 1.0,
) -> np.ndarray:
    """Summed 6x6 film-law stiffness of the teeth about the clamp point (N/mm, N, N mm/rad).

    Cached per (teeth, clamp, film, spread): a new case with the same unit costs nothing.
    """
    clamp = tuple(float(v) for v in np.asarray(clamp_mm, dtype=float))
    k = _unit_stiffness(
        tuple(teeth),
        clamp,
        float(youngs_modulus_MPa),
        float(poisson_ratio),
        float(thickness_mm),
        float(spread),
    )
    return k.copy()


@lru_cache(maxsize=64)
def _unit_stiffness(
    teeth: tuple[ToothRoot, ...],
    clamp: tuple[float, float, float],
    youngs_modulus_MPa: float,
    poisson_ratio: float,
    thickness_mm: float,
    spread: float,
) -> np.ndarray:
    kn, ks = film_stiffness_N_per_mm3(youngs_modulus_MPa, poisson_ratio, thickness_mm)
    clamp_mm = np.array(clamp)
    k = np.zeros((6, 6))
    for tooth, cervical in zip(
        teeth, cervical_positions_mm(list(teeth), clamp_mm, spread), strict=True
    ):
        k += surface_stiffness(tooth_quadrature(tooth, cervical), kn, ks, clamp_mm)
    return k


def sagittal_compliance(k_unit: np.ndarray) -> np.ndarray:
    """3x3 compliance ``(Fx, Fz, My) -> (ux, uz, ry)`` about the clamp (mm/N, rad/(N mm)): the
    inverse of the sagittal block of the 6x6 stiffness, the other motions held."""
    idx = np.ix_(SAGITTAL_DOFS, SAGITTAL_DOFS)
    return np.linalg.inv(np.asarray(k_unit, dtype=float)[idx])
