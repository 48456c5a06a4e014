"""``loopbend calibrate`` and ``loopbend validate --holdout``."""

from __future__ import annotations

import copy
import json

import pytest

from app.cli import main
from app.schemas import CALIBRATE_EXAMPLES
from solver.forward.simulate import simulate
from solver.model.case import Case
from solver.solves import catalogue as cat
from solver.validation import holdout

BODY = copy.deepcopy(CALIBRATE_EXAMPLES["paper_fe_moments"]["value"])


def test_calibrate_command_prints_json_and_writes_the_case(tmp_path, capsys):
    assert BODY["observations"][1]["bends"] == {"kind": "moments", "m1_Nmm": 320.0, "m2_Nmm": 50.0}
    path = tmp_path / "observations.json"
    path.write_text(json.dumps(BODY))
    out_case = tmp_path / "case.json"
    assert main(["calibrate", str(path), "--json", "--case-out", str(out_case)]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert "fitting:" in captured.err  # progress on stderr
    case = Case.model_validate(json.loads(out_case.read_text()))
    assert case.model_dump(mode="json") == result["case"]
    rerun = simulate(case, m1_Nmm=320.0, m2_Nmm=50.0, history_every=case.steps).final
    model = {x["quantity"]: x["model"] for x in result["residuals"] if x["observation"] == 1}
    assert rerun.rotation_deg == pytest.approx(model["rotation_deg"], abs=1e-9)


def test_calibrate_command_rejects_a_bad_body(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(
        json.dumps({**BODY, "fit": [{"name": "friction_coefficient", "low": 0.3, "high": 0.5}]})
    )
    assert main(["calibrate", str(path)]) == 2
    assert "bounds" in capsys.readouterr().err


def test_holdout_predictions_are_forward_runs_of_the_fitted_case(capsys):
    assert main(["validate", "--holdout", "--json"]) == 0
    tables = json.loads(capsys.readouterr().out)
    assert set(tables) == {"default", "coupling_occlusal", "coupling_tooth"}
    folds = tables["default"]
    assert [f["held_out"] for f in folds] == [
        "m1/m2 0/0 N mm",
        "m1/m2 200/60 N mm",
        "m1/m2 320/50 N mm",
    ]
    moments = {
        "m1/m2 0/0 N mm": (0.0, 0.0),
        "m1/m2 200/60 N mm": (200.0, 60.0),
        "m1/m2 320/50 N mm": (320.0, 50.0),
    }
    for key, f in [(k, f) for k, fs in tables.items() for f in fs]:
        base = holdout.reading_case(Case(), "tooth" if key == "coupling_tooth" else "occlusal")
        fitted = cat.with_values(base, {p["name"]: p["value"] for p in f["parameters"]})
        m1, m2 = moments[f["held_out"]]
        final = simulate(fitted, m1_Nmm=m1, m2_Nmm=m2, history_every=fitted.steps).final
        for pred in f["predictions"]:
            assert pred["model"] == pytest.approx(getattr(final, pred["quantity"]), abs=1e-9)
            assert pred["error"] == pytest.approx(pred["model"] - pred["fe"], abs=1e-12)
