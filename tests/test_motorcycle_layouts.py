"""Motorcycle layouts of quad meshes (paper, Appendix B): T-junction layouts from the motorcycle
graph, chord integers consistent across T-junctions (the integer program), quad extraction with
T-junctions as grid vertices, the command line, bad input; the bunny end to end (slow)."""

import json

import numpy as np
import pytest
import scipy.sparse as sp
from quad_cases import quadriflow_quads

from evaluation.cases import bunny_mesh
from layoutopt import TriMesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.grid_maps import patch_grid_maps, patch_turns, tjunction_knots
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import LayoutError
from layoutopt.io import read_cage_json, write_mesh, write_obj
from layoutopt.layout.chords import arc_chords, chord_equations
from layoutopt.layout.init.motorcycle import layout_from_motorcycle, motorcycle_graph
from layoutopt.layout.init.quadriflow import quadriflow_cage
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.overlay.record import NODE
from layoutopt.quads.baselines import same_sizes
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.quality import patch_corner_angles
from layoutopt.quads.sizes import (
    _solve,
    chord_sizes,
    embedded_arc_lengths,
    side_arc_counts,
    sizes_for_quad_count,
    sizes_from_edge_length,
    sizes_from_patch_grids,
    sizes_from_quad_layout,
)
from layoutopt.surface.shapes import builtin


@pytest.fixture(scope="module")
def rounded_quads():
    """QuadriFlow's 209 quads of the built-in rounded cube: 8 irregular vertices, a motorcycle
    graph of 9 patches with 6 T-junctions."""
    return quadriflow_quads("rounded_cube", 200)


@pytest.fixture(scope="module")
def rounded_mesh():
    return TriMesh(*builtin("rounded_cube"), name="rounded cube").normalized()


def test_motorcycle_layout_is_a_quad_layout_with_its_tjunctions(rounded_quads):
    V, Q = rounded_quads
    mg = motorcycle_graph(V, Q)
    ql = layout_from_motorcycle(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    assert lay.is_quad.all() and lay.num_patches == len(mg.patch_size)
    assert lay.num_tjunctions == len(mg.tjunctions) > 0
    # Node ids are the graph's nodes in vertex order; every T-junction's patch is the graph's.
    np.testing.assert_array_equal(ql.node_vertex[: len(mg.nodes)], mg.nodes)
    for v, p in zip(mg.tjunctions, mg.tjunction_patch):
        node = int(np.searchsorted(mg.nodes, v))
        assert ql.tjunctions[node] == p
    # The pieces of each patch add up to its grid along sides 0..3, and match the layout's.
    for p, pieces in enumerate(ql.patch_pieces):
        ends = [(u, v) for u, v, _ in pieces]
        sides = lay.patch_sides[p]
        arcs = [a for side in sides for a in side]
        assert ends == [tuple(lay.arcs[a][::s][[0, -1]]) for a, s in arcs]
        sizes = iter(k for _, _, k in pieces)
        per_side = [sum(next(sizes) for _ in side) for side in sides]
        assert per_side == [*ql.patch_size[p], *ql.patch_size[p]]
    assert ql.counts["tjunctions"] == len(ql.tjunctions)


def test_extraction_reproduces_the_quad_mesh_through_tjunctions(rounded_quads, rounded_mesh):
    """With the quad mesh's own integers the extracted mesh has its quad count, its irregular
    vertices and a valence-4 vertex at every T-junction; closed, manifold, pure quads."""
    V, Q = rounded_quads
    ql = layout_from_motorcycle(V, Q)
    lay, emb = embed_cage(
        rounded_mesh, ql.Vc, ql.polygons, transform=True, tjunctions=ql.tjunctions
    )
    sizes = sizes_from_quad_layout(lay, ql)
    assert sizes.num_quads == len(Q)
    qe = extract_quads(emb, sizes)
    qm = QuadMesh(qe.V, qe.Q)  # closed, manifold, oriented pure quads (else it raises)
    assert qm.num_quads == len(Q) and qm.euler_characteristic == 2
    assert qe.stats["irregular_valence"] == QuadMesh(V, Q).valence_histogram()
    corner_of = {int(n): i for i, n in enumerate(qe.vertex_node)}
    assert all(qm.valence[corner_of[v]] == 4 for v in lay.tjunctions)
    # The grid of every patch: n x m quads, as the integers say.
    np.testing.assert_array_equal(np.bincount(qe.quad_patch), sizes.patch_size.prod(axis=1))
    # Patch corner angles list the four corners of each patch, not its T-junctions.
    A = patch_corner_angles(emb)
    assert A.shape == (lay.num_patches, 4) and np.isfinite(A).all()
    # Carried to another embedding arc by arc along the sides, not by the patch grids alone.
    np.testing.assert_array_equal(same_sizes(sizes, lay).arc_size, sizes.arc_size)
    with pytest.raises(LayoutError, match="cannot be carried to a layout with T-junctions"):
        sizes_from_patch_grids(lay, sizes.patch_size)


def test_tjunctions_map_onto_their_grid_index(rounded_quads, rounded_mesh):
    """The extraction's harmonic map parametrizes a side with T-junctions arc by arc: each
    T-junction's copy in its bar patch lands on the integer point of its grid index, where by
    arc length as a whole (coarse integers from an edge length) it does not."""
    V, Q = rounded_quads
    ql = layout_from_motorcycle(V, Q)
    lay, emb = embed_cage(
        rounded_mesh, ql.Vc, ql.polygons, transform=True, tjunctions=ql.tjunctions
    )
    sizes = sizes_from_edge_length(lay, embedded_arc_lengths(emb), 0.08)
    ov = build_overlay(emb)
    system = PatchSystem.of_overlay(ov, lay.num_patches)
    turn = patch_turns(lay, system, ov)
    knots = tjunction_knots(lay, system, ov, side_arc_counts(sizes), turn)
    assert sum(len(r) for r, _ in knots.values()) == lay.num_tjunctions
    copies = []
    for node, p in lay.tjunctions.items():
        vertex = np.flatnonzero((ov.vkind == NODE) & (ov.vref == node))[0]
        copies.append(np.flatnonzero((system.copy_vertex == vertex) & (system.copy_patch == p))[0])
    off = []
    for k in (knots, None):
        uv = patch_grid_maps(system, ov, sizes.patch_size, turn, k)[0][copies]
        off.append(np.abs(uv - np.round(uv)).max(axis=1))
    assert off[0].max() < 1e-9 and off[1].max() > 0.05
    qe = extract_quads(emb, sizes)
    assert QuadMesh(qe.V, qe.Q).num_quads == sizes.num_quads


def test_chord_integers_are_consistent_across_tjunctions(rounded_quads):
    V, Q = rounded_quads
    ql = layout_from_motorcycle(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    chord, C = arc_chords(lay)
    A = chord_equations(lay, chord, C)
    assert len(A) > 0
    L = np.array([np.linalg.norm(np.diff(ql.Vc[a], axis=0), axis=1).sum() for a in lay.arcs])
    for h in (0.5 * L.min(), np.median(L), 3 * L.max()):
        cs = sizes_from_edge_length(lay, L, h)
        assert (A @ cs.sizes == 0).all() and (cs.sizes >= 1).all()
        for p, sides in enumerate(lay.patch_sides):
            n = [sum(cs.sizes[chord[a]] for a, _ in side) for side in sides]
            assert n[0] == n[2] == cs.patch_size[p, 0] and n[1] == n[3] == cs.patch_size[p, 1]
    target = sizes_for_quad_count(lay, L, 600)
    assert abs(target.num_quads - 600) < 0.15 * 600 and (A @ target.sizes == 0).all()


def eye(n: int) -> sp.csr_matrix:
    """The program's fitted quantities are the chord integers themselves."""
    return sp.identity(n, format="csr")


def test_integer_program_against_known_optima():
    # No equations: the rounding. One equation k0 + k1 = k2: (2, 3, 5) costs 0.6, the best.
    x = np.array([2.2, 2.9, 5.3, 0.4])
    np.testing.assert_array_equal(_solve(np.zeros((0, 4)), eye(4), x, np.ones(4)), [2, 3, 5, 1])
    A = np.array([[1, 1, -1, 0]])
    np.testing.assert_array_equal(_solve(A, eye(4), x, np.ones(4)), [2, 3, 5, 1])
    # Weights shift the repair: (2.2, 2.2, 5.0) rounds to (2, 2, 5), off by one; a heavy third
    # chord keeps its 5 and the first two share the change.
    x = np.array([2.2, 2.2, 5.0])
    k = _solve(A[:, :3], eye(3), x, np.array([1.0, 1.0, 100.0]))
    assert k[2] == 5 and sorted(k[:2]) == [2, 3]


def test_infeasible_integer_program_is_one_line():
    # k0 + k1 = k0 leaves k1 = 0: no integers >= 1.
    with pytest.raises(
        LayoutError, match=r"^no chord integers >= 1 give opposite sides .* infeasible$"
    ):
        _solve(np.array([[0, 1, 0]]), eye(3), np.array([2.0, 2.0, 3.0]), np.ones(3))


def test_inconsistent_explicit_integers_are_named(rounded_quads):
    V, Q = rounded_quads
    ql = layout_from_motorcycle(V, Q)
    lay = Layout(len(ql.Vc), ql.polygons, tjunctions=ql.tjunctions)
    chord, C = arc_chords(lay)
    with pytest.raises(
        LayoutError,
        match=r"^patch \d+: its opposite sides (0 and 2|1 and 3) carry \d+ and \d+ quads; they must",
    ):
        chord_sizes(lay, np.ones(C, np.int64))


def test_pinched_motorcycle_cell_is_refused():
    V, Q = quadriflow_quads("torus", 60, seed=1)
    assert motorcycle_graph(V, Q).counts["pinched_patches"] > 0
    with pytest.raises(LayoutError, match=r"motorcycle graph has \d+ pinched patch\(es\) \(first"):
        layout_from_motorcycle(V, Q, name="torus")


def test_cli_motorcycle_layout_to_quads(tmp_path, capsys, rounded_quads):
    V, Q = rounded_quads
    Vm, Fm = builtin("rounded_cube")
    write_mesh(tmp_path / "m.obj", Vm, Fm)
    write_obj(tmp_path / "q.obj", V, Q)
    args = ["layout", "--mesh", tmp_path / "m.obj", "--method", "from_quads"]
    args += ["--from-quads", tmp_path / "q.obj", "--motorcycle"]
    assert main([str(a) for a in [*args, "--out", tmp_path / "mc.json"]]) == 0
    out = capsys.readouterr().out
    assert "6 T-junctions (" in out and "wrote" in out
    Vc, polys, tj = read_cage_json(tmp_path / "mc.json")
    assert len(tj) == 6 and Layout(len(Vc), polys, tjunctions=tj).is_quad.all()
    code = main([str(a) for a in [*args, "--out", tmp_path / "mc.obj"]])
    err = capsys.readouterr().err
    assert code == 2 and "only a cage JSON holds; give --out a .json name" in err
    assert err.count("\n") == 1
    code = main(["layout", "--mesh", str(tmp_path / "m.obj"), "--method", "cube", "--motorcycle",
                 "--out", str(tmp_path / "c.json")])  # fmt: skip
    assert code == 2 and "--motorcycle applies to --method from_quads" in capsys.readouterr().err
    quads = ["quads", "--mesh", tmp_path / "m.obj", "--embedding", tmp_path / "mc.json"]
    quads += ["--out", tmp_path / "out.obj", "--sizes-from", tmp_path / "q.obj", "--quiet"]
    assert main([str(a) for a in quads]) == 0
    side = json.loads((tmp_path / "out.quads.json").read_text())
    assert side["quads"] == len(Q) and side["euler"] == 2
    # The quantized stage at the same integers, read back arc by arc from the sidecar.
    qq = [*quads[:5], "--out", tmp_path / "qq.obj", "--same-grids-as", tmp_path / "out.obj"]
    qq += ["--quantize", "--quantize-iterations", "2", "--quiet"]
    assert main([str(a) for a in qq]) == 0
    again = json.loads((tmp_path / "qq.quads.json").read_text())
    assert again["chords"]["side_counts"] == side["chords"]["side_counts"]
    assert again["quads"] == len(Q) and again["quantized_stage"]["iterations"] == 2


@pytest.mark.slow
def test_bunny_motorcycle_layout_optimizes_and_extracts():
    """A QuadriFlow mesh of the bunny at 2,000 quads (6k-face surface): its motorcycle layout
    (about 80 patches, 80 T-junctions) optimizes, and the optimized embedding's quads are a
    closed manifold pure-quad mesh with integers consistent across the T-junctions."""
    mesh = bunny_mesh(6000)
    V, Q = quadriflow_cage(mesh.V, mesh.F, 2000)
    ql = layout_from_motorcycle(V, Q)
    assert len(ql.tjunctions) > 40
    lay, emb = embed_cage(mesh, ql.Vc, ql.polygons, transform=False, tjunctions=ql.tjunctions)
    opt = Optimizer(emb, OptimizerConfig(iterations=40))
    e0 = opt.last.evaluation.energy
    opt.run(until_converged=False)
    assert opt.last.evaluation.energy < 0.95 * e0
    emb = opt.last.embedding
    assert emb.layout.tjunctions == lay.tjunctions
    L = embedded_arc_lengths(emb)
    for sizes in (
        sizes_from_quad_layout(emb.layout, ql, L),
        sizes_for_quad_count(emb.layout, L, 2000),
    ):
        chord, C = arc_chords(emb.layout)
        assert (chord_equations(emb.layout, chord, C) @ sizes.sizes == 0).all()
        qe = extract_quads(emb, sizes)
        qm = QuadMesh(qe.V, qe.Q)
        assert qm.num_quads == sizes.num_quads and qm.euler_characteristic == 2
    assert abs(sizes.num_quads - 2000) < 200
