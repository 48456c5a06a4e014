"""/v1/anatomy: a patient's tooth mesh in, its anatomy record (root, CR, 6x6 PDL) out."""

from __future__ import annotations

import base64
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from pydantic import ValidationError

from app import errors
from app.deps import ClientDep, PoolDep, SettingsDep
from app.errors import SOLVER_RESPONSES, ErrorResponse, rule_error
from app.schemas.anatomy import ANATOMY_EXAMPLES, AnatomyOptions, AnatomyRecord, AnatomyRequest
from app.services import anatomy, anatomy_mesh
from app.services.records import json_response

router = APIRouter(prefix="/v1", tags=["anatomy"])

REQUEST_BODY = {
    "required": True,
    "content": {
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["file", "options"],
                "properties": {
                    "file": {
                        "type": "string",
                        "format": "binary",
                        "description": "The mesh: binary or ASCII STL, PLY or OBJ (by the "
                        "file name's extension, else by its first bytes).",
                    },
                    "options": {
                        "type": "string",
                        "description": "The JSON body's fields but `mesh`, as JSON text, "
                        'e.g. {"tooth": 36, "units": "mm"}.',
                    },
                },
            }
        },
        "application/json": {
            "schema": anatomy.inline_schema(AnatomyRequest),
            "examples": ANATOMY_EXAMPLES,
        },
    },
}
RESPONSES: dict[int | str, dict[str, Any]] = {
    **SOLVER_RESPONSES,
    413: {"model": ErrorResponse, "description": "Body over LOOPBEND_MAX_MESH_BYTES."},
    422: {
        "model": ErrorResponse,
        "description": "A bad mesh (invalid_mesh: not watertight, degenerate or inverted "
        "faces, implausible size for its units, over LOOPBEND_MAX_MESH_FACES faces, no root "
        "below the cervical line) or bad options, naming the field and the rule.",
    },
}


async def _json_body(request: Request) -> AnatomyRequest:
    try:
        raw = await request.json()
    except ValueError as exc:
        raise errors.field_error("body", "json", f"not JSON: {exc}") from None
    try:
        return AnatomyRequest.model_validate(raw)
    except ValidationError as exc:
        raise anatomy._invalid(exc, None) from None


@router.post(
    "/anatomy",
    status_code=201,
    response_model=AnatomyRecord,
    responses=RESPONSES,
    openapi_extra={"requestBody": REQUEST_BODY},
    summary="The patient's own molar from its segmented mesh",
    description=(
        "A closed tooth surface (crown and roots in one piece: multipart `file` of binary or "
        "ASCII STL, PLY or OBJ with an `options` part, or JSON `mesh` vertices and faces), "
        "its `units`, its tooth number (FDI or Universal), optionally its axes (or planning "
        "software's axes file, Open-Full-Jaw teeth_axes_*.json shape) and the cervical line "
        "(a plane, or a depth below the cusp tip). Answers the anatomy record: root surface "
        "area and length below the cervical line, the centre of resistance, the 6x6 PDL "
        "stiffness about it (the film law integrated over the root's triangles), the axes "
        "used, the crown inclination, and `case_anatomy` for a case's molar. Stored for this "
        "client (another client's id is 404) unless `store=false`; a case uses it as "
        "`molar.anatomy_id`. Its own body limit LOOPBEND_MAX_MESH_BYTES."
    ),
)
async def post_anatomy(
    request: Request,
    pool: PoolDep,
    settings: SettingsDep,
    client: ClientDep,
    store: Annotated[bool, Query(description="Keep the record (false: answer only).")] = True,
) -> Response:
    content_type = request.headers.get("content-type", "")
    if content_type.startswith("multipart/form-data"):
        form = await request.form(max_files=1, max_fields=4, max_part_size=settings.max_mesh_bytes)
        upload = form.get("file")
        if upload is None or isinstance(upload, str):
            raise errors.field_error("file", "missing", "the mesh file part is required")
        data = await upload.read()
        options_text = form.get("options")
        options = anatomy.options_from_form(options_text if isinstance(options_text, str) else None)
        fmt = anatomy_mesh.sniff_format(upload.filename, data)
        mesh = {"data_b64": base64.b64encode(data).decode("ascii"), "format": fmt}
        field = "file"
    elif content_type.startswith("application/json"):
        body = await _json_body(request)
        options = AnatomyOptions.model_validate(body.model_dump(exclude={"mesh"}))
        mesh = {"vertices": body.mesh.vertices, "faces": body.mesh.faces}
        fmt, field = "json", "mesh"
    else:
        raise rule_error(
            415,
            "unsupported_media_type",
            "body",
            "media_type",
            "multipart or JSON",
            summary="send multipart/form-data (file and options) or application/json",
        )
    storage = getattr(request.app.state, "storage", None) if store else None
    text = await anatomy.create(
        storage,
        pool,
        settings,
        client,
        mesh=mesh,
        options=options,
        source_format=fmt,
        field=field,
        store=store,
    )
    record_id = anatomy.record_id(text)
    headers = {"Location": f"/v1/anatomy/{record_id}"} if record_id else None
    return json_response(text, 201 if store else 200, headers)


@router.get(
    "/anatomy/{anatomy_id}",
    response_model=AnatomyRecord,
    responses={404: {"model": ErrorResponse, "description": "Not this client's anatomy."}},
    summary="One stored anatomy",
    description="The anatomy record exactly as stored; another client's id is 404.",
)
async def get_anatomy(anatomy_id: str, request: Request, client: ClientDep) -> Response:
    from app.deps import get_storage

    storage = get_storage(request, request.app.state.settings)
    return json_response(await anatomy.read(storage, client, anatomy_id))
