"""Partial cases: a scenario or sweep row changes some fields of a base case.

``CaseOverride`` is generated from ``solver.model.case.Case``: the same nested fields with the same
per-field rules (ranges, types, units in the names), every one optional and absent by
default, ``steps`` left out (scenarios share the base case's step count). A field's own
rule is checked when the override is read; the cross-field rules (the wire fits the slot,
the loop lies in the span, ...) when it is merged into its base case (:func:`apply`).
"""

from __future__ import annotations

from typing import Annotated, Any, Union

from pydantic import BaseModel, ConfigDict, Field, create_model

from solver.model.case import Case

EXCLUDED = frozenset({"steps"})
"""Case fields an override may not change."""


class _Partial(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)


def _partial(model: type[BaseModel], name: str, skip: frozenset[str] = frozenset()) -> type:
    fields: dict[str, Any] = {}
    for field_name, info in model.model_fields.items():
        if field_name in skip:
            continue
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            sub = _partial(ann, f"{ann.__name__}Override")
            fields[field_name] = (sub | None, Field(None, description=info.description))
        else:
            typed = Annotated[(ann, *info.metadata)] if info.metadata else ann
            fields[field_name] = (
                Union[typed, None],  # noqa: UP007 - built at run time
                Field(None, description=info.description),
            )
    doc = f"Partial {model.__name__}: only the fields given change the base case."
    return create_model(name, __base__=_Partial, __doc__=doc, **fields)


CaseOverride = _partial(Case, "CaseOverride", EXCLUDED)
"""A partial case (every field optional, ``steps`` excluded)."""


def merge(base: dict, override: dict) -> dict:
    """``base`` with the nested ``override`` merged in (dicts merged key by key)."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def apply(base: Case, override: BaseModel | dict) -> Case:
    """``base`` changed by ``override`` (its given fields), validated as a whole case.

    Raises ``pydantic.ValidationError`` when the result breaks a rule of the case.
    """
    data = (
        override.model_dump(mode="json", exclude_none=True)
        if isinstance(override, BaseModel)
        else override
    )
    return Case.model_validate(merge(base.model_dump(mode="json"), data))
