"""Patch corner angles and the corner regularizer: angle sums, the even-split zero, gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from general_cases import cube, rotation

from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.corners import corner_angles, corner_energy
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.layout.init.procedural import split_with_tjunctions
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.shapes import rounded_cube


def quadrants(center=(0.0, 0.0)):
    """A 3 x 3 vertex grid of the unit square [-1, 1]^2, split into four patches (quadrants)
    meeting at the centre vertex 4, the only corner."""
    x = np.array([-1.0, 0.0, 1.0])
    V = np.array([[a, b, 0.0] for b in x for a in x])
    V[4, :2] = center
    F, label = [], []
    for j in range(2):
        for i in range(2):
            v0 = 3 * j + i
            F += [[v0, v0 + 1, v0 + 4], [v0, v0 + 4, v0 + 3]]
            label += [2 * j + i] * 2
    mask = np.zeros(9, bool)
    mask[4] = True
    return torch.tensor(V), np.array(F), np.array(label), mask


def test_an_even_split_costs_nothing_and_a_shifted_centre_costs():
    X, F, label, mask = quadrants()
    theta, vertex, patch = corner_angles(X, F, label, mask)
    assert np.allclose(theta.numpy(), np.pi / 2) and set(vertex) == {4} and len(patch) == 4
    energy, stats = corner_energy(X, F, label, mask, 4)
    assert float(energy) == pytest.approx(0.0, abs=1e-24)
    assert stats["min_corner_angle"] == pytest.approx(90.0)
    X2, *_ = quadrants(center=(0.3, -0.2))
    shifted, _ = corner_energy(X2, F, label, mask, 4)
    assert float(shifted) > 1e-3


def test_angles_around_a_corner_sum_to_a_full_turn(sphere_cube):
    # nodes lie strictly inside mesh faces, where the surface is flat
    _, emb = sphere_cube
    ov = build_overlay(emb)
    theta, vertex, _ = corner_angles(torch.tensor(ov.V), ov.F, ov.patch_of_face, ov.corner_mask)
    total = np.bincount(vertex, weights=theta.numpy())[np.unique(vertex)]
    assert np.allclose(total, 2 * np.pi, atol=1e-9) and len(total) == 8


def test_gradient_matches_central_differences():
    X, F, label, mask = quadrants(center=(0.25, 0.1))
    X = X + 0.05 * torch.tensor(np.random.default_rng(0).normal(size=X.shape))
    X.requires_grad_(True)
    assert torch.autograd.gradcheck(
        lambda Y: corner_energy(Y, F, label, mask, 4)[0], (X,), eps=1e-6, atol=1e-8
    )


def torch_corner_energy(X, F, label, mask, num_patches, tolerance, tjunction_patch=None):
    """The module docstring's formula as a torch graph (the reference of the numba kernel)."""
    theta, vertex, patch = corner_angles(X, F, label, mask, tjunction_patch)
    with torch.no_grad():
        whole, whole_vertex, _ = corner_angles(X, F, label, mask)
    around = np.bincount(whole_vertex, weights=whole.numpy(), minlength=len(mask))
    turn = np.pi * np.maximum(np.round(around[vertex] / np.pi), 1.0)
    if tjunction_patch is not None:
        turn -= np.pi * (np.asarray(tjunction_patch)[vertex] >= 0)
    target = torch.as_tensor(turn / np.bincount(vertex)[vertex])
    P = X[torch.as_tensor(np.asarray(F, dtype=np.int64))]
    area = 0.5 * torch.linalg.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]).norm(dim=1)
    patch_area = torch.zeros(num_patches, dtype=X.dtype).index_add(0, torch.as_tensor(label), area)
    count = torch.as_tensor(np.bincount(patch, minlength=num_patches), dtype=X.dtype)
    weight = (patch_area / count.clamp(min=1))[torch.as_tensor(patch)]
    excess = torch.clamp(torch.abs(theta - target) / target - tolerance, min=0.0)
    return (weight * excess**2).sum(), theta


def tjunction_embedding():
    """The cube cage on a rounded cube with one face split by an arc between two T-junctions."""
    mesh = TriMesh(*rounded_cube(14)).normalized()
    Vc, polys, tj = split_with_tjunctions(*cube(mesh.V))
    return embed_cage(mesh, Vc @ rotation(25.0).T, polys, transform=False, tjunctions=tj)[1]


@pytest.mark.parametrize("tolerance", [0.0, 0.1])
@pytest.mark.parametrize("kind", ["quads", "tjunctions"])
def test_kernel_matches_the_torch_graph(sphere_cube, tolerance, kind):
    # the hand-written gradient against autograd of the formula, on a layout's overlay with
    # the vertices moved off the surface (angles and areas both change)
    emb = sphere_cube[1] if kind == "quads" else tjunction_embedding()
    ov = build_overlay(emb)
    assert (ov.tjunction_patch >= 0).any() == (kind == "tjunctions")
    rng = np.random.default_rng(1)
    X0 = torch.tensor(ov.V + 0.003 * rng.normal(size=ov.V.shape))
    args = (ov.F, ov.patch_of_face, ov.corner_mask, emb.layout.num_patches, tolerance)
    X1, X2 = X0.clone().requires_grad_(True), X0.clone().requires_grad_(True)
    e1, stats = corner_energy(X1, *args, ov.tjunction_patch)
    e2, theta = torch_corner_energy(X2, *args, ov.tjunction_patch)
    e1.backward()
    e2.backward()
    assert e2.item() > 0
    assert e1.item() == pytest.approx(e2.item(), rel=1e-13)
    assert np.allclose(stats["corner_angles"], np.degrees(theta.detach().numpy()), atol=1e-12)
    scale = float(X2.grad.abs().max())
    assert torch.allclose(X1.grad, X2.grad, rtol=0, atol=1e-12 * scale)


def test_gradient_with_a_tolerance_matches_central_differences():
    X, F, label, mask = quadrants(center=(0.45, 0.3))
    X = X + 0.05 * torch.tensor(np.random.default_rng(2).normal(size=X.shape))
    X.requires_grad_(True)
    assert float(corner_energy(X, F, label, mask, 4, 0.1)[0]) > 0
    assert torch.autograd.gradcheck(
        lambda Y: corner_energy(Y, F, label, mask, 4, 0.1)[0], (X,), eps=1e-6, atol=1e-8
    )


def test_the_objective_reports_the_term(sphere_cube):
    _, emb = sphere_cube
    ev = Objective(emb.mesh, ObjectiveWeights(w_corner=1.0)).evaluate(emb)
    base = Objective(emb.mesh, ObjectiveWeights(w_corner=0.0)).evaluate(emb)
    assert ev.valid and set(ev.terms) == {"dist", "align", "corner"}
    assert ev.energy == pytest.approx(base.energy + ev.terms["corner"], rel=1e-12)
    assert 0 < ev.stats["min_corner_angle"] <= ev.stats["max_corner_angle"] < 360


def test_a_boundary_corner_splits_a_half_turn():
    # the lower half of the quadrant square: two patches meet at the boundary vertex 4 with
    # 90 degrees each, an even split of the half turn around it
    X, F, label, mask = quadrants()
    lower = label < 2
    energy, stats = corner_energy(X, F[lower], label[lower], mask, 2)
    assert np.allclose(stats["corner_angles"], 90.0) and float(energy) == pytest.approx(0.0)
