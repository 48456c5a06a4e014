"""The PDL film law against a solid P2 tetrahedral FE of the layer: mesh convergence table.

    .venv/bin/python benchmarks/bench_pdl_solid.py [--meshes 1.0:1 0.7:1 0.5:1 0.35:1 0.5:2]

Each mesh is ``h_mm:layers`` (in-plane spacing, layers of prisms through the 0.2 mm
thickness). For the default root and PDL (``Molar()``) prints, per mesh, the surface
vertices, dofs, the six diagonal terms of the 6x6 stiffness about the film law's centre of
resistance (N/mm, N mm/rad), their differences from the film law (%), the CR depth below
the cervical line (mm; same definition as ``solver.model.pdl.centre_of_resistance``) and
the wall time of assembly and solve. Two more rows per run: the film law itself, and the
film law integrated over the layer's mid-surface (the FE mesh's own, offset by ``t / 2``),
which separates the layer's curvature from everything else. Nothing is asserted here.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT_DIR = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT_DIR))

from solver.model.case import Molar  # noqa: E402
from solver.model.inputs import root_geometry  # noqa: E402
from solver.model.pdl import (  # noqa: E402
    centre_of_resistance,
    film_stiffness_N_per_mm3,
    root_stiffness,
    stiffness_about,
    surface_stiffness,
)
from solver.model.root import SurfaceQuadrature  # noqa: E402
from tests.model import solid_pdl  # noqa: E402

NAMES = ("Kxx", "Kyy", "Kzz", "Krx", "Kry", "Krz")


def mid_surface_quadrature(surface: solid_pdl.Surface) -> SurfaceQuadrature:
    """One point per triangle of the mesh's mid-surface (vertices moved by half the offset)."""
    p = surface.points_mm + 0.5 * surface.offsets_mm
    a, b, c = (p[surface.triangles[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    return SurfaceQuadrature((a + b + c) / 3.0, cross / (2.0 * area[:, None]), area)


def _row(label: str, k_about_cr: np.ndarray, k_film: np.ndarray, cr_z: float, extra: str) -> str:
    diag, ref = np.diag(k_about_cr), np.diag(k_film)
    cells = " ".join(
        f"{v:9.1f} ({100 * (v / r - 1):+5.1f})" for v, r in zip(diag, ref, strict=True)
    )
    return f"{label:<28} {cells} {cr_z:7.3f} {extra}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", nargs="+", default=["1.0:1", "0.7:1", "0.5:1", "0.35:1"])
    args = parser.parse_args()
    molar = Molar()
    pdl = molar.pdl
    e, nu, t = pdl.youngs_modulus_MPa, pdl.poisson_ratio, pdl.thickness_mm
    root = root_geometry(molar.root)
    kn, ks = film_stiffness_N_per_mm3(e, nu, t)
    k_film_local = root_stiffness(root, kn, ks)
    cr_film = centre_of_resistance(k_film_local, np.zeros(3))
    k_film = stiffness_about(k_film_local, np.zeros(3), cr_film)
    print(f"E = {e} MPa, nu = {nu}, t = {t} mm; kn = {kn:.4f}, ks = {ks:.4f} N/mm^3")
    print("diagonal about the film law's CR (N/mm, N mm/rad), in () % from the film law;")
    print("CR z = CR below the cervical line centre, mm (root-local z)")
    head = " ".join(f"{n:>17}" for n in NAMES)
    print(f"{'mesh (h mm, layers)':<28} {head} {'CR z':>7} vertices/dofs/tets/seconds")
    print(_row("film law", k_film, k_film, cr_film[2], "(resolution 32 Gauss)"))
    for spec in args.meshes:
        h_text, layers_text = spec.split(":")
        h, layers = float(h_text), int(layers_text)
        t0 = time.perf_counter()
        surface = solid_pdl.root_surface(root, h, t)
        layer = solid_pdl.extrude(surface, layers)
        result = solid_pdl.rigid_layer_stiffness(layer, e, nu)
        seconds = time.perf_counter() - t0
        cr = centre_of_resistance(result.stiffness, np.zeros(3))
        k_fe = stiffness_about(result.stiffness, np.zeros(3), cr_film)
        extra = (
            f"{surface.points_mm.shape[0]}/{result.n_dofs}/{result.n_tets}/{seconds:.1f}"
            f"  CR y {cr[1]:+.1e}, dCR z {cr[2] - cr_film[2]:+.3f}"
        )
        print(_row(f"solid FE {h:.2f} mm, {layers}", k_fe, k_film, cr[2], extra), flush=True)
        k_mid_local = surface_stiffness(mid_surface_quadrature(surface), kn, ks)
        cr_mid = centre_of_resistance(k_mid_local, np.zeros(3))
        k_mid = stiffness_about(k_mid_local, np.zeros(3), cr_film)
        area = f"mesh root area {surface.area_mm2:.1f} mm^2"
        print(_row("  film law on mid-surface", k_mid, k_film, cr_mid[2], area), flush=True)


if __name__ == "__main__":
    main()
