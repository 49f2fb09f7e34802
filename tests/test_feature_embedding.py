"""Embeddings that keep sharp features (issue 22, item 3): layout nodes on crease edges slide
along their feature curve, nodes at feature corners stay put, and the gradient is the derivative
of the energy with those constraints, on generated CAD-like shapes whose creases are known."""

import numpy as np
import pytest
from gradient_checks import central_difference, richardson
from quad_cases import cube_quads
from test_features import closed_cylinder, triangulated, voxel_quads

from layoutopt.embedding.embedding import embed_cage
from layoutopt.embedding.resample import resample
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.features import distance_to_segments
from layoutopt.quads.quality import quad_triangles
from layoutopt.start.creases import snap_to_creases, snapped_embedding
from layoutopt.surface.creases import attach_creases, creases_of
from layoutopt.surface.features import detect_features
from layoutopt.surface.mesh import TriMesh


def box_mesh() -> TriMesh:
    """The cube ``[0, 3]^3``, 3 x 3 quads a side split at their centroids, normalized."""
    V, Q = cube_quads(3)
    return TriMesh(*quad_triangles(V, Q)).normalized()


@pytest.fixture(scope="module")
def box_emb():
    """A 24-patch cube layout on the box, snapped: its 12 edge-midpoint corners lie on the
    box's edges, its 8 cube corners at the box's corners; then moved off the symmetric start
    (every free node a random step, crease nodes along their edges) so no path passes a mesh
    vertex by symmetry alone."""
    mesh = box_mesh()
    attach_creases(mesh, detect_features(mesh))
    _, emb = embed_cage(mesh, *cube_cage(k=2, fit_to=mesh.V), transform=False)
    snapped, ids, notice = snap_to_creases(emb, 1e-3)
    assert notice == "" and len(ids) == 12
    d = np.random.default_rng(0).normal(size=(emb.layout.num_nodes, 2)) * 0.01
    return snapped.moved(d)


def crease_distance(emb) -> np.ndarray:
    E = creases_of(emb.mesh).curves.edges
    V = emb.mesh.V
    return distance_to_segments(emb.node_positions()[emb.crease_nodes], V[E[:, 0]], V[E[:, 1]])


def test_crease_points_round_trip_and_walks_stop_at_corners():
    mesh = box_mesh()
    cg = attach_creases(mesh, detect_features(mesh))
    c = 0
    ids = cg.chain_edges[c]
    e, f = ids[:1], mesh.EF[ids[:1], 0]
    p = cg.points(e, np.array([0.3]), f)
    e2, t2 = cg.locate(p)
    assert e2[0] == e[0] and t2[0] == pytest.approx(0.3)
    other = cg.in_face(p, e, cg.other_face(e, f))
    np.testing.assert_allclose(other.positions(mesh), p.positions(mesh), atol=1e-15)
    # a long walk ends one margin short of the curve's end (a feature corner), on one side
    for sign in (1.0, -1.0):
        e3, t3, f3, walks = cg.walk(e, np.array([0.3]), f, np.array([sign * 10.0]), 1e-9)
        end = int(ids[-1] if (sign > 0) == bool(cg.forward[e[0]]) else ids[0])
        assert e3[0] in (end, ids[0], ids[-1])
        pos = cg.points(e3, t3, f3).positions(mesh)[0]
        corner = mesh.V[cg.corners]
        assert np.linalg.norm(corner - pos, axis=1).min() < 1e-9
        assert walks[0][0] == f[0] and walks[0][-1] == f3[0]
        for g, h in zip(walks[0][:-1], walks[0][1:]):
            assert len(np.intersect1d(mesh.FE[g], mesh.FE[h])) == 1  # adjacent faces


def test_walks_wrap_around_a_closed_rim():
    mesh, bottom, _ = closed_cylinder(segments=SEG, rings=RINGS)
    cg = attach_creases(mesh, detect_features(mesh))
    assert cg.closed.all() and cg.num_curves == 2
    c = 0
    ids = cg.chain_edges[c]
    e, f = ids[:1], mesh.EF[ids[:1], 0]
    p0 = cg.points(e, np.array([0.5]), f)
    step = cg.length[c] / 3
    x = p0
    for _ in range(3):  # three thirds of the loop come back to the start
        ex, tx = cg.locate(x)
        ex, tx, fx, _ = cg.walk(ex, tx, x.face, np.array([step]), 1e-9)
        x = cg.points(ex, tx, fx)
    np.testing.assert_allclose(x.positions(mesh), p0.positions(mesh), atol=1e-12)


def test_snapped_cube_layout_on_the_box_is_valid(box_emb):
    emb = box_emb
    assert len(emb.crease_nodes) == 12 and len(emb.pinned_nodes) == 8
    assert crease_distance(emb).max() < 1e-15
    ov = build_overlay(emb)
    assert ov.is_valid, ov.reason
    # some segments leave their crease node on the other side of its edge
    seg = emb.layout.segments
    assert (emb.paths.a.face != emb.nodes.face[seg[:, 0]]).any()


def test_nodes_kept_off_the_creases_stay_where_they_are():
    """What ``snap_to_creases`` does with the nodes of two arcs that would touch or cross once
    snapped: the others snap, those stay put (their face and barycentric coordinates)."""
    mesh = box_mesh()
    attach_creases(mesh, detect_features(mesh))
    _, emb = embed_cage(mesh, *cube_cage(k=2, fit_to=mesh.V), transform=False)
    _, ids = snapped_embedding(emb, 1e-3)
    keep = {int(ids[0]), int(ids[5])}
    out, ids2 = snapped_embedding(emb, 1e-3, keep)
    assert len(ids) == 12 and sorted(ids2.tolist()) == sorted(set(ids.tolist()) - keep)
    for i in keep:
        assert out.nodes.face[i] == emb.nodes.face[i]
        assert np.array_equal(out.nodes.bary[i], emb.nodes.bary[i])
    assert len(out.crease_nodes) == 10 and build_overlay(out).is_valid


def test_a_conflict_leaves_its_arcs_nodes_unsnapped_and_the_rest_snaps(monkeypatch):
    """The snap's rounds: the first overlay is made to refuse one segment (as on fandisk, where
    two snapped arcs passed one surface vertex); the snapped nodes of its arc stay off, the
    others snap, and the real overlay of the result is valid."""
    import layoutopt.start.creases as snap

    mesh = box_mesh()
    attach_creases(mesh, detect_features(mesh))
    _, emb = embed_cage(mesh, *cube_cage(k=2, fit_to=mesh.V), transform=False)
    _, ids = snapped_embedding(emb, 1e-3)
    lay = emb.layout
    s = int(np.flatnonzero(np.isin(lay.segments[:, 0], ids))[0])
    off = {int(x) for x in lay.arcs[lay.segment_arc[s]]} & set(ids.tolist())
    real, calls = snap.build_overlay, []

    def refuse_first(e):
        ov = real(e)
        calls.append(ov.is_valid)
        if len(calls) == 1:
            ov.is_valid, ov.reason = False, "arcs touch (made up)"
            ov.conflict_segments = np.array([s, s], np.int64)
        return ov

    monkeypatch.setattr(snap, "build_overlay", refuse_first)
    out, got, notice = snap_to_creases(emb, 1e-3)
    assert len(calls) == 2 and len(off) == 1
    assert sorted(got.tolist()) == sorted(set(ids.tolist()) - off)
    assert notice.startswith("1 of 12 node(s) near the feature curves left off them")
    assert "arcs touch (made up)" in notice
    assert build_overlay(out).is_valid


@pytest.mark.parametrize("weights", [ObjectiveWeights(w_align=0.0), ObjectiveWeights()])
def test_gradient_with_crease_nodes_is_along_the_curve_and_matches_differences(box_emb, weights):
    emb = box_emb
    obj = Objective(emb.mesh, weights)
    ev = obj.evaluate(emb)
    assert ev.valid, ev.reason
    T, on, pinned = emb.constraint_tangents()
    g = ev.grad
    np.testing.assert_allclose(
        g[on] - np.einsum("ij,ij->i", g[on], T[on])[:, None] * T[on], 0, atol=1e-12
    )
    assert np.abs(g[pinned]).max() == 0.0
    for i in emb.crease_nodes:
        fd = central_difference(obj, emb, i, T[i], 1e-6)
        assert fd == pytest.approx(g[i] @ T[i], rel=1e-5, abs=1e-7)


def test_optimizer_keeps_crease_nodes_on_their_curves_and_corners_in_place(box_emb):
    emb = box_emb
    opt = Optimizer(emb, OptimizerConfig(iterations=40))
    e0 = opt.last.evaluation.energy
    worst, counts, terms = [], [], []

    def watch(rec):
        e = opt.last.embedding
        worst.append(crease_distance(e).max())
        terms.append(rec["terms"]["dist"])
        counts.append(int(e.layout.is_corner[e.crease_nodes].sum()))  # samples join them

    opt.run(callback=watch, until_converged=False)
    last = opt.last.embedding
    # the box's edge arcs are feature arcs: held on the creases the patches stay near-isometric
    assert opt.last.evaluation.energy < 0.97 * e0
    assert terms[-1] < 1.01
    assert max(worst) < 1e-12 and set(counts) == {12}
    # corners keep their ids through resampling (corners come first)
    X0, X1 = emb.node_positions(), last.node_positions()
    np.testing.assert_array_equal(X1[emb.pinned_nodes], X0[emb.pinned_nodes])
    assert np.linalg.norm(X1[emb.crease_nodes] - X0[emb.crease_nodes], axis=1).max() > 1e-3


def test_without_creases_attached_the_box_embeds_as_before():
    mesh = box_mesh()  # a fresh mesh: nothing attached
    _, emb = embed_cage(mesh, *cube_cage(k=2, fit_to=mesh.V), transform=False)
    assert creases_of(mesh) is None and len(emb.crease_nodes) == 0
    same, ids, notice = snap_to_creases(emb, 1e-3)
    assert same is emb and len(ids) == 0 and notice == ""
    T, on, pinned = emb.constraint_tangents()
    assert not on.any() and not pinned.any()


# ---------------------------------------------------------------------- feature arcs


def feature_arc_distances(emb) -> tuple[float, float]:
    """Largest distance, over the diagonal, from the paths of the crease segments to the
    creases, and from the other segments of feature arcs (at pinned corners) to them."""
    cg = creases_of(emb.mesh)
    V, E = emb.mesh.V, cg.curves.edges
    diag = np.linalg.norm(V.max(0) - V.min(0))
    lay, on, other = emb.layout, [0.0], [0.0]
    for s in np.flatnonzero(emb.feature_arcs[lay.segment_arc]):
        P = emb.paths.path(int(s)).points3d()
        d = distance_to_segments(P, V[E[:, 0]], V[E[:, 1]]).max() / diag
        (on if emb.crease_segments[s] else other).append(d)
    return max(on), max(other)


def crease_coverage(emb, per_edge: int = 7) -> np.ndarray:
    """Distance, over the diagonal, from points along every crease edge to the nearest feature
    arc (its segments' polylines)."""
    cg = creases_of(emb.mesh)
    V, E = emb.mesh.V, cg.curves.edges
    diag = np.linalg.norm(V.max(0) - V.min(0))
    w = np.linspace(0.0, 1.0, per_edge)[:, None, None]
    X = ((1 - w) * V[E[:, 0]] + w * V[E[:, 1]]).reshape(-1, 3)
    lay = emb.layout
    A, B = [], []
    for s in np.flatnonzero(emb.feature_arcs[lay.segment_arc]):
        P = emb.paths.path(int(s)).points3d()
        A.append(P[:-1])
        B.append(P[1:])
    return distance_to_segments(X, np.concatenate(A), np.concatenate(B)) / diag


SEG, RINGS = 16, 3


def cylinder_emb():
    """A 6-patch layout on a cylinder with sharp rims: four nodes on each rim (snapped onto
    it), a patch on each cap, four on the side. The arcs between rim nodes are feature arcs;
    their geodesics would cut the rim's chord across a cap."""
    mesh, bottom, _ = closed_cylinder(segments=SEG, rings=RINGS)
    mesh = mesh.normalized()
    attach_creases(mesh, detect_features(mesh))
    V = mesh.V
    lo, hi = V[:, 2].min(), V[:, 2].max()
    c = V[bottom].mean(0)
    R = np.linalg.norm(V[bottom[0]] - c) * np.cos(np.pi / SEG)
    ang = (np.arange(4) + 0.3) * np.pi / 2
    ring = np.stack([np.cos(ang), np.sin(ang)], 1) * R + c[:2]
    Vc = np.vstack([np.c_[ring, np.full(4, lo)], np.c_[ring, np.full(4, hi)]])
    polys = [[3, 2, 1, 0], [4, 5, 6, 7]] + [
        [i, (i + 1) % 4, 4 + (i + 1) % 4, 4 + i] for i in range(4)
    ]
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    snapped, ids, notice = snap_to_creases(emb, 1e-2)
    assert notice == "" and len(ids) == 8
    return emb, snapped


@pytest.fixture(scope="module")
def box_sampled(box_emb):
    return resample(box_emb, 0.05)


def test_feature_arcs_of_the_box_follow_its_edges(box_sampled):
    emb = box_sampled
    assert emb.feature_arcs.sum() == 24  # two per box edge; the face arcs are geodesics
    # samples of feature arcs are crease nodes; segments between them run along the creases
    # every segment of a feature arc but the one at its pinned corner runs along the crease
    n_feature = int(emb.feature_arcs[emb.layout.segment_arc].sum())
    assert emb.crease_segments.sum() == n_feature - 24 > 0
    ov = build_overlay(emb)
    assert ov.is_valid, ov.reason
    on, stub = feature_arc_distances(emb)
    assert on < 1e-9 and stub < 1e-3


def test_a_sample_overtaking_its_neighbour_along_a_crease_is_invalid(box_sampled):
    emb = box_sampled
    arc = emb.layout.arcs[int(np.flatnonzero(emb.feature_arcs)[0])]
    i, j = int(arc[1]), int(arc[2])
    T, _, _ = emb.constraint_tangents()
    X = emb.node_positions()
    toward = np.sign((X[j] - X[i]) @ (emb.mesh.face_frames[emb.nodes.face[i], :2].T @ T[i]))
    for k, valid in ((0.5, True), (1.5, False)):
        d = np.zeros((emb.layout.num_nodes, 2))
        d[i] = toward * k * np.linalg.norm(X[j] - X[i]) * T[i]
        ov = build_overlay(emb.moved(d))
        assert ov.is_valid == valid, ov.reason
        assert valid or "arcs cross" in ov.reason


def test_rim_arcs_of_the_cylinder_follow_the_rims_not_their_chords():
    geo, emb = cylinder_emb()
    assert emb.feature_arcs.sum() == 8  # the rim arcs; the four side arcs join the rims
    assert emb.crease_segments.sum() == 8
    rim = emb.crease_segments
    # the geodesics cut across the caps; the feature arcs are longer: the rim's polyline
    assert (emb.paths.lengths[rim] > geo.paths.lengths[rim] * 1.05).all()
    assert build_overlay(emb).is_valid
    assert feature_arc_distances(emb)[0] < 1e-9
    assert crease_coverage(emb).max() < 1e-9


def check_crease_gradient(emb, weights) -> list[float]:
    """Relative errors of the gradient along the curve against central differences
    (Richardson-extrapolated from h = 1e-6 and h / 2, as in test_objective), at corner nodes on
    the creases (they move the feature arcs' ends) and samples of feature arcs (on a rim these do
    not change the arc: the derivative is 0 both ways)."""
    obj = Objective(emb.mesh, weights)
    ev = obj.evaluate(emb)
    assert ev.valid, ev.reason
    T, _, _ = emb.constraint_tangents()
    g = ev.grad

    ids = emb.crease_nodes
    corners = ids[emb.layout.is_corner[ids]]
    errs = []
    for i in np.concatenate([corners[:8], ids[~emb.layout.is_corner[ids]][:6]]):
        fd = richardson(lambda h, i=i: central_difference(obj, emb, i, T[i], h), 1e-6)
        errs.append(abs(fd - g[i] @ T[i]) / max(abs(fd), 1e-3))
    return errs


def test_gradient_with_feature_arcs_matches_differences_on_the_box(box_sampled):
    assert box_sampled.crease_segments.any()
    errs = check_crease_gradient(box_sampled, ObjectiveWeights())
    assert max(errs) < 1e-4, errs


def test_gradient_with_rim_arcs_matches_differences():
    """Off the symmetric start: there 40 cap faces map exactly conformally (s_max = s_min to
    2e-16), where the isometric term ``1 / s_min^2 + s_max^2`` has a kink and no difference
    quotient can match a gradient; a small random move breaks the symmetry."""
    emb = cylinder_emb()[1]
    emb = emb.moved(np.random.default_rng(0).normal(size=(emb.layout.num_nodes, 2)) * 0.01)
    for e in (emb, resample(emb, 0.1)):
        assert e.crease_segments.any() and len(e.crease_nodes) >= 8
        errs = check_crease_gradient(e, ObjectiveWeights())
        assert max(errs) < 1e-5, errs


@pytest.mark.parametrize("which", ["box", "cylinder"])
def test_optimizer_keeps_feature_arcs_on_the_creases(box_emb, which):
    emb = box_emb if which == "box" else cylinder_emb()[1]
    opt = Optimizer(emb, OptimizerConfig(iterations=30))
    e0 = opt.last.evaluation.energy
    seen = []

    def watch(rec):
        seen.append(feature_arc_distances(opt.last.embedding))

    opt.run(callback=watch, until_converged=False)
    last = opt.last.embedding
    assert opt.last.evaluation.energy < e0
    assert max(s[0] for s in seen) < 1e-9
    assert last.crease_segments.sum() > last.feature_arcs.sum()  # resampled onto the creases
    cover = crease_coverage(last)
    if which == "cylinder":
        assert cover.max() < 1e-9
    else:  # the box's corner nodes sit NODE_MARGIN inside a face, off the three edges
        assert np.median(cover) < 1e-9 and cover.max() < 1e-2


def l_prism_emb():
    """The L-shaped prism (an L of side 2 and height 1, cells of 1/2) with a 14-patch layout: its
    bottom and top L each three squares, eight side walls. Its twelve corners sit at the feature
    corners (pinned), the two extra outline points per level on the creases; the vertical arc at
    the reflex edge runs along a concave crease."""
    cells = np.zeros((2, 2, 1), bool)
    cells[0, 0] = cells[1, 0] = cells[0, 1] = True
    V, Q = voxel_quads(np.repeat(np.repeat(np.repeat(cells, 2, 0), 2, 1), 2, 2))
    mesh = triangulated(V / 2.0, Q).normalized()
    attach_creases(mesh, detect_features(mesh))
    outline = np.array([(0, 0), (0.9, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2), (0, 1.1)])
    Vc = mesh.transform.apply(np.vstack([np.c_[outline, np.zeros(8)], np.c_[outline, np.ones(8)]]))
    squares = ([0, 1, 4, 7], [1, 2, 3, 4], [7, 4, 5, 6])
    polys = [q[::-1] for q in squares] + [[i + 8 for i in q] for q in squares]
    polys += [[i, (i + 1) % 8, 8 + (i + 1) % 8, 8 + i] for i in range(8)]
    _, emb = embed_cage(mesh, Vc, polys, transform=False)
    snapped, ids, notice = snap_to_creases(emb, 2e-3)
    assert notice == "" and len(ids) == 4
    return snapped


def test_l_prism_keeps_its_edges_under_optimization():
    emb = l_prism_emb()
    # every arc along an edge of the prism: all but the four inner ones of the Ls and the two
    # side arcs on flat walls; the arcs between two corners are feature arcs by their curve
    assert len(emb.pinned_nodes) == 12 and emb.feature_arcs.sum() == 22
    assert build_overlay(emb).is_valid
    opt = Optimizer(emb, OptimizerConfig(iterations=20))
    e0 = opt.last.evaluation.energy
    seen = []

    def watch(rec):
        e = opt.last.embedding
        seen.append((feature_arc_distances(e)[0], crease_distance(e).max()))

    opt.run(callback=watch, until_converged=False)
    last = opt.last.embedding
    assert opt.last.evaluation.energy < e0
    assert max(s[0] for s in seen) < 1e-9 and max(s[1] for s in seen) < 1e-12
    assert last.feature_arcs.sum() == 22 and last.crease_segments.sum() > 0
    cover = crease_coverage(last)
    assert np.median(cover) < 1e-9 and cover.max() < 1e-3  # off only beside the corner nodes
    errs = check_crease_gradient(last, ObjectiveWeights())
    assert max(errs) < 1e-4, errs


# ---------------------------------------------------------------------- the CLI switch


@pytest.mark.parametrize("flag", [False, True])
def test_optimize_cli_crease_constraints_are_on_by_default(tmp_path, capsys, flag):
    """``layoutopt optimize`` keeps the box's edge arcs on its edges and says what it snapped;
    with ``--no-features`` nothing is snapped and the run is the plain one."""
    from layoutopt.cli import main
    from layoutopt.embedding.embedding import Embedding
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage
    from layoutopt.surface.mesh import load_mesh

    V, Q = cube_quads(3)
    write_mesh(tmp_path / "box.obj", *quad_triangles(V, Q))
    mesh = load_mesh(tmp_path / "box.obj")
    Vc, polys = cube_cage(k=2, fit_to=V)
    save_cage(tmp_path / "cage.obj", Vc, polys)
    out = tmp_path / "out"
    args = ["optimize", "--mesh", str(tmp_path / "box.obj"), "--layout", str(tmp_path / "cage.obj")]
    args += ["--out", str(out), "--iterations", "12", "--no-pictures", "--quiet"]
    assert main(args + ([] if flag else ["--no-features"])) == 0
    attach_creases(mesh, detect_features(mesh))
    emb = Embedding.load(out / "optimized.json", mesh)
    said = capsys.readouterr().err
    if not flag:
        assert len(emb.crease_nodes) == 0 and not emb.feature_arcs.any()
        assert "crease" not in said
        return
    assert (
        "crease constraints: 12 curve(s) of 36 crease edges; 12 node(s) snapped, 12 on a crease, "
        "8 at a feature corner; 24 of 48 arcs follow a crease"
    ) in said
    assert emb.feature_arcs.sum() == 24 and len(emb.pinned_nodes) == 8
    assert build_overlay(emb).is_valid
    assert feature_arc_distances(emb)[0] < 1e-9
    assert crease_distance(emb).max() < 1e-12


def test_a_crease_constrained_result_reads_back_in_every_command(tmp_path, capsys):
    """The embedding file carries its constraint curves: a fresh mesh (nothing attached) reads
    it with its crease nodes and feature arcs, and ``check`` and ``quads`` take it as it is
    (before, their plain loader refused it: "sleeve ... does not start and end at its points'
    faces"). A file without crease constraints carries none; a damaged entry is one line."""
    import json

    from layoutopt.cli import main
    from layoutopt.embedding.embedding import Embedding
    from layoutopt.errors import EmbeddingError
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage
    from layoutopt.surface.mesh import load_mesh

    V, Q = cube_quads(3)
    write_mesh(tmp_path / "box.obj", *quad_triangles(V, Q))
    save_cage(tmp_path / "cage.obj", *cube_cage(k=2, fit_to=V))
    common = ["--mesh", str(tmp_path / "box.obj")]
    for name, extra in (("plain", ["--no-features"]), ("creased", [])):
        args = ["optimize", *common, "--layout", str(tmp_path / "cage.obj"), "--out"]
        args += [str(tmp_path / name), "--iterations", "6", "--no-pictures", "--quiet", *extra]
        assert main(args) == 0
    assert "creases" not in json.loads((tmp_path / "plain" / "optimized.json").read_text())
    result = tmp_path / "creased" / "optimized.json"
    emb = Embedding.load(result, load_mesh(tmp_path / "box.obj"))
    assert emb.feature_arcs.sum() == 24 and len(emb.pinned_nodes) == 8
    assert crease_distance(emb).max() < 1e-12
    assert main(["check", *common, "--layout", str(result)]) == 0
    quads = ["quads", *common, "--embedding", str(result), "--out", str(tmp_path / "q.obj")]
    assert main([*quads, "--quads", "200", "--quiet"]) == 0
    # the feature arcs are grid lines: the quads' edges follow every crease, none straddles one
    assert "creases: 100.0% of their length on quad edges, 0 quad(s) straddling one" in (
        capsys.readouterr().out
    )
    data = json.loads(result.read_text())
    data["creases"]["chains"][0] = [0, int(len(V) - 1)]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(
        EmbeddingError, match="^.*bad.json: malformed embedding .*not a feature edge"
    ):
        Embedding.load(tmp_path / "bad.json", load_mesh(tmp_path / "box.obj"))


def test_crease_constrained_runs_resume_only_as_such(tmp_path, capsys):
    from layoutopt.cli import main
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage

    V, Q = cube_quads(3)
    write_mesh(tmp_path / "box.obj", *quad_triangles(V, Q))
    save_cage(tmp_path / "cage.obj", *cube_cage(k=2, fit_to=V))
    base = ["optimize", "--mesh", str(tmp_path / "box.obj"), "--layout", str(tmp_path / "cage.obj")]
    base += ["--out", str(tmp_path / "out"), "--no-pictures", "--quiet"]
    assert main(base + ["--iterations", "6"]) == 0
    assert main(base + ["--iterations", "9", "--resume"]) == 0
    capsys.readouterr()
    assert main(base + ["--iterations", "12", "--no-features", "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "creases" in err and len(err.splitlines()) == 1


def test_crease_constraints_hold_on_every_level_of_a_coarse_to_fine_run(tmp_path, capsys):
    """A finer box (12 x 12 quads a side, 3,456 faces) optimized on a 1,000-face level first:
    the level keeps the box's edges, the moved nodes snap onto them, and the result on the input
    mesh has the 24 edge arcs on the creases, its crease nodes on them to 1e-12."""
    import json

    from layoutopt.cli import main
    from layoutopt.embedding.embedding import Embedding
    from layoutopt.io import write_mesh
    from layoutopt.layout.cage import save_cage
    from layoutopt.surface.mesh import load_mesh

    V, Q = cube_quads(12)
    write_mesh(tmp_path / "box.obj", *quad_triangles(V, Q))
    save_cage(tmp_path / "cage.obj", *cube_cage(k=2, fit_to=V))
    out = tmp_path / "out"
    args = ["optimize", "--mesh", str(tmp_path / "box.obj"), "--layout", str(tmp_path / "cage.obj")]
    args += ["--out", str(out), "--no-pictures", "--quiet"]
    assert (
        main(args + ["--coarse-faces", "1000", "--iterations", "8", "--refine-iterations", "4"])
        == 0
    )
    mesh = load_mesh(tmp_path / "box.obj")
    attach_creases(mesh, detect_features(mesh))
    emb = Embedding.load(out / "optimized.json", mesh)
    assert emb.feature_arcs.sum() == 24 and len(emb.pinned_nodes) == 8
    assert crease_distance(emb).max() < 1e-12 and build_overlay(emb).is_valid
    records = json.loads((out / "history.json").read_text())["records"]
    levels = {rec["level"] for rec in records}
    assert levels == {0, 1}
