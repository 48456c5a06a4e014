"""The command line prints the answer's caveats under every table."""

from __future__ import annotations

import pytest

from app.cli import main


def _caveats(out: str) -> list[str]:
    lines = out.splitlines()
    start = lines.index("caveats:")
    return [line.strip() for line in lines[start + 1 :] if line.startswith("  - ")]


def test_simulate_prints_the_closure_sentence(capsys):
    assert main(["simulate", "--steps", "5000", "--history-every", "5000"]) == 0
    out = capsys.readouterr().out
    caveats = _caveats(out)
    assert any(c.startswith("- space_closed (case.steps): the space closed") for c in caveats)
    assert any(c.startswith("- bend_taken_as_zero (bends.tip_back_deg)") for c in caveats)


@pytest.mark.slow
def test_optimise_prints_the_caveats_it_refers_to(capsys):
    main(["optimise", "--steps", "5000"])
    out = capsys.readouterr().out
    assert "(see caveats)" in out and "see warnings" not in out
    assert any(c.startswith("- space_closed (case.steps):") for c in _caveats(out))


def test_beam_names_the_inputs_it_does_not_use(capsys):
    assert main(["beam"]) == 0
    caveats = _caveats(capsys.readouterr().out)
    assert any("input_unused (case.loop.distance_from_molar_bracket_mm)" in c for c in caveats)
    assert any("input_unused (case.steps)" in c for c in caveats)


def test_a_run_without_caveats_says_none(capsys):
    assert main(["simulate", "--bends", "5", "5", "--steps", "100", "--history-every", "100"]) == 0
    assert "caveats: none" in capsys.readouterr().out
