"""Anatomy benchmark (in-process, as the service runs it).

    .venv/bin/python benchmarks/bench_anatomy.py [--runs 7] [--n 29]

1. A molar mesh of about 50,000 triangles (the default root as a closed tooth,
   ``solver.model.root_mesh``, ``--n 29``) as a binary STL to its anatomy record, as the
   solver-pool job does it: trimesh's read, the watertightness check and ``make_record``
   (checks, canonical order and hash, clipping, quadrature, CR): the median of ``--runs``.
   Target: at most 1 s. Run it as the workers run (one BLAS thread):
   ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1``.
2. ``/v1/optimise``'s service function on the paper's case and on the same case with the
   stored anatomy's ``case_anatomy`` as ``molar.anatomy`` (what the service hands the worker
   after looking the id up), interleaved in the same run: medians of each.
3. The convergence table of docs/MODEL.md: the mesh's 6x6 and CR against the analytic
   quadrature of the default root, n = 4 to 32 (``--table``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics

import numpy as np
import trimesh
from timing import markdown_table, times_ms

from app.schemas.anatomy import AnatomyOptions
from app.services import anatomy_mesh
from app.services.optimise import optimise_job
from app.settings import Settings
from solver.model import pdl
from solver.model import tooth_mesh as tm
from solver.model.case import Pdl
from solver.model.inputs import film_constants, root_geometry
from solver.model.root import root_quadrature
from solver.model.root_mesh import root_tooth_mesh

AXES = {
    "crown_centre_mm": [0, 0, 3.0],
    "mesial": [1, 0, 0],
    "buccal": [0, 1, 0],
    "occlusal": [0, 0, 1],
}
OPTIONS = AnatomyOptions.model_validate(
    {"tooth": 36, "axes": AXES, "cervical": {"point_mm": [0, 0, 0], "normal": [0, 0, 1]}}
)


def record_of(data: bytes, settings: Settings) -> dict:
    vertices, faces = anatomy_mesh.load_mesh(data, "stl")
    return anatomy_mesh.make_record(vertices, faces, OPTIONS, settings.max_mesh_faces, "file")


def table() -> None:
    kn, ks = film_constants(Pdl())
    g = root_geometry()
    k0 = pdl.root_stiffness(g, kn, ks)
    cr0 = pdl.centre_of_resistance(k0, np.zeros(3))
    kcr0 = pdl.stiffness_about(k0, np.zeros(3), cr0)
    area0 = root_quadrature(g).area_mm2
    frame = tm.frame_from_axes(*(np.array(AXES[k], float) for k in AXES))
    rows = []
    for n in (4, 8, 16, 32):
        v, f = root_tooth_mesh(g, n)
        r = tm.root_of_mesh(
            tm.triangle_corners(v, f), frame, cervical_point_mm=[0, 0, 0], cervical_normal=[0, 0, 1]
        )
        k, cr = tm.film_stiffness_and_cr(r.normal_matrix, r.shear_matrix, kn, ks)
        rows.append(
            (
                n,
                len(f),
                f"{r.root_surface_area_mm2 / area0 - 1:+.3%}",
                f"{np.abs(k - kcr0).max() / np.abs(kcr0).max():.3%}",
                f"{(cr[2] - cr0[2]) / abs(cr0[2]):+.3%}",
            )
        )
    header = ("n", "faces", "root area error", "max |K - K_ref| / max |K_ref|", "CR depth error")
    print(markdown_table(header, rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--n", type=int, default=29, help="mesh resolution (29: ~50k faces)")
    parser.add_argument("--table", action="store_true", help="print the convergence table only")
    args = parser.parse_args()
    if args.table:
        table()
        return
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    settings = Settings()
    v, f = root_tooth_mesh(root_geometry(), args.n)
    data = trimesh.Trimesh(v, f, process=False).export(file_type="stl")
    record = record_of(data, settings)
    times = times_ms(lambda: record_of(data, settings), args.runs)
    print(
        f"1. mesh to record: {len(f)} faces, binary STL {len(data) / 1e6:.2f} MB: "
        f"median {statistics.median(times):.0f} ms, min {min(times):.0f} ms "
        f"over {args.runs} runs"
    )

    default = {}
    with_anatomy = {"case": {"molar": {"anatomy": record["case_anatomy"]}}}
    optimise_job(default)
    optimise_job(with_anatomy)  # builds nothing new: the anatomy enters as parameters
    t_default, t_anatomy = [], []
    for _ in range(args.runs):
        for payload, out in ((default, t_default), (with_anatomy, t_anatomy)):
            out += times_ms(lambda payload=payload: optimise_job(payload), 1)
    print(
        f"2. optimise, paper's case: median {statistics.median(t_default):.0f} ms; "
        f"with the anatomy: median {statistics.median(t_anatomy):.0f} ms "
        f"({args.runs} runs each, interleaved)"
    )


if __name__ == "__main__":
    main()
