"""Bracket contact law against hand formulas and direct linear solves."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver.model.bracket import (
    ABS_EPS_N,
    DEADZONE_EPS_RAD,
    deadzone,
    edge_forces,
    friction_force,
    plane_loads,
    smooth_abs,
    softplus,
)
from solver.model.section import Section
from solver.model.wire import WireGeometry, flexibility_matrix

EPS = DEADZONE_EPS_RAD
PLAY = 0.0254  # the paper's tip play, rad


def exact_deadzone(x: float, p: float) -> float:
    return x - p if x > p else (x + p if x < -p else 0.0)


def test_softplus_is_stable_and_matches_log1p_exp():
    for z in (-800.0, -30.0, -1.0, 0.0, 1.0, 30.0, 800.0):
        expected = z + np.log1p(np.exp(-z)) if z > 0 else np.log1p(np.exp(z))
        assert softplus(z) == pytest.approx(expected, rel=1e-14, abs=1e-300)
    assert np.isfinite(softplus(1e6)) and softplus(-1e6) == 0.0


@pytest.mark.parametrize("play", [PLAY, 0.0191, 0.002])
def test_deadzone_equals_piecewise_linear_away_from_corners(play):
    # ||x| - p| >= 20 eps: the smooth corner contributes eps*log(1+e^-20) < 3e-13 rad.
    xs = np.concatenate(
        [
            np.linspace(-0.3, -play - 20 * EPS, 40),
            np.linspace(-play + 20 * EPS, play - 20 * EPS, 15),
            np.linspace(play + 20 * EPS, 0.3, 40),
        ]
    )
    for x in xs:
        assert deadzone(float(x), play) == pytest.approx(exact_deadzone(x, play), abs=1e-12)


def test_deadzone_is_odd_smooth_and_the_same_symbolically():
    x = ca.SX.sym("x")
    f = ca.Function("dz", [x], [deadzone(x, PLAY), ca.gradient(deadzone(x, PLAY), x)])
    for v in (-0.1, -PLAY, -0.01, 0.0, 0.013, PLAY, PLAY + EPS, 0.2):
        value, slope = (float(o) for o in f(v))
        assert value == pytest.approx(deadzone(v, PLAY), rel=1e-15, abs=1e-18)
        assert deadzone(-v, PLAY) == pytest.approx(-deadzone(v, PLAY), rel=1e-15, abs=1e-18)
        assert 0.0 <= slope <= 1.0
    # At the corner the smooth value is eps * log 2 (softplus(0) = log 2).
    assert deadzone(PLAY, PLAY) == pytest.approx(EPS * np.log(2.0), rel=1e-9)


def test_smooth_abs():
    assert smooth_abs(0.0) == pytest.approx(ABS_EPS_N)
    assert smooth_abs(-0.3) == pytest.approx(0.3, abs=1e-11)


def test_edge_forces_hand_formula():
    n1, n2 = edge_forces(0.4, 6.0, 4.0)
    assert (n1, n2) == pytest.approx((0.2 + 1.5, 0.2 - 1.5))


@pytest.mark.parametrize(
    "mu, width, net_force, la, ll",
    [
        (0.15, 4.0, 1.03, 7.3, 5.3),
        (0.3, 3.0, 0.7, 7.3, 5.3),
        (0.05, 5.0, 2.0, 9.0, 4.0),
    ],
)
def test_friction_in_steady_translation_is_twice_mu_n1_plus_n2(mu, width, net_force, la, ll):
    # Paper equation 1: F L1 = N1 W, F L2 = N2 W, friction 2 mu (N1 + N2); no transverse force.
    m_y, m_z = net_force * la, net_force * ll
    n1, n2 = m_y / width, m_z / width
    expected = 2.0 * mu * (n1 + n2)
    for sign_y, sign_z in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        got = friction_force(0.0, sign_z * m_z, 0.0, sign_y * m_y, width, mu)
        assert got == pytest.approx(expected, abs=4 * mu * ABS_EPS_N + 1e-12)
    # And the paper's equation 2 follows: P = F + friction gives F/P = 1/(1 + 2 mu (L1+L2)/W).
    p = net_force + expected
    assert net_force / p == pytest.approx(1.0 / (1.0 + 2.0 * mu * (la + ll) / width), rel=1e-6)


def test_friction_when_the_transverse_force_dominates():
    # |F/2| > |M/W|: both edges push the same way, sum |N| = |F| per plane.
    got = friction_force(3.0, 1.0, -2.0, 0.5, 4.0, 0.2)
    assert got == pytest.approx(0.2 * (3.0 + 2.0), abs=1e-9)


def wire_compliance(xb: float, diameter: float) -> np.ndarray:
    section = Section.from_inches(0.018, 0.025, 200.0, 0.3)
    return flexibility_matrix(xb, WireGeometry.from_section(section, 16.1, 10.5, diameter))


def random_spd3(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(3, 3))
    return a @ a.T + 0.5 * np.eye(3)


def compliance_cases():
    rng = np.random.default_rng(7)
    cases = []
    for xb, diameter in ((0.0, 3.0), (4.0, 3.0), (6.5, 2.0), (-1.0, 0.0)):
        c = wire_compliance(xb, diameter)
        cases.append(("xz", c[np.ix_([0, 2, 4], [0, 2, 4])]))
        cases.append(("xy", c[np.ix_([0, 1, 5], [0, 1, 5])]))
    cases += [("random", random_spd3(rng)) for _ in range(4)]
    return cases


@pytest.mark.parametrize("label, c3", compliance_cases())
def test_plane_loads_equal_a_direct_solve_of_the_compliance_system(label, c3):
    # c3 over (x, d, r): [ux, d, r] = c3 [Fx, F, M]. Beyond the play the wire end rotation is
    # r = psi -+ play; solve the 2x2 system for (F, M) with Fx known and compare.
    fx = 0.8
    c_dd, c_dr, c_rr, c_dx, c_rx = c3[1, 1], c3[1, 2], c3[2, 2], c3[1, 0], c3[2, 0]
    scale_r = np.sqrt(c_rr * c3[1, 1]) * 0.3 + abs(c_rx * fx)
    for d in (0.0, 0.05, -0.2):
        r_free = (c_dr * d + (c_rx * c_dd - c_dr * c_dx) * fx) / c_dd
        for excess in (0.05, -0.08, 0.3):
            psi = r_free + excess + np.sign(excess) * PLAY
            r_end = psi - np.sign(excess) * PLAY
            rhs = np.array([d - c_dx * fx, r_end - c_rx * fx])
            f_ref, m_ref = np.linalg.solve(c3[1:, 1:], rhs)
            f, m = plane_loads(d, psi, PLAY, fx, c_dd, c_dr, c_rr, c_dx, c_rx)
            assert m == pytest.approx(m_ref, rel=1e-9)
            assert f == pytest.approx(f_ref, rel=1e-9, abs=1e-12 * abs(m_ref))
        # Inside the play: no couple, the wire's free rotation stays within psi +- play.
        psi_inside = r_free + 0.5 * PLAY
        f, m = plane_loads(d, psi_inside, PLAY, fx, c_dd, c_dr, c_rr, c_dx, c_rx)
        assert abs(m) < 1e-9 * scale_r / c_rr
        f_ref = (d - c_dx * fx) / c_dd
        assert f == pytest.approx(f_ref, rel=1e-9, abs=1e-12)
        r_wire = c3[2, 1] * f + c_rx * fx
        assert abs(psi_inside - r_wire) <= PLAY
