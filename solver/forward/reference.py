"""Plain NumPy reference of the rollout: the same model, a second implementation.

Written independently of ``solver.forward.rollout`` (whose vector layouts it shares) and
``solver.model.bracket``: the wire compliance
comes from ``solver.model.wire.flexibility_quadrature`` (Gauss-Legendre on the centerline,
not the closed form), or, with a helix offset or the bent rest shape, from the full
quadrature of ``solver.model.centerline`` on the actual centerline (the rollout adds a difference
of two quadratures to the closed form); vectors are handled with ``np.cross`` and full 6x6
matrices (rotation matrices for the turned PDL and the anchorage frame), and the contact law
is solved per plane from the compliance system written out directly. The anchorage unit is
stepped as a second body with its own compliance. Slow (Python loop, one quadrature per
step); for checks, not for the service.

The loop's inclination and the crown's inclination (MODEL.md 3.2, 3.3) are written with
rotation matrices here: the kink ``R_x(kappa) (0, -tb, ti)``, the compliance turned into the
slot's axes as the full 6x6 ``T Cw T^T`` (``T = diag(Rs^T, Rs^T)``), the misfit and rotation
read in those axes, the slot's loads turned back with ``Rs``, and the tooth-frame angles as
``Rt^T theta``.
"""

from __future__ import annotations

import numpy as np

from solver.forward.rollout import OUTPUTS, STATE
from solver.model import parameters as prm
from solver.model.centerline import flexibility_matrix_general
from solver.model.wire import flexibility_quadrature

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


def _small_rotation(w: np.ndarray) -> np.ndarray:
    """``I + skew(w)``: the first-order rotation the model uses for accumulated rotations."""
    return np.eye(3) + np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _rot_x(angle: float) -> np.ndarray:
    """Exact rotation matrix about +x by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def simulate_reference(
    params: np.ndarray, bends_rad: np.ndarray, n_steps: int, loads: list | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(final_state, outputs (n_steps, OUTPUTS.size)) in the layouts of ``solver.forward.rollout``.

    ``loads``: a list that receives, per step taken, ``(f_molar, m_molar, f_unit, m_unit)``:
    the force (N) and moment (N mm, about the origin) on the molar and on the anchorage unit.
    """
    p = np.asarray(params, dtype=float)
    geom = prm.wire_geometry(p)
    v, b = prm.PARAMS.unpack(p), prm.BENDS.unpack(np.asarray(bends_rad, dtype=float))
    r_cr0 = v.r_cr0_mm
    kinv = v.kinv.reshape(6, 6)
    kinv_unit = np.zeros((6, 6))  # sagittal block embedded, the held motions zero
    kinv_unit[np.ix_([0, 2, 4], [0, 2, 4])] = v.anchorage_compliance.reshape(3, 3)
    a, diameter, width = v.loop_x_mm, v.loop_diameter_mm, v.bracket_width_mm
    mu, force, c0 = v.friction_coefficient, v.protraction_force_N, v.clamp_x_mm
    play_y, play_z = v.play_tip_rad, v.play_rotation_rad
    offset, bent, turns = v.helix_offset_mm, v.bent_rest_shape, v.pdl_turns_with_tooth
    kappa = v.loop_inclination_rad
    r_loop = _rot_x(kappa)
    beta = r_loop @ np.array([0.0, -b.tip_back_rad, b.toe_in_rad])
    apex = np.array([a, 0.0, 0.0]) + r_loop @ np.array([0.0, 0.0, -diameter])
    r_slot = _rot_x(-v.crown_turns_slot * v.crown_inclination_rad)
    t_slot = np.zeros((6, 6))
    t_slot[:3, :3] = t_slot[3:, 3:] = r_slot.T
    r_tooth = _rot_x(-v.crown_sets_tooth_frame * v.crown_inclination_rad)
    premolar0 = np.array([c0, -offset, 0.0])
    limit = a - 0.5 * diameter - 0.5 * width
    general = offset != 0.0 or kappa != 0.0 or (bent != 0.0 and np.any(beta != 0.0))

    u = np.zeros(3)
    theta = np.zeros(3)
    f_prev = 0.0
    u_unit = np.zeros(3)
    theta_unit = np.zeros(3)
    arm0 = -r_cr0
    out = np.zeros((n_steps, OUTPUTS.size))
    closed = False
    for k in range(n_steps):
        arm = arm0 + np.cross(theta, arm0)
        rb = r_cr0 + u + arm
        if not closed:
            # Bracket in the unit's frame: inverse small rigid motion of the unit.
            rel = rb - u_unit - np.cross(theta_unit, rb - premolar0)
            wire_point = np.array([rel[0], 0.0, 0.0])
            w0 = wire_point + np.cross(beta, wire_point - apex)
            if general:
                cw = flexibility_matrix_general(
                    rel[0],
                    c0,
                    a,
                    diameter,
                    geom.eiy_Nmm2,
                    geom.eiz_Nmm2,
                    geom.gj_Nmm2,
                    geom.ea_N,
                    offset,
                    tuple(bent * beta),
                    inclination_rad=kappa,
                )
            else:
                cw = flexibility_quadrature(rel[0], geom)
            cw = t_slot @ cw @ t_slot.T  # in the slot's axes
            psi = r_slot.T @ (theta - theta_unit - beta)
            d = r_slot.T @ (rel - w0)
            f_z, m_y = _plane(cw, 2, 4, d[2], psi[1], play_y, f_prev)
            f_y, m_z = _plane(cw, 1, 5, d[1], psi[2], play_z, f_prev)
            edges = np.array(
                [
                    f_z / 2 + m_y / width,
                    f_z / 2 - m_y / width,
                    f_y / 2 + m_z / width,
                    f_y / 2 - m_z / width,
                ]
            )
            friction = mu * np.sum(np.sqrt(edges**2 + EPS_ABS_N**2))
            r_unit = _small_rotation(theta_unit)
            f_wire = r_unit @ r_slot @ np.array([friction, f_y, f_z])
            m_wire = r_unit @ r_slot @ np.array([0.0, m_y, m_z])
            premolar = premolar0 + u_unit
            towards = premolar - rb
            pull = force * towards / np.linalg.norm(towards)
            f_t = pull - f_wire
            m_t = -m_wire
            t6 = np.zeros((6, 6))
            t6[:3, :3] = t6[3:, 3:] = _small_rotation(turns * theta)
            dq = t6 @ kinv @ t6.T @ np.concatenate([f_t, m_t + np.cross(arm, f_t)])
            f_unit = f_wire - pull
            m_unit = m_wire + np.cross(rb - premolar, f_wire)
            dq_unit = kinv_unit @ np.concatenate([f_unit, m_unit])
            u_new, theta_new = u + dq[:3], theta + dq[3:]
            u_unit_new, theta_unit_new = u_unit + dq_unit[:3], theta_unit + dq_unit[3:]
            rb_new = r_cr0 + u_new + arm0 + np.cross(theta_new, arm0)
            rel_new = rb_new - u_unit_new - np.cross(theta_unit_new, rb_new - premolar0)
            if rel_new[0] >= limit:
                closed = True
            else:
                if loads is not None:
                    loads.append(
                        (f_t, m_t + np.cross(rb, f_t), f_unit, m_unit + np.cross(premolar, f_unit))
                    )
                u, theta, f_prev, rb = u_new, theta_new, friction, rb_new
                u_unit, theta_unit = u_unit_new, theta_unit_new
        out[k] = OUTPUTS.pack(
            tip_deg=_DEG * theta[1],
            rotation_deg=-_DEG * theta[2],
            mesial_mm=rb[0],
            buccal_mm=rb[1],
            extrusion_mm=rb[2],
            net_force_N=f_t[0],
            friction_N=friction,
            closed=float(closed),
            anchorage_mesial_mm=u_unit[0],
            anchorage_extrusion_mm=u_unit[2],
            anchorage_tip_deg=_DEG * theta_unit[1],
            tip_tooth_deg=_DEG * (r_tooth.T @ theta)[1],
            rotation_tooth_deg=-_DEG * (r_tooth.T @ theta)[2],
        )
    return STATE.pack(
        u_cr_mm=u,
        theta_rad=theta,
        friction_prev_N=f_prev,
        anchorage_mm_rad=[u_unit[0], u_unit[2], theta_unit[1]],
    ), out
