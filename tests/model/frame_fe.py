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
    n_dof = 6 * len(nodes)
    rows, cols, vals = [], [], []
    for i in range(len(nodes) - 1):
        length, lam = element_rotation(nodes[i], nodes[i + 1])
        t = np.kron(np.eye(4), lam)
        kg = t.T @ element_stiffness_local(length, ea, gj, eiy, eiz) @ t
        idx = np.r_[6 * i : 6 * i + 12]
        rows.append(np.repeat(idx, 12))
        cols.append(np.tile(idx, 12))
        vals.append(kg.ravel())
    k = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (n_dof, n_dof)
    )
    free = np.arange(6, n_dof)  # node 0 is clamped
    k_ff = k[free][:, free].tocsc()
    rhs = np.zeros((free.size, 6))
    rhs[6 * i_b - 6 : 6 * i_b, :] = np.eye(6)
    u = spla.splu(k_ff).solve(rhs)
    return u[6 * i_b - 6 : 6 * i_b, :]
