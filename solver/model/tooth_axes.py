"""Tooth numbers (FDI, Universal) and tooth axes as planning software exports them.

The axes file is the shape of Open-Full-Jaw's ``teeth_axes_<jaw>.json``: a JSON object
keyed by the Universal tooth number (``"19"``), each value holding the crown centre ``c``
and the end points ``x``, ``y``, ``z`` of the tooth's three unit axes drawn from it, in the
mesh's coordinates (mm). In that data set's files (checked on patient 26, both jaws) ``x``
points distally, ``y`` buccally (labially) and ``z`` occlusally, so mesial is ``c - x``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from solver.model.tooth_mesh import MeshError, ToothFrame, fit_occlusal_normal, frame_from_axes

MANDIBULAR_FIRST_MOLARS_FDI = (36, 46)


def fdi_to_universal(fdi: int) -> int:
    """FDI two-digit number (11-48, permanent teeth) to the Universal number (1-32)."""
    quadrant, tooth = divmod(int(fdi), 10)
    if quadrant not in (1, 2, 3, 4) or not 1 <= tooth <= 8:
        raise MeshError("tooth_number", f"{fdi} is not an FDI permanent tooth number (11-48)")
    return {1: 9 - tooth, 2: 8 + tooth, 3: 25 - tooth, 4: 24 + tooth}[quadrant]


def universal_to_fdi(universal: int) -> int:
    """Universal number (1-32) to the FDI two-digit number."""
    u = int(universal)
    if not 1 <= u <= 32:
        raise MeshError("tooth_number", f"{universal} is not a Universal tooth number (1-32)")
    if u <= 8:
        return 10 + 9 - u
    if u <= 16:
        return 20 + u - 8
    if u <= 24:
        return 30 + 25 - u
    return 40 + u - 24


def _point(entry: Mapping[str, Any], key: str, where: str) -> np.ndarray:
    value = entry.get(key) if isinstance(entry, Mapping) else None
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        p = np.zeros(0)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise MeshError("axes_file_shape", f"{where}.{key} must be three finite numbers (mm)")
    return p


def frame_from_axes_file(axes: Mapping[str, Any], universal: int) -> ToothFrame:
    """The tooth's frame from an Open-Full-Jaw-shaped axes map (see the module docstring)."""
    key = str(int(universal))
    if not isinstance(axes, Mapping) or key not in axes:
        raise MeshError(
            "tooth_in_axes_file",
            f"the axes file has no entry {key!r} (Universal number of the tooth); "
            f"it has {sorted(axes)[:32] if isinstance(axes, Mapping) else 'no object'}",
        )
    entry = axes[key]
    c = _point(entry, "c", key)
    x, y, z = (_point(entry, k, key) for k in ("x", "y", "z"))
    return frame_from_axes(c, c - x, y - c, z - c)


def occlusal_normal_from_axes_file(axes: Mapping[str, Any], towards: np.ndarray) -> np.ndarray:
    """Normal of the plane fitted through every crown centre of the map (one jaw), turned to
    the side of ``towards`` (the tooth's occlusal direction)."""
    centres = [_point(entry, "c", str(k)) for k, entry in axes.items()]
    return fit_occlusal_normal(np.array(centres), towards)
