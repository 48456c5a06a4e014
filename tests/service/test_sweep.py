"""POST /v1/sweep and `loopbend sweep`: the table, rejected rows, files, limits."""

from __future__ import annotations

import csv
import json
import math

import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient

from app.cli import main
from app.main import create_app
from app.settings import Settings
from solver.studies import sweep

SPEC = {
    "case": {"steps": 500},
    "bends": {"toe_in_deg": 4.0},
    "vary": {
        "mechanics.friction_coefficient": [0.1, 0.3],
        "bends.tip_back_deg": {"start": 0.0, "stop": 20.0, "num": 3},
        "loop.diameter_mm": [3.0, 11.0],  # 11 mm breaks the field's rule: error rows
    },
}


pytestmark = pytest.mark.usefixtures("ready_client")


def test_the_sweep_table_is_the_forward_runs(client):
    r = client.post("/v1/sweep", json=SPEC)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["row_count"] == 12 and body["error_count"] == 6
    rows = [dict(zip(body["columns"], row, strict=True)) for row in body["rows"]]
    for row in rows:
        if row["loop.diameter_mm"] == 11.0:
            assert "loop.diameter_mm" in row["error"] and row["tip_deg"] is None
            continue
        case = {
            "steps": 500,
            "mechanics": {"friction_coefficient": row["mechanics.friction_coefficient"]},
        }
        bends = {"tip_back_deg": row["bends.tip_back_deg"], "toe_in_deg": 4.0}
        run = client.post(
            "/v1/simulate", json={"case": case, "bends": bends, "history_every": 10**6}
        ).json()
        for key in ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N"):
            assert abs(row[key] - run["final"][key]) <= 1e-9, key
        assert row["steps_completed"] == run["steps_completed"]


def test_sweep_limits_answer_422_with_the_largest_allowed():
    client = TestClient(create_app(Settings(max_sweep_rows=10, max_batch_steps=4000)))
    r = client.post("/v1/sweep", json=SPEC)  # 12 rows
    assert r.status_code == 422
    assert r.json()["details"][0] == {
        "field": "vary",
        "rule": "max_sweep_rows",
        "message": "12 rows is above the limit of 10 rows per sweep request (larger sweeps: "
        "`loopbend sweep`, locally or on Dask)",
    }
    r = client.post("/v1/sweep", json={**SPEC, "sampling": "random", "samples": 9})
    detail = r.json()["details"][0]  # 9 rows x 500 steps > 4000
    assert (r.status_code, detail["field"], detail["rule"]) == (422, "samples", "max_batch_steps")
    assert "at most 8 rows" in detail["message"]
    r = client.post("/v1/sweep", json={"vary": {"steps": [100, 30_000]}})
    assert (r.status_code, r.json()["details"][0]["field"]) == (422, "vary.steps")
    r = client.post("/v1/sweep", json={**SPEC, "sampling": "random", "samples": 8})
    assert (r.status_code, r.json()["error"]) == (503, "unavailable")  # within: to the pool


def test_a_bad_spec_answers_422_naming_the_field(client):
    r = client.post("/v1/sweep", json={"vary": {"mechanics.frictio": [0.1]}})
    assert r.status_code == 422
    assert r.json()["details"][0]["field"] == "vary"
    assert "mechanics.frictio" in r.json()["details"][0]["message"]
    r = client.post("/v1/sweep", json={"case": {"mechanics": {"friction_coefficient": 2}}})
    assert r.json()["details"][0]["field"] == "case.mechanics.friction_coefficient"


def _write_spec(tmp_path, spec: dict):
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(spec))
    return path


def test_cli_writes_parquet_and_csv_with_the_same_table(tmp_path, capsys):
    path = _write_spec(tmp_path, SPEC)
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.parquet"), "--no-progress"]) == 0
    assert "12 cases on this machine, 6 rejected" in capsys.readouterr().out
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.csv"), "--batch-size", "5"]) == 0
    table = pq.read_table(tmp_path / "r.parquet")
    expected = sweep.run(sweep.SweepSpec.model_validate(SPEC))
    assert table.to_pydict() == expected
    stored = json.loads(table.schema.metadata[b"loopbend.sweep_spec"])
    assert sweep.SweepSpec.model_validate(stored) == sweep.SweepSpec.model_validate(SPEC)
    with (tmp_path / "r.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 12
    for row, tip, err in zip(rows, expected["tip_deg"], expected["error"], strict=True):
        if err is None:
            assert math.isclose(float(row["tip_deg"]), tip, rel_tol=0, abs_tol=1e-12)
        else:
            assert row["tip_deg"] == "" and row["error"] == err


def test_cli_explains_a_bad_spec_and_a_bad_suffix(tmp_path, capsys):
    path = _write_spec(tmp_path, {"vary": {"loop.diameter": [1.0]}})
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.csv")]) == 2
    assert "vary" in capsys.readouterr().err
    path = _write_spec(tmp_path, SPEC)
    assert main(["sweep", str(path), "--out", str(tmp_path / "r.xlsx")]) == 2
    assert ".parquet or .csv" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_on_a_local_dask_cluster_gives_the_local_table(tmp_path):
    spec = {**SPEC, "vary": {**SPEC["vary"], "mechanics.protraction_force_N": [1.5, 2.5]}}
    path = _write_spec(tmp_path, spec)
    assert main(["sweep", str(path), "--out", str(tmp_path / "a.parquet"), "--no-progress"]) == 0
    assert (
        main(
            [
                "sweep",
                str(path),
                "--out",
                str(tmp_path / "b.parquet"),
                "--no-progress",
                "--dask",
                "local",
                "--batch-size",
                "7",
            ]
        )
        == 0
    )
    assert pq.read_table(tmp_path / "a.parquet").equals(pq.read_table(tmp_path / "b.parquet"))


def test_the_service_does_not_import_dask_or_pyarrow():
    import subprocess
    import sys

    code = (
        "import sys, app.main, app.services.jobs\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('dask', 'distributed', 'pyarrow', 'tqdm'))\n"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
