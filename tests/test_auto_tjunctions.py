"""Local chords of the automatic layout: quads merged in pairs with T-junctions
(``layoutopt/layout/init/auto_tjunctions.py``, ``auto_layout(local_chords=True)``)."""

from __future__ import annotations

import numpy as np
import pytest
from quad_cases import cube_quads, torus_quads
from test_auto_layout import checker, finger_cube

from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage
from layoutopt.io import write_mesh
from layoutopt.layout.cage import check_cage
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.auto import auto_layout
from layoutopt.layout.init.auto_tjunctions import localize_chords
from layoutopt.layout.layout import Layout
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.sizes import embedded_arc_lengths, sizes_fitted_to_quad_count
from layoutopt.surface import shapes
from layoutopt.surface.mesh import TriMesh


def split_hexagons(polygons: list[list[int]]) -> list[list[int]]:
    """The quads a merged layout came from: hexagon ``[v, a1, a2, u, b1, b2]`` is the quads
    ``[u, v, a1, a2]`` and ``[v, u, b1, b2]``."""
    out = []
    for p in polygons:
        if len(p) == 4:
            out.append(p)
        else:
            v, a1, a2, u, b1, b2 = p
            out += [[u, v, a1, a2], [v, u, b1, b2]]
    return out


def chord_stats(num_nodes: int, polygons, tjunctions) -> tuple[int, int]:
    """Number of chords and arcs of the largest, by the layout's own chord code."""
    chord, num = arc_chords(Layout(num_nodes, polygons, tjunctions=tjunctions))
    return num, int(np.bincount(chord).max())


def test_equal_arcs_merge_nothing():
    V, Q = cube_quads(3)
    local = localize_chords(V, Q)
    assert local.merged == [] and local.tjunctions == {}
    assert local.polygons == Q.tolist()


def test_torus_merges_give_a_valid_layout_with_more_chords():
    # The rings around the tube of a torus grid cross arcs of the inner and outer equator,
    # whose lengths differ: merges there split those chords.
    V, Q = torus_quads(12, 12)
    local = localize_chords(V, Q)
    assert len(local.merged) > 0 and local.spread[1] < local.spread[0]
    layout = Layout(len(V), local.polygons, tjunctions=local.tjunctions)
    assert (layout.patch_corner_counts == 4).all()
    assert layout.num_patches == len(Q) - len(local.merged)
    assert layout.num_tjunctions == 2 * len(local.merged)
    # Every merged patch is the two quads it names, and splitting it gives the input back.
    quads = {frozenset(q) for q in Q.tolist()}
    assert {frozenset(q) for q in split_hexagons(local.polygons)} == quads
    for a, b in local.merged:
        assert set(Q[a]) | set(Q[b]) in [set(p) for p in local.polygons if len(p) == 6]
    before = chord_stats(len(V), Q.tolist(), {})
    after = chord_stats(len(V), local.polygons, local.tjunctions)
    assert (before, after) == (
        (local.chords[0], local.largest[0]),
        (local.chords[1], local.largest[1]),
    )
    assert after[0] > before[0]


def test_refused_input():
    V, Q = cube_quads(1)
    with pytest.raises(Exception, match="pure-quad cage"):
        localize_chords(V, [list(Q[0][:3])])
    with pytest.raises(Exception, match="closed manifold cage"):
        localize_chords(V, Q[:5])


@pytest.fixture(scope="module")
def finger_local():
    # 80 patches: at 40 the finger cube's quads are too folded or bent for any merge
    V, F = finger_cube(2000)
    lay = auto_layout(V, F, patches=80, check=checker(V, F), local_chords=True)
    return V, F, lay


@pytest.mark.slow
def test_auto_layout_local_chords(finger_local):
    V, F, lay = finger_local
    assert lay.tjunctions and any(len(p) == 6 for p in lay.polygons)
    quads = split_hexagons(lay.polygons)
    assert len(quads) == lay.num_patches + lay.counts["merged"]
    before = chord_stats(len(lay.Vc), quads, {})
    after = chord_stats(len(lay.Vc), lay.polygons, lay.tjunctions)
    assert [before[0], after[0]] == lay.counts["chords"]
    assert [before[1], after[1]] == lay.counts["largest_chord"]
    # More, shorter chords.
    assert after[0] > 2 * before[0] and after[1] < 0.5 * before[1]
    assert check_cage(lay.Vc, lay.polygons, genus=0)["euler"] == 2
    # The layout embeds validly and the extraction lands within 2% of a requested count.
    mesh = TriMesh(V, F).normalized()
    layout, emb = embed_cage(mesh, lay.Vc, lay.polygons, transform=True, tjunctions=lay.tjunctions)
    assert layout.num_tjunctions == len(lay.tjunctions)
    lengths = embedded_arc_lengths(emb)
    for quads_wanted in (1000, 1600, 2000):
        sizes = sizes_fitted_to_quad_count(layout, lengths, quads_wanted)
        assert abs(sizes.num_quads - quads_wanted) <= 0.02 * quads_wanted
    qe = extract_quads(emb, sizes)
    assert len(qe.Q) == sizes.num_quads


def test_cli_local_chords_needs_json_and_auto(tmp_path, capsys):
    V, F = shapes.icosphere(2)
    mesh = tmp_path / "sphere.obj"
    write_mesh(mesh, V, F)
    for extra, message in (
        (["--out", str(tmp_path / "c.obj")], "only a cage JSON holds; give --out a .json name"),
        (["--out", str(tmp_path / "c.json"), "--method", "cube"], "applies to --method auto"),
    ):
        assert main(["layout", "--mesh", str(mesh), "--local-chords", *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
