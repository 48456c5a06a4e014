"""The loopbend command line. The digits below are regression pins of the model's output as
docs/VALIDATION.md prints it, not validation (that is tests/model/test_paper_validation.py)."""

from __future__ import annotations

import json

from app.cli import main


def test_beam_json(capsys):
    assert main(["beam", "--interbracket-mm", "11.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert round(out["tip_deg"], 2) == 8.90
    assert round(out["rotation_deg"], 2) == 3.50


def test_beam_flags_change_the_case(capsys):
    assert main(["beam", "--interbracket-mm", "11.5", "--friction", "0.3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert round(out["net_force_ratio"], 3) == 0.346


def test_beam_rejects_bad_input(capsys):
    assert main(["beam", "--force-N", "-1"]) == 2
    assert "protraction_force_N" in capsys.readouterr().err


def test_beam_table(capsys):
    assert main(["beam"]) == 0
    assert "tip_deg" in capsys.readouterr().out
