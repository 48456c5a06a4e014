"""Tangent-linear rollout against central differences of the plain rollout."""

from __future__ import annotations

import numpy as np
import pytest

from solver import parameters as prm
from solver import rollout as ro
from solver import tangent
from solver.case import Case

N = 300


@pytest.mark.parametrize("compiled", [False])
def test_directional_derivatives_match_central_differences(compiled):
    p = prm.parameter_vector(Case())
    b = np.radians([10.0, 5.0])
    nd = 3
    rng = np.random.default_rng(4)
    dp = np.zeros((p.size, nd))
    db = np.zeros((2, nd))
    dp[prm.PARAMS["friction_coefficient"], 0] = 1.0
    db[:, 1] = rng.standard_normal(2)
    dp[prm.PARAMS["kinv"], 2] = p[prm.PARAMS["kinv"]] * 0.5
    dp[prm.PARAMS["r_cr0_mm"], 2] = [0.0, 0.3, -0.7]
    select = np.zeros((N, tangent.SELECT_COLUMNS))
    steps = [1, 57, N]
    for col, s in enumerate(steps):
        select[s - 1, col] = 1.0
    values, derivs = tangent.outputs_function(N, nd, compiled)(p, b, dp, db, select)
    values, derivs = values.full(), derivs.full()
    _, d_final = tangent.final_function(N, nd, compiled)(p, b, dp, db)
    rows = [ro.OUTPUTS[q] for q in tangent.QUANTITIES]
    final0, out0 = ro.run(p, b, N)
    assert values[:, : len(steps)] == pytest.approx(out0[np.array(steps) - 1][:, rows].T, rel=1e-12)
    n_q = len(tangent.QUANTITIES)
    for d in range(nd):
        h = 1e-6
        f_up, o_up = ro.run(p + h * dp[:, d], b + h * db[:, d], N)
        f_dn, o_dn = ro.run(p - h * dp[:, d], b - h * db[:, d], N)
        fd = ((o_up - o_dn) / (2 * h))[np.array(steps) - 1][:, rows].T
        ad = derivs[n_q * d : n_q * (d + 1), : len(steps)]
        assert np.abs(ad - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1.0)
        fd_state = (f_up - f_dn) / (2 * h)
        assert np.abs(d_final.full()[:, d] - fd_state).max() <= 1e-6 * max(
            np.abs(fd_state).max(), 1.0
        )
