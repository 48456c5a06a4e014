"""The docs say what a first user needs: which case `{}` is beside the beam table's (API.md,
VALIDATION.md), and an API-key example that works when pasted (OPERATIONS.md)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _text(name: str) -> str:
    return " ".join((ROOT / name).read_text().split())


def test_the_docs_say_which_interbracket_distance_is_which(client):
    """The API guide says which case `{}` is; the validation tables print the beam row."""
    readme = _text("docs/API.md")
    assert (
        "Every body accepts `{}` as the paper's case, the FE model's start: C = 16.1 mm" in readme
    )
    assert "| paper's base values (C = 11.5 mm, end of closure) |" in _text("docs/VALIDATION.md")
    # the figures the docs print for {} are what the service answers for {}
    said = re.search(
        r"`POST /v1/beam \{\}` gives tip ([\d.]+), rotation ([\d.]+) deg",
        _text("docs/VALIDATION.md"),
    )
    assert said, "the validation tables do not say what {} gives"
    beam = client.post("/v1/beam", json={}).json()
    assert f"{beam['tip_deg']:.2f}" == said.group(1)
    assert f"{beam['rotation_deg']:.2f}" == said.group(2)
    paper = client.post("/v1/beam", json={"case": {"brackets": {"interbracket_distance_mm": 11.5}}})
    assert f"{paper.json()['tip_deg']:.2f}" == "8.90"  # the table's row, at C = 11.5 mm


def _api_key_example() -> str:
    text = (ROOT / "docs" / "OPERATIONS.md").read_text()
    blocks = re.findall(r"```sh\n(.*?)```", text, re.S)
    return next(b for b in blocks if "LOOPBEND_API_KEY=" in b and "./dev serve &" in b)


def test_api_key_example_waits_for_readyz_before_calling():
    lines = _api_key_example().splitlines()
    started = next(i for i, line in enumerate(lines) if line.rstrip().endswith("&"))
    first_call = next(i for i, line in enumerate(lines) if "/v1/" in line)
    waits = [i for i, line in enumerate(lines) if "/readyz" in line and "until" in line]
    assert waits and started < waits[0] < first_call, lines
