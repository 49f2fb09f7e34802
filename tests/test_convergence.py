"""The optimizer reaches the expected embedding at its default settings (paper, Section 7.1 and
Figure 7): cube layouts on a rounded cube and on a sphere, from starts far from the optimum."""

import numpy as np
import pytest

from evaluation.metrics import kabsch, patch_areas
from layoutopt import TriMesh
from layoutopt.embedding.embedding import embed_cage
from layoutopt.energy.objective import ObjectiveWeights
from layoutopt.layout.init.procedural import cube_cage, perturb_cage
from layoutopt.optimize.optimizer import Optimizer, OptimizerConfig
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.shapes import icosphere, rounded_cube

#: A generic axis for the rotated starts (no symmetry axis of the cube).
AXIS = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])


def rotation(axis: np.ndarray, degrees: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` (Rodrigues)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    t = np.radians(degrees)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def angles(P: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Angles in degrees between the points ``P`` seen from the origin and the directions ``D``."""
    C = P / np.linalg.norm(P, axis=1, keepdims=True)
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", C, D), -1.0, 1.0)))


def cube_corners(emb) -> np.ndarray:
    """Positions of the layout's valence-3 nodes (the cube corners), in node order.

    Embedding a cage keeps its vertex order and resampling keeps the corners first, in order, so
    row ``i`` is the cage's ``i``-th valence-3 vertex throughout a run.
    """
    return emb.node_positions()[emb.layout.valence == 3]


def rotated_cube_start(k: int):
    """``cube_cage(k)`` on a rounded cube (2,352 faces), turned 30 degrees about :data:`AXIS`."""
    mesh = TriMesh(*rounded_cube(14), name="rounded cube").normalized()
    Vc, polys = cube_cage(k=k, fit_to=mesh.V)
    _, emb = embed_cage(mesh, Vc @ rotation(AXIS, 30.0).T, polys, transform=False)
    assert build_overlay(emb).is_valid
    targets = Vc[np.flatnonzero(emb.layout.valence == 3)]
    return emb, targets


@pytest.mark.slow
def test_cube_layout_on_the_rounded_cube_goes_to_its_corners():
    """Every corner ends within 3 degrees of the rounded cube's own corner (the mesh is not
    rotation symmetric, so no rotation is fitted); they start 7 to 26 degrees away."""
    emb, targets = rotated_cube_start(k=1)
    assert angles(cube_corners(emb), targets).mean() > 15.0
    opt = Optimizer(emb, OptimizerConfig())
    opt.run()
    assert angles(cube_corners(opt.last.embedding), targets).max() < 3.0


@pytest.mark.slow
def test_perturbed_cube_on_the_sphere_goes_to_an_inscribed_cube():
    """Within 1 degree of the best-fitting rotation of the cube (Kabsch on corner directions).

    The alignment term is off: a sphere has no principal directions, so the curvature field it
    aligns to is arbitrary and would pull the corners towards its singularities (Section 7.2);
    the distortion energy alone makes every inscribed cube optimal.
    """
    mesh = TriMesh(*icosphere(3), name="sphere").normalized()
    Vc, polys = cube_cage(k=1, fit_to=mesh.V)
    _, emb = embed_cage(mesh, perturb_cage(Vc, polys, 0.25, seed=1), polys, transform=False)
    cube = Vc / np.linalg.norm(Vc, axis=1, keepdims=True)

    def deviation(e) -> float:
        C = cube_corners(e)
        C = C / np.linalg.norm(C, axis=1, keepdims=True)
        return angles(C, cube @ kabsch(cube, C).T).max()

    assert deviation(emb) > 5.0
    opt = Optimizer(emb, OptimizerConfig(weights=ObjectiveWeights(w_align=0.0)))
    opt.run()
    assert deviation(opt.last.embedding) < 1.0


@pytest.mark.slow
def test_three_by_three_cube_layout_converges_without_collapsing_a_patch():
    """54 patches from the rotated start: no patch shrinks towards nothing on the way, the energy
    drops, and the 8 valence-3 corners still find the cube's corners.

    Bound: in the converged, symmetric embedding the smallest patch has about half the mean area
    (the patches at the rounded corners and edges differ in size from the flat ones); a patch
    collapsing onto its rectangle's ``min_side`` clamp would fall to about 0.02 of the mean. A
    quarter of the mean, half the converged ratio, separates the two.
    """
    emb, targets = rotated_cube_start(k=3)
    ratios = []

    def watch(record):
        a = patch_areas(opt.last.evaluation.overlay)
        ratios.append(a.min() / a.mean())

    # The default settings but for the cap: the corner regularizer keeps the 46 valence-4 corners
    # near 90 degrees while the 8 cube corners travel, which takes them about 400 iterations to
    # within a degree (200 at w_corner = 0, ending at a higher distortion: 1.049 against 1.034).
    opt = Optimizer(emb, OptimizerConfig(iterations=400))
    e0 = opt.last.evaluation.energy
    opt.run(callback=watch)
    assert min(ratios) > 0.25
    assert opt.last.evaluation.energy < 0.8 * e0
    assert angles(cube_corners(opt.last.embedding), targets).max() < 2.0
    assert opt.last.embedding.layout.num_patches == 54


def test_default_spacing_scales_with_the_layout():
    """A cube layout's arcs get three segments at the default spacing, not a dozen (0.03)."""
    emb, _ = rotated_cube_start(k=1)
    opt = Optimizer(emb, OptimizerConfig(iterations=6))
    opt.run(until_converged=False)
    rec = opt.history[OptimizerConfig().resample_first]
    assert rec["resampled"]
    lay = opt.last.embedding.layout
    segments = np.array([len(s) for s in lay.arc_segments])
    assert np.median(segments) == 3
    assert 0.1 < rec["spacing"] < 0.15  # a third of the arc length, about 0.36 here
