"""A tooth mesh read and checked (trimesh) and its anatomy record made: the solver-pool job
of POST /v1/anatomy (no database here)."""

from __future__ import annotations

import base64
import io
from typing import Any

import numpy as np

from app import errors
from app.errors import ServiceError
from app.schemas.anatomy import UNITS_MM, AnatomyOptions
from app.schemas.caveats import caveat

FORMATS = ("stl", "ply", "obj")
RULE_FIELDS = {
    "plausible_size": "units",
    "tooth_number": "tooth",
    "axes_valid": "axes",
    "tooth_in_axes_file": "axes_file",
    "axes_file_shape": "axes_file",
    "occlusal_plane": "axes_file",
    "root_below_cervical_line": "cervical",
}
"""Where a rule broken by the tooth (not by the mesh itself) points in the request."""


def _mesh_error(field: str, rule: str, message: str) -> ServiceError:
    return errors.field_error(field, rule, message, code="invalid_mesh")


def sniff_format(filename: str | None, data: bytes) -> str:
    """stl, ply or obj from the file name's extension, else from the first bytes."""
    ext = (filename or "").rsplit(".", 1)[-1].lower() if filename and "." in filename else ""
    if ext in FORMATS:
        return ext
    head = data[:512].lstrip()
    if head.startswith(b"ply"):
        return "ply"
    if head.startswith(b"v ") or b"\nv " in head or head.startswith(b"#"):
        return "obj"
    return "stl"


def load_mesh(data: bytes, file_format: str, field: str = "file") -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a mesh file (coincident vertices merged, nothing else changed);
    422 ``mesh_readable`` when trimesh cannot read one triangle mesh from it."""
    import trimesh

    try:
        mesh = trimesh.load(
            io.BytesIO(data), file_type=file_format, force="mesh", process=True, validate=False
        )
    except Exception as exc:  # noqa: BLE001 - any reader failure is the file's fault
        raise _mesh_error(
            field, "mesh_readable", f"not a readable {file_format.upper()} mesh: {exc}"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise _mesh_error(field, "mesh_readable", f"no triangles in the {file_format} file")
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)


def check_closed(vertices: np.ndarray, faces: np.ndarray, field: str) -> None:
    """422 unless every edge is shared by exactly two faces wound consistently."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False, validate=False)
    if not mesh.is_watertight:
        raise _mesh_error(
            field,
            "watertight",
            "the surface is not closed (watertight): some edges belong to one face only or "
            "to more than two; export the whole tooth, crown and roots, as one closed surface",
        )
    if not mesh.is_winding_consistent:
        raise _mesh_error(
            field,
            "inverted_faces",
            "some faces are wound against their neighbours (inverted normals)",
        )


def make_record(
    vertices: np.ndarray,
    faces: np.ndarray,
    options: AnatomyOptions,
    max_faces: int,
    field: str,
) -> dict[str, Any]:
    """Check the mesh and compute its anatomy record (no id or time yet)."""
    from solver.api import MeshError, build_anatomy_record, film_constants, universal_to_fdi

    if len(faces) > max_faces:
        raise _mesh_error(
            field,
            "max_mesh_faces",
            f"the mesh has {len(faces)} faces, more than LOOPBEND_MAX_MESH_FACES "
            f"({max_faces}); decimate it",
        )
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise _mesh_error(field, "triangles", "faces must be triangles (three vertex indices)")
    vertices = np.asarray(vertices, dtype=float)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise _mesh_error(field, "three_numbers", "vertices must be three numbers each")
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise _mesh_error(field, "vertex_index", "a face names a vertex the mesh does not have")
    try:
        fdi = options.tooth if options.numbering == "fdi" else universal_to_fdi(options.tooth)
        scale = UNITS_MM[options.units]
        vertices_mm = vertices * scale
        if not np.all(np.isfinite(vertices_mm)):
            raise _mesh_error(field, "finite_coordinates", "the mesh has non-finite coordinates")
        check_closed(vertices_mm, faces, field)
        kn, ks = film_constants(options.pdl)
        cervical = options.cervical

        def mm(v: Any) -> Any:
            return None if v is None else np.asarray(v, dtype=float) * scale

        axes = None
        if options.axes is not None:
            a = options.axes
            axes = {
                "crown_centre_mm": mm(a.crown_centre_mm),
                "mesial": a.mesial,
                "buccal": a.buccal,
                "occlusal": a.occlusal,
            }
        axes_file = None
        if options.axes_file is not None:
            try:
                axes_file = {
                    k: {p: mm(v[p]) if isinstance(v, dict) and p in v else None for p in "cxyz"}
                    for k, v in options.axes_file.items()
                }
            except (TypeError, ValueError, OverflowError):
                raise _mesh_error(
                    "axes_file",
                    "axes_file_shape",
                    "each entry needs c, x, y and z: three numbers each (mm)",
                ) from None
        record = build_anatomy_record(
            vertices_mm,
            faces,
            tooth_fdi=fdi,
            kn=kn,
            ks=ks,
            axes=axes,
            axes_file=axes_file,
            cervical_point_mm=mm(cervical.point_mm) if cervical else None,
            cervical_normal=cervical.normal if cervical else None,
            cervical_depth_mm=cervical.depth_below_cusp_mm if cervical else None,
            occlusal_normal=options.occlusal_normal,
        )
    except MeshError as exc:
        raise _mesh_error(RULE_FIELDS.get(exc.rule, field), exc.rule, str(exc)) from None
    record["caveats"] = [caveat(c["code"], c["message"], c["field"]) for c in record["caveats"]]
    return record


def as_arrays(vertices: Any, faces: Any) -> tuple[np.ndarray, np.ndarray]:
    """A JSON mesh's vertices and faces as arrays; 422 for rows that are not three numbers."""
    try:
        vertices = np.asarray(vertices, dtype=float)
        faces = np.asarray(faces, dtype=np.int64)
    except (TypeError, ValueError, OverflowError):
        raise _mesh_error(
            "mesh", "three_numbers", "every vertex and face must have three entries"
        ) from None
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise _mesh_error("mesh", "three_numbers", "every vertex and face must have three entries")
    return vertices, faces


def anatomy_job(payload: dict) -> dict:
    """Worker job: ``options``, ``max_mesh_faces``, ``field`` and the mesh (``data_b64`` and
    ``format`` of a file, or JSON ``vertices`` and ``faces``) in; the record (no id) out."""
    options = AnatomyOptions.model_validate(payload["options"])
    field = payload["field"]
    if "data_b64" in payload:
        data = base64.b64decode(payload["data_b64"])
        vertices, faces = load_mesh(data, payload["format"], field)
    else:
        vertices, faces = as_arrays(payload["vertices"], payload["faces"])
    return make_record(vertices, faces, options, payload["max_mesh_faces"], field)
