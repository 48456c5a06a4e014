"""Independent oracle: a linear-elastic solid FE model of the PDL layer (test side only).

The layer of thickness ``t`` between a rigid root (inner surface, moved rigidly) and fixed
bone (outer surface) is meshed with quadratic (P2) tetrahedra, assembled and solved with
scikit-fem. P2 because at ``nu = 0.45`` linear tetrahedra lock (``lambda / mu = 9``); P2
displacements also carry the through-thickness bulging that the film law leaves out.

Mesh: structured, built here in NumPy. The root surface of ``solver.model.root`` (trunk,
furcation roof, two elliptic paraboloids) is triangulated from its own parametrisations
with matching nodes on the shared edges, and extruded outwards in ``n_layers`` layers of
prisms, each split into three tetrahedra with diagonals chosen by global vertex number (so
neighbouring prisms agree). A vertex on one smooth piece moves out by ``t n``; a vertex on an
edge between pieces moves to the mitre point ``d`` with ``d . n_i = t`` for every piece
meeting there (least squares where three meet); within ``blend_mm`` of an edge the offset is
the discrete harmonic blend of the two, so that the layer's thickness along the normal
stays ``t`` near the concave furcation edges without inverted prisms. Structured rather than
a mesher's: the layer is 0.2 mm thick over ~400 mm^2, and extrusion gives thin prisms with
whole layers through the thickness at any in-plane size, on exactly the surface the film law
integrates over.

Conventions as ``solver.model.pdl``: ``q = (ux, uy, uz, rx, ry, rz)`` about a reference
point ``p`` (mm, rad), wrench ``f = K q`` (N, N mm).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree
from skfem import Basis, ElementTetP2, MeshTet
from skfem.models.elasticity import lame_parameters

from solver.model.pdl import rigid_displacement
from solver.model.root import RootGeometry

MERGE_TOL_MM = 1e-9


# ----------------------------------------------------------------------------- surface


@dataclass(frozen=True)
class Surface:
    """Triangulated surface: vertices (N, 3) mm, triangles (M, 3) oriented by the outward
    normal, and the offset (N, 3) mm that carries each vertex to the outer (bone) surface."""

    points_mm: np.ndarray
    triangles: np.ndarray
    offsets_mm: np.ndarray

    @property
    def area_mm2(self) -> float:
        """Area of the triangulation (mm^2)."""
        a, b, c = (self.points_mm[self.triangles[:, i]] for i in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


@dataclass
class _Patch:
    """One smooth piece: vertices, unit outward normals at them, triangles (local numbers)."""

    points: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray


def _grid_triangles(n_rows: int, n_cols: int, periodic: bool = False) -> np.ndarray:
    """Two triangles per cell of a row-major (n_rows, n_cols) vertex grid."""
    cols = n_cols if periodic else n_cols - 1
    i, j = np.meshgrid(np.arange(n_rows - 1), np.arange(cols), indexing="ij")
    i, j = i.ravel(), j.ravel()
    j1 = (j + 1) % n_cols
    v00, v01 = i * n_cols + j, i * n_cols + j1
    v10, v11 = (i + 1) * n_cols + j, (i + 1) * n_cols + j1
    return np.vstack([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])


def _orient(patch: _Patch) -> _Patch:
    """Flip the triangles whose normal points against the patch's analytic normal."""
    p, t = patch.points, patch.triangles.copy()
    cross = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    flip = np.einsum("ij,ij->i", cross, patch.normals[t].sum(axis=1)) < 0
    t[flip] = t[flip][:, [0, 2, 1]]
    return _Patch(p, patch.normals, t)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _root_patches(root: RootGeometry, h_mm: float) -> list[_Patch]:
    """Trunk, furcation roof and the two roots, nodes matching along every shared edge."""
    c = 0.5 * root.root_separation_mm
    a = 0.5 * root.root_mesiodistal_width_mm
    b = 0.5 * root.buccolingual_width_mm
    trunk, free = root.trunk_length_mm, root.free_root_length_mm
    half_arc = 0.5 * np.pi * (1.5 * (a + b) - np.sqrt(a * b))  # half an ellipse (Ramanujan)
    m = max(4, int(np.ceil(half_arc / h_mm)))
    n_s = max(2, int(np.ceil(2 * c / h_mm)))
    n_t = max(2, int(np.ceil(trunk / h_mm)))
    phi_half = np.linspace(-0.5 * np.pi, 0.5 * np.pi, m + 1)
    s = np.linspace(-1.0, 1.0, n_s + 1)

    # trunk: a closed loop (mesial arc, buccal face, distal arc, lingual face) times z
    loop_xy, loop_n = [], []
    for side in (1.0, -1.0):
        ph = phi_half if side > 0 else phi_half + np.pi
        loop_xy.append(np.stack([side * c + a * np.cos(ph), b * np.sin(ph)], 1))
        loop_n.append(_unit(np.stack([b * np.cos(ph), a * np.sin(ph)], 1)))
        xs = side * c * s[::-1][1:-1]  # buccal face runs mesial to distal, lingual back
        loop_xy.append(np.stack([xs, np.full_like(xs, side * b)], 1))
        loop_n.append(np.tile([0.0, side], (xs.size, 1)))
    loop_xy, loop_n = np.vstack(loop_xy), np.vstack(loop_n)
    z = np.linspace(0.0, -trunk, n_t + 1)
    n_loop = loop_xy.shape[0]
    pts = np.concatenate(
        [np.repeat(loop_xy[None], z.size, 0), np.repeat(z, n_loop).reshape(z.size, n_loop, 1)],
        axis=2,
    ).reshape(-1, 3)
    nrm = np.concatenate([loop_n, np.zeros((n_loop, 1))], 1)
    patches = [_Patch(pts, np.tile(nrm, (z.size, 1)), _grid_triangles(z.size, n_loop, True))]

    # furcation roof: x = s (c - a cos theta), y = b sin theta, z = -trunk
    th, ss = np.meshgrid(phi_half, s, indexing="ij")
    pts = np.stack([ss * (c - a * np.cos(th)), b * np.sin(th), np.full_like(th, -trunk)], -1)
    nrm = np.tile([0.0, 0.0, -1.0], (pts.shape[0] * pts.shape[1], 1))
    patches.append(_Patch(pts.reshape(-1, 3), nrm, _grid_triangles(m + 1, n_s + 1)))

    # roots: x = cx + a r cos(phi), y = b r sin(phi), z = apex + L r^2, rings of equal
    # meridian arc length (mean semi-axis), apex as one pole vertex
    r_fine = np.linspace(0.0, 1.0, 2001)
    mean = 0.5 * (a + b)
    ds = np.sqrt(mean**2 + (2 * free * r_fine) ** 2)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(r_fine))])
    n_r = max(3, int(np.ceil(arc[-1] / h_mm)))
    rho = np.interp(np.linspace(arc[-1], 0.0, n_r + 1), arc, r_fine)[:-1]  # rim first
    phi = -0.5 * np.pi + np.arange(2 * m) * (np.pi / m)
    for side in (1.0, -1.0):
        rr, pp = np.meshgrid(rho, phi, indexing="ij")
        ring = np.stack(
            [
                side * c + a * rr * np.cos(pp),
                b * rr * np.sin(pp),
                -root.root_length_mm + free * rr**2,
            ],
            -1,
        ).reshape(-1, 3)
        ring_n = _unit(
            np.stack(
                [2 * free * b * rr * np.cos(pp), 2 * free * a * rr * np.sin(pp), -a * b + 0 * rr],
                -1,
            )
        ).reshape(-1, 3)
        apex = ring.shape[0]
        tris = _grid_triangles(rho.size, 2 * m, periodic=True)
        k = np.arange(2 * m)
        last = (rho.size - 1) * 2 * m
        fan = np.stack([last + k, np.full_like(k, apex), last + (k + 1) % (2 * m)], 1)
        patches.append(
            _Patch(
                np.vstack([ring, [[side * c, 0.0, -root.root_length_mm]]]),
                np.vstack([ring_n, [[0.0, 0.0, -1.0]]]),
                np.vstack([tris, fan]),
            )
        )
    return [_orient(p) for p in patches]


def _merge(patches: list[_Patch]) -> tuple[np.ndarray, np.ndarray, list[list[np.ndarray]]]:
    """Merge coincident vertices: global points, triangles, and each vertex's piece normals."""
    points = np.vstack([p.points for p in patches])
    normals = np.vstack([p.normals for p in patches])
    starts = np.cumsum([0] + [p.points.shape[0] for p in patches])
    label = np.arange(points.shape[0])
    for i, j in sorted(cKDTree(points).query_pairs(MERGE_TOL_MM)):
        label[max(i, j)] = min(label[i], label[j])
    for i in range(label.size):  # resolve chains to the smallest member
        label[i] = label[label[i]]
    keep, new = np.unique(label, return_inverse=True)
    tris = np.vstack([new[p.triangles + starts[k]] for k, p in enumerate(patches)])
    piece_normals: list[list[np.ndarray]] = [[] for _ in keep]
    for g, n in zip(new, normals, strict=True):
        piece_normals[g].append(n)
    return points[keep], tris, piece_normals


def _offsets(
    points: np.ndarray,
    triangles: np.ndarray,
    piece_normals: list[list[np.ndarray]],
    thickness_mm: float,
    blend_mm: float,
) -> np.ndarray:
    """Offsets: ``t n`` on smooth pieces, mitre on edges, harmonic blend within ``blend_mm``."""
    n_v = points.shape[0]
    d = np.zeros((n_v, 3))
    edge = np.zeros(n_v, dtype=bool)
    for v, normals in enumerate(piece_normals):
        nn = np.array(normals)
        if len(normals) > 1 and np.abs(nn @ nn[0] - 1.0).max() > 1e-9:
            edge[v] = True
            d[v] = np.linalg.lstsq(nn, np.full(len(normals), thickness_mm), rcond=None)[0]
        else:
            d[v] = thickness_mm * nn[0]
    if blend_mm <= 0 or not edge.any():
        return d
    dist, _ = cKDTree(points[edge]).query(points)
    free = (~edge) & (dist < blend_mm)
    i = triangles[:, [0, 1, 2, 1, 2, 0]].ravel()
    j = triangles[:, [1, 2, 0, 0, 1, 2]].ravel()
    adj = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(n_v, n_v)).tocsr()
    adj.data[:] = 1.0
    lap = sp.diags(np.asarray(adj.sum(axis=1)).ravel()) - adj
    f_idx, b_idx = np.flatnonzero(free), np.flatnonzero(~free)
    lu = spla.splu(lap[f_idx][:, f_idx].tocsc())
    d[f_idx] = lu.solve(-(lap[f_idx][:, b_idx] @ d[b_idx]))
    return d


def root_surface(
    root: RootGeometry, h_mm: float, thickness_mm: float, blend_mm: float | None = None
) -> Surface:
    """The root's PDL-bearing surface triangulated at spacing about ``h_mm``, with offsets."""
    blend = 3.0 * thickness_mm if blend_mm is None else blend_mm
    points, tris, piece_normals = _merge(_root_patches(root, h_mm))
    return Surface(points, tris, _offsets(points, tris, piece_normals, thickness_mm, blend))


def flat_surface(
    length_x_mm: float, length_y_mm: float, n_x: int, n_y: int, thickness_mm: float
) -> Surface:
    """Rectangle ``[0, Lx] x [0, Ly]`` in the plane ``z = 0``, offset by ``t`` along ``+z``."""
    x, y = np.meshgrid(
        np.linspace(0, length_x_mm, n_x + 1), np.linspace(0, length_y_mm, n_y + 1), indexing="ij"
    )
    points = np.stack([x, y, 0 * x], -1).reshape(-1, 3)
    normals = np.tile([0.0, 0.0, 1.0], (points.shape[0], 1))
    patch = _orient(_Patch(points, normals, _grid_triangles(n_x + 1, n_y + 1)))
    return Surface(points, patch.triangles, thickness_mm * normals)


# ----------------------------------------------------------------------------- layer mesh


@dataclass(frozen=True)
class LayerMesh:
    """Tetrahedral mesh of the layer: vertices (N, 3) mm, positively oriented tets (M, 4),
    and which vertices lie on the inner (root) and the outer (bone) surface."""

    points_mm: np.ndarray
    tets: np.ndarray
    inner: np.ndarray
    outer: np.ndarray


def extrude(surface: Surface, n_layers: int) -> LayerMesh:
    """Prisms between the surface and ``surface + offsets``, ``n_layers`` through the thickness,
    each split into three tetrahedra. Raises ``ValueError`` on an inverted element."""
    if n_layers < 1:
        raise ValueError(f"n_layers must be at least 1, got {n_layers}")
    n_v = surface.points_mm.shape[0]
    frac = np.linspace(0.0, 1.0, n_layers + 1)
    points = (surface.points_mm[None] + frac[:, None, None] * surface.offsets_mm[None]).reshape(
        -1, 3
    )
    tri = surface.triangles
    order = np.argsort(tri, axis=1)
    v = np.take_along_axis(tri, order, axis=1)
    # parity of the sorting permutation: +1 if the sorted triangle keeps the outward orientation
    parity = np.where(np.isin(order[:, 0] * 9 + order[:, 1] * 3 + order[:, 2], [5, 15, 19]), 1, -1)
    tets, expected = [], []
    for k in range(n_layers):
        lo, hi = v + k * n_v, v + (k + 1) * n_v
        tets += [
            np.stack([lo[:, 0], lo[:, 1], lo[:, 2], hi[:, 2]], 1),
            np.stack([lo[:, 0], lo[:, 1], hi[:, 1], hi[:, 2]], 1),
            np.stack([lo[:, 0], hi[:, 0], hi[:, 1], hi[:, 2]], 1),
        ]
        expected += [parity, -parity, parity]
    tets, expected = np.vstack(tets), np.concatenate(expected)
    vol = _signed_volumes(points, tets)
    scale = np.abs(vol).max()
    if np.any(vol * expected <= 1e-12 * scale):
        bad = int(np.sum(vol * expected <= 1e-12 * scale))
        raise ValueError(f"{bad} inverted or flat tetrahedra in the layer mesh")
    neg = vol < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    inner = np.zeros(points.shape[0], dtype=bool)
    outer = np.zeros(points.shape[0], dtype=bool)
    inner[:n_v] = True
    outer[n_layers * n_v :] = True
    return LayerMesh(points, tets, inner, outer)


def _signed_volumes(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    a, b, c, d = (points[tets[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0


# ----------------------------------------------------------------------------- FE solve


@dataclass(frozen=True)
class SolidResult:
    """6x6 stiffness about ``p`` (N/mm, N, N mm/rad) and the size and cost of the solve."""

    stiffness: np.ndarray
    n_dofs: int
    n_tets: int
    seconds: float


def _dof_table(basis: Basis, mesh: MeshTet) -> tuple[np.ndarray, np.ndarray]:
    """Position (n, 3) of each scalar P2 node and its vertex (>= 0) or edge (``-1 - edge``)."""
    n = basis.N
    loc, node = np.zeros((n, 3)), np.zeros(n, int)
    vd, ed = basis.nodal_dofs[0], basis.edge_dofs[0]
    loc[vd], node[vd] = mesh.p.T, np.arange(mesh.p.shape[1])
    loc[ed] = 0.5 * (mesh.p[:, mesh.edges[0]] + mesh.p[:, mesh.edges[1]]).T
    node[ed] = -1 - np.arange(mesh.edges.shape[1])
    return loc, node


def _on(mask: np.ndarray, mesh: MeshTet, node: np.ndarray) -> np.ndarray:
    """Scalar nodes (vertex, or edge with both ends) lying in the vertex set ``mask``."""
    edge_on = mask[mesh.edges[0]] & mask[mesh.edges[1]]
    return np.where(node >= 0, mask[np.maximum(node, 0)], edge_on[np.maximum(-1 - node, 0)])


@dataclass(frozen=True)
class Assembled:
    """P2 elasticity of a layer: stiffness (3 n, 3 n) N/mm with dof ``3 node + component``,
    and each scalar node's position (n, 3) mm and vertex-or-edge label (see ``_dof_table``)."""

    mesh: MeshTet
    stiffness: sp.csr_matrix
    node_mm: np.ndarray
    node: np.ndarray


def elasticity_matrix(basis: Basis, youngs_modulus_MPa: float, poisson_ratio: float):
    """Isotropic linear elasticity on the scalar P2 ``basis``, vector dof ``3 node + c``.

    ``K[(a,i),(b,j)] = int lam da_i db_j + mu (delta_ij grad a . grad b + da_j db_i)``, from
    scikit-fem's basis gradients and quadrature weights, vectorised over elements (the
    generic vector form ``skfem.models.elasticity.linear_elasticity`` gives the same matrix,
    tested, but loops over the 900 pairs of vector basis functions).
    """
    lam, mu = lame_parameters(youngs_modulus_MPa, poisson_ratio)
    grads = np.stack([phi[0].grad for phi in basis.basis])  # (10, 3, ne, nq)
    dofs = basis.element_dofs  # (10, ne)
    n_loc, n_el = dofs.shape
    rows, cols, vals = [], [], []
    gdof = 3 * dofs[:, None, :] + np.arange(3)[None, :, None]  # (10, 3, ne)
    for lo in range(0, n_el, 20000):
        sl = slice(lo, min(lo + 20000, n_el))
        g = grads[:, :, sl] * np.sqrt(basis.dx[sl])[None, None]
        dd = np.einsum("aieq,bjeq->eaibj", g, g)  # int da_i db_j
        lap = np.einsum("eakbk->eab", dd)
        k = lam * dd + mu * np.swapaxes(dd, 2, 4)
        k = k + mu * lap[:, :, None, :, None] * np.eye(3)[None, None, :, None, :]
        gd = gdof[:, :, sl].transpose(2, 0, 1).reshape(-1, n_loc * 3)  # (ne, 30)
        rows.append(np.repeat(gd, n_loc * 3, axis=1).ravel())
        cols.append(np.tile(gd, (1, n_loc * 3)).ravel())
        vals.append(k.reshape(-1))
    n = 3 * basis.N
    mat = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    )
    return mat.tocsr()


def assemble(layer: LayerMesh, youngs_modulus_MPa: float, poisson_ratio: float) -> Assembled:
    """P2 stiffness of the layer (degree-2 integrand: the 4-point tetrahedral rule is exact)."""
    mesh = MeshTet(layer.points_mm.T.copy(), layer.tets.T.copy())
    basis = Basis(mesh, ElementTetP2(), intorder=2)
    loc, node = _dof_table(basis, mesh)
    k = elasticity_matrix(basis, youngs_modulus_MPa, poisson_ratio)
    return Assembled(mesh, k, loc, node)


def solve_prescribed(
    k: sp.csr_matrix, fixed: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, float]:
    """Displacements (N, n_cases) with ``u[fixed] = values`` and zero force elsewhere."""
    t0 = time.perf_counter()
    n = k.shape[0]
    free = np.setdiff1d(np.arange(n), fixed)
    u = np.zeros((n, values.shape[1]))
    u[fixed] = values
    lu = spla.splu(k[free][:, free].tocsc(), permc_spec="MMD_AT_PLUS_A")
    u[free] = lu.solve(-(k[free][:, fixed] @ values))
    return u, time.perf_counter() - t0


def rigid_layer_stiffness(
    layer: LayerMesh,
    youngs_modulus_MPa: float,
    poisson_ratio: float,
    p_mm: np.ndarray = (0.0, 0.0, 0.0),
) -> SolidResult:
    """6x6 stiffness about ``p`` of a rigid body bonded to fixed ground by the layer.

    Each unit motion ``q = e_i`` is imposed on the inner surface (outer surface fixed); the
    wrench on the body is ``K_ij = u_i^T A u_j`` with ``A`` the assembled stiffness (the
    reactions' virtual work in the rigid motion, exact because rigid fields lie in P2).
    """
    t0 = time.perf_counter()
    fe = assemble(layer, youngs_modulus_MPa, poisson_ratio)
    inner = _on(layer.inner, fe.mesh, fe.node)
    outer = _on(layer.outer, fe.mesh, fe.node)
    on_root = np.flatnonzero(inner)
    fixed_nodes = np.flatnonzero(inner | outer)
    fixed = (3 * fixed_nodes[:, None] + np.arange(3)).ravel()
    values = np.zeros((fixed_nodes.size, 3, 6))
    root_rows = np.isin(fixed_nodes, on_root)
    for i in range(6):
        values[root_rows, :, i] = rigid_displacement(
            np.eye(6)[i], fe.node_mm[fixed_nodes[root_rows]], np.asarray(p_mm, float)
        )
    u, _ = solve_prescribed(fe.stiffness, fixed, values.reshape(-1, 6))
    kk = u.T @ (fe.stiffness @ u)
    n_dofs = fe.stiffness.shape[0]
    return SolidResult(0.5 * (kk + kk.T), n_dofs, layer.tets.shape[0], time.perf_counter() - t0)


def confined_slab_stiffness_N_per_mm(
    surface: Surface,
    n_layers: int,
    youngs_modulus_MPa: float,
    poisson_ratio: float,
    direction: int,
) -> float:
    """Force per unit displacement of the bottom of an axis-aligned slab (``flat_surface``)
    moved along axis ``direction`` (0 = x shear, 2 = z normal), top fixed, sides on rollers.

    Rollers: no displacement normal to each side face; for the x shear the faces ``x =
    const`` also hold ``y`` and ``z`` (the simple-shear field leaves them so), so the exact
    solution is the film law's uniform strain and the FE must reproduce it.
    """
    layer = extrude(surface, n_layers)
    fe = assemble(layer, youngs_modulus_MPa, poisson_ratio)
    x = fe.node_mm
    lo, hi = x.min(axis=0), x.max(axis=0)
    on_x = np.isclose(x[:, 0], lo[0]) | np.isclose(x[:, 0], hi[0])
    on_y = np.isclose(x[:, 1], lo[1]) | np.isclose(x[:, 1], hi[1])
    bottom = _on(layer.inner, fe.mesh, fe.node)
    top = _on(layer.outer, fe.mesh, fe.node)
    held = {0: on_x, 1: on_y}  # component -> side nodes holding it at zero
    if direction == 0:
        held = {1: on_x | on_y, 2: on_x}
    elif direction != 2:
        raise ValueError(f"direction must be 0 (shear) or 2 (normal), got {direction}")
    value = {}
    for c, mask in held.items():
        for n in np.flatnonzero(mask & ~bottom & ~top):
            value[3 * n + c] = 0.0
    for n in np.flatnonzero(bottom | top):
        for c in range(3):
            value[3 * n + c] = 1.0 if (bottom[n] and c == direction) else 0.0
    fixed = np.array(sorted(value))
    u, _ = solve_prescribed(fe.stiffness, fixed, np.array([[value[i]] for i in fixed]))
    return float(u[:, 0] @ (fe.stiffness @ u[:, 0]))
