"""The command line answers a bad input with one line and exit status 2, never a traceback."""

from __future__ import annotations

import json

import pytest

from app.cli import main


@pytest.mark.parametrize(
    "text,words",
    [
        ("{bad", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"mechanics": 3}', "mechanics must be a JSON object"),
    ],
)
def test_malformed_case_json_is_one_line_and_exit_2(capsys, text, words):
    assert main(["beam", "--case-json", text, "--force-N", "1.5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --case-json"), err
    assert words in err and "Traceback" not in err


def test_wire_size_flags_change_the_section(capsys):
    assert main(["beam", "--interbracket-mm", "11.5", "--json"]) == 0
    base = json.loads(capsys.readouterr().out)
    assert (
        main(
            [
                "beam",
                "--interbracket-mm",
                "11.5",
                "--wire-height-in",
                "0.019",
                "--wire-width-in",
                "0.025",
                "--json",
            ]
        )
        == 0
    )
    taller = json.loads(capsys.readouterr().out)
    # paper eq. 3 to 5: the tip goes as 1/Iy = 12/(b w^3), the rotation as 1/Iz and 1/Ip,
    # both proportional to 1/w (w = the height)
    assert taller["tip_deg"] / base["tip_deg"] == pytest.approx((0.018 / 0.019) ** 3, rel=1e-12)
    assert taller["rotation_deg"] / base["rotation_deg"] == pytest.approx(0.018 / 0.019, rel=1e-12)


def test_wire_larger_than_the_slot_is_refused(capsys):
    assert main(["beam", "--wire-height-in", "0.022"]) == 2
    assert "wire.height_in" in capsys.readouterr().err


@pytest.mark.parametrize(
    "name,extra,words",
    [
        ("plot.jpg", [], "'.jpg'"),
        ("plot", [], "(none)"),
        ("plot.svg", ["--format", "png"], "does not match"),
    ],
)
def test_plot_refuses_a_file_name_it_cannot_honour(capsys, tmp_path, name, extra, words):
    out = tmp_path / name
    assert main(["plot", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and words in err, err
    assert not out.exists()


def test_plot_writes_what_the_suffix_says(capsys, tmp_path):
    out = tmp_path / "run.svg"
    assert main(["plot", "--out", str(out), "--steps", "200"]) == 0
    assert out.read_bytes().lstrip().startswith(b"<?xml")
    assert f"wrote {out} (svg" in capsys.readouterr().out


def test_openapi_says_what_it_wrote(capsys, tmp_path):
    out = tmp_path / "spec.json"
    assert main(["openapi", "-o", str(out)]) == 0
    spec = json.loads(out.read_text())
    said = capsys.readouterr().out
    assert said.startswith(f"wrote {out} ") and f"{len(spec['paths'])} paths" in said, said
