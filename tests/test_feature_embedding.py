"""Embeddings that keep sharp features (issue 22, item 3): layout nodes on crease edges slide
along their feature curve, nodes at feature corners stay put, and the gradient is the derivative
of the energy with those constraints, on generated CAD-like shapes whose creases are known."""

import numpy as np
import pytest
from quad_cases import cube_quads
from test_features import closed_cylinder

from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.features import distance_to_segments
from layoutopt.quads.quality import quad_triangles
from layoutopt.start.creases import snap_to_creases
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
    mesh, bottom, _ = closed_cylinder(segments=16, rings=3)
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
    h = 1e-6
    for i in emb.crease_nodes:
        d = np.zeros((emb.layout.num_nodes, 2))
        d[i] = h * T[i]
        fd = (
            obj.evaluate(emb.moved(d), grad=False).energy
            - obj.evaluate(emb.moved(-d), grad=False).energy
        ) / (2 * h)
        assert fd == pytest.approx(g[i] @ T[i], rel=1e-5, abs=1e-7)


def test_optimizer_keeps_crease_nodes_on_their_curves_and_corners_in_place(box_emb):
    emb = box_emb
    opt = Optimizer(emb, OptimizerConfig(iterations=40))
    e0 = opt.last.evaluation.energy
    worst, counts = [], []

    def watch(rec):
        e = opt.last.embedding
        worst.append(crease_distance(e).max())
        counts.append(len(e.crease_nodes))

    opt.run(callback=watch, until_converged=False)
    last = opt.last.embedding
    assert opt.last.evaluation.energy < 0.9 * e0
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
