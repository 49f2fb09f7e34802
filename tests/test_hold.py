"""The corner hold (energy/hold.py): its value, its exact gradient inside the whole objective, and
what it does to a run (corners stay near their anchors)."""

import numpy as np
import pytest
from test_objective import check_gradient

from layoutopt.energy.hold import CornerHold
from layoutopt.energy.objective import Objective, ObjectiveWeights
from layoutopt.errors import EmbeddingError
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig


def corner_positions(emb):
    return emb.nodes[np.flatnonzero(emb.layout.is_corner)].positions(emb.mesh)


def test_value_is_the_weighted_squared_offset_over_the_patch_size(sphere_cube):
    _, emb = sphere_cube
    X = corner_positions(emb)
    assert CornerHold.at_corners(emb, 2.0).energy(emb)[0] == 0.0
    offset = np.random.default_rng(0).normal(size=X.shape) * 0.01
    value, grad = CornerHold(X + offset, 2.0).energy(emb)
    scale2 = emb.mesh.total_area / emb.layout.num_patches
    assert value == pytest.approx(2.0 * (offset**2).sum(1).mean() / scale2, rel=1e-12)
    samples = ~emb.layout.is_corner
    assert samples.any() and not grad[samples].any()


def test_gradient_with_the_hold_matches_finite_differences(sphere_cube):
    _, emb = sphere_cube
    X = corner_positions(emb)
    anchors = X + np.random.default_rng(1).normal(size=X.shape) * 0.05
    hold = CornerHold(anchors, 3.0)
    corners = np.flatnonzero(emb.layout.is_corner)
    check_gradient(emb, ObjectiveWeights(), corners, 10, hold=hold)


def test_held_corners_stay_near_their_anchors(sphere_cube):
    """A perturbed cube on a sphere: the free run moves its corners towards the regular cube;
    held at their start, they move a fraction of that."""
    _, emb = sphere_cube
    start = corner_positions(emb)
    cfg = OptimizerConfig(iterations=25)
    moved = {}
    for weight in (0.0, 100.0):
        objective = Objective(emb.mesh, cfg.weights, hold=CornerHold(start, weight))
        opt = Optimizer(emb, cfg, objective)
        opt.run()
        moved[weight] = np.linalg.norm(corner_positions(opt.result.embedding) - start, axis=1)
        if weight:
            assert "hold" in opt.result.evaluation.terms
    assert moved[0.0].mean() > 0.02
    assert moved[100.0].mean() < 0.3 * moved[0.0].mean()


def test_bad_anchors_are_refused(sphere_cube):
    _, emb = sphere_cube
    with pytest.raises(ValueError, match="finite"):
        CornerHold(np.full((8, 3), np.nan))
    with pytest.raises(ValueError, match="weight"):
        CornerHold(np.zeros((8, 3)), -1.0)
    with pytest.raises(EmbeddingError, match="anchors for a layout of"):
        CornerHold(np.zeros((3, 3))).energy(emb)
