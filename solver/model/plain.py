"""Result records that turn into plain dicts (JSON-able) field by field."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any


class PlainDict:
    """Mixin for a dataclass whose JSON form is its fields: :meth:`as_dict`."""

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-able): every field, nested dataclasses as dicts."""
        return asdict(self)
