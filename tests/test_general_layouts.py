"""General layouts through the chain (paper, Appendix B): T-junction lists in layouts and files,
the geometric rule that marks them on an OBJ cage, resampling that keeps them; the exact
gradient on triangle, pentagon and T-junction layouts against finite differences; their
optimization; the one-line messages of each new kind of bad input."""

import json

import numpy as np
import pytest
from general_cases import cube, rotation, with_digon
from test_objective import check_gradient

from layoutopt import TriMesh
from layoutopt.cli import main
from layoutopt.embedding.embedding import Embedding, embed_cage, load_layout
from layoutopt.embedding.resample import collapse_samples, resample
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import read_cage_json, write_cage_json, write_mesh
from layoutopt.layout.cage import save_cage
from layoutopt.layout.init.procedural import (
    cut_corner,
    perturb_cage,
    split_into_triangles,
    split_with_tjunctions,
)
from layoutopt.layout.layout import Layout
from layoutopt.layout.tjunctions import STRAIGHT_ANGLE, mark_tjunctions, parse_tjunctions
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.shapes import icosphere, rounded_cube


@pytest.fixture(scope="module")
def rounded():
    return TriMesh(*rounded_cube(14), name="rounded cube").normalized()


@pytest.fixture(scope="module")
def sphere():
    return TriMesh(*icosphere(3), name="sphere").normalized()


@pytest.fixture(scope="module")
def t_cage(rounded):
    return split_with_tjunctions(*cube(rounded.V))


# ---------------------------------------------------------------------------- the model
def test_tjunction_layout_has_quad_patches_with_two_arc_sides(t_cage):
    Vc, polys, tj = t_cage
    lay = Layout(len(Vc), polys, tjunctions=tj)
    assert lay.num_tjunctions == 2 and lay.is_quad.all() and lay.num_arcs == 15
    for node, p in tj.items():
        assert lay.tjunction_patch[node] == p and lay.valence[node] == 3
        sides = lay.patch_sides[p]
        assert sorted(len(s) for s in sides) == [1, 1, 1, 2]
        two = next(s for s in sides if len(s) == 2)
        (a0, s0), (a1, s1) = two
        # The side runs through the T-junction: one arc ends where the next starts.
        assert lay.arcs[a0][-1 if s0 > 0 else 0] == node == lay.arcs[a1][0 if s1 > 0 else -1]
        assert node not in lay.patch_corners[p]
    # Every patch cycle starts at a corner of its patch; corners are where sides start.
    for p, (cyc, sides) in enumerate(zip(lay.patches, lay.patch_sides)):
        assert [arc for side in sides for arc in side] == cyc
        first = [lay.arcs[a][0 if s > 0 else -1] for a, s in (side[0] for side in sides)]
        assert first == lay.patch_corners[p].tolist()
    # Without the list the two bar patches are pentagons.
    assert sorted(Layout(len(Vc), polys).patch_corner_counts.tolist()) == [4] * 5 + [5, 5]
    back = Layout.from_dict(json.loads(json.dumps(lay.to_dict())))
    assert back.tjunctions == lay.tjunctions and back.polygons == lay.polygons
    assert "tjunctions" not in Layout(len(Vc), polys).to_dict()


def test_procedural_general_layouts(rounded):
    Vc, polys = cube(rounded.V)
    Vt, pt = split_into_triangles(Vc, polys)
    lay = Layout(len(Vt), pt)
    assert sorted(lay.patch_corner_counts) == [3, 3, 4, 4, 4, 4, 4] and lay.genus == 0
    Vt, pt = cut_corner(Vc, polys)
    lay = Layout(len(Vt), pt)
    assert sorted(lay.patch_corner_counts) == [3, 4, 4, 4, 5, 5, 5] and lay.num_corners == 10
    assert (lay.valence == 3).all()
    # The cut's new vertices lie on the corner's edges, a third of the way.
    new = Vt[len(Vc) - 1 :]
    assert np.allclose(np.linalg.norm(new - Vc[0], axis=1), np.linalg.norm(Vc[1] - Vc[0]) / 3)
    with pytest.raises(LayoutError, match="split_into_triangles: face 0 has 3 vertices, not 4"):
        split_into_triangles(*split_into_triangles(Vc, polys), face=0)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda tj: {**tj, 20: 0}, "T-junction node 20 is outside 0..9"),
        (lambda tj: {8: 9}, "T-junction node 8 names patch 9, outside 0..6"),
        (lambda tj: {8: 2}, "T-junction node 8 is not on the boundary of its patch 2"),
    ],
)
def test_bad_tjunction_lists_are_named(t_cage, change, message):
    Vc, polys, tj = t_cage
    with pytest.raises(LayoutError, match=message):
        Layout(len(Vc), polys, tjunctions=change(tj))


def test_tjunction_of_valence_other_than_three_is_refused(rounded):
    Vc, polys = cube(rounded.V, samples_per_arc=1)
    lay = Layout(len(Vc), polys)
    sample = int(np.flatnonzero(lay.valence == 2)[0])
    with pytest.raises(LayoutError, match=f"T-junction node {sample} has valence 2; a T-junction"):
        Layout(len(Vc), polys, tjunctions={sample: 0})
    Vt, pt = split_into_triangles(*cube(rounded.V))
    four = int(np.flatnonzero(Layout(len(Vt), pt).valence == 4)[0])
    with pytest.raises(LayoutError, match=f"T-junction node {four} has valence 4"):
        Layout(len(Vt), pt, tjunctions={four: 1})
    with pytest.raises(LayoutError, match="T-junction node 8 is listed twice"):
        Layout.from_dict({"num_nodes": len(Vc), "polygons": polys, "tjunctions": [[8, 0], [8, 1]]})


# ---------------------------------------------------------------------------- marking and files
def test_geometric_rule_finds_the_tjunctions(t_cage):
    Vc, polys, tj = t_cage
    assert mark_tjunctions(Vc, polys, "auto") == tj
    assert mark_tjunctions(Vc, polys, [9]) == {9: tj[9]}
    # A cube corner: every patch angle 90 degrees, none straight.
    with pytest.raises(LayoutError, match=r"node 0 is no T-junction: its patches' angles are 90"):
        mark_tjunctions(Vc, polys, [0])
    with pytest.raises(LayoutError, match=f"exactly one must be at least {STRAIGHT_ANGLE:g}"):
        mark_tjunctions(Vc, polys, [0])
    assert mark_tjunctions(*cube(Vc), "auto") == {}


def test_tjunction_option_values():
    assert parse_tjunctions(None) is None and parse_tjunctions("auto") == "auto"
    assert parse_tjunctions("3, 7,12") == [3, 7, 12]
    for bad in ("", "x", "1,-2", "auto,3"):
        with pytest.raises(LayoutError, match="--tjunctions: expected 'auto' or comma-separated"):
            parse_tjunctions(bad)


def test_cage_json_round_trip_and_errors(tmp_path, t_cage):
    Vc, polys, tj = t_cage
    path = tmp_path / "t.json"
    write_cage_json(path, Vc, polys, tj)
    V2, p2, tj2 = read_cage_json(path)
    assert np.array_equal(V2, Vc) and p2 == polys and tj2 == tj
    data = json.loads(path.read_text())
    for change, message in (
        (lambda d: {**d, "format": "x"}, "not a layoutopt-cage file"),
        (lambda d: {**d, "version": 7}, "unsupported cage version 7"),
        (lambda d: {**d, "polygons": [[0, 1, 99]]}, "references a vertex outside 0..9"),
        (lambda d: {**d, "tjunctions": [[8, 3], [8, 4]]}, "a T-junction node is listed twice"),
        (lambda d: {**d, "vertices": "none"}, "malformed cage"),
        (lambda d: {**d, "vertices": [[0.0, 0.0]] * 10}, "a cage needs finite \\(k, 3\\) vertices"),
    ):
        path.write_text(json.dumps(change(data)))
        with pytest.raises(LayoutError, match=message):
            read_cage_json(path)


def test_embedding_keeps_tjunctions_through_files_and_resampling(tmp_path, rounded, t_cage):
    Vc, polys, tj = t_cage
    write_cage_json(tmp_path / "t.json", Vc, polys, tj)
    lay, emb = load_layout(tmp_path / "t.json", rounded)
    assert lay.tjunctions == tj and build_overlay(emb).is_valid
    emb.save(tmp_path / "e.json")
    back = Embedding.load(tmp_path / "e.json", rounded)
    assert back.layout.tjunctions == tj
    P = emb.node_positions()
    fine = resample(emb, 0.05)
    assert fine.layout.num_nodes > emb.layout.num_nodes and fine.layout.num_tjunctions == 2
    Q = fine.node_positions()
    for v, p in fine.layout.tjunctions.items():
        # Corners keep their order and come first; a T-junction is one of them.
        assert np.array_equal(Q[v], P[v]) and p == tj[v]
        assert fine.layout.is_quad[p] and fine.layout.valence[v] == 3
    coarse, keep = collapse_samples(fine, 0.2)
    assert coarse.layout.num_nodes < fine.layout.num_nodes
    assert coarse.layout.tjunctions == {int(np.flatnonzero(keep == v)[0]): p for v, p in tj.items()}
    with pytest.raises(LayoutError, match="T-junctions are marked on OBJ cages"):
        load_layout(tmp_path / "t.json", rounded, tjunctions="auto")


def test_more_bad_tjunction_inputs_are_named(tmp_path, rounded, t_cage):
    Vc, polys, tj = t_cage
    data = Layout(len(Vc), polys, tjunctions=tj).to_dict()
    for bad in ([8, 3], [[8]], "8:3"):
        with pytest.raises(
            LayoutError, match=r"^layout tjunctions must be a list of \[node, patch\]"
        ):
            Layout.from_dict({**data, "tjunctions": bad})
    with pytest.raises(LayoutError, match="^T-junctions: expected 'auto' or a list of node ids"):
        mark_tjunctions(Vc, polys, "all")
    # a T-junction on a cage vertex no polygon uses (the cage is compacted before the layout)
    extra = np.vstack([Vc, Vc[:1] * 1.1])
    with pytest.raises(LayoutError, match=f"^T-junction node {len(Vc)} belongs to no patch$"):
        embed_cage(rounded, extra, polys, transform=False, tjunctions={**tj, len(Vc): 0})


def test_cli_marks_tjunctions_and_reports_them(tmp_path, capsys, t_cage, rounded):
    Vc, polys, tj = t_cage
    write_mesh(tmp_path / "m.obj", rounded.transform.invert(rounded.V), rounded.F)
    save_cage(tmp_path / "t.obj", rounded.transform.invert(Vc), polys)
    args = ["check", "--mesh", tmp_path / "m.obj", "--layout", tmp_path / "t.obj"]
    assert main([str(a) for a in [*args, "--tjunctions", "auto"]]) == 0
    out = capsys.readouterr().out
    assert "(7 quads), 2 T-junctions" in out and "initial embedding: usable" in out
    assert main([str(a) for a in args]) == 0
    assert "(5 quads), genus" in capsys.readouterr().out  # two pentagons without the list
    code = main([str(a) for a in [*args, "--tjunctions", "0"]])
    err = capsys.readouterr().err
    assert (
        code == 2
        and err.startswith("layoutopt: error: node 0 is no T-junction")
        and (err.count("\n") == 1)
    )


# ---------------------------------------------------------------------------- energy and runs
def start(mesh, kind: str):
    """A general layout embedded away from its optimum: the cube cage with a face split into
    two triangles, or split by an arc between two T-junctions, turned by 25 degrees on the
    rounded cube; with a corner cut off (three pentagons and a triangle), its corners moved
    by 0.3 of the mean arc chord on the sphere (turning a sphere's layout changes nothing)."""
    Vc, polys = cube(mesh.V)
    if kind == "pentagons":
        Vc, polys = cut_corner(Vc, polys)
        return embed_cage(mesh, perturb_cage(Vc, polys, 0.3, seed=2), polys, transform=False)
    tj = None
    if kind == "triangles":
        Vc, polys = split_into_triangles(Vc, polys)
    else:
        Vc, polys, tj = split_with_tjunctions(Vc, polys)
    return embed_cage(mesh, Vc @ rotation(25.0).T, polys, transform=False, tjunctions=tj)


@pytest.mark.parametrize("kind", ["triangles", "pentagons", "tjunctions"])
def test_gradient_matches_finite_differences(kind, rounded, sphere):
    mesh = sphere if kind == "pentagons" else rounded
    lay, emb = start(mesh, kind)
    emb = resample(emb, 0.15)  # samples on every arc: both kinds of node are checked
    counts = emb.layout.patch_corner_counts
    assert {"triangles": 3, "pentagons": 5, "tjunctions": 4}[kind] in counts
    nodes = np.random.default_rng(4).choice(emb.layout.num_nodes, 12, replace=False)
    corners = np.flatnonzero(emb.layout.is_corner)[:6]
    check_gradient(emb, ObjectiveWeights(w_corner=1.0), np.union1d(nodes, corners), 12)


@pytest.mark.parametrize("kind", ["triangles", "pentagons", "tjunctions"])
def test_general_layouts_optimize(kind, rounded, sphere):
    """The energy falls by 10% or more (measured: 16% for the triangles and the T-junctions,
    12% for the pentagons), no harmonic-map face is flipped at the end, and the layout keeps
    its patches and T-junctions through the resamplings."""
    mesh = sphere if kind == "pentagons" else rounded
    lay, emb = start(mesh, kind)
    opt = Optimizer(emb, OptimizerConfig(iterations=120, weights=ObjectiveWeights(w_align=0.0)))
    e0 = opt.last.evaluation.energy
    opt.run()
    accepted = [r["energy"] for r in opt.history if r["accepted"] and not r["resampled"]]
    assert opt.last.evaluation.energy < 0.9 * e0
    assert opt.last.evaluation.stats["flipped_faces"] == 0
    final = opt.last.embedding.layout
    assert np.array_equal(np.sort(final.patch_corner_counts), np.sort(lay.patch_corner_counts))
    assert final.num_tjunctions == lay.num_tjunctions
    assert len(accepted) > 50


def test_two_corner_patch_is_refused_in_one_line(rounded):
    Vc, polys = cube(rounded.V)
    a, b = polys[0][:2]
    Vd, pd = with_digon(Vc, polys, a, b)
    lay, emb = embed_cage(rounded, Vd, pd, transform=False)
    assert lay.patch_corner_counts[-1] == 2
    ev = Objective(rounded).evaluate(emb)
    assert not ev.valid
    assert ev.reason == (
        "patch 6 has 2 corners on its boundary; the distortion energy needs at least 3 (a convex "
        "polygon to map onto)"
    )
    with pytest.raises(EmbeddingError, match="initial embedding is invalid: patch 6 has 2 corners"):
        Optimizer(emb)


# ---------------------------------------------------------------------------- with a boundary
def test_open_layout_with_tjunctions_splits_half_turns_and_optimizes():
    """A 3 x 3 grid on the hemisphere with its middle patch split between two T-junctions:
    boundary nodes and T-junctions in one layout. The corner regularizer's targets follow from
    the layout alone (half a turn around a boundary node, a full one inside, less the bar
    patch's half turn at a T-junction); a short run lowers the energy and keeps both kinds."""
    import torch

    from layoutopt.energy.corners import corner_energy
    from layoutopt.layout.init.procedural import hemisphere_grid_cage
    from layoutopt.surface.boundary import boundary_of
    from layoutopt.surface.shapes import hemisphere

    mesh = TriMesh(*hemisphere(8), name="hemisphere").normalized()
    Vc, polys, tj = split_with_tjunctions(*hemisphere_grid_cage(3), face=4)
    lay, emb = embed_cage(mesh, Vc, polys, transform=True, tjunctions=tj)
    assert (lay.num_boundary_loops, lay.num_tjunctions, lay.num_patches) == (1, 2, 10)
    assert lay.is_quad.all() and not lay.is_boundary_node[list(tj)].any()
    ov = build_overlay(emb)
    E, st = corner_energy(
        torch.as_tensor(ov.V), ov.F, ov.patch_of_face, ov.corner_mask, 10, 0.0, ov.tjunction_patch
    )
    v, p, deg = st["corner_vertex"], st["corner_patch"], st["corner_angles"]
    node = ov.vref[v]
    turn = np.where(lay.is_boundary_node[node], 180.0, 360.0) - 180.0 * (
        lay.tjunction_patch[node] >= 0
    )
    target = turn / np.bincount(v)[v]
    assert set(np.round(target[lay.tjunction_patch[node] >= 0], 12)) == {90.0}
    assert {180.0, 90.0} <= set(np.round(target[lay.is_boundary_node[node]], 12))
    area = 0.5 * np.linalg.norm(
        np.cross(*(ov.V[ov.F[:, 1:]] - ov.V[ov.F[:, :1]]).transpose(1, 0, 2)), axis=1
    )
    a = np.bincount(ov.patch_of_face, area, 10)
    k = np.bincount(p, minlength=10)
    assert E.item() == pytest.approx(
        (a[p] / k[p] * ((deg - target) / target) ** 2).sum(), rel=1e-10
    )
    opt = Optimizer(emb, OptimizerConfig(iterations=30, weights=ObjectiveWeights(w_align=0.0)))
    e0 = opt.last.evaluation.energy
    opt.run()
    assert opt.last.evaluation.energy < e0 and opt.last.evaluation.stats["flipped_faces"] == 0
    out = opt.last.embedding
    assert out.layout.tjunctions == lay.tjunctions
    on = out.layout.is_boundary_node
    assert boundary_of(mesh).distance(out.node_positions()[on]).max() < 1e-12
