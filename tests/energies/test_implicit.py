from pathlib import Path

import numpy as np
import pytest
import trimesh

from energies.implicit import MeshImplicit, merge_close_vertices, merge_digits
from energies.surfaces import Cylinder, Sphere


def sphere(subdivisions=5):
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)


def tessellation_error_of_sphere(mesh):
    """Largest gap between a unit sphere and an inscribed mesh: 1 - inradius of a face."""
    centers = mesh.triangles_center
    return 1.0 - np.min(np.abs(np.einsum("ij,ij->i", centers, mesh.face_normals)))


def spherical_shell(rng, count, low, high):
    v = rng.normal(size=(count, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * rng.uniform(low, high, (count, 1))


def test_unit_sphere_pins_the_sign_negative_inside():
    mesh = MeshImplicit(sphere(3))
    value, gradient = mesh.implicit([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    assert value[0] < -0.9 and value[1] == pytest.approx(1.0, abs=0.02)
    np.testing.assert_allclose(gradient[1], [0.0, 0.0, 1.0], atol=1e-9)


def test_sphere_mesh_matches_analytic_distance():
    mesh = sphere(5)
    implicit = MeshImplicit(mesh)
    assert implicit.closed
    tolerance = tessellation_error_of_sphere(mesh)
    points = spherical_shell(np.random.default_rng(1), 4000, 0.2, 2.0)
    value, gradient = implicit.implicit(points)
    exact, exact_gradient = Sphere([0, 0, 0], 1.0).implicit(points)
    assert np.abs(value - exact).max() <= tolerance * 1.01
    far = np.abs(exact) > 0.05
    assert np.all(np.sign(value[far]) == np.sign(exact[far]))
    np.testing.assert_allclose(gradient[far], exact_gradient[far], atol=0.05)


def test_cylinder_mesh_matches_analytic_distance_away_from_the_caps():
    radius, height, sections = 0.5, 5.0, 256
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    implicit = MeshImplicit(mesh)
    tolerance = radius * (1 - np.cos(np.pi / sections))
    rng = np.random.default_rng(2)
    angle = rng.uniform(0, 2 * np.pi, 4000)
    rho = rng.uniform(0.0, 2.0 * radius, 4000)
    points = np.stack(
        [rho * np.cos(angle), rho * np.sin(angle), rng.uniform(-1.0, 1.0, 4000)], axis=1
    )
    value, _ = implicit.implicit(points)
    exact, _ = Cylinder([0, 0, 0], [0, 0, 1], radius).implicit(points)
    assert np.abs(value - exact).max() <= tolerance * 1.01
    far = np.abs(exact) > 2 * tolerance
    assert np.all(np.sign(value[far]) == np.sign(exact[far]))


def test_mesh_with_a_small_hole_keeps_a_sensible_inside():
    mesh = sphere(4)
    near_pole = mesh.triangles_center[:, 2] > 0.97
    holed = mesh.copy()
    holed.update_faces(~near_pole)
    holed.remove_unreferenced_vertices()
    assert not holed.is_watertight
    implicit = MeshImplicit(holed)
    assert not implicit.closed
    rng = np.random.default_rng(3)
    inside = spherical_shell(rng, 3000, 0.0, 0.9)
    outside = spherical_shell(rng, 3000, 1.1, 3.0)
    assert np.all(implicit.implicit(inside)[0] < 0)
    assert np.all(implicit.implicit(outside)[0] > 0)
    # through the hole itself: just inside and just outside the missing cap
    assert implicit.implicit([[0.0, 0.0, 0.9]])[0][0] < 0
    assert implicit.implicit([[0.0, 0.0, 1.1]])[0][0] > 0


def test_sign_is_right_at_vertices_and_edges_of_a_box():
    implicit = MeshImplicit(trimesh.creation.box(extents=(2.0, 2.0, 2.0)))
    corners = np.array([[1.0, 1.0, 1.0], [-1.0, 1.0, -1.0]])
    edges = np.array([[1.0, 0.3, 1.0], [0.0, -1.0, 1.0]])
    for feature in (corners, edges):
        assert np.all(implicit.implicit(feature * 1.01)[0] > 0)
        assert np.all(implicit.implicit(feature * 0.99)[0] < 0)
    value, gradient = implicit.implicit([[2.0, 2.0, 2.0]])
    assert value[0] == pytest.approx(np.sqrt(3.0))
    np.testing.assert_allclose(gradient[0], np.ones(3) / np.sqrt(3.0), atol=1e-12)


def test_on_the_surface_the_gradient_is_the_face_normal():
    implicit = MeshImplicit(trimesh.creation.box(extents=(2.0, 2.0, 2.0)))
    query = implicit.query([[0.2, 0.1, 1.0]])
    assert query.value[0] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(query.gradient[0], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(query.normal[0], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(query.closest[0], [0.2, 0.1, 1.0])


def test_input_mesh_is_not_modified():
    mesh = sphere(2)
    vertices = mesh.vertices.copy()
    MeshImplicit(mesh).implicit([[0.0, 0.0, 0.5]])
    np.testing.assert_array_equal(mesh.vertices, vertices)


def test_empty_mesh_is_refused():
    with pytest.raises(ValueError, match="no faces"):
        MeshImplicit(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))


def test_long_thin_faces_are_split_for_the_tree_without_changing_the_surface():
    box = trimesh.creation.box(extents=(10.0, 1.0, 1.0))
    implicit = MeshImplicit(box)
    assert len(implicit.faces) > len(box.faces)
    points = np.random.default_rng(4).uniform(-6, 6, (500, 3))
    exact, _, _ = igl_distances(box, points)
    np.testing.assert_allclose(np.abs(implicit.implicit(points)[0]), exact, atol=1e-12)


def igl_distances(mesh, points):
    import igl

    tree = igl.AABB()
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    tree.init(vertices, faces)
    squared, face, closest = tree.squared_distance(vertices, faces, points)
    return np.sqrt(squared), face, closest


def test_side_signed_distance_has_the_same_square_and_a_consistent_gradient():
    implicit = MeshImplicit(sphere(3))
    rng = np.random.default_rng(5)
    points = spherical_shell(rng, 300, 0.5, 1.8)
    value, gradient = implicit.side_implicit(points)
    signed, _ = implicit.implicit(points)
    np.testing.assert_allclose(value**2, signed**2, atol=1e-12)
    eps = 1e-6
    for j in range(3):
        step = np.zeros(3)
        step[j] = eps
        numeric = (
            implicit.side_implicit(points + step)[0] ** 2
            - implicit.side_implicit(points - step)[0] ** 2
        ) / (2 * eps)
        np.testing.assert_allclose(2 * value * gradient[:, j], numeric, atol=1e-6)


MESHES = Path(__file__).resolve().parents[2] / "meshes"


@pytest.mark.parametrize("offset", [0.0, 1e6, 1e9, 1e12])
def test_vertices_far_from_the_origin_merge_as_near_it(offset):
    mesh = trimesh.load(MESHES / "elbow_45.stl", process=False)
    expected = mesh.copy()
    expected.merge_vertices(digits_vertex=merge_digits(mesh.scale))
    moved = mesh.copy()
    moved.apply_translation([offset * mesh.scale, -offset * mesh.scale, 0.0])
    merge_close_vertices(moved, moved.scale)
    assert len(moved.vertices) == len(expected.vertices)
    np.testing.assert_allclose(moved.area, expected.area, rtol=max(1e-12, 1e-15 * offset * 10))
    if offset == 0.0:  # near the origin, exactly trimesh's merge
        np.testing.assert_array_equal(moved.vertices, expected.vertices)
