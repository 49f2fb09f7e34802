"""QuadMesh: validation messages, half-edge arrays, valence, genus, straight continuation,
polychords."""

import re

import numpy as np
import pytest
from quad_cases import QUADRIFLOW_CASES, cube_quads, quadriflow_quads, torus_quads

from layoutopt.errors import MeshError
from layoutopt.layout.quadmesh import QuadMesh


def one_line_error(V, Q, match):
    with pytest.raises(MeshError, match=match) as exc:
        QuadMesh(V, Q, name="qm")
    assert "\n" not in str(exc.value)
    assert str(exc.value).startswith("qm: ")
    return str(exc.value)


# ---------------------------------------------------------------- structure
@pytest.mark.parametrize("n", [1, 2, 5])
def test_cube_counts_valence_genus(n):
    qm = QuadMesh(*cube_quads(n))
    assert (qm.num_vertices, qm.num_edges, qm.num_quads) == (6 * n * n + 2, 12 * n * n, 6 * n * n)
    assert qm.euler_characteristic == 2 and qm.genus == 0
    assert qm.valence_histogram() == {3: 8}
    corners = qm.V[qm.irregular]
    assert np.isin(corners, [0, n]).all()  # the 8 cube corners
    assert qm.summary()["irregular"] == 8


def test_halfedge_invariants():
    V, Q = quadriflow_quads("genus2", 200)
    qm = QuadMesh(V, Q)
    h = np.arange(qm.num_halfedges)
    assert (qm.he_twin[qm.he_twin] == h).all() and (qm.he_twin != h).all()
    assert (qm.he_vertex[qm.he_twin] == qm.he_tip).all()
    assert (qm.he_tip == qm.he_vertex[qm.he_next]).all()
    assert (qm.he_next[qm.he_next[qm.he_next[qm.he_next]]] == h).all()
    assert (qm.he_prev[qm.he_next] == h).all()
    assert (qm.he_face[qm.he_next] == qm.he_face).all()
    assert (qm.he_face[qm.he_twin] != qm.he_face).all()
    assert (qm.he_edge[qm.he_twin] == qm.he_edge).all()
    np.testing.assert_array_equal(
        np.sort(np.stack([qm.he_vertex, qm.he_tip], 1), axis=1), qm.edges[qm.he_edge]
    )
    assert np.bincount(qm.he_edge).tolist() == [2] * qm.num_edges
    # Valence from the edge list, independently of the half-edges.
    np.testing.assert_array_equal(np.bincount(qm.edges.ravel()), qm.valence)
    assert qm.genus == 2


def test_straight_on_torus_grid_follows_the_index_grid():
    N, M = 5, 4
    V, Q = torus_quads(N, M)
    qm = QuadMesh(V, Q)
    assert qm.genus == 1 and len(qm.irregular) == 0
    i0, j0 = np.divmod(qm.he_vertex, M)
    i1, j1 = np.divmod(qm.he_tip, M)
    s = qm.straight
    assert (s >= 0).all()
    i2, j2 = np.divmod(qm.he_tip[s], M)
    # Going straight repeats the step: (i1 - i0, j1 - j0) == (i2 - i1, j2 - j1) mod (N, M).
    assert ((i2 - i1 - (i1 - i0)) % N == 0).all() and ((j2 - j1 - (j1 - j0)) % M == 0).all()
    assert (qm.he_vertex[s] == qm.he_tip).all()


def test_straight_is_minus_one_at_irregular_tips():
    qm = QuadMesh(*cube_quads(3))
    irregular_tip = qm.valence[qm.he_tip] != 4
    assert (qm.straight[irregular_tip] == -1).all()
    assert (qm.straight[~irregular_tip] >= 0).all()
    # Straight on a cube face keeps the direction of the edge (flat grid).
    h = np.flatnonzero(~irregular_tip)
    d0 = qm.V[qm.he_tip[h]] - qm.V[qm.he_vertex[h]]
    d1 = qm.V[qm.he_tip[qm.straight[h]]] - qm.V[qm.he_tip[h]]
    flat = np.abs(d0 - d1).sum(axis=1) == 0
    bent = ~flat
    # Where it bends, it turns by a right angle at a point of a cube edge (two coordinates on
    # the cube's faces), going on from one side of the cube onto the next.
    assert flat.sum() > bent.sum() > 0
    assert (np.einsum("ij,ij->i", d0[bent], d1[bent]) == 0).all()
    on_faces = np.isin(qm.V[qm.he_tip[h[bent]]], [0, 3]).sum(axis=1)
    assert (on_faces == 2).all()


# ---------------------------------------------------------------- polychords
@pytest.mark.parametrize("n", [1, 3])
def test_cube_polychords(n):
    qm = QuadMesh(*cube_quads(n))
    assert qm.num_chords == 3 * n
    lengths = [len(qm.polychord(c)[0]) for c in range(qm.num_chords)]
    assert lengths == [4 * n] * (3 * n)
    # Each quad is crossed by two chords (once in each direction).
    visits = np.bincount(np.concatenate([qm.polychord(c)[0] for c in range(qm.num_chords)]))
    assert (visits == 2).all()


def test_torus_polychords_match_the_grid():
    N, M = 5, 3
    qm = QuadMesh(*torus_quads(N, M))
    assert qm.num_chords == N + M
    a, b = np.divmod(qm.edges[:, 0], M)
    c, d = np.divmod(qm.edges[:, 1], M)
    u_edge = b == d  # same j: the edge runs along i
    # A u edge (i, j)-(i+1, j) is crossed by the chord of quads (i, *): its chord depends on i.
    i_of = np.where((c - a) % N == 1, a, c)[u_edge]
    chord_u = qm.edge_chord[u_edge]
    for i in range(N):
        assert len(np.unique(chord_u[i_of == i])) == 1
    assert len(np.unique(chord_u)) == N
    assert len(np.unique(qm.edge_chord[~u_edge])) == M


def test_polychord_walk_crosses_opposite_edges():
    V, Q = quadriflow_quads("rounded_cube", 200)
    qm = QuadMesh(V, Q)
    total = 0
    for c in range(qm.num_chords):
        quads, edges = qm.polychord(c)
        total += len(quads)
        assert (qm.edge_chord[edges] == c).all()
        # Consecutive quads share the edge the walk enters the second by.
        nxt = np.roll(quads, -1)
        enter = np.roll(edges, -1)
        for f, g, e in zip(quads, nxt, enter):
            assert e in qm.he_edge[4 * f : 4 * f + 4] and e in qm.he_edge[4 * g : 4 * g + 4]
    assert total == 2 * qm.num_quads
    assert np.bincount(qm.edge_chord).sum() == qm.num_edges


@pytest.mark.parametrize("shape,quads,genus", QUADRIFLOW_CASES)
def test_quadriflow_meshes_are_valid(shape, quads, genus):
    qm = QuadMesh(*quadriflow_quads(shape, quads))
    assert qm.genus == genus
    # Discrete Gauss-Bonnet: sum over vertices of (4 - valence) = 4 chi.
    assert (4 - qm.valence).sum() == 4 * qm.euler_characteristic


# ---------------------------------------------------------------- bad input
def test_error_triangles_and_ngons():
    V, Q = cube_quads(1)
    polys = Q.tolist()
    polys[0] = polys[0][:3]
    polys[1] = polys[1] + [0]
    polys.append([0, 1, 2])
    msg = one_line_error(V, polys, "not a pure quad mesh: 2 triangles, 1 n-gons")
    assert "among 7 faces" in msg
    one_line_error(V, np.zeros((3, 3), np.int64), "3 triangles")


def test_error_out_of_range_and_nonfinite():
    V, Q = cube_quads(1)
    Q2 = Q.copy()
    Q2[2, 1] = 99
    one_line_error(V, Q2, "quad 2 references a vertex outside 0..7")
    V2 = V.copy()
    V2[3, 0] = np.nan
    one_line_error(V2, Q, "vertex 3 is not finite")


def test_error_vertex_shape_and_index_type():
    V, Q = cube_quads(1)
    one_line_error(V[:, :2], Q, r"vertex array has shape \(8, 2\), expected \(n, 3\)")
    one_line_error(V, Q + 0.5, "quad vertex indices must be integers, got float64 values")
    assert QuadMesh(V, Q.astype(float)).num_quads == 6  # integral floats are fine


def test_error_degenerate_quad():
    V, Q = cube_quads(1)
    Q2 = Q.copy()
    Q2[4, 2] = Q2[4, 0]
    one_line_error(V, Q2, r"1 degenerate quad\(s\) repeat a vertex \(first: quad 4")


def test_error_unused_vertices():
    V, Q = cube_quads(1)
    V2 = np.vstack([V, [[5.0, 5.0, 5.0], [6.0, 6.0, 6.0]]])
    one_line_error(V2, Q, r"2 vertices belong to no quad \(first: vertex 8\)")


def test_error_non_manifold_edge():
    V, Q = cube_quads(1)
    a, b = Q[0, 0], Q[0, 1]
    V2 = np.vstack([V, [[-1.0, 0.5, 0.5], [-1.0, 0.7, 0.5]]])
    fin = [[b, a, 8, 9]]  # a third quad on edge (a, b)
    one_line_error(
        V2, np.vstack([Q, fin]), rf"edge \({min(a, b)}, {max(a, b)}\) is non-manifold: 3 quads"
    )


def test_error_inconsistent_orientation():
    V, Q = cube_quads(2)
    Q2 = Q.copy()
    Q2[5] = Q2[5, ::-1]
    msg = one_line_error(V, Q2, r"inconsistently oriented: quads \d+ and \d+ both run edge")
    f0, f1 = map(int, re.search(r"quads (\d+) and (\d+)", msg).groups())
    assert 5 in (f0, f1) and Q2[f0].tolist() != Q2[f1].tolist()


def test_error_boundary():
    V, Q = cube_quads(2)
    keep = np.ones(len(Q), bool)
    keep[0] = False
    Q2 = Q[keep]
    # Remove the vertex that only the dropped quad used, if any, so the boundary is the problem.
    used = np.unique(Q2)
    remap = -np.ones(len(V), np.int64)
    remap[used] = np.arange(len(used))
    one_line_error(
        V[used], remap[Q2], "has boundary: 4 edges belong to one quad only.*not supported yet"
    )


def test_error_several_components():
    V, Q = cube_quads(1)
    V2 = np.vstack([V, V + 3.0])
    one_line_error(V2, np.vstack([Q, Q + len(V)]), "has 2 connected components")


def test_error_non_manifold_vertex():
    # Two cubes sharing one vertex: every edge is manifold, the shared vertex has two fans.
    V, Q = cube_quads(1)
    shared = int(np.flatnonzero((V == 1).all(axis=1))[0])
    other = np.arange(len(V)) + len(V)
    other[0] = shared  # the second cube's vertex (0, 0, 0) is glued to the first's (1, 1, 1)
    V2 = np.vstack([V, V + 1.0])
    Q2 = np.vstack([Q, other[Q]])
    used = np.unique(Q2)
    remap = -np.ones(len(V2), np.int64)
    remap[used] = np.arange(len(used))
    one_line_error(V2[used], remap[Q2], rf"vertex {remap[shared]} is non-manifold: .* 2 fans")


def test_error_empty():
    one_line_error(np.zeros((0, 3)), [], "has no faces")


def test_error_unknown_polychord():
    qm = QuadMesh(*cube_quads(1))
    with pytest.raises(MeshError, match="polychord 3 does not exist"):
        qm.polychord(3)
