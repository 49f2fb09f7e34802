"""Chord integers: from an edge length, a quad count, explicitly, from a quad mesh's grid sizes."""

import json

import numpy as np
import pytest
from quad_cases import cube_quads, torus_quads

from layoutopt.errors import LayoutError
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.base_complex import layout_from_quad_mesh
from layoutopt.layout.init.procedural import cube_cage, torus_grid_cage
from layoutopt.layout.layout import Layout
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.sizes import (
    QuadCountError,
    chord_sizes,
    embedded_arc_lengths,
    sizes_fitted_to_quad_count,
    sizes_for_quad_count,
    sizes_from_edge_length,
    sizes_from_quad_layout,
)


@pytest.fixture(scope="module")
def cube_layout():
    Vc, polys = cube_cage(1)
    return Layout(len(Vc), polys)


@pytest.fixture(scope="module")
def torus_layout():
    """A 5 x 3 torus grid (8 chords) with made-up arc lengths that differ per arc."""
    Vc, polys = torus_grid_cage(5, 3)
    lay = Layout(len(Vc), polys)
    rng = np.random.default_rng(0)
    return lay, rng.uniform(0.05, 0.4, lay.num_arcs)


def polyline_length(P):
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def test_explicit_cube_sizes_give_patch_grids(cube_layout):
    cs = chord_sizes(cube_layout, [4, 4, 4])
    assert cs.num_chords == 3 and cs.num_quads == 96
    assert (cs.patch_size == 4).all() and cs.patch_size.shape == (6, 2)
    cs = chord_sizes(cube_layout, [2, 3, 5])
    # Each cube side is crossed by two of the three chords, each pair on two opposite sides.
    pairs = sorted(tuple(sorted(s)) for s in cs.patch_size.tolist())
    assert pairs == [(2, 3), (2, 3), (2, 5), (2, 5), (3, 5), (3, 5)]
    assert cs.num_quads == 2 * (6 + 10 + 15)


def test_patch_size_follows_the_sides(torus_layout):
    lay, _ = torus_layout
    chord, C = arc_chords(lay)
    k = np.arange(1, C + 1)
    cs = chord_sizes(lay, k)
    for p, cyc in enumerate(lay.patches):
        arcs = [a for a, _ in cyc]
        assert cs.patch_size[p].tolist() == [k[chord[arcs[0]]], k[chord[arcs[1]]]]
        assert k[chord[arcs[2]]] == cs.patch_size[p, 0] and k[chord[arcs[3]]] == cs.patch_size[p, 1]
    np.testing.assert_array_equal(cs.arc_size, k[chord])


def test_edge_length_rounds_the_chord_mean(torus_layout):
    lay, L = torus_layout
    chord, C = arc_chords(lay)
    h = 0.037
    cs = sizes_from_edge_length(lay, L, h)
    for c in range(C):
        mean = L[chord == c].mean()
        assert cs.mean_length[c] == pytest.approx(mean)
        assert cs.sizes[c] == max(1, int(np.floor(mean / h + 0.5)))
    assert cs.edge_length == h and cs.source == "edge length"
    # A huge edge length leaves one quad per chord.
    assert (sizes_from_edge_length(lay, L, 10.0).sizes == 1).all()


def test_embedded_arc_lengths_are_the_polyline_lengths(sphere_cube):
    layout, emb = sphere_cube
    L = embedded_arc_lengths(emb)
    ref = [polyline_length(P) for P in emb.arc_polylines()]
    np.testing.assert_allclose(L, ref, rtol=1e-12)


@pytest.mark.parametrize("target", [15, 100, 777, 5000])
def test_quad_count_is_the_closest_over_all_edge_lengths(torus_layout, target):
    lay, L = torus_layout
    cs = sizes_for_quad_count(lay, L, target)
    assert cs.source == "quad count"
    # Independent reference, exhaustive: the count is constant between the steps of the
    # rounding, h = mean / (j + 1/2); evaluate it once between every two consecutive steps.
    chord, _ = arc_chords(lay)
    sides = np.array([[a for a, _ in cyc] for cyc in lay.patches])
    mean = np.bincount(chord, weights=L) / np.bincount(chord)
    steps = np.sort((mean[:, None] / (np.arange(400)[None, :] + 0.5)).ravel())
    h = np.concatenate([[steps[0] / 2], np.sqrt(steps[1:] * steps[:-1]), [steps[-1] * 2]])
    k = np.maximum(1, np.floor(mean[None, :] / h[:, None] + 0.5))
    counts = (k[:, chord[sides[:, 0]]] * k[:, chord[sides[:, 1]]]).sum(axis=1)
    best = np.abs(counts - target).min()
    assert abs(cs.num_quads - target) <= best
    assert cs.num_quads == chord_sizes(lay, cs.sizes).num_quads


def test_quad_count_below_the_patch_count_gives_one_quad_per_patch(torus_layout):
    lay, L = torus_layout
    cs = sizes_for_quad_count(lay, L, 3)
    assert (cs.sizes == 1).all() and cs.num_quads == lay.num_patches


@pytest.mark.parametrize(
    "quads", [cube_quads(3), cube_quads(5), torus_quads(12, 8)], ids=["cube3", "cube5", "torus"]
)
def test_sizes_from_a_quad_mesh_reproduce_its_quad_count(quads):
    V, Q = quads
    ql = layout_from_quad_mesh(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons)
    cs = sizes_from_quad_layout(lay, ql)
    assert cs.num_quads == len(Q) and cs.source == "quad mesh"
    np.testing.assert_array_equal(cs.patch_size, ql.patch_size)


def test_sizes_from_a_quad_mesh_survive_rotated_and_reversed_polygons():
    V, Q = torus_quads(12, 8)
    ql = layout_from_quad_mesh(V, Q)
    lay = Layout(len(ql.Vc), [p[2:] + p[:2] for p in ql.polygons])
    cs = sizes_from_quad_layout(lay, ql)
    assert cs.num_quads == len(Q)
    # A cage reversed to match the surface's orientation (what project_cage does).
    rev = Layout(len(ql.Vc), [p[::-1] for p in ql.polygons])
    assert sizes_from_quad_layout(rev, ql).num_quads == len(Q)


def test_report_lists_every_arc_once_and_is_json(torus_layout):
    lay, L = torus_layout
    cs = sizes_from_edge_length(lay, L, 0.05)
    rep = json.loads(json.dumps(cs.report()))
    arcs = sorted(a for c in rep["chords"] for a in c["arcs"])
    assert arcs == list(range(lay.num_arcs))
    assert [c["size"] for c in rep["chords"]] == cs.sizes.tolist()
    assert rep["num_quads"] == cs.num_quads and rep["num_chords"] == 8
    assert "8 chords" in cs.summary() and f"{cs.num_quads} quads" in cs.summary()
    assert chord_sizes(lay, cs.sizes).report()["chords"][0]["mean_length"] is None


@pytest.mark.parametrize(
    "sizes, message",
    [
        ([4, 4], "the layout has 3 chords, got 2 chord sizes"),
        ([4, 0, 4], "chord 1 has size 0; every chord needs at least 1 quad"),
        ([4, 2.5, 4], "chord sizes must be integers, got float64 values"),
        (["a", "b", "c"], "chord sizes must be integers"),
    ],
)
def test_bad_explicit_sizes(cube_layout, sizes, message):
    with pytest.raises(LayoutError, match=message):
        chord_sizes(cube_layout, sizes)


def test_bad_targets(cube_layout):
    L = np.ones(cube_layout.num_arcs)
    with pytest.raises(LayoutError, match="target edge length must be a positive number, got -1"):
        sizes_from_edge_length(cube_layout, L, -1.0)
    with pytest.raises(LayoutError, match="target edge length must be a positive number, got nan"):
        sizes_from_edge_length(cube_layout, L, float("nan"))
    with pytest.raises(LayoutError, match="target quad count must be a positive integer, got 0"):
        sizes_for_quad_count(cube_layout, L, 0)
    with pytest.raises(LayoutError, match="got 3 arc lengths for 12 arcs"):
        sizes_from_edge_length(cube_layout, L[:3], 0.1)
    with pytest.raises(LayoutError, match="arc lengths must be finite and positive"):
        sizes_from_edge_length(cube_layout, np.zeros(12), 0.1)


def test_non_quad_layout_has_no_chords():
    # A triangular prism: two triangles and three quads.
    polys = [[0, 2, 1], [3, 4, 5], [0, 1, 4, 3], [1, 2, 5, 4], [2, 0, 3, 5]]
    with pytest.raises(LayoutError, match="patch 0 has 3 corners: chords are defined on quad"):
        chord_sizes(Layout(6, polys), [1, 1, 1])


def test_sizes_from_another_quad_mesh_are_refused():
    ql3 = layout_from_quad_mesh(*cube_quads(3))
    lay = Layout(len(ql3.Vc), ql3.polygons)
    torus = layout_from_quad_mesh(*torus_quads(12, 8))
    with pytest.raises(LayoutError, match="has 4 patches, the embedding's 6: not the same layout"):
        sizes_from_quad_layout(lay, torus)
    # Same patches listed in another order: two cube sides share at most one arc.
    shuffled = Layout(len(ql3.Vc), ql3.polygons[1:] + ql3.polygons[:1])
    with pytest.raises(LayoutError, match="is no side of the quad mesh's patch 0"):
        sizes_from_quad_layout(shuffled, ql3)


# ---------------------------------------------------------------------- fitted to a quad count
def box_lengths(layout: Layout, edges) -> np.ndarray:
    """Arc lengths of the cube layout embedded as a box: every arc of chord ``c`` has length
    ``edges[c]``."""
    chord, _ = arc_chords(layout)
    return np.asarray(edges, dtype=np.float64)[chord]


@pytest.mark.parametrize(
    "edges, quads, expected",
    [
        # The unit cube at 96 quads: squares of side 1/4, 4 per edge, exactly 96.
        ((1.0, 1.0, 1.0), 96, (4, 4, 4)),
        # A 1 x 1 x 2 box (in chord order) at 160 quads: squares of side 1/4 again.
        ((1.0, 1.0, 2.0), 160, (4, 4, 8)),
        ((2.0, 1.0, 1.0), 160, (8, 4, 4)),
        # A 1 x 2 x 3 box at 2 (1 * 2 + 2 * 3 + 1 * 3) 25 = 550 quads: side 1/5.
        ((1.0, 2.0, 3.0), 550, (5, 10, 15)),
    ],
)
def test_fit_gives_square_quads_of_the_target_size_on_a_box(cube_layout, edges, quads, expected):
    cs = sizes_fitted_to_quad_count(cube_layout, box_lengths(cube_layout, edges), quads)
    assert tuple(cs.sizes.tolist()) == expected
    assert cs.num_quads == quads
    a, b, c = edges
    assert cs.edge_length == pytest.approx(np.sqrt(2 * (a * b + b * c + c * a) / quads))


def test_fit_moves_to_the_band_and_keeps_the_cells_square(cube_layout):
    # The unit cube at 100 quads: (4, 4, 4) fits best but gives 96, outside 98 .. 102; no count
    # 2 (ab + bc + ca) is in the band within two steps of two chords (the even counts 98, 100 and
    # 102 need a chord of 1 or 2 beside one of 7 to 9), so the search stops at the nearest.
    with pytest.raises(QuadCountError, match=r"nearest counts 96 and 108$") as err:
        sizes_fitted_to_quad_count(cube_layout, box_lengths(cube_layout, (1, 1, 1)), 100)
    assert (err.value.below, err.value.above) == (96, 108)
    assert err.value.nearest.num_quads == 96
    # At 5 % the band 95 .. 105 holds 96: the best fit, unchanged.
    cs = sizes_fitted_to_quad_count(cube_layout, box_lengths(cube_layout, (1, 1, 1)), 100, 0.05)
    assert cs.sizes.tolist() == [4, 4, 4]
    # At 110 quads the fit (4, 4, 5)-like cells would give 112: inside 107.8 .. 112.2.
    cs = sizes_fitted_to_quad_count(cube_layout, box_lengths(cube_layout, (1, 1, 1)), 110)
    assert abs(cs.num_quads - 110) <= 2.2 and sorted(cs.sizes.tolist()) in ([3, 5, 5], [4, 4, 5])


def test_fit_below_every_reachable_count_names_only_the_count_above(cube_layout):
    # 8 quads: the cube has 6 at the least (one per patch), then 10.
    with pytest.raises(QuadCountError, match=r"nearest counts 6 and 10$"):
        sizes_fitted_to_quad_count(cube_layout, box_lengths(cube_layout, (1, 1, 1)), 8)


@pytest.mark.parametrize("quads", [1500, 3000, 6000])
@pytest.mark.parametrize("case", ["sphere_cube", "torus_grid"])
def test_fit_lands_within_two_percent_on_generated_shapes(case, quads, request):
    emb = request.getfixturevalue(case)[1]
    cs = sizes_fitted_to_quad_count(emb.layout, embedded_arc_lengths(emb), quads)
    assert abs(cs.num_quads - quads) <= 0.02 * quads
    if quads == 1500:  # the extracted mesh has the count the integers promise
        assert extract_quads(emb, cs).num_quads == cs.num_quads


def test_fit_beats_the_rounded_chord_means_on_patch_aspect(torus_layout):
    # Arc lengths that differ along each chord: the fit of the patches' sides gives cells at
    # least as square (quad-weighted mean of max(a, 1/a), a the cell aspect) as the rounding of
    # each chord's mean length at the same count.
    lay, L = torus_layout

    def aspect(cs):
        sides = np.array([[sum(L[a] for a, _ in sd) for sd in sides] for sides in lay.patch_sides])
        W, H = sides[:, [0, 2]].mean(1), sides[:, [1, 3]].mean(1)
        n, m = cs.patch_size.T
        a = (W / n) / (H / m)
        return float(np.average(np.maximum(a, 1 / a), weights=n * m))

    fit = sizes_fitted_to_quad_count(lay, L, 400, tolerance=0.05)
    old = sizes_for_quad_count(lay, L, fit.num_quads)
    assert abs(fit.num_quads - 400) <= 20
    assert aspect(fit) <= aspect(old) + 1e-12
