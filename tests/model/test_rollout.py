"""CasADi rollout: precomputation, caching, closure, AD gradients, parameter layout."""

from __future__ import annotations

import numpy as np
import pytest

from solver.engine import jit
from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.case import Case
from solver.model.inputs import default_stiffness
from solver.model.wire import flexibility_matrix
from tests.model.transport import stiffness_at_bracket_by_hand

N_SHORT = 300


def test_parameter_layout_is_complete_and_named():
    assert len(prm.NAMES) == prm.N_PARAMS == sum(e.size for e in prm.PARAMS.entries)
    taken = []
    for entry in prm.PARAMS.entries:
        index = prm.PARAMS[entry.name]
        taken += [index] if isinstance(index, int) else list(range(prm.N_PARAMS))[index]
    assert sorted(taken) == list(range(prm.N_PARAMS))
    p = prm.parameter_vector(Case())
    named = prm.as_dict(p)
    assert named["clamp_x_mm"] == 16.1 and named["loop_x_mm"] == 10.5
    assert named["r_cr0_y_mm"] == -5.3 and named["r_cr0_z_mm"] == -7.3
    assert named["play_tip_rad"] == pytest.approx(0.004 * 25.4 / 4.0)
    k = default_stiffness()
    assert p[prm.PARAMS["kinv"]].reshape(6, 6) @ k == pytest.approx(np.eye(6), abs=1e-9)


def test_user_substructure_about_the_bracket_is_moved_to_the_cr():
    # The default PDL stiffness carried to the bracket by a hand-written G^T K G (not by
    # the code's stiffness_about), handed in by a caller, must give back the same inverse
    # stiffness about the CR.
    r_cr = np.array(Case().cr_position_mm())
    assert r_cr == pytest.approx([0.0, -5.3, -7.3])
    k_bracket = stiffness_at_bracket_by_hand(default_stiffness(), r_cr)
    k_bracket = 0.5 * (k_bracket + k_bracket.T)
    user = Case.model_validate({"molar": {"substructure_stiffness": k_bracket.tolist()}})
    p_user, p_default = prm.parameter_vector(user), prm.parameter_vector(Case())
    kinv = prm.PARAMS["kinv"]
    assert p_user[kinv] == pytest.approx(p_default[kinv], rel=1e-8, abs=1e-12)
    # One point load checks the hand-written transport itself: a mesial 1 N at the bracket
    # is 1 N plus the moment (0 - r_cr) x F at the CR; the bracket then moves by
    # u_cr + w x (0 - r_cr) either way.
    load = np.array([1.0, 0.0, 0.0])
    q_cr = np.linalg.solve(default_stiffness(), np.concatenate([load, np.cross(-r_cr, load)]))
    at_bracket = np.concatenate([q_cr[:3] + np.cross(q_cr[3:], -r_cr), q_cr[3:]])
    q_b = np.linalg.solve(k_bracket, np.concatenate([load, np.zeros(3)]))
    assert q_b == pytest.approx(at_bracket, rel=1e-9, abs=1e-12)


def test_compliance_cubics_reproduce_the_closed_form():
    derived = ro.derived_function()
    p = prm.parameter_vector(Case.model_validate({"loop": {"diameter_mm": 2.5}}))
    q = np.asarray(derived(p, np.zeros(2))).ravel()
    # Every needed entry is kept: the helix's offset makes the planar zeros (uy/Fx, rz/Fx)
    # non-zero; for the planar wire they evaluate to zero.
    kept = list(ro.COMPLIANCE)
    layout = ro.constants_layout()
    assert [k for k in ro.COMPLIANCE if ro.cubic_entry_name(k) in layout] == kept
    coeffs = [q[layout[ro.cubic_entry_name(k)]] for k in kept]
    for xb in (-1.5, 0.0, 2.7, 5.9, 7.0):
        cw = flexibility_matrix(xb, prm.wire_geometry(p))
        for row, k in zip(coeffs, kept, strict=True):
            i, j = ro.COMPLIANCE[k]
            value = np.polynomial.polynomial.polyval(xb, row)
            assert value == pytest.approx(cw[i, j], rel=1e-12, abs=1e-14 * abs(cw).max())


def test_step_is_lean_and_functions_are_built_once():
    # 558 before issue 21; the kink about the inclined loop's axes, the slot's own axes and
    # the two tooth-frame outputs add 46 (the rollout's speed: benchmarks/bench_coupling.py).
    assert ro.step_function().n_instructions() < 650
    assert ro.rollout_function(N_SHORT, False) is ro.rollout_function(N_SHORT, False)
    assert ro.final_angles_function(N_SHORT) is ro.final_angles_function(N_SHORT)


def test_final_angles_match_the_rollout_outputs():
    p = prm.parameter_vector(Case())
    bends = prm.bend_vector(7.0, 3.0)
    final, out = ro.rollout_function(N_SHORT, False)(p, bends)
    angles = np.asarray(ro.final_angles_function(N_SHORT)(p, bends)).ravel()
    out = np.asarray(out)
    rows = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]
    assert np.degrees(angles) == pytest.approx(out[rows, -1], rel=1e-12)
    final = np.asarray(final).ravel()
    assert angles == pytest.approx([final[4], -final[5]], rel=1e-15)


@pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")
def test_compiled_and_virtual_machine_agree():
    p = prm.parameter_vector(Case())
    bends = prm.bend_vector(12.0, 8.0)
    a = np.asarray(ro.rollout_function(N_SHORT, True)(p, bends)[1])
    b = np.asarray(ro.rollout_function(N_SHORT, False)(p, bends)[1])
    assert a == pytest.approx(b, rel=1e-12, abs=1e-12)
    assert jit.is_compiled(ro.rollout_function(N_SHORT, True))


@pytest.mark.parametrize("bends_deg", [(0.0, 0.0), (11.5, 9.9), (3.0, 17.0), (19.0, 2.0)])
def test_ad_gradient_matches_central_differences(bends_deg):
    case = Case.model_validate({"steps": N_SHORT})
    p = prm.parameter_vector(case)
    b = prm.bend_vector(*bends_deg)
    f = ro.final_angles_function(N_SHORT)
    g = ro.final_angles_jacobian_function(N_SHORT, False)
    _, jac = g(p, b)
    jac = np.asarray(jac)
    h = 1e-7  # rad; the smoothing scale of the play corners is 1e-4 rad
    fd = np.empty((2, 2))
    for k in range(2):
        step = np.zeros(2)
        step[k] = h
        up = np.asarray(f(p, b + step)).ravel()
        down = np.asarray(f(p, b - step)).ravel()
        fd[:, k] = (up - down) / (2 * h)
    scale = np.abs(fd).max()
    assert np.abs(jac - fd).max() <= 1e-5 * scale
    # Bends act against the angles they oppose (diagonal negative).
    assert jac[0, 0] < 0 and jac[1, 1] < 0


def test_space_closure_freezes_the_state_and_stays_finite():
    case = Case.model_validate(
        {"loop": {"distance_from_molar_bracket_mm": 6.0, "diameter_mm": 2.0}, "steps": 1500}
    )
    p = prm.parameter_vector(case)
    f = ro.rollout_function(1500, False)
    final, out = f(p, np.zeros(2))
    out = np.asarray(out).T
    closed = out[:, ro.OUTPUTS["closed"]]
    first = int(np.argmax(closed > 0.5))
    assert 0 < first < 1500 and np.all(closed[first:] == 1.0) and np.all(closed[:first] == 0.0)
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(np.asarray(final)))
    limit = 6.0 - 1.0 - 2.0
    assert out[first - 1, ro.OUTPUTS["mesial_mm"]] < limit
    # Frozen: kinematics after closure repeat the last step taken.
    kinematics = ro.OUTPUTS["net_force_N"]  # the columns before the forces
    frozen = out[first:, :kinematics]
    assert np.all(frozen == out[first - 1, :kinematics])
    # The gradient through a closed rollout is finite.
    _, jac = ro.final_angles_jacobian_function(1500, False)(p, prm.bend_vector(1.0, 1.0))
    assert np.all(np.isfinite(np.asarray(jac)))


def test_invalid_step_count():
    with pytest.raises(ValueError):
        ro.rollout_function(0)


def test_jit_switch_and_private_build_directory(monkeypatch, tmp_path):
    monkeypatch.setenv(jit.JIT_ENV, "0")
    assert not jit.jit_available()
    assert not jit.is_compiled(ro.rollout_function(N_SHORT))
    if not (jit.shutil.which("gcc") or jit.shutil.which("cc")):
        pytest.skip("no C compiler: the private build directory is not exercised")
    # Compiled code goes to a private temporary directory, never to the working directory.
    monkeypatch.delenv(jit.JIT_ENV)
    monkeypatch.chdir(tmp_path)
    assert jit.is_compiled(ro.rollout_function(N_SHORT + 1, True))
    assert list(tmp_path.iterdir()) == []
