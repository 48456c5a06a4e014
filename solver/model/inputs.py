"""The one place a case becomes physics inputs: the root's geometry, the PDL film constants,
the molar's 6x6 stiffness about its centre of resistance and the root's summary.

``solver.model.root`` and ``solver.model.pdl`` take geometry and film constants only; they
know nothing of ``Case``. Units and frames as those modules (mm, N/mm^3, N/mm, N, N mm/rad).
"""

from __future__ import annotations

import numpy as np

from solver.model.case import Molar, Pdl, Root
from solver.model.pdl import (
    PdlSummary,
    cr_position_mm,
    film_stiffness_N_per_mm3,
    root_summary,
    stiffness_about_own_cr,
)
from solver.model.root import RootGeometry
from solver.model.tooth_mesh import film_stiffness_and_cr


def root_geometry(root: Root | None = None) -> RootGeometry:
    """The geometry of a case's ``molar.root`` (default: the paper's, ``Root()``)."""
    root = Root() if root is None else root
    return RootGeometry(**root.model_dump())


def film_constants(pdl: Pdl) -> tuple[float, float]:
    """``(kn, ks)`` (N/mm^3) of a case's ``molar.pdl`` film (MODEL.md 3.5)."""
    return film_stiffness_N_per_mm3(pdl.youngs_modulus_MPa, pdl.poisson_ratio, pdl.thickness_mm)


def default_stiffness(molar: Molar | None = None) -> np.ndarray:
    """6x6 PDL stiffness of ``molar.root`` with ``molar.pdl`` ABOUT the case's CR ``r_CR``
    (N/mm, N, N mm/rad); ``molar`` defaults to the paper's, ``Molar()``. The molar's
    ``substructure_stiffness`` is not looked at here.

    The root is translated rigidly so that its centre of resistance lands on
    ``r_CR = (0, -cr_lingual_mm, -cr_apical_mm)``; the stiffness about ``r_CR`` then equals the
    root-local stiffness about the root-local CR, so the CR offsets only fix where the
    matrix applies (use ``stiffness_about(K, r_CR, q)`` to move it elsewhere).
    """
    molar = Molar() if molar is None else molar
    cr_position_mm(molar.cr_apical_mm, molar.cr_lingual_mm)  # raises on a non-finite offset
    kn, ks = film_constants(molar.pdl)
    return stiffness_about_own_cr(root_geometry(molar.root), kn, ks)


def default_root_summary(molar: Molar | None = None) -> PdlSummary:
    """:func:`solver.model.pdl.root_summary` for ``molar`` (default ``Molar()``)."""
    molar = Molar() if molar is None else molar
    kn, ks = film_constants(molar.pdl)
    r_cr = cr_position_mm(molar.cr_apical_mm, molar.cr_lingual_mm)
    return root_summary(root_geometry(molar.root), kn, ks, r_cr)


def anatomy_stiffness_and_cr(molar: Molar) -> tuple[np.ndarray, np.ndarray]:
    """``(K about the CR, CR)`` of ``molar.anatomy`` (the patient's own root) with
    ``molar.pdl``: the 6x6 (N/mm, N, N mm/rad) about its centre of resistance and that CR
    (mm) in the tooth frame relative to where the long axis meets the cervical plane.

    Placed as the default root: a pure translation puts this CR on the case's ``r_CR``, so
    the matrix is also the stiffness about ``r_CR``. ValueError for a case that names an
    ``anatomy_id`` the service has not resolved into ``molar.anatomy``.
    """
    if molar.anatomy is None:
        raise ValueError(
            "molar.anatomy_id is resolved into molar.anatomy by the service; "
            "a case run directly must carry molar.anatomy inline"
        )
    kn, ks = film_constants(molar.pdl)
    return film_stiffness_and_cr(molar.anatomy.normal_matrix, molar.anatomy.shear_matrix, kn, ks)


def uses_anatomy(molar: Molar) -> bool:
    """True when the patient's own root replaces the idealised one."""
    return molar.anatomy is not None or molar.anatomy_id is not None


def molar_stiffness(molar: Molar) -> np.ndarray:
    """6x6 PDL stiffness about ``r_CR``: the patient's own root if the molar has one,
    otherwise the idealised ``molar.root`` (``default_stiffness``)."""
    if uses_anatomy(molar):
        return anatomy_stiffness_and_cr(molar)[0]
    return default_stiffness(molar)
