"""Robustness of the repair (issue 23; paper Section 7.1 "Noise", Appendix C): corners on the
routing mesh's own vertices and edges, and randomly perturbed starts (rotated cages, corners moved
past their neighbours, vertex noise up to 2x the mean edge length), all routed into valid
embeddings with every floating-point warning an error."""

import warnings

import numpy as np
import pytest

from evaluation.repair_sweep import SHAPES, checked_start, perturbed_start
from layoutopt import TriMesh
from layoutopt.correspond.common import project_embedding
from layoutopt.embedding.embedding import Embedding, embed_cage
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.overlay.overlay import build_overlay
from layoutopt.start.initial import initial_embedding
from layoutopt.start.repair import routable_corners, route_arcs
from layoutopt.surface import shapes
from layoutopt.surface.points import NODE_MARGIN, SurfacePoints


@pytest.fixture(scope="module")
def sphere_cube() -> Embedding:
    mesh = TriMesh(*shapes.icosphere(3), name="sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    return embed_cage(mesh, Vc, polys, transform=False)[1]


def with_corners(emb: Embedding, bary: dict[int, list[float]]) -> Embedding:
    """``emb`` with the barycentrics of some corners replaced (same faces, samples, sleeves)."""
    B = emb.nodes.bary.copy()
    for c, b in bary.items():
        B[c] = b
    return Embedding(emb.mesh, emb.layout, SurfacePoints(emb.nodes.face.copy(), B), emb.sleeves)


@pytest.mark.parametrize(
    "bary",
    [
        # a mesh edge's midpoint (a vertex of the 1-to-4 routing mesh): zero-length routing edges
        {0: [0.5, 0.5, 0.0]},
        # a point of a mesh edge: paths would leave into the next face
        {0: [0.25, 0.75, 0.0]},
        # two corners on midpoints of edges of their faces
        {0: [0.5, 0.5, 0.0], 1: [0.0, 0.5, 0.5]},
        # a mesh vertex (an obstacle of the routing)
        {0: [1.0, 0.0, 0.0]},
        # on the inner edge of the subdivision (a routing edge inside the face)
        {0: [0.5, 0.25, 0.25]},
    ],
)
def test_corners_on_the_routing_mesh_are_routed_without_warnings(sphere_cube, bary):
    emb = with_corners(sphere_cube, bary)
    # The input's own geodesics (the guides' lengths) are the projection's business, not the
    # repair's: a corner on a mesh vertex makes the geodesic solver warn there.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        emb.paths  # noqa: B018
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        rep = route_arcs(emb).embedding()
        assert build_overlay(rep).is_valid
    corners = np.flatnonzero(emb.layout.is_corner)
    moved = rep.nodes[np.arange(len(corners))]
    assert np.array_equal(moved.face, emb.nodes.face[corners])
    assert moved.bary.min() >= NODE_MARGIN - 1e-15
    # only the corners on an edge or a vertex of their face moved, and by little
    for i, c in enumerate(corners):
        d = np.abs(moved.bary[i] - emb.nodes.bary[c]).max()
        assert (d > 0.0) == (emb.nodes.bary[c].min() < NODE_MARGIN) and d < 3 * NODE_MARGIN


def test_routable_corners_moves_only_corners_off_their_face():
    B = np.array([[0.2, 0.3, 0.5], [1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [NODE_MARGIN, 0.5, 0.5]])
    B[3] /= B[3].sum()
    pts = routable_corners(SurfacePoints(np.arange(4), B))
    assert np.array_equal(pts.face, np.arange(4))
    assert np.array_equal(pts.bary[0], B[0])  # bit for bit where nothing was wrong
    assert pts.bary.min() >= NODE_MARGIN - 1e-15
    np.testing.assert_allclose(pts.bary.sum(axis=1), 1.0, atol=1e-15)
    # pushed towards the centroid: the order of the coordinates stays
    for b, p in zip(B[1:3], pts.bary[1:3]):
        assert np.array_equal(np.argsort(b, kind="stable"), np.argsort(p, kind="stable"))


def test_routable_corners_separates_corners_on_one_point():
    B = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.2, 0.3, 0.5]])
    pts = routable_corners(SurfacePoints(np.array([4, 4, 4, 4]), B))
    assert np.array_equal(pts.face, [4, 4, 4, 4])
    assert np.array_equal(pts.bary[3], B[3])
    assert len(np.unique(pts.bary, axis=0)) == 4  # three corners on one point, now apart
    assert pts.bary.min() >= NODE_MARGIN - 1e-15
    np.testing.assert_allclose(pts.bary.sum(axis=1), 1.0, atol=1e-15)
    # apart by little: a few margins
    assert np.abs(pts.bary[:3] - pts.bary[0]).max() <= 3 * NODE_MARGIN


def test_two_corners_projected_onto_one_mesh_vertex_are_repaired(sphere_cube):
    # A projection far off (issue 23: a bent pair) sends two of A's corners to the closest point
    # of one mesh vertex of B; their routing vertices coincided and the routed arcs failed the
    # overlay ("degenerate arrangement").
    emb = sphere_cube
    mesh, P = emb.mesh, emb.node_positions()
    v = mesh.F[emb.nodes.face[0], 0]

    def onto_v(X):
        X = X.copy()
        for c in (0, 1):
            X[np.linalg.norm(X - P[c], axis=1) < 1e-12] = mesh.V[v]
        return X

    projected = project_embedding(emb, mesh, onto_v)
    same = projected.nodes[np.array([0, 1])]
    assert same.face[0] == same.face[1] and np.array_equal(same.bary[0], same.bary[1])
    with np.errstate(all="raise"):
        start = initial_embedding(mesh, projected)
    assert not start.projected_valid and start.repaired, start.note()
    assert build_overlay(start.embedding).is_valid


def perturbed_counts(per_shape: int, seed: int) -> tuple[int, int, list[str]]:
    total, failures = 0, []
    for k, shape in enumerate(SHAPES):
        rng = np.random.default_rng([seed, k])
        for i in range(per_shape):
            mesh, emb, _ = perturbed_start(shape, rng)
            projected, ok, why, _ = checked_start(mesh, emb)
            total += 1
            if not ok:
                failures.append(f"{shape.name} #{i}: {why}")
    return total, total - len(failures), failures


def test_perturbed_starts_become_valid_without_warnings():
    total, valid, failures = perturbed_counts(per_shape=2, seed=7)
    assert failures == [] and valid == total == 2 * len(SHAPES)


@pytest.mark.slow
def test_200_perturbed_starts_become_valid_without_warnings():
    total, valid, failures = perturbed_counts(per_shape=50, seed=0)
    assert failures == [] and valid == total == 200
