"""Named vector layouts: indices, pack/unpack (NumPy and CasADi), generated documentation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.layout import Entry, Layout, components
from solver.solves import inverse

DEMO = Layout(
    "Demo",
    [
        Entry("a_mm", 3, "mm", "a vector"),
        Entry("b_N", 1, "N", "a scalar"),
        Entry("c", 2, "-", "a pair", ("c_x", "c_y")),
    ],
)


def test_indices_names_and_size_follow_the_entry_order():
    assert DEMO.size == 6
    assert DEMO["a_mm"] == slice(0, 3) and DEMO["b_N"] == 3 and DEMO["c"] == slice(4, 6)
    assert DEMO.names == ("a_mm_0", "a_mm_1", "a_mm_2", "b_N", "c_x", "c_y")


def test_component_names_run_over_the_axes_the_last_fastest():
    assert components("theta_{}", "xyz") == ("theta_x", "theta_y", "theta_z")
    assert components("k_{}{}", "xz", "xzr") == ("k_xx", "k_xz", "k_xr", "k_zx", "k_zz", "k_zr")
    assert prm.PARAMS.names[:3] == ("r_cr0_x_mm", "r_cr0_y_mm", "r_cr0_z_mm")
    kinv = prm.PARAMS.names[prm.PARAMS["kinv"]]
    assert kinv[:7] == ("kinv_00", "kinv_01", "kinv_02", "kinv_03", "kinv_04", "kinv_05", "kinv_10")


def test_pack_and_unpack_round_trip_numpy_and_casadi():
    v = DEMO.pack(a_mm=[1.0, 2.0, 3.0], b_N=4.0, c=np.array([5.0, 6.0]))
    assert v.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    got = DEMO.unpack(v)
    assert got.a_mm.tolist() == [1.0, 2.0, 3.0] and got.b_N == 4.0 and got.c.tolist() == [5, 6]
    x = ca.SX.sym("x", DEMO.size)
    sym = DEMO.unpack(x)
    f = ca.Function("f", [x], [DEMO.join(a_mm=2 * sym.a_mm, b_N=sym.b_N + 1, c=sym.c)])
    assert np.asarray(f(v)).ravel().tolist() == [2.0, 4.0, 6.0, 5.0, 5.0, 6.0]


def test_pack_rejects_missing_unknown_and_wrongly_sized_values():
    with pytest.raises(ValueError, match="missing"):
        DEMO.pack(a_mm=[1, 2, 3], b_N=1.0)
    with pytest.raises(ValueError, match="unknown"):
        DEMO.pack(a_mm=[1, 2, 3], b_N=1.0, c=[1, 2], d=0.0)
    with pytest.raises(ValueError, match="values"):
        DEMO.pack(a_mm=[1, 2], b_N=1.0, c=[1, 2])
    with pytest.raises(ValueError, match="twice"):
        Layout("Bad", [Entry("a"), Entry("a")])


def test_an_added_entry_moves_the_ones_after_it():
    wider = Layout("Demo+", [*DEMO.entries[:1], Entry("new", 2), *DEMO.entries[1:]])
    assert wider["b_N"] == DEMO["b_N"] + 2 and wider.size == DEMO.size + 2


def test_module_docs_carry_the_generated_tables():
    for layout, module in (
        (prm.PARAMS, prm),
        (prm.BENDS, prm),
        (ro.STATE, ro),
        (ro.OUTPUTS, ro),
        (inverse.NLP_PARAMS, inverse),
    ):
        assert layout.table() in module.__doc__
    rows = prm.PARAMS.table().splitlines()[3:-1]
    assert [r.split()[1] for r in rows] == [e.name for e in prm.PARAMS.entries]


def test_parameter_vector_named_view_matches_the_case():
    case = Case()
    p = prm.PARAMS.unpack(prm.parameter_vector(case))
    assert p.loop_x_mm == case.loop.distance_from_molar_bracket_mm
    assert p.protraction_force_N == case.mechanics.protraction_force_N
    assert p.r_cr0_mm.tolist() == list(case.cr_position_mm())
    assert inverse.NLP_PARAMS["params"] == slice(0, prm.PARAMS.size)
