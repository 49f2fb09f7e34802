"""Tracing straightest geodesics with parallel transport (node moves of the optimizer)."""

import numpy as np
import pytest

from layoutopt import EmbeddingError, SurfacePoints, TriMesh
from layoutopt.embedding import geodesic as G
from layoutopt.embedding.trace import STOP_BOUNDARY, STOP_DONE, trace, trace_many
from layoutopt.surface import shapes
from layoutopt.surface.points import INSIDE_EPS, locate


def to3d(mesh, face, vec):
    """(k, 3) tangent vectors from 2-vectors in the face frames."""
    Fr = mesh.face_frames[face]
    return vec[:, :1] * Fr[:, 0] + vec[:, 1:] * Fr[:, 1]


def check_walks(mesh, res, start, ends=True):
    for i in range(len(res)):
        w = res.walk(i)
        assert w[0] == start.face[i]
        if ends:
            assert w[-1] == res.end.face[i]
        for f, g in zip(w[:-1], w[1:]):
            assert g in mesh.FF[f]


def test_plane_trace_lands_at_the_straight_end_and_keeps_the_vector():
    mesh = TriMesh(*shapes.plane(10, 10, jitter=0.35, seed=2))
    rng = np.random.default_rng(0)
    k = 300
    start, _ = locate(mesh, np.column_stack([rng.uniform(0.3, 0.7, (k, 2)), np.zeros(k)]))
    ang = rng.uniform(0, 2 * np.pi, k)
    vec = rng.uniform(0, 0.29, k)[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    res = trace_many(mesh, start, vec)
    assert (res.stop == STOP_DONE).all()
    v3 = to3d(mesh, start.face, vec)
    assert np.abs(res.end.positions(mesh) - (start.positions(mesh) + v3)).max() < 1e-12
    assert np.abs(to3d(mesh, res.end.face, res.vectors) - v3).max() < 1e-12
    assert (res.end.bary >= INSIDE_EPS * 0.999).all()
    check_walks(mesh, res, start)
    assert max(len(res.walk(i)) for i in range(k)) > 3  # crosses several faces


def _prism(segments, rings, R, H):
    mesh = TriMesh(*shapes.cylinder(segments, rings, radius=R, height=H))
    c = 2 * R * np.sin(np.pi / segments)
    I = mesh.F // (rings + 1)
    I0 = I[:, 0]  # first corner of every grid face is on the facet's left side
    x = np.where(I == I0[:, None], I0[:, None] * c, (I0[:, None] + 1) * c)
    U = np.stack([x, mesh.V[mesh.F][:, :, 2]], axis=2)  # unrolled corners per face
    return mesh, U, c, I0


def _unrolled_to_3d(x, z, c, segments, R):
    j = np.floor(x / c).astype(int)
    fr = x / c - j
    u0, u1 = 2 * np.pi * (j % segments) / segments, 2 * np.pi * ((j + 1) % segments) / segments
    P0 = np.stack([R * np.cos(u0), R * np.sin(u0)], 1)
    P1 = np.stack([R * np.cos(u1), R * np.sin(u1)], 1)
    return np.column_stack([(1 - fr)[:, None] * P0 + fr[:, None] * P1, z])


def _chord_dir(I0, segments):
    u0, u1 = 2 * np.pi * I0 / segments, 2 * np.pi * ((I0 + 1) % segments) / segments
    d = np.stack([np.cos(u1) - np.cos(u0), np.sin(u1) - np.sin(u0), 0 * u0], 1)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_cylinder_trace_follows_the_unrolled_straight_line_around_the_axis():
    segments, rings, R, H = 20, 8, 0.5, 1.0
    mesh, U, c, I0 = _prism(segments, rings, R, H)
    rng = np.random.default_rng(1)
    k = 200
    start = SurfacePoints(rng.integers(0, mesh.num_faces, k), rng.dirichlet([1, 1, 1], k))
    u0 = np.einsum("ki,kij->kj", start.bary, U[start.face])
    # unrolled displacements: long (several turns), with a z change that stays inside
    dz = rng.uniform(0.05, H - 0.05, k) - u0[:, 1]
    dx = rng.uniform(-3, 3, k) * 2 * np.pi * R
    # express the unrolled displacement in the start face's frame
    cd = _chord_dir(I0[start.face], segments)
    d3 = dx[:, None] * cd + dz[:, None] * np.array([0, 0, 1.0])
    Fr = mesh.face_frames[start.face]
    vec = np.stack([(d3 * Fr[:, 0]).sum(1), (d3 * Fr[:, 1]).sum(1)], 1)
    res = trace_many(mesh, start, vec)
    assert (res.stop == STOP_DONE).all()
    expect = _unrolled_to_3d(u0[:, 0] + dx, u0[:, 1] + dz, c, segments, R)
    assert np.abs(res.end.positions(mesh) - expect).max() < 1e-10
    # the transported vector is the same unrolled vector
    e3 = to3d(mesh, res.end.face, res.vectors)
    cd_end = _chord_dir(I0[res.end.face], segments)
    assert np.abs((e3 * cd_end).sum(1) - dx).max() < 1e-10
    assert np.abs(e3[:, 2] - dz).max() < 1e-10
    check_walks(mesh, res, start)


def test_trace_stops_at_the_boundary():
    mesh = TriMesh(*shapes.plane(8, 8, jitter=0.3, seed=5))
    rng = np.random.default_rng(3)
    k = 100
    P = np.column_stack([rng.uniform(0.2, 0.8, (k, 2)), np.zeros(k)])
    start, _ = locate(mesh, P)
    ang = rng.uniform(0, 2 * np.pi, k)
    d = np.stack([np.cos(ang), np.sin(ang)], 1)
    # 2-vectors in the start frames for the world direction d, length 5 (far beyond the square)
    Fr = mesh.face_frames[start.face]
    d3 = np.column_stack([d, np.zeros(k)])
    vec = 5 * np.stack([(d3 * Fr[:, 0]).sum(1), (d3 * Fr[:, 1]).sum(1)], 1)
    res = trace_many(mesh, start, vec)
    assert (res.stop == STOP_BOUNDARY).all() and res.hit_boundary.all()
    # the exit point of the ray from the unit square
    p = start.positions(mesh)[:, :2]
    with np.errstate(divide="ignore"):
        tx = np.where(d[:, 0] > 0, (1 - p[:, 0]) / d[:, 0], -p[:, 0] / d[:, 0])
        ty = np.where(d[:, 1] > 0, (1 - p[:, 1]) / d[:, 1], -p[:, 1] / d[:, 1])
    hit = p + np.minimum(tx, ty)[:, None] * d
    assert np.abs(res.end.positions(mesh)[:, :2] - hit).max() < 1e-8
    check_walks(mesh, res, start)


def test_zero_vector_is_the_identity():
    mesh = TriMesh(*shapes.icosphere(2))
    p = SurfacePoints([7], [[0.2, 0.5, 0.3]])
    end, faces, v = trace(mesh, p, np.zeros(2))
    assert end.face[0] == 7 and np.allclose(end.bary, p.bary, atol=1e-15)
    assert faces.tolist() == [7] and np.array_equal(v, np.zeros(2))
    res = trace_many(mesh, p, np.zeros((1, 2)))
    u = np.array([[0.3, -1.2]])
    assert np.array_equal(res.transport(u), u)


def test_trace_through_vertices_and_along_edges_is_deterministic():
    mesh = TriMesh(*shapes.plane(6, 6))
    # a point pushed off a diagonal edge, moving along the diagonals: through grid vertices
    start, _ = locate(mesh, np.array([[0.05, 0.05, 0.0], [0.05, 0.95, 0.0], [0.1, 0.5, 0.0]]))
    d = np.array([[1.0, 1.0, 0], [1.0, -1.0, 0], [1.0, 0.0, 0]]) / np.array(
        [[np.sqrt(2)], [np.sqrt(2)], [1]]
    )
    L = np.array([1.2, 1.2, 0.8])
    Fr = mesh.face_frames[start.face]
    vec = L[:, None] * np.stack([(d * Fr[:, 0]).sum(1), (d * Fr[:, 1]).sum(1)], 1)
    r1, r2 = trace_many(mesh, start, vec), trace_many(mesh, start, vec)
    assert np.array_equal(r1.faces, r2.faces) and np.array_equal(r1.end.bary, r2.end.bary)
    assert (r1.stop == STOP_DONE).all()
    expect = start.positions(mesh) + L[:, None] * d
    assert np.abs(r1.end.positions(mesh) - expect).max() < 1e-8
    check_walks(mesh, r1, start)


def test_trace_many_matches_single_traces():
    mesh = TriMesh(*shapes.torus(24, 12))
    rng = np.random.default_rng(4)
    k = 20
    pts = SurfacePoints(rng.integers(0, mesh.num_faces, k), rng.dirichlet([1, 1, 1], k))
    vec = rng.normal(size=(k, 2))
    res = trace_many(mesh, pts, vec)
    for i in range(k):
        end, faces, v = trace(mesh, pts[i], vec[i])
        assert end.face[0] == res.end.face[i] and np.array_equal(end.bary[0], res.end.bary[i])
        assert np.array_equal(faces, res.walk(i)) and np.array_equal(v, res.vectors[i])
    assert np.allclose(np.linalg.norm(res.vectors, axis=1), np.linalg.norm(vec, axis=1))
    # other vectors go along by the same rotation: angles and lengths are kept
    u = rng.normal(size=(k, 2))
    tu = res.transport(u)
    assert np.allclose(res.transport(vec), res.vectors, atol=1e-14)
    assert np.allclose((tu * res.vectors).sum(1), (u * vec).sum(1))
    assert np.allclose(np.linalg.norm(tu, axis=1), np.linalg.norm(u, axis=1))


def _first_direction(path):
    """2-vector (start face frame) of the path's first straight piece, scaled to its length."""
    a2 = path.a.bary[0] @ path.A2
    b2 = path.b.bary[0] @ path.B2
    return (b2 - a2) / np.linalg.norm(b2 - a2) * path.length


def test_trace_along_a_shortest_path_lands_at_its_end():
    mesh = TriMesh(*shapes.icosphere(3))
    mesh = mesh.normalized()
    rng = np.random.default_rng(5)
    k = 100
    a = SurfacePoints(rng.integers(0, mesh.num_faces, k), rng.dirichlet([1, 1, 1], k))
    b = SurfacePoints(rng.integers(0, mesh.num_faces, k), rng.dirichlet([1, 1, 1], k))
    paths = G.shortest_paths(mesh, a, b)
    # a convex surface has no vertex passages: every path is one straight piece when unfolded
    assert (paths.vertex < 0).all()
    vec = np.array([_first_direction(paths.path(i)) for i in range(k)])
    res = trace_many(mesh, a, vec)
    assert np.abs(res.end.positions(mesh) - b.positions(mesh)).max() < 1e-9
    for i in range(k):
        assert np.array_equal(res.walk(i), paths.sleeve(i))


def _inside(poly, pts):
    """Even-odd point-in-polygon test, ``poly`` (n, 2), ``pts`` (k, 2)."""
    x, y = pts[:, 0][:, None], pts[:, 1][:, None]
    x0, y0 = poly[:, 0][None], poly[:, 1][None]
    x1, y1 = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    cond = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return ((cond & (x < xi)).sum(1) % 2) == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_transport_around_a_geodesic_polygon_rotates_by_the_enclosed_angle_defect(seed):
    # Gauss-Bonnet on a polyhedral surface: transport around a loop rotates vectors by the sum
    # of the angle defects of the vertices inside (exact up to round-off)
    mesh = TriMesh(*shapes.icosphere(3))
    mesh = mesh.normalized()
    rng = np.random.default_rng(seed)
    c = SurfacePoints(rng.integers(0, mesh.num_faces, 1), rng.dirichlet([3, 3, 3], 1))
    n = 5
    ang = 2 * np.pi * np.arange(n) / n + rng.uniform(0, 1)
    corners = trace_many(mesh, c[[0] * n], 0.15 * np.stack([np.cos(ang), np.sin(ang)], 1)).end
    total = 0.0
    loop = []
    for i in range(n):
        p, q = corners[i : i + 1], corners[(i + 1) % n : (i + 1) % n + 1]
        path = G.shortest_path(mesh, p, q)
        assert (path.vertex < 0).all()
        w = _first_direction(path)
        end, _, w2 = trace(mesh, p, w)
        assert end.face[0] == q.face[0]
        assert np.abs(end.positions(mesh) - q.positions(mesh)).max() < 1e-9
        total += np.arctan2(w2[1], w2[0]) - np.arctan2(w[1], w[0])
        loop.append(path.points3d()[:-1])
    # enclosed vertices: the central projection maps the faces' straight pieces to straight lines
    nrm = c.positions(mesh)[0] / np.linalg.norm(c.positions(mesh)[0])
    e1 = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)

    def project(X):
        X = X / (X @ nrm)[:, None]
        return np.stack([X @ e1, X @ e2], 1)

    poly = project(np.concatenate(loop))
    front = mesh.V @ nrm > 0
    inside = np.flatnonzero(front)[_inside(poly, project(mesh.V[front]))]
    K = mesh.angle_defects[inside].sum()
    area2 = (poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]).sum()
    orient = np.sign(area2)  # +1: counter-clockwise seen from outside
    assert len(inside) >= 3
    assert abs(np.angle(np.exp(1j * (total - orient * K)))) < 1e-9


def test_bad_input_raises():
    mesh = TriMesh(*shapes.icosphere(1))
    p = SurfacePoints([0, 1], [[1 / 3] * 3] * 2)
    with pytest.raises(EmbeddingError, match="shape"):
        trace_many(mesh, p, np.zeros((3, 2)))
    with pytest.raises(EmbeddingError, match="non-finite"):
        trace_many(mesh, p, np.array([[np.nan, 0], [0, 0]]))
    with pytest.raises(EmbeddingError, match="one point"):
        trace(mesh, p, np.zeros(2))
