"""Anatomies: a tooth mesh's record (made on the solver pool by ``anatomy_mesh``), stored per
client, and put into the cases that name it (``molar.anatomy_id``).

A case names a stored anatomy by id; before the case reaches a solver worker the service
looks the record up for the calling client (another client's id is a 422 naming the field:
it cannot be used) and fills ``molar.anatomy`` with the record's ``case_anatomy`` (its mesh
SHA-256 and the film law's geometry), so that a plan stores the resolved case and its rerun
needs nothing but the plan.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel, ValidationError

from app import errors
from app.db import anatomies as db_anatomies
from app.db.ids import iso, new_id, utcnow
from app.db.models import Anatomy
from app.errors import ServiceError
from app.schemas.anatomy import AnatomyOptions
from app.schemas.caveats import caveat
from app.services.provenance import canonical_json
from app.settings import Settings
from app.storage import Storage


async def create(
    storage: Storage | None,
    pool: Any,
    settings: Settings,
    client: str,
    *,
    mesh: dict[str, Any],
    options: AnatomyOptions,
    source_format: str,
    field: str,
    store: bool,
) -> str:
    """Compute the record on the solver pool (``anatomy_mesh.anatomy_job``; ``mesh`` is the
    job's mesh part) and, if ``store``, keep it for the client; its canonical JSON text."""
    payload = {
        **mesh,
        "options": options.model_dump(mode="json"),
        "max_mesh_faces": settings.max_mesh_faces,
        "field": field,
    }
    record = await pool.run("anatomy", payload)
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
    return upgraded(row.record_json)


def upgraded(text: str) -> str:
    """A stored record in today's shape: records stored before caveats were ``{code,
    message, field}`` hold sentences, each answered as a ``model_assumption`` caveat."""
    record = json.loads(text)
    old = record.get("caveats", [])
    if not any(isinstance(c, str) for c in old):
        return text
    record["caveats"] = [caveat("model_assumption", c) if isinstance(c, str) else c for c in old]
    return canonical_json(record)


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
