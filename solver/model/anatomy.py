"""A patient's molar from its closed surface mesh: the anatomy record (NumPy only).

Checks what the film law needs (faces with area, wound outward, a plausible size, a root
below the cervical line), picks the axes (given, from an axes file, or estimated from the
shape), clips the root at the cervical plane, integrates the film law over it
(``solver.model.tooth_mesh``) and reports the root's area and length, the centre of
resistance, the 6x6 about it, the crown inclination and what the case needs
(``case_anatomy``: ``solver.model.case.MolarAnatomy``). Reading the file and the
watertightness check are the caller's (trimesh, in the service).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from solver.model import tooth_mesh as tm
from solver.model.tooth_axes import (
    MANDIBULAR_FIRST_MOLARS_FDI,
    fdi_to_universal,
    frame_from_axes_file,
    occlusal_normal_from_axes_file,
)

PLAUSIBLE_LENGTH_MM = (8.0, 40.0)
"""Range of a whole tooth's longest extent (crown and roots), mm."""
DEGENERATE_AREA_RTOL = 1e-12
"""A face whose area is below this times the squared longest extent has no area."""
PREVIEW_POINTS = 600


def check_faces(corners: np.ndarray) -> float:
    """Raise ``MeshError`` for degenerate or inverted faces or an implausible size;
    return the longest extent (mm)."""
    if corners.shape[0] < 4:
        raise tm.MeshError(
            "closed_surface", f"a closed surface needs 4 or more faces, got {len(corners)}"
        )
    flat = corners.reshape(-1, 3)
    if not np.all(np.isfinite(flat)):
        raise tm.MeshError("finite_coordinates", "the mesh has non-finite coordinates")
    span = flat.max(axis=0) - flat.min(axis=0)
    length = float(np.linalg.norm(span))
    lo, hi = PLAUSIBLE_LENGTH_MM
    if not lo <= float(span.max()) <= hi:
        raise tm.MeshError(
            "plausible_size",
            f"the tooth is {float(span.max()):.1f} mm long: a tooth is {lo:g} to {hi:g} mm "
            "(crown and roots); are the units right?",
        )
    area = np.linalg.norm(tm.area_vectors(corners), axis=1)
    flat_faces = np.flatnonzero(area <= DEGENERATE_AREA_RTOL * length**2)
    if flat_faces.size:
        raise tm.MeshError(
            "degenerate_faces",
            f"{flat_faces.size} face(s) have no area (first: face {int(flat_faces[0])})",
        )
    if tm.signed_volume_mm3(corners) <= 0.0:
        raise tm.MeshError(
            "inverted_faces",
            "the faces are wound inwards (the enclosed volume is negative): flip the normals",
        )
    return float(span.max())


def _vec(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float)]


def _matrix(m: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in np.asarray(m, dtype=float)]


def build_record(
    vertices_mm: np.ndarray,
    faces: np.ndarray,
    *,
    tooth_fdi: int,
    kn: float,
    ks: float,
    axes: Mapping[str, Any] | None = None,
    axes_file: Mapping[str, Any] | None = None,
    cervical_point_mm: Any = None,
    cervical_normal: Any = None,
    cervical_depth_mm: float | None = None,
    occlusal_normal: Any = None,
) -> dict[str, Any]:
    """The anatomy record (JSON-ready dict) of a closed tooth mesh in mm.

    ``axes``: ``{"crown_centre_mm", "mesial", "buccal", "occlusal"}`` in mesh coordinates;
    else ``axes_file`` (Open-Full-Jaw shape, ``solver.model.tooth_axes``); else estimated.
    ``occlusal_normal`` (mesh coordinates) for the crown inclination; else fitted through
    the axes file's crown centres; else none (the inclination is then null). ``caveats``:
    ``{code, message, field}`` dicts, ``field`` the option they concern (or None).
    """
    universal = fdi_to_universal(tooth_fdi)
    corners = tm.canonical_order(vertices_mm, faces)
    longest = check_faces(corners)
    caveats: list[dict[str, str | None]] = []

    def note(code: str, field: str | None, message: str) -> None:
        caveats.append({"code": code, "message": message, "field": field})

    if int(tooth_fdi) not in MANDIBULAR_FIRST_MOLARS_FDI:
        note(
            "tooth_not_modelled",
            "tooth",
            f"tooth {tooth_fdi} is not a mandibular first molar (36, 46): the case's loop, "
            "bracket and anchorage are the model's mandibular first molar's",
        )
    if axes is not None:
        frame = tm.frame_from_axes(
            axes["crown_centre_mm"], axes["mesial"], axes["buccal"], axes["occlusal"]
        )
        source = "given"
    elif axes_file is not None:
        frame = frame_from_axes_file(axes_file, universal)
        source = "axes_file"
    else:
        frame = tm.estimate_frame(corners)
        source = "estimated"
        note(
            "axes_estimated",
            "axes",
            "axes estimated from the shape: the long axis is the surface's principal axis of "
            "largest spread, crown up by the skew towards the bulky crown; mesial is the next "
            "principal axis with its sign a guess (mesial/distal and buccal/lingual cannot be "
            "told apart from the shape): give the axes for a trustworthy frame",
        )
    if frame.mirrored:
        note(
            "tooth_mirrored",
            None,
            "mesial x buccal points apically in the mesh's coordinates (this side of the "
            "arch): the tooth is mirrored into the model's right-handed frame",
        )
    if cervical_point_mm is None and cervical_depth_mm is None:
        note(
            "cervical_line_assumed",
            "cervical",
            f"no cervical line given: taken {tm.DEFAULT_CROWN_HEIGHT_MM:g} mm below the most "
            "occlusal point, perpendicular to the long axis",
        )
    root = tm.root_of_mesh(
        corners,
        frame,
        cervical_point_mm=cervical_point_mm,
        cervical_normal=cervical_normal,
        cervical_depth_mm=cervical_depth_mm,
    )
    k_cr, cr_tooth = tm.film_stiffness_and_cr(root.normal_matrix, root.shear_matrix, kn, ks)
    cr_mesh = root.origin_mm + frame.rotation.T @ cr_tooth
    inclination = None
    normal_source = None
    if occlusal_normal is not None:
        n_occ, normal_source = np.asarray(occlusal_normal, dtype=float), "given"
    elif axes_file is not None and len(axes_file) >= 3:
        n_occ = occlusal_normal_from_axes_file(axes_file, frame.occlusal)
        normal_source = "fitted_to_axes_file_crown_centres"
    else:
        n_occ = None
        note(
            "inclination_not_reported",
            "occlusal_normal",
            "no occlusal plane (give occlusal_normal or an axes file of the whole jaw): "
            "crown inclination not reported",
        )
    if n_occ is not None:
        inclination = tm.crown_inclination_deg(frame, n_occ)
    preview = _preview(corners, frame, root.origin_mm)
    sha = tm.geometry_sha256(corners)
    return {
        "tooth": {"fdi": int(tooth_fdi), "universal": universal},
        "mesh_sha256": sha,
        "faces": int(len(corners)),
        "longest_extent_mm": longest,
        "volume_mm3": tm.signed_volume_mm3(corners),
        "root_faces": root.root_faces,
        "root_surface_area_mm2": root.root_surface_area_mm2,
        "root_length_mm": root.root_length_mm,
        "crown_height_mm": root.crown_height_mm,
        "axes": {
            "source": source,
            "crown_centre_mm": _vec(frame.centre_mm),
            "mesial": _vec(frame.mesial),
            "buccal": _vec(frame.buccal),
            "occlusal": _vec(frame.occlusal),
            "mirrored": frame.mirrored,
        },
        "cervical_plane": {
            "point_mm": _vec(root.cervical_point_mm),
            "normal": _vec(root.cervical_normal),
            "axis_point_mm": _vec(root.origin_mm),
        },
        "film_normal_stiffness_N_per_mm3": kn,
        "film_shear_stiffness_N_per_mm3": ks,
        "centre_of_resistance_mm": _vec(cr_mesh),
        "centre_of_resistance_tooth_mm": _vec(cr_tooth),
        "cr_depth_below_cervical_line_mm": float(-cr_tooth[2]),
        "stiffness_about_cr": _matrix(k_cr),
        "mesial_translational_stiffness_N_per_mm": float(k_cr[0, 0]),
        "crown_inclination_deg": None if inclination is None else float(inclination),
        "occlusal_normal": None if n_occ is None else _vec(n_occ / np.linalg.norm(n_occ)),
        "occlusal_normal_source": normal_source,
        "case_anatomy": {
            "mesh_sha256": sha,
            "normal_matrix": _matrix(root.normal_matrix),
            "shear_matrix": _matrix(root.shear_matrix),
        },
        "preview_tooth_mm": preview,
        "caveats": caveats,
    }


def _preview(corners: np.ndarray, frame: tm.ToothFrame, origin: np.ndarray) -> list[list[float]]:
    """Up to ``PREVIEW_POINTS`` face centroids in the tooth frame (mm, 0.01 mm), for a
    three-view figure (deterministic: evenly spaced in the canonical face order)."""
    step = max(1, math.ceil(len(corners) / PREVIEW_POINTS))
    centroids = corners[::step].mean(axis=1)
    local = tm.to_tooth(centroids, frame, origin)
    return [[round(float(v), 2) for v in p] for p in local]
