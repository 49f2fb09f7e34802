"""Distortion energy of Section 5.1 against analytic values, independent references (libigl's
cotangent Laplacian, numpy SVDs) and central finite differences."""

import igl
import numpy as np
import pytest
import torch
import trimesh

from layoutopt.energy.distortion import distortion_energy, patch_distortion
from layoutopt.energy.geometry import DEGENERATE_TOL
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError
from layoutopt.surface.shapes import plane, torus

# ---------------------------------------------------------------------------- test inputs


def grid_layout(num_faces, ni, nj, bi, bj, nvi, nvj):
    """Patch labels and corners for the shapes' ``ni x nj`` cell grids cut into ``bi x bj`` blocks.

    ``nvi x nvj`` is the vertex grid (vertex ``i * nvj + j``); faces are two per cell, all first
    triangles then all second triangles, cells in ``(i, j)`` order (``shapes._grid_faces``).
    """
    cell = np.arange(num_faces) % (ni * nj)
    I, J = np.divmod(cell, nj)
    label = (I // bi) * (nj // bj) + J // bj
    vi, vj = np.divmod(np.arange(nvi * nvj), nvj)
    corner = (vi % bi == 0) & (vj % bj == 0)
    return label, corner


def flat_grid(n=8, blocks=2, jitter=0.0, seed=0):
    """Unit square, ``n x n`` cells, ``blocks x blocks`` patches."""
    V, F = plane(n, n, jitter=jitter, seed=seed)
    b = n // blocks
    label, corner = grid_layout(len(F), n, n, b, b, n + 1, n + 1)
    return V, F, label, corner


def cube_sphere(subdivisions=3):
    """Unit sphere from a subdivided cube; one patch per cube face, corners of valence 3."""
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    V, F = np.asarray(box.vertices), np.asarray(box.faces)
    for _ in range(subdivisions):
        V, F = trimesh.remesh.subdivide(V, F)
    c = V[F].mean(1)
    axis = np.argmax(np.abs(c), 1)
    label = 2 * axis + (c[np.arange(len(c)), axis] > 0)
    corner = (np.abs(V) > 1 - 1e-12).all(1)
    return V / np.linalg.norm(V, axis=1, keepdims=True), F.astype(np.int64), label, corner


def torus_grid(nu=24, nv=12, bu=6, bv=6):
    V, F = torus(nu, nv)
    label, corner = grid_layout(len(F), nu, nv, bu, bv, nu, nv)
    return V, F, label, corner


def total_area(V, F):
    return (
        0.5
        * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    )


def reference_energy(V, F, uv_corner, w_iso, w_area):
    """Eq. 2 with numpy SVDs of ``Q pinv(D)`` (2 x 3) and the orientation from the uv triangle."""
    D = np.stack([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]], axis=2)  # (nf, 3, 2)
    Q = np.stack([uv_corner[:, 1] - uv_corner[:, 0], uv_corner[:, 2] - uv_corner[:, 0]], axis=2)
    s = np.linalg.svd(Q @ np.linalg.pinv(D), compute_uv=False)
    s_min = s[:, 1] * np.sign(np.linalg.det(Q))
    area = 0.5 * np.linalg.norm(np.cross(D[:, :, 0], D[:, :, 1]), axis=1)
    e = w_iso * (1 / s_min**2 + s[:, 0] ** 2) + w_area * (1 - s_min * s[:, 0]) ** 2
    return float((area * e).sum())


def energy_fn(system, **kw):
    return lambda X: patch_distortion(system, X, **kw)[0]


# ---------------------------------------------------------------------------- flat analytic cases


@pytest.mark.parametrize("weights", [(0.5, 0.5), (0.3, 0.9)])
def test_flat_square_patch_maps_by_translation(weights):
    V, F = plane(8, 8, jitter=0.3, seed=4)  # boundary stays straight and uniformly sampled
    corner = np.zeros(len(V), bool)
    corner[[0, 8, 72, 80]] = True
    E, st = distortion_energy(torch.tensor(V), F, np.zeros(len(F), np.int64), corner, *weights)
    uv = st["uv"][np.argsort(st["copy_vertex"])]
    assert np.abs(uv - V[:, :2]).max() < 1e-12  # corner 0 is vertex 0 at the origin
    assert st["W"] == pytest.approx([1.0], abs=1e-14)
    assert st["H"] == pytest.approx([1.0], abs=1e-14)
    assert E.item() == pytest.approx(weights[0] * 2 * 1.0, abs=1e-12)
    assert st["flipped_faces"] == 0 and st["degenerate_faces"] == 0


def test_flat_2x2_grid_each_patch_is_a_translated_square():
    V, F, label, corner = flat_grid(8, 2)
    g = np.round(V[:, :2] * 8).astype(int)
    inside = ((g % 4) != 0).all(1)  # off the arcs and the outer boundary
    rng = np.random.default_rng(5)
    V[inside, :2] += rng.uniform(-0.3 / 8, 0.3 / 8, (inside.sum(), 2))
    system = PatchSystem(F, label, corner)
    assert system.num_patches == 4
    E, st = patch_distortion(system, torch.tensor(V))
    assert E.item() == pytest.approx(0.5 * 2 * total_area(V, F), abs=1e-12)
    assert np.allclose(st["W"], 0.5, atol=1e-14) and np.allclose(st["H"], 0.5, atol=1e-14)
    for p in range(4):
        c = system.copy_patch == p
        origin = V[system.copy_vertex[system.corners[p, 0]], :2]
        assert np.abs(st["uv"][c] + origin - V[system.copy_vertex[c], :2]).max() < 1e-12
        # Corners: the patch's grid nodes, the smallest vertex index first, counter-clockwise.
        cv = system.copy_vertex[system.corners[p]]
        assert cv[0] == min(cv) and corner[cv].all()
        (a, b), (c, d) = V[cv[1], :2] - V[cv[0], :2], V[cv[2], :2] - V[cv[1], :2]
        assert a * d - b * c > 0


def test_rectangle_dimensions_rotation_invariant():
    V, F = plane(12, 4, size=(3.0, 1.0), jitter=0.2, seed=1)
    corner = np.zeros(len(V), bool)
    corner[[0, 4, 60, 64]] = True
    R = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    Xr = V @ R.T + np.array([0.3, -1.0, 2.0])
    E, st = distortion_energy(torch.tensor(Xr), F, np.zeros(len(F), np.int64), corner)
    assert st["W"][0] == pytest.approx(3.0, abs=1e-13)
    assert st["H"][0] == pytest.approx(1.0, abs=1e-13)
    assert E.item() == pytest.approx(0.5 * 2 * 3.0, abs=1e-12)


@pytest.mark.parametrize("theta", [np.pi / 3, 0.4])
def test_parallelogram_matches_analytic_affine_map(theta):
    # The rectangle map of a flat parallelogram is the affine map taking it to the rectangle
    # (arc length is linear on straight sides; the cotangent Laplacian reproduces affine maps).
    a, b = 1.5, 0.8
    V, F = plane(10, 6)
    x, y = V[:, 0].copy(), V[:, 1].copy()
    V[:, 0] = a * x + b * np.cos(theta) * y
    V[:, 1] = b * np.sin(theta) * y
    corner = np.zeros(len(V), bool)
    corner[[0, 6, 70, 76]] = True
    E, st = distortion_energy(torch.tensor(V), F, np.zeros(len(F), np.int64), corner, 0.5, 0.5)
    assert st["W"][0] == pytest.approx(a, abs=1e-13)
    assert st["H"][0] == pytest.approx(b, abs=1e-13)
    J = np.array([[1.0, -1.0 / np.tan(theta)], [0.0, 1.0 / np.sin(theta)]])
    s = np.linalg.svd(J, compute_uv=False)
    e = 0.5 * (1 / s[1] ** 2 + s[0] ** 2) + 0.5 * (1 - s[0] * s[1]) ** 2
    assert E.item() == pytest.approx(e * a * b * np.sin(theta), rel=1e-12)


# ---------------------------------------------------------------------------- curved cases


def test_cube_sphere_six_quad_disks():
    V, F, label, corner = cube_sphere(3)
    system = PatchSystem(F, label, corner)
    assert system.num_patches == 6 and corner.sum() == 8
    assert (np.bincount(system.copy_patch[system.corners.ravel()]) == 4).all()
    E, st = patch_distortion(system, torch.tensor(V))
    # Each side is a chord polygon of the arc between two cube corners, angle arccos(1/3).
    arc = np.arccos(1.0 / 3.0)
    assert np.allclose(st["W"], st["W"][0], rtol=1e-12) and np.allclose(st["H"], st["W"][0])
    assert 0.99 * arc < st["W"][0] < arc
    # e_iso >= 2 with equality only for isometries, so a curved patch costs more than flat.
    assert np.isfinite(E.item()) and E.item() > 0.5 * 2 * total_area(V, F) * 1.01
    assert st["flipped_faces"] == 0
    assert np.allclose(st["energy_per_patch"], E.item() / 6, rtol=1e-9)


CASES = {
    "flat_jittered": lambda: flat_grid(8, 2, jitter=0.3, seed=2),
    "cube_sphere": lambda: cube_sphere(2),
    "torus_grid": lambda: torus_grid(),
}


@pytest.mark.parametrize("case", list(CASES))
def test_harmonic_map_and_energy_match_independent_references(case):
    V, F, label, corner = CASES[case]()
    V = V + np.random.default_rng(7).normal(0, 0.003, V.shape)
    system = PatchSystem(F, label, corner)
    E, st = patch_distortion(system, torch.tensor(V), w_iso=0.4, w_area=0.7)
    uv, cv = st["uv"], system.copy_vertex
    for p in range(system.num_patches):
        c = np.flatnonzero(system.copy_patch == p)
        local = -np.ones(len(cv), np.int64)
        local[c] = np.arange(len(c))
        Fp = local[system.face_copies[label == p]]
        L = igl.cotmatrix(V[cv[c]], Fp)
        interior = ~system.is_boundary_copy[c]
        assert np.abs((L @ uv[c])[interior]).max() < 1e-10
        # Boundary: arc length along each side, onto the rectangle's edges.
        W, H = st["W"][p], st["H"][p]
        start = np.array([[0, 0], [W, 0], [W, H], [0, H]])
        sides = system.side_chains()[p]
        lengths = [np.linalg.norm(V[ch[:, 1]] - V[ch[:, 0]], axis=1).sum() for ch in sides]
        assert W == pytest.approx(max(0.5 * (lengths[0] + lengths[2]), 0.02), rel=1e-13)
        assert H == pytest.approx(max(0.5 * (lengths[1] + lengths[3]), 0.02), rel=1e-13)
        for k, chain in enumerate(sides):
            assert corner[chain[0, 0]] and corner[chain[-1, 1]] and not corner[chain[1:, 0]].any()
            seg = np.linalg.norm(V[chain[:, 1]] - V[chain[:, 0]], axis=1)
            t = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
            end = start[(k + 1) % 4]
            expect = start[k] + t[:, None] * (end - start[k])
            copies = c[np.searchsorted(cv[c], np.append(chain[:, 0], chain[-1, 1]))]
            assert np.abs(uv[copies] - expect).max() < 1e-12
    uv_corner = uv[system.face_copies]
    assert E.item() == pytest.approx(reference_energy(V, F, uv_corner, 0.4, 0.7), rel=1e-11)


# ---------------------------------------------------------------------------- gradients


def finite_difference_check(fn, X0, rng, n_dirs=3, n_coords=12, h=1e-6):
    X = torch.tensor(X0, requires_grad=True)
    fn(X).backward()
    g = X.grad.numpy()
    dirs = [rng.normal(size=X0.shape) for _ in range(n_dirs)]
    for flat in rng.choice(X0.size, n_coords, replace=False):
        d = np.zeros(X0.size)
        d[flat] = 1.0
        dirs.append(d.reshape(X0.shape))
    for d in dirs:
        fd = (fn(torch.tensor(X0 + h * d)).item() - fn(torch.tensor(X0 - h * d)).item()) / (2 * h)
        an = float((g * d).sum())
        assert abs(fd - an) <= 1e-5 * max(abs(fd), abs(an)) + 1e-8, (fd, an)


@pytest.mark.parametrize(
    "case, min_side",
    [("flat_jittered", 0.02), ("cube_sphere", 0.02), ("torus_grid", 0.02), ("cube_sphere", 1.5)],
)
def test_gradient_matches_finite_differences(case, min_side):
    V, F, label, corner = CASES[case]()
    rng = np.random.default_rng(11)
    V = V + rng.normal(0, 0.01, V.shape)  # off symmetric (conformal) configurations
    system = PatchSystem(F, label, corner)
    _, st = patch_distortion(system, torch.tensor(V), min_side=min_side)
    if min_side > 1:
        assert len(st["clamped_patches"]) == system.num_patches  # the clamp is exercised
    finite_difference_check(energy_fn(system, min_side=min_side), V, rng)


def test_gradcheck_small_overlay():
    V, F, label, corner = flat_grid(4, 2, jitter=0.3, seed=3)
    V[:, 2] = np.random.default_rng(0).normal(0, 0.05, len(V))
    system = PatchSystem(F, label, corner)
    X = torch.tensor(V, requires_grad=True)
    assert torch.autograd.gradcheck(energy_fn(system, w_iso=0.5, w_area=0.5), (X,))
    assert torch.autograd.gradcheck(lambda X: system.harmonic_map(X).uv, (X,))


# ---------------------------------------------------------------------------- reporting


def test_flipped_faces_are_counted():
    # One interior vertex; obtuse, out-of-plane faces give negative cotangent weights, and the
    # harmonic map folds face 1 over (a configuration found by random search).
    V = np.array(
        [
            [-0.1, 0.12, -0.16],
            [0.09, 0.32, -0.12],
            [-0.07, 0.9, 0.27],
            [0.53, 0.15, 0.02],
            [0.42, 0.69, -0.05],
            [0.5, 1.12, 0.01],
            [1.15, -0.14, -0.02],
            [0.99, 0.44, -0.25],
            [1.01, 0.86, -0.08],
        ]
    )
    _, F = plane(2, 2)
    corner = np.zeros(9, bool)
    corner[[0, 2, 6, 8]] = True
    system = PatchSystem(F, np.zeros(len(F), np.int64), corner)
    E, st = patch_distortion(system, torch.tensor(V))
    q = st["uv"][system.face_copies]
    e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    signed = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    assert st["flipped_faces"] >= 1
    assert np.array_equal(st["flipped"], np.flatnonzero(signed <= 0))
    assert st["flipped_faces"] == len(st["flipped"]) and st["min_det"] < 0
    assert st["worst_face_energy"] == pytest.approx(
        reference_energy(V, F[[st["worst_face"]]], q[[st["worst_face"]]], 0.5, 0.5), rel=1e-11
    )
    assert st["worst_face_energy"] > E.item() / len(F)
    # Flipped faces stay in the energy with a negative s_min.
    assert np.isfinite(E.item())
    assert E.item() == pytest.approx(reference_energy(V, F, q, 0.5, 0.5), rel=1e-11)


def test_degenerate_face_is_counted_and_kept_finite():
    V, F = plane(4, 4)
    corner = np.zeros(len(V), bool)
    corner[[0, 4, 20, 24]] = True
    v = 1 * 5 + 1  # grid node (1, 1); its ring has the edge (1, 0)-(2, 1)
    V[v, :2] = 0.5 * (V[5, :2] + V[11, :2])  # on that edge: one face becomes a segment
    X = torch.tensor(V, requires_grad=True)
    E, st = distortion_energy(X, F, np.zeros(len(F), np.int64), corner)
    assert st["degenerate_faces"] == 1
    f = st["degenerate"][0]
    assert v in F[f] and 5 in F[f] and 11 in F[f]
    E.backward()
    assert np.isfinite(E.item()) and torch.isfinite(X.grad).all()
    assert DEGENERATE_TOL < 1e-9


def test_system_reuse_matches_fresh_evaluation():
    V, F, label, corner = torus_grid()
    system = PatchSystem(F, label, corner)
    rng = np.random.default_rng(3)
    for _ in range(2):
        X = V + rng.normal(0, 0.01, V.shape)
        E1, _ = patch_distortion(system, torch.tensor(X))
        E2, _ = distortion_energy(torch.tensor(X), F, label, corner)
        assert E1.item() == E2.item()


# ---------------------------------------------------------------------------- invalid patches


def test_patch_with_fewer_than_three_corners_is_rejected():
    """Any convex polygon is a domain (Appendix B), so 3 and 5 corners are fine; 2 are not."""
    V, F, label, corner = flat_grid(8, 2)
    corner[np.flatnonzero(corner)[0]] = False  # the outer corner (0, 0) of patch 0
    assert PatchSystem(F, label, corner).num_corners[0] == 3
    corner[4 * 9 + 0] = False  # and its corner (0.5, 0): two left
    with pytest.raises(EmbeddingError, match=r"patch 0 has 2 corners .* needs at least 3"):
        PatchSystem(F, label, corner)
    corner[4 * 9 + 0] = True  # back: patch 0 is a triangle again
    corner[6 * 9 + 0] = True  # and a node on a side of patch 2 (x = 0.75, y = 0): 5 corners
    assert PatchSystem(F, label, corner).num_corners.tolist() == [3, 4, 5, 4]


def test_annulus_and_split_patches_are_rejected():
    V, F = plane(6, 6)
    cell = np.arange(len(F)) % 36
    I, J = np.divmod(cell, 6)
    ring = ~((I >= 2) & (I < 4) & (J >= 2) & (J < 4))
    with pytest.raises(EmbeddingError, match="patch 0 is not a disk.*2 boundary loops"):
        PatchSystem(F, np.where(ring, 0, 1))
    checker = ((I < 3) == (J < 3)).astype(np.int64)  # two diagonal quadrants share a vertex
    with pytest.raises(EmbeddingError, match="disconnected pieces"):
        PatchSystem(F, checker)
    with pytest.raises(EmbeddingError, match=r"patch 1 has no overlay faces \(2 empty patches\)"):
        PatchSystem(F, np.zeros(len(F), np.int64), num_patches=3)
    F_bad = F.copy()
    F_bad[7] = F_bad[7, ::-1]
    with pytest.raises(EmbeddingError, match="not consistently oriented"):
        PatchSystem(F_bad, np.zeros(len(F), np.int64))


def test_missing_last_patch_is_reported_when_the_count_is_given():
    V, F, label, corner = flat_grid(4, 2)
    E, _ = distortion_energy(torch.tensor(V), F, label, corner, num_patches=4)
    assert np.isfinite(E.item())
    with pytest.raises(EmbeddingError, match="patch 4 has no overlay faces"):
        distortion_energy(torch.tensor(V), F, label, corner, num_patches=5)


def test_faces_on_one_side_are_left_out_and_reported():
    # Ear (0, 1, 2) along the bottom side 0 -> 1 -> 2 maps onto a segment whatever X is.
    V = np.array([[0, 0, 0], [0.5, -0.2, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    F = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    corner = np.array([True, False, True, True, True])
    E, st = distortion_energy(torch.tensor(V), F, np.zeros(3, np.int64), corner)
    assert st["side_faces"] == 1 and list(st["side"]) == [0]
    assert st["side_face_area"] == pytest.approx(0.5 * 1.0 * 0.2, rel=1e-14)
    q = st["uv"][st["face_copies"]]
    assert np.allclose(q[0, :, 1], 0.0)  # all three on the bottom edge of the rectangle
    # The other two faces: their energy by the independent reference.
    assert E.item() == pytest.approx(reference_energy(V, F[1:], q[1:], 0.5, 0.5), rel=1e-12)


def test_bad_positions_are_rejected():
    V, F, label, corner = flat_grid(4, 2)
    system = PatchSystem(F, label, corner)
    with pytest.raises(EmbeddingError, match="float64"):
        patch_distortion(system, torch.tensor(V, dtype=torch.float32))
    with pytest.raises(EmbeddingError, match="expected"):
        patch_distortion(system, torch.tensor(V[:-1]))


def test_a_collapsed_uv_triangle_gives_an_infinite_energy_not_an_exception():
    # s_min = 0 makes 1 / s_min^2 infinite; the objective turns that into an invalid embedding
    from layoutopt.energy.distortion import face_distortion

    X = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], dtype=torch.float64)
    F = np.array([[0, 1, 2]])
    uv = torch.tensor([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], dtype=torch.float64)  # on a line
    A2 = torch.tensor([1.0], dtype=torch.float64)
    energy, s_max, s_min = face_distortion(X, F, uv, F, A2, np.array([0]), 0.5, 0.5)
    assert s_min[0] == 0.0 and not np.isfinite(float(energy[0]))
