"""Objective functions on the overlay (paper, Section 5) and their differentiable parts."""

from __future__ import annotations

from layoutopt.energy.alignment import alignment_energy
from layoutopt.energy.distortion import distortion_energy
from layoutopt.energy.hencky import hencky_energy, patch_hencky
from layoutopt.energy.objective import Evaluation, Objective, ObjectiveWeights, embedding_distortion
from layoutopt.energy.patch_system import HarmonicMap, PatchSystem
from layoutopt.energy.sparse_solver import SparsePattern, sparse_solve
from layoutopt.errors import SingularMatrixError

__all__ = [
    "Evaluation",
    "HarmonicMap",
    "Objective",
    "ObjectiveWeights",
    "PatchSystem",
    "SingularMatrixError",
    "SparsePattern",
    "alignment_energy",
    "distortion_energy",
    "embedding_distortion",
    "patch_hencky",
    "hencky_energy",
    "sparse_solve",
]
