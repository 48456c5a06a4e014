"""Either/or bodies a generated client can tell apart: a ``kind`` string in every variant.

The published schema requires ``kind`` in each variant and carries an OpenAPI
``discriminator`` on it, so a client generated from ``openapi.json`` picks the variant by
``kind`` (and fails loudly when it is missing) instead of guessing from optional fields.
The server still accepts a body without ``kind``: it is then told by the keys given, as
before, so every body valid before ``kind`` existed stays valid.
"""

from __future__ import annotations

import functools
import operator
from collections.abc import Callable, Mapping
from typing import Annotated, Any

from pydantic import Discriminator, Tag


def require_kind(schema: dict[str, Any]) -> None:
    """``json_schema_extra`` of a variant: ``kind`` first in ``required`` (it has a default
    in Python only so that bodies without it are still told by their keys)."""
    required = schema.setdefault("required", [])
    if "kind" not in required:
        required.insert(0, "kind")


def form_by_keys(tags: Mapping[str, type]) -> Callable[[dict], str | None]:
    """The key rule of a choice: a body without ``kind`` is the variant whose fields its keys
    name (the first variant when they name none), or None when they name fields of more
    than one variant. Answers the variant's class name (its tag)."""
    fields = {model: set(model.model_fields) - {"kind"} for model in tags.values()}
    first = next(iter(tags.values()))

    def keys_of(value: dict) -> str | None:
        keys = set(value) - {"kind"}
        named = [model for model, own in fields.items() if keys & own]
        if len(named) > 1:
            return None
        return (named[0] if named else first).__name__

    return keys_of


def choice_by_kind(
    tags: Mapping[str, type],
    error_type: str,
    error_message: str,
) -> Discriminator:
    """The discriminator of a choice: ``kind`` when given, else :func:`form_by_keys`.

    ``tags`` maps each ``kind`` value to its model; a body whose keys mix variants is one
    ``error_type`` error. The tags are the class names, so error locations drop them
    (``app.errors``).
    """
    keys_of = form_by_keys(tags)
    by_kind = {kind: model.__name__ for kind, model in tags.items()}
    by_class = {model: model.__name__ for model in tags.values()}

    def tell(value: object) -> str | None:
        if isinstance(value, dict):
            kind = value.get("kind")
            if kind is not None:
                # an unknown kind falls to the key rule: that variant's Literal names the
                # values allowed
                tag = by_kind.get(kind) if isinstance(kind, str) else None
                if tag is not None:
                    return tag
            return keys_of(value)
        return by_class.get(type(value))

    return Discriminator(tell, custom_error_type=error_type, custom_error_message=error_message)


def choice(tags: Mapping[str, type], error_type: str, error_message: str) -> Any:
    """The type of a choice: the union of the variants of ``tags`` (each tagged by its class
    name, in the order of ``tags``), told by :func:`choice_by_kind` and published as
    :class:`KindSchema`."""
    variants = [Annotated[model, Tag(model.__name__)] for model in tags.values()]
    return Annotated[
        functools.reduce(operator.or_, variants),
        choice_by_kind(tags, error_type, error_message),
        KindSchema(tags),
    ]


class KindSchema:
    """JSON Schema of a choice: ``oneOf`` the variants with a ``discriminator`` on ``kind``."""

    def __init__(self, tags: Mapping[str, type]) -> None:
        self.tags = dict(tags)

    def __get_pydantic_json_schema__(self, core_schema: Any, handler: Any) -> dict[str, Any]:
        schema = handler(core_schema)
        variants = schema.pop("anyOf", None) or schema.pop("oneOf", None) or []
        schema["oneOf"] = variants
        # the variants come in the order of ``tags``; their refs are remapped later
        mapping = {
            kind: variant["$ref"]
            for kind, variant in zip(self.tags, variants, strict=True)
            if "$ref" in variant
        }
        schema["discriminator"] = {"propertyName": "kind", "mapping": mapping}
        return schema
