"""The PDL film law integrated over a patient's own root: a closed triangulated tooth surface.

NumPy only (the mesh is read and checked by the service with trimesh). Conventions as
``solver.model.pdl``: the tooth frame has ``x`` mesial, ``y`` buccal, ``z`` occlusal (the
long axis, crown up), in mm; its origin is where the long axis crosses the cervical plane
(the counterpart of the default root's cervical-line centre). A tooth whose physical
(mesial, buccal, occlusal) triad is left-handed in the mesh's coordinates (one side of the
arch) is mirrored into the right-handed tooth frame, as the case frame is for that side.

The root is the part of the surface on the apical side of the cervical plane; triangles
that cross the plane are clipped to it. Each flat (clipped) triangle is integrated with the
three-point rule at barycentres ``(2/3, 1/6, 1/6)``, exact for the quadratic integrand
``G^T (kn n n^T + ks (I - n n^T)) G``, so the only error is the faceting of the surface.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from solver.model.pdl import centre_of_resistance, skew, stiffness_about
from solver.model.root import SurfaceQuadrature

DEFAULT_CROWN_HEIGHT_MM = 7.5
"""Cusp tip to cervical line along the long axis when no cervical line is given (mm): the
cervico-occlusal crown length of a mandibular first molar (Wheeler's Dental Anatomy)."""
SHA_QUANTUM_MM = 1e-6
"""Coordinates are rounded to this before hashing (the hash names the geometry, not the
file's bytes or vertex order)."""
RULE = np.array([[2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]])
"""Barycentric coordinates of the three-point rule (weights 1/3 each)."""


class MeshError(ValueError):
    """A mesh the film law cannot use; ``rule`` names the check it failed."""

    def __init__(self, rule: str, message: str) -> None:
        super().__init__(message)
        self.rule = rule


@dataclass(frozen=True)
class ToothFrame:
    """The tooth's axes in the mesh's coordinates (unit vectors) and the crown centre (mm).

    ``mirrored`` is True when (mesial, buccal, occlusal) is left-handed there.
    """

    centre_mm: np.ndarray
    mesial: np.ndarray
    buccal: np.ndarray
    occlusal: np.ndarray

    @property
    def mirrored(self) -> bool:
        return float(np.dot(np.cross(self.mesial, self.buccal), self.occlusal)) < 0.0

    @property
    def rotation(self) -> np.ndarray:
        """Rows: mesial, buccal, occlusal (so ``R @ (p - o)`` is in tooth coordinates)."""
        return np.vstack([self.mesial, self.buccal, self.occlusal])


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not (math.isfinite(n) and n > 1e-9):
        raise MeshError("axes_valid", f"{name} has no direction (length {n:.3g})")
    return v / n


def frame_from_axes(
    centre_mm: np.ndarray, mesial: np.ndarray, buccal: np.ndarray, occlusal: np.ndarray
) -> ToothFrame:
    """A frame from given directions: occlusal kept, mesial and buccal made orthogonal to it
    and to each other (Gram-Schmidt in that order); the given handedness is kept."""
    z = _unit(occlusal, "occlusal axis")
    x = _unit(np.asarray(mesial, float) - np.dot(mesial, z) * z, "mesial axis (off the long axis)")
    b = np.asarray(buccal, float)
    y = _unit(b - np.dot(b, z) * z - np.dot(b, x) * x, "buccal axis (off the other two)")
    return ToothFrame(np.asarray(centre_mm, dtype=float), x, y, z)


# ----------------------------------------------------------------------------- the surface


def triangle_corners(vertices_mm: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3, 3) corner coordinates of each face."""
    return np.asarray(vertices_mm, dtype=float)[np.asarray(faces, dtype=np.int64)]


def area_vectors(corners: np.ndarray) -> np.ndarray:
    """(F, 3) half cross products: direction the right-hand normal, length the area (mm^2)."""
    return 0.5 * np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])


def signed_volume_mm3(corners: np.ndarray) -> float:
    """Enclosed volume (mm^3): positive when the faces are wound with outward normals."""
    return float(np.einsum("ij,ij->", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) / 6)


def canonical_order(vertices_mm: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The faces' corners (F, 3, 3) in an order that depends on the geometry only: each face
    turned (cyclically, keeping its winding) to start at its lowest corner, faces sorted."""
    vertices = np.asarray(vertices_mm, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    q = np.round(vertices / SHA_QUANTUM_MM).astype(np.int64)
    order = np.lexsort((q[:, 2], q[:, 1], q[:, 0]))
    step = np.any(np.diff(q[order], axis=0) != 0, axis=1)
    rank_v = np.empty(len(q), dtype=np.int64)
    rank_v[order] = np.concatenate([[0], np.cumsum(step)])
    rank = rank_v[faces]
    start = np.argmin(rank, axis=1)
    roll = (start[:, None] + np.arange(3)[None, :]) % 3
    rows = np.arange(len(rank))[:, None]
    rank, faces = rank[rows, roll], faces[rows, roll]
    sort = np.lexsort((rank[:, 2], rank[:, 1], rank[:, 0]))
    return vertices[faces[sort]]


def geometry_sha256(corners: np.ndarray) -> str:
    """SHA-256 of the canonically ordered corners, rounded to ``SHA_QUANTUM_MM``."""
    q = np.round(corners / SHA_QUANTUM_MM).astype("<i8")
    return hashlib.sha256(q.tobytes()).hexdigest()


def clip_below(corners: np.ndarray, heights_mm: np.ndarray) -> np.ndarray:
    """The parts (T, 3, 3) of the triangles where ``height < 0`` (winding kept).

    ``heights_mm`` (F, 3) is each corner's signed height above the plane. A triangle with
    one corner below becomes one triangle, with two below a quadrilateral (two triangles).
    """
    below = heights_mm < 0.0
    count = below.sum(axis=1)
    parts = [corners[count == 3]]
    for n_below in (1, 2):
        pick = count == n_below
        if not pick.any():
            continue
        c, h, b = corners[pick], heights_mm[pick], below[pick]
        odd = np.argmax(b if n_below == 1 else ~b, axis=1)  # the corner alone on its side
        roll = (odd[:, None] + np.arange(3)[None, :]) % 3
        rows = np.arange(len(c))[:, None]
        c, h = c[rows, roll], h[rows, roll]
        o, p, r = c[:, 0], c[:, 1], c[:, 2]
        tp = (h[:, 0] / (h[:, 0] - h[:, 1]))[:, None]
        tr = (h[:, 0] / (h[:, 0] - h[:, 2]))[:, None]
        op, orr = o + tp * (p - o), o + tr * (r - o)
        if n_below == 1:
            parts.append(np.stack([o, op, orr], axis=1))
        else:
            parts.append(np.stack([op, p, r], axis=1))
            parts.append(np.stack([op, r, orr], axis=1))
    return np.concatenate(parts, axis=0) if parts else np.zeros((0, 3, 3))


def geometry_matrices(quad: SurfaceQuadrature) -> tuple[np.ndarray, np.ndarray]:
    """``(Kn, Ks)`` about the origin, as ``pdl.surface_geometry_matrices`` but from moments
    (fast for 10^5 points): ``G^T n = (n, d x n)`` and ``sum w G^T G`` from ``sum w``,
    ``sum w d`` and ``sum w d d^T``."""
    d, n, w = quad.points_mm, quad.normals, quad.weights_mm2
    gn = np.hstack([n, np.cross(d, n)])
    k_normal = (gn * w[:, None]).T @ gn
    m1 = w @ d
    m2 = (d * w[:, None]).T @ d
    k_total = np.zeros((6, 6))
    k_total[:3, :3] = w.sum() * np.eye(3)
    k_total[:3, 3:] = -skew(m1)
    k_total[3:, :3] = skew(m1)
    k_total[3:, 3:] = np.trace(m2) * np.eye(3) - m2
    k_normal = 0.5 * (k_normal + k_normal.T)
    return k_normal, k_total - k_normal


def triangle_quadrature(corners: np.ndarray) -> SurfaceQuadrature:
    """Three-point quadrature of flat triangles (zero-area ones dropped)."""
    vec = area_vectors(corners)
    area = np.linalg.norm(vec, axis=1)
    keep = area > 0.0
    corners, vec, area = corners[keep], vec[keep], area[keep]
    normals = vec / area[:, None]
    points = np.einsum("qk,fkj->fqj", RULE, corners).reshape(-1, 3)
    return SurfaceQuadrature(
        points, np.repeat(normals, 3, axis=0), np.repeat(area / 3.0, 3, axis=0)
    )


# ----------------------------------------------------------------------------- axes


def estimate_frame(corners: np.ndarray) -> ToothFrame:
    """Axes from the shape alone: the surface's principal axes (area weighted).

    The long axis is the direction of largest spread, crown up: the surface is skewed
    towards the bulky crown, the tail of the distribution is the roots (third moment along
    ``z`` negative). Mesial is the next largest spread (a molar is longer mesiodistally than
    buccolingually), its sign fixed by the third moment only (a guess: say so to the
    caller); buccal completes a right-handed frame.
    """
    quad = triangle_quadrature(corners)
    w = quad.weights_mm2 / quad.weights_mm2.sum()
    centre = w @ quad.points_mm
    d = quad.points_mm - centre
    cov = np.einsum("n,ni,nj->ij", w, d, d)
    _, vectors = np.linalg.eigh(cov)
    z, x = vectors[:, 2], vectors[:, 1]
    if w @ (d @ z) ** 3 > 0.0:
        z = -z
    if w @ (d @ x) ** 3 < 0.0:
        x = -x
    return ToothFrame(centre, x, np.cross(z, x), z)


def fit_occlusal_normal(crown_centres_mm: np.ndarray, towards: np.ndarray) -> np.ndarray:
    """Unit normal of the least-squares plane through three or more crown centres, on the
    side of ``towards`` (the teeth's occlusal direction)."""
    p = np.asarray(crown_centres_mm, dtype=float)
    if p.shape[0] < 3:
        raise MeshError("occlusal_plane", "an occlusal plane needs three or more crown centres")
    _, s, vt = np.linalg.svd(p - p.mean(axis=0))
    if s[1] < 1e-6 * max(s[0], 1e-300):
        raise MeshError("occlusal_plane", "the crown centres lie on a line: no occlusal plane")
    n = vt[2]
    return n if np.dot(n, towards) >= 0.0 else -n


def crown_inclination_deg(frame: ToothFrame, occlusal_normal: np.ndarray) -> float:
    """Buccolingual inclination of the long axis from the occlusal-plane normal (deg):
    the angle in the plane of the normal and the buccal direction, positive crown-buccal,
    negative crown-lingual."""
    n = _unit(occlusal_normal, "occlusal-plane normal")
    b = frame.buccal - np.dot(frame.buccal, n) * n
    b = _unit(b, "buccal axis (along the occlusal-plane normal)")
    return math.degrees(math.atan2(float(frame.occlusal @ b), float(frame.occlusal @ n)))


# ----------------------------------------------------------------------------- the root


@dataclass(frozen=True)
class RootOfMesh:
    """What the film law needs and reports, in the tooth frame (mm, mm^2).

    ``normal_matrix`` and ``shear_matrix`` are ``Kn`` and ``Ks`` about the frame's origin
    (``K = kn Kn + ks Ks``); ``origin_mm`` is that origin in the mesh's coordinates.
    """

    frame: ToothFrame
    origin_mm: np.ndarray
    normal_matrix: np.ndarray
    shear_matrix: np.ndarray
    root_surface_area_mm2: float
    root_length_mm: float
    crown_height_mm: float
    root_faces: int
    cervical_point_mm: np.ndarray
    cervical_normal: np.ndarray


def to_tooth(points_mm: np.ndarray, frame: ToothFrame, origin_mm: np.ndarray) -> np.ndarray:
    """Mesh coordinates to tooth coordinates (mirror included)."""
    return (np.asarray(points_mm, dtype=float) - origin_mm) @ frame.rotation.T


def root_of_mesh(
    corners: np.ndarray,
    frame: ToothFrame,
    *,
    cervical_point_mm: np.ndarray | None = None,
    cervical_normal: np.ndarray | None = None,
    cervical_depth_mm: float | None = None,
) -> RootOfMesh:
    """Clip the closed surface ``corners`` (F, 3, 3, outward winding, mm) at the cervical
    plane and integrate the film law's geometry over what lies apical of it.

    The plane is ``cervical_point_mm`` with normal ``cervical_normal`` (turned to the crown
    side), or perpendicular to the long axis ``cervical_depth_mm`` below the most occlusal
    point (default ``DEFAULT_CROWN_HEIGHT_MM``). ``MeshError('root_below_cervical_line')``
    when nothing lies below it.
    """
    z = frame.occlusal
    flat = corners.reshape(-1, 3)
    heights_z = flat @ z
    top, bottom = float(heights_z.max()), float(heights_z.min())
    if cervical_point_mm is not None:
        n = _unit(cervical_normal if cervical_normal is not None else z, "cervical-plane normal")
        if np.dot(n, z) < 0.0:
            n = -n
        p0 = np.asarray(cervical_point_mm, dtype=float)
    else:
        depth = DEFAULT_CROWN_HEIGHT_MM if cervical_depth_mm is None else float(cervical_depth_mm)
        n = z
        p0 = frame.centre_mm + (top - depth - float(frame.centre_mm @ z)) * z
    heights = (flat @ n - float(p0 @ n)).reshape(-1, 3)
    root = clip_below(corners, heights)
    quad_mesh = triangle_quadrature(root)
    if quad_mesh.weights_mm2.size == 0:
        raise MeshError(
            "root_below_cervical_line",
            "no surface lies apical of the cervical line: lower it (or check the axes)",
        )
    # origin: where the long axis through the crown centre meets the cervical plane
    denom = float(np.dot(z, n))
    origin = frame.centre_mm + (float(np.dot(p0 - frame.centre_mm, n)) / denom) * z
    r = frame.rotation
    quad = SurfaceQuadrature(
        (quad_mesh.points_mm - origin) @ r.T, quad_mesh.normals @ r.T, quad_mesh.weights_mm2
    )
    k_normal, k_shear = geometry_matrices(quad)
    plane_z = float(origin @ z)
    return RootOfMesh(
        frame=frame,
        origin_mm=origin,
        normal_matrix=k_normal,
        shear_matrix=k_shear,
        root_surface_area_mm2=quad.area_mm2,
        root_length_mm=plane_z - bottom,
        crown_height_mm=top - plane_z,
        root_faces=quad_mesh.weights_mm2.size // 3,
        cervical_point_mm=p0,
        cervical_normal=n,
    )


def film_stiffness_and_cr(
    normal_matrix: np.ndarray, shear_matrix: np.ndarray, kn: float, ks: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(K about the CR, CR)`` in the tooth frame for film constants ``kn``, ``ks`` (N/mm^3):
    ``K = kn Kn + ks Ks`` about the origin, the CR by ``pdl.centre_of_resistance``."""
    k = kn * np.asarray(normal_matrix, dtype=float) + ks * np.asarray(shear_matrix, dtype=float)
    cr = centre_of_resistance(k, np.zeros(3))
    return stiffness_about(k, np.zeros(3), cr), cr
