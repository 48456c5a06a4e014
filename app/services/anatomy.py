"""Anatomies: read and check a tooth mesh (trimesh), make its record, store it per client,
and put a stored anatomy into the cases that name it (``molar.anatomy_id``).

A case names a stored anatomy by id; before the case reaches a solver worker the service
looks the record up for the calling client (another client's id is a 422 naming the field:
it cannot be used) and fills ``molar.anatomy`` with the record's ``case_anatomy`` (its mesh
SHA-256 and the film law's geometry), so that a plan stores the resolved case and its rerun
needs nothing but the plan.
"""

from __future__ import annotations

import io
import json
from typing import Any

import anyio
import numpy as np
from pydantic import BaseModel, ValidationError

from app import errors
from app.anatomy_schemas import UNITS_MM, AnatomyOptions
from app.db import anatomies as db_anatomies
from app.db.ids import iso, new_id, utcnow
from app.db.models import Anatomy
from app.errors import ServiceError
from app.services.provenance import canonical_json
from app.settings import Settings
from app.storage import Storage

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
    settings: Settings,
    field: str,
) -> dict[str, Any]:
    """Check the mesh and compute its anatomy record (no id or time yet)."""
    from solver.model import anatomy
    from solver.model.inputs import film_constants
    from solver.model.tooth_axes import universal_to_fdi
    from solver.model.tooth_mesh import MeshError

    if len(faces) > settings.max_mesh_faces:
        raise _mesh_error(
            field,
            "max_mesh_faces",
            f"the mesh has {len(faces)} faces, more than LOOPBEND_MAX_MESH_FACES "
            f"({settings.max_mesh_faces}); decimate it",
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
            axes_file = {
                k: {p: mm(v[p]) if isinstance(v, dict) and p in v else None for p in "cxyz"}
                for k, v in options.axes_file.items()
            }
        return anatomy.build_record(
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


async def create(
    storage: Storage | None,
    settings: Settings,
    client: str,
    *,
    vertices: np.ndarray,
    faces: np.ndarray,
    options: AnatomyOptions,
    source_format: str,
    field: str,
    store: bool,
) -> str:
    """Compute (in a thread) and, if ``store``, keep the record; its canonical JSON text."""
    record = await anyio.to_thread.run_sync(make_record, vertices, faces, options, settings, field)
    now = utcnow()
    record = {
        **record,
        "id": new_id("an") if store else None,
        "created_at": iso(now),
        "units": options.units,
        "source_format": source_format,
    }
    text = canonical_json(record)
    if store:
        if storage is None:
            raise ServiceError(503, "unavailable", "the database is not open")
        row = Anatomy(
            id=record["id"],
            client=client,
            tooth_fdi=record["tooth"]["fdi"],
            mesh_sha256=record["mesh_sha256"],
            record_json=text,
            created_at=now,
        )
        await storage.call(db_anatomies.insert, row)
    return text


async def read(storage: Storage, client: str, anatomy_id: str) -> str:
    """The client's anatomy record as JSON text; 404 for another client's or none."""
    row = await storage.call(db_anatomies.get, client, anatomy_id)
    if row is None:
        raise errors.not_found("anatomy", anatomy_id)
    return row.record_json


def options_from_form(text: str | None) -> AnatomyOptions:
    """The multipart ``options`` part (JSON text) as AnatomyOptions; 422 naming its fields."""
    try:
        raw = json.loads(text) if text else None
    except json.JSONDecodeError as exc:
        raise errors.field_error("options", "json", f"not JSON: {exc}") from None
    if raw is None:
        raise errors.field_error("options", "missing", "the options part is required")
    try:
        return AnatomyOptions.model_validate(raw)
    except ValidationError as exc:
        raise _invalid(exc, "options") from None


def _invalid(exc: ValidationError, prefix: str | None) -> ServiceError:
    errs = [
        {**e, "loc": ((prefix,) if prefix else ()) + tuple(e.get("loc", ()))} for e in exc.errors()
    ]
    details = errors.validation_details(errs)
    summary = "; ".join(f"{d['field']}: {d['message']}" for d in details)
    return ServiceError(422, "validation_error", summary, details)


# ----------------------------------------------------------------------------- cases


def _anatomy_ids(node: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], dict]]:
    """Every dict in ``node`` with a non-null ``anatomy_id`` (a molar), with its path."""
    found = []
    if isinstance(node, dict):
        if isinstance(node.get("anatomy_id"), str):
            found.append((path, node))
        for key, value in node.items():
            if isinstance(value, dict | list):
                found.extend(_anatomy_ids(value, (*path, str(key))))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            found.extend(_anatomy_ids(value, (*path, str(i))))
    return found


async def resolve(
    model: BaseModel, storage: Storage | None, client: str, prefix: str | None = None
) -> BaseModel:
    """``model`` with every ``molar.anatomy_id`` replaced by the client's stored anatomy
    (``molar.anatomy`` filled in); unchanged if it names none. 422 ``anatomy_exists`` with
    the field when the client has no anatomy of that id."""
    data = model.model_dump(mode="json")
    molars = _anatomy_ids(data)
    if not molars:
        return model
    if storage is None:
        raise ServiceError(503, "unavailable", "the database is not open")
    cache: dict[str, dict] = {}
    for path, molar in molars:
        ident = molar["anatomy_id"]
        if ident not in cache:
            row = await storage.call(db_anatomies.get, client, ident)
            if row is None:
                field = ".".join(((prefix,) if prefix else ()) + path + ("anatomy_id",))
                raise errors.field_error(
                    field, "anatomy_exists", f"this client has no anatomy {ident!r}"
                )
            cache[ident] = json.loads(row.record_json)["case_anatomy"]
        molar["anatomy"] = cache[ident]
    try:
        return type(model).model_validate(data)
    except ValidationError as exc:
        raise _invalid(exc, prefix) from None


def as_arrays(mesh: Any) -> tuple[np.ndarray, np.ndarray]:
    """A JSON ``mesh`` (MeshData) as arrays; 422 for rows that are not three numbers."""
    try:
        vertices = np.asarray(mesh.vertices, dtype=float)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except (TypeError, ValueError):
        raise _mesh_error(
            "mesh", "three_numbers", "every vertex and face must have three entries"
        ) from None
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise _mesh_error("mesh", "three_numbers", "every vertex and face must have three entries")
    return vertices, faces


def record_id(text: str) -> str | None:
    """The id of a record's JSON text (None when not stored)."""
    return json.loads(text).get("id")


def inline_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``model``'s JSON schema with its ``$defs`` written in place (for a request body the
    route documents by hand)."""
    schema = model.model_json_schema()
    defs = schema.pop("$defs", {})

    def expand(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref", "")
            if ref.startswith("#/$defs/"):
                return expand(
                    {**defs[ref.split("/")[-1]], **{k: v for k, v in node.items() if k != "$ref"}}
                )
            return {k: expand(v) for k, v in node.items()}
        if isinstance(node, list):
            return [expand(v) for v in node]
        return node

    return expand(schema)
