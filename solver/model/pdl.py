"""Periodontal ligament (PDL): film law, tooth 6x6 stiffness, centre of resistance.

Conventions (MODEL.md sections 1 and 3.5):

- Frame: ``x`` mesial, ``y`` buccal, ``z`` occlusal; origin at the molar bracket slot centre.
- A rigid tooth motion about a reference point ``p`` is ``q = (ux, uy, uz, rx, ry, rz)``
  (mm, rad, small rotations); a point ``r`` of the tooth moves by
  ``u(r) = (ux, uy, uz) + (rx, ry, rz) x (r - p) = G(r - p) q`` with ``G(d) = [I, -skew(d)]``.
- The matching load about ``p`` is ``f = (Fx, Fy, Fz, Mx, My, Mz)`` (N, N mm) and
  ``f = K q`` with the 6x6 stiffness ``K`` about ``p`` (blocks N/mm, N, N, N mm/rad).
- PDL film law per unit root area: normal stiffness ``kn``, tangential stiffness ``ks``
  (N/mm^3); ``K = integral G^T (kn n n^T + ks (I - n n^T)) G dA``.

The root geometry enters only through two matrices (``K = kn Kn + ks Ks``), computed once per
geometry and cached, so a stiffness for new film properties costs a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from solver.model.root import DEFAULT_RESOLUTION, RootGeometry, SurfaceQuadrature, root_quadrature

# ----------------------------------------------------------------------------- film law


def film_stiffness_N_per_mm3(
    youngs_modulus_MPa: float, poisson_ratio: float, thickness_mm: float
) -> tuple[float, float]:
    """Film stiffnesses per unit area ``(kn, ks)`` in N/mm^3 of a thin PDL layer.

    ``kn = E (1 - nu) / ((1 + nu)(1 - 2 nu) t)`` (confined normal stretch),
    ``ks = E / (2 (1 + nu) t)`` (shear), with ``E`` in MPa and ``t`` in mm.
    """
    e, nu, t = float(youngs_modulus_MPa), float(poisson_ratio), float(thickness_mm)
    if not (math.isfinite(e) and e > 0):
        raise ValueError(f"PDL Young's modulus must be positive (MPa), got {youngs_modulus_MPa}")
    if not (math.isfinite(nu) and -1.0 < nu < 0.5):
        raise ValueError(f"PDL Poisson ratio must lie in (-1, 0.5), got {poisson_ratio}")
    if not (math.isfinite(t) and t > 0):
        raise ValueError(f"PDL thickness must be positive (mm), got {thickness_mm}")
    kn = e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu) * t)
    ks = e / (2.0 * (1.0 + nu) * t)
    return kn, ks


# ----------------------------------------------------------------------------- rigid motion


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == np.cross(a, b)``."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rigid_map(points_mm: np.ndarray, p_mm: np.ndarray) -> np.ndarray:
    """``G = [I, -skew(r - p)]`` for each point: shape (N, 3, 6), so that ``u = G @ q``."""
    d = np.atleast_2d(np.asarray(points_mm, dtype=float)) - np.asarray(p_mm, dtype=float)
    g = np.zeros((d.shape[0], 3, 6))
    g[:, [0, 1, 2], [0, 1, 2]] = 1.0
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    # -skew(d) = [[0, dz, -dy], [-dz, 0, dx], [dy, -dx, 0]]
    g[:, 0, 4], g[:, 0, 5] = dz, -dy
    g[:, 1, 3], g[:, 1, 5] = -dz, dx
    g[:, 2, 3], g[:, 2, 4] = dy, -dx
    return g


def rigid_displacement(q: np.ndarray, points_mm: np.ndarray, p_mm: np.ndarray) -> np.ndarray:
    """Displacement (N, 3) mm of tooth points for the motion ``q`` about ``p``."""
    q = np.asarray(q, dtype=float)
    d = np.atleast_2d(np.asarray(points_mm, dtype=float)) - np.asarray(p_mm, dtype=float)
    return q[:3] + np.cross(q[3:], d)


def stiffness_about(K_about_p: np.ndarray, p_mm: np.ndarray, q_mm: np.ndarray) -> np.ndarray:
    """Re-express a 6x6 stiffness about point ``p`` as the same stiffness about point ``q``.

    Exact for a rigid body: the motion about ``q`` is ``T`` times the motion about ``p`` with
    ``T = [[I, -skew(p - q)], [0, I]]``, and ``K_q = T^T K_p T``.
    """
    t = np.eye(6)
    t[:3, 3:] = -skew(np.asarray(p_mm, dtype=float) - np.asarray(q_mm, dtype=float))
    return t.T @ np.asarray(K_about_p, dtype=float) @ t


# ----------------------------------------------------------------------------- surface stiffness


def surface_geometry_matrices(
    quad: SurfaceQuadrature, p_mm: np.ndarray = (0.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Geometry matrices ``(Kn, Ks)`` about ``p`` (units of K per N/mm^3 of film stiffness).

    ``Kn = sum w G^T n n^T G`` and ``Ks = sum w G^T (I - n n^T) G``.
    """
    g = rigid_map(quad.points_mm, p_mm)
    w = quad.weights_mm2
    gn = np.einsum("nij,ni->nj", g, quad.normals)
    k_normal = np.einsum("n,ni,nj->ij", w, gn, gn)
    k_total = np.einsum("n,nki,nkj->ij", w, g, g)
    return k_normal, k_total - k_normal


def surface_stiffness(
    quad: SurfaceQuadrature, kn: float, ks: float, p_mm: np.ndarray = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """6x6 PDL stiffness about ``p`` of a rigid body bonded by a film over the surface ``quad``."""
    k_normal, k_shear = surface_geometry_matrices(quad, p_mm)
    return kn * k_normal + ks * k_shear


@lru_cache(maxsize=32)
def root_geometry_matrices(
    root: RootGeometry, resolution: int = DEFAULT_RESOLUTION
) -> tuple[np.ndarray, np.ndarray]:
    """Cached ``(Kn, Ks)`` of a root about its root-local origin (cervical line centre)."""
    k_normal, k_shear = surface_geometry_matrices(root_quadrature(root, resolution))
    for m in (k_normal, k_shear):
        m.setflags(write=False)
    return k_normal, k_shear


def root_stiffness(
    root: RootGeometry, kn: float, ks: float, resolution: int = DEFAULT_RESOLUTION
) -> np.ndarray:
    """6x6 PDL stiffness of ``root`` about its root-local origin (cervical line centre)."""
    k_normal, k_shear = root_geometry_matrices(root, resolution)
    return kn * k_normal + ks * k_shear


# ----------------------------------------------------------------------------- resistance centre


def centre_of_resistance(K_about_p: np.ndarray, p_mm: np.ndarray) -> np.ndarray:
    """Centre of resistance (3,) mm for mesiodistal force, from a 6x6 stiffness about ``p``.

    Definition: the line of action, parallel to ``x``, along which a pure mesial force moves
    the tooth without rotation about ``y`` (tipping) or about ``z``. With ``C = K^-1`` and the
    line through ``p + (0, dy, dz)`` the load about ``p`` is ``F (1, 0, 0, 0, dz, -dy)``;
    ``ry = rz = 0`` gives two linear equations for ``(dy, dz)``. The point returned is the
    one on that line with ``x = p_x`` (a force along x does not fix the position along x).
    """
    p = np.asarray(p_mm, dtype=float)
    c = np.linalg.inv(np.asarray(K_about_p, dtype=float))
    a = np.array([[c[4, 4], -c[4, 5]], [c[5, 4], -c[5, 5]]])
    dz, dy = np.linalg.solve(a, -c[[4, 5], 0])
    return p + np.array([0.0, dy, dz])


def cr_position_mm(cr_apical_mm: float, cr_lingual_mm: float) -> np.ndarray:
    """Case-frame CR ``r_CR = (0, -cr_lingual_mm, -cr_apical_mm)`` relative to the bracket."""
    for name, value in (("cr_apical_mm", cr_apical_mm), ("cr_lingual_mm", cr_lingual_mm)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value}")
    return np.array([0.0, -float(cr_lingual_mm), -float(cr_apical_mm)])


def root_local_cr_mm(
    root: RootGeometry, kn: float, ks: float, resolution: int = DEFAULT_RESOLUTION
) -> np.ndarray:
    """CR of ``root`` in its root-local frame (origin at the cervical line centre), mm."""
    return centre_of_resistance(root_stiffness(root, kn, ks, resolution), np.zeros(3))


def stiffness_about_own_cr(root: RootGeometry, kn: float, ks: float) -> np.ndarray:
    """6x6 PDL stiffness of ``root`` with film constants ``kn``, ``ks`` (N/mm^3) ABOUT its own
    centre of resistance (N/mm, N, N mm/rad), a fresh copy.

    Placing the root in a case is a pure translation that puts this CR on the case's
    ``r_CR``, so this is also the stiffness about ``r_CR`` (``stiffness_about(K, r_CR, q)``
    moves it elsewhere).
    """
    return _stiffness_about_own_cr(root, kn, ks).copy()


@lru_cache(maxsize=256)
def _stiffness_about_own_cr(root: RootGeometry, kn: float, ks: float) -> np.ndarray:
    """``root``'s stiffness about its own CR (read-only; cached: a sweep's rows mostly share
    their root and PDL)."""
    k_local = root_stiffness(root, kn, ks)
    k = stiffness_about(k_local, np.zeros(3), centre_of_resistance(k_local, np.zeros(3)))
    k.setflags(write=False)
    return k


def mesial_translational_stiffness_N_per_mm(K: np.ndarray) -> float:
    """``K[0, 0]``: mesial force per mm of mesial translation (N/mm, any reference point)."""
    return float(np.asarray(K, dtype=float)[0, 0])


# ----------------------------------------------------------------------------- summary


@dataclass(frozen=True)
class PdlSummary:
    """What the default root implies for a case (mm, mm^2, N/mm^3, N/mm; case frame)."""

    root_surface_area_mm2: float
    film_normal_stiffness_N_per_mm3: float
    film_shear_stiffness_N_per_mm3: float
    mesial_translational_stiffness_N_per_mm: float
    centre_of_resistance_mm: tuple[float, float, float]
    cr_depth_below_cervical_line_mm: float
    cervical_line_centre_mm: tuple[float, float, float]
    stiffness_diagonal: tuple[float, ...]

    def as_dict(self) -> dict[str, object]:
        """Plain-dict view for JSON responses."""
        return dict(self.__dict__)


def root_summary(root: RootGeometry, kn: float, ks: float, r_cr_mm: np.ndarray) -> PdlSummary:
    """Surface area, film law, K[0, 0], CR and where the placed root's cervical line sits, for
    ``root`` with film constants ``kn``, ``ks`` (N/mm^3) placed with its CR at ``r_cr_mm``.

    ``cervical_line_centre_mm`` is the case-frame position of the root-local origin after the
    translation that puts the root's CR on ``r_CR``; ``stiffness_diagonal`` is about ``r_CR``.
    """
    r_cr = np.asarray(r_cr_mm, dtype=float)
    local_cr = root_local_cr_mm(root, kn, ks)
    k = stiffness_about_own_cr(root, kn, ks)
    return PdlSummary(
        root_surface_area_mm2=root_quadrature(root).area_mm2,
        film_normal_stiffness_N_per_mm3=kn,
        film_shear_stiffness_N_per_mm3=ks,
        mesial_translational_stiffness_N_per_mm=mesial_translational_stiffness_N_per_mm(k),
        centre_of_resistance_mm=tuple(float(v) for v in r_cr),
        cr_depth_below_cervical_line_mm=float(-local_cr[2]),
        cervical_line_centre_mm=tuple(float(v) for v in r_cr - local_cr),
        stiffness_diagonal=tuple(float(v) for v in np.diag(k)),
    )
