"""Objective functions on the overlay (paper, Section 5) and their differentiable parts."""

from .distortion import HarmonicMap, PatchSystem, distortion_energy
from .hencky import hencky, hencky_energy
from .sparse_solve import SingularMatrixError, SparsePattern, sparse_solve

__all__ = [
    "HarmonicMap",
    "PatchSystem",
    "SingularMatrixError",
    "SparsePattern",
    "distortion_energy",
    "hencky",
    "hencky_energy",
    "sparse_solve",
]
