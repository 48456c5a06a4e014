"""Plain NumPy reference of the rollout: the same model, a second implementation.

Written independently of ``solver.rollout`` (whose vector layouts it shares) and
``solver.bracket``: the wire compliance
comes from ``solver.wire.flexibility_quadrature`` (Gauss-Legendre on the centerline,
not the closed form), vectors are handled with ``np.cross`` and full 6x6 matrices, and
the contact law is solved per plane from the compliance system written out directly.
Slow (Python loop, one quadrature per step); for checks, not for the service.
"""

from __future__ import annotations

import numpy as np

from solver import parameters as prm
from solver.rollout import OUTPUTS, STATE
from solver.wire import flexibility_quadrature

EPS_PLAY_RAD = 1e-4
EPS_ABS_N = 1e-6
_DEG = np.degrees(1.0)


def _softplus(z: float) -> float:
    return float(np.logaddexp(0.0, z))


def _deadzone(x: float, play: float) -> float:
    e = EPS_PLAY_RAD
    return e * (_softplus((x - play) / e) - _softplus((-x - play) / e))


def _plane(
    cw: np.ndarray, i_d: int, i_r: int, d: float, psi: float, play: float, fx: float
) -> tuple[float, float]:
    """(F, M) on the wire: the wire end obeys ``[d; r] = C2 [F; M] + C[[d, r], 0] Fx``."""
    c2 = cw[np.ix_([i_d, i_r], [i_d, i_r])]
    cx = cw[[i_d, i_r], 0]
    # Rotation with M = 0: from the first row F0 = (d - cx_d Fx) / c_dd.
    f0 = (d - cx[0] * fx) / c2[0, 0]
    r_free = c2[1, 0] * f0 + cx[1] * fx
    # With the couple M the end rotation is r_free + M / k_eff (Schur complement).
    schur = c2[1, 1] - c2[1, 0] * c2[0, 1] / c2[0, 0]
    m = _deadzone(psi - r_free, play) / schur
    f = (d - c2[0, 1] * m - cx[0] * fx) / c2[0, 0]
    return f, m


def simulate_reference(
    params: np.ndarray, bends_rad: np.ndarray, n_steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """(final_state, outputs (n_steps, OUTPUTS.size)) in the layouts of ``solver.rollout``."""
    p = np.asarray(params, dtype=float)
    geom = prm.wire_geometry(p)
    v, b = prm.PARAMS.unpack(p), prm.BENDS.unpack(np.asarray(bends_rad, dtype=float))
    r_cr0 = v.r_cr0_mm
    kinv = v.kinv.reshape(6, 6)
    a, diameter, width = v.loop_x_mm, v.loop_diameter_mm, v.bracket_width_mm
    mu, force, c0 = v.friction_coefficient, v.protraction_force_N, v.clamp_x_mm
    play_y, play_z = v.play_tip_rad, v.play_rotation_rad
    beta = np.array([0.0, -b.tip_back_rad, b.toe_in_rad])
    apex = np.array([a, 0.0, -diameter])
    premolar = np.array([c0, 0.0, 0.0])
    limit = a - 0.5 * diameter - 0.5 * width

    u = np.zeros(3)
    theta = np.zeros(3)
    f_prev = 0.0
    arm0 = -r_cr0
    out = np.zeros((n_steps, OUTPUTS.size))
    closed = False
    for k in range(n_steps):
        arm = arm0 + np.cross(theta, arm0)
        rb = r_cr0 + u + arm
        if not closed:
            wire_point = np.array([rb[0], 0.0, 0.0])
            w0 = wire_point + np.cross(beta, wire_point - apex)
            cw = flexibility_quadrature(rb[0], geom)
            f_z, m_y = _plane(cw, 2, 4, rb[2] - w0[2], theta[1] - beta[1], play_y, f_prev)
            f_y, m_z = _plane(cw, 1, 5, rb[1] - w0[1], theta[2] - beta[2], play_z, f_prev)
            edges = np.array(
                [
                    f_z / 2 + m_y / width,
                    f_z / 2 - m_y / width,
                    f_y / 2 + m_z / width,
                    f_y / 2 - m_z / width,
                ]
            )
            friction = mu * np.sum(np.sqrt(edges**2 + EPS_ABS_N**2))
            towards = premolar - rb
            f_t = force * towards / np.linalg.norm(towards) - np.array([friction, f_y, f_z])
            m_t = -np.array([0.0, m_y, m_z])
            dq = kinv @ np.concatenate([f_t, m_t + np.cross(arm, f_t)])
            u_new, theta_new = u + dq[:3], theta + dq[3:]
            rb_new = r_cr0 + u_new + arm0 + np.cross(theta_new, arm0)
            if rb_new[0] >= limit:
                closed = True
            else:
                u, theta, f_prev, rb = u_new, theta_new, friction, rb_new
        out[k] = OUTPUTS.pack(
            tip_deg=_DEG * theta[1],
            rotation_deg=-_DEG * theta[2],
            mesial_mm=rb[0],
            buccal_mm=rb[1],
            extrusion_mm=rb[2],
            net_force_N=f_t[0],
            friction_N=friction,
            closed=float(closed),
        )
    return STATE.pack(u_cr_mm=u, theta_rad=theta, friction_prev_N=f_prev), out
