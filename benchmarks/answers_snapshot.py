"""Answers of 20 random cases through the service's job functions, as JSON, to compare two
checkouts of the model bit for bit (not a benchmark of speed; not collected by pytest).

Run it in each checkout and compare the files field by field::

    PYTHONPATH=. .venv/bin/python benchmarks/answers_snapshot.py /tmp/before.json   # old tree
    PYTHONPATH=. .venv/bin/python benchmarks/answers_snapshot.py /tmp/after.json    # new tree
    cmp /tmp/before.json /tmp/after.json

Each case draws steps, force, friction, the loop's diameter and helix offset, the CR depth,
the PDL modulus, the anchorage mode, the bent rest shape, the PDL turned with the tooth and
bends as angles or moment pairs; every case is simulated and beam-estimated, every second one
optimised. Wall-clock fields and the model version are dropped.
"""

from __future__ import annotations

import json
import random
import sys

from app.services.jobs import JOBS

VOLATILE = ("timing_ms", "model_version", "wall_ms", "solver_ms", "elapsed_ms")


def random_case(rng: random.Random) -> dict:
    return {
        "steps": rng.choice([300, 800, 1500]),
        "mechanics": {
            "protraction_force_N": round(rng.uniform(1.0, 3.0), 3),
            "friction_coefficient": round(rng.uniform(0.05, 0.35), 3),
            "bent_rest_shape": rng.random() < 0.3,
        },
        "molar": {
            "cr_apical_mm": round(rng.uniform(6, 10), 3),
            "pdl_turns_with_tooth": rng.random() < 0.3,
            "pdl": {"youngs_modulus_MPa": round(rng.uniform(0.08, 0.2), 4)},
        },
        "loop": {
            "diameter_mm": round(rng.uniform(2.0, 4.0), 3),
            "helix_offset_mm": rng.choice([0.0, 0.5]),
        },
        "anchorage": {"mode": rng.choice(["fixed", "reciprocal"])},
    }


def random_bends(rng: random.Random) -> dict:
    if rng.random() < 0.5:
        return {
            "tip_back_deg": round(rng.uniform(0, 15), 3),
            "toe_in_deg": round(rng.uniform(0, 15), 3),
        }
    return {"m1_Nmm": round(rng.uniform(0, 300), 3), "m2_Nmm": round(rng.uniform(0, 100), 3)}


def strip(x):
    """``x`` without wall-clock fields and the model version."""
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items() if k not in VOLATILE and "time" not in k}
    if isinstance(x, list):
        return [strip(v) for v in x]
    return x


def main(path: str) -> None:
    rng = random.Random(20261218)
    out = []
    for i in range(20):
        case = random_case(rng)
        bends = random_bends(rng)
        sim = JOBS["simulate"]({"case": case, "bends": bends, "history_every": 250})
        opt = JOBS["optimise"]({"case": case}) if i % 2 == 0 else None
        beam = JOBS["beam"]({"case": case})
        out.append({"sim": sim, "opt": opt, "beam": beam})
    with open(path, "w") as f:
        json.dump(strip(out), f, sort_keys=True, indent=1)
    print(f"{len(out)} cases written to {path}")


if __name__ == "__main__":
    main(sys.argv[1])
