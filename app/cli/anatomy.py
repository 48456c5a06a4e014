"""``loopbend anatomy tooth.stl --axes axes.json --tooth 36``: a tooth mesh's anatomy record,
computed here (no server, nothing stored), as a table or JSON."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from app.errors import ServiceError


def cmd_anatomy(args: argparse.Namespace) -> int:
    from app.schemas.anatomy import AnatomyOptions
    from app.services import anatomy_mesh as anatomy
    from app.settings import get_settings

    options: dict = {"tooth": args.tooth, "numbering": args.numbering, "units": args.units}
    if args.axes:
        options["axes_file"] = json.loads(Path(args.axes).read_text())
    if args.cervical_depth_mm is not None:
        options["cervical"] = {"depth_below_cusp_mm": args.cervical_depth_mm}
    path = Path(args.mesh)
    data = path.read_bytes()
    if len(data) > get_settings().max_mesh_bytes:
        raise ServiceError(
            413, "payload_too_large", f"{path} is larger than LOOPBEND_MAX_MESH_BYTES"
        )
    fmt = anatomy.sniff_format(path.name, data)
    vertices, faces = anatomy.load_mesh(data, fmt)
    record = anatomy.make_record(
        vertices,
        faces,
        AnatomyOptions.model_validate(options),
        get_settings().max_mesh_faces,
        "file",
    )
    record = {**record, "units": args.units, "source_format": fmt}
    if args.json:
        print(json.dumps(record, indent=2))
        return 0
    cr = record["centre_of_resistance_tooth_mm"]
    incl = record["crown_inclination_deg"]
    rows = [
        ("tooth (FDI / Universal)", f"{record['tooth']['fdi']} / {record['tooth']['universal']}"),
        ("faces", record["faces"]),
        ("mesh sha256", record["mesh_sha256"]),
        ("axes", record["axes"]["source"] + (" (mirrored)" if record["axes"]["mirrored"] else "")),
        ("root surface area, mm^2", f"{record['root_surface_area_mm2']:.1f}"),
        ("root length, mm", f"{record['root_length_mm']:.2f}"),
        ("crown height, mm", f"{record['crown_height_mm']:.2f}"),
        ("CR below the cervical line, mm", f"{record['cr_depth_below_cervical_line_mm']:.2f}"),
        ("CR (tooth frame), mm", ", ".join(f"{v:+.2f}" for v in cr)),
        ("K[0,0] mesial, N/mm", f"{record['mesial_translational_stiffness_N_per_mm']:.1f}"),
        ("crown inclination, deg", "n/a" if incl is None else f"{incl:+.1f}"),
    ]
    print(f"anatomy of {path.name}")
    for key, value in rows:
        print(f"  {key:<34} {value}")
    for note in record["caveats"]:
        print(f"  note: {note}")
    return 0


def add_anatomy_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("anatomy", help="a tooth mesh's root, CR and 6x6 PDL stiffness")
    p.add_argument("mesh", help="closed tooth surface: STL (binary or ASCII), PLY or OBJ")
    p.add_argument("--tooth", type=int, required=True, help="tooth number, e.g. 36")
    p.add_argument("--numbering", choices=["fdi", "universal"], default="fdi")
    p.add_argument("--units", choices=["mm", "cm", "m", "um", "in"], default="mm")
    p.add_argument("--axes", help="axes file (Open-Full-Jaw teeth_axes_*.json shape)")
    p.add_argument(
        "--cervical-depth-mm", type=float, help="cusp tip to cervical line (default 7.5)"
    )
    p.add_argument("--json", action="store_true", help="print the whole record as JSON")
    p.set_defaults(func=cmd_anatomy)
