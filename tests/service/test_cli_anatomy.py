"""``loopbend anatomy``: the record of a mesh file with an axes file, computed in-process."""

from __future__ import annotations

import json

import trimesh

from app.cli import main
from solver.model.inputs import root_geometry
from solver.model.root_mesh import root_tooth_mesh


def _files(tmp_path):
    v, f = root_tooth_mesh(root_geometry(), 6)
    mesh = tmp_path / "tooth.stl"
    trimesh.Trimesh(v, f, process=False).export(mesh)
    axes = tmp_path / "axes.json"
    # Open-Full-Jaw shape: Universal 19 (FDI 36), x distal, y buccal, z occlusal end points
    axes.write_text(
        json.dumps({"19": {"c": [0, 0, 3], "x": [-1, 0, 3], "y": [0, 1, 3], "z": [0, 0, 4]}})
    )
    return mesh, axes


def test_cli_anatomy_json(tmp_path, capsys):
    mesh, axes = _files(tmp_path)
    args = [str(mesh), "--axes", str(axes), "--tooth", "36", "--cervical-depth-mm", "7", "--json"]
    assert main(["anatomy", *args]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["axes"]["source"] == "axes_file"
    assert record["axes"]["mesial"] == [1.0, 0.0, 0.0]
    assert record["tooth"] == {"fdi": 36, "universal": 19}
    assert 370 < record["root_surface_area_mm2"] < 400  # the default root's 397 mm^2, faceted


def test_cli_anatomy_bad_units(tmp_path, capsys):
    mesh, axes = _files(tmp_path)
    assert main(["anatomy", str(mesh), "--tooth", "36", "--units", "m"]) == 2
    assert "are the units right" in capsys.readouterr().err
