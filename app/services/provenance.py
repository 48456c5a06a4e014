"""What an answer was computed by and from: model fingerprint, case hash, canonical JSON.

``model_fingerprint()`` is the SHA-256 of every source file of the ``solver`` package
(Python, C and JSON data, by relative path, in order), the paper's default case as
canonical JSON (the constants every request starts from) and the versions of the
numerical libraries that compute the numbers (CasADi, NumPy, SciPy). ``model_version()``
is the package version with the first 12 hex digits of it, e.g. ``0.1.0+3f2a9c1b2d4e``:
any edit of the solver, its defaults or its libraries changes it. ``case_sha256(case)``
is the SHA-256 of the case as canonical JSON, every default filled in.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from importlib import metadata
from typing import Any

from app import __version__

FINGERPRINT_LIBRARIES = ("casadi", "numpy", "scipy")


def canonical_json(value: Any) -> str:
    """JSON with sorted keys, no spaces, UTF-8 text, no NaN: one text per value."""
    return json.dumps(
        value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )


def compact_json(value: Any) -> str:
    """JSON without spaces that keeps the key order: how requests are stored, because
    order can mean something there (a sweep's ``vary`` order sets its columns and rows)."""
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def sha256_hex(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@lru_cache(maxsize=1)
def model_fingerprint() -> str:
    """SHA-256 (hex) of the solver's source, its default case and its numerical libraries."""
    from solver.api import Case, source_files, source_root

    digest = hashlib.sha256()
    for name, data in source_files(source_root()):
        digest.update(name.encode() + b"\0")
        digest.update(data + b"\0")
    digest.update(canonical_json(Case().model_dump(mode="json")).encode() + b"\0")
    for name in FINGERPRINT_LIBRARIES:
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            version = "absent"
        digest.update(f"{name}=={version}\0".encode())
    return digest.hexdigest()


def model_version() -> str:
    """The package version and the short model fingerprint, e.g. ``0.1.0+3f2a9c1b2d4e``."""
    return f"{__version__}+{model_fingerprint()[:12]}"


def case_sha256(case: Any) -> str:
    """SHA-256 (hex) of a case (a model or its JSON dict) as canonical JSON."""
    data = case.model_dump(mode="json") if hasattr(case, "model_dump") else case
    return sha256_hex(canonical_json(data))


def stamp(case: Any) -> dict[str, str]:
    """The provenance fields every simulate and optimise answer carries."""
    return {"model_version": model_version(), "case_sha256": case_sha256(case)}


class Stamped:
    """A solver result with the provenance fields added, for ``from_attributes`` validation
    of a response model (attributes not set here are read from the result)."""

    def __init__(self, record: Any, fields: dict[str, str]) -> None:
        self._record = record
        self.__dict__.update(fields)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._record, name)
