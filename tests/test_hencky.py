"""Hencky energy (Section 7.2): zero when flat, analytic value on hemispheres, exact gradient."""

import numpy as np
import pytest
import torch
from scipy.integrate import quad

from layoutopt.energy.hencky import hencky_energy, patch_hencky
from layoutopt.energy.patch_system import PatchSystem
from layoutopt.errors import EmbeddingError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.shapes import plane, torus


def latlong_sphere(n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere with ``n`` latitude bands (``n`` even puts a vertex ring on the equator)."""
    theta = np.arange(1, n) * np.pi / n
    phi = np.arange(m) * 2 * np.pi / m
    T, P = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], -1).reshape(-1, 3)
    V = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    j = np.arange(m)
    idx = lambda i, j: 1 + i * m + j % m  # noqa: E731
    faces = [np.stack([np.zeros(m, np.int64), idx(0, j), idx(0, j + 1)], 1)]
    for i in range(n - 2):
        a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
        faces += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    south = np.full(m, len(V) - 1)
    faces.append(np.stack([south, idx(n - 2, j + 1), idx(n - 2, j)], 1))
    return V, np.concatenate(faces).astype(np.int64)


def cap_energy(rho: float) -> float:
    """``int u^2 dA`` on a geodesic disk of radius ``rho`` of the unit sphere.

    ``Delta u = K = 1`` with ``u(rho) = 0``, radially ``(sin r u')' = sin r``, gives
    ``u = 2 log(cos(rho / 2) / cos(r / 2))``.
    """
    u = lambda r: 2 * np.log(np.cos(rho / 2) / np.cos(r / 2))  # noqa: E731
    return quad(lambda r: u(r) ** 2 * 2 * np.pi * np.sin(r), 0, rho)[0]


def hemispheres(n):
    V, F = latlong_sphere(n, 2 * n)
    return V, F, (V[F].mean(1)[:, 2] < 0).astype(np.int64)


def test_flat_patches_have_zero_energy():
    V, F = plane(8, 8, jitter=0.3, seed=1)
    cell = np.arange(len(F)) % 64
    I, J = np.divmod(cell, 8)
    label = (I // 4) * 2 + J // 4
    R = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    E, st = hencky_energy(torch.tensor(V @ R.T), F, label)
    assert abs(E.item()) < 1e-26
    assert np.abs(st["u"]).max() < 1e-13
    assert st["degenerate_faces"] == 0


def test_hemispheres_match_analytic_value_with_second_order_convergence():
    exact = 2 * cap_energy(np.pi / 2)
    errors = []
    for n in (16, 32):
        V, F, label = hemispheres(n)
        TriMesh(V, F)  # a valid closed mesh, outward oriented
        E, st = hencky_energy(torch.tensor(V), F, label)
        errors.append(abs(E.item() / exact - 1))
        # Positive curvature: the flattening shrinks the interior, u < 0 inside, 0 on the equator.
        assert st["u"].max() <= 0 and st["u"].min() < -0.5
        on_equator = np.abs(V[PatchSystem(F, label).copy_vertex][:, 2]) < 1e-12
        assert np.all(st["u"][on_equator] == 0)
        assert st["energy_per_patch"] == pytest.approx([E.item() / 2] * 2, rel=1e-9)
    assert errors[1] < 2e-3
    assert errors[0] / errors[1] > 3.0


def test_curved_patch_is_positive_and_independent_of_corners():
    V, F, label = hemispheres(12)
    corner = np.zeros(len(V), bool)
    eq = np.flatnonzero(np.abs(V[:, 2]) < 1e-12)
    corner[eq[:: len(eq) // 4]] = True
    E1, _ = hencky_energy(torch.tensor(V), F, label, corner)
    E2, _ = hencky_energy(torch.tensor(V), F, label)
    assert E1.item() > 0.1 and E1.item() == E2.item()
    with pytest.raises(EmbeddingError, match="corners"):
        hencky_energy(torch.tensor(V), F, label, np.zeros(len(V), bool))
    with pytest.raises(EmbeddingError, match="patch 2 has no overlay faces"):
        hencky_energy(torch.tensor(V), F, label, num_patches=3)


def finite_difference_check(system, X0, rng, h=1e-6):
    X = torch.tensor(X0, requires_grad=True)
    patch_hencky(system, X)[0].backward()
    g = X.grad.numpy()
    dirs = [rng.normal(size=X0.shape) for _ in range(3)]
    for flat in rng.choice(X0.size, 12, replace=False):
        d = np.zeros(X0.size)
        d[flat] = 1.0
        dirs.append(d.reshape(X0.shape))
    for d in dirs:
        ep = patch_hencky(system, torch.tensor(X0 + h * d))[0].item()
        em = patch_hencky(system, torch.tensor(X0 - h * d))[0].item()
        fd, an = (ep - em) / (2 * h), float((g * d).sum())
        assert abs(fd - an) <= 1e-5 * max(abs(fd), abs(an)) + 1e-8, (fd, an)


def test_gradient_matches_finite_differences_sphere_and_torus():
    rng = np.random.default_rng(4)
    V, F, label = hemispheres(12)
    finite_difference_check(PatchSystem(F, label), V + rng.normal(0, 0.01, V.shape), rng)
    V, F = torus(24, 12)
    cell = np.arange(len(F)) % (24 * 12)
    I, J = np.divmod(cell, 12)
    label = (I // 6) * 2 + J // 6
    finite_difference_check(PatchSystem(F, label), V + rng.normal(0, 0.01, V.shape), rng)


def test_gradcheck_small():
    V, F, label = hemispheres(6)
    X = torch.tensor(V + np.random.default_rng(1).normal(0, 0.02, V.shape), requires_grad=True)
    system = PatchSystem(F, label)
    assert torch.autograd.gradcheck(lambda X: patch_hencky(system, X)[0], (X,))
