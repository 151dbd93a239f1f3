"""The coal mesh backend against closed forms and against trimesh.

References: the closed-form segment-box distances of ``resolver.distance`` (outside: exact
minimisation of the piecewise quadratic; inside: the separating-axis depth) for box-shaped
meshes; trimesh's ray-parity containment and its closest-point query for a torus, a mesh no
closed form covers.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import resolver as rs
from resolver.scene.distance import segment_box, segment_box_distance
from resolver.scene.mesh_backend import MeshGeometry, winding_number

TOL = 1e-9
HALF = np.array([0.2, 0.1, 0.3])
SHIFT = np.array([0.7, 0.0, 0.0])  # the second box of the soup, 0.3 m clear of the first


def _capsules(rng, K, spread=0.6, length=0.25, r_max=0.1):
    p0 = rng.uniform(-spread, spread, (K, 3))
    p1 = p0 + rng.normal(size=(K, 3)) * length
    return p0, p1, rng.uniform(0.0, r_max, K)


def _box(half=HALF, shift=(0.0, 0.0, 0.0)):
    mesh = trimesh.creation.box(extents=2.0 * np.asarray(half))
    mesh.apply_translation(shift)
    return mesh


def _pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    T[:3, 3] = rng.normal(size=3) * 0.2
    return T


@pytest.mark.parametrize("convex", [True, False])
def test_box_mesh_matches_the_closed_form_at_5000_placements(convex):
    rng = np.random.default_rng(17)
    p0, p1, r = _capsules(rng, 5000)
    box = _box()
    mesh = MeshGeometry(box.vertices, box.faces, convex=convex)
    assert mesh.kind == ("convex" if convex else "solid")
    d = mesh.capsule_distances(p0, p1, r)
    exact = segment_box(p0, p1, HALF)[0] - r  # minus the depth when overlapping
    lean = segment_box_distance(p0, p1, np.broadcast_to(HALF, p0.shape)) - r
    clear = exact > 0.0
    assert clear.sum() > 2500 and (~clear).sum() > 300
    assert np.abs(d - lean)[clear].max() <= TOL
    assert np.abs(d - exact)[clear].max() <= TOL
    # Any overlap is a collision, never a positive distance, and no deeper than the truth.
    assert (d[~clear] <= 0.0).all()
    assert (d[~clear] >= exact[~clear] - TOL).all()
    if convex:  # EPA gives the exact depth
        assert np.abs(d - exact)[~clear].max() <= TOL


def test_soup_of_two_separated_boxes_matches_the_closed_form():
    rng = np.random.default_rng(18)
    p0, p1, r = _capsules(rng, 5000, spread=0.8)
    p0[:, 0] += 0.35
    p1[:, 0] += 0.35
    soup = trimesh.util.concatenate([_box(), _box(shift=SHIFT)])
    mesh = MeshGeometry(soup.vertices, soup.faces)
    assert mesh.watertight and mesh.kind == "solid" and mesh.n_triangles == 24
    exact = (
        np.minimum(segment_box(p0, p1, HALF)[0], segment_box(p0 - SHIFT, p1 - SHIFT, HALF)[0]) - r
    )
    d = mesh.capsule_distances(p0, p1, r)
    clear = exact > 0.0
    assert clear.sum() > 2500 and (~clear).sum() > 300
    assert np.abs(d - exact)[clear].max() <= TOL
    assert (d[~clear] <= 0.0).all()
    assert (d[~clear] >= exact[~clear] - TOL).all()


def test_rotated_convex_box_meshes_beyond_the_old_fcl_allowance():
    """The placements of the strict python-fcl xfail (capsules 5 mm .. 0.3 m from rotated
    box-shaped convex meshes of random size), now exact."""
    rng = np.random.default_rng(51)
    errors = []
    for _ in range(40):
        half = rng.uniform(0.015, 0.15, 3)
        T = _pose(rng)
        box = _box(half)
        mesh = MeshGeometry(box.vertices, box.faces, convex=True, pose=T)
        p0, p1, r = _capsules(rng, 200, spread=0.5, length=0.25)
        r = rng.uniform(0.04, 0.1, 200)
        R, t = T[:3, :3], T[:3, 3]
        exact = segment_box(((p0 - t) @ R), ((p1 - t) @ R), half)[0] - r
        keep = (exact >= 0.005) & (exact <= 0.3)
        errors.append(np.abs(mesh.capsule_distances(p0[keep], p1[keep], r[keep]) - exact[keep]))
    errors = np.concatenate(errors)
    assert errors.size > 2000
    assert errors.max() <= TOL


def test_a_capsule_inside_a_closed_mesh_is_a_collision():
    box = _box()
    inner = np.array([[-0.05, 0.0, -0.1]]), np.array([[0.05, 0.0, 0.1]])
    solid = MeshGeometry(box.vertices, box.faces)
    surface = MeshGeometry(box.vertices, box.faces, solid=False)
    r = 0.02
    # Distance from the segment to the box's surface: the smallest face gap of its ends
    # (min_i half_i − |x_i| is concave along the segment).
    gap = min(float(np.min(HALF - np.abs(p[0]))) for p in inner)
    assert solid.capsule_distances(*inner, r)[0] == pytest.approx(-(gap + r), abs=TOL)
    assert solid.capsule_distances(*inner, r)[0] >= segment_box(*inner, HALF)[0][0] - r - TOL
    assert surface.capsule_distances(*inner, r)[0] == pytest.approx(gap - r, abs=TOL)


def _brute_surface_distance(mesh: trimesh.Trimesh, pts: np.ndarray) -> np.ndarray:
    """Distance from each point to its nearest triangle, every triangle tried (trimesh's
    closest-point query, which prunes candidates, was seen to miss by up to 4e-7 m)."""
    out = np.empty(len(pts))
    tri = mesh.triangles
    for i, p in enumerate(pts):
        near = trimesh.triangles.closest_point(tri, np.broadcast_to(p, (len(tri), 3)))
        out[i] = np.linalg.norm(near - p, axis=1).min()
    return out


@pytest.mark.slow
def test_sign_and_distance_on_a_torus_agree_with_trimesh():
    """Points (capsules of zero length and radius) around a non-convex closed mesh: inside or
    outside as trimesh's ray test says, and as far as the nearest of all triangles."""
    torus = trimesh.creation.torus(
        major_radius=0.3, minor_radius=0.1, major_sections=32, minor_sections=12
    )
    mesh = MeshGeometry(torus.vertices, torus.faces)
    assert mesh.kind == "solid"
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.45, -0.45, -0.15], [0.45, 0.45, 0.15], (1500, 3))
    gap = _brute_surface_distance(torus, pts)
    far = gap > 1e-6  # ray tests are unreliable on the surface itself
    pts, gap = pts[far], gap[far]
    d = mesh.capsule_distances(pts, pts, 0.0)
    inside = torus.contains(pts)
    assert 150 < inside.sum() < len(pts) - 150
    np.testing.assert_array_equal(d < 0.0, inside)
    np.testing.assert_allclose(np.abs(d), gap, atol=TOL, rtol=0.0)
    np.testing.assert_array_equal(mesh.contains(pts), inside)


def test_sign_of_capsules_near_vertices_and_edges_of_a_cube():
    """Closest points on edges and corners take the edge and vertex pseudo-normals."""
    box = _box(half=(0.1, 0.1, 0.1))
    mesh = MeshGeometry(box.vertices, box.faces)
    rng = np.random.default_rng(4)
    corner = np.array([0.1, 0.1, 0.1])
    for scale in (1e-3, 0.05):
        x = corner + rng.normal(size=(2000, 3)) * scale
        d = mesh.capsule_distances(x, x, 0.0)
        exact = segment_box(x, x, np.full(3, 0.1))[0]
        clear = np.abs(exact) > 1e-12
        np.testing.assert_array_equal(d[clear] < 0.0, exact[clear] < 0.0)
        outside = exact > 0.0
        assert np.abs(d - exact)[outside].max() <= TOL
        # Inside, the depth of a point is its distance to the surface.
        assert np.abs(d - exact)[~outside & clear].max() <= TOL


def test_a_pose_equals_moving_the_vertices():
    rng = np.random.default_rng(5)
    T = _pose(rng)
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.08)
    placed = MeshGeometry(torus.vertices, torus.faces, pose=T)
    moved = MeshGeometry(torus.vertices @ T[:3, :3].T + T[:3, 3], torus.faces)
    p0, p1, r = _capsules(rng, 300)
    a, b = placed.capsule_distances(p0, p1, r), moved.capsule_distances(p0, p1, r)
    clear = b > 0.0
    assert clear.sum() > 150 and (~clear).sum() > 10
    np.testing.assert_allclose(a[clear], b[clear], atol=TOL, rtol=0.0)
    # Overlaps are reported as a bound of the depth, which depends on the traversal.
    assert (a[~clear] <= 0.0).all()


@pytest.mark.parametrize("shape", ["box", "torus", "surface"])
def test_cutoff_gives_lower_bounds_above_it_and_exact_values_below(shape):
    rng = np.random.default_rng(6)
    if shape == "torus":
        source = trimesh.creation.torus(major_radius=0.3, minor_radius=0.08)
    else:
        source = _box()
    faces = source.faces[2:] if shape == "surface" else source.faces
    T = _pose(rng)
    mesh = MeshGeometry(source.vertices, faces, pose=T)
    assert mesh.kind == ("surface" if shape == "surface" else "solid")
    p0, p1, r = _capsules(rng, 2000, spread=0.8)
    p0, p1 = p0 + T[:3, 3], p1 + T[:3, 3]
    exact = mesh.capsule_distances(p0, p1, r)
    cut = mesh.capsule_distances(p0, p1, r, cutoff=0.1)
    assert (cut <= exact + TOL).all()
    low = exact <= 0.1
    assert low.sum() > 100
    np.testing.assert_allclose(cut[low], exact[low], atol=TOL, rtol=0.0)
    assert (cut[~low] > 0.1).all()
    assert (cut < exact).sum() > 100  # bounds (box distances, a little below) replaced many


def test_open_mesh_counts_its_surface_only():
    box = _box()
    open_faces = box.faces[2:]  # one square face removed: its 4 edges are open
    mesh = MeshGeometry(box.vertices, open_faces)
    assert not mesh.watertight and mesh.kind == "surface"
    x = np.zeros((1, 3))
    assert mesh.capsule_distances(x, x, 0.0)[0] > 0.0
    with pytest.raises(rs.InvalidInput, match=r"solid=True needs a watertight mesh.*has 4 edges"):
        MeshGeometry(box.vertices, open_faces, solid=True, name="fixture")


def test_winding_number_is_one_inside_and_zero_outside():
    box = _box()
    w = winding_number(box.vertices, box.faces, np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(w, [1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("vertices", "faces", "kwargs", "match"),
    [
        (np.zeros((4, 2)), [[0, 1, 2]], {}, r"fix\.vertices: expected at least 3 points"),
        ([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]], [[0, 1, 2]], {}, r"fix\.vertices: 1 vertices"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], {}, r"fix\.faces: vertex index"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0.0, 1.0, 2.0]], {}, r"fix\.faces: expected int"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2]], {"convex": True}, "flat"),
        ("abc", [[0, 1, 2]], {}, r"fix\.vertices: expected a numeric"),
    ],
)
def test_bad_meshes_raise_invalid_input_naming_the_field(vertices, faces, kwargs, match):
    with pytest.raises(rs.InvalidInput, match=match):
        MeshGeometry(vertices, faces, name="fix", **kwargs)


def test_bad_options_and_capsules_raise_invalid_input():
    box = _box()
    with pytest.raises(rs.InvalidInput, match="convex hull is a solid"):
        MeshGeometry(box.vertices, box.faces, convex=True, solid=False)
    with pytest.raises(rs.InvalidInput, match=r"m\.pose"):
        MeshGeometry(box.vertices, box.faces, pose=np.ones((4, 4)), name="m")
    mesh = MeshGeometry(box.vertices, box.faces)
    with pytest.raises(rs.InvalidInput, match=r"shape \(K, 3\)"):
        mesh.capsule_distances(np.zeros((2, 3)), np.zeros((3, 3)), 0.1)
    with pytest.raises(rs.InvalidInput, match="radii"):
        mesh.capsule_distances(np.zeros((2, 3)), np.ones((2, 3)), [-0.1, 0.1])
    with pytest.raises(rs.InvalidInput, match="finite"):
        mesh.capsule_distances(np.full((1, 3), np.nan), np.ones((1, 3)), 0.1)
    assert mesh.capsule_distances(np.zeros((0, 3)), np.zeros((0, 3)), 0.1).shape == (0,)


def test_cutoff_still_catches_capsules_deep_inside_a_solid():
    """Capsules far from the surface but inside: the parity ray says inside, the value is
    negative and no deeper than the truth (checked with the closed-form box depth)."""
    half = np.array([0.5, 0.4, 0.3])
    box = trimesh.creation.box(extents=2.0 * half)
    box = trimesh.Trimesh(*trimesh.remesh.subdivide(box.vertices, box.faces))  # 48 triangles
    mesh = MeshGeometry(box.vertices, box.faces)
    rng = np.random.default_rng(8)
    p0 = rng.uniform(-0.6 * half, 0.6 * half, (500, 3))
    p1 = p0 + rng.normal(size=(500, 3)) * 0.05
    p0[:250] *= 3.0  # half of them outside
    p1[:250] *= 3.0
    r = np.full(500, 0.02)
    exact = segment_box(p0, p1, half)[0] - r
    cut = mesh.capsule_distances(p0, p1, r, cutoff=0.03)
    inside = exact < 0.0
    assert inside.sum() > 150
    assert (cut[inside] < 0.0).all() and (cut[inside] >= exact[inside] - TOL).all()
    assert (cut[~inside] > 0.0).all() and (cut[~inside] <= exact[~inside] + TOL).all()


def test_parity_rays_agree_with_trimesh_on_a_torus():
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.1)
    mesh = MeshGeometry(torus.vertices, torus.faces)
    rng = np.random.default_rng(12)
    pts = rng.uniform([-0.45, -0.45, -0.15], [0.45, 0.45, 0.15], (4000, 3))
    gap = np.abs(mesh.capsule_distances(pts, pts, 0.0))
    pts = pts[gap > 1e-6]
    inside = torus.contains(pts)
    assert 500 < inside.sum() < len(pts) - 500
    np.testing.assert_array_equal(mesh._ray_inside(pts), inside)


def test_pickles_for_process_pools():
    import pickle

    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.08)
    rng = np.random.default_rng(13)
    mesh = MeshGeometry(torus.vertices, torus.faces, pose=_pose(rng), name="ring")
    copy = pickle.loads(pickle.dumps(mesh))
    assert (copy.name, copy.kind, copy.watertight) == ("ring", "solid", True)
    p0, p1, r = _capsules(rng, 200)
    np.testing.assert_array_equal(
        copy.capsule_distances(p0, p1, r), mesh.capsule_distances(p0, p1, r)
    )


@pytest.mark.parametrize("solid", [True, False])
def test_capsules_near_a_torus_match_brute_force_over_every_triangle(solid):
    from triangle_reference import segment_triangle_distance

    torus = trimesh.creation.torus(
        major_radius=0.3, minor_radius=0.1, major_sections=40, minor_sections=12
    )
    mesh = MeshGeometry(torus.vertices, torus.faces, solid=solid)
    rng = np.random.default_rng(14)
    p0, p1, r = _capsules(rng, 300, spread=0.5, length=0.2, r_max=0.05)
    # And 40 short capsules along the core circle of the tube, inside it.
    theta = rng.uniform(-np.pi, np.pi, 40)
    core = np.column_stack([0.3 * np.cos(theta), 0.3 * np.sin(theta), np.zeros(40)])
    tangent = np.column_stack([-np.sin(theta), np.cos(theta), np.zeros(40)])
    core += rng.uniform(-0.02, 0.02, (40, 3))
    p0 = np.vstack([p0, core - 0.03 * tangent])
    p1 = np.vstack([p1, core + 0.03 * tangent])
    r = np.concatenate([r, rng.uniform(0.0, 0.02, 40)])
    tri = mesh.vertices[mesh.faces]
    M = len(tri)
    surface = np.array(
        [
            segment_triangle_distance(
                np.broadcast_to(p0[k], (M, 3)),
                np.broadcast_to(p1[k], (M, 3)),
                tri[:, 0],
                tri[:, 1],
                tri[:, 2],
            ).min()
            for k in range(len(p0))
        ]
    )
    d = mesh.capsule_distances(p0, p1, r)
    inside = torus.contains(p0) & (surface > 0.0)
    outside = (surface > r) & ~inside
    assert outside.sum() > 150
    np.testing.assert_allclose(d[outside], surface[outside] - r[outside], atol=TOL, rtol=0.0)
    assert (d[surface <= r] <= 0.0).all()
    if solid:
        assert inside.sum() >= 40
        np.testing.assert_allclose(d[inside], -(surface + r)[inside], atol=TOL, rtol=0.0)
    else:
        clear = inside & (surface > r)
        np.testing.assert_allclose(d[clear], (surface - r)[clear], atol=TOL, rtol=0.0)


def test_inconsistent_winding_is_repaired_for_solids():
    """Half the triangles of a torus flipped: still a solid, with the right signs."""
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.1)
    faces = torus.faces.copy()
    faces[::2] = faces[::2, ::-1]
    mesh = MeshGeometry(torus.vertices, faces)
    assert mesh.kind == "solid"
    rng = np.random.default_rng(15)
    pts = rng.uniform([-0.45, -0.45, -0.15], [0.45, 0.45, 0.15], (1000, 3))
    d = mesh.capsule_distances(pts, pts, 0.0)
    keep = np.abs(d) > 1e-6
    np.testing.assert_array_equal(d[keep] < 0.0, torus.contains(pts[keep]))


def test_closest_points_are_witnesses_of_the_distance():
    rng = np.random.default_rng(16)
    T = _pose(rng)
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.08)
    mesh = MeshGeometry(torus.vertices, torus.faces, pose=T)
    p0, p1, r = _capsules(rng, 300, spread=0.6)
    p0, p1 = p0 + T[:3, 3], p1 + T[:3, 3]
    d, on_capsule, on_mesh = mesh.closest_points(p0, p1, r)
    np.testing.assert_array_equal(d, mesh.capsule_distances(p0, p1, r))
    clear = d > 0.0
    assert clear.sum() > 100
    np.testing.assert_allclose(
        np.linalg.norm(on_capsule - on_mesh, axis=1)[clear], d[clear], atol=TOL
    )
    # The mesh witness lies on the placed surface; the capsule witness on the capsule's.
    local = (on_mesh - T[:3, 3]) @ T[:3, :3]
    _, gap, _ = trimesh.proximity.closest_point(torus, local)
    assert gap.max() <= 1e-6
    u = p1 - p0
    t = np.clip(np.einsum("ij,ij->i", on_capsule - p0, u) / np.einsum("ij,ij->i", u, u), 0, 1)
    axis_gap = np.linalg.norm(on_capsule - (p0 + t[:, None] * u), axis=1)
    np.testing.assert_allclose(axis_gap[clear], r[clear], atol=1e-9)
