"""Chords of quad layouts: procedural cubes and tori, layouts read from quad meshes."""

import numpy as np
import pytest
from quad_cases import QUADRIFLOW_CASES, cube_quads, quadriflow_quads, torus_quads

from layoutopt.errors import LayoutError
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.base_complex import layout_from_quad_mesh
from layoutopt.layout.init.procedural import cube_cage, torus_grid_cage
from layoutopt.layout.layout import Layout


def check_opposite_sides(layout, chord):
    for cyc in layout.patches:
        arcs = [a for a, _ in cyc]
        assert chord[arcs[0]] == chord[arcs[2]] and chord[arcs[1]] == chord[arcs[3]]


def test_cube_k1_three_chords_of_four_parallel_arcs():
    Vc, polys = cube_cage(1)
    lay = Layout(len(Vc), polys)
    chord, num = arc_chords(lay)
    assert num == 3 and np.bincount(chord).tolist() == [4, 4, 4]
    check_opposite_sides(lay, chord)
    # Independent reference: the arcs of one chord are the four cube edges along one axis.
    axis = np.array([np.flatnonzero(Vc[a[-1]] - Vc[a[0]])[0] for a in lay.arcs])
    for c in range(3):
        assert len(set(axis[chord == c])) == 1
    assert sorted(set(axis)) == [0, 1, 2]


@pytest.mark.parametrize("k,samples", [(2, 0), (3, 0), (3, 2)])
def test_cube_k_chords(k, samples):
    Vc, polys = cube_cage(k, samples_per_arc=samples)
    lay = Layout(len(Vc), polys)
    chord, num = arc_chords(lay)
    assert num == 3 * k
    assert (np.bincount(chord) == 4 * k).all()
    check_opposite_sides(lay, chord)
    # Independent reference: a chord's dual loop runs around the cube in a slab; the arcs it
    # crosses are the 4 k straight arcs along the slab's axis spanning its thickness.
    for c in range(num):
        ends = np.array([Vc[lay.arcs[a][[0, -1]]] for a in np.flatnonzero(chord == c)])
        step = ends[:, 1] - ends[:, 0]
        axis = np.flatnonzero(np.abs(step).sum(axis=0))
        assert len(axis) == 1
        span = np.sort(ends[:, :, axis[0]], axis=1)
        assert len(np.unique(span, axis=0)) == 1
        assert np.isclose(span[0, 1] - span[0, 0], 2.0 / k)


def test_torus_grid_chords():
    n, m = 5, 3
    Vc, polys = torus_grid_cage(n, m, samples_per_arc=1)
    lay = Layout(len(Vc), polys)
    chord, num = arc_chords(lay)
    assert num == n + m
    assert sorted(np.bincount(chord).tolist()) == [m] * n + [n] * m
    check_opposite_sides(lay, chord)


def test_chord_ids_numbered_by_first_arc():
    Vc, polys = cube_cage(2)
    chord, num = arc_chords(Layout(len(Vc), polys))
    first = [int(np.flatnonzero(chord == c)[0]) for c in range(num)]
    assert first == sorted(first) and chord[0] == 0


def quad_edge_count(ql, lay, arc):
    return int((ql.node_vertex[lay.arcs[arc]] >= 0).sum()) - 1


@pytest.mark.parametrize(
    "case",
    [("cube", 3, 0), ("torus_grid", (6, 4), 1)] + [("qf", q[:2], q[2]) for q in QUADRIFLOW_CASES],
)
@pytest.mark.slow
def test_chords_of_layouts_from_quad_meshes(case):
    kind, arg, genus = case
    if kind == "cube":
        V, Q = cube_quads(arg)
    elif kind == "torus_grid":
        V, Q = torus_quads(*arg)
    else:
        V, Q = quadriflow_quads(*arg)
    ql = layout_from_quad_mesh(V, Q, max_patches_per_irregular=None)
    lay = Layout(len(ql.Vc), ql.polygons)
    assert lay.genus == genus
    chord, num = arc_chords(lay)
    check_opposite_sides(lay, chord)
    # All arcs of one chord carry the same number of quad edges (the input's resolution).
    counts = np.array([quad_edge_count(ql, lay, a) for a in range(lay.num_arcs)])
    for c in range(num):
        assert len(set(counts[chord == c])) == 1
    # Each patch's (n, m) is its chords' integers.
    for p, cyc in enumerate(lay.patches):
        assert counts[cyc[0][0]] == ql.patch_size[p, 0]
        assert counts[cyc[1][0]] == ql.patch_size[p, 1]
    if kind == "cube":
        assert num == 3
    if kind == "torus_grid":
        assert num == 4


def test_non_quad_patch_is_named():
    Vc, polys = cube_cage(1)
    a, b, c, d = polys[2]
    polys = polys[:2] + [[a, b, c], [a, c, d]] + polys[3:]
    lay = Layout(len(Vc), polys)
    with pytest.raises(LayoutError, match="patch 2 has 3 corners: chords are defined on quad"):
        arc_chords(lay)
