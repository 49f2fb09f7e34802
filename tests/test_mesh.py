"""TriMesh: validation messages, normalization, derived topology."""

import numpy as np
import pytest

from layoutopt import MeshError, TriMesh, load_mesh
from layoutopt.io import write_mesh
from layoutopt.surface import shapes


def sphere():
    return shapes.icosphere(2)


def test_topology_arrays_are_consistent():
    V, F = shapes.torus(12, 8)
    m = TriMesh(V, F)
    f = np.arange(m.num_faces)[:, None]
    assert (m.FF[m.FF, m.FFi] == f).all()
    # local edge i of face f is edge FE[f, i] and runs F[f, i] -> F[f, i+1]
    a, b = m.F, np.roll(m.F, -1, axis=1)
    assert (np.sort(np.stack([a, b], -1), -1) == m.E[m.FE]).all()
    forward = a < b
    assert (m.EF[m.FE[forward], 0] == np.broadcast_to(f, a.shape)[forward]).all()
    assert m.euler_characteristic == 0 and m.genus == 1 and m.boundary_loops == 0


def test_angle_defects_satisfy_gauss_bonnet():
    for gen, chi in [(sphere, 2), (lambda: shapes.torus(16, 10), 0), (shapes.cylinder, 0)]:
        m = TriMesh(*gen())
        assert m.angle_defects.sum() == pytest.approx(2 * np.pi * chi, abs=1e-9)


def test_face_frames_are_orthonormal_and_v2_preserves_lengths():
    m = TriMesh(*sphere())
    R = m.face_frames
    assert np.allclose(np.einsum("fij,fkj->fik", R, R), np.eye(3), atol=1e-12)
    P = m.V[m.F]
    for i, j in [(0, 1), (1, 2), (2, 0)]:
        d3 = np.linalg.norm(P[:, i] - P[:, j], axis=1)
        d2 = np.linalg.norm(m.V2[:, i] - m.V2[:, j], axis=1)
        assert np.allclose(d3, d2, atol=1e-12)
    # counter-clockwise in the face frame: positive signed area
    e1, e2 = m.V2[:, 1] - m.V2[:, 0], m.V2[:, 2] - m.V2[:, 0]
    assert (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0).all()


def test_normalize_gives_unit_area_and_centroid_at_origin():
    V, F = shapes.torus(20, 10, 3.0, 1.0)
    original = TriMesh(V + [5.0, -2.0, 1.0], F)
    m = original.normalized()
    P = m.V[m.F].mean(axis=1)
    assert m.total_area == pytest.approx(1.0, abs=1e-12)
    assert np.abs((m.face_areas[:, None] * P).sum(0)).max() < 1e-12
    # the transform maps the original coordinates to the normalized ones, and composes
    assert np.allclose(m.transform.apply(V + [5.0, -2.0, 1.0]), m.V, atol=1e-12)
    m2 = m.normalized()  # a second normalization composes with the first (here: identity)
    assert np.allclose(m2.transform.apply(V + [5.0, -2.0, 1.0]), m2.V, atol=1e-12)
    # immutable: the original is untouched, arrays are read-only, topology is shared
    assert np.array_equal(original.V, V + [5.0, -2.0, 1.0])
    with pytest.raises(ValueError):
        m.V[0, 0] = 1.0
    assert m2.E is m.E


def test_load_round_trip_and_weld(tmp_path):
    V, F = sphere()
    path = tmp_path / "s.obj"
    write_mesh(path, V, F)
    m = load_mesh(path, normalize=False)
    assert np.allclose(m.V, V) and (m.F == F).all()
    # a face soup (every face with its own vertices, as OBJ texture seams produce) is welded
    soup = tmp_path / "soup.obj"
    write_mesh(soup, V[F].reshape(-1, 3), np.arange(3 * len(F)).reshape(-1, 3))
    w = load_mesh(soup)
    assert w.num_vertices == len(V) and w.genus == 0


def _bad(V, F, match):
    with pytest.raises(MeshError, match=match) as info:
        TriMesh(np.asarray(V, float), np.asarray(F))
    assert "\n" not in str(info.value)


def test_rejects_non_manifold_edge():
    V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]]
    _bad(V, [[0, 1, 2], [1, 0, 3], [0, 1, 4]], "non-manifold")


def test_rejects_inconsistent_orientation():
    V, F = sphere()
    F = F.copy()
    F[0] = F[0, ::-1]
    _bad(V, F, "not consistently oriented")


def test_rejects_several_components():
    V, F = sphere()
    _bad(np.vstack([V, V + 5]), np.vstack([F, F + len(V)]), "2 connected components")


def test_rejects_degenerate_and_duplicate_faces():
    V, F = sphere()
    V2 = V.copy()
    V2[F[0, 2]] = 0.5 * (V2[F[0, 0]] + V2[F[0, 1]])  # collinear corners
    _bad(V2, F, "degenerate")
    _bad(V, np.vstack([F, F[:1]]), "duplicated")
    _bad(V, np.vstack([F[:1, [0, 0, 1]], F[1:]]), "repeats a vertex")


def test_rejects_non_manifold_vertex():
    # two tetrahedra sharing one vertex: every edge is fine, the shared vertex has two fans
    T = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    V2 = np.vstack([V, -V[1:]])
    T2 = np.where(T == 0, 0, T + 3)[:, [0, 2, 1]]
    _bad(V2, np.vstack([T, T2]), "vertex 0 is non-manifold")


def test_rejects_nan_unused_and_out_of_range():
    V, F = sphere()
    Vn = V.copy()
    Vn[3, 1] = np.nan
    _bad(Vn, F, "vertex 3 has a non-finite")
    _bad(np.vstack([V, [[9, 9, 9]]]), F, "not used by any face")
    _bad(V, np.vstack([F, [[0, 1, len(V) + 4]]]), "out of range")


def test_load_reports_missing_and_unreadable_files(tmp_path):
    with pytest.raises(MeshError, match="not found"):
        load_mesh(tmp_path / "nope.obj")
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nend_header\n\x00")
    with pytest.raises(MeshError):
        load_mesh(junk)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(MeshError, match="needs vertices and faces"):
        load_mesh(empty)


def test_fan_walk_goes_round_the_shared_vertex_the_short_way():
    """On an icosphere (valence 5 and 6): faces of one vertex are joined through adjacent faces
    of that vertex, the shorter way round; adjacent faces directly; faces apart not at all."""
    mesh = TriMesh(*shapes.icosphere(2))
    v = 0
    fan = np.flatnonzero((mesh.F == v).any(axis=1))
    adjacent = {frozenset(p) for p in mesh.EF.tolist()}
    for f in fan:
        for g in fan:
            walk = mesh.fan_walk(int(f), int(g))
            assert walk[0] == f and walk[-1] == g and all(v in mesh.F[x] for x in walk)
            assert all(frozenset(p) in adjacent for p in zip(walk[:-1], walk[1:]))
            assert len(walk) <= len(fan) // 2 + 1
    e = 0
    f, g = mesh.EF[e]
    assert mesh.fan_walk(int(f), int(g)) == [int(f), int(g)]
    far = int(np.argmax(np.linalg.norm(mesh.face_centroids - mesh.V[v], axis=1)))
    assert mesh.fan_walk(int(fan[0]), far) is None
