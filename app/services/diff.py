"""The difference between a stored answer and a recomputed one, leaf by leaf.

Numbers count as equal within ``REL_TOL`` relative (plus ``ABS_TOL``): CasADi's compiled
and interpreted evaluations of the same rollout can differ in the last bits, which is not
a change of the model. Fields that measure wall-clock time (``timing_ms``, ``wall_ms``,
any name with ``timing``, ``wall``, ``elapsed`` or ``duration``) are not compared.
"""

from __future__ import annotations

import math
import re
from typing import Any

REL_TOL = 1e-9
ABS_TOL = 1e-12
VOLATILE = re.compile(r"(^|_)(timing|wall|elapsed|duration)(_|$)")
MAX_REPORTED = 200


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
            if is_volatile(key):
                continue
            _walk(a.get(key), b.get(key), f"{path}.{key}" if path else key, found)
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


def strip_volatile(value: Any) -> Any:
    """``value`` without its wall-clock fields (to compare two answers as a whole)."""
    if isinstance(value, dict):
        return {k: strip_volatile(v) for k, v in value.items() if not is_volatile(k)}
    if isinstance(value, list):
        return [strip_volatile(v) for v in value]
    return value
