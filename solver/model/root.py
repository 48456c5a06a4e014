"""Idealised root of a two-rooted mandibular first molar and its surface quadrature.

Root-local frame (mm): origin at the centre of the cervical line, ``x`` mesial, ``y`` buccal,
``z`` occlusal, so the root hangs in ``z < 0``. The axes are parallel to the case frame of
MODEL.md section 1; placing the root in a case is a pure translation (see ``solver.model.pdl``).

Shape (every surface that carries periodontal ligament, nothing above the cervical line):

- **trunk**: a prism from the cervical line (``z = 0``) down to the furcation
  (``z = -trunk_length_mm``). Its cross-section is the convex hull of the two root bases:
  two half-ellipses (mesial and distal ends) joined by straight buccal and lingual faces,
  ``mesiodistal_width_mm`` by ``buccolingual_width_mm``.
- **furcation roof**: the flat part of the trunk's base between the two root bases
  (outward normal ``-z``).
- **roots**: two identical elliptic paraboloids (mesial at ``x = +root_separation_mm / 2``,
  distal at ``x = -root_separation_mm / 2``) from the furcation to the apex at
  ``z = -root_length_mm``; base semi-axes ``root_mesiodistal_width_mm / 2`` along ``x`` and
  ``buccolingual_width_mm / 2`` along ``y``; cross-section semi-axes shrink with the square
  root of the distance from the apex.

The quadrature is a list of points, unit outward normals and area weights (mm^2). Smooth
pieces use Gauss-Legendre rules, the periodic angle of each root the trapezoidal rule, so
integrals of smooth fields over the surface converge exponentially with ``resolution``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np
from numpy.polynomial.legendre import leggauss

DEFAULT_RESOLUTION = 32


@dataclass(frozen=True)
class RootGeometry:
    """Two-rooted mandibular first molar root; all lengths in mm (see the module docstring)."""

    mesiodistal_width_mm: float
    """Mesiodistal width of the root at the cervical line (trunk width along x)."""
    buccolingual_width_mm: float
    """Buccolingual width of the trunk and of each root base (along y)."""
    trunk_length_mm: float
    """Cervical line to furcation (height of the root trunk)."""
    root_length_mm: float
    """Cervical line to apex (total root length, trunk included)."""
    root_separation_mm: float
    """Distance between the mesial and the distal root axes (along x)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and value > 0):
                raise ValueError(f"{f.name} must be a positive finite number, got {value!r}")
        if self.trunk_length_mm >= self.root_length_mm:
            raise ValueError(
                f"trunk_length_mm ({self.trunk_length_mm}) must be shorter than "
                f"root_length_mm ({self.root_length_mm})"
            )
        if self.root_separation_mm >= self.mesiodistal_width_mm:
            raise ValueError(
                f"root_separation_mm ({self.root_separation_mm}) must be smaller than "
                f"mesiodistal_width_mm ({self.mesiodistal_width_mm})"
            )
        if 2.0 * self.root_separation_mm < self.mesiodistal_width_mm:
            raise ValueError(
                f"roots overlap: root_separation_mm ({self.root_separation_mm}) must be at least "
                f"half of mesiodistal_width_mm ({self.mesiodistal_width_mm})"
            )

    @property
    def root_mesiodistal_width_mm(self) -> float:
        """Mesiodistal width of each root at the furcation (mm)."""
        return self.mesiodistal_width_mm - self.root_separation_mm

    @property
    def free_root_length_mm(self) -> float:
        """Furcation to apex (mm)."""
        return self.root_length_mm - self.trunk_length_mm


@dataclass(frozen=True)
class SurfaceQuadrature:
    """Quadrature of a surface: points (N, 3) mm, unit outward normals (N, 3), weights (N,) mm^2."""

    points_mm: np.ndarray
    normals: np.ndarray
    weights_mm2: np.ndarray

    @property
    def area_mm2(self) -> float:
        """Total surface area (mm^2)."""
        return float(self.weights_mm2.sum())

    @staticmethod
    def concatenate(parts: list[SurfaceQuadrature]) -> SurfaceQuadrature:
        """Join several quadratures into one."""
        return SurfaceQuadrature(
            np.vstack([p.points_mm for p in parts]),
            np.vstack([p.normals for p in parts]),
            np.concatenate([p.weights_mm2 for p in parts]),
        )


def gauss_legendre(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [lo, hi]."""
    x, w = leggauss(n)
    half = 0.5 * (hi - lo)
    return half * x + 0.5 * (hi + lo), half * w


def _from_grid(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, normal: np.ndarray, weights: np.ndarray
) -> SurfaceQuadrature:
    """Quadrature from gridded coordinates, un-normalised normals (..., 3) and parameter weights.

    The area weight is the parameter weight times the length of ``normal`` (|r_u x r_v|).
    """
    length = np.linalg.norm(normal, axis=-1)
    return SurfaceQuadrature(
        np.stack([x, y, z], axis=-1).reshape(-1, 3),
        (normal / length[..., None]).reshape(-1, 3),
        (weights * length).ravel(),
    )


def elliptic_paraboloid_quadrature(
    semi_x_mm: float,
    semi_y_mm: float,
    length_mm: float,
    centre_x_mm: float,
    apex_z_mm: float,
    n_radial: int,
    n_angular: int,
) -> SurfaceQuadrature:
    """Lateral surface of an elliptic paraboloid pointing down (-z), without its flat base.

    Surface: ``x = cx + a rho cos(phi)``, ``y = b rho sin(phi)``, ``z = apex_z + L rho^2``
    with ``rho`` in [0, 1] (Gauss-Legendre) and ``phi`` in [0, 2 pi) (trapezoidal), i.e. the
    cross-section at height ``h`` above the apex has semi-axes ``(a, b) sqrt(h / L)``.
    """
    a, b, length = semi_x_mm, semi_y_mm, length_mm
    rho, w_rho = gauss_legendre(n_radial, 0.0, 1.0)
    phi = np.arange(n_angular) * (2.0 * np.pi / n_angular)
    w_phi = np.full(n_angular, 2.0 * np.pi / n_angular)
    r, ph = np.meshgrid(rho, phi, indexing="ij")
    c, s = np.cos(ph), np.sin(ph)
    # r_phi x r_rho points outward (down at the apex, +x at phi = 0).
    normal = np.stack([2 * length * b * r**2 * c, 2 * length * a * r**2 * s, -a * b * r], axis=-1)
    return _from_grid(
        centre_x_mm + a * r * c,
        b * r * s,
        apex_z_mm + length * r**2,
        normal,
        np.outer(w_rho, w_phi),
    )


def trunk_lateral_quadrature(
    half_separation_mm: float,
    end_semi_x_mm: float,
    semi_y_mm: float,
    length_mm: float,
    n: int,
) -> SurfaceQuadrature:
    """Lateral surface of the trunk prism, ``z`` in [-length, 0].

    Cross-section: straight faces ``y = +-b`` for ``|x| <= c`` and half-ellipses of semi-axes
    ``(a, b)`` centred at ``x = +-c`` closing the mesial and distal ends.
    """
    c, a, b = half_separation_mm, end_semi_x_mm, semi_y_mm
    z, w_z = gauss_legendre(n, -length_mm, 0.0)
    parts = []
    xs, w_x = gauss_legendre(n, -c, c)
    gx, gz = np.meshgrid(xs, z, indexing="ij")
    weights = np.outer(w_x, w_z)
    for side in (1.0, -1.0):
        normal = np.zeros(gx.shape + (3,))
        normal[..., 1] = side
        parts.append(_from_grid(gx, np.full_like(gx, side * b), gz, normal, weights))
    phi, w_phi = gauss_legendre(n, -0.5 * np.pi, 0.5 * np.pi)
    gp, gz = np.meshgrid(phi, z, indexing="ij")
    weights = np.outer(w_phi, w_z)
    for side in (1.0, -1.0):
        cos, sin = np.cos(gp), np.sin(gp)
        normal = np.stack([side * b * cos, a * sin, np.zeros_like(gp)], axis=-1)
        parts.append(_from_grid(side * (c + a * cos), b * sin, gz, normal, weights))
    return SurfaceQuadrature.concatenate(parts)


def furcation_roof_quadrature(
    half_separation_mm: float,
    root_semi_x_mm: float,
    semi_y_mm: float,
    z_mm: float,
    n: int,
) -> SurfaceQuadrature:
    """Flat trunk base between the two root bases at height ``z``, outward normal ``-z``.

    Region: ``|x| <= c``, ``|y| <= b``, outside the root-base ellipses centred at ``x = +-c``
    with semi-axes ``(a, b)``. Inner strip ``|x| <= c - a`` is a rectangle; in the rest
    ``x = +-(c - a cos(theta))`` so the ellipse edge ``|y| = b sin(theta)`` is smooth.
    """
    c, a, b = half_separation_mm, root_semi_x_mm, semi_y_mm
    eta, w_eta = gauss_legendre(n, 0.0, 1.0)
    xs, ys, ws = [], [], []
    if c - a > 0.0:
        x, w_x = gauss_legendre(n, -(c - a), c - a)
        y, w_y = gauss_legendre(n, -b, b)
        gx, gy = np.meshgrid(x, y, indexing="ij")
        xs.append(gx.ravel())
        ys.append(gy.ravel())
        ws.append(np.outer(w_x, w_y).ravel())
    theta, w_theta = gauss_legendre(n, 0.0, 0.5 * np.pi)
    gt, ge = np.meshgrid(theta, eta, indexing="ij")
    edge = b * np.sin(gt)
    y_up = edge + (b - edge) * ge
    w = np.outer(a * np.sin(theta) * w_theta, w_eta) * (b - edge)
    for x_side in (1.0, -1.0):
        x = x_side * (c - a * np.cos(gt))
        for y_side in (1.0, -1.0):
            xs.append(x.ravel())
            ys.append(y_side * y_up.ravel())
            ws.append(w.ravel())
    x, y, w = np.concatenate(xs), np.concatenate(ys), np.concatenate(ws)
    normals = np.zeros((x.size, 3))
    normals[:, 2] = -1.0
    return SurfaceQuadrature(np.stack([x, y, np.full_like(x, z_mm)], axis=-1), normals, w)


@lru_cache(maxsize=32)
def root_quadrature(root: RootGeometry, resolution: int = DEFAULT_RESOLUTION) -> SurfaceQuadrature:
    """Quadrature of the whole PDL-bearing root surface in the root-local frame (cached).

    ``resolution`` is the number of Gauss points per parameter direction of each piece (twice
    that around each root). The returned arrays are read-only.
    """
    if resolution < 2:
        raise ValueError(f"resolution must be at least 2, got {resolution}")
    c = 0.5 * root.root_separation_mm
    a = 0.5 * root.root_mesiodistal_width_mm
    b = 0.5 * root.buccolingual_width_mm
    parts = [
        trunk_lateral_quadrature(c, a, b, root.trunk_length_mm, resolution),
        furcation_roof_quadrature(c, a, b, -root.trunk_length_mm, resolution),
    ]
    for side in (1.0, -1.0):
        parts.append(
            elliptic_paraboloid_quadrature(
                a,
                b,
                root.free_root_length_mm,
                side * c,
                -root.root_length_mm,
                resolution,
                2 * resolution,
            )
        )
    quad = SurfaceQuadrature.concatenate(parts)
    for array in (quad.points_mm, quad.normals, quad.weights_mm2):
        array.setflags(write=False)
    return quad


def root_surface_area_mm2(root: RootGeometry, resolution: int = DEFAULT_RESOLUTION) -> float:
    """PDL-bearing root surface area (mm^2)."""
    return root_quadrature(root, resolution).area_mm2
