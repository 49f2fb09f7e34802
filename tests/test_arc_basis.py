"""Corners carry their arcs' samples: the change of variables of the optimizer (arc_basis)."""

import numpy as np
import pytest

from layoutopt.embedding.resample import resample
from layoutopt.energy.objective import Objective
from layoutopt.optimize.arc_basis import ArcBasis, frame_transport


@pytest.fixture(scope="module")
def dense_cube(sphere_cube):
    """The perturbed sphere cube with about six samples per arc."""
    return resample(sphere_cube[1], 0.05)


def random_frames(rng, k):
    """(k, 3, 3) right-handed orthonormal frames (rows x, y, n)."""
    Q, _ = np.linalg.qr(rng.normal(size=(k, 3, 3)))
    Q = np.swapaxes(Q, 1, 2)
    Q[np.linalg.det(Q) < 0, 1] *= -1
    return Q


def test_transport_maps_tangent_vectors_isometrically_onto_tangent_vectors():
    rng = np.random.default_rng(0)
    src, dst = random_frames(rng, 50), random_frames(rng, 50)
    T = frame_transport(src, dst)
    v = rng.normal(size=(50, 2))
    w = np.einsum("kab,kb->ka", T, v)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), np.linalg.norm(v, axis=1), rtol=1e-12)
    # The 3D vector it stands for is the source vector rotated about n x m by the angle between
    # the normals: check that rotation against Rodrigues' formula written out.
    n, m = src[:, 2], dst[:, 2]
    axis = np.cross(n, m)
    s = np.linalg.norm(axis, axis=1)
    axis /= s[:, None]
    c = np.einsum("ij,ij->i", n, m)
    x = np.einsum("ka,kai->ki", v, src[:, :2])
    rot = (
        x * c[:, None]
        + np.cross(axis, x) * s[:, None]
        + axis * np.einsum("ij,ij->i", axis, x)[:, None] * (1 - c)[:, None]
    )
    np.testing.assert_allclose(np.einsum("ka,kai->ki", w, dst[:, :2]), rot, atol=1e-12)


def test_transport_between_equal_frames_is_the_identity_and_inverts_backwards():
    rng = np.random.default_rng(1)
    F, G = random_frames(rng, 20), random_frames(rng, 20)
    np.testing.assert_allclose(
        frame_transport(F, F), np.broadcast_to(np.eye(2), (20, 2, 2)), atol=1e-12
    )
    back = np.einsum("kab,kbc->kac", frame_transport(G, F), frame_transport(F, G))
    np.testing.assert_allclose(back, np.broadcast_to(np.eye(2), (20, 2, 2)), atol=1e-12)


def test_transport_between_opposite_normals_is_a_half_turn():
    rng = np.random.default_rng(2)
    F = random_frames(rng, 5)
    G = F.copy()
    G[:, 1:] *= -1  # n -> -n, y -> -y: x stays, so the half turn about x maps F onto G
    np.testing.assert_allclose(
        frame_transport(F, G), np.broadcast_to(np.eye(2), (5, 2, 2)), atol=1e-12
    )


def test_transpose_is_the_adjoint_of_apply(dense_cube):
    B = ArcBasis.of(dense_cube)
    rng = np.random.default_rng(3)
    n = dense_cube.layout.num_nodes
    e, g = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    assert np.vdot(B.apply(e), g) == pytest.approx(np.vdot(e, B.transpose(g)), rel=1e-12)


def test_corners_move_alone_and_samples_follow_with_hat_weights(dense_cube):
    emb = dense_cube
    lay = emb.layout
    B = ArcBasis.of(emb)
    assert sorted(B.sample) == sorted(np.flatnonzero(~lay.is_corner))
    chain, segs = lay.arcs[0], lay.arc_segments[0]
    a = chain[0]
    e = np.zeros((lay.num_nodes, 2))
    e[a] = [1.0, 0.0]
    d = B.apply(e)
    # Only the corner itself and the samples of its arcs move.
    moved = np.flatnonzero(np.linalg.norm(d, axis=1) > 0)
    on_arcs = {int(v) for c in lay.arcs if a in (c[0], c[-1]) for v in c[1:-1]}
    assert set(moved) == on_arcs | {a}
    np.testing.assert_array_equal(d[a], e[a])
    # Along arc 0 the carried length falls off linearly with arc length to 0 at the far corner.
    cum = np.cumsum(emb.paths.lengths[segs])
    np.testing.assert_allclose(np.linalg.norm(d[chain[1:-1]], axis=1), 1 - cum[:-1] / cum[-1])


def test_gradient_in_the_new_variables_is_the_directional_derivative(dense_cube):
    """``B^T g`` is the gradient of ``e -> E(emb moved by B e)``: central differences agree."""
    emb = dense_cube
    obj = Objective(emb.mesh)
    g = obj.evaluate(emb).grad
    B = ArcBasis.of(emb)
    e = np.random.default_rng(4).normal(size=g.shape) * 1e-7
    plus = obj.evaluate(emb.moved(B.apply(e)), grad=False).energy
    minus = obj.evaluate(emb.moved(B.apply(-e)), grad=False).energy
    assert (plus - minus) / 2 == pytest.approx(np.vdot(B.transpose(g), e), rel=1e-4)


def test_apply_and_transpose_match_their_dense_formulas():
    rng = np.random.default_rng(7)
    n, k = 40, 25
    sample = rng.permutation(n)[:k]
    corner = rng.integers(0, n, (k, 2))
    B = ArcBasis(sample, corner, rng.normal(size=(k, 2, 2, 2)))
    e, g = rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    d = e.copy()
    for s in range(k):
        d[sample[s]] += B.T[s, 0] @ e[corner[s, 0]] + B.T[s, 1] @ e[corner[s, 1]]
    assert np.allclose(B.apply(e), d, rtol=1e-14, atol=1e-14)
    out = g.copy()
    for s in range(k):
        for j in range(2):
            out[corner[s, j]] += B.T[s, j].T @ g[sample[s]]
    assert np.allclose(B.transpose(g), out, rtol=1e-14, atol=1e-14)
