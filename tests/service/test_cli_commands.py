"""`loopbend simulate`, `optimise` and `validate`: flags, output and exit codes.

Numbers are checked against docs/VALIDATION.md's printed digits (the paper's FE cases and the
optimal bends): regression pins of the model's own output, not validation (that is
tests/model/test_paper_validation.py), or against another path through the model (angles
against moment pairs).
"""

from __future__ import annotations

import json

from app.cli import main


def _json(capsys, argv: list[str], code: int = 0) -> dict | list:
    assert main(argv) == code
    return json.loads(capsys.readouterr().out)


def test_simulate_bends_json(capsys):
    out = _json(capsys, ["simulate", "--bends", "11.5", "9.9", "--json"])
    final = out["final"]
    assert (round(final["tip_deg"], 2), round(final["rotation_deg"], 2)) == (1.60, -4.73)
    assert round(final["mesial_mm"], 2) == 2.09
    assert out["steps_completed"] == 1500 and out["closed_space"] is False
    assert out["bends"]["tip_back_deg"] == 11.5 and out["bends"]["toe_in_deg"] == 9.9
    assert [row["step"] for row in out["history"]][:3] == [100, 200, 300]  # --history-every 100


def test_simulate_moments_equal_the_same_bends_as_angles(capsys):
    moments = _json(capsys, ["simulate", "--moments", "200", "60", "--steps", "300", "--json"])
    assert (moments["bends"]["m1_Nmm"], moments["bends"]["m2_Nmm"]) == (200.0, 60.0)
    tb, ti = moments["bends"]["tip_back_deg"], moments["bends"]["toe_in_deg"]
    angles = _json(capsys, ["simulate", "--bends", str(tb), str(ti), "--steps", "300", "--json"])
    for key, value in moments["final"].items():
        if value is None:  # molar_to_anchorage_ratio with the fixed clamp
            assert angles["final"][key] is None, key
            continue
        assert abs(angles["final"][key] - value) <= 1e-9 * max(1.0, abs(value)), key


def test_simulate_case_flags_and_table(capsys):
    assert main(["simulate", "--steps", "200", "--friction", "0.3"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("Forward simulation")
    assert "steps_completed                    200" in text
    assert "final.tip_deg" in text and "history" not in text  # the table leaves lists out


def test_simulate_rejects_bad_input(capsys):
    assert main(["simulate", "--steps", "0"]) == 2
    assert "steps" in capsys.readouterr().err


def test_optimise_json(capsys):
    out = _json(capsys, ["optimise", "--json"])
    assert out["solver"]["success"] is True
    bends = out["bends"]
    assert (round(bends["tip_back_deg"], 2), round(bends["toe_in_deg"], 2)) == (12.70, 5.05)


def test_optimise_against_a_bound_exits_1_and_says_so(capsys):
    out = _json(capsys, ["optimise", "--max-tip-back-deg", "8", "--json"], code=1)
    assert out["solver"]["status"] == "bound_limited" and out["solver"]["success"] is False
    assert out["solver"]["active_bounds"] == ["tip_back_max_deg = 8"]
    assert abs(out["bends"]["tip_back_deg"] - 8.0) < 1e-6


def test_validate_json_and_table(capsys):
    rows = _json(capsys, ["validate", "--json"])
    assert [(r["tip_back_deg"], r["toe_in_deg"]) for r in rows] == [
        (0.0, 0.0),
        (11.5, 9.9),
        (14.2, 18.7),
    ]
    none = rows[0]
    assert (none["paper_tip_deg"], none["paper_rotation_deg"], none["paper_mesial_mm"]) == (
        9.6,
        5.4,
        4.6,
    )
    assert round(none["model_tip_deg"], 2) == 10.38 and round(none["model_mesial_mm"], 2) == 4.17
    assert main(["validate"]) == 0
    table = capsys.readouterr().out
    assert "| no bends | tip (deg) | +9.60 | +10.38 |" in table
    assert "| tip-back 14.2 / toe-in 18.7 deg | rotation (deg) | -1.50 | -13.12 |" in table


def test_validate_moment_driven_columns_match_direct_runs(capsys):
    from solver.forward.simulate import simulate
    from solver.model.case import Case

    columns = _json(capsys, ["validate", "--json", "--moments"])
    names = [c["name"] for c in columns]
    assert names[0] == "today" and "moving anchorage" in names and names[-1] == "all five"
    assert [(r["m1_Nmm"], r["m2_Nmm"]) for r in columns[0]["rows"]] == [
        (0.0, 0.0),
        (200.0, 60.0),
        (320.0, 50.0),
    ]
    assert (columns[0]["rows"][2]["fe_tip_deg"], columns[0]["rows"][2]["fe_rotation_deg"]) == (
        -4.9,
        -1.5,
    )
    # Each column is the forward model with that column's overrides (another path: angles).
    anchorage = next(c for c in columns if c["name"] == "moving anchorage")
    case = Case.model_validate(anchorage["overrides"])
    section = case.section()
    direct = simulate(
        case,
        320 / section.eiy_Nmm2 * 57.29577951308232,
        50 / section.eiz_Nmm2 * 57.29577951308232,
        history_every=1500,
    ).final
    row = anchorage["rows"][2]
    assert row["tip_deg"] == direct.tip_deg and row["rotation_deg"] == direct.rotation_deg
    assert row["anchorage_mesial_mm"] == direct.anchorage_mesial_mm < 0.0
    assert all(c["optimal_status"] == "converged" for c in columns)
    assert main(["validate"]) == 0
    text = capsys.readouterr().out
    assert "| 320 / 50 | rotation (deg) | -1.50 |" in text
    assert "| 200 / 60 | leg angles TB / TI (deg) | 11.5 / 9.9 |" in text
