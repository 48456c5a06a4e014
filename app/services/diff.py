"""The difference between a stored answer and a recomputed one, leaf by leaf.

Numbers count as equal within ``REL_TOL`` relative (plus ``ABS_TOL``): CasADi's compiled
and interpreted evaluations of the same rollout can differ in the last bits, which is not
a change of the model. Fields that measure wall-clock time (``timing_ms``, ``wall_ms``,
any name with ``timing``, ``wall``, ``elapsed`` or ``duration``) are not compared, nor are the
provenance stamps (``model_version``, ``model_fingerprint``, ``case_sha256``: the rerun
reports them beside the answers, and they change whenever the model's files or the case
schema's defaults do, even when no number moves). A leaf the rerun has and the stored
answer lacks (a field added to the answer since) is reported with ``"added": true`` and does
not make the answers differ.
"""

from __future__ import annotations

import math
import re
from typing import Any

REL_TOL = 1e-9
ABS_TOL = 1e-12
VOLATILE = re.compile(r"(^|_)(timing|wall|elapsed|duration)(_|$)")
MAX_REPORTED = 200
PROVENANCE = frozenset({"model_version", "model_fingerprint", "case_sha256"})
"""Fields that say what computed an answer, not what it is."""


def is_volatile(key: str) -> bool:
    """True for a field that measures time rather than the answer."""
    return bool(VOLATILE.search(key))


def differences(stored: Any, fresh: Any, path: str = "") -> list[dict[str, Any]]:
    """Leaves that differ, as ``{"path", "stored", "rerun"}`` (and ``abs_change`` for
    numbers); a missing side is null. At most ``MAX_REPORTED`` entries."""
    found: list[dict[str, Any]] = []
    _walk(stored, fresh, path, found)
    return found[:MAX_REPORTED]


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _walk(a: Any, b: Any, path: str, found: list[dict[str, Any]]) -> None:
    if len(found) > MAX_REPORTED:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if is_volatile(key) or key in PROVENANCE:
                continue
            where = f"{path}.{key}" if path else key
            if key not in a:
                found.append({"path": where, "stored": None, "rerun": b[key], "added": True})
                continue
            _walk(a.get(key), b.get(key), where, found)
        return
    if isinstance(a, list) and isinstance(b, list):
        for i in range(max(len(a), len(b))):
            _walk(a[i] if i < len(a) else None, b[i] if i < len(b) else None, f"{path}[{i}]", found)
        return
    if _number(a) and _number(b):
        if not math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            found.append({"path": path, "stored": a, "rerun": b, "abs_change": abs(b - a)})
        return
    if a != b:
        found.append({"path": path, "stored": a, "rerun": b})


def changed(found: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The entries of :func:`differences` that change the answer (not the added fields)."""
    return [d for d in found if not d.get("added")]


def strip_volatile(value: Any) -> Any:
    """``value`` without its wall-clock fields (to compare two answers as a whole)."""
    if isinstance(value, dict):
        return {k: strip_volatile(v) for k, v in value.items() if not is_volatile(k)}
    if isinstance(value, list):
        return [strip_volatile(v) for v in value]
    return value
