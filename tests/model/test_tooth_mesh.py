"""The film law over a triangulated root: against the analytic quadrature of the default
root, invariance under rigid motions and mirroring, clipping, axes and hashing."""

import math

import numpy as np
import pytest
import trimesh

from solver.model import anatomy, pdl
from solver.model import tooth_mesh as tm
from solver.model.case import Molar, MolarAnatomy, Pdl
from solver.model.inputs import anatomy_stiffness_and_cr, film_constants, root_geometry
from solver.model.root import root_quadrature
from solver.model.root_mesh import root_tooth_mesh
from solver.model.tooth_axes import (
    fdi_to_universal,
    frame_from_axes_file,
    universal_to_fdi,
)

KN, KS = film_constants(Pdl())
ROOT = root_geometry()
UPRIGHT = tm.frame_from_axes([0.0, 0.0, 3.0], [1, 0, 0], [0, 1, 0], [0, 0, 1])


def _analytic() -> tuple[np.ndarray, np.ndarray, float]:
    k0 = pdl.root_stiffness(ROOT, KN, KS)
    cr = pdl.centre_of_resistance(k0, np.zeros(3))
    return pdl.stiffness_about(k0, np.zeros(3), cr), cr, root_quadrature(ROOT).area_mm2


def _mesh_root(n: int):
    v, f = root_tooth_mesh(ROOT, n)
    corners = tm.triangle_corners(v, f)
    r = tm.root_of_mesh(corners, UPRIGHT, cervical_point_mm=[0, 0, 0], cervical_normal=[0, 0, 1])
    k, cr = tm.film_stiffness_and_cr(r.normal_matrix, r.shear_matrix, KN, KS)
    return r, k, cr


def test_sample_tooth_is_a_closed_outward_surface():
    v, f = root_tooth_mesh(ROOT, 8)
    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def test_mesh_reproduces_the_analytic_root_and_converges():
    """Errors against root.root_quadrature (Gauss-Legendre on the exact surfaces), n = 8, 16,
    32: second order in the facet size (each doubling divides the error by about 4), under
    1 % at n = 16 and n = 32 (the table of docs/MODEL.md)."""
    k_ref, cr_ref, area_ref = _analytic()
    scale = np.abs(k_ref).max()
    errors = []
    for n in (8, 16, 32):
        r, k, cr = _mesh_root(n)
        e_k = np.abs(k - k_ref).max() / scale
        e_diag = np.abs(np.diag(k) / np.diag(k_ref) - 1).max()
        e_cr = abs(cr[2] - cr_ref[2]) / abs(cr_ref[2])
        e_area = abs(r.root_surface_area_mm2 / area_ref - 1)
        errors.append((e_k, e_diag, e_cr, e_area))
        assert abs(cr[0]) < 1e-12 and abs(cr[1]) < 1e-9  # symmetric root: CR on the axis
    for coarse, fine in zip(errors, errors[1:], strict=False):
        for a, b in zip(coarse, fine, strict=True):
            assert 3.0 < a / b < 5.0
    for e in errors[1:]:
        assert max(e) < 0.01


def test_root_length_and_crown_height_of_the_sample():
    r, _, _ = _mesh_root(8)
    assert r.root_length_mm == pytest.approx(ROOT.root_length_mm, rel=1e-12)
    assert r.crown_height_mm == pytest.approx(7.0, rel=1e-12)


def test_moments_match_the_pointwise_sums():
    """tooth_mesh.geometry_matrices (from moments) against pdl.surface_geometry_matrices."""
    quad = root_quadrature(ROOT, 12)
    for mine, theirs in zip(
        tm.geometry_matrices(quad), pdl.surface_geometry_matrices(quad), strict=True
    ):
        assert np.allclose(mine, theirs, rtol=0, atol=1e-12 * np.abs(theirs).max())


def _rotation(seed: int) -> np.ndarray:
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _asymmetric_tooth():
    """The sample tooth sheared and bent so that no axis is a symmetry axis."""
    v, f = root_tooth_mesh(ROOT, 8)
    v = v.copy()
    v[:, 0] += 0.08 * v[:, 2] + 0.01 * v[:, 2] ** 2
    v[:, 1] *= 1.0 + 0.03 * v[:, 0]
    return v, f


@pytest.mark.parametrize("estimated", [False, True])
def test_rigid_motion_gives_the_same_tooth(estimated):
    v, f = _asymmetric_tooth()
    rot, shift = _rotation(7), np.array([31.0, -12.5, 57.25])
    v2 = v @ rot.T + shift

    def record(vertices, frame):
        corners = tm.canonical_order(vertices, f)
        frame = tm.estimate_frame(corners) if estimated else frame
        r = tm.root_of_mesh(corners, frame, cervical_depth_mm=7.0)
        k, cr = tm.film_stiffness_and_cr(r.normal_matrix, r.shear_matrix, KN, KS)
        return k, cr, r

    moved = tm.ToothFrame(rot @ UPRIGHT.centre_mm + shift, rot[:, 0], rot[:, 1], rot[:, 2])
    k1, cr1, r1 = record(v, UPRIGHT)
    k2, cr2, r2 = record(v2, moved)
    assert np.allclose(k1, k2, rtol=0, atol=1e-9 * np.abs(k1).max())
    assert np.allclose(cr1, cr2, rtol=0, atol=1e-9 * np.abs(cr1).max())
    assert r2.root_surface_area_mm2 == pytest.approx(r1.root_surface_area_mm2, rel=1e-9)
    # the CR relative to the tooth, in mesh coordinates, moves with it
    cr_mesh1 = r1.origin_mm + r1.frame.rotation.T @ cr1
    cr_mesh2 = r2.origin_mm + r2.frame.rotation.T @ cr2
    assert np.allclose(rot @ cr_mesh1 + shift, cr_mesh2, rtol=0, atol=1e-9 * 60)


def test_mirror_image_with_mirrored_axes_is_the_same_tooth():
    v, f = _asymmetric_tooth()
    mirror = np.diag([-1.0, 1.0, 1.0])
    v2, f2 = v @ mirror, f[:, [0, 2, 1]]  # a reflection turns the winding inwards: re-wind
    frame2 = tm.ToothFrame(
        UPRIGHT.centre_mm @ mirror, np.array([-1.0, 0, 0]), UPRIGHT.buccal, UPRIGHT.occlusal
    )
    assert frame2.mirrored
    out = []
    for vv, ff, fr in ((v, f, UPRIGHT), (v2, f2, frame2)):
        r = tm.root_of_mesh(tm.canonical_order(vv, ff), fr, cervical_depth_mm=7.0)
        out.append(tm.film_stiffness_and_cr(r.normal_matrix, r.shear_matrix, KN, KS))
    assert np.allclose(out[0][0], out[1][0], rtol=0, atol=1e-9 * np.abs(out[0][0]).max())


def test_clipping_a_box_at_a_tilted_plane():
    """A 10 x 10 x 20 box (12 triangles) cut by a plane: area below against the closed form."""
    box = trimesh.creation.box(extents=[10.0, 10.0, 20.0])
    corners = tm.triangle_corners(box.vertices, box.faces)
    tilt = math.radians(20.0)
    n = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    h = (corners - np.array([0.0, 0.0, 2.0])) @ n
    below = tm.clip_below(corners, h)
    area = np.linalg.norm(tm.area_vectors(below), axis=1).sum()
    # box z in [-10, 10]; plane z = 2 - tan(tilt) x: bottom 100, walls up to the plane
    t = math.tan(tilt)
    walls = 10 * (12 - t * 5) + 10 * (12 + t * 5) + 2 * 10 * 12
    assert area == pytest.approx(100.0 + walls, rel=1e-12)


def test_hash_names_the_geometry_not_the_order():
    v, f = root_tooth_mesh(ROOT, 4)
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(v))
    inverse = np.argsort(perm)
    f2 = inverse[f][rng.permutation(len(f))]
    f2 = np.roll(f2, 1, axis=1)  # start each face at another corner, same winding
    a = tm.geometry_sha256(tm.canonical_order(v, f))
    assert a == tm.geometry_sha256(tm.canonical_order(v[perm], f2))
    moved = v.copy()
    moved[0, 0] += 1e-3
    assert a != tm.geometry_sha256(tm.canonical_order(moved, f))


def test_crown_inclination_sign_and_size():
    n = np.array([0.0, 0.0, 1.0])
    for angle in (-24.0, -12.0, 0.0, 15.0):
        a = math.radians(angle)
        z = np.array([0.0, math.sin(a), math.cos(a)])  # crown towards +y (buccal) if a > 0
        frame = tm.frame_from_axes([0, 0, 0], [1, 0, 0], [0, math.cos(a), -math.sin(a)], z)
        assert tm.crown_inclination_deg(frame, n) == pytest.approx(angle, abs=1e-12)


def test_occlusal_plane_fit():
    rng = np.random.default_rng(5)
    normal = np.array([0.1, -0.2, 1.0]) / np.linalg.norm([0.1, -0.2, 1.0])
    basis = np.linalg.svd(normal[None, :])[2][1:]
    pts = rng.normal(size=(8, 2)) * 20 @ basis + 3.0 * normal
    got = tm.fit_occlusal_normal(pts, towards=np.array([0, 0, 1.0]))
    assert np.allclose(got, normal, atol=1e-12)
    with pytest.raises(tm.MeshError):
        tm.fit_occlusal_normal(pts[:2], towards=normal)


def test_tooth_numbers():
    # FDI 36 is the lower left first molar, Universal 19; 46 is Universal 30; 18 is 1.
    assert [fdi_to_universal(t) for t in (36, 46, 18, 11, 21, 28, 38, 31, 41, 48)] == [
        19,
        30,
        1,
        8,
        9,
        16,
        17,
        24,
        25,
        32,
    ]
    assert all(
        universal_to_fdi(fdi_to_universal(t)) == t
        for q in (1, 2, 3, 4)
        for t in range(10 * q + 1, 10 * q + 9)
    )
    for bad in (19, 50, 10):
        with pytest.raises(tm.MeshError):
            fdi_to_universal(bad)


def test_open_full_jaw_axes_entry():
    """Patient 26's tooth 19 entry of teeth_axes_mandible.json (Open-Full-Jaw): x distal."""
    entry = {
        "c": [75.79403131750499, 29.77517641079794, 56.60030144875782],
        "x": [76.21669037750797, 30.674324809327846, 56.7138420864982],
        "y": [76.62006931806131, 29.34143685535667, 56.960205907861216],
        "z": [75.42117673374037, 29.833504409792514, 57.52635614687181],
    }
    frame = frame_from_axes_file({"19": entry}, 19)
    c = np.array(entry["c"])
    assert np.dot(frame.mesial, np.array(entry["x"]) - c) < -0.99
    assert np.dot(frame.occlusal, np.array(entry["z"]) - c) > 0.99
    assert not frame.mirrored  # a left molar: mesial x buccal = occlusal
    with pytest.raises(tm.MeshError):
        frame_from_axes_file({"19": entry}, 30)


def test_record_of_the_sample_tooth_and_the_case_it_makes():
    v, f = root_tooth_mesh(ROOT, 16)
    axes = {
        "crown_centre_mm": [0, 0, 3.0],
        "mesial": [1, 0, 0],
        "buccal": [0, 1, 0],
        "occlusal": [0, 0, 1],
    }
    rec = anatomy.build_record(
        v,
        f,
        tooth_fdi=36,
        kn=KN,
        ks=KS,
        axes=axes,
        cervical_depth_mm=7.0,
        occlusal_normal=[0, 0, 1],
    )
    k_ref, cr_ref, area_ref = _analytic()
    assert rec["root_surface_area_mm2"] == pytest.approx(area_ref, rel=0.002)
    assert rec["cr_depth_below_cervical_line_mm"] == pytest.approx(-cr_ref[2], rel=0.01)
    assert rec["crown_inclination_deg"] == pytest.approx(0.0, abs=1e-12)
    molar = Molar(anatomy=MolarAnatomy.model_validate(rec["case_anatomy"]))
    k_case, _ = anatomy_stiffness_and_cr(molar)
    assert np.allclose(k_case, np.array(rec["stiffness_about_cr"]), rtol=1e-12, atol=0)
    # the case's film applies: doubling the PDL modulus doubles K
    stiff = Molar(anatomy=molar.anatomy, pdl=Pdl(youngs_modulus_MPa=0.26))
    assert np.allclose(anatomy_stiffness_and_cr(stiff)[0], 2 * k_case, rtol=1e-12)


@pytest.mark.parametrize(
    ("change", "rule"),
    [
        ("scale", "plausible_size"),
        ("invert", "inverted_faces"),
        ("degenerate", "degenerate_faces"),
        ("high_cervix", "root_below_cervical_line"),
    ],
)
def test_bad_meshes_name_their_rule(change, rule):
    v, f = root_tooth_mesh(ROOT, 4)
    kwargs = {}
    if change == "scale":
        v = v * 100.0
    elif change == "invert":
        f = f[:, [0, 2, 1]]
    elif change == "degenerate":
        f = np.vstack([f, [[f[0, 0], f[0, 0], f[0, 1]]]])
    else:
        kwargs["cervical_depth_mm"] = 30.0
    with pytest.raises(tm.MeshError) as err:
        anatomy.build_record(v, f, tooth_fdi=36, kn=KN, ks=KS, **kwargs)
    assert err.value.rule == rule
