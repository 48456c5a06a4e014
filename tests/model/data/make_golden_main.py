"""Writes golden_main_5212035.json: rollout outputs of main at 5212035, BEFORE issue 21's
loop and crown inclinations existed (run against that tree:
``git archive 5212035 | tar -x -C SRC; PYTHONPATH=SRC python make_golden_main.py OUT``).
Floats as ``float.hex`` so that tests/model/test_coupling.py can compare bit for bit."""

from __future__ import annotations

import json
import sys

import numpy as np

from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.case import Case

CASES = {
    "default_no_bends": ({}, 0.0, 0.0, 1500),
    "default_bends": ({}, 11.3, 1.76, 1500),
    "helix": ({"loop": {"helix_offset_mm": 0.635}}, 11.5, 9.9, 400),
    "bent_rest_shape": ({"mechanics": {"bent_rest_shape": True}}, 14.2, 18.7, 400),
    "reciprocal": ({"anchorage": {"mode": "reciprocal"}}, 5.0, 3.0, 400),
    "pdl_turns": ({"molar": {"pdl_turns_with_tooth": True}}, 8.0, 4.0, 400),
}
EVERY = 25


def main(out: str) -> None:
    golden = {}
    for name, (data, tb, ti, n) in CASES.items():
        case = Case.model_validate({**data, "steps": n})
        final, outputs = ro.rollout_function(n, compiled=False)(
            prm.parameter_vector(case), prm.bend_vector(tb, ti)
        )
        outputs = np.asarray(outputs.full()).T
        rows = list(range(EVERY - 1, n, EVERY))
        golden[name] = {
            "case": data,
            "bends_deg": [tb, ti],
            "steps": n,
            "rows": rows,
            "columns": list(ro.OUTPUTS.names),
            "outputs": [[float(v).hex() for v in outputs[r]] for r in rows],
            "final_state": [float(v).hex() for v in np.asarray(final.full()).ravel()],
        }
    with open(out, "w") as fh:
        json.dump(golden, fh, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
