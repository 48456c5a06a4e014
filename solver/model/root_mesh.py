"""The idealised root of ``solver.model.root`` as a closed triangulated tooth (NumPy only).

The same surfaces as ``root.root_quadrature`` in the root-local frame (origin at the cervical
line centre, ``x`` mesial, ``y`` buccal, ``z`` occlusal): the trunk wall from the furcation to
the cervical line, the furcation roof and two elliptic paraboloids, sampled at shared points
so that they meet edge to edge; closed above the cervical line by a prism crown and a flat
occlusal cap. Faces wound with outward normals. A test and sample object for the mesh
quadrature of ``solver.model.tooth_mesh``: its root surface tends to the analytic one as
``n`` grows.
"""

from __future__ import annotations

import numpy as np

from solver.model.root import RootGeometry


class _Soup:
    """Triangles as corner coordinates; shared points are merged at the end."""

    def __init__(self) -> None:
        self.tris: list[np.ndarray] = []

    def add(self, tris: np.ndarray, outward: np.ndarray) -> None:
        """Add (T, 3, 3) triangles, flipping those whose normal opposes ``outward`` (T, 3)."""
        tris = np.asarray(tris, dtype=float)
        if tris.size == 0:
            return
        nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        flip = np.einsum("ij,ij->i", nrm, outward) < 0.0
        tris[flip] = tris[flip][:, [0, 2, 1]]
        self.tris.append(tris)

    def grid(self, pts: np.ndarray, outward: np.ndarray) -> None:
        """Two triangles per cell of a (m, n, 3) grid; ``outward`` per cell (m-1, n-1, 3)."""
        a, b = pts[:-1, :-1], pts[1:, :-1]
        c, d = pts[1:, 1:], pts[:-1, 1:]
        out = np.asarray(outward).reshape(-1, 3)
        self.add(np.stack([a, b, c], axis=2).reshape(-1, 3, 3), out)
        self.add(np.stack([a, c, d], axis=2).reshape(-1, 3, 3), out)

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (V, 3) and faces (F, 3) with coincident points merged (1e-9 mm); faces that
        collapse to a segment are dropped."""
        tris = np.concatenate(self.tris, axis=0)
        key = np.round(tris.reshape(-1, 3) * 1e9).astype(np.int64)
        _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
        vertices = tris.reshape(-1, 3)[first]
        faces = inverse.reshape(-1, 3)
        ok = (
            (faces[:, 0] != faces[:, 1])
            & (faces[:, 1] != faces[:, 2])
            & (faces[:, 0] != faces[:, 2])
        )
        return vertices, faces[ok]


def root_tooth_mesh(
    root: RootGeometry, n: int = 8, crown_height_mm: float = 7.0
) -> tuple[np.ndarray, np.ndarray]:
    """Closed tooth (vertices mm, faces) whose part below ``z = 0`` is ``root``'s surface.

    ``n`` sets the resolution: ``n`` points per quarter of each root's ellipse, ``n`` rings
    along each paraboloid, ``n`` rows up the trunk, ``n`` across the furcation roof.
    """
    if n < 2:
        raise ValueError(f"n must be at least 2, got {n}")
    c = 0.5 * root.root_separation_mm
    a = 0.5 * root.root_mesiodistal_width_mm
    b = 0.5 * root.buccolingual_width_mm
    trunk, length = root.trunk_length_mm, root.free_root_length_mm
    z_f = -trunk
    soup = _Soup()
    q = n
    phi = np.arange(4 * q + 1) * (0.5 * np.pi / q)  # closed ring, 0 .. 2 pi

    # two paraboloids: rings rho = k / n (rho = 1 is the base ellipse at the furcation)
    rho = np.linspace(0.0, 1.0, n + 1) ** 0.75  # finer near the base, where z changes fastest
    rho[0], rho[-1] = 0.0, 1.0
    for side in (1.0, -1.0):
        cx = side * c
        r, ph = np.meshgrid(rho, phi, indexing="ij")
        pts = np.stack(
            [cx + a * r * np.cos(ph), b * r * np.sin(ph), -root.root_length_mm + length * r**2], -1
        )
        mid = 0.25 * (pts[:-1, :-1] + pts[1:, :-1] + pts[1:, 1:] + pts[:-1, 1:])
        out = mid - np.array([cx, 0.0, 0.0])
        out[..., 2] = -0.5 * a  # outward and downward
        soup.grid(pts, out)

    # trunk outline at the furcation, counter-clockwise seen from above
    x_mid = np.linspace(c - a, -(c - a), n + 1)[1:-1] if c > a else np.zeros(0)
    mesial_in = c + a * np.cos(phi[q : 2 * q + 1])  # x from c to c - a
    distal_in = -c + a * np.cos(phi[: q + 1])  # x from -c + a to -c
    columns = np.concatenate([mesial_in, x_mid, distal_in])  # x from c to -c
    outer_m = [
        (c + a * np.cos(p), b * np.sin(p)) for p in np.concatenate([phi[3 * q : 4 * q], phi[:q]])
    ]
    outer_d = [(-c + a * np.cos(p), b * np.sin(p)) for p in phi[q : 3 * q]]
    line_b = [(x, b) for x in columns[:-1]]
    line_l = [(x, -b) for x in columns[::-1][:-1]]
    outline = np.array(outer_m + line_b + outer_d + line_l + [outer_m[0]])

    def wall(z_lo: float, z_hi: float, rows: int) -> None:
        zs = np.linspace(z_lo, z_hi, rows + 1)
        pts = np.stack(
            [
                np.broadcast_to(outline[:, 0], (rows + 1, len(outline))),
                np.broadcast_to(outline[:, 1], (rows + 1, len(outline))),
                np.broadcast_to(zs[:, None], (rows + 1, len(outline))),
            ],
            -1,
        ).transpose(1, 0, 2)
        mid = 0.5 * (pts[:-1, :-1] + pts[1:, 1:])
        out = mid.copy()
        out[..., 0] = mid[..., 0] - np.clip(mid[..., 0], -c, c)
        out[..., 2] = 0.0
        soup.grid(pts, out)

    wall(z_f, 0.0, n)
    wall(0.0, crown_height_mm, max(2, n // 2))
    # occlusal cap: a fan from the centre
    top = np.column_stack([outline, np.full(len(outline), crown_height_mm)])
    centre = np.array([0.0, 0.0, crown_height_mm])
    fan = np.stack([np.broadcast_to(centre, top[:-1].shape), top[:-1], top[1:]], axis=1)
    soup.add(fan, np.tile([0.0, 0.0, 1.0], (len(fan), 1)))

    # furcation roof: columns at x, buccal half from the edge (ellipse or y = 0) up to y = b
    edge = np.zeros_like(columns)
    inside = np.abs(np.abs(columns) - c) <= a
    edge[inside] = b * np.sqrt(np.clip(1.0 - ((np.abs(columns[inside]) - c) / a) ** 2, 0.0, 1.0))
    edge[: q + 1] = b * np.sin(phi[q : 2 * q + 1])  # exactly the ring's points
    edge[-(q + 1) :] = b * np.sin(phi[: q + 1])
    t = np.linspace(0.0, 1.0, n + 1)
    for ys in (1.0, -1.0):
        y = ys * (edge[:, None] + (b - edge[:, None]) * t[None, :])
        pts = np.stack([np.broadcast_to(columns[:, None], y.shape), y, np.full(y.shape, z_f)], -1)
        down = np.tile([0.0, 0.0, -1.0], (len(columns) - 1, n, 1))
        soup.grid(pts, down)
    return soup.mesh()
