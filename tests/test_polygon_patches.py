"""Harmonic maps onto convex polygons (paper, Appendix B): triangles with their side lengths or
equilateral, regular k-gons, T-junctions that are no corner of their bar patch; flat patches
against the analytic isometry, domains against their definition, gradients against central
differences."""

import numpy as np
import pytest
import torch
from scipy.spatial import Delaunay

from layoutopt.energy.corners import corner_angle_pairs, corner_energy
from layoutopt.energy.distortion import distortion_energy, patch_distortion
from layoutopt.energy.domains import TRIANGLE_MARGIN, polygon_domains, regular_polygon_corners
from layoutopt.energy.patch_cache import PatchSystemCache
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.surface.shapes import plane


def flat_polygon(corners: np.ndarray, n: int = 8, jitter: float = 0.25, seed: int = 0):
    """A flat convex polygon meshed by Delaunay triangulation of its boundary (``n`` points per
    side, arc-length uniform) and a jittered interior lattice; the polygon's corners are the
    first ``len(corners)`` vertices."""
    k = len(corners)
    rng = np.random.default_rng(seed)
    boundary = [
        corners[i] + (corners[(i + 1) % k] - corners[i]) * (j / n)
        for i in range(k)
        for j in range(n)
    ]
    boundary = np.array(boundary)
    lo, hi = corners.min(0), corners.max(0)
    h = (hi - lo).max() / n
    g = np.stack(np.meshgrid(*[np.arange(a + h / 2, b, h) for a, b in zip(lo, hi)]), -1).reshape(
        -1, 2
    )
    g += rng.uniform(-jitter * h, jitter * h, g.shape)
    # Keep lattice points well inside: distance to every side at least h / 2 (convex polygon).
    inside = np.ones(len(g), bool)
    for i in range(k):
        e = corners[(i + 1) % k] - corners[i]
        nrm = np.array([-e[1], e[0]]) / np.linalg.norm(e)
        inside &= (g - corners[i]) @ nrm > 0.5 * h
    P = np.concatenate([boundary, g[inside]])
    F = Delaunay(P).simplices
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    cross = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]
    F = np.where((cross < 0)[:, None], F[:, [0, 2, 1]], F)
    V = np.concatenate([P, np.zeros((len(P), 1))], axis=1)
    order = np.r_[np.arange(0, k * n, n), np.setdiff1d(np.arange(len(P)), np.arange(0, k * n, n))]
    inv = np.empty(len(P), np.int64)
    inv[order] = np.arange(len(P))
    corner = np.zeros(len(P), bool)
    corner[:k] = True
    return V[order], inv[F], corner


def area(V, F):
    e1, e2 = V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    return 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1).sum()


def rigid_fit(uv, P):
    """Largest residual of the best rotation + translation taking ``P`` onto ``uv``."""
    a, b = uv - uv.mean(0), P - P.mean(0)
    U, _, Wt = np.linalg.svd(b.T @ a)
    R = U @ Wt
    return np.abs(b @ R - a).max(), np.linalg.det(R)


# ---------------------------------------------------------------------------- flat isometries
@pytest.mark.parametrize(
    "corners",
    [
        np.array([[0.0, 0.0], [1.0, 0.2], [0.3, 0.9]]),  # a generic triangle: its own shape
        np.array([[np.cos(t), np.sin(t)] for t in 2 * np.pi * np.arange(5) / 5]),  # regular
        np.array([[np.cos(t), np.sin(t)] for t in 2 * np.pi * np.arange(7) / 7]),
    ],
    ids=["triangle", "pentagon", "heptagon"],
)
def test_flat_polygon_whose_shape_is_its_domain_maps_isometrically(corners):
    """A flat patch of the domain's own shape (triangle by its side lengths, regular k-gon)
    maps onto it by a rigid motion: ``e_iso = 2``, ``e_area = 0``, so ``E = 2 w_iso area``."""
    V, F, corner = flat_polygon(corners)
    label = np.zeros(len(F), np.int64)
    E, st = distortion_energy(torch.tensor(V), F, label, corner, w_iso=0.3, w_area=0.9)
    uv = st["uv"][np.argsort(st["copy_vertex"])]
    err, det = rigid_fit(uv, V[:, :2])
    assert err < 1e-12 and det > 0
    assert E.item() == pytest.approx(0.3 * 2 * area(V, F), rel=1e-12)
    assert st["flipped_faces"] == 0 and len(st["equilateral_patches"]) == 0


def test_flat_triangle_breaking_the_margin_maps_onto_the_equilateral_triangle():
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.04]])  # sides 1, 0.503, 0.503
    V, F, corner = flat_polygon(corners, n=10)
    system = PatchSystem(F, np.zeros(len(F), np.int64), corner)
    hm = system.harmonic_map(torch.tensor(V))
    assert hm.equilateral.tolist() == [True]
    L = np.linalg.norm(np.roll(corners, -1, 0) - corners, axis=1)
    C = hm.corner_uv.numpy()
    sides = np.linalg.norm(np.roll(C, -1, 0) - C, axis=1)
    np.testing.assert_allclose(sides, L.mean(), rtol=1e-13)
    np.testing.assert_allclose(hm.side_length.numpy(), L[[0, 1, 2]], rtol=1e-13)
    # Counter-clockwise, corner 0 at the origin and side 0 along u.
    assert np.allclose(C[0], 0) and abs(C[1, 1]) < 1e-15 and C[2, 1] > 0


def test_triangle_domain_switches_at_the_margin():
    """Sides (1, 1, x): fitted while x <= (1 - margin) 2, equilateral (mean side) beyond."""
    edge = 2 * (1 - TRIANGLE_MARGIN)
    for x, equilateral in ((edge * (1 - 1e-9), False), (edge * (1 + 1e-9), True)):
        L = torch.tensor([1.0, 1.0, x], dtype=torch.float64)
        C, clamped, eq = polygon_domains(
            L, np.zeros(3, np.int64), np.array([3.0]), regular_polygon_corners([3] * 3, [0, 1, 2]),
            np.array([[0, 1, 2]]), np.array([0]), 0.02,
        )  # fmt: skip
        sides = np.linalg.norm(np.roll(C.numpy(), -1, 0) - C.numpy(), axis=1)
        want = np.full(3, (2 + x) / 3) if equilateral else np.array([1.0, 1.0, x])
        np.testing.assert_allclose(sides, want, rtol=1e-12)
        assert eq.tolist() == [equilateral] and not clamped.any()


def turns(C: np.ndarray) -> np.ndarray:
    """Cross products of consecutive edges of a closed polygon (all > 0: strictly convex, ccw)."""
    e = np.roll(C, -1, 0) - C
    f = np.roll(e, -1, 0)
    return e[:, 0] * f[:, 1] - e[:, 1] * f[:, 0]


@pytest.mark.parametrize("k", [3, 5, 6, 9])
def test_polygon_domains_are_convex_for_any_side_lengths(k):
    rng = np.random.default_rng(k)
    for _ in range(50):
        L = np.exp(rng.uniform(-6, 3, k))  # side ratios up to e^9, some below min_side
        C, clamped, eq = polygon_domains(
            torch.tensor(L), np.zeros(k, np.int64), np.array([float(k)]),
            regular_polygon_corners([k] * k, np.arange(k)), np.arange(3)[None] if k == 3 else
            np.zeros((0, 3), np.int64), np.array([0]) if k == 3 else np.zeros(0, np.int64), 0.02,
        )  # fmt: skip
        C = C.numpy()
        assert (turns(C) > 0).all()
        sides = np.linalg.norm(np.roll(C, -1, 0) - C, axis=1)
        Lc = np.maximum(L, 0.02)
        if k == 3 and not eq[0]:
            np.testing.assert_allclose(sides, Lc, rtol=1e-12)  # the embedded lengths
            assert clamped[0] == (L < 0.02).any()
        else:
            np.testing.assert_allclose(sides, max(L.mean(), 0.02), rtol=1e-12)
            assert clamped[0] == (L.mean() < 0.02)


def test_regular_polygon_corners_are_unit_steps():
    for n in (3, 4, 5, 8):
        C = regular_polygon_corners([n] * n, np.arange(n))
        t = 2 * np.pi * np.arange(n) / n
        np.testing.assert_allclose(
            np.diff(np.vstack([C, C[:1]]), axis=0), np.stack([np.cos(t), np.sin(t)], 1), atol=1e-15
        )


# ---------------------------------------------------------------------------- T-junctions
def flat_t_grid(n: int = 8):
    """The unit square in three patches: bottom left, bottom right, top. The node (1/2, 1/2) has
    valence 3 and the top patch's side goes straight through it: a T-junction of patch 2."""
    V, F = plane(n, n)
    c = V[F].mean(axis=1)
    label = np.where(c[:, 1] > 0.5, 2, np.where(c[:, 0] < 0.5, 0, 1)).astype(np.int64)
    key = np.round(V[:, :2] * 2, 9)
    corner = ((key == np.round(key)).all(1)) & ~((key[:, 0] == 1) & (key[:, 1] == 2))
    t = int(np.flatnonzero((key == [1, 1]).all(1))[0])
    tj = np.full(len(V), -1, np.int64)
    tj[t] = 2
    return V, F, label, corner, tj, t


def test_tjunction_is_a_sample_of_its_bar_patch_only():
    V, F, label, corner, tj, t = flat_t_grid()
    as_t = PatchSystem(F, label, corner, tjunction_patch=tj)
    assert as_t.num_corners.tolist() == [4, 4, 4]
    top = as_t.side_chains()[2]
    assert any(t in chain[1:, 0] for chain in top)  # inside a side of the top patch
    # Every patch maps by a translation onto its rectangle (1/2 x 1/2, 1/2 x 1/2, 1 x 1/2).
    E, st = patch_distortion(as_t, torch.tensor(V))
    assert E.item() == pytest.approx(0.5 * 2 * area(V, F), rel=1e-12)
    np.testing.assert_allclose(st["W"], [0.5, 0.5, 1.0], rtol=1e-13)
    # Without the T-junction the top patch is a pentagon (a regular one, not its shape).
    plain = PatchSystem(F, label, corner)
    assert plain.num_corners.tolist() == [4, 4, 5]
    assert patch_distortion(plain, torch.tensor(V))[0].item() > 1.05 * E.item()


def test_corner_regularizer_skips_the_bar_patch_of_a_tjunction():
    V, F, label, corner, tj, t = flat_t_grid()
    _, _, _, vertex, patch = corner_angle_pairs(F, label, corner, tj)
    assert sorted(patch[vertex == t].tolist()) == [0, 1]
    _, _, _, vertex0, patch0 = corner_angle_pairs(F, label, corner)
    assert sorted(patch0[vertex0 == t].tolist()) == [0, 1, 2]
    # The base patches split a half turn there: 90 degrees each, their even split, costs nothing.
    E, st = corner_energy(torch.tensor(V), F, label, corner, 3, tjunction_patch=tj)
    v, p, deg = st["corner_vertex"], st["corner_patch"], st["corner_angles"]
    np.testing.assert_allclose(deg[v == t], 90.0, rtol=1e-12)
    # Every other corner lies on the square's boundary, where the patches split a half turn
    # (its four corners too: the surface's own 90 degrees are no case of the rule).
    n = np.bincount(v)[v]
    on_rim = np.isin(V[v, :2], [0.0, 1.0]).any(1)
    assert on_rim.sum() == len(v) - 2
    target = np.where(v == t, 90.0, np.where(on_rim, 180.0, 360.0) / n)
    a = np.array([area(V, F[label == q]) for q in range(3)])
    k = np.bincount(p, minlength=3)
    ref = (a[p] / k[p] * ((deg - target) / target) ** 2).sum()
    assert E.item() == pytest.approx(ref, rel=1e-12)


def test_cache_tells_tjunctions_apart():
    V, F, label, corner, tj, _ = flat_t_grid()
    cache = PatchSystemCache()
    a = cache.get(F, label, corner, len(V), 3, tj)
    assert cache.get(F, label, corner, len(V), 3, tj.copy()) is a
    b = cache.get(F, label, corner, len(V), 3, np.full(len(V), -1))
    assert b is not a and b.num_corners.tolist() == [4, 4, 5] and cache.builds == 2


# ---------------------------------------------------------------------------- gradients
def mixed_overlay():
    """A bumpy unit square in two triangles, a pentagon and a quad with a T-junction.

    The bottom-left block is cut along its diagonal (that of the grid's cells) into patch 0
    (below) and patch 1; the bottom-right block (patch 2) has a fifth corner at (1, 1/6); the top
    half (patch 3) has the T-junction (1/2, 1/2) on its bottom side (an overlay-level test: the
    vertex is a corner of patches 0, 1 and 2).
    """
    V, F = plane(6, 6, jitter=0.3, seed=3)
    V[:, 2] = 0.05 * np.sin(5 * V[:, 0]) * np.cos(4 * V[:, 1])
    c = V[F].mean(axis=1)
    x, y = c[:, 0], c[:, 1]
    label = np.where(y > 0.5, 3, np.where(x > 0.5, 2, np.where(y < x, 0, 1)))
    g = np.round(V[:, :2] * 6).astype(int)
    nodes = [(0, 0), (3, 0), (6, 0), (0, 3), (3, 3), (6, 3), (0, 6), (6, 6), (6, 1)]
    corner = np.zeros(len(V), bool)
    for ij in nodes:
        corner |= (g == ij).all(1)
    tj = np.full(len(V), -1, np.int64)
    tj[(g == (3, 3)).all(1)] = 3
    return V, F, label.astype(np.int64), corner, tj


def test_mixed_overlay_gradients_match_gradcheck():
    V, F, label, corner, tj = mixed_overlay()
    system = PatchSystem(F, label, corner, tjunction_patch=tj)
    assert system.num_corners.tolist() == [3, 3, 5, 4]
    hm = system.harmonic_map(torch.tensor(V))
    assert not hm.equilateral.any()
    X = torch.tensor(V, requires_grad=True)
    assert torch.autograd.gradcheck(lambda X: patch_distortion(system, X)[0], (X,))
    assert torch.autograd.gradcheck(lambda X: system.harmonic_map(X).uv, (X,))


def test_equilateral_fallback_gradient_matches_gradcheck():
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.04]])
    V, F, corner = flat_polygon(corners, n=6)
    V[:, 2] = 0.01 * np.random.default_rng(2).normal(size=len(V))
    system = PatchSystem(F, np.zeros(len(F), np.int64), corner)
    assert system.harmonic_map(torch.tensor(V)).equilateral.tolist() == [True]
    X = torch.tensor(V, requires_grad=True)
    assert torch.autograd.gradcheck(lambda X: patch_distortion(system, X)[0], (X,))
