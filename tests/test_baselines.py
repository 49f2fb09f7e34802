"""Baselines of the quad-meshing comparison: Laplacian smoothing of layout corners, chord integers
carried between embeddings of one layout, QuadriFlow at a given quad count."""

import numpy as np
import pytest

from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.embedding.resample import resample
from layoutopt.errors import EmbeddingError, LayoutError
from layoutopt.layout.init.procedural import cube_cage
from layoutopt.layout.layout import Layout
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.overlay.overlay import build_overlay
from layoutopt.quads.baselines import (
    corner_neighbours,
    laplacian_smoothed,
    laplacian_step,
    quadriflow_at_count,
    same_sizes,
    unsampled,
)
from layoutopt.quads.extract import extract_quads
from layoutopt.quads.sizes import chord_sizes, embedded_arc_lengths, sizes_for_quad_count
from layoutopt.surface import shapes


@pytest.fixture(scope="module")
def sphere():
    return TriMesh(*shapes.icosphere(3)).normalized()


def test_unsampled_arcs_are_shorter_geodesics_in_the_same_sleeves(sphere_cube):
    _, emb = sphere_cube
    u = unsampled(emb)
    assert emb.layout.num_samples > 0 and u.layout.num_samples == 0
    assert u.layout.num_arcs == emb.layout.num_arcs
    assert u.layout.num_patches == emb.layout.num_patches
    # Dropping a sample can only shorten the arc (the geodesic through the joined sleeve).
    L0, L1 = embedded_arc_lengths(emb), embedded_arc_lengths(u)
    assert (L1 <= L0 + 1e-12).all() and (L1 < L0 - 1e-6).any()
    assert build_overlay(u).is_valid
    assert unsampled(u) is u


def test_corner_graph_of_a_cube():
    Vc, polys = cube_cage(1)
    src, dst = corner_neighbours(Layout(len(Vc), polys))
    assert np.bincount(src).tolist() == [3] * 8
    # The cube's edges join corners differing in one coordinate.
    diff = np.abs(Vc[src] - Vc[dst]) > 1e-9
    assert (diff.sum(axis=1) == 1).all()


def test_step_is_the_tangent_part_of_the_move_to_the_neighbours_mean(sphere_cube):
    layout, emb = sphere_cube
    emb = unsampled(emb)
    lay, mesh = emb.layout, emb.mesh
    X = emb.node_positions()
    D = laplacian_step(emb, 0.3)
    src, dst = corner_neighbours(lay)
    for c in np.flatnonzero(lay.is_corner):
        target = X[dst[src == c]].mean(axis=0)
        d = 0.3 * (target - X[c])
        n = mesh.face_normals[emb.nodes.face[c]]
        frame = mesh.face_frames[emb.nodes.face[c]]
        np.testing.assert_allclose(D[c] @ frame[:2], d - (d @ n) * n, atol=1e-15)
    assert (D[~lay.is_corner] == 0).all()


def test_a_regular_cube_is_a_fixed_point(sphere):
    _, emb = embed_cage(sphere, *cube_cage(1, fit_to=sphere.V), transform=False)
    D = laplacian_step(emb, 0.5)
    assert np.abs(D).max() < 1e-12 * embedded_arc_lengths(emb).mean()
    sm = laplacian_smoothed(emb, rounds=3)
    moved = np.linalg.norm(sm.embedding.node_positions() - emb.node_positions(), axis=1)
    # a fixed point: smoothing sees it has converged after one round and stops
    assert sm.rounds == 1 and sm.stopped == "converged (no corner moved more than 1e-12)"
    assert moved.max() < 1e-10


def test_smoothing_moves_corners_towards_their_neighbours(sphere_cube):
    _, emb = sphere_cube
    emb = unsampled(emb)
    sm = laplacian_smoothed(emb, rounds=1, step=0.5)
    src, dst = corner_neighbours(emb.layout)

    def spread(e):
        # Distance of each corner from its neighbours' mean.
        X = e.node_positions()
        mean = np.zeros_like(X)
        np.add.at(mean, src, X[dst])
        c = np.unique(src)
        return np.linalg.norm(mean[c] / 3 - X[c], axis=1)

    assert sm.rounds == 1 and sm.stopped is None
    assert spread(sm.embedding).sum() < spread(emb).sum()
    assert sm.moved[0] == pytest.approx(np.linalg.norm(laplacian_step(emb, 0.5), axis=1).max())


def test_smoothing_stops_at_the_last_valid_embedding(sphere_cube):
    # Corner smoothing of a closed layout contracts it (the graph Laplacian's constant mode):
    # on the perturbed cube the arcs eventually cross; the result is the last valid round.
    _, emb = sphere_cube
    sm = laplacian_smoothed(emb, rounds=60)
    assert sm.rounds < 60
    assert sm.stopped is not None and sm.stopped.startswith(f"round {sm.rounds + 1}:")
    assert build_overlay(sm.embedding).is_valid
    assert len(sm.step) == len(sm.moved) == sm.rounds
    assert sm.report()["rounds"] == sm.rounds


@pytest.mark.parametrize(
    "kwargs, match", [({"rounds": -1}, "rounds"), ({"step": 0.0}, "step"), ({"step": 1.5}, "step")]
)
def test_smoothing_options_are_checked(sphere_cube, kwargs, match):
    with pytest.raises(EmbeddingError, match=match):
        laplacian_smoothed(sphere_cube[1], **kwargs)


def test_same_sizes_carry_grids_between_embeddings(sphere_cube):
    _, emb = sphere_cube
    other = resample(unsampled(emb), 0.05)  # another node and arc numbering
    s1 = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 300)
    s0 = same_sizes(s1, other.layout)
    np.testing.assert_array_equal(s0.patch_size, s1.patch_size)
    q1, q0 = extract_quads(emb, s1), extract_quads(other, s0)
    assert q0.num_quads == q1.num_quads == s1.num_quads
    assert QuadMesh(q0.V, q0.Q).valence_histogram() == QuadMesh(q1.V, q1.Q).valence_histogram()


def test_same_sizes_refuse_another_layout(sphere_cube, torus_grid):
    _, emb = sphere_cube
    s = chord_sizes(emb.layout, [2, 3, 4])
    with pytest.raises(LayoutError, match="not the same layout"):
        same_sizes(s, torus_grid[0])


def test_quadriflow_at_count_lands_within_tolerance():
    mesh = TriMesh(*shapes.builtin("rounded_cube"), name="rounded cube")
    V, Q, info = quadriflow_at_count(mesh, 400)
    assert info["within_tolerance"] and abs(len(Q) - 400) <= 0.05 * 400
    assert info["quads"] == len(Q) and len(info["runs"]) >= 1
    qm = QuadMesh(V, Q)
    assert qm.genus == 0


def test_quadriflow_at_count_with_sharp_follows_the_rims():
    # the peer of a crease-constrained run (issue 22): QuadriFlow's preserve-sharp flag puts
    # quad edges on the closed cylinder's two rims, which it cuts across without it
    from test_features import closed_cylinder

    from layoutopt.quads.features import feature_summary
    from layoutopt.surface.features import detect_features

    mesh = closed_cylinder(segments=32, rings=8)[0]
    curves = detect_features(mesh)
    cover = {}
    for sharp in (False, True):
        V, Q, info = quadriflow_at_count(mesh, 300, sharp=sharp)
        assert info["within_tolerance"]
        cover[sharp] = feature_summary(V, Q, mesh.V, curves)["feature_coverage"]
    assert cover[True] > 0.99 and cover[False] < 0.8
