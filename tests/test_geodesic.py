"""Geodesic engine: sleeves, funnel, flip-out, crossings and their derivatives, updates.

References are independent of the engine: straight lines on flat and analytically unrolled
developable meshes, libigl's exact (MMP) geodesic distances, and intrinsic angles measured in 3D.
"""

import os

import igl
import numpy as np
import pytest
import torch

from layoutopt import EmbeddingError, SurfacePoints, TriMesh, load_mesh
from layoutopt.embedding import geodesic as G
from layoutopt.embedding.trace import trace_many
from layoutopt.overlay.positions import crossing_parameters
from layoutopt.surface import shapes
from layoutopt.surface.points import locate

# ---------------------------------------------------------------------------- helpers


def random_points(mesh, k, rng):
    face = rng.choice(mesh.num_faces, k, p=mesh.face_areas / mesh.total_area)
    return SurfacePoints(face, rng.dirichlet([1.0, 1.0, 1.0], k))


def short_pairs(mesh, k, rng, max_length=0.1):
    """Pairs at straightest-geodesic distance at most ``max_length`` (so geodesic distance too)."""
    a = random_points(mesh, k, rng)
    ang = rng.uniform(0, 2 * np.pi, k)
    r = rng.uniform(0.005, max_length, k)
    b = trace_many(mesh, a, np.stack([np.cos(ang) * r, np.sin(ang) * r], 1)).end
    return a, b


def _split(V, F, f, bary):
    p = bary @ V[F[f]]
    i = len(V)
    x, y, z = F[f]
    F = np.vstack([np.delete(F, f, 0), [[x, y, i], [y, z, i], [z, x, i]]])
    return np.vstack([V, p]), F, i


def _bary3d(T, p):
    v0, v1, v2 = T[1] - T[0], T[2] - T[0], p - T[0]
    d00, d01, d11, d20, d21 = v0 @ v0, v0 @ v1, v1 @ v1, v2 @ v0, v2 @ v1
    den = d00 * d11 - d01 * d01
    u, w = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    return np.array([1 - u - w, u, w])


def exact_distance(mesh, a, b):
    """libigl's exact geodesic distance between two surface points inserted as vertices."""
    V, F, ia = _split(mesh.V, mesh.F, a.face[0], a.bary[0])
    pb = b.positions(mesh)[0]
    if b.face[0] == a.face[0]:
        cand = range(len(F) - 3, len(F))
    else:
        cand = [int(np.flatnonzero((F == mesh.F[b.face[0]]).all(1))[0])]
    for c in cand:
        w = _bary3d(V[F[c]], pb)
        if w.min() > -1e-12:
            break
    w = np.clip(w, 0, 1)
    V, F, ib = _split(V, F, c, w / w.sum())
    none = np.array([], np.int64)
    return igl.exact_geodesic(V, F, np.array([ia]), none, np.array([ib]), none)[0]


def _angle(u, w):
    return np.arctan2(np.linalg.norm(np.cross(u, w)), u @ w)


def check_path(mesh, path, tol=1e-7, angles=True):
    """Structure, polyline on the surface, local shortestness; independent of the unfolding.

    ``angles=False`` skips the angle conditions (for paths running exactly along edges, whose
    pushed-inside endpoints make crossings a hair's breadth from vertices)."""
    f, e, t, vert = path.faces, path.edges, path.t, path.vertex
    k = len(e)
    assert len(f) == k + 1 and f[0] == path.a.face[0] and f[-1] == path.b.face[0]
    for i in range(k):
        li = np.flatnonzero(mesh.FF[f[i]] == f[i + 1])
        assert len(li) == 1 and mesh.FE[f[i], li[0]] == e[i]
    assert (t >= G.T_EPS).all() and (t <= 1 - G.T_EPS).all()
    inner = vert < 0
    assert ((t[inner] > G.T_EPS) & (t[inner] < 1 - G.T_EPS)).all()
    E = mesh.E[e]
    assert np.isin(vert[~inner], E[~inner].ravel()).all()
    X = path.points3d()
    assert X.shape == (k + 2, 3)
    # each piece lies in one face (its ends are on that face's boundary or at a/b), so the 3D
    # polyline length is the path's length, up to the T_EPS shifts at vertex passages
    L3 = np.linalg.norm(np.diff(X, axis=0), axis=1).sum()
    assert abs(L3 - path.length) <= 1e-7 * path.length + 1e-12
    if not angles:
        return
    V = mesh.V
    # straight across every crossing away from vertex passages: angles on one side sum to pi
    for i in range(k):
        if vert[i] >= 0 or (i > 0 and vert[i - 1] >= 0) or (i < k - 1 and vert[i + 1] >= 0):
            continue
        d = V[E[i, 1]] - V[E[i, 0]]
        x = X[i + 1]
        if min(np.linalg.norm(X[i] - x), np.linalg.norm(X[i + 2] - x)) < 1e-9:
            continue
        assert abs(_angle(X[i] - x, d) + _angle(X[i + 2] - x, d) - np.pi) < tol
    # vertex passages: both side angles at least pi (flip-out's optimality condition)
    i = 0
    while i < k:
        if vert[i] < 0:
            i += 1
            continue
        v = vert[i]
        s = i
        while i + 1 < k and vert[i + 1] == v:
            i += 1
        end = i
        pv = V[v]
        Ps, Pe = X[s], X[end + 2]  # polyline points before and after the run
        os_, oe = (V[E[j, 1]] if E[j, 0] == v else V[E[j, 0]] for j in (s, end))
        gamma = _angle(Ps - pv, os_ - pv) + _angle(oe - pv, Pe - pv)
        for j in range(s + 1, end + 1):
            c = int(np.flatnonzero(mesh.F[f[j]] == v)[0])
            gamma += mesh.corner_angles[f[j], c]
        assert gamma >= np.pi - 1e-6
        if not mesh.is_boundary_vertex[v]:
            assert mesh.angle_sums[v] - gamma >= np.pi - 1e-6
        i += 1


def saddle_mesh():
    """A jittered grid on z = 0.6 (x^2 - y^2): every interior vertex is a saddle."""
    V, F = shapes.plane(16, 16, size=(2, 2), jitter=0.2, seed=3)
    V[:, :2] -= 1
    V[:, 2] = 0.6 * (V[:, 0] ** 2 - V[:, 1] ** 2)
    return TriMesh(V, F)


@pytest.fixture(scope="module")
def bunny():
    import pymeshlab

    path = os.path.join(os.path.dirname(pymeshlab.__file__), "tests", "sample_meshes", "bunny.obj")
    from layoutopt.surface.remesh import isotropic_remesh

    m0 = load_mesh(path)
    V, F = isotropic_remesh(m0.V, m0.F, target_faces=5000)
    mesh = TriMesh(V, F, name="bunny")
    mesh = mesh.normalized()
    return mesh


@pytest.fixture(scope="module")
def sphere():
    mesh = TriMesh(*shapes.icosphere(3))
    mesh = mesh.normalized()
    return mesh


# ---------------------------------------------------------------------------- flat and developable
@pytest.mark.parametrize("jitter", [0.0, 0.35])
def test_plane_paths_are_straight_segments(jitter):
    mesh = TriMesh(*shapes.plane(12, 9, size=(1.2, 0.9), jitter=jitter, seed=4))
    rng = np.random.default_rng(5)
    a, b = random_points(mesh, 300, rng), random_points(mesh, 300, rng)
    paths = G.shortest_paths(mesh, a, b)
    d = np.linalg.norm(a.positions(mesh) - b.positions(mesh), axis=1)
    assert np.abs(paths.lengths - d).max() <= 1e-12 * d.max()
    for i in range(0, 300, 7):
        p = paths.path(i)
        check_path(mesh, p)
        X = p.points3d()
        u = (X[-1] - X[0]) / np.linalg.norm(X[-1] - X[0])
        off = (X - X[0]) - ((X - X[0]) @ u)[:, None] * u
        assert np.abs(off).max() < 1e-12


@pytest.mark.parametrize("ends", [((0.05, 0.95), (0.95, 0.05)), ((0.05, 0.05), (0.95, 0.95))])
def test_plane_path_through_grid_vertices_is_flagged_and_straight(ends):
    # both diagonals of the regular grid run exactly through vertices (flat: angle pi on both
    # sides); the second one runs along mesh edges
    mesh = TriMesh(*shapes.plane(6, 6))
    pa, pb = (np.array([[x, y, 0.0]]) for x, y in ends)
    a, _ = locate(mesh, pa)
    b, _ = locate(mesh, pb)
    p = G.shortest_path(mesh, a, b)
    assert abs(p.length - np.linalg.norm(a.positions(mesh) - b.positions(mesh))) < 1e-12
    check_path(mesh, p, angles=ends[0][0] != ends[0][1])
    assert (p.vertex >= 0).any()
    assert np.abs(crossing_t(G.shortest_paths(mesh, a, b)) - p.t).max() < 1e-13


def _prism_unroll(mesh, segments, rings):
    """Unrolled (x, z) of every face corner of shapes.cylinder's prism: facet i spans
    x in [i c, (i + 1) c] with c the chord; the prism is developable, so this is an isometry
    per face strip."""
    c = np.linalg.norm(mesh.V[(rings + 1)] - mesh.V[0])
    I = mesh.F // (rings + 1)
    I0 = I[:, 0]  # the first corner of every face of _grid_faces is on the facet's left side
    x = np.where(I == I0[:, None], I0[:, None] * c, (I0[:, None] + 1) * c)
    return np.stack([x, mesh.V[mesh.F][:, :, 2]], axis=2), c * segments


def test_cylinder_paths_match_the_unrolled_strip_in_each_homotopy_class():
    segments, rings = 24, 10
    mesh = TriMesh(*shapes.cylinder(segments, rings, radius=0.5, height=1.5))
    U, C = _prism_unroll(mesh, segments, rings)
    rng = np.random.default_rng(7)
    k = 60
    a, b = random_points(mesh, k, rng), random_points(mesh, k, rng)
    ua = np.einsum("ki,kij->kj", a.bary, U[a.face])
    ub = np.einsum("ki,kij->kj", b.bary, U[b.face])
    dx = (ub[:, 0] - ua[:, 0] + C / 2) % C - C / 2  # the short way round
    dz = ub[:, 1] - ua[:, 1]
    near = np.abs(dx) < C / 4
    paths = G.shortest_paths(mesh, a[near], b[near])
    expect = np.hypot(dx[near], dz[near])
    assert np.abs(paths.lengths - expect).max() <= 1e-12 * expect.max()
    # the long way round and once more around: sleeves from unrolled polylines keep the class
    R = 0.5
    for turn in (-1, 1):
        for i in np.flatnonzero(near)[:8]:
            span = dx[i] - np.sign(dx[i]) * C if turn < 0 else dx[i] + np.sign(dx[i]) * C
            s = np.linspace(0, 1, 200)
            x = ua[i, 0] + s * span
            z = ua[i, 1] + s * dz[i]
            # map unrolled (x, z) to the prism: facet j, fraction along its chord
            j = np.floor(x / (C / segments)).astype(int)
            fr = x / (C / segments) - j
            u0, u1 = (
                2 * np.pi * (j % segments) / segments,
                2 * np.pi * ((j + 1) % segments) / segments,
            )
            P0 = np.stack([R * np.cos(u0), R * np.sin(u0)], 1)
            P1 = np.stack([R * np.cos(u1), R * np.sin(u1)], 1)
            XY = (1 - fr)[:, None] * P0 + fr[:, None] * P1
            line = np.column_stack([XY, z])
            line[0], line[-1] = a[i].positions(mesh)[0], b[i].positions(mesh)[0]
            sleeve = G.sleeve_from_polyline(mesh, line)
            p = G.shortest_path(mesh, a[i : i + 1], b[i : i + 1], sleeve)
            assert abs(p.length - np.hypot(span, dz[i])) <= 1e-12 * p.length
            check_path(mesh, p)


def test_l_shaped_domain_bends_at_the_reflex_boundary_corner():
    V, F = shapes.plane(8, 8)
    Cn = V[F].mean(1)
    F = F[~((Cn[:, 0] > 0.5) & (Cn[:, 1] > 0.5))]
    used = np.unique(F)
    remap = -np.ones(len(V), np.int64)
    remap[used] = np.arange(len(used))
    mesh = TriMesh(V[used], remap[F])
    pa, pb = np.array([[0.9, 0.3, 0.0]]), np.array([[0.2, 0.95, 0.0]])
    a, _ = locate(mesh, pa)
    b, _ = locate(mesh, pb)
    p = G.shortest_path(mesh, a, b)
    corner = np.array([0.5, 0.5, 0.0])
    pa, pb = a.positions(mesh), b.positions(mesh)
    expect = np.linalg.norm(pa - corner) + np.linalg.norm(pb - corner)
    assert abs(p.length - expect) < 1e-12
    check_path(mesh, p)
    cv = int(np.argmin(np.linalg.norm(mesh.V - corner, axis=1)))
    assert cv in p.vertex


# ---------------------------------------------------------------------------- curved surfaces
def _exact_check(mesh, a, b, n_check):
    paths = G.shortest_paths(mesh, a, b)
    ref = np.array([exact_distance(mesh, a[i : i + 1], b[i : i + 1]) for i in range(len(a))])
    rel = np.abs(paths.lengths - ref) / ref
    assert rel.max() < 1e-6, f"{(rel >= 1e-6).sum()} pairs differ, worst {rel.max():.2e}"
    for i in range(0, len(a), max(1, len(a) // n_check)):
        check_path(mesh, paths.path(i))
    return paths


def test_sphere_matches_exact_geodesics(sphere):
    a, b = short_pairs(sphere, 100, np.random.default_rng(11))
    _exact_check(sphere, a, b, 50)


@pytest.mark.slow
def test_bunny_matches_exact_geodesics(bunny):
    a, b = short_pairs(bunny, 100, np.random.default_rng(12))
    _exact_check(bunny, a, b, 50)


@pytest.mark.slow
@pytest.mark.parametrize("which", ["sphere", "bunny"])
def test_500_pairs_match_exact_geodesics(which, request):
    mesh = request.getfixturevalue(which)
    a, b = short_pairs(mesh, 500, np.random.default_rng(13))
    _exact_check(mesh, a, b, 500)


def test_saddle_paths_pass_through_vertices_and_are_exact():
    mesh = saddle_mesh()
    rng = np.random.default_rng(14)
    a, b = random_points(mesh, 60, rng), random_points(mesh, 60, rng)
    paths = _exact_check(mesh, a, b, 60)
    assert (paths.vertex >= 0).sum() > 10  # the test exercises vertex passages


def test_same_face_and_adjacent_faces():
    mesh = TriMesh(*shapes.icosphere(2))
    f = 17
    a = SurfacePoints([f], [[0.6, 0.2, 0.2]])
    b = SurfacePoints([f], [[0.1, 0.3, 0.6]])
    p = G.shortest_path(mesh, a, b)
    assert p.faces.tolist() == [f] and p.num_crossings == 0
    assert abs(p.length - np.linalg.norm(a.positions(mesh) - b.positions(mesh))) < 1e-15
    assert p.points3d().shape == (2, 3)
    g = int(mesh.FF[f, 1])  # across local edge 1 (corners 1, 2)
    b = SurfacePoints([g], [[1 / 3, 1 / 3, 1 / 3]])
    a = SurfacePoints([f], [[0.2, 0.4, 0.4]])
    p = G.shortest_path(mesh, a, b, [f, g])
    assert p.faces.tolist() == [f, g] and p.edges.tolist() == [mesh.FE[f, 1]]
    assert abs(p.length - exact_distance(mesh, a, b)) < 1e-12
    check_path(mesh, p)


def test_back_and_forth_detours_are_cancelled():
    mesh = TriMesh(*shapes.icosphere(2))
    rng = np.random.default_rng(3)
    a, b = short_pairs(mesh, 1, rng, 0.3)
    s, _ = G.sleeves_between(mesh, a, b)
    detour = [s[0], mesh.FF[s[0], 0], s[0], mesh.FF[s[0], 2], s[0]] + list(s[1:])
    p0, p1 = G.shortest_path(mesh, a, b, s), G.shortest_path(mesh, a, b, detour)
    assert np.array_equal(p0.faces, p1.faces) and p0.length == p1.length


def test_sleeve_from_polyline_follows_the_line_and_honours_end_faces():
    mesh = TriMesh(*shapes.icosphere(3))
    # a great-circle arc sampled coarsely, slightly off the surface
    s = np.linspace(0, 1.2, 7)
    line = 1.02 * np.stack([np.cos(s), np.sin(s), 0.1 + 0 * s], 1)
    sleeve = G.sleeve_from_polyline(mesh, line)
    assert (mesh.FF[sleeve[:-1]] == sleeve[1:, None]).any(1).all()
    s2 = np.linspace(0, 1.2, 400)
    dense, _ = locate(mesh, np.stack([np.cos(s2), np.sin(s2), 0.1 + 0 * s2], 1))
    assert np.isin(dense.face, sleeve).mean() > 0.95  # it covers the faces under the line
    f0, f1 = int(mesh.FF[sleeve[0], 0]), int(mesh.FF[mesh.FF[sleeve[-1], 1], 2])
    forced = G.sleeve_from_polyline(mesh, line, first_face=f0, last_face=f1)
    assert forced[0] == f0 and forced[-1] == f1
    assert (mesh.FF[forced[:-1]] == forced[1:, None]).any(1).all()


# ---------------------------------------------------------------------------- differentiation
def crossing_t(paths, bary_a=None, bary_b=None):
    """Crossing parameters by the overlay's differentiable formula, as numpy."""
    ba = paths.a.bary if bary_a is None else bary_a
    bb = paths.b.bary if bary_b is None else bary_b
    return crossing_parameters(paths, torch.as_tensor(ba), torch.as_tensor(bb)).numpy()


def crossing_t_grad(paths):
    """(K, 3) derivatives of every ``t`` w.r.t. its segment's start and end barycentrics."""
    ba, bb = torch.as_tensor(paths.a.bary), torch.as_tensor(paths.b.bary)
    ja, jb = torch.autograd.functional.jacobian(
        lambda x, y: crossing_parameters(paths, x, y), (ba, bb)
    )
    k = np.arange(len(paths.t))
    return ja[k, paths.segment].numpy(), jb[k, paths.segment].numpy()


def test_crossing_t_reproduces_t_and_its_derivative_matches_finite_differences():
    mesh = saddle_mesh()
    rng = np.random.default_rng(21)
    a, b = random_points(mesh, 40, rng), random_points(mesh, 40, rng)
    paths = G.shortest_paths(mesh, a, b)
    assert np.abs(crossing_t(paths) - paths.t).max() < 1e-12
    ga, gb = crossing_t_grad(paths)
    h = 1e-6
    for _ in range(3):
        da = rng.normal(size=a.bary.shape)
        db = rng.normal(size=b.bary.shape)
        fd = (
            crossing_t(paths, a.bary + h * da, b.bary + h * db)
            - crossing_t(paths, a.bary - h * da, b.bary - h * db)
        ) / (2 * h)
        an = (ga * da[paths.segment]).sum(1) + (gb * db[paths.segment]).sum(1)
        assert np.allclose(fd, an, rtol=1e-6, atol=1e-8)
    # constant crossings: at vertex passages and between two bends
    const = (paths.vertex >= 0) | (~paths.from_a & ~paths.to_b)
    assert np.abs(ga[const]).max() == 0 and np.abs(gb[const]).max() == 0
    assert (paths.vertex >= 0).any() and (~const).any()


def test_crossing_t_follows_the_true_path_under_small_moves(bunny):
    # moving the endpoints a little (combinatorics unchanged), the first-order prediction of t
    # matches the t of the recomputed path
    rng = np.random.default_rng(22)
    a, b = short_pairs(bunny, 50, rng)
    paths = G.shortest_paths(bunny, a, b)
    da = rng.normal(size=a.bary.shape)
    da -= da.mean(1, keepdims=True)
    h = 1e-7
    a2 = SurfacePoints(a.face, a.bary + h * da)
    moved = G.shortest_paths(bunny, a2, b, paths.sleeves())
    same = np.flatnonzero(
        [np.array_equal(moved.sleeve(i), paths.sleeve(i)) for i in range(len(paths))]
    )
    ga, _ = crossing_t_grad(paths)
    pred = paths.t + h * (ga * da[paths.segment]).sum(1)
    for i in same:
        c = slice(paths.offsets[i], paths.offsets[i + 1])
        assert np.allclose(moved.t[c], pred[c], atol=1e-12)


# ---------------------------------------------------------------------------- sets and errors
def test_pathset_views_and_select():
    mesh = TriMesh(*shapes.icosphere(2))
    rng = np.random.default_rng(8)
    a, b = short_pairs(mesh, 20, rng, 0.5)
    ps = G.shortest_paths(mesh, a, b)
    sub = ps.select([5, 2, 2])
    for j, i in enumerate([5, 2, 2]):
        p, q = ps.path(i), sub.path(j)
        assert np.array_equal(p.faces, q.faces) and np.array_equal(p.t, q.t)
        assert p.length == q.length and np.array_equal(p.points3d(), q.points3d())
    assert len(ps.sleeves()) == 20 and np.array_equal(ps.sleeves()[3], ps.sleeve(3))
    X = ps.crossing_points()
    assert np.array_equal(X[ps.offsets[4] : ps.offsets[5]], ps.path(4).crossing_points())


def test_bad_input_raises_embedding_error():
    mesh = TriMesh(*shapes.icosphere(1))
    a = SurfacePoints([0], [[1 / 3, 1 / 3, 1 / 3]])
    b = SurfacePoints([5], [[1 / 3, 1 / 3, 1 / 3]])
    far = int(np.flatnonzero(~(mesh.FF == 0).any(1) & (np.arange(mesh.num_faces) != 0))[0])
    with pytest.raises(EmbeddingError, match="not adjacent"):
        G.shortest_path(mesh, a, SurfacePoints([far], b.bary), [0, far])
    with pytest.raises(EmbeddingError, match="start and end"):
        G.shortest_path(mesh, a, b, [5])
    with pytest.raises(EmbeddingError, match="sleeves for"):
        G.shortest_paths(mesh, a, b, [[0], [5]])
    with pytest.raises(EmbeddingError, match="outside"):
        G.shortest_path(mesh, a, b, [0, 10**6])
    with pytest.raises(EmbeddingError, match="walk_a"):
        G.update_sleeve(mesh, [0, int(mesh.FF[0, 0])], walk_a=[3, 4])


# ---------------------------------------------------------------------------- homotopy
def _tube_winding(mesh, X, R):
    """Turns around the tube of the closed curve polyline + straight closing chord."""
    v = np.arctan2(X[:, 2], np.hypot(X[:, 0], X[:, 1]) - R)
    dv = np.diff(np.concatenate([v, v[:1]]))
    return (np.angle(np.exp(1j * dv))).sum() / (2 * np.pi)


def test_torus_segment_keeps_winding_around_the_tube_under_moves():
    R, r = 1.0, 0.4
    mesh = TriMesh(*shapes.torus(40, 20, R, r))

    def torus_point(u, v):
        return np.array(
            [(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)]
        )

    a, _ = locate(mesh, torus_point(0.0, 0.2)[None])
    b, _ = locate(mesh, torus_point(0.15, 0.5)[None])
    s = np.linspace(0, 1, 400)
    line = np.array([torus_point(0.15 * x, 0.2 + x * (0.3 + 2 * np.pi)) for x in s])
    line[0], line[-1] = a.positions(mesh)[0], b.positions(mesh)[0]
    paths = G.shortest_paths(mesh, a, b, [G.sleeve_from_polyline(mesh, line)])
    assert round(_tube_winding(mesh, paths.path(0).points3d(), R)) == 1
    rng = np.random.default_rng(30)
    for _ in range(100):
        pts = SurfacePoints.concatenate([paths.a, paths.b])
        ang = rng.uniform(0, 2 * np.pi, 2)
        tr = trace_many(mesh, pts, 0.05 * np.stack([np.cos(ang), np.sin(ang)], 1))
        paths = G.update_paths(mesh, paths, tr.end[[0]], tr.end[[1]], tr, [0], [1])
        p = paths.path(0)
        assert round(_tube_winding(mesh, p.points3d(), R)) == 1
    check_path(mesh, p)
    free = G.shortest_path(mesh, p.a, p.b)
    assert round(_tube_winding(mesh, free.points3d(), R)) == 0
    # the path and the free one close a loop around the tube: not shorter than a meridian
    assert p.length + free.length >= 0.99 * 20 * 2 * r * np.sin(np.pi / 20)


def test_update_sleeve_matches_batched_update(sphere):
    rng = np.random.default_rng(31)
    a, b = short_pairs(sphere, 30, rng)
    paths = G.shortest_paths(sphere, a, b)
    pts = SurfacePoints.concatenate([a, b])
    ang = rng.uniform(0, 2 * np.pi, 60)
    tr = trace_many(sphere, pts, 0.02 * np.stack([np.cos(ang), np.sin(ang)], 1))
    ia, ib = np.arange(30), np.arange(30, 60)
    new = G.update_paths(sphere, paths, tr.end[ia], tr.end[ib], tr, ia, ib)
    for i in range(30):
        sl = G.update_sleeve(sphere, paths.sleeve(i), tr.walk(ia[i]), tr.walk(ib[i]))
        p = G.shortest_path(sphere, tr.end[ia[i] : ia[i] + 1], tr.end[ib[i] : ib[i] + 1], sl)
        assert np.array_equal(p.faces, new.sleeve(i)) and p.length == new.lengths[i]
        # small moves of short segments: still the exact shortest path
        assert abs(p.length - exact_distance(sphere, p.a, p.b)) < 1e-6 * p.length
    # a node that did not move (walk -1) keeps its end of the sleeve
    keep = G.update_paths(sphere, paths, a, tr.end[ib], tr, -np.ones(30, int), ib)
    for i in range(30):
        sl = G.update_sleeve(sphere, paths.sleeve(i), None, tr.walk(ib[i]))
        p = G.shortest_path(sphere, a[i], tr.end[ib[i] : ib[i] + 1], sl)
        assert np.array_equal(p.faces, keep.sleeve(i)) and p.length == keep.lengths[i]
