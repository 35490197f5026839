"""The Feeder stand-in: the paper's vertex count and size, a closed surface with outward normals."""

from collections import Counter

import numpy as np

from rigidbench.experiments.models import feeder


def test_vertex_count_and_bounding_box():
    model = feeder()
    assert model.vertices.shape == (32, 3)
    np.testing.assert_array_equal(np.ptp(model.vertices, axis=0), [322, 84, 151])
    assert len(np.unique(model.vertices, axis=0)) == 32


def test_closed_surface_each_edge_used_once_in_each_direction():
    model = feeder()
    directed = Counter((f[i], f[(i + 1) % len(f)]) for f in model.faces for i in range(len(f)))
    assert all(count == 1 for count in directed.values())
    assert all((b, a) in directed for a, b in directed)
    assert len(model.vertices) - len(model.edges) + len(model.faces) == 2  # Euler, genus 0
    assert len(model.edges) == 48


def test_faces_are_planar_and_normals_point_outwards():
    model = feeder()
    for face, normal in zip(model.faces, model.face_normals, strict=True):
        heights = model.vertices[list(face)] @ normal
        assert np.ptp(heights) < 1e-9
    assert model.volume > 0
    # A point just outside each face's triangles, along the normal, lies outside the solid.
    centroid_outside = []
    for triangle in model.triangles:
        a, b, c = model.vertices[triangle]
        normal = np.cross(b - a, c - a)
        probe = (a + b + c) / 3 + 1e-3 * normal / np.linalg.norm(normal)
        centroid_outside.append(_winding_number(model, probe) == 0)
    assert all(centroid_outside)


def test_direction_features_are_unit_vectors():
    model = feeder()
    np.testing.assert_allclose(np.linalg.norm(model.face_normals, axis=1), 1)
    np.testing.assert_allclose(np.linalg.norm(model.edge_directions, axis=1), 1)
    assert model.face_normals.shape == (18, 3) and model.edge_directions.shape == (48, 3)


def test_surface_samples_lie_on_faces(rng):
    model = feeder()
    points, normals = model.sample_surface(rng, 500)
    on_a_face = np.zeros(500, bool)
    for face, normal in zip(model.faces, model.face_normals, strict=True):
        offset = model.vertices[face[0]] @ normal
        on_a_face |= (np.abs(points @ normal - offset) < 1e-9) & (np.abs(normals @ normal - 1) < 1e-12)
    assert on_a_face.all()
    assert (points >= -1e-9).all() and (points <= [322 + 1e-9, 84 + 1e-9, 151 + 1e-9]).all()


def _winding_number(model, point) -> int:
    """Generalised winding number (solid angles of the outward triangles / 4 pi): 1 inside, 0 outside."""
    total = 0.0
    for triangle in model.triangles:
        a, b, c = model.vertices[triangle] - point
        la, lb, lc = np.linalg.norm([a, b, c], axis=1)
        numerator = np.dot(a, np.cross(b, c))
        denominator = la * lb * lc + np.dot(a, b) * lc + np.dot(b, c) * la + np.dot(c, a) * lb
        total += 2 * np.arctan2(numerator, denominator)
    return round(total / (4 * np.pi))


def test_winding_number_sees_the_inside():
    assert _winding_number(feeder(), np.array([300.0, 42.0, 10.0])) == 1
