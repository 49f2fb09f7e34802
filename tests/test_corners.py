"""Patch corner angles and the corner regularizer: angle sums, the even-split zero, gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from layoutopt.energy.corners import corner_angles, corner_energy
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.overlay.overlay import build_overlay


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
