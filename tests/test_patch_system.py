"""Per-face kernels against finite differences and numpy references, the pinch check of
PatchSystem, SparsePattern's given column order, and the reuse of patch systems."""

import numpy as np
import pytest
import torch

from layoutopt.embedding.resample import resample
from layoutopt.energy.distortion import face_distortion
from layoutopt.energy.geometry import DEGENERATE_TOL, face_geometry
from layoutopt.energy.objective import Objective
from layoutopt.energy.patch_cache import PatchSystemCache
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.energy.sparse_solver import SparsePattern
from layoutopt.errors import EmbeddingError
from layoutopt.surface.shapes import plane


def random_faces(rng, m=40):
    """Random triangles in 3D and random uv for their corners; a third of the maps flipped."""
    P = rng.normal(size=(m, 3, 3))
    Q = rng.normal(size=(m, 3, 2))
    return P, Q


def central_difference(f, x, h=1e-6):
    """Gradient of the scalar ``f`` at the array ``x`` by central differences."""
    g = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g


def test_face_geometry_values_match_numpy():
    rng = np.random.default_rng(0)
    P, _ = random_faces(rng)
    g = face_geometry(torch.tensor(P.reshape(-1, 3)), np.arange(3 * len(P)).reshape(-1, 3))
    a = np.roll(P, -1, axis=1) - P
    b = np.roll(P, 1, axis=1) - P
    A2 = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    np.testing.assert_allclose(g.double_area.numpy(), A2, rtol=1e-14)
    np.testing.assert_allclose(g.dots.numpy(), (a * b).sum(-1), rtol=1e-13)
    np.testing.assert_allclose(g.cot.numpy(), (a * b).sum(-1) / A2[:, None], rtol=1e-13)
    assert not g.degenerate.any()


def geometry_value(P: np.ndarray, w: tuple) -> float:
    """``sum(wA A2) + sum(wd dots) + sum(wc cot)`` of face_geometry, for gradient checks."""
    g = face_geometry(torch.tensor(P.reshape(-1, 3)), np.arange(3 * len(P)).reshape(-1, 3))
    return float(
        (g.double_area * torch.tensor(w[0])).sum()
        + (g.dots * torch.tensor(w[1])).sum()
        + (g.cot * torch.tensor(w[2])).sum()
    )


def geometry_gradient(P: np.ndarray, w: tuple) -> np.ndarray:
    """The kernels' gradient of :func:`geometry_value` w.r.t. ``P``."""
    X = torch.tensor(P.reshape(-1, 3), requires_grad=True)
    g = face_geometry(X, np.arange(3 * len(P)).reshape(-1, 3))
    (
        (g.double_area * torch.tensor(w[0])).sum()
        + (g.dots * torch.tensor(w[1])).sum()
        + (g.cot * torch.tensor(w[2])).sum()
    ).backward()
    return X.grad.numpy().reshape(P.shape)


def test_face_geometry_gradient_matches_central_differences():
    rng = np.random.default_rng(1)
    P, _ = random_faces(rng, 6)
    w = (rng.normal(size=6), rng.normal(size=(6, 3)), rng.normal(size=(6, 3)))
    fd = central_difference(lambda x: geometry_value(x, w), P)
    np.testing.assert_allclose(geometry_gradient(P, w), fd, rtol=1e-6, atol=1e-8)


def test_floored_double_area_follows_the_longest_edge():
    """Corner 2 within 1e-14 of the segment 0-1: the double area is DEGENERATE_TOL times the
    squared longest edge (0-1 here), so its gradient is DEGENERATE_TOL * 2 (P1 - P0) at P1."""
    rng = np.random.default_rng(5)
    P, _ = random_faces(rng, 4)
    P[:, 2] = 0.3 * P[:, 0] + 0.7 * P[:, 1] + 1e-14 * rng.normal(size=(4, 3))
    X = torch.tensor(P.reshape(-1, 3))
    g = face_geometry(X, np.arange(12).reshape(4, 3))
    assert g.degenerate.all()
    edge = P[:, 1] - P[:, 0]
    np.testing.assert_allclose(g.double_area.numpy(), DEGENERATE_TOL * (edge**2).sum(1), rtol=1e-15)
    grad = geometry_gradient(P, (np.ones(4), np.zeros((4, 3)), np.zeros((4, 3))))
    expected = np.zeros_like(P)
    expected[:, 1] = 2 * DEGENERATE_TOL * edge
    expected[:, 0] = -2 * DEGENERATE_TOL * edge
    np.testing.assert_allclose(grad, expected, rtol=1e-13, atol=1e-30)


def test_face_geometry_rejects_a_face_with_coincident_vertices():
    P = np.zeros((1, 3, 3))
    with pytest.raises(EmbeddingError, match="overlay face 0 has three coincident vertices"):
        face_geometry(torch.tensor(P.reshape(-1, 3)), np.arange(3).reshape(1, 3))


def faces_of(P, Q, A2, w_iso, w_area, grad=False):
    """face_distortion of separate faces given by corners ``P (m, 3, 3)`` and uv ``Q (m, 3, 2)``;
    with ``grad``, also the leaf tensors ``X, uv, A2``."""
    m = len(P)
    idx = np.arange(3 * m).reshape(m, 3)
    leaves = [torch.tensor(P.reshape(-1, 3)), torch.tensor(Q.reshape(-1, 2)), torch.tensor(A2)]
    for t in leaves:
        t.requires_grad_(grad)
    out = face_distortion(leaves[0], idx, leaves[1], idx, leaves[2], np.arange(m), w_iso, w_area)
    return out, leaves


def reference_face_energy(P, Q, A2, w_iso, w_area):
    """Per face ``A2 / 2 (w_iso (1/s_min^2 + s_max^2) + w_area (1 - det)^2)`` by numpy SVDs, with
    the Jacobian scaled like the kernel's (the floored double area in its determinant)."""
    D = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]], axis=2)
    Qd = np.stack([Q[:, 1] - Q[:, 0], Q[:, 2] - Q[:, 0]], axis=2)
    s = np.linalg.svd(Qd @ np.linalg.pinv(D), compute_uv=False)
    s_min = s[:, 1] * np.sign(np.linalg.det(Qd))
    e = w_iso * (1 / s_min**2 + s[:, 0] ** 2) + w_area * (1 - s_min * s[:, 0]) ** 2
    return 0.5 * A2 * e, s[:, 0], s_min


def test_face_distortion_values_match_numpy_svds():
    rng = np.random.default_rng(2)
    P, Q = random_faces(rng)
    A2 = np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    (e, s_max, s_min), _ = faces_of(P, Q, A2, 0.3, 0.7)
    ref, ref_max, ref_min = reference_face_energy(P, Q, A2, 0.3, 0.7)
    assert (s_min < 0).any() and (s_min > 0).any()
    np.testing.assert_allclose(e.detach().numpy(), ref, rtol=1e-10)
    np.testing.assert_allclose(s_max, ref_max, rtol=1e-12)
    np.testing.assert_allclose(s_min, ref_min, rtol=1e-10)


def test_face_distortion_gradient_matches_central_differences():
    rng = np.random.default_rng(3)
    P, Q = random_faces(rng, 8)
    A2 = np.abs(rng.normal(size=8)) + 0.5  # an independent input: the kernel's fifth argument
    w = rng.normal(size=8)
    (e, _, _), leaves = faces_of(P, Q, A2, 0.5, 0.5, grad=True)
    (e * torch.tensor(w)).sum().backward()

    def value(x, which):
        args = [P, Q, A2]
        args[which] = x
        return float((faces_of(*args, 0.5, 0.5)[0][0].detach().numpy() * w).sum())

    for which, x in enumerate((P, Q, A2)):
        fd = central_difference(lambda y, which=which: value(y, which), x)
        got = leaves[which].grad.numpy().reshape(x.shape)
        np.testing.assert_allclose(got, fd, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------- PatchSystem


def test_patch_whose_boundary_touches_itself_is_rejected():
    """The ring of cells around a 2 x 2 block, without its corner cell: one connected patch whose
    two ends touch at grid vertex (1, 1)."""
    V, F = plane(4, 4)
    I, J = np.divmod(np.arange(len(F)) % 16, 4)
    ring = (I == 0) | (I == 3) | (J == 0) | (J == 3)
    label = np.where(ring, 0, 1)
    label[(I == 0) & (J == 0)] = 2
    with pytest.raises(
        EmbeddingError,
        match="patch 0 is not a disk: its boundary touches itself at overlay vertex 6",
    ):
        PatchSystem(F, label)
    label[(I == 0) & (J == 0)] = 0  # the whole ring: an annulus, not pinched
    with pytest.raises(EmbeddingError, match="patch 0 is not a disk: Euler characteristic 0"):
        PatchSystem(F, label)


def test_sparse_pattern_takes_a_column_order_and_checks_it():
    rows = np.array([0, 0, 1, 1, 2])
    cols = np.array([0, 1, 0, 1, 2])
    given = SparsePattern(rows, cols, 3, csc_order=[0, 2, 1, 3, 4])
    sorted_ = SparsePattern(rows, cols, 3)
    v = np.arange(1.0, 6.0)
    assert (given.to_scipy(v) != sorted_.to_scipy(v)).nnz == 0
    with pytest.raises(ValueError, match="not a permutation"):
        SparsePattern(rows, cols, 3, csc_order=[0, 2, 2, 3, 4])
    with pytest.raises(ValueError, match="by column, then row"):
        SparsePattern(rows, cols, 3, csc_order=[0, 1, 2, 3, 4])
    with pytest.raises(ValueError, match=r"\(0, 1\) occurs more than once"):
        SparsePattern([0, 0, 1], [1, 1, 0], 2, csc_order=[2, 0, 1])


def test_cache_reuses_only_for_equal_inputs():
    V, F = plane(4, 4)
    label = np.zeros(len(F), np.int64)
    corner = np.zeros(len(V), bool)
    corner[[0, 4, 20, 24]] = True
    cache = PatchSystemCache()
    a = cache.get(F, label, corner, len(V), 1)
    assert cache.get(F.copy(), label.copy(), corner.copy(), len(V), 1) is a
    moved = corner.copy()
    moved[[4, 3]] = [False, True]
    b = cache.get(F, label, moved, len(V), 1)
    assert b is not a and np.array_equal(b.corners, PatchSystem(F, label, moved).corners)
    F2 = F.copy()
    F2[[0, 1]] = F2[[1, 0]]  # the same faces in another order: other combinatorics
    c = cache.get(F2, label, moved, len(V), 1)
    assert c is not b
    with pytest.raises(EmbeddingError, match="patch 1 has no overlay faces"):
        cache.get(F2, label, moved, len(V), 2)
    # a miss drops the last system before building (a failed build leaves the cache empty)
    again = cache.get(F2, label, moved, len(V), 1)
    assert again is not c and np.array_equal(again.corners, c.corners)
    assert (cache.hits, cache.builds) == (1, 4)


def test_reused_and_rebuilt_systems_give_bitwise_identical_energy_and_gradient(sphere_cube):
    emb = resample(sphere_cube[1], 0.08)
    obj = Objective(emb.mesh)
    first = obj.evaluate(emb)
    again = obj.evaluate(emb)
    assert (obj.systems.hits, obj.systems.builds) == (1, 1)
    fresh = Objective(emb.mesh).evaluate(emb)
    assert obj.evaluate(resample(sphere_cube[1], 0.12)).valid  # another system in the cache
    back = obj.evaluate(emb)
    assert (obj.systems.hits, obj.systems.builds) == (1, 3)
    for ev in (again, fresh, back):
        assert ev.energy == first.energy
        assert np.array_equal(ev.grad, first.grad)
