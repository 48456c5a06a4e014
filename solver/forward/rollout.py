"""Forward rollout over the paper's remodelling steps as CasADi functions (MODEL.md 3.3-3.6).

Built once per process and step count, evaluated many times. Inputs of every function:
``params`` (``solver.model.parameters.PARAMS``) and ``bends_rad``
(``solver.model.parameters.BENDS``).

State (``STATE``, tabled below): CR displacement, accumulated small rotation vector and the
friction of the previous step; the rollout starts from zero. One step:

1. arm ``e = e0 + theta x e0`` with ``e0 = r_b0 - r_cr0``; bracket ``r_b = r_cr0 + u_cr + e``.
2. wire compliance ``Cw(xb)``, ``xb = r_b[0]`` (closed form of ``solver.model.wire``; exactly a
   cubic in ``xb`` whose coefficients are computed once per evaluation, outside the steps);
   unloaded bent wire ``w0 = (xb,0,0) + beta x ((xb,0,0) - (a,0,-D))``.
3. per plane, contact loads on the wire (``solver.model.bracket.plane_loads``) with the axial
   load ``Fx = friction_prev`` and friction ``mu sum |N|`` over the four edge forces.
4. loads on the tooth at the bracket ``F_t = P unit((C0,0,0) - r_b) + (-friction, -Fy, -Fz)``,
   ``M_t = (0, -My, -Mz)``, moved to the CR: ``M_cr = M_t + e x F_t``.
5. ``dq = Kinv [F_t; M_cr]``; ``u_cr += dq[:3]``, ``theta += dq[3:]``.

Space closure: a step whose result would put the bracket against the loop
(``xb + W/2 >= a - D/2``) is not taken; the state stays frozen (finite, no NaN) and the
``closed`` output is 1 from that step on.

Per-step outputs: ``OUTPUTS`` (tabled below), after the update.

Build: one SX step (about 400 instructions) on a constants vector computed once per
evaluation (``derived_function``, layout ``constants_layout()``); ``solver.engine.steps.roll``
(a ``mapaccum`` over chunks of steps, nested in one over the chunks); cached per process and
step count. Compiled or not as ``solver.engine.jit`` decides.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from solver.engine import steps
from solver.engine.jit import build_function, is_compiled, jit_available, mark_compiled
from solver.model import parameters as prm
from solver.model.bends import bend_rotation_rad, unloaded_offset_mm
from solver.model.bracket import friction_force, plane_loads
from solver.model.centerline import flexibility_entries_general
from solver.model.layout import Entry, Layout, components
from solver.model.wire import flexibility_entries

STATE = Layout(
    "Rollout state",
    [
        Entry("u_cr_mm", 3, "mm", "displacement of the CR point", components("u_cr_{}", "xyz")),
        Entry(
            "theta_rad",
            3,
            "rad",
            "accumulated small rotation vector",
            components("theta_{}", "xyz"),
        ),
        Entry("friction_prev_N", 1, "N", "friction of the previous step"),
        Entry(
            "anchorage_mm_rad",
            3,
            "mm, mm, rad",
            "anchorage unit's sagittal motion at the clamp "
            "point: x and z displacement, rotation about y (the midline symmetry holds the rest)",
            ("anchorage_x_mm", "anchorage_z_mm", "anchorage_theta_y_rad"),
        ),
    ],
)
"""Layout of the rollout state (starts from zero)."""

OUTPUTS = Layout(
    "Rollout per-step outputs",
    [
        Entry("tip_deg", 1, "deg", "tip, + mesial crown"),
        Entry("rotation_deg", 1, "deg", "rotation, + mesial-in (minus the rotation about z)"),
        Entry("mesial_mm", 1, "mm", "bracket position x, + mesial"),
        Entry("buccal_mm", 1, "mm", "bracket position y, + buccal"),
        Entry("extrusion_mm", 1, "mm", "bracket position z, + occlusal"),
        Entry("net_force_N", 1, "N", "net mesial force on the tooth"),
        Entry("friction_N", 1, "N", "wire-slot friction"),
        Entry(
            "anchorage_mesial_mm",
            1,
            "mm",
            "anchorage unit's movement at the premolar bracket "
            "along x, + mesial, - distal (anchorage loss)",
        ),
        Entry(
            "anchorage_extrusion_mm",
            1,
            "mm",
            "anchorage unit's movement at the premolar bracket along z, + occlusal",
        ),
        Entry(
            "anchorage_tip_deg",
            1,
            "deg",
            "anchorage unit's rotation about y, + mesial crown "
            "(towards the midline), - distal (into the space)",
        ),
        Entry(
            "tip_tooth_deg",
            1,
            "deg",
            "tip about the tooth's own buccolingual axis (the occlusal y turned by the crown "
            "inclination about x), + mesial crown",
        ),
        Entry(
            "rotation_tooth_deg",
            1,
            "deg",
            "rotation about the tooth's own long axis, + mesial-in (minus the component)",
        ),
        Entry("closed", 1, "0/1", "1 from the step that would close the space on"),
    ],
)
"""Layout of one column of the rollout outputs (after the step's update)."""

STATE_NAMES = STATE.names
N_STATE = STATE.size
OUTPUT_NAMES = OUTPUTS.names
N_OUTPUT = OUTPUTS.size

__doc__ = OUTPUTS.document(STATE.document(__doc__))

# Compliance entries the contact law needs: name -> (row, column) of Cw, ordered
# xz plane (uz/Fz, uz/My, ry/My, uz/Fx, ry/Fx), then xy plane (uy/Fy, uy/Mz, rz/Mz, uy/Fx, rz/Fx).
COMPLIANCE = {
    "uz_Fz": (2, 2),
    "uz_My": (2, 4),
    "ry_My": (4, 4),
    "uz_Fx": (2, 0),
    "ry_Fx": (4, 0),
    "uy_Fy": (1, 1),
    "uy_Mz": (1, 5),
    "rz_Mz": (5, 5),
    "uy_Fx": (1, 0),
    "rz_Fx": (5, 0),
}
COMPLIANCE_ENTRIES = tuple(COMPLIANCE.values())
"""In the slot's own axes (turned about x by ``solver.model.parameters.slot_roll_rad``; the
global axes when the slot is not turned)."""

# Global entries the slot-frame ones are turned from: the (uy, uz, ry, rz) block and its
# axial column (the x row and column do not turn about x).
GLOBAL_ENTRIES = (
    (1, 1), (1, 2), (2, 2), (1, 4), (1, 5), (2, 4), (2, 5), (4, 4), (4, 5), (5, 5),
    (1, 0), (2, 0), (4, 0), (5, 0),
)  # fmt: skip


def _slot_rows(c, s) -> dict[int, tuple[tuple[int, object], ...]]:
    """Rows of ``T = R_x(alpha)^T`` per dof: slot-frame dof = sum coefficient * global dof."""
    return {
        0: ((0, 1.0),),
        1: ((1, c), (2, s)),
        2: ((1, -s), (2, c)),
        4: ((4, c), (5, s)),
        5: ((4, -s), (5, c)),
    }


def _turned_entry(g: dict, rows: dict, i: int, j: int):
    """``(T C T^T)_ij`` from the global entries ``g`` (symmetric, keyed as GLOBAL_ENTRIES)."""
    total = 0.0
    for gi, ci in rows[i]:
        for gj, cj in rows[j]:
            key = (gi, gj) if (gi, gj) in g else (gj, gi)
            total = total + ci * cj * g[key]
    return total


def cubic_entry_name(name: str) -> str:
    """Constants-layout entry holding the cubic of compliance entry ``name``."""
    return f"cw_{name}_cubic"


_CUBIC_NODES = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
_VANDERMONDE_INV = np.linalg.inv(np.vander(_CUBIC_NODES, 4, increasing=True))
_DEG = 180.0 / math.pi


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    )


@lru_cache(maxsize=1)
def _general_entries_function() -> ca.Function:
    """``(xb, shape, offset, beta, inclination) -> the GLOBAL_ENTRIES`` of
    ``solver.model.centerline`` as one SX function (built once; calling it inlines it, which
    is much faster than re-tracing the quadrature in Python). ``shape`` = (C0, a, D, EIy,
    EIz, GJ, EA)."""
    xb = ca.SX.sym("xb")
    shape = ca.SX.sym("shape", 7)
    offset = ca.SX.sym("offset")
    beta = ca.SX.sym("beta", 3)
    inclination = ca.SX.sym("inclination")
    values = flexibility_entries_general(
        xb,
        *[shape[k] for k in range(7)],
        offset,
        [beta[k] for k in range(3)],
        GLOBAL_ENTRIES,
        inclination_rad=inclination,
    )
    out = ca.vertcat(*[values[e] for e in GLOBAL_ENTRIES])
    return ca.Function("centerline_entries", [xb, shape, offset, beta, inclination], [out])


def _cubic_coefficients(p: ca.SX, bends: ca.SX) -> tuple[list[ca.SX | None], ...]:
    """Per needed entry: coefficients ``(k0..k3)`` of ``Cw_ij(xb) = sum k_n xb^n``, or None.

    ``Cw`` is exactly cubic in ``xb`` (lever arms linear in ``xb``, straight length linear in
    ``xb``); interpolating at ``xb = a * (0, 1/3, 2/3, 1)`` recovers it. The planar closed form
    (``solver.model.wire``) plus the helix and bent-centerline correction: the Gauss quadrature of
    ``solver.model.centerline`` on the actual centerline minus the same quadrature on the planar
    one, which is exactly zero for a zero offset and a zero loop inclination with the bent rest
    shape off (or no bends). The entries are then turned into the slot's own axes (the slot
    turned with the crown, ``T Cw T^T``, ``T = R_x(alpha)^T``; the identity for alpha = 0).
    ``None`` marks an entry that is structurally zero (symmetry), dropped from the step.
    """
    geom = prm.wire_geometry(p)
    v = prm.PARAMS.unpack(p)
    a = v.loop_x_mm
    b = prm.BENDS.unpack(bends)
    ck, sk = ca.cos(v.loop_inclination_rad), ca.sin(v.loop_inclination_rad)
    beta = bend_rotation_rad(b.tip_back_rad, b.toe_in_rad, ck, sk)
    beta_g = [v.bent_rest_shape * beta[k] for k in range(3)]
    roll = prm.slot_roll_rad(p)
    rows = _slot_rows(ca.cos(roll), ca.sin(roll))
    shape = ca.vertcat(
        v.clamp_x_mm, a, v.loop_diameter_mm, v.eiy_Nmm2, v.eiz_Nmm2, v.gj_Nmm2, v.ea_N
    )
    general = _general_entries_function()
    samples = []
    for t in _CUBIC_NODES:
        xb = a * float(t)
        closed = flexibility_entries(xb, geom)
        actual = general(xb, shape, v.helix_offset_mm, ca.vertcat(*beta_g), v.loop_inclination_rad)
        planar = general(xb, shape, 0.0, ca.DM.zeros(3), 0.0)
        g = {
            (i, j): closed[i][j] + (actual[k] - planar[k])
            for k, (i, j) in enumerate(GLOBAL_ENTRIES)
        }
        samples.append({(i, j): _turned_entry(g, rows, i, j) for i, j in COMPLIANCE.values()})
    out = []
    for i, j in COMPLIANCE.values():
        values = ca.vertcat(*[ca.SX(s[(i, j)]) for s in samples])
        if all(values[k].is_zero() for k in range(4)):
            out.append(None)
            continue
        in_t = ca.mtimes(ca.DM(_VANDERMONDE_INV), values)
        out.append([in_t[0], in_t[1] / a, in_t[2] / (a * a), in_t[3] / (a * a * a)])
    return tuple(out)


def _horner(coeffs: list[ca.SX] | None, x: ca.SX) -> ca.SX | float:
    if coeffs is None:
        return 0.0
    return coeffs[0] + x * (coeffs[1] + x * (coeffs[2] + x * coeffs[3]))


_PASSED_FIRST = (
    "r_cr0_mm", "loop_x_mm", "tip_back_rad", "toe_in_rad", "play_tip_rad", "play_rotation_rad",
    "bracket_width_mm", "friction_coefficient", "protraction_force_N", "clamp_x_mm",
)  # fmt: skip
_PASSED_LAST = ("kinv", "helix_offset_mm", "pdl_turns_with_tooth", "anchorage_compliance")
PASSED = (*_PASSED_FIRST, "loop_diameter_mm", *_PASSED_LAST)
"""Parameters and bends the constants carry unchanged (the constants' order: the first ones,
the closure limit, the loop diameter, the angles, the cubics, the last ones)."""


def _passed(name: str) -> Entry:
    """A parameter or bend that the constants carry unchanged: its own entry."""
    return (prm.BENDS if name in prm.BENDS else prm.PARAMS).entry(name)


def _constants_layout(kept: list[str]) -> Layout:
    """Layout of the per-evaluation constants; ``kept``: compliance entries not zero. The
    entries of :data:`PASSED` are the parameters' and bends' own."""
    return Layout(
        "Rollout constants",
        [
            *map(_passed, _PASSED_FIRST),
            Entry("closure_limit_mm", 1, "mm", "largest bracket x before it meets the loop"),
            _passed("loop_diameter_mm"),
            Entry("loop_inclination_cos_sin", 2, "-", "cos, sin of the loop's inclination"),
            Entry("slot_roll_cos_sin", 2, "-", "cos, sin of the slot's turn about x"),
            Entry("tooth_frame_cos_sin", 2, "-", "cos, sin of the tooth frame's turn about x"),
            *[
                Entry(
                    cubic_entry_name(k),
                    4,
                    "mm/N, 1/N, rad/(N mm) per mm^n",
                    f"coefficients k0..k3 of Cw {k} as a cubic in xb",
                )
                for k in kept
            ],
            *map(_passed, _PASSED_LAST),
        ],
    )


class StepFunctions(NamedTuple):
    """The rollout's building blocks, built once per process (:func:`step_functions`)."""

    derived: ca.Function
    """``(params, bends_rad) -> constants``: everything of a step that is not state."""
    step: ca.Function
    """``(state, constants) -> (state_next, outputs)``: one step on the constants."""
    step_jacobian: ca.Function
    """``(state, constants) -> jacobian``: of the untaken step map w.r.t. the state."""
    constants: Layout
    """Layout of the constants vector."""


def _derived(p: ca.SX, bends: ca.SX) -> tuple[ca.Function, Layout]:
    """The per-evaluation constants as a function of ``(params, bends_rad)``, and their layout
    (which compliance cubics are kept depends on the structure, not on values)."""
    cubics = dict(zip(COMPLIANCE, _cubic_coefficients(p, bends), strict=True))
    kept = [k for k, c in cubics.items() if c is not None]
    constants = _constants_layout(kept)
    given = {**prm.PARAMS.unpack_dict(p), **prm.BENDS.unpack_dict(bends)}
    derived_expr = constants.join(
        {name: given[name] for name in PASSED},
        closure_limit_mm=prm.closure_limit_mm(p),
        loop_inclination_cos_sin=_cos_sin(given["loop_inclination_rad"]),
        slot_roll_cos_sin=_cos_sin(prm.slot_roll_rad(p)),
        tooth_frame_cos_sin=_cos_sin(prm.tooth_frame_rad(p)),
        **{cubic_entry_name(k): ca.vertcat(*cubics[k]) for k in kept},
    )
    derived = ca.Function(
        "rollout_constants", [p, bends], [derived_expr], ["params", "bends_rad"], ["constants"]
    )
    return derived, constants


def _cos_sin(angle: ca.SX) -> ca.SX:
    return ca.vertcat(ca.cos(angle), ca.sin(angle))


def _to_slot(cs: ca.SX, y: ca.SX, z: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Global (y, z) components in the slot's axes (``R_x(alpha)^T``; ``cs`` = cos, sin)."""
    return cs[0] * y + cs[1] * z, cs[0] * z - cs[1] * y


def _from_slot(cs: ca.SX, y: ca.SX, z: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Slot-frame (y, z) components in the global axes (``R_x(alpha)``)."""
    return cs[0] * y - cs[1] * z, cs[1] * y + cs[0] * z


class _Contact(NamedTuple):
    """Where the bracket is and what the wire does there (step items 1 to 3)."""

    e0: ca.SX  # arm from the CR to the bracket before movement, mm
    e: ca.SX  # the arm now, mm
    rb: ca.SX  # bracket position, mm
    clamp0: ca.SX  # premolar clamp before the anchorage moves, mm
    f_w: ca.SX  # force of the bracket on the wire, global frame, N
    m_w: ca.SX  # couple of the bracket on the wire, global frame, N mm
    friction: ca.SX  # wire-slot friction, N


def _contact(c, s) -> _Contact:
    """Bracket position, wire compliance at it, contact loads and friction (MODEL.md 3.3)."""
    r0, theta, u = c.r_cr0_mm, s.theta_rad, s.u_cr_mm
    sag = s.anchorage_mm_rad
    u_a = ca.vertcat(sag[0], 0.0, sag[1])
    th_a = ca.vertcat(0.0, sag[2], 0.0)
    e0 = -r0
    e = e0 + _cross(theta, e0)
    rb = r0 + u + e
    # The bracket in the anchorage unit's frame (the wire's frame), first order in th_a.
    clamp0 = ca.vertcat(c.clamp_x_mm, -c.helix_offset_mm, 0.0)
    rel = rb - u_a - _cross(th_a, rb - clamp0)
    xb = rel[0]
    cw = {k: _horner(_cubic_of(c, k), xb) for k in COMPLIANCE}
    ck, sk = c.loop_inclination_cos_sin[0], c.loop_inclination_cos_sin[1]
    beta = bend_rotation_rad(c.tip_back_rad, c.toe_in_rad, ck, sk)  # about the loop's axes
    w0 = unloaded_offset_mm(xb, c.loop_x_mm, c.loop_diameter_mm, beta, ck, sk)  # y, z used
    # Misfit and rotation in the slot's own axes (turned with the crown; else global).
    slot = c.slot_roll_cos_sin
    d_y, d_z = _to_slot(slot, rel[1] - w0[1], rel[2] - w0[2])
    psi_y, psi_z = _to_slot(slot, theta[1] - th_a[1] - beta[1], theta[2] - th_a[2] - beta[2])
    f_prev = s.friction_prev_N
    f_z, m_y = plane_loads(
        d_z, psi_y, c.play_tip_rad, f_prev,
        cw["uz_Fz"], cw["uz_My"], cw["ry_My"], cw["uz_Fx"], cw["ry_Fx"],
    )  # fmt: skip
    f_y, m_z = plane_loads(
        d_y, psi_z, c.play_rotation_rad, f_prev,
        cw["uy_Fy"], cw["uy_Mz"], cw["rz_Mz"], cw["uy_Fx"], cw["rz_Fx"],
    )  # fmt: skip
    friction = friction_force(f_y, m_z, f_z, m_y, c.bracket_width_mm, c.friction_coefficient)
    # Loads the bracket applies to the wire, turned from the slot's axes to the unit's frame
    # and from the unit's frame to the global one.
    f_y, f_z = _from_slot(slot, f_y, f_z)
    m_y, m_z = _from_slot(slot, m_y, m_z)
    f_w_local = ca.vertcat(friction, f_y, f_z)
    m_w_local = ca.vertcat(0.0, m_y, m_z)
    f_w = f_w_local + _cross(th_a, f_w_local)
    m_w = m_w_local + _cross(th_a, m_w_local)
    return _Contact(e0, e, rb, clamp0, f_w, m_w, friction)


def _cubic_of(c, name: str) -> list[ca.SX] | None:
    """The four cubic coefficients of compliance entry ``name`` in the constants, or None."""
    piece = getattr(c, cubic_entry_name(name), None)
    return None if piece is None else [piece[m] for m in range(4)]


class _Movement(NamedTuple):
    """The step's increments (step items 4 and 5) before the closure check."""

    pull: ca.SX  # protraction force on the molar, N
    f_t: ca.SX  # net force on the molar at the bracket, N
    dq: ca.SX  # molar increment (u_cr, theta), mm and rad
    dq_a: ca.SX  # anchorage increment (x, z, theta_y), mm and rad
    clamp: ca.SX  # premolar clamp now, mm


def _movement(c, s, w: _Contact) -> _Movement:
    """Loads on the molar and the anchorage and their PDL increments (MODEL.md 3.4-3.6)."""
    theta, sag = s.theta_rad, s.anchorage_mm_rad
    u_a = ca.vertcat(sag[0], 0.0, sag[1])
    kinv = ca.reshape(c.kinv, 6, 6).T  # row-major in the vector
    kinv_a = ca.reshape(c.anchorage_compliance, 3, 3).T
    clamp = w.clamp0 + u_a
    towards = clamp - w.rb
    pull = c.protraction_force_N / ca.sqrt(ca.sumsqr(towards)) * towards
    f_t = pull - w.f_w
    m_cr = -w.m_w + _cross(w.e, f_t)
    # PDL turned with the tooth: dq = T Kinv T^T g, T = diag(R, R), R = I + turns skew(theta).
    turn = c.pdl_turns_with_tooth * theta
    g_f = f_t - _cross(turn, f_t)  # R^T v = v - turn x v
    g_m = m_cr - _cross(turn, m_cr)
    dq_body = ca.mtimes(kinv, ca.vertcat(g_f, g_m))
    dq = ca.vertcat(
        dq_body[0:3] + _cross(turn, dq_body[0:3]), dq_body[3:6] + _cross(turn, dq_body[3:6])
    )
    # The anchorage unit: minus the protraction force, plus the wire's loads carried to the
    # clamp (momentum balance with the molar); fixed clamp: zero compliance.
    f_a = w.f_w - pull
    m_a = w.m_w + _cross(w.rb - clamp, w.f_w)
    dq_a = ca.mtimes(kinv_a, ca.vertcat(f_a[0], f_a[2], m_a[1]))
    return _Movement(pull, f_t, dq, dq_a, clamp)


def _step(constants: Layout) -> tuple[ca.Function, ca.Function]:
    """The SX step on the constants and the Jacobian of its untaken map (closure: a step
    that would put the bracket against the loop is not taken; blend by 0/1)."""
    q = ca.SX.sym("constants", constants.size)
    x = ca.SX.sym("state", STATE.size)
    c, s = constants.unpack(q), STATE.unpack(x)
    r0, u, theta, f_prev = c.r_cr0_mm, s.u_cr_mm, s.theta_rad, s.friction_prev_N
    sag = s.anchorage_mm_rad
    w = _contact(c, s)
    mv = _movement(c, s, w)
    dq, dq_a, e0 = mv.dq, mv.dq_a, w.e0
    # Closure check on the candidate bracket x in the unit's frame.
    th_y, th_z = theta[1] + dq[4], theta[2] + dq[5]
    rb_new = r0 + u + dq[0:3] + e0 + _cross(theta + dq[3:6], e0)
    sag_new = sag + dq_a
    xb_new = (
        (r0[0] + u[0] + dq[0] + e0[0] + th_y * e0[2] - th_z * e0[1])
        - sag_new[0]
        - (sag_new[2] * (rb_new[2] - w.clamp0[2]))
    )
    closed = xb_new >= c.closure_limit_mm
    taken = 1.0 - closed
    u_kept = u + taken * dq[0:3]
    theta_kept = theta + taken * dq[3:6]
    friction_kept = f_prev + taken * (w.friction - f_prev)
    sag_kept = sag + taken * dq_a
    x_next = STATE.join(
        u_cr_mm=u_kept,
        theta_rad=theta_kept,
        friction_prev_N=friction_kept,
        anchorage_mm_rad=sag_kept,
    )
    rb_kept = r0 + u_kept + e0 + _cross(theta_kept, e0)
    frame = c.tooth_frame_cos_sin  # the rotation vector in the tooth's axes: R_x(tau)^T theta
    th_tooth_y, th_tooth_z = _to_slot(frame, theta_kept[1], theta_kept[2])
    y = OUTPUTS.join(
        tip_deg=_DEG * theta_kept[1],
        rotation_deg=-_DEG * theta_kept[2],
        mesial_mm=rb_kept[0],
        buccal_mm=rb_kept[1],
        extrusion_mm=rb_kept[2],
        net_force_N=mv.f_t[0],
        friction_N=w.friction,
        closed=closed,
        anchorage_mesial_mm=sag_kept[0],
        anchorage_extrusion_mm=sag_kept[1],
        anchorage_tip_deg=_DEG * sag_kept[2],
        tip_tooth_deg=_DEG * th_tooth_y,
        rotation_tooth_deg=-_DEG * th_tooth_z,
    )
    step = ca.Function(
        "rollout_step", [x, q], [x_next, y], ["state", "constants"], ["state_next", "outputs"]
    )
    candidate = STATE.join(
        u_cr_mm=u + dq[0:3],
        theta_rad=theta + dq[3:6],
        friction_prev_N=w.friction,
        anchorage_mm_rad=sag_new,
    )
    step_jac = ca.Function(
        "rollout_step_jacobian",
        [x, q],
        [ca.jacobian(candidate, x)],
        ["state", "constants"],
        ["jacobian"],
    )
    return step, step_jac


@lru_cache(maxsize=1)
def step_functions() -> StepFunctions:
    """The derived constants, the step and its Jacobian, and the constants' layout."""
    p = ca.SX.sym("params", prm.PARAMS.size)
    bends = ca.SX.sym("bends_rad", prm.BENDS.size)
    derived, constants = _derived(p, bends)
    step, step_jac = _step(constants)
    return StepFunctions(derived, step, step_jac, constants)


def constants_layout() -> Layout:
    """Layout of the constants vector (depends on which compliance entries are non-zero)."""
    return step_functions().constants


def derived_function() -> ca.Function:
    """``(params, bends_rad) -> constants``: everything of a step that is not state."""
    return step_functions().derived


def bend_rows() -> tuple[int, int]:
    """Rows of the tip-back and toe-in angles (rad) in the constants."""
    layout = constants_layout()
    return layout["tip_back_rad"], layout["toe_in_rad"]


def set_bend_rows(constants: np.ndarray, bends_rad: np.ndarray) -> np.ndarray:
    """``constants`` (rows of the constants or augmented constants, any columns) with the
    bend rows (:func:`bend_rows`) set from ``bends_rad`` (2,) or (2, n), in place; returned.
    Only the bends' value when :func:`bends_enter_as_entries` holds."""
    row_tb, row_ti = bend_rows()
    b = prm.BENDS
    constants[row_tb] = bends_rad[b["tip_back_rad"]]
    constants[row_ti] = bends_rad[b["toe_in_rad"]]
    return constants


def bends_enter_as_entries(params) -> bool:
    """True when the constants (and their bend derivatives) depend on the bends only
    through their two bend rows (:func:`bend_rows`): the bent rest shape is off, so the
    centerline correction is multiplied by zero. The constants at any bends are then
    those at zero bends with the two rows set."""
    return float(params[prm.PARAMS["bent_rest_shape"]]) == 0.0


def step_function() -> ca.Function:
    """``(state, constants) -> (state_next, outputs)``, the SX step."""
    return step_functions().step


def step_jacobian_function() -> ca.Function:
    """``(state, constants) -> jacobian (7x7)`` of the untaken step map with respect to the
    state; its eigenvalues give :func:`overshoot_factor` (``solver.forward.batch`` maps it)."""
    return step_functions().step_jacobian


def overshoot_factor(params: np.ndarray, bends_rad: np.ndarray, state: np.ndarray) -> float:
    """Largest ``|lambda|`` over the eigenvalues with negative real part of the step map's
    Jacobian at ``state`` (0 if none).

    The paper's step rule is an explicit iteration ``x += K^-1 f(x)``; it is stable only while
    no mode overshoots by more than its own size. A value above 1 means that the steps
    diverge (a PDL far too soft for the wire): the run has no physical meaning.
    """
    fns = step_functions()
    derived, step_jac = fns.derived, fns.step_jacobian
    jac = step_jac(state, derived(params, bends_rad)).full()
    eig = np.linalg.eigvals(jac)
    negative = eig[eig.real < 0.0]
    return float(np.abs(negative).max()) if negative.size else 0.0


def _symbolic_steps(n_steps: int, q: ca.MX) -> tuple[ca.MX, ca.MX]:
    """Expressions (final state, outputs n_out x n_steps) of ``n_steps`` steps on ``q``
    (``solver.engine.steps.roll``: the constants broadcast per chunk of steps, not per step)."""
    step = step_functions().step
    return steps.roll(step, ca.MX(ca.DM.zeros(STATE.size)), q, n_steps, True)


def _symbolic_rollout(n_steps: int) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
    """Symbols (params, bends) and expressions (final state, outputs n_out x n_steps)."""
    derived = step_functions().derived
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    x, outputs = _symbolic_steps(n_steps, derived(p, bends))
    return p, bends, x, outputs


_HOT_STEP_COUNTS: set[int] = set()
_SEEN_STEP_COUNTS: dict[int, int] = {}


def mark_hot(n_steps: int) -> None:
    """Compile the functions for ``n_steps`` from now on (e.g. the default, at start-up)."""
    _HOT_STEP_COUNTS.add(int(n_steps))


def note_request(n_steps: int) -> None:
    """Count a request for ``n_steps``; the second one makes the step count hot."""
    n_steps = int(n_steps)
    if n_steps in _HOT_STEP_COUNTS:
        return
    if n_steps in _SEEN_STEP_COUNTS or len(_SEEN_STEP_COUNTS) < 4096:
        _SEEN_STEP_COUNTS[n_steps] = _SEEN_STEP_COUNTS.get(n_steps, 0) + 1
        if _SEEN_STEP_COUNTS[n_steps] >= 2:
            _HOT_STEP_COUNTS.add(n_steps)


def should_compile(n_steps: int) -> bool:
    """Compile only hot step counts (the default, and any asked for twice): compiling costs
    about 0.35 s, a first run of a new step count on the virtual machine about 2 ms."""
    return jit_available() and int(n_steps) in _HOT_STEP_COUNTS


def rollout_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (final_state (7,), outputs (8, n_steps))``.

    Differentiable in both inputs. ``compiled`` None: :func:`should_compile`. Built once
    per process, step count and mode (cached); compilation falls back to the virtual
    machine when it fails.
    """
    return _rollout(int(n_steps), should_compile(n_steps) if compiled is None else bool(compiled))


@lru_cache(maxsize=16)
def _rollout(n_steps: int, compiled: bool) -> ca.Function:
    name = f"rollout_{n_steps}" + ("_c" if compiled else "")
    names = (["params", "bends_rad"], ["final_state", "outputs"])
    if not compiled:
        p, bends, final, outputs = _symbolic_rollout(n_steps)
        return build_function(name, [p, bends], [final, outputs], names, False)
    # Compiled: the steps only. The per-evaluation constants (among them the wire's
    # centerline quadrature, a large expression evaluated once per call) stay on the
    # virtual machine, which keeps the C code and its compile time small.
    q = ca.MX.sym("constants", constants_layout().size)
    final_q, outputs_q = _symbolic_steps(n_steps, q)
    core = build_function(
        f"rollout_steps_{n_steps}_c",
        [q],
        [final_q, outputs_q],
        (["constants"], ["final_state", "outputs"]),
        True,
    )
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    final, outputs = core(derived_function()(p, bends))
    function = ca.Function(name, [p, bends], [final, outputs], *names)
    if is_compiled(core):
        mark_compiled(function)
    return function


@lru_cache(maxsize=16)
def final_angles_function(n_steps: int) -> ca.Function:
    """``(params, bends_rad) -> angles (2,)``: final (tip_rad, rotation_rad), reported signs.

    Tip = theta_y (+ mesial crown), rotation = -theta_z (+ mesial-in). Virtual machine
    (no compilation), so that ``jacobian()`` and ``nlpsol`` work on it directly.
    """
    p, bends, final, _ = _symbolic_rollout(int(n_steps))
    theta = final[STATE["theta_rad"]]
    angles = ca.vertcat(theta[1], -theta[2])
    return ca.Function(
        f"final_angles_{n_steps}", [p, bends], [angles], ["params", "bends_rad"], ["angles"]
    )


def final_angles_jacobian_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (angles (2,), d angles / d bends (2x2))`` by AD.

    Compiled like :func:`rollout_function`; cached per process, step count and mode.
    """
    return _angles_jacobian(
        int(n_steps), should_compile(n_steps) if compiled is None else bool(compiled)
    )


@lru_cache(maxsize=16)
def _angles_jacobian(n_steps: int, compiled: bool) -> ca.Function:
    f = final_angles_function(n_steps)
    p = ca.MX.sym("params", prm.PARAMS.size)
    bends = ca.MX.sym("bends_rad", prm.BENDS.size)
    angles = f(p, bends)
    jac = ca.jacobian(angles, bends)
    name = f"final_angles_jac_{n_steps}" + ("_c" if compiled else "")
    names = (["params", "bends_rad"], ["angles", "jacobian"])
    return build_function(name, [p, bends], [angles, jac], names, compiled)


def run(params: np.ndarray, bends_rad: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Numeric rollout: (final_state (7,), outputs (n_steps, 8)) as NumPy arrays."""
    final, outputs = rollout_function(n_steps)(params, bends_rad)
    return final.full().ravel(), outputs.full().T
