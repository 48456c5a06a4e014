"""POST /v1/anatomy and GET /v1/anatomy/{id}: formats, bad meshes, limits, per-client
records, and cases that use an anatomy through simulate, optimise and a plan rerun."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
import trimesh

from solver.model.inputs import root_geometry
from solver.model.root_mesh import root_tooth_mesh
from tests.service.conftest import AS_A, AS_B

AXES = {
    "crown_centre_mm": [0, 0, 3.0],
    "mesial": [1, 0, 0],
    "buccal": [0, 1, 0],
    "occlusal": [0, 0, 1],
}
OPTIONS = {
    "tooth": 36,
    "axes": AXES,
    "cervical": {"point_mm": [0, 0, 0], "normal": [0, 0, 1]},
    "occlusal_normal": [0, 0.2, 1.0],
}
VOLATILE = ("id", "created_at", "source_format")


def _tooth(n: int = 6) -> trimesh.Trimesh:
    """The sample tooth, coordinates on a 1/256 mm grid (exact in float32 and in the
    8-decimal text of OBJ), so that every format carries the same numbers."""
    v, f = root_tooth_mesh(root_geometry(), n)
    return trimesh.Trimesh(np.round(v * 256) / 256, f, process=False)


def _upload(api, data: bytes, name: str, options: dict = OPTIONS, who=AS_A, query: str = ""):
    return api.client.post(
        f"/v1/anatomy{query}",
        files={"file": (name, data, "application/octet-stream")},
        data={"options": json.dumps(options)},
        headers=who,
    )


def _json_mesh(mesh: trimesh.Trimesh) -> dict:
    return {"vertices": mesh.vertices.tolist(), "faces": mesh.faces.tolist()}


def _stable(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in VOLATILE}


@pytest.fixture(scope="module")
def stored(api):
    """One stored anatomy of client A (binary STL)."""
    r = _upload(api, _tooth().export(file_type="stl"), "tooth.stl")
    assert r.status_code == 201, r.text
    return r.json()


def test_every_format_gives_the_same_record(api, stored):
    mesh = _tooth()
    files = {
        "tooth.stl": mesh.export(file_type="stl_ascii").encode(),
        "tooth.ply": mesh.export(file_type="ply"),
        "tooth.obj": mesh.export(file_type="obj").encode(),
    }
    for name, data in files.items():
        r = _upload(api, data, name, query="?store=false")
        assert r.status_code == 200, (name, r.text)
        assert r.json()["id"] is None
        assert _stable(r.json()) == _stable(stored), name
    r = api.post("/v1/anatomy?store=false", {**OPTIONS, "mesh": _json_mesh(mesh)})
    assert r.status_code == 200, r.text
    assert _stable(r.json()) == _stable(stored)
    assert stored["source_format"] == "stl" and r.json()["source_format"] == "json"


def test_record_reads_back_and_is_the_clients_own(api, stored):
    r = api.get(f"/v1/anatomy/{stored['id']}")
    assert r.status_code == 200 and r.json() == stored
    other = api.get(f"/v1/anatomy/{stored['id']}", AS_B)
    assert other.status_code == 404 and other.json()["error"] == "not_found"
    # B cannot use it in a case either
    used = api.post("/v1/simulate", {"case": {"molar": {"anatomy_id": stored["id"]}}}, AS_B)
    assert used.status_code == 422, used.text
    detail = used.json()["details"][0]
    assert detail["field"] == "case.molar.anatomy_id" and detail["rule"] == "anatomy_exists"


def test_record_numbers(stored):
    assert stored["tooth"] == {"fdi": 36, "universal": 19}
    assert stored["axes"]["source"] == "given" and not stored["axes"]["mirrored"]
    assert 380 < stored["root_surface_area_mm2"] < 400
    assert stored["root_length_mm"] == pytest.approx(13.5, abs=1 / 256)
    # crown axis (0, 0, 1) against an occlusal normal tilted buccally by atan(0.2)
    assert stored["crown_inclination_deg"] == pytest.approx(-np.degrees(np.arctan(0.2)))


def test_a_case_with_an_anatomy_round_trips(api, stored):
    by_id = {"molar": {"anatomy_id": stored["id"]}}
    inline = {"molar": {"anatomy": stored["case_anatomy"]}}
    body = {"bends": {"tip_back_deg": 11.5, "toe_in_deg": 9.9}, "history_every": 1500}
    a = api.post("/v1/simulate", {**body, "case": by_id})
    b = api.post("/v1/simulate", {**body, "case": inline})
    default = api.post("/v1/simulate", body)
    assert a.status_code == b.status_code == 200, (a.text, b.text)
    # the same physics; the case's SHA-256 differs (one names the id) and so do timings
    strip = ("timing_ms", "case_sha256")
    fa = {k: v for k, v in a.json().items() if k not in strip}
    fb = {k: v for k, v in b.json().items() if k not in strip}
    assert fa == fb
    assert fa["final"] != default.json()["final"]
    oa = api.post("/v1/optimise", {"case": by_id})
    ob = api.post("/v1/optimise", {"case": inline})
    assert oa.status_code == ob.status_code == 200, oa.text
    assert oa.json()["bends"] == ob.json()["bends"]
    plan = api.post("/v1/plans", {"kind": "optimise", "request": {"case": by_id}})
    assert plan.status_code == 201, plan.text
    request = plan.json()["request"]
    assert request["case"]["molar"]["anatomy"]["mesh_sha256"] == stored["mesh_sha256"]
    assert plan.json()["response"]["bends"] == oa.json()["bends"]
    rerun = api.client.post(f"/v1/plans/{plan.json()['id']}/rerun", headers=AS_A)
    assert rerun.status_code == 200, rerun.text
    assert rerun.json()["identical"], rerun.json()["differences"]


def _bad(api, mesh: dict, **options):
    r = api.post("/v1/anatomy?store=false", {**OPTIONS, **options, "mesh": mesh})
    assert r.status_code == 422, r.text
    return r.json()["details"][0]


def test_bad_meshes_answer_422_naming_the_field(api, monkeypatch):
    mesh = _tooth(4)
    good = _json_mesh(mesh)
    open_mesh = {**good, "faces": good["faces"][1:]}
    d = _bad(api, open_mesh)
    assert (d["field"], d["rule"]) == ("mesh", "watertight")
    inverted = {**good, "faces": [[a, c, b] for a, b, c in good["faces"]]}
    assert _bad(api, inverted)["rule"] == "inverted_faces"
    one_flipped = {**good, "faces": [good["faces"][0][::-1], *good["faces"][1:]]}
    assert _bad(api, one_flipped)["rule"] == "inverted_faces"
    # a zero-area face that keeps the surface closed: split edge (a, b) of face (a, b, c)
    a, b, c = good["faces"][0]
    verts = [*good["vertices"], list((np.array(good["vertices"][a]) + good["vertices"][b]) / 2)]
    m = len(verts) - 1
    faces = [[a, m, c], [m, b, c], [b, m, a], *good["faces"][1:]]
    sliver = _bad(api, {"vertices": verts, "faces": faces})
    assert (sliver["field"], sliver["rule"]) == ("mesh", "degenerate_faces")
    size = _bad(api, good, units="m")
    assert (size["field"], size["rule"]) == ("units", "plausible_size")
    assert "20500.0 mm" in size["message"]
    below = _bad(api, good, cervical={"point_mm": [0, 0, -30], "normal": [0, 0, 1]})
    assert (below["field"], below["rule"]) == ("cervical", "root_below_cervical_line")
    r = _upload(api, b"solid nothing\nendsolid nothing\n", "x.stl", query="?store=false")
    assert r.status_code == 422 and r.json()["details"][0]["field"] == "file"
    r = _upload(api, mesh.export(file_type="stl"), "tooth.stl", options={"tooth": 19})
    assert (r.status_code, r.json()["details"][0]["rule"]) == (422, "tooth_number")
    monkeypatch.setattr(api.client.app.state.settings, "max_mesh_faces", 100)
    many = _bad(api, good)
    assert (many["field"], many["rule"]) == ("mesh", "max_mesh_faces")


def test_the_mesh_route_has_its_own_body_limit(api, monkeypatch):
    v, f = root_tooth_mesh(root_geometry(), 24)
    big = trimesh.Trimesh(v, f, process=False).export(file_type="stl")  # about 700 kB
    assert len(big) > api.client.app.state.settings.max_body_bytes
    r = _upload(api, big, "big.stl", query="?store=false")
    assert r.status_code == 200, r.text
    r = api.client.post(
        "/v1/simulate",
        content=b"{" + b" " * 70_000 + b"}",
        headers={**AS_A, "content-type": "application/json"},
    )
    assert r.status_code == 413 and r.json()["details"][0]["rule"] == "max_body_bytes"


def test_mesh_body_over_its_limit_is_413():
    """A fresh app with a small LOOPBEND_MAX_MESH_BYTES (no lifespan needed for a 413)."""
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.settings import Settings

    app = create_app(Settings(max_mesh_bytes=2048))
    c = TestClient(app)  # no lifespan: the middleware answers before any route
    r = c.post("/v1/anatomy", files={"file": ("t.stl", b"\0" * 4096)}, data={"options": "{}"})
    assert r.status_code == 413 and r.json()["details"][0]["rule"] == "max_mesh_bytes"


def test_neither_multipart_nor_json_is_415(api):
    r = api.client.post("/v1/anatomy", content=b"x", headers={**AS_A, "content-type": "text/plain"})
    assert r.status_code == 415


def test_io_roundtrip_helper_is_exact():
    """The test's own premise: the 1/256 grid survives every format unchanged."""
    mesh = _tooth(4)
    for kind in ("stl", "stl_ascii", "ply", "obj"):
        data = mesh.export(file_type=kind)
        data = data.encode() if isinstance(data, str) else data
        back = trimesh.load(io.BytesIO(data), file_type=kind.split("_")[0], force="mesh")
        assert np.array_equal(np.unique(back.vertices, axis=0), np.unique(mesh.vertices, axis=0))


def test_map_and_sweep_use_the_anatomy(api, stored):
    """The same answer by id and inline, and not the idealised root's answer."""
    grid = {
        "tip_back_deg": {"start": 0, "stop": 20, "step": 10},
        "toe_in_deg": {"start": 0, "stop": 10, "step": 10},
    }
    sweep = {"vary": {"bends.tip_back_deg": [0.0, 12.0]}, "bends": {"toe_in_deg": 5.0}}
    for path, body, key in (("/v1/map", {"grid": grid}, "tip_deg"), ("/v1/sweep", sweep, None)):
        answers = []
        for case in (
            {"molar": {"anatomy_id": stored["id"]}},
            {"molar": {"anatomy": stored["case_anatomy"]}},
            {},
        ):
            r = api.post(path, {**body, "case": case})
            assert r.status_code == 200, (path, r.text)
            answers.append(r.text if key is None else r.json()[key])
        if key is None:  # sweep rows: compare the numbers, not the stamps
            answers = [
                [[v for v in row if isinstance(v, float)] for row in json.loads(a)["rows"]]
                for a in answers
            ]
        assert answers[0] == answers[1], path
        assert answers[0] != answers[2], path


def test_caveats_say_what_was_assumed_and_name_the_option(api, stored):
    """All options given for a first molar: nothing assumed. A bare upload of a second
    molar's mesh: the tooth, the axes, the cervical line and the inclination, each named."""
    assert stored["caveats"] == []
    bare = {"tooth": 37, "mesh": _json_mesh(_tooth())}
    r = api.post("/v1/anatomy?store=false", bare)
    assert r.status_code == 200, r.text
    found = {(c["code"], c["field"]) for c in r.json()["caveats"]}
    assert {
        ("tooth_not_modelled", "tooth"),
        ("axes_estimated", "axes"),
        ("cervical_line_assumed", "cervical"),
        ("inclination_not_reported", "occlusal_normal"),
    } <= found
    codes = {"tooth_not_modelled", "axes_estimated", "cervical_line_assumed"}
    assert {code for code, _ in found} <= codes | {"inclination_not_reported", "tooth_mirrored"}
    assert all(c["message"] for c in r.json()["caveats"])


def test_a_record_stored_with_sentence_caveats_reads_in_todays_shape(api, stored):
    """Records stored before the caveats were {code, message, field} held sentences."""
    from app.services.anatomy import upgraded

    old = {**stored, "caveats": ["axes estimated from the shape"]}
    new = json.loads(upgraded(json.dumps(old)))
    assert new["caveats"] == [
        {"code": "model_assumption", "message": "axes estimated from the shape", "field": None}
    ]
    assert {**new, "caveats": []} == stored  # the rest as it was
    current = json.dumps(stored)
    assert upgraded(current) == current  # today's records pass as they are
