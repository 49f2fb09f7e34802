"""Surface points: evaluation, closest-point location against libigl, staying inside faces."""

import igl
import numpy as np

from layoutopt import SurfacePoints, TriMesh, locate
from layoutopt.surface import shapes
from layoutopt.surface.points import INSIDE_EPS, barycentric, push_inside


def test_locate_agrees_with_igl_closest_points():
    m = TriMesh(*shapes.torus(24, 12))
    rng = np.random.default_rng(1)
    X = rng.uniform(-1.6, 1.6, (400, 3)) * [1, 1, 0.5]
    pts, dist = locate(m, X)
    sqd, _, C = igl.point_mesh_squared_distance(X, m.V, m.F)
    assert np.allclose(dist, np.sqrt(sqd), atol=1e-9)
    # the located point is the closest point up to the inward push
    assert np.abs(pts.positions(m) - C).max() < 1e-7
    assert (pts.bary >= INSIDE_EPS * 0.999).all()
    assert np.allclose(pts.bary.sum(1), 1.0)


def test_points_on_the_surface_locate_to_themselves():
    m = TriMesh(*shapes.icosphere(2))
    rng = np.random.default_rng(2)
    face = rng.integers(0, m.num_faces, 200)
    bary = rng.dirichlet([2, 2, 2], 200)
    P = SurfacePoints(face, bary).positions(m)
    found, dist = locate(m, P)
    assert dist.max() < 1e-12
    assert np.abs(found.positions(m) - P).max() < 1e-7


def test_push_inside_moves_boundary_points_in_and_keeps_inner_ones():
    b = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    out = push_inside(b, 1e-6)
    assert (out.min(1) >= 1e-6 * (1 - 1e-9)).all()
    assert np.allclose(out.sum(1), 1)
    assert np.array_equal(out[2], b[2] / b[2].sum())
    assert np.abs(out - b).max() < 1e-5


def test_barycentric_inverts_evaluation_and_local2d_matches_frames():
    m = TriMesh(*shapes.icosphere(1))
    rng = np.random.default_rng(3)
    p = SurfacePoints(rng.integers(0, m.num_faces, 50), rng.dirichlet([1, 1, 1], 50))
    assert np.allclose(barycentric(m, p.face, p.positions(m)), p.bary, atol=1e-12)
    local = p.local2d(m)
    X = p.positions(m) - m.V[m.F[p.face, 0]]
    assert np.allclose(np.einsum("kij,kj->ki", m.face_frames[p.face, :2], X), local, atol=1e-12)


def test_triangle_barycentric_recovers_the_projection_onto_the_plane():
    from layoutopt.surface.points import triangle_barycentric

    rng = np.random.default_rng(4)
    T = rng.normal(size=(50, 3, 3))
    w = rng.dirichlet(np.ones(3), size=50)
    normal = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    X = np.einsum("ki,kij->kj", w, T) + rng.normal(size=(50, 1)) * normal  # off the plane
    np.testing.assert_allclose(triangle_barycentric(T, X), w, atol=1e-10)
    # a triangle without area: finite coordinates, not a division by zero
    flat = np.zeros((1, 3, 3))
    assert np.isfinite(triangle_barycentric(flat, np.ones((1, 3)))).all()
