"""Sweeps (solver.studies.sweep): rows, rejected cases, and the Dask run against the local one."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from solver.forward.simulate import simulate
from solver.model.case import Case
from solver.studies import sweep

RANDOM_2000 = {
    "case": {"steps": 600},
    "vary": {
        "mechanics.friction_coefficient": {"start": 0.1, "stop": 0.3},
        "bends.tip_back_deg": {"start": 0.0, "stop": 20.0},
        "bends.toe_in_deg": {"start": 0.0, "stop": 15.0},
        "loop.diameter_mm": [0.0, 3.0, 11.0],  # 11 mm is above the field's limit: error rows
    },
    "sampling": "random",
    "samples": 2000,
    "seed": 11,
}


def test_cartesian_rows_are_every_combination_in_order():
    spec = sweep.SweepSpec.model_validate(
        {
            "vary": {
                "mechanics.friction_coefficient": [0.1, 0.3],
                "bends.tip_back_deg": {"start": 0.0, "stop": 10.0, "step": 5.0},
            }
        }
    )
    assert spec.row_count() == 6
    assert spec.rows() == [
        {"mechanics.friction_coefficient": mu, "bends.tip_back_deg": tb}
        for mu in (0.1, 0.3)
        for tb in (0.0, 5.0, 10.0)
    ]


def test_random_rows_are_reproducible_and_inside_the_ranges():
    spec = sweep.SweepSpec.model_validate({**RANDOM_2000, "samples": 50})
    rows = spec.rows()
    assert rows == sweep.SweepSpec.model_validate({**RANDOM_2000, "samples": 50}).rows()
    assert rows != sweep.SweepSpec.model_validate({**RANDOM_2000, "samples": 50, "seed": 12}).rows()
    assert all(0.1 <= r["mechanics.friction_coefficient"] <= 0.3 for r in rows)
    assert {r["loop.diameter_mm"] for r in rows} <= {0.0, 3.0, 11.0}


def test_each_row_is_the_forward_run_of_its_case():
    spec = sweep.SweepSpec.model_validate(
        {
            "case": {"steps": 800},
            "bends": {"m1_Nmm": 200.0},
            "vary": {
                "mechanics.friction_coefficient": [0.1, 0.25],
                "bends.m2_Nmm": [0.0, 60.0],
                "steps": [300, 800],
            },
        }
    )
    table = sweep.run(spec, batch_size=3)
    assert table["row"] == list(range(8))
    for i, row in enumerate(spec.rows()):
        case = Case.model_validate(
            {
                "steps": row["steps"],
                "mechanics": {"friction_coefficient": row["mechanics.friction_coefficient"]},
            }
        )
        run = simulate(
            case,
            history_every=case.steps,
            m1_Nmm=200.0,
            m2_Nmm=row["bends.m2_Nmm"],
        )
        assert table["error"][i] is None
        assert table["tip_back_deg"][i] == pytest.approx(run.tip_back_deg, abs=1e-12)
        for name in ("tip_deg", "rotation_deg", "mesial_mm", "net_force_N", "friction_N"):
            assert abs(table[name][i] - getattr(run.final, name)) <= 1e-9
        assert table["steps_completed"][i] == run.steps_completed


def test_a_rejected_case_gets_an_error_row_and_the_sweep_goes_on():
    spec = sweep.SweepSpec.model_validate(
        {"vary": {"loop.diameter_mm": [3.0, 11.0], "molar.pdl.youngs_modulus_MPa": [0.13, 0.01]}}
    )
    table = sweep.run(spec)
    errors = dict(
        zip(
            map(
                tuple,
                ([r["loop.diameter_mm"], r["molar.pdl.youngs_modulus_MPa"]] for r in spec.rows()),
            ),
            table["error"],
            strict=True,
        )
    )
    assert errors[(3.0, 0.13)] is None
    assert "loop.diameter_mm" in errors[(11.0, 0.13)]
    assert "diverge" in errors[(3.0, 0.01)]  # valid input, but the step rule diverges
    i = table["error"].index(errors[(3.0, 0.01)])
    assert table["tip_deg"][i] is None and table["tip_back_deg"][i] == 0.0


@pytest.mark.parametrize(
    "bad, field",
    [
        ({"vary": {"mechanics.frictio": [0.1]}}, "vary"),
        ({"vary": {"loop.diameter_mm": []}}, "vary"),
        ({"bends": {"tip_back_deg": 1.0, "m1_Nmm": 3.0}}, ""),
        ({"sampling": "random"}, ""),
        ({"vary": {"steps": {"start": 1.0, "stop": 5.0}}}, ""),
        ({"vary": {"steps": {"start": 5.0, "stop": 1.0, "num": 2}}}, "vary"),
    ],
)
def test_bad_specs_are_refused(bad: dict, field: str):
    with pytest.raises(ValidationError) as info:
        sweep.SweepSpec.model_validate(bad)
    assert info.value.errors()[0]["loc"][:1] == ((field,) if field else ())


@pytest.mark.slow
def test_two_thousand_cases_on_a_local_cluster_equal_the_local_run():
    pytest.importorskip("distributed")
    from solver.studies import sweep_dask

    spec = sweep.SweepSpec.model_validate(RANDOM_2000)
    local = sweep.run(spec)
    remote = sweep_dask.run(spec, "local", workers=2, batch_size=250)
    assert len(local["row"]) == 2000
    assert 0 < sum(e is not None for e in local["error"]) < 2000
    assert remote == local
