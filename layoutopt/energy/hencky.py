"""Hencky energy of the conformal flattening of each patch (paper, Section 7.2; Sharp & Crane 2018).

The ablation of Section 7.2 replaces the rectangle-map distortion by the energy that Sharp and
Crane's *Variational Surface Cutting* minimizes: flatten every patch conformally with the patch
boundary as the cut, and integrate the squared log scale factor. A conformal metric ``e^{2u} g``
has Gaussian curvature ``e^{-2u} (K - Delta u)``, so flattening (new curvature 0) with ``u = 0`` on
the cut solves the Poisson (linearized Yamabe) equation ``Delta u = K`` inside, ``u = 0`` on the
boundary. Discretely, with the positive semidefinite cotangent Laplacian ``L`` and the angle defect
``Omega_i = 2 pi - sum of corner angles`` (integrated Gaussian curvature) at interior copies::

    L_II u_I = -Omega_I,        E_H = sum_i A_i u_i^2,

where ``A_i`` is the barycentric vertex area (a third of the incident patch faces' areas); boundary
copies have ``u = 0`` and contribute nothing. The patches' systems form one block-diagonal sparse
system solved with :func:`~layoutopt.energy.sparse_solver.sparse_solve`, so the energy is
differentiable in the overlay positions.

The input contract is that of :mod:`layoutopt.energy.patch_system`, without the corners: patches
must be disks, of any number of corners.
"""

from __future__ import annotations

import numpy as np
import torch

from layoutopt.energy.geometry import face_geometry
from layoutopt.energy.patch_system import PatchSystem


def patch_hencky(system: PatchSystem, X: torch.Tensor) -> tuple[torch.Tensor, dict]:
    """Hencky energy ``E_H`` of all patches of ``system`` at positions ``X``.

    Parameters
    ----------
    system : PatchSystem
        The overlay's patch combinatorics (``corner_mask`` may be ``None``).
    X : (nv, 3) float64 tensor
        Overlay vertex positions (differentiable).

    Returns
    -------
    energy : float64 scalar tensor
    stats : dict
        ``energy_per_patch (P,)``, ``u (nc,)`` the scale factor of every vertex copy (zero on
        patch boundaries), ``degenerate_faces`` (count), ``degenerate (k,)`` face ids; numpy.
    """
    X = system.check_positions(X)
    geo = face_geometry(X, torch.from_numpy(system.Fo))
    # Corner angles from the (floored) double area and the corner dot products: atan2 stays
    # accurate for angles near 0 and pi, where acos of a cosine does not.
    angle = torch.atan2(geo.double_area[:, None].expand_as(geo.dots), geo.dots)
    fc = torch.from_numpy(system.face_copies.ravel())
    nc = len(system.copy_vertex)
    angle_sum = torch.zeros(nc, dtype=X.dtype).index_add(0, fc, angle.reshape(-1))
    area = torch.zeros(nc, dtype=X.dtype).index_add(
        0, fc, (geo.double_area / 6.0).repeat_interleave(3)
    )
    interior = torch.from_numpy(system.interior)
    defect = 2.0 * np.pi - angle_sum[interior]
    u_i = system.solve_interior(system.laplacian_values(geo.cot), -defect)
    vertex_energy = area[interior] * u_i**2
    patch = torch.from_numpy(system.copy_patch[system.interior])
    per_patch = torch.zeros(system.num_patches, dtype=X.dtype).index_add(0, patch, vertex_energy)
    u = torch.zeros(nc, dtype=X.dtype)
    u[system.interior] = u_i.detach()
    stats = {
        "energy_per_patch": per_patch.detach().numpy(),
        "u": u.numpy(),
        "degenerate_faces": int(geo.degenerate.sum()),
        "degenerate": np.flatnonzero(geo.degenerate),
    }
    return vertex_energy.sum(), stats


def hencky_energy(
    X: torch.Tensor,
    Fo: np.ndarray,
    patch_of_face: np.ndarray,
    corner_mask: np.ndarray | None = None,
    num_patches: int | None = None,
) -> tuple[torch.Tensor, dict]:
    """Hencky energy of an overlay (builds a :class:`PatchSystem`).

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        Overlay vertex positions (differentiable).
    Fo : (nf, 3) int array
        Overlay faces, consistently oriented.
    patch_of_face : (nf,) int array
        Patch label per face in ``[0, P)``.
    corner_mask : (nv,) bool array or None
        Layout corners. The energy does not use them; given, the patches are checked to have at
        least 3 corners exactly as for :func:`~layoutopt.energy.distortion.distortion_energy`, so
        that both objectives accept the same embeddings. ``None`` accepts disks with any number
        of corners.
    num_patches : int or None
        Number of layout patches, so that a patch left without faces is reported.

    Returns
    -------
    energy, stats
        See :func:`patch_hencky`.
    """
    X = torch.as_tensor(X)
    return patch_hencky(PatchSystem(Fo, patch_of_face, corner_mask, len(X), num_patches), X)
