"""Independent oracle: direct-stiffness 3D frame finite elements of the archwire.

Test-only.  The centerline of MODEL.md 3.1 (clamp at ``C0``, straight mesial leg,
one full circle of diameter ``D`` in the ``xz`` plane hanging gingivally, straight
distal leg through the bracket point, short free end) is cut into many straight
12-dof Euler-Bernoulli elements; the loop is an inscribed polygon.  Element local
axes: ``e1`` = tangent, ``e2`` = global ``y`` (the wire's wide side), ``e3 = e1 x e2``;
bending about ``e2`` uses ``EIy``, about ``e3`` ``EIz``.  The flexibility at the
bracket node is the displacement there under the six unit loads.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def element_stiffness_local(
    length: float, ea: float, gj: float, eiy: float, eiz: float
) -> np.ndarray:
    """Textbook 12x12 frame element, dofs (u, v, w, tx, ty, tz) at node 1 then node 2."""
    k = np.zeros((12, 12))
    le = length
    k[0, 0] = k[6, 6] = ea / le
    k[0, 6] = -ea / le
    k[3, 3] = k[9, 9] = gj / le
    k[3, 9] = -gj / le
    # Bending in the e1-e2 plane: v, tz, stiffness EIz.
    a, b, c, d = 12 * eiz / le**3, 6 * eiz / le**2, 4 * eiz / le, 2 * eiz / le
    k[1, 1] = k[7, 7] = a
    k[1, 7] = -a
    k[1, 5] = k[1, 11] = b
    k[5, 7] = k[7, 11] = -b
    k[5, 5] = k[11, 11] = c
    k[5, 11] = d
    # Bending in the e1-e3 plane: w, ty, stiffness EIy (w' = -ty).
    a, b, c, d = 12 * eiy / le**3, 6 * eiy / le**2, 4 * eiy / le, 2 * eiy / le
    k[2, 2] = k[8, 8] = a
    k[2, 8] = -a
    k[2, 4] = k[2, 10] = -b
    k[4, 8] = k[8, 10] = b
    k[4, 4] = k[10, 10] = c
    k[4, 10] = d
    return k + np.triu(k, 1).T


def element_rotation(p1: np.ndarray, p2: np.ndarray) -> tuple[float, np.ndarray]:
    """Length and 3x3 matrix with rows e1, e2, e3 (global -> local)."""
    e1 = p2 - p1
    length = float(np.linalg.norm(e1))
    e1 = e1 / length
    e2 = np.array([0.0, 1.0, 0.0])
    e3 = np.cross(e1, e2)
    return length, np.vstack([e1, e2, e3])


def _segment(p1: np.ndarray, p2: np.ndarray, max_len: float) -> list[np.ndarray]:
    """Points strictly after ``p1`` up to and including ``p2``."""
    n = max(1, int(np.ceil(np.linalg.norm(p2 - p1) / max_len)))
    return [p1 + (p2 - p1) * k / n for k in range(1, n + 1)]


def centerline_nodes(
    xb: float,
    clamp_x: float,
    loop_x: float,
    diameter: float,
    n_loop_segments: int,
    leg_element_mm: float,
    free_end_mm: float,
) -> tuple[np.ndarray, int]:
    """Node coordinates in wire order from the clamp, and the bracket node index."""
    nodes = [np.array([clamp_x, 0.0, 0.0])]
    loop_top = np.array([loop_x, 0.0, 0.0])
    nodes += _segment(nodes[-1], loop_top, leg_element_mm)
    if diameter > 0.0:
        r = 0.5 * diameter
        for k in range(1, n_loop_segments + 1):
            phi = 2.0 * np.pi * k / n_loop_segments
            nodes.append(np.array([loop_x + r * np.sin(phi), 0.0, r * (np.cos(phi) - 1.0)]))
        nodes[-1] = loop_top.copy()  # closes the turn on a separate node
    bracket = np.array([xb, 0.0, 0.0])
    if xb < loop_x:
        nodes += _segment(nodes[-1], bracket, leg_element_mm)
    i_bracket = len(nodes) - 1
    if free_end_mm > 0.0:
        nodes += _segment(bracket, bracket - np.array([free_end_mm, 0.0, 0.0]), leg_element_mm)
    return np.array(nodes), i_bracket


def frame_flexibility(
    xb: float,
    clamp_x: float,
    loop_x: float,
    diameter: float,
    ea: float,
    gj: float,
    eiy: float,
    eiz: float,
    n_loop_segments: int = 128,
    leg_element_mm: float = 0.5,
    free_end_mm: float = 2.0,
) -> np.ndarray:
    """6x6 flexibility at the bracket node, loads (F, M) to (u, rotation), global frame."""
    nodes, i_b = centerline_nodes(
        xb, clamp_x, loop_x, diameter, n_loop_segments, leg_element_mm, free_end_mm
    )
    frames = [element_rotation(nodes[i], nodes[i + 1]) for i in range(len(nodes) - 1)]
    return _clamped_flexibility(_stiffness(frames, ea, gj, eiy, eiz), i_b)


def _clamped_flexibility(k: sp.csc_matrix, i_bracket: int) -> np.ndarray:
    """6x6 flexibility at node ``i_bracket`` of the chain of stiffness ``k`` clamped at node 0."""
    free = np.arange(6, k.shape[0])
    rhs = np.zeros((free.size, 6))
    rhs[6 * i_bracket - 6 : 6 * i_bracket, :] = np.eye(6)
    u = spla.splu(k[free][:, free].tocsc()).solve(rhs)
    return u[6 * i_bracket - 6 : 6 * i_bracket, :]


# ----------------------------------------------------------------------------- general centerline


def _assemble(
    nodes: np.ndarray, e2_hints: list[np.ndarray], ea: float, gj: float, eiy: float, eiz: float
) -> sp.csc_matrix:
    """Global stiffness of a polyline of frame elements; ``e2_hints[i]`` is the section's
    ``e2`` axis of element ``i`` before it is made normal to the element."""
    frames = []
    for i in range(len(nodes) - 1):
        e1 = nodes[i + 1] - nodes[i]
        length = float(np.linalg.norm(e1))
        e1 = e1 / length
        e2 = e2_hints[i] - np.dot(e2_hints[i], e1) * e1
        e2 = e2 / np.linalg.norm(e2)
        frames.append((length, np.vstack([e1, e2, np.cross(e1, e2)])))
    return _stiffness(frames, ea, gj, eiy, eiz)


def _stiffness(
    frames: list[tuple[float, np.ndarray]], ea: float, gj: float, eiy: float, eiz: float
) -> sp.csc_matrix:
    """Global stiffness of a chain of frame elements, element ``i`` (length, rotation to the
    global frame) joining nodes ``i`` and ``i + 1``."""
    n_dof = 6 * (len(frames) + 1)
    rows, cols, vals = [], [], []
    for i, (length, lam) in enumerate(frames):
        t = np.kron(np.eye(4), lam)
        kg = t.T @ element_stiffness_local(length, ea, gj, eiy, eiz) @ t
        idx = np.r_[6 * i : 6 * i + 12]
        rows.append(np.repeat(idx, 12))
        cols.append(np.tile(idx, 12))
        vals.append(kg.ravel())
    return sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (n_dof, n_dof)
    )


def helix_centerline_nodes(
    xb: float,
    clamp_x: float,
    loop_x: float,
    diameter: float,
    offset: float,
    rotation: np.ndarray,
    n_turn: int = 400,
    leg_element_mm: float = 0.25,
    free_end_mm: float = 2.0,
) -> tuple[np.ndarray, list[np.ndarray], int, tuple[int, int, int]]:
    """Helix and bent rest shape, built independently of ``solver.model.centerline``.

    Mesial leg on ``y = -offset`` from the clamp, one turn advancing ``offset`` in ``y``, distal
    leg on ``y = 0``; the part after the apex ``(a, -offset/2, -D)`` turned rigidly by
    ``rotation`` (3x3). Returns nodes, per-element ``e2`` hints (global ``y``, turned with the
    bent part), the bracket node, and (last mesial-leg node, apex node, first distal node).
    """
    r = 0.5 * diameter
    apex = np.array([loop_x, -0.5 * offset, -diameter])

    def bend(p: np.ndarray) -> np.ndarray:
        return apex + rotation @ (p - apex)

    ey = np.array([0.0, 1.0, 0.0])
    nodes = [np.array([clamp_x, -offset, 0.0])]
    hints: list[np.ndarray] = []
    for p in _segment(nodes[-1], np.array([loop_x, -offset, 0.0]), leg_element_mm):
        nodes.append(p)
        hints.append(ey)
    i_mesial = len(nodes) - 1
    i_apex = i_mesial + n_turn // 2
    for k in range(1, n_turn + 1):
        phi = 2.0 * np.pi * k / n_turn
        p = np.array(
            [
                loop_x + r * np.sin(phi),
                -offset + offset * phi / (2.0 * np.pi),
                r * (np.cos(phi) - 1.0),
            ]
        )
        after = k > n_turn // 2
        nodes.append(bend(p) if after else p)
        hints.append(rotation @ ey if after else ey)
    i_distal = len(nodes) - 1
    for p in _segment(nodes[-1], bend(np.array([xb, 0.0, 0.0])), leg_element_mm):
        nodes.append(p)
        hints.append(rotation @ ey)
    i_bracket = len(nodes) - 1
    if free_end_mm > 0.0:
        end = bend(np.array([xb - free_end_mm, 0.0, 0.0]))
        for p in _segment(nodes[-1], end, leg_element_mm):
            nodes.append(p)
            hints.append(rotation @ ey)
    return np.array(nodes), hints, i_bracket, (i_mesial, i_apex, i_distal)


def polyline_flexibility(
    nodes: np.ndarray,
    e2_hints: list[np.ndarray],
    i_bracket: int,
    ea: float,
    gj: float,
    eiy: float,
    eiz: float,
) -> np.ndarray:
    """6x6 flexibility at node ``i_bracket`` of the polyline clamped at node 0."""
    return _clamped_flexibility(_assemble(nodes, e2_hints, ea, gj, eiy, eiz), i_bracket)


def moment_pair_leg_rotation(
    nodes: np.ndarray,
    e2_hints: list[np.ndarray],
    i_bracket: int,
    legs: tuple[int, int, int],
    moment: np.ndarray,
    ea: float,
    gj: float,
    eiy: float,
    eiz: float,
) -> tuple[np.ndarray, float]:
    """The paper's bend: equal and opposite moments ``+-moment`` on the two nodes of the
    element that ends at the apex, the wire clamped at node 0 and held at the bracket node in
    uy, uz, ry, rz (a slot without play; ux and rx free). Returns the rotation of the first
    distal-leg node relative to the last mesial-leg node (rad, global axes) and the length of
    the loaded element (mm)."""
    k = _assemble(nodes, e2_hints, ea, gj, eiy, eiz)
    held = {0, 1, 2, 3, 4, 5} | {6 * i_bracket + d for d in (1, 2, 4, 5)}
    free = np.array([i for i in range(k.shape[0]) if i not in held])
    i_mesial, i_apex, i_distal = legs
    f = np.zeros(k.shape[0])
    f[6 * i_apex + 3 : 6 * i_apex + 6] += moment
    f[6 * (i_apex - 1) + 3 : 6 * (i_apex - 1) + 6] -= moment
    u = np.zeros(k.shape[0])
    u[free] = spla.splu(k[free][:, free].tocsc()).solve(f[free])
    rotation = u[6 * i_distal + 3 : 6 * i_distal + 6] - u[6 * i_mesial + 3 : 6 * i_mesial + 6]
    return rotation, float(np.linalg.norm(nodes[i_apex] - nodes[i_apex - 1]))


def inclined_centerline_nodes(
    xb: float,
    clamp_x: float,
    loop_x: float,
    diameter: float,
    inclination_rad: float,
    n_turn: int = 400,
    leg_element_mm: float = 0.25,
    free_end_mm: float = 2.0,
) -> tuple[np.ndarray, list[np.ndarray], int]:
    """The planar turn of :func:`centerline_nodes` turned rigidly about the wire's axis (the
    line ``y = z = 0``) by ``inclination_rad`` (right-handed about +x), its section with it:
    the loop elements' ``e2`` hint is the turned ``y``; the legs keep ``e2 = y``. Returns the
    nodes, the per-element ``e2`` hints and the bracket node."""
    c, s = np.cos(inclination_rad), np.sin(inclination_rad)
    turn = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    ey = np.array([0.0, 1.0, 0.0])
    r = 0.5 * diameter
    nodes = [np.array([clamp_x, 0.0, 0.0])]
    hints: list[np.ndarray] = []
    for p in _segment(nodes[-1], np.array([loop_x, 0.0, 0.0]), leg_element_mm):
        nodes.append(p)
        hints.append(ey)
    axis_point = np.array([loop_x, 0.0, 0.0])
    for k in range(1, n_turn + 1):
        phi = 2.0 * np.pi * k / n_turn
        planar = np.array([loop_x + r * np.sin(phi), 0.0, r * (np.cos(phi) - 1.0)])
        nodes.append(axis_point + turn @ (planar - axis_point))
        hints.append(turn @ ey)
    nodes[-1] = axis_point.copy()
    for p in _segment(nodes[-1], np.array([xb, 0.0, 0.0]), leg_element_mm):
        nodes.append(p)
        hints.append(ey)
    i_bracket = len(nodes) - 1
    if free_end_mm > 0.0:
        for p in _segment(nodes[-1], np.array([xb - free_end_mm, 0.0, 0.0]), leg_element_mm):
            nodes.append(p)
            hints.append(ey)
    return np.array(nodes), hints, i_bracket
