"""Surfaces with boundary (paper, Appendix B): boundary loops and points, open layouts, cages that
snap to the boundary, boundary arcs, moves along the boundary, the overlay, the gradient and the
optimizer on the built-in hemisphere and tube, and (slow) the open hand."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from gradient_checks import central_difference

from layoutopt.cli import main
from layoutopt.embedding.boundary import WALK_MARGIN
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.embedding.geodesic import T_EPS
from layoutopt.embedding.resample import resample
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.io import write_obj
from layoutopt.layout.cage import check_cage, project_cage, save_cage
from layoutopt.layout.init import (
    cube_cage,
    hemisphere_grid_cage,
    perturb_cage,
    tube_grid_cage,
)
from layoutopt.layout.init.quadriflow import capped
from layoutopt.layout.layout import Layout
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface import shapes
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh, load_mesh

HAND = Path("/work/shared/data/meshes/hand_open_lowres.obj")


@pytest.fixture(scope="module")
def hemi() -> TriMesh:
    return TriMesh(*shapes.hemisphere(8), name="hemisphere").normalized()


@pytest.fixture(scope="module")
def tube() -> TriMesh:
    """The built-in tube's geometry, unnormalized (cages in its own coordinates)."""
    return TriMesh(*shapes.tube(24, 8), name="tube")


@pytest.fixture(scope="module")
def hemi_emb(hemi):
    Vc, polys = hemisphere_grid_cage(3)
    return embed_cage(hemi, perturb_cage(Vc, polys, 0.1, seed=3), polys, transform=True)[1]


def arc_length_moved(bd, before, after):
    """Signed arc length from ``before`` to ``after`` (boundary points), in (-P/2, P/2]."""
    h0, s0 = bd.locate(before)
    h1, s1 = bd.locate(after)
    P = bd.perimeter[bd.loop[h0]]
    d = bd.arclength(h1, s1) - bd.arclength(h0, s0)
    return (d + P / 2) % P - P / 2


# ---------------------------------------------------------------------------- surface boundary
def test_boundary_loops_of_the_tube_are_two_regular_polygons(tube):
    bd = boundary_of(tube)
    assert bd.num_loops == 2 and len(bd) == 48
    assert (bd.end == bd.start[bd.next]).all() and (bd.prev[bd.next] == np.arange(48)).all()
    # both rings have the tube's full radius 1: regular 24-gons
    np.testing.assert_allclose(bd.perimeter, 48 * np.sin(np.pi / 24), rtol=1e-13)
    assert set(bd.start.tolist()) == set(np.flatnonzero(tube.is_boundary_vertex).tolist())
    # walked forward, the surface lies on the left: the face's third corner is on the left
    third = tube.F[bd.face, (bd.local + 2) % 3]
    left = np.cross(tube.V[bd.end] - tube.V[bd.start], tube.V[third] - tube.V[bd.start])
    assert (np.einsum("ij,ij->i", left, tube.face_normals[bd.face]) > 0).all()
    assert bd is boundary_of(tube)  # built once per mesh


def test_boundary_points_round_trip_and_walks(tube):
    bd = boundary_of(tube)
    rng = np.random.default_rng(0)
    h = rng.integers(0, len(bd), 20)
    s = rng.uniform(0.1, 0.9, 20)
    pts = bd.points(h, s)
    assert ((pts.bary == 0).sum(axis=1) == 1).all()
    h2, s2 = bd.locate(pts)
    assert (h2 == h).all() and np.array_equal(s2, s)
    np.testing.assert_allclose(pts.positions(tube), bd.positions(h, s), atol=1e-15)
    assert bd.distance(pts.positions(tube)).max() < 1e-15
    length = rng.uniform(-1.5, 1.5, 20)  # several boundary edges either way
    hw, sw, faces, offsets = bd.walk(h, s, length, WALK_MARGIN)
    P = bd.perimeter[bd.loop[h]]
    moved = (bd.arclength(hw, sw) - bd.arclength(h, s) - length + P / 2) % P - P / 2
    np.testing.assert_allclose(moved, 0.0, atol=1e-12)
    assert (bd.loop[hw] == bd.loop[h]).all()
    for i in range(20):
        walk = faces[offsets[i] : offsets[i + 1]]
        assert walk[0] == bd.face[h[i]] and walk[-1] == bd.face[hw[i]]
        assert all(tube.FF[f].tolist().count(g) == 1 for f, g in zip(walk[:-1], walk[1:]))
    hb, sb, _, _ = bd.walk(hw, sw, -length, WALK_MARGIN)
    np.testing.assert_allclose(bd.arclength(hb, sb), bd.arclength(h, s), atol=1e-12)


def test_boundary_path_passes_every_boundary_vertex_between_its_ends(tube):
    bd = boundary_of(tube)
    faces, edges, verts, length = bd.path(0, 0.25, 3, 0.5)
    assert verts.tolist() == sorted(verts.tolist(), key=lambda v: bd.start.tolist().index(v))
    assert sorted(set(verts.tolist())) == sorted(bd.end[[0, 1, 2]].tolist())
    assert (tube.E[edges] == verts[:, None]).any(axis=1).all()  # inner edges at the vertex
    np.testing.assert_allclose(
        length, bd.length[0] * 0.75 + bd.length[1:3].sum() + bd.length[3] * 0.5
    )
    assert faces[0] == bd.face[0] and faces[-1] == bd.face[3]


# ---------------------------------------------------------------------------- open layouts
def grid_disk(n=2):
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    polys = [
        [idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]]
        for i in range(n)
        for j in range(n)
    ]
    return (n + 1) ** 2, [[int(v) for v in p] for p in polys], [0, n, n * (n + 1), (n + 1) ** 2 - 1]


def test_open_layout_counts_rotation_and_round_trip():
    n, polys, corners = grid_disk(2)
    L = Layout(n, polys, corners, allow_boundary=True)
    assert (L.num_corners, L.num_arcs, L.num_patches) == (9, 12, 4)
    assert L.num_boundary_loops == 1 and L.genus == 0 and L.is_quad.all()
    assert sorted(L.boundary_loops[0].tolist()) == [0, 1, 2, 3, 5, 6, 7, 8]
    assert L.is_boundary_arc.sum() == 8 and not L.is_boundary_node[4]
    assert L.named_corners == corners
    sides = L.segment_sides()
    assert ((sides < 0).sum(axis=1) == L.is_boundary_segment).all()
    # a boundary corner's fan runs from its outgoing boundary segment to its incoming one
    for c in (1, 3, 5, 7):
        rot = L.rotation[c]
        first, last = L.segments[rot[0]], L.segments[rot[-1]]
        loop = L.boundary_loops[0].tolist()
        nxt, prv = loop[(loop.index(c) + 1) % 8], loop[loop.index(c) - 1]
        assert set(first.tolist()) == {c, nxt} and set(last.tolist()) == {c, prv}
    again = Layout.from_dict(json.loads(json.dumps(L.to_dict())))
    assert again.polygons == L.polygons and again.named_corners == corners
    # without the named corners the valence-2 boundary nodes are samples: triangles
    assert Layout(n, polys, allow_boundary=True).patch_corner_counts.tolist() == [3, 3, 3, 3]


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: Layout(*grid_disk(2)[:2]), "has a patch on one side only: the cage is not closed"),
        (
            lambda: Layout(7, [[0, 1, 2, 3], [0, 4, 5, 6]], allow_boundary=True),
            "node 0 is pinched: the layout boundary passes it twice",
        ),
        (
            lambda: Layout(*grid_disk(2)[:2], corners=[99], allow_boundary=True),
            "corner 99 is outside 0..8",
        ),
        (
            # node 8 of a cube cage with one sample per arc is a sample, inside the layout
            lambda: Layout(
                len(cube_cage(samples_per_arc=1)[0]), cube_cage(samples_per_arc=1)[1], [8]
            ),
            "node 8 is named a corner but has valence 2 away from the layout boundary",
        ),
        (
            # node 1 has valence 3 on the boundary: the boundary goes straight on, not a patch
            lambda: Layout(*grid_disk(2)[:2], grid_disk(2)[2], True, tjunctions={1: 0}),
            "T-junction node 1 lies on the layout boundary",
        ),
    ],
)
def test_open_layout_bad_input_messages(make, match):
    with pytest.raises(LayoutError, match=match) as info:
        make()
    assert "\n" not in str(info.value)


def test_layout_file_with_a_wrong_boundary_count_is_rejected():
    data = Layout(*grid_disk(2)[:2], grid_disk(2)[2], allow_boundary=True).to_dict()
    data["boundary_loops"] = 2
    with pytest.raises(LayoutError, match="layout has 1 boundary loops, its file says 2"):
        Layout.from_dict(data)


# ---------------------------------------------------------------------------- cages
def test_cage_snaps_its_boundary_onto_the_surface_boundary(hemi):
    Vc, polys = hemisphere_grid_cage(3)
    cage = project_cage(hemi, Vc, polys, transform=True)
    lay, nodes = cage.layout, cage.nodes
    bd = boundary_of(hemi)
    b = np.flatnonzero(lay.is_boundary_node)
    assert len(b) == 12 and lay.num_corners == 16 and lay.is_quad.all()
    h, s = bd.locate(nodes[b])
    assert (h >= 0).all() and bd.distance(nodes[b].positions(hemi)).max() < 1e-15
    assert (nodes.bary[np.flatnonzero(~lay.is_boundary_node)] > 0).all()
    # the cage loop goes once around the equator, in the surface loop's direction
    q = bd.arclength(h, s)[np.searchsorted(b, lay.boundary_loops[0])]
    assert np.mod(np.roll(q, -1) - q, bd.perimeter[0]).sum() == pytest.approx(bd.perimeter[0])
    stats = check_cage(Vc, polys, genus=0, boundary_loops=1)
    assert stats["boundary_loops"] == 1 and stats["corners"] == 16


def tube_cage(n=12):
    Vc, polys = tube_grid_cage(n, 2)
    top = np.flatnonzero(np.isclose(Vc[:, 2], 2.0))
    return Vc, polys, top


def test_cage_boundary_mismatches_get_one_line_errors(tube, hemi):
    Vc, polys = hemisphere_grid_cage(2)
    cases = [
        (tube, Vc * [1, 1, 2], polys, "tube: surface has 2 boundary loop\\(s\\), the layout 1")
    ]
    Vt, pt, top = tube_cage()
    far = Vt.copy()
    far[top, 2] = 1.4
    cases.append((tube, far, pt, "cage boundary loop 1 passes 0.6 from surface boundary loop 1"))
    low = Vt.copy()
    low[top, 2] = 0.1
    cases.append((tube, low, pt, "cage boundary loops 0 and 1 both follow surface boundary loop 0"))
    Vh, ph = hemisphere_grid_cage(3)
    loop = Layout(16, ph, [0, 3, 12, 15], allow_boundary=True).boundary_loops[0]
    swapped = Vh.copy()
    swapped[[loop[1], loop[3]]] = Vh[[loop[3], loop[1]]]
    cases.append((hemi, swapped, ph, "cage boundary loop 0 goes 3 times around surface boundary"))
    for mesh, V, P, match in cases:
        with pytest.raises(LayoutError, match=match) as info:
            project_cage(mesh, V, P, transform=False)
        assert "\n" not in str(info.value)
    with pytest.raises(LayoutError, match="cage has 1 boundary loop\\(s\\), the surface 2"):
        check_cage(Vc, polys, boundary_loops=2)


def test_boundary_arc_through_a_single_face_corner_is_rejected():
    # plane() splits its corner cells so that two corners are single faces with two boundary
    # edges: a boundary arc there would cross no inner edge
    mesh = TriMesh(*shapes.plane(4, 4), name="plane")
    Vc = np.array([[0.5, 0.0, 0.0], [1.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.5, 0.0]])
    _, emb = embed_cage(mesh, Vc, [[0, 1, 2, 3]], transform=False)
    with pytest.raises(EmbeddingError, match="whose only face has two boundary edges") as info:
        emb.paths  # noqa: B018
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------------- embedding
def test_boundary_arcs_follow_the_boundary_once(hemi_emb):
    emb, bd = hemi_emb, boundary_of(hemi_emb.mesh)
    lay = emb.layout
    lengths = emb.paths.lengths
    assert lengths[lay.is_boundary_segment].sum() == pytest.approx(bd.perimeter[0], rel=1e-12)
    h = emb.mesh.edge_lengths.max()
    for a in np.flatnonzero(lay.is_boundary_arc):
        X = emb.arc_polylines()[a]
        # nodes on the boundary exactly, crossings T_EPS along inner edges from its vertices
        assert bd.distance(X).max() < 2 * T_EPS * h
    assert (
        emb.paths.vertex[np.isin(emb.paths.segment, np.flatnonzero(lay.is_boundary_segment))] >= 0
    ).all()


def test_boundary_nodes_move_along_the_boundary(hemi_emb):
    emb, bd = hemi_emb, boundary_of(hemi_emb.mesh)
    b = emb.boundary_nodes
    T = emb.boundary_tangents()
    N = np.stack([-T[:, 1], T[:, 0]], axis=1)
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.05, 0.05, len(b))  # a few boundary edges (mean edge 0.05)
    d = np.zeros((emb.layout.num_nodes, 2))
    d[b] = a[:, None] * T[b] + rng.uniform(-1, 1, len(b))[:, None] * N[b]
    moved, carried = emb.moved_with_transport(d, T)
    np.testing.assert_allclose(arc_length_moved(bd, emb.nodes[b], moved.nodes[b]), a, atol=1e-12)
    assert bd.distance(moved.node_positions()[b]).max() < 1e-15
    # moments along the boundary stay along it: the tangent goes to the new tangent
    np.testing.assert_allclose(carried[b], moved.boundary_tangents()[b], atol=1e-12)


def test_open_embedding_json_round_trip_and_off_boundary_node(hemi_emb, tmp_path):
    emb = hemi_emb
    emb.save(tmp_path / "e.json")
    again = Embedding.load(tmp_path / "e.json", emb.mesh)
    assert np.array_equal(again.nodes.bary, emb.nodes.bary)
    assert again.layout.to_dict() == emb.layout.to_dict()
    np.testing.assert_array_equal(again.paths.lengths, emb.paths.lengths)
    data = json.loads((tmp_path / "e.json").read_text())
    i = int(emb.boundary_nodes[0])
    data["nodes"]["bary"][i] = [1 / 3, 1 / 3, 1 / 3]
    (tmp_path / "off.json").write_text(json.dumps(data))
    with pytest.raises(EmbeddingError, match=f"off.json: node {i} is on the layout boundary but "):
        Embedding.load(tmp_path / "off.json", emb.mesh)
    data["layout"] = Layout(8, cube_cage()[1]).to_dict()
    data["nodes"] = {"face": data["nodes"]["face"][:8], "bary": [[1 / 3] * 3] * 8}
    (tmp_path / "closed.json").write_text(json.dumps(data))
    with pytest.raises(LayoutError, match="layout has 0 boundary loop\\(s\\), the surface 1"):
        Embedding.load(tmp_path / "closed.json", emb.mesh)


# ---------------------------------------------------------------------------- overlay, energy
def test_overlay_cuts_along_the_boundary(hemi_emb):
    emb = hemi_emb
    ov = build_overlay(emb)
    assert ov.is_valid, ov.reason
    # every overlay boundary edge is an arc edge of a boundary segment; boundary nodes split edges
    F = ov.F
    he = np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)
    code = lambda x: x[:, 0] * len(ov.V) + x[:, 1]  # noqa: E731
    rim = he[~np.isin(code(he), code(he[:, ::-1]))]
    assert len(rim) == int(emb.mesh.is_boundary_edge.sum()) + len(emb.boundary_nodes)
    bseg = emb.layout.is_boundary_segment[ov.arc_edge_segment]
    assert set(map(tuple, np.sort(rim, 1))) == set(map(tuple, np.sort(ov.arc_edges[bseg], 1)))
    assert (ov.patch_of_face >= 0).all() and ov.stats["flipped_faces"] == 0


def test_a_boundary_node_overtaking_its_neighbour_is_invalid(hemi_emb):
    emb, bd = hemi_emb, boundary_of(hemi_emb.mesh)
    loop = emb.layout.boundary_loops[0]
    x, y = loop[0], loop[1]
    gap = arc_length_moved(bd, emb.nodes[[x]], emb.nodes[[y]])[0]
    d = np.zeros((emb.layout.num_nodes, 2))
    d[x] = (gap + 0.01) * emb.boundary_tangents()[x]
    ov = build_overlay(emb.moved(d))
    assert not ov.is_valid and re.match(
        r"arcs (cross|overlap): segments \d+ \(arc \d+\) and", ov.reason
    )
    assert "\n" not in ov.reason


def test_gradient_of_boundary_nodes_is_along_the_boundary_and_matches_differences(hemi_emb):
    emb = hemi_emb
    obj = Objective(emb.mesh, ObjectiveWeights(w_align=0.0))
    ev = obj.evaluate(emb)
    b, T = emb.boundary_nodes, emb.boundary_tangents()
    g = ev.grad[b]
    np.testing.assert_allclose(g - np.einsum("ij,ij->i", g, T[b])[:, None] * T[b], 0, atol=1e-12)
    for i in b[::2]:
        fd = central_difference(obj, emb, i, T[i], 1e-6)
        assert fd == pytest.approx(ev.grad[i] @ T[i], rel=1e-5, abs=1e-8)


def test_resampled_boundary_arcs_keep_their_samples_on_the_boundary(hemi_emb):
    emb = resample(hemi_emb, 0.05)
    lay, bd = emb.layout, boundary_of(emb.mesh)
    assert lay.num_corners == hemi_emb.layout.num_corners and lay.num_samples > 0
    samples = np.flatnonzero(lay.is_boundary_node & ~lay.is_corner)
    assert len(samples) > 0 and (bd.locate(emb.nodes[samples])[0] >= 0).all()
    assert build_overlay(emb).is_valid


# ---------------------------------------------------------------------------- optimization
def optimized_watching_the_boundary(emb, bd, iterations):
    """``iterations`` optimizer steps; the optimizer, its start energy and, per iteration, the
    largest distance of a boundary node from the boundary ``bd``."""
    opt = Optimizer(emb, OptimizerConfig(iterations=iterations))
    e0 = opt.last.evaluation.energy
    worst = []
    opt.run(
        callback=lambda rec: worst.append(
            bd.distance(
                opt.last.embedding.node_positions()[opt.last.embedding.boundary_nodes]
            ).max()
        ),
        until_converged=False,
    )
    return opt, e0, worst


@pytest.mark.parametrize("shape", ["hemisphere", "tube"])
def test_grid_layouts_optimize_with_their_boundary_nodes_on_the_boundary(shape):
    if shape == "hemisphere":
        mesh = TriMesh(*shapes.hemisphere(10)).normalized()
        Vc, polys = hemisphere_grid_cage(2)
    else:
        mesh = TriMesh(*shapes.tube(20, 10)).normalized()
        Vc, polys = tube_grid_cage(4, 2)
    _, emb = embed_cage(mesh, perturb_cage(Vc, polys, 0.2, seed=1), polys, transform=True)
    bd = boundary_of(mesh)
    opt, e0, worst = optimized_watching_the_boundary(emb, bd, 40)
    assert opt.last.evaluation.energy < 0.95 * e0
    assert max(worst) < 1e-12
    corners = np.flatnonzero(emb.layout.is_boundary_node)  # initial ids: corners come first
    moved = arc_length_moved(
        bd, emb.nodes[corners], opt.last.embedding.nodes[np.arange(len(corners))]
    )
    assert np.abs(moved).max() > 1e-3  # the boundary corners slid along the boundary


def test_capped_surface_is_closed_with_the_same_genus(tube):
    V, F = capped(tube)
    closed = TriMesh(V, F)
    assert closed.boundary_loops == 0 and closed.genus == 0
    np.testing.assert_array_equal(F[: tube.num_faces], tube.F)


def test_check_with_a_mismatched_cage_is_one_line_and_exit_2(tube, tmp_path, capsys):
    write_obj(tmp_path / "tube.obj", tube.V, tube.F)
    Vc, polys = hemisphere_grid_cage(2)
    save_cage(tmp_path / "cage.obj", Vc, polys)
    code = main(
        ["check", "--mesh", str(tmp_path / "tube.obj"), "--layout", str(tmp_path / "cage.obj")]
    )
    err = capsys.readouterr().err
    assert code == 2 and "surface has 2 boundary loop(s), the layout 1" in err
    assert err.count("\n") == 1


@pytest.mark.slow
@pytest.mark.skipif(not HAND.exists(), reason="the shared open hand mesh is not available")
def test_open_hand_quad_layout_optimizes_with_its_boundary_nodes_on_the_wrist():
    from layoutopt.layout.init import quadriflow_cage

    mesh = load_mesh(HAND)
    Vc, polys = quadriflow_cage(mesh.V, mesh.F, 400, seed=0, cap=True)
    layout, emb = embed_cage(mesh, Vc, polys, transform=False)
    assert layout.num_boundary_loops == 1 and layout.is_quad.all()
    bd = boundary_of(mesh)
    opt, e0, worst = optimized_watching_the_boundary(emb, bd, 60)
    assert opt.last.evaluation.energy < 0.95 * e0 and max(worst) < 1e-12


def test_a_node_running_into_the_boundary_is_a_rejected_candidate(hemi_emb):
    opt = Optimizer(hemi_emb, OptimizerConfig(iterations=1, resample_first=100, arc_basis=False))
    opt.schedule.step = 10.0  # every free node runs far: inner ones into the boundary
    rec = opt.step()
    assert any("ran into the surface boundary" in r for r in rec["rejections"])
    e = opt.last.embedding
    assert boundary_of(e.mesh).distance(e.node_positions()[e.boundary_nodes]).max() < 1e-12


def test_open_run_resumes_bit_for_bit(hemi_emb, tmp_path):
    cfg = OptimizerConfig(iterations=8, resample_first=3)
    opt = Optimizer(hemi_emb, cfg)
    opt.run(iterations=5, until_converged=False)
    opt.save_checkpoint(tmp_path)
    opt.run(until_converged=False)
    again = Optimizer.resume(tmp_path, hemi_emb.mesh, cfg)
    again.run(until_converged=False)
    assert again.last.embedding.layout.to_dict() == opt.last.embedding.layout.to_dict()
    assert np.array_equal(again.last.embedding.nodes.bary, opt.last.embedding.nodes.bary)
    assert [r["energy"] for r in again.history] == [r["energy"] for r in opt.history]


def test_pictures_draw_the_surface_boundary(hemi_emb, tmp_path):
    from PIL import Image

    from layoutopt.render import BOUNDARY_COLOR, render_embedding

    out = render_embedding(
        hemi_emb,
        tmp_path / "h.png",
        build_overlay(hemi_emb),
        window_size=(400, 200),  # two views, 200 x 200 each
    )
    rgb = np.asarray(Image.open(out).convert("RGB"), dtype=np.float64) / 255
    near = np.abs(rgb - np.array(BOUNDARY_COLOR)).max(axis=2) < 0.15
    assert near.sum() > 20  # the green rim is in the picture


def test_patch_sides_along_the_boundary_are_the_boundary_arcs(hemi_emb):
    import torch

    from layoutopt.energy.patch_system import PatchSystem

    emb, lay = hemi_emb, hemi_emb.layout
    ov = build_overlay(emb)
    system = PatchSystem(ov.F, ov.patch_of_face, ov.corner_mask, ov.num_vertices)
    hm = system.harmonic_map(torch.as_tensor(ov.V))
    arc_len = np.bincount(lay.segment_arc, emb.paths.lengths, lay.num_arcs)
    bd = boundary_of(emb.mesh)
    on_boundary = 0
    for p, sides in enumerate(lay.patch_sides):
        expected = sorted(sum(arc_len[a] for a, _ in side) for side in sides)
        lengths = hm.side_length[system.side_ptr[p] : system.side_ptr[p + 1]]
        np.testing.assert_allclose(sorted(lengths.tolist()), expected, rtol=1e-7)
        for chain in system.side_chains()[p]:
            d = bd.distance(ov.V[chain.ravel()])
            on_boundary += d.max() < 1e-15
    # every boundary arc is one patch side, made of overlay vertices on the surface boundary
    assert on_boundary == lay.is_boundary_arc.sum()


def test_quad_extraction_of_an_open_layout_stops_at_the_open_quad_mesh(hemi_emb):
    # the grids are extracted (boundary arcs included); quad meshes with boundary are refused
    from layoutopt.errors import MeshError
    from layoutopt.quads.extract import extract_quads
    from layoutopt.quads.sizes import embedded_arc_lengths, sizes_for_quad_count

    sizes = sizes_for_quad_count(hemi_emb.layout, embedded_arc_lengths(hemi_emb), 200)
    with pytest.raises(MeshError, match="has boundary: .* not supported yet") as info:
        extract_quads(hemi_emb, sizes)
    assert "\n" not in str(info.value)
