"""Layouts from quad meshes: the base complex as a cage (grids, sides, samples, torus cut),
the motorcycle graph as data, and their error messages."""

import numpy as np
import pytest
from quad_cases import (
    QUADRIFLOW_CASES,
    cube_quads,
    helical_torus_quads,
    quadriflow_quads,
    torus_quads,
)

from layoutopt.errors import LayoutError, MeshError
from layoutopt.layout.init.base_complex import layout_from_quad_mesh
from layoutopt.layout.init.motorcycle import motorcycle_graph
from layoutopt.layout.init.separatrices import CellError, cut_cells, straight_loop, trace
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh


def side_halfedge_quads(grid: np.ndarray, k: int) -> np.ndarray:
    """The quads along side ``k`` of an ``(n, m)`` patch grid, in side order (the documented
    convention: side 0 is row 0 left to right, side 1 column n-1 upwards, side 2 row m-1 right
    to left, side 3 column 0 downwards)."""
    return [grid[:, 0], grid[-1, :], grid[::-1, -1], grid[0, ::-1]][k]


def check_side(qm, grid, k, verts):
    """Edge ``i`` of a side runs counter-clockwise in the ``i``-th quad along that side."""
    directed = set(zip(qm.he_vertex.tolist(), qm.he_tip.tolist(), qm.he_face.tolist()))
    quads = side_halfedge_quads(grid, k)
    assert len(verts) == len(quads) + 1
    for a, b, f in zip(verts[:-1], verts[1:], quads):
        assert (a, b, f) in directed


def check_grids(qm, sizes, grids, quad_patch):
    assert int(np.prod(sizes, axis=1).sum()) == qm.num_quads
    flat = np.concatenate([g.ravel() for g in grids])
    np.testing.assert_array_equal(np.sort(flat), np.arange(qm.num_quads))
    edges = qm.he_edge.reshape(-1, 4)
    for p, g in enumerate(grids):
        assert g.shape == tuple(sizes[p])
        assert (quad_patch[g] == p).all()
        # Grid neighbours share an edge.
        for a, b in ((g[:-1, :], g[1:, :]), (g[:, :-1], g[:, 1:])):
            for f, h in zip(a.ravel(), b.ravel()):
                assert len(np.intersect1d(edges[f], edges[h])) == 1


def check_quad_layout(V, Q, ql, genus):
    """Everything the documentation promises about a QuadLayout made with ``spacing=None``."""
    qm = QuadMesh(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons)
    assert lay.genus == qm.genus == genus
    assert lay.is_quad.all() and lay.num_patches == len(ql.patch_size)
    assert lay.num_corners == ql.counts["corners"] and lay.num_arcs == ql.counts["arcs"]
    assert ql.counts["patches"] == lay.num_patches and ql.counts["quads"] == len(Q)
    assert ql.irregular_valence == qm.valence_histogram()
    check_grids(qm, ql.patch_size, ql.patch_quads, ql.quad_patch)
    # Node positions are the quad vertices (edge midpoints for inserted samples).
    real = ql.node_vertex >= 0
    np.testing.assert_array_equal(ql.Vc[real], V[ql.node_vertex[real]])
    assert real[: lay.num_corners].all() and lay.is_corner[: lay.num_corners].all()
    assert not lay.is_corner[lay.num_corners :].any()
    for p, cyc in enumerate(lay.patches):
        assert ql.polygons[p][0] == ql.patch_corners[p, 0]
        for k, (arc, sign) in enumerate(cyc):
            nodes = lay.arcs[arc] if sign > 0 else lay.arcs[arc][::-1]
            assert nodes[0] == ql.patch_corners[p, k]
            verts = ql.node_vertex[nodes]
            verts = verts[verts >= 0]
            assert len(verts) - 1 == ql.patch_size[p, k % 2]
            check_side(qm, ql.patch_quads[p], k, verts.tolist())
    return qm, lay


# ---------------------------------------------------------------- base complex
@pytest.mark.parametrize("n", [1, 2, 4])
def test_cube_base_complex(n):
    V, Q = cube_quads(n)
    ql = layout_from_quad_mesh(V, Q)
    qm, lay = check_quad_layout(V, Q, ql, genus=0)
    assert (lay.num_corners, lay.num_arcs, lay.num_patches) == (8, 12, 6)
    assert (ql.patch_size == n).all()
    assert ql.irregular_valence == {3: 8}
    assert set(ql.node_vertex[:8].tolist()) == set(qm.irregular.tolist())


def test_one_edge_arcs_get_a_midpoint_sample():
    V, Q = cube_quads(1)
    ql = layout_from_quad_mesh(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons)
    assert lay.num_samples == 12
    assert (ql.node_vertex[8:] == -1).all()
    for arc in lay.arcs:
        a, mid, b = arc
        np.testing.assert_allclose(ql.Vc[mid], 0.5 * (ql.Vc[a] + ql.Vc[b]))


@pytest.mark.parametrize("N,M", [(6, 5), (3, 3), (8, 4)])
def test_torus_grid_is_cut_into_four_rectangles(N, M):
    V, Q = torus_quads(N, M)
    ql = layout_from_quad_mesh(V, Q)
    qm, lay = check_quad_layout(V, Q, ql, genus=1)
    assert (lay.num_corners, lay.num_arcs, lay.num_patches) == (4, 8, 4)
    assert (lay.valence[lay.is_corner] == 4).all()
    # Vertex 0 is a corner; the cuts split each direction into two runs.
    assert 0 in ql.node_vertex[:4]
    assert sorted(set(ql.patch_size[:, 0]) | set(ql.patch_size[:, 1])) == sorted(
        {N // 2, N - N // 2, M // 2, M - M // 2}
    )


def one_loop_per_direction(qm):
    """Seeds of the two straight loops through vertex 0 of a torus grid."""
    h1 = int(np.flatnonzero(qm.he_vertex == 0)[0])
    return np.array([h1, int(qm.he_twin[qm.he_prev[h1]])])


def test_one_loop_per_direction_would_leave_a_pinched_patch():
    # Why the torus cut uses two loops per direction: with one, the single cell's boundary
    # passes vertex 0 four times.
    qm = QuadMesh(*torus_quads(5, 4))
    h1, h2 = one_loop_per_direction(qm)
    sep, _ = trace(qm, np.array([h1, h2]), stop_on_trail=False)
    with pytest.raises(CellError, match="cell 0 touches itself at vertex 0"):
        cut_cells(qm, sep)
    cells = cut_cells(qm, sep, simple=False)
    assert cells.pinched.tolist() == [True] and cells.size.tolist() == [[5, 4]]
    sep, _ = trace(qm, np.array([h1]), stop_on_trail=False)
    with pytest.raises(CellError, match=r"has 2 boundary loops \(not a disk\)"):
        cut_cells(qm, sep)
    assert len(straight_loop(qm, h1)) in (4, 5)


@pytest.mark.parametrize("shape,quads,genus", QUADRIFLOW_CASES)
def test_quadriflow_base_complex(shape, quads, genus):
    V, Q = quadriflow_quads(shape, quads)
    ql = layout_from_quad_mesh(V, Q, max_patches_per_irregular=None)
    qm, lay = check_quad_layout(V, Q, ql, genus)
    # Corners: every irregular vertex, plus separatrix crossings (valence 4).
    corner_vertices = ql.node_vertex[: lay.num_corners]
    assert set(qm.irregular.tolist()) <= set(corner_vertices.tolist())
    crossing = ~np.isin(corner_vertices, qm.irregular)
    assert (lay.valence[: lay.num_corners][crossing] == 4).all()
    np.testing.assert_array_equal(
        lay.valence[: lay.num_corners][~crossing], qm.valence[corner_vertices[~crossing]]
    )


def test_spacing_thins_samples_but_keeps_one_per_arc():
    V, Q = quadriflow_quads("rounded_cube", 200)
    full = layout_from_quad_mesh(V, Q)
    full_lay = Layout(len(full.Vc), full.polygons)
    edge = np.linalg.norm(V[QuadMesh(V, Q).edges[:, 0]] - V[QuadMesh(V, Q).edges[:, 1]], axis=1)
    tiny = layout_from_quad_mesh(V, Q, spacing=0.1 * edge.min())
    np.testing.assert_array_equal(tiny.node_vertex, full.node_vertex)
    huge = layout_from_quad_mesh(V, Q, spacing=1e6)
    lay = Layout(len(huge.Vc), huge.polygons)
    assert lay.genus == 0 and lay.num_arcs == full_lay.num_arcs
    assert all(len(a) == 3 for a in lay.arcs)
    np.testing.assert_array_equal(huge.patch_size, full.patch_size)
    h = 4 * np.median(edge)
    mid = layout_from_quad_mesh(V, Q, spacing=h)
    lay = Layout(len(mid.Vc), mid.polygons)
    assert lay.genus == 0 and lay.num_arcs == full_lay.num_arcs
    chains = {}
    for a in full_lay.arcs:
        chains.setdefault(tuple(full.node_vertex[a][[0, -1]]), []).append(full.node_vertex[a])
    exact = 0
    for a in lay.arcs:
        verts = mid.node_vertex[a]
        if (verts < 0).any():  # an arc of one edge keeps its midpoint
            assert len(verts) == 3
            continue
        # The arc of the full layout with these ends and these vertices (ends may repeat).
        (chain,) = [c for c in chains[tuple(verts[[0, -1]])] if np.isin(verts, c).all()]
        # Kept samples are the arc's own vertices, in order.
        pos = np.array([np.flatnonzero(chain == v)[0] for v in verts])
        assert (np.diff(pos) > 0).all()
        steps = np.linalg.norm(np.diff(V[chain], axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(steps)])
        k = max(2, round(s[-1] / h))
        assert 1 <= len(verts) - 2 <= min(len(chain) - 2, k - 1)
        if steps.max() < s[-1] / k:
            # Dense enough: one sample per target j * length / k, the nearest vertex to it.
            exact += 1
            assert len(verts) - 2 == k - 1
            err = np.abs(s[pos[1:-1]] - s[-1] * np.arange(1, k) / k)
            assert (err <= 0.5 * steps.max() + 1e-12).all()
    assert exact > 0


# ---------------------------------------------------------------- motorcycle graph
@pytest.mark.parametrize("n", [1, 4])
def test_cube_motorcycle_graph_has_no_t_junctions(n):
    V, Q = cube_quads(n)
    mg = motorcycle_graph(V, Q)
    assert len(mg.tjunctions) == 0 and len(mg.arcs) == 12 and len(mg.patch_size) == 6
    assert (mg.patch_size == n).all()
    assert mg.counts["longest_trail"] == max(1, n // 2)  # trails meet head-on halfway


@pytest.mark.parametrize("shape,quads,genus", QUADRIFLOW_CASES)
def test_quadriflow_motorcycle_graph_is_complete(shape, quads, genus):
    V, Q = quadriflow_quads(shape, quads)
    qm = QuadMesh(V, Q)
    mg = motorcycle_graph(V, Q)
    P = len(mg.patch_size)
    assert len(mg.nodes) - len(mg.arcs) + P == qm.euler_characteristic
    check_grids(qm, mg.patch_size, mg.patch_quads, mg.quad_patch)
    use = {}
    for p in range(P):
        for k in range(4):
            side = mg.patch_sides[p][k]
            assert (
                side[0] == mg.patch_corners[p, k] and side[-1] == mg.patch_corners[p, (k + 1) % 4]
            )
            assert len(side) - 1 == mg.patch_size[p, k % 2]
            check_side(qm, mg.patch_quads[p], k, side.tolist())
            pieces = [
                mg.arcs[a] if s > 0 else mg.arcs[a][::-1] for a, s in mg.patch_side_arcs[p][k]
            ]
            np.testing.assert_array_equal(
                np.concatenate([pieces[0]] + [x[1:] for x in pieces[1:]]), side
            )
            np.testing.assert_array_equal(mg.patch_side_tnodes[p][k], [x[-1] for x in pieces[:-1]])
            for a, s in mg.patch_side_arcs[p][k]:
                use.setdefault(a, []).append(s)
    # Every arc borders two patches, once in each direction.
    assert sorted(use) == list(range(len(mg.arcs)))
    assert all(sorted(s) == [-1, 1] for s in use.values())
    # T-junctions: regular vertices, a side sample of exactly one patch, a corner of two.
    T = mg.tjunctions
    assert len(T) == mg.counts["tjunctions"] > 0
    assert (qm.valence[T] == 4).all()
    tnodes = np.concatenate([t for row in mg.patch_side_tnodes for t in row])
    np.testing.assert_array_equal(np.sort(tnodes), np.sort(T))
    for t, p, k in zip(T, mg.tjunction_patch, mg.tjunction_side):
        assert t in mg.patch_side_tnodes[p][k]
        assert (mg.patch_corners == t).sum() == 2
    halfedge = {
        (u, v): h for h, (u, v) in enumerate(zip(qm.he_vertex.tolist(), qm.he_tip.tolist()))
    }
    for t, p, k, (a, b), stem in zip(
        T, mg.tjunction_patch, mg.tjunction_side, mg.tjunction_bar, mg.tjunction_stem
    ):
        assert t in mg.arcs[stem][[0, -1]] and stem not in (a, b)
        # The bar goes straight through t along the side of the patch.
        side = mg.patch_sides[p][k].tolist()
        i = side.index(t)
        h_in, h_out = halfedge[(side[i - 1], t)], halfedge[(t, side[i + 1])]
        assert qm.straight[h_in] == h_out
        for arc, h in ((a, h_in), (b, h_out)):
            u, v = int(qm.he_vertex[h]), int(qm.he_tip[h])
            ch = mg.arcs[arc].tolist()
            assert any(ch[j : j + 2] in ([u, v], [v, u]) for j in range(len(ch) - 1))
    # Nodes are the irregular vertices and the regular vertices where trails meet.
    assert set(qm.irregular.tolist()) <= set(mg.nodes.tolist())
    trail_valence = np.zeros(qm.num_vertices, int)
    for a in mg.arcs:
        trail_valence[a[[0, -1]]] += 1
    regular_nodes = mg.nodes[qm.valence[mg.nodes] == 4]
    assert (trail_valence[regular_nodes] >= 3).all()
    assert set(T.tolist()) == set(regular_nodes[trail_valence[regular_nodes] == 3].tolist())


def test_motorcycle_graph_is_coarser_than_the_base_complex():
    V, Q = quadriflow_quads("torus", 150)
    mg = motorcycle_graph(V, Q)
    ql = layout_from_quad_mesh(V, Q, max_patches_per_irregular=None)
    assert len(mg.patch_size) < ql.counts["patches"]


# ---------------------------------------------------------------- errors
def one_line(exc_info):
    msg = str(exc_info.value)
    assert "\n" not in msg
    return msg


def test_error_valence_two():
    pillow = [[0, 1, 2, 3], [3, 2, 1, 0]]  # two quads glued along their boundary
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    assert QuadMesh(V, pillow).genus == 0
    for fn in (layout_from_quad_mesh, motorcycle_graph):
        with pytest.raises(LayoutError, match="4 vertices of valence 2 .* needs valence >= 3") as e:
            fn(V, pillow, name="pillow")
        assert one_line(e).startswith("pillow: ")


def test_error_degenerate_base_complex_gives_counts():
    V, Q = cube_quads(2)
    with pytest.raises(LayoutError) as e:
        layout_from_quad_mesh(V, Q, max_patches_per_irregular=0.5)
    assert one_line(e) == (
        "quad mesh: base complex is degenerate: more than 0.5 patches per irregular vertex "
        "(6 cells for 8 irregular vertices, separatrices up to 2 edges)"
    )


def test_error_cell_not_a_rectangle_gives_counts(monkeypatch):
    from layoutopt.layout.init import base_complex

    monkeypatch.setattr(base_complex, "torus_seeds", one_loop_per_direction)
    with pytest.raises(LayoutError) as e:
        layout_from_quad_mesh(*torus_quads(5, 4), name="t")
    assert one_line(e) == (
        "t: base complex is degenerate: cell 0 touches itself at vertex 0 (1 cells for 0 "
        "irregular vertices, separatrices up to 5 edges)"
    )


def test_error_motorcycle_cell_not_a_rectangle(monkeypatch):
    # Replace the trails by one straight belt around a cube: two cells without corners.
    from layoutopt.layout.init import motorcycle

    V, Q = cube_quads(2)
    qm = QuadMesh(V, Q)
    on_belt = (qm.V[qm.he_vertex][:, 2] == 1) & (qm.V[qm.he_tip][:, 2] == 1)  # the z = 1 loop
    assert on_belt.sum() == 2 * 8
    monkeypatch.setattr(motorcycle, "trace", lambda qm, starts, stop_on_trail: (on_belt, 8))
    with pytest.raises(LayoutError) as e:
        motorcycle_graph(V, Q)
    assert one_line(e) == (
        "quad mesh: motorcycle graph: cell 0 has 0 corners, a rectangle has 4 (2 cells for 8 "
        "irregular vertices)"
    )


def test_error_helical_torus():
    V, Q = helical_torus_quads(5, 4)
    assert QuadMesh(V, Q).genus == 1
    with pytest.raises(LayoutError, match="cross again after 1 edge") as e:
        layout_from_quad_mesh(V, Q)
    one_line(e)


def test_error_motorcycles_need_irregular_vertices():
    with pytest.raises(LayoutError, match="no irregular vertex") as e:
        motorcycle_graph(*torus_quads(4, 4))
    one_line(e)


@pytest.mark.parametrize("spacing", [0.0, -1.0, np.nan])
def test_error_bad_spacing(spacing):
    with pytest.raises(LayoutError, match="spacing must be a positive number") as e:
        layout_from_quad_mesh(*cube_quads(2), spacing=spacing)
    one_line(e)


def test_error_invalid_quad_mesh_passes_through():
    V, Q = cube_quads(1)
    with pytest.raises(MeshError, match="not a pure quad mesh: 1 triangles"):
        layout_from_quad_mesh(V, Q.tolist()[:-1] + [[0, 1, 2]])
